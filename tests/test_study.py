"""Studies: a study file → tasks on the local pool and on a real local Ray instance (same
tables), resume after kill -9, settings that changed, clear errors, the report and its test."""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from modbot.errors import UserError
from modbot.spec.base import PACKAGE
from modbot.study.plan import load_study, plan_study
from modbot.study.runner import run_study, study_status
from modbot.eval.stats import (difference_interval, holm, mean_interval, rank_test,
                                seeds_for_power, success_area)

CLI = [sys.executable, "-m", "modbot.cli.main"]


def write_study(folder: Path, name="tiny", seeds=(0, 1), steps=300, **extra) -> Path:
    """A two-seed reach study at a test budget, with an evaluation and a one-cell sweep
    (written beside it, referred to by a relative path)."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "one-cell.yaml").write_text(yaml.safe_dump({
        "name": "one-cell", "preset": "reach", "episodes": 2, "seed": 0,
        "cells": [{"type": "locked_joint", "joints": ["panda_joint4"]}]}))
    study = {"name": name, "experiments": ["reach-two-sac"], "seeds": list(seeds),
             "steps": steps,
             "overrides": {"train": {"checkpoint_every": 100},
                           "evaluation": {"every": 150, "episodes": 2}},
             "evaluation": {"episodes": 3}, "sweeps": ["one-cell.yaml"], **extra}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump(study, sort_keys=False))
    return path


def journal(out: Path) -> dict[str, dict]:
    return {row["id"]: row for row in map(json.loads, (out / "tasks.jsonl").read_text().splitlines())}


def test_study_runs_locally_and_on_ray_with_the_same_tables(tmp_path):
    # A study name of its own: shipped tasks train in a worker-local scratch folder keyed by
    # the study's name and fingerprint (tasks._scratch), which outlives the test and which a
    # later run of the same study would resume: a finished run of older code would be reused.
    name = f"tiny-{os.getpid()}-{time.monotonic_ns()}"
    scratch = Path(tempfile.gettempdir()) / "modbot-study" / name
    try:
        _local_ray_and_shipped_give_the_same_tables(tmp_path, write_study(tmp_path / "study",
                                                                          name=name))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


def _local_ray_and_shipped_give_the_same_tables(tmp_path, study):
    local = run_study(str(study), tmp_path / "local", backend="local", workers=2, progress=False)
    # 2 seeds × (train, evaluate, nominal cell, locked cell)
    assert local["tasks"] == local["finished"] == 8 and not local["failed"]
    rows = journal(tmp_path / "local")
    assert {r["kind"] for r in rows.values()} == {"train", "evaluate", "sweep"}

    assert len({r["pid"] for r in rows.values()}) == 2  # two worker processes took tasks
    # The small policy copies hold no replay buffer and load as policies.
    copy = tmp_path / "local" / "policies" / "reach-two-sac" / "seed0"
    assert not list(copy.rglob("*.replay.npz")) and list((tmp_path / "local" / "work").rglob("*.replay.npz"))
    from modbot.train.runs import system_from_run

    system_from_run(copy)
    results = (tmp_path / "local" / "results.csv").read_text().splitlines()
    assert len(results) == 1 + 8
    assert any(",locked_joint @ panda_joint4," in line for line in results)

    from modbot.study.backends import ray_available

    why = ray_available()
    if why:
        pytest.skip(why)
    ray_run = run_study(str(study), tmp_path / "ray", backend="ray", workers=2, progress=False)
    assert ray_run["finished"] == 8
    assert journal(tmp_path / "ray")["train/reach-two-sac/seed0"]["backend"] == "ray"
    for table in ("results.csv", "curves.csv"):
        assert (tmp_path / "ray" / table).read_text() == (tmp_path / "local" / table).read_text()
    # Shipped: workers train in their own scratch folder; the policy copies come back as bytes.
    shipped = run_study(str(study), tmp_path / "ship", backend="ray", workers=2,
                        storage="ship", progress=False)
    assert shipped["finished"] == 8 and not (tmp_path / "ship" / "work").exists()
    assert (tmp_path / "ship" / "results.csv").read_text() == "\n".join(results) + "\n"
    system_from_run(tmp_path / "ship" / "policies" / "reach-two-sac" / "seed1")


def test_ray_instance_is_private_to_this_machine():
    from modbot.study.backends import RayBackend, ray_available

    if ray_available():
        pytest.skip(ray_available())
    backend = RayBackend(1)
    try:
        nodes = backend.ray.nodes()
        assert [n["NodeManagerAddress"] for n in nodes] == ["127.0.0.1"]
        assert backend.ray.get_runtime_context().gcs_address.startswith("127.0.0.1:")
        assert backend.ray.cluster_resources()["CPU"] == 1
    finally:
        backend.close()


def test_finished_tasks_are_kept_and_changed_settings_refused(tmp_path):
    study = write_study(tmp_path / "study", seeds=(0,), steps=150)
    out = tmp_path / "out"
    run_study(str(study), out, workers=1, progress=False)
    status = study_status(out)
    assert status["tasks"]["train"] == {"finished": 1, "total": 1}
    assert status["runs"][0]["state"] == "finished" and status["runs"][0]["step"] == 150
    before = (out / "tasks.jsonl").read_text()
    again = run_study(str(study), out, workers=1, progress=False)
    assert again["ran_now"] == 0 and (out / "tasks.jsonl").read_text() == before
    # A torn last line (a driver killed while writing) is dropped and only that task redone.
    lines = before.splitlines()
    (out / "tasks.jsonl").write_text("\n".join(lines[:-1]) + "\n" + lines[-1][:40])
    redo = run_study(str(study), out, workers=1, progress=False)
    assert redo["ran_now"] == 1
    # A run stopped before its first checkpoint (nothing to resume) starts again from step 0.
    run = out / "work" / "reach-two-sac" / "seed0"
    metrics = (run / "metrics.csv").read_text().splitlines()
    (run / "metrics.csv").write_text("\n".join(metrics[:2]) + "\n")

    def learned(lines):  # the learning figures of metrics.csv, without its wall times
        rows = list(csv.DictReader(lines))
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]

    shutil.rmtree(run / "checkpoints")
    (out / "tasks.jsonl").write_text("".join(
        line + "\n" for line in (out / "tasks.jsonl").read_text().splitlines()
        if '"kind": "train"' not in line))
    assert run_study(str(study), out, workers=1, progress=False)["ran_now"] == 1
    assert learned((run / "metrics.csv").read_text().splitlines()) == learned(metrics)  # again
    # More seeds: only the new tasks run.
    more = write_study(tmp_path / "study", seeds=(0, 1), steps=150)
    assert run_study(str(more), out, workers=1, progress=False)["ran_now"] == 4
    # Another step budget: the finished training tasks no longer match.
    changed = write_study(tmp_path / "study", seeds=(0, 1), steps=200)
    with pytest.raises(UserError, match="finished tasks were run with other settings"):
        run_study(str(changed), out, workers=1, progress=False)


def running(pid: str) -> bool:
    """The process exists and is not a zombie (an exited child not yet reaped)."""
    try:
        return "zombie" not in Path(f"/proc/{pid}/status").read_text().lower()
    except OSError:
        return False


def test_killed_driver_loses_no_finished_task_and_training_resumes(tmp_path):
    study = write_study(tmp_path / "study", seeds=(0, 1), steps=1500)
    out = tmp_path / "out"
    cmd = CLI + ["study", "run", str(study), "--out", str(out), "--workers", "1"]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    second = out / "work" / "reach-two-sac" / "seed1" / "checkpoints" / "latest"
    deadline = time.monotonic() + 240
    # Wait until the first run is journaled and the second has a checkpoint: then kill -9.
    while time.monotonic() < deadline and not (
            second.is_file() and "train/reach-two-sac/seed0" in (
                (out / "tasks.jsonl").read_text() if (out / "tasks.jsonl").exists() else "")):
        assert driver.poll() is None, driver.stderr.read()
        time.sleep(0.2)
    assert second.is_file(), "the study did not get far enough in time"
    children = subprocess.run(["pgrep", "-P", str(driver.pid)], capture_output=True,
                              text=True).stdout.split()
    assert children  # the worker (and multiprocessing's resource tracker)
    os.kill(driver.pid, signal.SIGKILL)
    driver.wait()
    first = journal(out)["train/reach-two-sac/seed0"]
    shown = subprocess.run(CLI + ["study", "status", str(out)], capture_output=True, text=True)
    assert "finished  train/reach-two-sac/seed0" in shown.stdout
    assert "started   train/reach-two-sac/seed1 at " in shown.stdout
    # The worker follows its driver (SIGTERM from the kernel, checkpoint, exit).
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and any(running(p) for p in children):
        time.sleep(0.2)
    assert not [p for p in children if running(p)], "a worker outlived its driver"
    state = second.parent / second.read_text().strip() / "state.json"
    assert 0 < json.loads(state.read_text())["step"] < 1500
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    rows = journal(out)
    assert rows["train/reach-two-sac/seed0"] == first  # not redone
    assert rows["train/reach-two-sac/seed1"]["result"]["figures"]["steps"] == 1500
    log = (out / "work" / "reach-two-sac" / "seed1" / "metrics.csv").read_text().splitlines()
    assert len(log) == 1 + 1500 // 150 + 1  # every evaluation once: resumed, not restarted


# Ray's cancel reaches a training task a second or more after the driver's Ctrl-C: its run is
# longer, so that a fast processor does not finish it first (800 steps did, 2026-12-25).
@pytest.mark.parametrize("backend,signum,steps", [("local", signal.SIGTERM, 800),
                                                  ("ray", signal.SIGINT, 2400)])
def test_a_stopped_study_resumes_to_the_tables_of_an_uninterrupted_one(tmp_path, backend, signum,
                                                                       steps):
    """`kill` (or `kill -INT`, Ctrl-C) stops the driver cleanly: exit 130, the running training
    task saves a checkpoint at an episode boundary (40-step episodes), and the same command
    then finishes the study with the tables of a study that was never stopped."""
    from modbot.study.backends import ray_available

    if backend == "ray" and ray_available():
        pytest.skip(ray_available())
    study = write_study(tmp_path / "study", seeds=(0,), steps=steps, sweeps=[])
    out = tmp_path / "out"
    cmd = CLI + ["study", "run", str(study), "--out", str(out), "--workers", "1",
                 "--backend", backend]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    latest = out / "work" / "reach-two-sac" / "seed0" / "checkpoints" / "latest"
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and not latest.is_file():
        assert driver.poll() is None, driver.stderr.read()
        time.sleep(0.2)
    assert latest.is_file(), "the study did not get far enough in time"
    driver.send_signal(signum)
    # Well under the backends' 120 s wait for a worker that will not stop (a worker must end
    # once its training saved, not when that wait runs out).
    _, err = driver.communicate(timeout=90)
    assert driver.returncode == 130, err
    assert "Traceback" not in err
    step = json.loads((latest.parent / latest.read_text().strip() / "state.json").read_text())["step"]
    assert 0 < step < steps and step % 40 == 0
    assert "train/reach-two-sac/seed0" not in journal(out)
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    run_study(str(study), tmp_path / "straight", backend="local", workers=1, progress=False)
    for table in ("results.csv", "curves.csv"):
        assert (out / table).read_text() == (tmp_path / "straight" / table).read_text()


def test_study_errors_name_the_file_and_key(tmp_path):
    bad = write_study(tmp_path / "s", name="bad")
    data = yaml.safe_load(bad.read_text())
    for change, expected in (
            ({"experiments": ["reach-two-sac", "no-such-experiment"]},
             "key 'experiments.1' ('no-such-experiment')"),
            ({"seeds": [0, 0]}, "seeds given twice"),
            ({"seeds": [-1]}, "key 'seeds.0'"),
            ({"sweeps": ["nope"]}, "key 'sweeps.0' ('nope')"),
            ({"compare": [["reach-two-sac", "other"]]}, "key 'compare': no experiment 'other'"),
            ({"name": "../up"}, "not a safe name"),
            # The study's overrides broke it, not the experiment file: the error says so.
            ({"overrides": {"train": {"checkpoint_every": "often"}}},
             "key 'overrides' (merged onto experiment 'reach-two-sac')"),
            ({"overrides": {"train": {"stepz": 5}}}, "key 'overrides'"),
            ({"stop_when": {"success_rate": 2}}, "stop_when.success_rate")):
        bad.write_text(yaml.safe_dump({**data, **change}))
        with pytest.raises(UserError, match=expected.replace("(", r"\(").replace(")", r"\)")) as err:
            spec, path = load_study(str(bad))
            plan_study(spec, path, tmp_path / "o", tmp_path / "w")
        assert str(bad) in str(err.value)
    cli = subprocess.run(CLI + ["study", "run", str(bad), "--storage", "ship"],
                         capture_output=True, text=True)
    assert cli.returncode == 2 and "Traceback" not in cli.stderr
    cli = subprocess.run(CLI + ["study", "report", str(tmp_path / "nothing")],
                         capture_output=True, text=True)
    assert cli.returncode == 2 and "not a study output folder" in cli.stderr
    foreign = tmp_path / "foreign"
    foreign.mkdir()
    (foreign / "results.csv").write_text("x,y\n1,2\n")
    cli = subprocess.run(CLI + ["study", "report", str(foreign)], capture_output=True, text=True)
    assert cli.returncode == 2 and "not a study table: no column study" in cli.stderr
    from modbot.study.backends import ray_available

    if ray_available():
        return
    # An address where no cluster answers: a clear error in seconds (Ray would retry minutes).
    data["name"] = "bad"
    bad.write_text(yaml.safe_dump(data))
    start = time.monotonic()
    cli = subprocess.run(CLI + ["study", "run", str(bad), "--backend", "ray", "--address",
                                "127.0.0.1:1", "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 2 and "--address 127.0.0.1:1: nothing answers there" in cli.stderr
    assert time.monotonic() - start < 60


@pytest.mark.parametrize("address", ["ray://localhost:99999", "ray://:10001", "head-node",
                                     "ray://head:port"])
def test_a_malformed_ray_address_is_refused_before_anything_is_written(tmp_path, address):
    """Issue 27, class 5: a port out of range or an address without one made Ray retry for
    minutes, after the study had written its folder."""
    study = write_study(tmp_path / "study")
    cli = subprocess.run(CLI + ["study", "run", str(study), "--backend", "ray", "--address",
                                address, "--out", str(tmp_path / "o")],
                         capture_output=True, text=True, timeout=120)
    assert cli.returncode == 2 and "Traceback" not in cli.stderr, cli.stderr
    assert "valid forms: auto, HOST:PORT, ray://HOST:PORT" in cli.stderr
    assert not (tmp_path / "o").exists()


def test_plan_lists_the_tasks_without_running_them(tmp_path):
    study = write_study(tmp_path / "study", seeds=(3, 4))
    cli = subprocess.run(CLI + ["study", "plan", str(study), "--out", str(tmp_path / "o"),
                                "--json"], capture_output=True, text=True)
    assert cli.returncode == 0, cli.stderr
    tasks = json.loads(cli.stdout)["tasks"]
    assert [t["id"] for t in tasks if t["kind"] == "train"] == [
        "train/reach-two-sac/seed3", "train/reach-two-sac/seed4"]
    # per seed: an evaluation and two sweep cells (nominal, joint 4 locked), after its training
    assert len(tasks) == 2 * 4 and {t["needs"] for t in tasks if t["kind"] != "train"} == {
        "train/reach-two-sac/seed3", "train/reach-two-sac/seed4"}
    assert not (tmp_path / "o").exists()


def test_a_plan_loads_each_experiment_once_and_gives_what_a_load_per_seed_gives(tmp_path):
    """Planning reads each experiment once (seeds differ only in the experiment's seed): its
    tasks, payloads and fingerprints (which a resumed study matches against its journal) are
    those of loading the experiment for every seed; a study at the schema's 10 000 seeds plans
    (in about a second here, where rereading took a minute)."""
    from modbot.study.plan import _load_experiment, fingerprint

    spec, path = load_study("powered")
    tasks = [t for t in plan_study(spec, path, tmp_path, tmp_path / "work") if t.kind == "train"]
    assert len(tasks) == len(spec.experiments) * len(spec.seeds)  # experiments × seeds, in order
    for i in range(len(spec.experiments)):
        for j in (0, 7, len(spec.seeds) - 1):
            task = tasks[i * len(spec.seeds) + j]
            experiment, where, resolved = _load_experiment(spec, path, i, spec.seeds[j])
            assert task.id == f"train/{experiment.name}/seed{spec.seeds[j]}"
            assert task.fingerprint == fingerprint("train", resolved)
            assert task.payload["experiment_path"] == where
            assert task.payload["steps"] == experiment.train.steps
    big = yaml.safe_load(path.read_text())
    big.update(seeds=list(range(10_000)), experiments=big["experiments"][:1], compare=[])
    (tmp_path / "big.yaml").write_text(yaml.safe_dump(big))
    spec, path = load_study(str(tmp_path / "big.yaml"))
    assert len(plan_study(spec, path, tmp_path, tmp_path / "work")) == 2 * 10_000


def test_a_committed_study_folder_still_matches_its_plan():
    """The journal of a study run by an earlier modbot (docs/results/studies/arms-ur5) matches
    the plan this modbot makes of its study file, task by task: so it resumes and reports as
    finished. A setting added later must leave fingerprints as they were at its neutral value
    (study/plan.py NEUTRAL_SETTINGS); one that does not fails here."""
    from modbot.spec.base import PACKAGE

    folder = PACKAGE.parent / "docs" / "results" / "studies" / "arms-ur5"
    spec, path = load_study(str(folder / "study.yaml"))
    planned = {t.id: t.fingerprint for t in plan_study(spec, path, folder, folder / "work")}
    rows = [json.loads(line) for line in (folder / "tasks.jsonl").read_text().splitlines()]
    assert len(rows) == len(planned) == 288
    assert [r["id"] for r in rows if planned[r["id"]] != r["fingerprint"]] == []
    # ... and a setting away from its neutral value is part of the fingerprint.
    changed, _ = load_study(str(folder / "study.yaml"))
    changed = changed.model_copy(update={"overrides": {"env_overrides": {"reward": {"lift_height": 1.0}}}})
    other = {t.id: t.fingerprint for t in plan_study(changed, path, folder, folder / "work")}
    assert other["train/grasp-ur5-two-sac/seed0"] != planned["train/grasp-ur5-two-sac/seed0"]


def test_report_from_the_tables(tmp_path):
    study = write_study(tmp_path / "study", seeds=(0, 1), steps=150,
                        compare=[["reach-two-sac", "reach-two-sac"]])
    out = tmp_path / "out"
    run_study(str(study), out, workers=1, progress=False)
    # A finished run's evaluation and sweep cells go before the next training run (a study cut
    # short holds whole results), not behind every training.
    assert [row_id.split("/")[0] for row_id in journal(out)] == [
        "train", "evaluate", "sweep", "sweep", "train", "evaluate", "sweep", "sweep"]
    report = subprocess.run(CLI + ["study", "report", str(out), "--out", str(tmp_path / "rep"),
                                   "--json"], capture_output=True, text=True)
    assert report.returncode == 0, report.stderr
    files = json.loads(report.stdout)["files"]
    assert {Path(f).name for f in files} >= {"report.md", "curves.png", "steps.png",
                                             "success.png", "heatmap_one-cell.png"}
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "paper's Table 1 statistic" in text and "| reach-two-sac | 1 | 150 |" in text
    assert "bottom: mean evaluation return" in text  # the curves carry the return too
    assert "no difference detectable at n = 2 vs 2" in text
    assert "| reach-two-sac vs reach-two-sac | return (final evaluation) |" in text
    assert "| reach-two-sac vs reach-two-sac | steps to first success |" in text
    assert "| experiment | nominal | locked_joint @ panda_joint4 |" in text
    # Pooled over the two seeds' 3 final-evaluation episodes each.
    assert "| reach-two-sac | 2 |" in text and "/6 = " in text
    # The primary measure first, then Holm-adjusted p, effect interval and power columns.
    assert "| reach-two-sac vs reach-two-sac | mean success over 150 steps (primary) |" in text
    assert "| Holm p | seeds for 80 % power |" in text
    assert "95 % t-interval over seeds" in text
    summary = json.loads((tmp_path / "rep" / "summary.json").read_text())
    assert summary["tests"] and all(t["p_holm"] >= t["p"] for t in summary["tests"])


def test_holm_adjustment_against_a_hand_computation():
    # Sorted 0.01, 0.03, 0.04, 0.2 → ×4, ×3, ×2, ×1 = 0.04, 0.09, 0.08, 0.2 → running max.
    assert holm([0.01, 0.04, 0.03, 0.2]) == pytest.approx([0.04, 0.09, 0.09, 0.2])
    # 0.5 × 2 = 1.0, then 0.9 × 1 = 0.9, raised to the running maximum 1.0; None: not a test.
    assert holm([0.5, None, 0.9]) == pytest.approx([1.0, None, 1.0])
    assert holm([]) == []


def test_the_primary_family_is_adjusted_apart_from_the_whole_table():
    """Two declared comparisons, each on a primary and a secondary measure, every arm fully
    separated at 3 vs 3 seeds (exact two-sided rank p = 2/20 = 0.1 each): Holm over the
    primary family multiplies by 2, over the whole table by 4; each verdict says which."""
    from modbot.study.report import compare_table

    values = {"a": [1.0, 2.0, 3.0], "b": [4.0, 5.0, 6.0], "c": [7.0, 8.0, 9.0]}
    measures = [("area (primary)", values.get, str), ("steps", values.get, str)]
    table, tests = compare_table([["a", "b"], ["b", "c"]], measures)
    assert [t["p"] for t in tests] == pytest.approx([0.1] * 4)
    by_measure = {m: [t for t in tests if t["measure"] == m] for m in ("area (primary)", "steps")}
    assert [t["p_holm_primary"] for t in by_measure["area (primary)"]] == pytest.approx([0.2, 0.2])
    assert all(t["p_holm_primary"] is None for t in by_measure["steps"])
    assert [t["p_holm"] for t in tests] == pytest.approx([0.4] * 4)
    assert all("primary family" in t["verdict"] for t in by_measure["area (primary)"])
    assert not any("primary family" in t["verdict"] for t in by_measure["steps"])
    assert "| Holm p, primary family | Holm p | seeds for 80 % power |" in "\n".join(table)


def test_seed_level_intervals_equal_scipys_t_tests():
    from scipy import stats

    a, b = [0.91, 0.95, 0.99, 0.97, 0.88], [0.80, 0.93, 0.85, 0.70]
    effect, low, high = difference_interval(a, b)
    welch = stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert effect == pytest.approx(np.mean(a) - np.mean(b))
    assert (low, high) == pytest.approx((welch.low, welch.high))
    mean, low, high = mean_interval(a)
    one = stats.ttest_1samp(a, 0.0).confidence_interval(0.95)
    assert (mean, low, high) == pytest.approx((np.mean(a), one.low, one.high))
    assert difference_interval([1.0, math.inf], b) is None  # censored: no mean to take
    assert mean_interval([0.5]) is None


def test_seeds_for_power_match_the_textbook_table():
    # Cohen's table for a two-sided two-sample t-test at α = 0.05, 80 % power: d = 0.5 → 64
    # per group, d = 0.8 → 26, d = 1.0 → 17. Two values a side at ±1/√2 have a sample sd of 1.
    s = 1 / math.sqrt(2)
    for d, n in ((0.5, 64), (0.8, 26), (1.0, 17)):
        assert seeds_for_power([d + s, d - s], [s, -s]) == n
    assert seeds_for_power([1.0, 1.0], [1.0, 1.0]) is None  # no effect: no power to reach


def test_success_area_against_a_hand_computation():
    # 0 → 50 % over 5 K steps, → 100 % over the next 5 K, then held (the run's last value)
    # to the 20 K budget: (1250 + 3750 + 10000) / 20000.
    assert success_area([(0, 0.0), (5000, 0.5), (10000, 1.0)], 20000) == pytest.approx(0.75)
    assert success_area([(5000, 1.0)], 10000) == pytest.approx(0.75)  # 0 before the first
    assert success_area([(0, 0.2), (30000, 1.0)], 20000) == pytest.approx(0.2)  # past the budget


def test_rank_test_against_hand_counts():
    # 5 vs 5, fully separated: 2 of the C(10, 5) = 252 splits are as extreme.
    assert rank_test([1, 2, 3, 4, 5], [6, 7, 8, 9, 10])["p"] == pytest.approx(2 / 252)
    # 3 vs 3: the smallest two-sided p is 2 / 20.
    assert rank_test([1, 2, 3], [4, 5, 6])["p"] == pytest.approx(0.1)
    assert rank_test([1, 2, 3], [1, 2, 3])["p"] == 1.0
    # Censored (never reached): worse than any observed value. [1, 2] vs [inf, inf]: extreme.
    assert rank_test([1, 2], [float("inf")] * 2)["p"] == pytest.approx(2 / 6)
    # Ties make the two extremes differ. Success 99, 99, 100, 91, 96 % against 0, 0 %: mid-ranks
    # 5.5, 5.5, 7, 3, 4 against 1.5, 1.5, mean ranks 5 against 1.5 (difference 3.5); the reverse
    # extreme (7 and 5.5 in the second sample) differs by only 3.15, so 1 of C(7, 5) = 21
    # splits is as extreme, and no outcome with these ties could do better.
    tied = rank_test([0.99, 0.99, 1.0, 0.91, 0.96], [0.0, 0.0])
    assert tied["p"] == pytest.approx(1 / 21) and tied["min_p"] == pytest.approx(1 / 21)
    # Steps 35, 20, 45, 25, 35 K against never (two censored runs): mid-ranks 3.5, 1, 5, 2, 3.5
    # against 6.5, 6.5; both extremes differ by 3.5: 2 of 21.
    steps = rank_test([35, 20, 45, 25, 35], [float("inf")] * 2)
    assert steps["p"] == pytest.approx(2 / 21) and steps["min_p"] == pytest.approx(2 / 21)
    assert rank_test([1, 2, 3, 4, 5], [6, 7, 8, 9, 10])["min_p"] == pytest.approx(2 / 252)


def test_sign_test_against_hand_counts():
    from modbot.eval.stats import sign_test

    assert sign_test(4, 0)["p"] == pytest.approx(2 / 16)  # 1 of 16 outcomes as extreme, × 2
    assert sign_test(3, 1)["p"] == pytest.approx(2 * 5 / 16)
    assert sign_test(2, 2)["p"] == 1.0 and sign_test(0, 0)["p"] == 1.0
    assert sign_test(10, 0)["min_p"] == pytest.approx(2 / 1024)


def test_rank_test_with_one_run_in_an_arm_enumerates_its_splits():
    """scipy's permutation_test needs two values per sample; one finished run must not crash a
    report. A lone value at either extreme of 5 ranks: 2 of the 5 splits are as extreme."""
    from scipy.stats import mannwhitneyu

    assert rank_test([5], [1, 2, 3, 4])["p"] == pytest.approx(0.4)
    assert rank_test([5], [1, 2, 3, 4])["p"] == pytest.approx(
        mannwhitneyu([5], [1, 2, 3, 4], method="exact").pvalue)
    assert rank_test([3], [1, 2, 4, 5])["p"] == pytest.approx(1.0)
    assert rank_test([1.0], [2.0]) == {"p": 1.0, "min_p": 1.0, "n": (1, 1),
                                       "method": "exact over 2 splits"}


def test_a_measure_tied_in_every_seed_is_said_to_tell_nothing_apart_not_to_need_more_seeds():
    """Ten seeds at 0 % against ten at 0 %: the rank test's p is 1 because every value ties,
    not because ten seeds are too few (10 vs 10 untied can reach p = 1e-5)."""
    from modbot.eval.stats import verdict

    tied = rank_test([0.0] * 10, [0.0] * 10)
    assert tied == {"p": 1.0, "min_p": 1.0, "n": (10, 10), "method": "every value tied"}
    assert verdict(tied).startswith("no difference: every seed of both arms has the same value")
    censored = rank_test([float("inf")] * 3, [float("inf")] * 4)  # no run reached the goal
    assert censored["method"] == "every value tied"
    untied = rank_test(list(range(10)), list(range(10, 20)))
    assert untied["min_p"] < 1e-4 and "detectable" not in verdict(untied)


def test_rank_test_agrees_with_the_exact_mann_whitney_test_and_is_seeded_beyond_exact():
    from scipy.stats import mannwhitneyu

    rng = np.random.default_rng(3)
    for n, m in [(5, 5), (3, 7), (8, 6)]:
        a, b = rng.normal(0, 1, n), rng.normal(0.8, 1, m)  # continuous: no ties
        assert rank_test(a, b)["p"] == pytest.approx(
            mannwhitneyu(a, b, method="exact").pvalue, abs=1e-12)
    # 20 vs 20 seeds: C(40, 20) splits, so Monte-Carlo with a fixed seed: the same p each time.
    a, b = rng.normal(0, 1, 20), rng.normal(0.5, 1, 20)
    first, again = rank_test(a, b, draws=2000), rank_test(a, b, draws=2000)
    assert first["method"].startswith("Monte-Carlo") and first["p"] == again["p"]
    assert first["p"] == pytest.approx(mannwhitneyu(a, b).pvalue, abs=0.05)


def test_wilson_interval_against_the_score_formula():
    from scipy.stats import binomtest

    from modbot.eval.rollout import wilson_interval

    z = 1.959963984540054  # the 97.5 % normal quantile
    for k, n in [(8, 10), (0, 20), (100, 100), (37, 50)]:
        p = k / n
        centre = (p + z * z / (2 * n)) / (1 + z * z / n)
        half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
        assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half), abs=1e-9)
        ci = binomtest(k, n).proportion_ci(0.95, method="wilson")  # scipy's, the reference
        assert wilson_interval(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)
    ci = binomtest(7, 40).proportion_ci(0.8, method="wilson")
    assert wilson_interval(7, 40, level=0.8) == pytest.approx((ci.low, ci.high), abs=1e-9)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    # The interval holds the rate itself, edges included: at 0 of 10 the score formula's lower
    # bound rounds to 2.8e-17, which made `modbot demo`'s error bar negative.
    for n in range(1, 101):
        for k in range(n + 1):
            low, high = wilson_interval(k, n)
            assert 0.0 <= low <= k / n <= high <= 1.0, (k, n, low, high)
    assert wilson_interval(0, 10)[0] == 0.0 and wilson_interval(10, 10)[1] == 1.0


def test_report_shows_an_averaged_actor_beside_the_current_weights(tmp_path):
    study = write_study(tmp_path / "study", seeds=(0,), steps=300, sweeps=[], overrides={
        "all_agents": {"hyperparameters": {"actor_average_tau": 0.05}},
        "train": {"checkpoint_every": 100}, "evaluation": {"every": 150, "episodes": 2}})
    out = tmp_path / "out"
    run_study(str(study), out, workers=1, progress=False)
    report = subprocess.run(CLI + ["study", "report", str(out), "--json"], capture_output=True,
                            text=True)
    assert report.returncode == 0, report.stderr
    assert "average_vs_current.png" in {Path(f).name for f in json.loads(report.stdout)["files"]}
    text = (out / "report.md").read_text()
    assert "## Averaged actor against the current weights" in text
    with (out / "policies" / "reach-two-sac" / "seed0" / "metrics.csv").open() as f:
        last = list(csv.DictReader(f))[-1]
    average, current = float(last["success_rate"]), float(last["success_rate_current_actor"])
    assert f"| {average:.0%} / {current:.0%} |" in text


def test_one_driver_per_output_folder(tmp_path):
    """A second `modbot study run` on an output folder a driver holds is refused before it
    hands out any task (it would run the same tasks again, two trainings in one folder)."""
    from modbot.files import hold_folder, release_folder

    study = write_study(tmp_path / "s", seeds=(0,))
    out = tmp_path / "out"
    lock = hold_folder(out, "the study")
    try:
        with pytest.raises(UserError, match=f"{out} is in use by pid {os.getpid()}"):
            run_study(str(study), out=out, workers=1, progress=False)
        assert not (out / "tasks.jsonl").exists() and not (out / "work").exists()
    finally:
        release_folder(lock)


def test_run_order_seeds_starts_every_experiment_s_first_seed_first(tmp_path):
    def started(run_order):
        study = write_study(tmp_path / run_order, name="order", seeds=(0, 1),
                            steps=100, experiments=["reach-two-sac", "reach-centralized-sac"],
                            evaluation=None, sweeps=[], run_order=run_order)
        out = tmp_path / f"out-{run_order}"
        cli = subprocess.run(CLI + ["study", "plan", str(study), "--json"], capture_output=True,
                             text=True)
        assert cli.returncode == 0, cli.stderr
        planned = [t["id"] for t in json.loads(cli.stdout)["tasks"] if t["kind"] == "train"]
        run_study(str(study), out, workers=1, progress=False)
        rows = [json.loads(line) for line in (out / "tasks.jsonl").read_text().splitlines()]
        ran = [row["id"] for row in rows if row["kind"] == "train"]
        assert planned == ran  # `study plan` lists them in the order they start
        return ran, out

    by_experiment, out_e = started("experiments")
    assert by_experiment == ["train/reach-two-sac/seed0", "train/reach-two-sac/seed1",
                             "train/reach-centralized-sac/seed0", "train/reach-centralized-sac/seed1"]
    by_seed, out_s = started("seeds")
    assert by_seed == ["train/reach-two-sac/seed0", "train/reach-centralized-sac/seed0",
                       "train/reach-two-sac/seed1", "train/reach-centralized-sac/seed1"]
    # The order is not part of the results: the same table either way.
    assert (out_e / "results.csv").read_text() == (out_s / "results.csv").read_text()
    with pytest.raises(UserError, match="run_order"):
        load_study(str(write_study(tmp_path / "bad", run_order="random")))


def test_shipped_tasks_of_two_same_named_studies_do_not_share_a_worker_folder():
    """A worker's scratch folder is the task's (its fingerprint), not the study name's alone:
    another study called the same (other settings, another output folder) once found the
    first one's run there and refused to train."""
    from modbot.study.tasks import _scratch

    first = {"study": "tiny", "fingerprint": "a" * 64}
    second = {"study": "tiny", "fingerprint": "b" * 64}
    key = "work/reach-two-sac/seed0"
    assert _scratch(first, key) != _scratch(second, key)
    assert _scratch(first, key) == _scratch(dict(first), key)  # a rerun resumes its own


def test_a_study_folder_reads_the_same_from_any_folder_and_never_loses_its_tables(tmp_path):
    """Issue 27, class 1: the folder once recorded its study file as typed (relative); from
    another folder holding a file of that name, `status` planned that other study and `report`
    rewrote results.csv as an empty table. Now the folder plans from its own copy."""
    here = tmp_path / "here"
    write_study(here, seeds=(0,), steps=100)
    ran = subprocess.run(CLI + ["study", "run", "tiny.yaml", "--out", "out", "--workers",
                                "100000"], cwd=here, check=True, capture_output=True, text=True)
    assert "--workers 100000 capped at the 4 tasks to run" in ran.stderr  # not 100000 processes
    results = (here / "out" / "results.csv").read_text()
    assert results.count("\n") > 1
    elsewhere = tmp_path / "elsewhere"
    other = write_study(elsewhere, name="tiny", seeds=(5, 6, 7), steps=100)
    assert other.name == "tiny.yaml"  # the same relative name, another study
    status = subprocess.run(CLI + ["study", "status", str(here / "out"), "--json"], cwd=elsewhere,
                            capture_output=True, text=True)
    assert status.returncode == 0, status.stderr
    assert [r["task"] for r in json.loads(status.stdout)["runs"]] == ["train/reach-two-sac/seed0"]
    report = subprocess.run(CLI + ["study", "report", str(here / "out")], cwd=elsewhere,
                            capture_output=True, text=True)
    assert report.returncode == 0, report.stderr
    assert (here / "out" / "results.csv").read_text() == results
    # A journal that lost lines would shrink the tables: refused, the tables kept.
    (here / "out" / "tasks.jsonl").write_text("")
    refused = subprocess.run(CLI + ["study", "report", str(here / "out")], cwd=elsewhere,
                             capture_output=True, text=True)
    assert refused.returncode != 0 and "Traceback" not in refused.stderr
    assert "the tables are kept" in refused.stderr
    assert (here / "out" / "results.csv").read_text() == results


@pytest.mark.parametrize("damage", ["id a list", "result a string", "journal a folder",
                                    "result without its figures"])
def test_a_study_folder_with_a_damaged_journal_is_a_clear_error(tmp_path, damage):
    """Issue 27, class 3: journal fields of the wrong type (and a journal that is a directory)
    gave Python tracebacks; now one line naming the file."""
    study = write_study(tmp_path / "src")
    out = tmp_path / "out"
    out.mkdir()
    shutil.copy(study, out / "study.yaml")
    (out / "study.json").write_text(json.dumps({"source": str(study.resolve())}))
    good = {"id": "train/reach-two-sac/seed0", "fingerprint": "f", "result": {}, "kind": "train"}
    if damage == "journal a folder":
        (out / "tasks.jsonl").mkdir()
    else:
        bad = {**good, "id": ["x"]} if damage == "id a list" else {**good, "result": "done"}
        if damage == "result without its figures":
            bad = good
        (out / "tasks.jsonl").write_text(json.dumps(bad) + "\n" + json.dumps(good) + "\n")
    # A result of the right type without its fields: only the tables (report) read them.
    command = "report" if damage == "result without its figures" else "status"
    proc = subprocess.run(CLI + ["study", command, str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert "tasks.jsonl" in proc.stderr
    if damage == "result without its figures":
        assert "train/reach-two-sac/seed0" in proc.stderr and not (out / "results.csv").exists()


def test_a_study_benchmarks_the_diagnosis_of_each_trained_run(tmp_path):
    """`diagnosis:` adds one task per trained run: thresholds calibrated on the run's own
    nominal episodes, then the bench on a scenario's cell; its figures land in results.csv and
    the report, and a rerun does nothing more."""
    study = write_study(tmp_path / "study", seeds=(0,), steps=200, sweeps=[], evaluation=None,
                        diagnosis={"calibration_episodes": 2, "episodes": 3,
                                   "faults": "weak-elbow"})
    first = run_study(str(study), tmp_path / "out", workers=1, progress=False)
    assert first["tasks"] == first["finished"] == 2 and not first["failed"]
    row = journal(tmp_path / "out")["diagnose/reach-two-sac/seed0"]
    cells = [c["cell"] for c in row["result"]["cells"]]
    assert cells == ["nominal", "weak-elbow"]
    assert row["result"]["episodes"] == 3 and row["result"]["calibration"]["episodes"] == 2
    with (tmp_path / "out" / "results.csv").open() as f:
        diagnosis = [r for r in csv.DictReader(f) if r["kind"] == "diagnose"]
    assert len(diagnosis) == 1 and diagnosis[0]["condition"] == "diagnosis"
    assert diagnosis[0]["false_alarm_rate"] != ""  # the nominal cell's rate, 0 to 1
    assert 0.0 <= float(diagnosis[0]["false_alarm_rate"]) <= 1.0
    lines = (tmp_path / "out" / "tasks.jsonl").read_text().count("\n")
    run_study(str(study), tmp_path / "out", workers=1, progress=False)
    assert (tmp_path / "out" / "tasks.jsonl").read_text().count("\n") == lines  # nothing rerun
    report = subprocess.run(CLI + ["study", "report", str(tmp_path / "out")],
                            capture_output=True, text=True, timeout=300)
    assert report.returncode == 0, report.stderr
    assert "## Fault diagnosis" in (tmp_path / "out" / "report.md").read_text()


def test_a_study_diagnosis_with_an_unknown_scenario_names_the_key(tmp_path):
    study = write_study(tmp_path / "study", diagnosis={"faults": "weak-elbo"})
    with pytest.raises(UserError, match=r"diagnosis\.faults.*weak-elbow"):
        plan_study(*load_study(str(study)), tmp_path / "out", tmp_path / "work")


def test_study_overrides_of_the_wrong_shape_are_refused_not_dropped(tmp_path):
    # `env` is a preset name: a mapping merged onto it once vanished silently (the study ran
    # with the preset's own reward); now it is an error naming the key and both values.
    study = write_study(tmp_path / "s", overrides={"env": {"reward": {"lift_height": 1.0}}})
    spec, path = load_study(str(study))
    with pytest.raises(UserError, match=r"key 'env'.*'reach', with the mapping"):
        plan_study(spec, path, tmp_path / "o", tmp_path / "o" / "work")



@pytest.mark.parametrize("name", sorted(p.stem for p in (PACKAGE / "scenarios" / "studies")
                                         .glob("*.yaml")))
def test_every_shipped_study_plans(name, tmp_path):
    spec, source = load_study(name)
    tasks = plan_study(spec, source, tmp_path / "out", tmp_path / "work")
    trains = [t for t in tasks if t.kind == "train"]
    assert len(trains) == len(spec.experiments) * len(spec.seeds)


def test_paper_ten_adopts_reproduce_learns_committed_seeds(tmp_path):
    """paper-ten's YAML says its seeds 0-4 are reproduce-learn's committed runs: each of them is
    accepted as the same settings (not retrained), seeds 5-9 have none to adopt."""
    from modbot.spec.experiment import load_experiment_spec
    from modbot.study.tasks import _adopted

    committed = PACKAGE.parent / "docs" / "results" / "studies" / "reproduce-learn" / "policies"
    spec, source = load_study("paper-ten")
    trains = [t for t in plan_study(spec, source, tmp_path / "out", tmp_path / "work")
              if t.kind == "train"]
    adopted = 0
    for t in trains:
        payload = {**t.payload, "adopt_dir": str(committed / t.experiment / f"seed{t.seed}")}
        experiment, _ = load_experiment_spec(payload["experiment_path"], payload["overrides"])
        found = _adopted(payload, experiment)
        assert (found is not None) == (t.seed < 5), (t.experiment, t.seed)
        adopted += found is not None
    assert adopted == 20
