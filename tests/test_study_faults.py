"""Studies of fault tolerance: re-adaptation under faults (`adaptation:`) and the closed loop
(`closed_loop:`) as study task kinds, run by the study runner like any other task (issues 22
and 24): a tiny grasp-and-lift study end to end, its tables read back, its report, a resume that
redoes nothing, and the closed loop's episodes equal to `modbot evaluate --respond`'s."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from modbot.errors import UserError
from modbot.study.plan import load_study, plan_study
from modbot.study.runner import run_study
from modbot.eval.stats import paired_bootstrap

STUDY = {
    "name": "loop-tiny", "experiments": ["grasp/two-sac"], "seeds": [0], "steps": 300,
    "overrides": {"train": {"checkpoint_every": 100}, "evaluation": {"every": 300, "episodes": 1}},
    "adaptation": {"faults": ["weak-elbow"], "agents": ["affected", "all"], "steps": 300,
                   "evaluate_every": 150, "eval_episodes": 1},
    "closed_loop": {"faults": ["weak-elbow"], "episodes": 2, "calibration_episodes": 2},
}


def write(folder: Path, **change) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "loop.yaml"
    path.write_text(yaml.safe_dump({**STUDY, **change}, sort_keys=False))
    return path


def table(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def loop_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("loop")
    study = write(root)
    result = run_study(str(study), out=root / "out", workers=2, progress=False)
    return study, root / "out", result


def test_the_plan_orders_the_closed_loop_after_the_adaptations(tmp_path):
    spec, path = load_study(str(write(tmp_path)))
    tasks = {t.id: t for t in plan_study(spec, path, tmp_path / "o", tmp_path / "w")}
    train = "train/grasp-two-sac/seed0"
    affected = "adapt/grasp-two-sac/seed0/weak-elbow/affected"
    assert {t.kind for t in tasks.values()} == {"train", "adapt", "respond"}
    assert tasks[affected].needs == train
    assert tasks["respond/grasp-two-sac/seed0/weak-elbow/none"].after == ()
    for response in ("oracle", "diagnosed"):  # the library: the affected adaptation only
        assert tasks[f"respond/grasp-two-sac/seed0/weak-elbow/{response}"].after == (affected,)
    # A one-agent run gets one adaptation per fault (its agent is the affected one).
    spec, path = load_study(str(write(tmp_path, experiments=["grasp/centralized-sac"])))
    adapts = [t.id for t in plan_study(spec, path, tmp_path / "o", tmp_path / "w")
              if t.kind == "adapt"]
    assert adapts == ["adapt/grasp-centralized-sac/seed0/weak-elbow/affected"]


def test_fault_sections_are_checked_before_any_work(tmp_path):
    for change, expected in (
            ({"adaptation": None}, "needs `adaptation:` with 'affected'"),
            ({"adaptation": {**STUDY["adaptation"], "agents": ["all"]}}, "'affected' among"),
            ({"adaptation": {**STUDY["adaptation"], "faults": ["no-such-fault"]}},
             "key 'adaptation.faults.0' ('no-such-fault')"),
            ({"closed_loop": {**STUDY["closed_loop"], "responses": ["none", "guess"]}},
             "closed_loop.responses.1"),
            ({"closed_loop": {**STUDY["closed_loop"], "faults": ["weak-elbow", "weak-elbow"]}},
             "given twice")):
        study = write(tmp_path, **change)
        with pytest.raises(UserError, match=expected.replace("(", r"\(").replace(")", r"\)")) as err:
            spec, path = load_study(str(study))
            plan_study(spec, path, tmp_path / "o", tmp_path / "w")
        assert str(study) in str(err.value)
    # Only responses: [none] needs no adaptation.
    spec, path = load_study(str(write(tmp_path, adaptation=None,
                                      closed_loop={"faults": ["weak-elbow"],
                                                   "responses": ["none"]})))
    assert [t.kind for t in plan_study(spec, path, tmp_path / "o", tmp_path / "w")] == \
        ["train", "respond"]
    # Workers without this disk have no replay buffers to keep: refused first.
    keep = write(tmp_path, adaptation={**STUDY["adaptation"], "replay": "keep"})
    with pytest.raises(UserError, match="'adaptation.replay': keep .* --storage shared"):
        run_study(str(keep), out=tmp_path / "shipped", backend="ray", storage="ship")
    assert not (tmp_path / "shipped").exists()


def test_adaptations_and_the_closed_loop_run_on_workers_without_this_disk(loop_study):
    """Ray --storage ship: an adaptation gets its parent's policy copy as bytes and sends its
    own back; a closed loop gets its run's copy and its library (the run's adaptations) the
    same way. The tables equal the shared-disk run's, and the adapted copies name their parent
    as it lies beside them on this machine."""
    from modbot.study.backends import ray_available

    why = ray_available()
    if why:
        pytest.skip(why)
    study, out, _ = loop_study
    shipped = out.parent / "shipped"
    result = run_study(str(study), out=shipped, backend="ray", workers=2, storage="ship",
                       progress=False)
    assert result["finished"] == result["tasks"] == 6 and not result["failed"]
    assert not (shipped / "work").exists()  # every task ran in a worker's scratch folder
    for name in ("results.csv", "adaptation.csv", "closed_loop.csv"):
        assert (shipped / name).read_text() == (out / name).read_text(), name
    copy = shipped / "policies" / "adapt" / "grasp-two-sac" / "seed0" / "weak-elbow-affected"
    parent = yaml.safe_load((copy / "config.yaml").read_text())["adaptation"]["parent_run"]
    assert (copy / parent).resolve() == (shipped / "policies" / "grasp-two-sac" / "seed0").resolve()


def test_a_study_adapts_under_faults_and_runs_the_closed_loop(loop_study):
    study, out, result = loop_study
    assert result["finished"] == result["tasks"] == 6 and not result["failed"]
    rows = {r["task"]: r for r in table(out / "results.csv")}
    affected = rows["adapt/grasp-two-sac/seed0/weak-elbow/affected"]
    assert affected["agents"] == "affected" and affected["fault"] == "weak-elbow"
    assert affected["steps"] == "300"
    journal = {json.loads(line)["id"]: json.loads(line)["result"]
               for line in (out / "tasks.jsonl").read_text().splitlines()}
    # weak-elbow weakens panda_joint4, which agent A drives: `affected` trains A alone.
    assert journal["adapt/grasp-two-sac/seed0/weak-elbow/affected"]["trained"] == ["A"]
    assert journal["adapt/grasp-two-sac/seed0/weak-elbow/all"]["trained"] == ["A", "B"]
    # Every adaptation's curve, from the unadapted policy (step 0) to its last step.
    curve = [r for r in table(out / "adaptation.csv") if r["agents"] == "affected"]
    assert [int(r["step"]) for r in curve] == [0, 150, 300]
    assert (out / "policies" / "adapt" / "grasp-two-sac" / "seed0" / "weak-elbow-affected"
            / "checkpoints" / "latest").is_file()
    # The closed loop: none never switches; the oracle at the onset (step 0) to the entry of
    # the fault's own joint; the diagnosis a step or so later (k = 0.25 removes tens of N·m).
    episodes = table(out / "closed_loop.csv")
    by = {(r["response"], int(r["episode"])): r for r in episodes}
    assert len(episodes) == 6
    assert all(by["none", i]["switch_step"] == "" for i in range(2))
    assert all(by["oracle", i]["switch_step"] == "0" for i in range(2))
    assert all(by["oracle", i]["switched_to"] == "weak@panda_joint4" for i in range(2))
    assert all(1 <= int(by["diagnosed", i]["switch_step"]) <= 3 for i in range(2))
    assert rows["respond/grasp-two-sac/seed0/weak-elbow/oracle"]["switched_episodes"] == "2"


def test_the_studys_closed_loop_is_modbot_evaluate_respond(loop_study):
    """The same run, fault, response and episode seeds give the same episodes as the command."""
    from modbot.faults.respond import evaluate_response

    _, out, _ = loop_study
    policy = out / "policies" / "grasp-two-sac" / "seed0"
    direct = evaluate_response(policy, "weak-elbow", "none", 2, 0, progress=False)
    study = [r for r in table(out / "closed_loop.csv") if r["response"] == "none"]
    assert [int(r["success"]) for r in study] == [int(e["success"]) for e in direct["episodes"]]
    rows = {r["task"]: r for r in table(out / "results.csv")}
    mine = rows["respond/grasp-two-sac/seed0/weak-elbow/none"]
    assert float(mine["mean_return"]) == pytest.approx(direct["mean_return"], abs=1e-9)


def test_the_report_has_the_fault_sections_and_a_rerun_redoes_nothing(loop_study, tmp_path):
    from modbot.study.report import write_report

    study, out, _ = loop_study
    files = write_report(out, tmp_path / "report")["files"]
    text = (tmp_path / "report" / "report.md").read_text()
    assert "## Re-adaptation under faults" in text and "### weak-elbow" in text
    assert "## Closed loop: responding to faults" in text
    assert "| grasp-two-sac | weak-elbow | 1 | 2 |" in text
    assert any(f.endswith("adaptation_weak-elbow.png") for f in files)
    summary = json.loads((tmp_path / "report" / "summary.json").read_text())
    assert summary["closed_loop"][0]["seeds"] == [0]
    assert set(summary["closed_loop"][0]) >= {"diagnosed_minus_oracle", "diagnosed_minus_none"}
    again = run_study(str(study), out=out, workers=2, progress=False)
    assert again["ran_now"] == 0 and again["finished"] == 6


def test_paired_bootstrap_against_hand_cases_and_a_loop():
    a = np.array([[1, 1, 0, 1], [0, 1, 1, 1]], float)
    assert paired_bootstrap(a, a) == (0.0, 0.0, 0.0)
    # A constant difference has no spread whatever is resampled.
    assert paired_bootstrap(a, a - 0.25) == pytest.approx((0.25, 0.25, 0.25))
    b = np.array([[0, 1, 0, 0], [0, 0, 1, 1]], float)
    mean, low, high = paired_bootstrap(a, b, draws=4000, seed=3)
    assert mean == pytest.approx(0.375)
    # The same draws (in blocks of 1000), one at a time: seeds with replacement, then each
    # drawn seed's episodes.
    rng = np.random.default_rng(3)
    diff, means = a - b, []
    for _ in range(4):
        seeds = rng.integers(2, size=(1000, 2))
        eps = rng.integers(4, size=(1000, 2, 4))
        for s, e in zip(seeds, eps):
            means.append(np.mean([diff[s[k], e[k]].mean() for k in range(2)]))
    assert (low, high) == pytest.approx(tuple(np.percentile(means, [2.5, 97.5])))
    with pytest.raises(ValueError, match="seeds, episodes"):
        paired_bootstrap(np.zeros(3), np.zeros(3))


def test_committed_runs_are_adopted_read_only_not_retrained(tmp_path):
    """closed-loop.yaml's runs are reproduce-learn's: `--adopt` the committed policies, and a
    training task takes the finished run (a copy of it, nothing written into that folder),
    though the run was recorded before settings that are off by default existed
    (train.faults). A run there of other settings, or an unfinished one, is an error."""
    from modbot.study.tasks import execute, same_settings

    assert same_settings({"a": 1, "b": {"c": 2}}, {"a": 1, "b": {"c": 2, "new": None}})
    assert not same_settings({"a": 1}, {"a": 1, "new": 0.5})  # a new setting that is on
    assert not same_settings({"a": 1, "gone": 2}, {"a": 1})
    committed = Path(__file__).resolve().parents[1] / "docs" / "results" / "studies" / \
        "reproduce-learn" / "policies"

    def snapshot():
        return sorted((str(p.relative_to(committed)), p.stat().st_mtime_ns)
                      for p in committed.rglob("*"))

    spec, path = load_study("closed-loop")
    tasks = [t for t in plan_study(spec, path, tmp_path / "out", tmp_path / "work")
             if t.id == "train/grasp-two-sac/seed0"]
    before = snapshot()
    task = tasks[0]
    task.payload["adopt_dir"] = str(committed / "grasp-two-sac" / "seed0")  # as --adopt sets it
    row = execute({"id": task.id, "kind": task.kind, "fingerprint": task.fingerprint,
                   "payload": task.payload, "study": spec.name, "ship": False})
    assert snapshot() == before and not (tmp_path / "work").exists()  # nothing trained
    recorded = table(committed / "grasp-two-sac" / "seed0" / "metrics.csv")
    assert row["result"]["figures"]["steps"] == int(recorded[-1]["step"])
    assert (tmp_path / "out" / "policies" / "grasp-two-sac" / "seed0" / "checkpoints"
            / "latest").is_file()
    # Another experiment's run in its place: refused, not trained over.
    task.payload["adopt_dir"] = str(committed / "grasp-three-sac" / "seed0")
    with pytest.raises(UserError, match="--adopt: .* other settings"):
        execute({"id": task.id, "kind": task.kind, "fingerprint": task.fingerprint,
                 "payload": task.payload, "study": spec.name, "ship": False})
    with pytest.raises(UserError, match="--adopt .*not a folder"):
        run_study("closed-loop", out=tmp_path / "o", adopt=tmp_path / "missing")


def test_a_moved_study_folder_reports_resumes_and_keeps_its_library(loop_study, tmp_path,
                                                                     monkeypatch):
    """Issue 27: a study folder is self-contained. Moved elsewhere and used from another
    folder, it reports, says where it stands and runs nothing again; an adaptation records its
    parent relative to itself, so its library still finds the parent."""
    import shutil

    from modbot.faults.respond import build_library
    from modbot.study.runner import study_status

    study, out, _ = loop_study
    moved = tmp_path / "elsewhere" / "loop"
    shutil.copytree(out, moved)
    monkeypatch.chdir(tmp_path)
    status = study_status(moved)
    assert status["tasks"]["adapt"] == {"finished": 2, "total": 2}
    assert status["tasks"]["respond"] == {"finished": 3, "total": 3}
    again = run_study(str(moved / "study.yaml"), out=moved, workers=1, progress=False)
    assert again["ran_now"] == 0
    adapted = moved / "policies" / "adapt" / "grasp-two-sac" / "seed0" / "weak-elbow-affected"
    recorded = yaml.safe_load((adapted / "config.yaml").read_text())["adaptation"]["parent_run"]
    assert not Path(recorded).is_absolute()
    library = build_library([adapted], tmp_path / "library.json")
    parent = (tmp_path / library.entries[0].parent).resolve()
    assert parent == (moved / "policies" / "grasp-two-sac" / "seed0").resolve()


@pytest.mark.parametrize("study, tasks", [("closed-loop", 96), ("closed-loop-force", 96),
                                          ("closed-loop-force-late", 120)])
def test_the_committed_closed_loop_study_still_matches_its_plan(study, tasks):
    """docs/results/studies/closed-loop's journal (and closed-loop-force's, the force contact
    model's, and closed-loop-force-late's, with the oracle one step late) matches the plan this
    modbot makes of its study file, task by task (adaptations and closed-loop tasks included):
    copied to an output folder, it resumes as finished."""
    folder = Path(__file__).resolve().parents[1] / "docs" / "results" / "studies" / study
    spec, path = load_study(str(folder / "study.yaml"))
    planned = {t.id: t.fingerprint for t in plan_study(spec, path, folder, folder / "work")}
    rows = [json.loads(line) for line in (folder / "tasks.jsonl").read_text().splitlines()]
    assert len(rows) == len(planned) == tasks
    assert [r["id"] for r in rows if planned[r["id"]] != r["fingerprint"]] == []


@pytest.mark.parametrize("study, key, default, value", [
    ("closed-loop", "contact", "vertical", "force"),
    ("closed-loop-force-late", "lifted", "force", "weight"),
])
def test_a_closed_loop_calibration_setting_is_a_setting_of_its_own_in_the_plan(
        study, key, default, value):
    """`closed_loop.contact: force` or `closed_loop.lifted: weight` plans other closed-loop
    tasks (their fingerprints differ, their payload carries it to the calibration); the
    default, 'vertical' or 'force', plans what studies did before the key, so a committed
    study's journal still matches its plan."""
    folder = Path(__file__).resolve().parents[1] / "docs" / "results" / "studies" / study
    spec, path = load_study(str(folder / "study.yaml"))
    assert getattr(spec.closed_loop, key) == default
    changed = spec.model_copy(update={"closed_loop": spec.closed_loop.model_copy(
        update={key: value})})
    before = {t.id: t for t in plan_study(spec, path, folder, folder / "work")}
    after = {t.id: t for t in plan_study(changed, path, folder, folder / "work")}
    responds = [i for i in before if before[i].kind == "respond"]
    assert responds and all(after[i].fingerprint != before[i].fingerprint for i in responds)
    assert all(after[i].payload[key] == value for i in responds)
    assert all(after[i].fingerprint == before[i].fingerprint
               for i in before if before[i].kind != "respond")
