"""`modbot bench learn` trains as a study (issue 24: the study runner is the one executor)."""

from __future__ import annotations

import json
from pathlib import Path


def journal(out: Path) -> dict[str, dict]:
    return {row["id"]: row for row in map(json.loads, (out / "tasks.jsonl").read_text().splitlines())}


def test_bench_learn_trains_through_the_study_runner(tmp_path, capsys):
    """`modbot bench learn` is a study (issue 24: one executor): its runs are the study's run
    folders at --out/<experiment>/seed<S>, journaled; a second call reports without training."""
    from modbot.bench.learn_bench import main

    out = tmp_path / "bench"
    argv = ["reach-two-sac", "--seeds", "0", "--steps", "200", "--workers", "1", "--out", str(out)]
    assert main(argv) == 0
    assert (out / "reach-two-sac" / "seed0" / "metrics.csv").is_file()
    rows = journal(out)
    assert list(rows) == ["train/reach-two-sac/seed0"]
    assert rows["train/reach-two-sac/seed0"]["result"]["figures"]["steps"] == 200
    summary = (out / "summary.md").read_text()
    assert "| reach-two-sac | 0 | 0.2 K |" in summary
    assert main(argv) == 0  # finished: reported, not retrained
    assert journal(out) == rows
    assert main(["reach-two-sac", "--seeds", "0", "0", "--out", str(out)]) == 2
    assert "seeds given twice" in capsys.readouterr().err
