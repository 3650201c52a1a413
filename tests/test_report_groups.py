"""A study report's success under groups of faults (modbot/study/report_groups.py), on copies
of committed study folders: each run's value per sweep entry and per zero-shot scenario, and the
study's pairs tested on them. Expected values are computed here from the raw tables."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from modbot.study.report import write_report

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "studies"


def _copy(name: str, tmp_path: Path, compare=None) -> Path:
    folder = tmp_path / name
    shutil.copytree(RESULTS / name, folder, ignore=shutil.ignore_patterns("*.png", "report.md"))
    if compare is not None:
        info = json.loads((folder / "study.json").read_text())
        info["study"]["compare"] = compare
        (folder / "study.json").write_text(json.dumps(info))
    return folder


def test_each_sweep_entry_is_a_group_with_one_value_per_run(tmp_path):
    folder = _copy("robust-pilot", tmp_path,
                   compare=[["grasp-two-sac-robust", "grasp-two-sac-averaged"]])
    write_report(folder)
    report = (folder / "report.md").read_text()
    with open(folder / "results.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["kind"] == "sweep"]
    held_out = {"panda_joint3", "panda_joint5", "panda_joint7"}
    for experiment in ("grasp-two-sac-averaged", "grasp-two-sac-robust"):
        weak = [float(r["success_rate"]) for r in rows if r["experiment"] == experiment
                and r["fault"].startswith("weak_motor") and r["joints"] in held_out]
        locked = [float(r["success_rate"]) for r in rows if r["experiment"] == experiment
                  and r["fault"] == "locked_joint"]
        assert len(weak) == 6 and len(locked) == 7
        line = next(x for x in report.splitlines() if "@ joints 3, 5, 7 (6 cells)" in x
                    and x.startswith("| robust-held-out"))
        assert f"{np.mean(weak):.0%}, n = 1" in line
        line = next(x for x in report.splitlines() if "locked_joint @ every joint (7 cells)" in x
                    and x.startswith("| robust-held-out"))
        assert f"{np.mean(locked):.0%}, n = 1" in line
    assert "### Comparisons under faults" in report
    summary = json.loads((folder / "summary.json").read_text())
    tests = summary["fault_group_tests"]
    assert len(tests) == 3  # one pair × three sweep entries
    assert all(t["a"] == "grasp-two-sac-robust" for t in tests)
    # one seed per arm: no interval over seeds, and no test can reject
    held = next(t for t in tests if "3, 5, 7" in t["measure"])
    assert held["effect"] is None and held["p"] == pytest.approx(1.0)


def test_zero_shot_scenarios_are_groups_with_one_value_per_seed(tmp_path):
    folder = _copy("closed-loop-force", tmp_path,
                   compare=[["grasp-two-sac", "grasp-centralized-sac"]])
    write_report(folder)
    with open(folder / "closed_loop.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["response"] == "none"]
    summary = json.loads((folder / "summary.json").read_text())
    tests = {t["measure"]: t for t in summary["fault_group_tests"]}
    for fault in {r["fault"] for r in rows}:
        per_seed = {}
        for experiment in ("grasp-two-sac", "grasp-centralized-sac"):
            seeds = sorted({r["seed"] for r in rows if r["experiment"] == experiment
                            and r["fault"] == fault})
            per_seed[experiment] = [np.mean([float(r["success"]) for r in rows
                                             if r["experiment"] == experiment
                                             and r["fault"] == fault and r["seed"] == s])
                                    for s in seeds]
        test = tests[f"success: {fault} (zero-shot)"]
        assert test["effect"] == pytest.approx(np.mean(per_seed["grasp-two-sac"])
                                               - np.mean(per_seed["grasp-centralized-sac"]))
        assert 0.0 <= test["p_holm"] <= 1.0 and test["p_holm"] >= test["p"] - 1e-12


def test_wall_time_to_80_percent_is_read_from_each_runs_own_clock(tmp_path):
    """The training table's wall time to 80 % is the run's metrics.csv `wall_s` at its steps to
    80 %, in minutes; a run that never reached it is censored (counted slower than every run
    that did in the comparisons)."""
    from modbot.study.report import wall_to_80

    folder = RESULTS / "arms-ur5"
    with open(folder / "results.csv") as f:
        train = [r for r in csv.DictReader(f) if r["kind"] == "train"]
    walls = wall_to_80(folder, train)
    assert set(walls) == {(r["experiment"], r["seed"]) for r in train}
    for r in train:
        with open(folder / "policies" / r["experiment"] / f"seed{r['seed']}" / "metrics.csv") as f:
            rows = list(csv.DictReader(f))
        if r["steps_to_80"] == "":
            assert walls[(r["experiment"], r["seed"])] is None
            continue
        at = next(float(m["wall_s"]) for m in rows
                  if float(m["step"]) == float(r["steps_to_80"]))
        assert walls[(r["experiment"], r["seed"])] == pytest.approx(at / 60)
    copy = _copy("arms-ur5", tmp_path, compare=[["grasp-ur5-two-sac", "grasp-ur5-centralized-sac"]])
    shutil.copytree(folder / "policies", copy / "policies", dirs_exist_ok=True)
    write_report(copy)
    report = (copy / "report.md").read_text()
    assert "wall time to 80 % [min]" in report
    tests = json.loads((copy / "summary.json").read_text())["tests"]
    assert any(t["measure"] == "wall time to 80 % [min]" for t in tests)


def test_the_robust_against_adaptation_table_reads_both_studies(tmp_path):
    """tools/robust_vs_adaptation.py: the robust pilot's sweep cell and the closed-loop study's
    responses, per seed, in one row per fault and system."""
    import subprocess
    import sys

    root = Path(__file__).resolve().parents[1]
    result = subprocess.run([sys.executable, str(root / "tools" / "robust_vs_adaptation.py"),
                             str(RESULTS / "robust-pilot"), str(RESULTS / "closed-loop-force"),
                             "--out", str(tmp_path)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    with open(RESULTS / "robust-pilot" / "results.csv") as f:
        cell = next(float(r["success_rate"]) for r in csv.DictReader(f)
                    if r["experiment"] == "grasp-two-sac-robust"
                    and r["condition"] == "weak_motor scale=0.25 @ panda_joint3")
    with open(RESULTS / "closed-loop-force" / "closed_loop.csv") as f:
        rows = [r for r in csv.DictReader(f) if r["experiment"] == "grasp-two-sac"
                and r["fault"] == "weak-joint3" and r["response"] == "oracle"]
    oracle = np.mean([np.mean([float(r["success"]) for r in rows if r["seed"] == s])
                      for s in sorted({r["seed"] for r in rows})])
    row = next(line for line in (tmp_path / "table.md").read_text().splitlines()
               if line.startswith("| weak-joint3 | two agents"))
    cells = [c.strip() for c in row.split("|")[1:-1]]
    assert cells[3] == f"{cell:.0%}, n = 1"  # fault-randomized, the pilot's one seed
    assert cells[6].startswith(f"{oracle:.0%} (") and cells[6].endswith("n = 3")
