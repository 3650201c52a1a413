"""Fault sweeps (parallel, resumable, tables and plots) and re-adaptation of trained runs."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import torch as th
import yaml

from modbot.faults.sweep import expand, load_sweep
from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.experiment import load_experiment_spec
from modbot.train.trainer import Trainer

CLI = [sys.executable, "-m", "modbot.cli.main"]
ARM = tuple(f"panda_joint{i}" for i in range(1, 8))


def test_default_sweep_grid():
    spec, _ = load_sweep("default")
    cells = expand(spec, ARM)
    keys = [c["key"] for c in cells]
    assert keys[0] == "nominal" and len(keys) == len(set(keys))
    # 7 joints × (locked, free, k = 0.75, 0.5, 0.25) + 21 lock pairs + nominal
    assert len(cells) == 7 * 5 + 21 + 1
    assert "locked_joint @ panda_joint2+panda_joint6" in keys
    assert "weak_motor scale=0.25 @ panda_joint4" in keys


def test_sweep_is_resumable_after_a_kill(tmp_path):
    out = tmp_path / "sweep"
    cmd = CLI + ["faults", "sweep", "--policy", "scripted", "--sweep", "quick", "--out", str(out),
                 "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = out / "cells.jsonl"
    deadline = time.time() + 120
    # Polled often: a scripted cell takes about 0.4 s on a fast processor, and the kill must
    # come before the last three are done.
    while time.time() < deadline and not (log.exists() and log.read_text().count("\n") >= 2):
        time.sleep(0.02)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    before = log.read_text().splitlines()
    assert 2 <= len(before) < 5, "the sweep should have been interrupted part-way"
    done = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    after = log.read_text().splitlines()
    assert after[: len(before)] == before  # finished cells were kept, not redone
    keys = [json.loads(line)["key"] for line in after]
    assert len(keys) == len(set(keys)) == 5  # each cell exactly once
    result = json.loads(done.stdout)
    for path in result["files"]:
        assert (tmp_path / "sweep" / path.split("/")[-1]).stat().st_size > 0
    assert (out / "degradation.png").read_bytes()[:4] == b"\x89PNG"
    table = (out / "results.md").read_text()
    assert "| scripted | nominal | – | 100% |" in table


def test_sweep_with_two_workers_gives_the_same_table(tmp_path):
    tables = []
    for workers in (1, 2):
        out = tmp_path / f"w{workers}"
        subprocess.run(CLI + ["faults", "sweep", "--policy", "scripted", "--sweep", "quick",
                              "--out", str(out), "--workers", str(workers)], check=True,
                       capture_output=True)
        tables.append((out / "results.csv").read_text())
    assert tables[0] == tables[1]


def test_a_failing_cell_is_reported_and_the_others_kept(tmp_path):
    """Sweep cells are study-runner tasks: a cell that fails (here every cell of a run whose
    checkpoint vanished after the sweep was planned) leaves its message in failures/, the
    scripted policy's cells are kept, and the error names the cells (no traceback)."""
    import shutil
    from pathlib import Path

    from modbot.errors import UserError
    from modbot.study.sweep import run_sweep

    run = tmp_path / "run"
    shutil.copytree(Path(__file__).resolve().parents[1] / "modbot" / "examples" / "grasp-two-sac",
                    run)
    spec, _ = load_sweep("quick")
    spec = spec.model_copy(update={"episodes": 1})
    shutil.rmtree(run / "checkpoints")
    out = tmp_path / "sweep"
    with pytest.raises(UserError, match="5 cells failed") as err:
        run_sweep(spec, ["scripted", str(run)], out, progress=False)
    assert "Traceback" not in str(err.value) and "checkpoint" in str(err.value)
    assert len((out / "cells.jsonl").read_text().splitlines()) == 5  # the scripted ones
    assert len(list((out / "failures").glob("*.txt"))) == 5
    # The folder lock is released: running again retries only the failed cells.
    with pytest.raises(UserError, match="5 cells failed"):
        run_sweep(spec, ["scripted", str(run)], out, progress=False)
    assert len((out / "cells.jsonl").read_text().splitlines()) == 5


@pytest.fixture(scope="module")
def two_agent_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("adapt") / "two-sac"
    spec, _ = load_experiment_spec(
        str(SCENARIOS_DIR / "experiments" / "paper" / "two-sac.yaml"),
        {"train": {"steps": 600, "checkpoint_every": 600},
         "evaluation": {"every": 600, "episodes": 1}})
    Trainer(spec, out, progress=False).train(600)
    return out


def _params(path):
    """An agent's weights as its checkpoint file holds them (plain arrays)."""
    with np.load(path) as data:
        return {k: th.from_numpy(data[k].copy()) for k in data.files if k.startswith("networks/")}


def test_adapt_trains_only_the_affected_agent(two_agent_run, tmp_path):
    out = tmp_path / "adapted"
    r = subprocess.run(CLI + ["adapt", str(two_agent_run), "--faults", "weak-elbow", "--steps",
                              "600", "--out", str(out), "--json"],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["trained"] == ["A"] and result["frozen"] == ["B"]  # the elbow is joint 4: A
    parent = two_agent_run / "checkpoints" / (two_agent_run / "checkpoints" / "latest").read_text().strip()
    child = out / "checkpoints" / (out / "checkpoints" / "latest").read_text().strip()
    before_b, after_b = _params(parent / "B.sac.npz"), _params(child / "B.sac.npz")
    assert before_b.keys() == after_b.keys()
    for k in before_b:
        assert th.equal(before_b[k], after_b[k]), k  # frozen: byte for byte
    before_a, after_a = _params(parent / "A.sac.npz"), _params(child / "A.sac.npz")
    assert any(not th.equal(before_a[k], after_a[k]) for k in before_a)  # adapted
    rows = (out / "metrics.csv").read_text().splitlines()
    assert rows[1].startswith("0,")  # step 0: the unadapted policy under the fault


def test_adapt_all_trains_every_agent(two_agent_run, tmp_path):
    from modbot.faults.adapt import adapt

    result = adapt(two_agent_run, "weak-elbow", 600, "all", tmp_path / "all", progress=False)
    assert result["trained"] == ["A", "B"] and result["frozen"] == []


@pytest.fixture(scope="module")
def two_seeds(tmp_path_factory):
    """Two tiny runs of one experiment, seeds 1 and 2."""
    runs = []
    for seed in (1, 2):
        out = tmp_path_factory.mktemp("seeds") / f"reach-two-sac-seed{seed}"
        spec, _ = load_experiment_spec(
            str(SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"),
            {"seed": seed, "train": {"steps": 200, "checkpoint_every": 200},
             "evaluation": {"every": 200, "episodes": 1}})
        Trainer(spec, out, progress=False).train(200)
        runs.append(out)
    return runs


def test_sweep_of_several_seeds_pools_them_per_experiment(two_seeds, tmp_path):
    import csv
    import shutil

    out = tmp_path / "sweep"
    r = subprocess.run(CLI + ["faults", "sweep", *map(str, two_seeds), "--sweep", "quick",
                              "--out", str(out), "--json"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["policies"] == ["reach-two-sac-seed1", "reach-two-sac-seed2"]
    with (out / "results.csv").open() as f:
        per_seed = list(csv.DictReader(f))
    with (out / "results_by_experiment.csv").open() as f:
        pooled = list(csv.DictReader(f))
    assert len(per_seed) == 2 * 5 and len(pooled) == 5
    for row in pooled:
        seeds = [float(s["success_rate"]) for s in per_seed
                 if (s["fault"], s["joints"], s["severity"]) ==
                 (row["fault"], row["joints"], row["severity"])]
        assert len(seeds) == 2 and row["seeds"] == "2" and row["experiment"] == "reach-two-sac"
        assert float(row["success_rate"]) == pytest.approx(sum(seeds) / 2)
        assert (float(row["success_min"]), float(row["success_max"])) == (min(seeds), max(seeds))
    assert "Pooled over each experiment's seeds" in (out / "results.md").read_text()
    assert (out / "heatmap.png").read_bytes()[:4] == b"\x89PNG"

    # Into the same folder again with one of them: its cells are reused, and the tables show
    # only what this invocation asked for.
    r = subprocess.run(CLI + ["faults", "sweep", str(two_seeds[0]), "--sweep", "quick",
                              "--out", str(out), "--json"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stderr
    with (out / "results.csv").open() as f:
        again = list(csv.DictReader(f))
    assert {row["policy"] for row in again} == {"reach-two-sac"} and len(again) == 5
    assert len((out / "cells.jsonl").read_text().splitlines()) == 2 * 5 + 5

    # The same experiment and seed twice is a user error, not a silent overwrite of cells.
    copy = tmp_path / "copy"
    shutil.copytree(two_seeds[0], copy)
    r = subprocess.run(CLI + ["faults", "sweep", str(two_seeds[0]), str(copy), "--sweep",
                              "quick", "--out", str(tmp_path / "bad")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert "same experiment and seed" in r.stderr and str(copy) in r.stderr


def test_paired_comparison_of_two_experiments():
    """Hand-made cells with known answers: A always succeeds where B never does (difference 1,
    an interval at 1), identical outcomes (difference 0, an interval around 0)."""
    from modbot.faults.compare import compare

    def cell(experiment, seed, key, outcomes):
        return {"policy": f"{experiment}-seed{seed}", "experiment": experiment, "key": key,
                "fault": "nominal" if key == "nominal" else "locked_joint",
                "joints": [] if key == "nominal" else ["panda_joint1"],
                "episode_success": outcomes}

    rng = np.random.default_rng(0)
    mixed = [list(rng.random(20) < 0.5) for _ in range(3)]
    rows = []
    for seed in range(3):
        rows += [cell("A", seed, "nominal", mixed[seed]), cell("B", seed, "nominal", mixed[seed]),
                 cell("A", seed, "locked", [True] * 20), cell("B", seed, "locked", [False] * 20)]
    cells, overall = compare(rows, "A", "B", draws=2000)
    by = {c.key: c for c in cells}
    assert by["locked"].difference == 1.0 and by["locked"].ci95 == (1.0, 1.0)
    assert by["locked"].excludes_zero
    assert by["nominal"].difference == 0.0 and by["nominal"].ci95[0] <= 0 <= by["nominal"].ci95[1]
    assert not by["nominal"].excludes_zero
    assert overall.difference == 1.0  # the faulted cells only


def test_the_overall_comparison_is_also_made_over_training_seeds():
    """Seeds whose faulted-cell means are known by construction (A: 0.6, 0.7, 0.8 of 10
    episodes; B: 0.1, 0.2, 0.3): the per-seed means, their difference, the Welch interval over
    seeds (written out here from scipy's t quantile) and the exact rank test's p (A's three
    seeds above all of B's: the most extreme of the 20 splits, p = 2/20)."""
    from scipy import stats

    from modbot.faults.compare import compare, comparison_table

    def cell(experiment, seed, successes):
        return {"policy": f"{experiment}-seed{seed}", "experiment": experiment, "key": "locked",
                "fault": "locked_joint", "joints": ["panda_joint1"],
                "episode_success": [True] * successes + [False] * (10 - successes)}

    rows = [cell("A", i, k) for i, k in enumerate((6, 7, 8))]
    rows += [cell("B", i, k) for i, k in enumerate((1, 2, 3))]
    _, overall = compare(rows, "A", "B", draws=500)
    assert overall.seed_means == ((0.6, 0.7, 0.8), (0.1, 0.2, 0.3))
    level = overall.seed_level
    assert level["difference"] == pytest.approx(0.5)
    # Welch: both samples have sd 0.1, so se = sqrt(2 · 0.01 / 3) and dof = 4.
    half = stats.t.ppf(0.975, 4) * np.sqrt(2 * 0.01 / 3)
    assert level["ci95"] == pytest.approx((0.5 - half, 0.5 + half))
    assert level["p"] == pytest.approx(0.1) and level["min_p"] == pytest.approx(0.1)
    assert "At the level of training seeds" in comparison_table([], overall, "A", "B")


@pytest.fixture(scope="module")
def grasp_run(tmp_path_factory):
    """A tiny grasp-and-lift run with demonstrations and replay buffers in its checkpoint."""
    out = tmp_path_factory.mktemp("adapt-grasp") / "grasp-two-sac"
    spec, _ = load_experiment_spec(
        str(SCENARIOS_DIR / "experiments" / "grasp" / "two-sac.yaml"),
        {"train": {"steps": 300, "checkpoint_every": 300, "stop_when": None},
         "evaluation": {"every": 300, "episodes": 1},
         "demonstrations": {"episodes": 2}})
    Trainer(spec, out, progress=False).train(300)
    return out


def _buffer_size(checkpoint, agent):
    with np.load(checkpoint / f"{agent}.replay.npz") as z:
        assert not bool(z["full"])
        return int(z["pos"])  # transitions stored


def test_adapt_keeps_the_parent_buffer_and_records_demonstrations_under_the_fault(grasp_run,
                                                                                  tmp_path):
    from modbot.faults.adapt import adapt

    parent = grasp_run / "checkpoints" / (grasp_run / "checkpoints" / "latest").read_text().strip()
    summaries = {}
    for demos in ("nominal", "faulted"):
        out = tmp_path / demos
        result = adapt(grasp_run, "weak-elbow", 200, "affected", out, progress=False,
                       evaluate_every=200, eval_episodes=1, replay="keep", demonstrations=demos)
        assert result["trained"] == ["A"]
        child = out / "checkpoints" / (out / "checkpoints" / "latest").read_text().strip()
        # the parent's 300 transitions, then the fault's 200 (A trains; B, frozen, stores none)
        assert _buffer_size(child, "A") == _buffer_size(parent, "A") + 200 == 500
        assert _buffer_size(child, "B") == _buffer_size(parent, "B") == 300
        summaries[demos] = json.loads((out / "demonstrations.json").read_text())
        adaptation = yaml.safe_load((out / "config.yaml").read_text())["adaptation"]
        assert adaptation["demonstrations"] == demos and adaptation["replay"] == "keep"
    # the same seeded expert episodes, with the elbow weak in one of them only
    assert summaries["nominal"]["episodes"] == summaries["faulted"]["episodes"] == 2
    assert summaries["nominal"]["mean_return"] != summaries["faulted"]["mean_return"]


def test_adapt_refuses_options_the_run_cannot_give(two_agent_run, tmp_path):
    r = subprocess.run(CLI + ["adapt", str(two_agent_run), "--faults", "weak-elbow", "--steps",
                              "10", "--demonstrations", "nominal", "--out", str(tmp_path / "x")],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode != 0 and "Traceback" not in r.stderr
    assert "trained without `demonstrations:`" in r.stderr and "none" in r.stderr


TINY_SWEEP = """name: tiny
preset: learn
episodes: 1
seed: 0
cells:
  - {type: locked_joint, joints: [panda_joint4]}
  - {type: weak_motor, joints: [panda_joint4], param: scale, values: [0.5]}
"""


def test_sweep_journal_drops_a_torn_last_line_and_refuses_other_settings(tmp_path, capsys):
    # In this process (modbot.cli.main.main, as the console script calls it): four sweeps
    # would pay four interpreter starts; an exception a user would see as a traceback fails
    # the test here.
    from modbot.cli.main import main

    out = tmp_path / "sweep"
    tiny = tmp_path / "tiny.yaml"  # the journal's behaviour needs lines, not long episodes
    tiny.write_text(TINY_SWEEP)
    cmd = ["faults", "sweep", "--policy", "scripted", "--sweep", str(tiny), "--out", str(out),
           "--json"]
    assert main(cmd) == 0
    capsys.readouterr()
    log = out / "cells.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:-1]) + "\n" + lines[-1][: len(lines[-1]) // 2])  # torn
    assert main(cmd) == 0
    assert "dropping its unfinished last line" in capsys.readouterr().err
    redone = log.read_text().splitlines()
    assert redone[:-1] == lines[:-1]
    assert json.loads(redone[-1])["key"] == json.loads(lines[-1])["key"]
    # the same folder with other settings: refused, nothing mixed
    other = tmp_path / "other.yaml"
    other.write_text(TINY_SWEEP.replace("episodes: 1", "episodes: 2"))
    assert main(["faults", "sweep", "--policy", "scripted", "--sweep", str(other), "--out",
                 str(out)]) != 0
    err = capsys.readouterr().err
    assert "episodes: 1 there, 2 now" in err and "another --out" in err
    assert log.read_text().splitlines() == redone
    # a bad line before the last one names the line
    log.write_text("not json\n" + "\n".join(redone) + "\n")
    assert main(cmd) != 0
    assert "line 1 is not a cell record" in capsys.readouterr().err


@pytest.mark.parametrize("cell, fragment", [
    ("{type: weak_motor, joints: [panda_joint1], param: scale, values: []}", "values: empty"),
    ("{type: weak_motor, joints: [panda_joint1], values: [0.5]}", "without `param`"),
    ("{type: locked_joint, joints: [panda_joint1], pairs: true}", "at least two joints"),
])
def test_sweep_cells_that_mean_nothing_are_errors(tmp_path, cell, fragment):
    from modbot.errors import UserError

    path = tmp_path / "s.yaml"
    path.write_text(f"name: s\ncells:\n  - {cell}\n")
    with pytest.raises(UserError, match=fragment) as err:
        load_sweep(str(path))
    assert str(path) in str(err.value)


def test_a_weak_motor_cell_at_a_fixed_scale_runs_and_plots(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nepisodes: 1\ncells:\n  - {type: weak_motor, joints: [panda_joint1]}\n")
    r = subprocess.run(CLI + ["faults", "sweep", "--policy", "scripted", "--sweep", str(path),
                              "--out", str(tmp_path / "out")], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "out" / "degradation.png").is_file()


def test_faults_compare_reads_a_torn_journal_without_changing_it(tmp_path):
    from modbot.spec.base import PACKAGE

    journal = (PACKAGE.parent / "docs" / "results" / "sweep-grasp-learn" / "cells.jsonl").read_text()
    (tmp_path / "cells.jsonl").write_text(journal + journal.splitlines()[0][:40])  # torn line
    before = (tmp_path / "cells.jsonl").read_bytes()
    r = subprocess.run([sys.executable, "-m", "modbot.cli.main", "faults", "compare",
                        str(tmp_path), "--a", "grasp-two-sac", "--b", "grasp-centralized-sac",
                        "--draws", "200", "--out", str(tmp_path / "paired.md")],
                       capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert "leaving out its unfinished last line" in r.stderr and "Cells whose interval" in r.stdout
    assert (tmp_path / "cells.jsonl").read_bytes() == before  # a reader changes nothing
    assert "Made by: `modbot faults compare" in (tmp_path / "paired.md").read_text()


def test_an_unknown_joint_in_a_sweep_file_names_the_file_and_cell(tmp_path, capsys):
    """Issue 27, class 7: the error names the sweep file and its cell (and, from a study, the
    study file and key too); nothing is written."""
    from modbot.cli.main import main
    from modbot.errors import UserError
    from modbot.study.plan import load_study, plan_study

    sweep = tmp_path / "bad-sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "bad", "preset": "default", "episodes": 1, "cells": [
        {"type": "weak_motor", "joints": "all", "param": "scale", "values": [0.5]},
        {"type": "locked_joint", "joints": ["panda_joint4", "elbow"]}]}))
    out = tmp_path / "out"
    assert main(["faults", "sweep", "--policy", "scripted", "--sweep", str(sweep), "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{sweep}: cells[1].joints: unknown joint 'elbow'" in err and "Traceback" not in err
    assert not out.exists()
    study = tmp_path / "study.yaml"
    study.write_text(yaml.safe_dump({"name": "s", "experiments": ["reach-two-sac"], "seeds": [0],
                                     "sweeps": ["bad-sweep.yaml"]}))
    with pytest.raises(UserError, match=r"key 'sweeps.0' \('bad-sweep.yaml'\): .*cells\[1\]"):
        spec, path = load_study(str(study))
        plan_study(spec, path, tmp_path / "o", tmp_path / "w")


@pytest.mark.parametrize("cells, preset, message", [
    ([{"type": "weak_motor", "joints": "all", "param": "scale", "values": [2.0]}], "default",
     r"cells\[0\] \(weak_motor\): key 'scale': Input should be less than or equal to 1"),
    ([{"type": "weak_motor", "joints": ["panda_joint1"], "param": "joint", "values": [3]}],
     "default", r"cells\[0\] \(weak_motor\): key 'joint'"),
    ([{"type": "payload", "joints": "all"}], "default",
     r"cells\[0\]\.type: 'payload' acts on the whole robot"),
    ([{"type": "locked_joint", "joints": "all"}], "nopreset", r"key 'preset': No tasks scenario"),
])
def test_a_bad_sweep_cell_is_refused_before_any_cell_runs(tmp_path, capsys, cells, preset,
                                                         message):
    """Issue 27: a cell's fault parameters (and the preset) are checked when the sweep file is
    read, naming the file and the cell; before, each cell failed on its own as it ran and the
    sweep folder was written."""
    from modbot.cli.main import main

    sweep = tmp_path / "bad-sweep.yaml"
    sweep.write_text(yaml.safe_dump({"name": "bad", "preset": preset, "episodes": 1,
                                     "cells": cells}))
    out = tmp_path / "out"
    assert main(["faults", "sweep", "--policy", "scripted", "--sweep", str(sweep), "--out",
                 str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(message, err) and str(sweep) in err and "Traceback" not in err
    assert not out.exists()
