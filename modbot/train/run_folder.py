"""Training stage: the files of a run folder other than checkpoints, each written atomically.

* `config.yaml`: the resolved experiment, env and partition; `versions.json`; `seed.txt`.
* `metrics.csv`: one row per evaluation (columns grow when a later row brings new ones).
* `evaluations.jsonl`: one line per evaluation with every episode's seed, success and return
  (the same seeds at every evaluation and in every run of the same evaluation settings: what
  paired comparisons between runs need).

A resumed run cuts both logs back to its checkpoint's step, so that the rows it writes again are
not duplicated. `.lock`: held by the process that trains in the folder (`modbot.files.hold_folder`),
so that no second process writes it at the same time. Every write goes through modbot/files.py.
"""

from __future__ import annotations

import csv
import json
import platform
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

from modbot.files import append_record, atomic_path, write_atomic

PACKAGES = ("modbot", "mujoco", "pin", "torch", "stable-baselines3", "gymnasium", "numpy",
            "example-robot-data", "pydantic")
METRICS = "metrics.csv"
EVALUATIONS = "evaluations.jsonl"


def versions() -> dict[str, str]:
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    return out


def written_by(run_dir: Path) -> str:
    """'<version>' of the modbot that wrote a run folder (its versions.json), or 'of unknown
    version'."""
    import json

    try:
        return str(json.loads((Path(run_dir) / "versions.json").read_text())["modbot"])
    except (OSError, ValueError, KeyError, TypeError):
        return "of unknown version"


class RunLogs:
    """metrics.csv and evaluations.jsonl of one run folder."""

    def __init__(self, run_dir: Path):
        self.metrics_path = Path(run_dir) / METRICS
        self.evaluations_path = Path(run_dir) / EVALUATIONS

    def holds_a_run(self) -> bool:
        return self.metrics_path.exists()

    def append_metrics(self, row: dict[str, Any]) -> None:
        rows, fields = [], list(row)
        if self.metrics_path.exists():
            with self.metrics_path.open() as f:
                reader = csv.DictReader(f)
                rows = list(reader)
                known = list(reader.fieldnames or [])
                fields = known + [k for k in row if k not in known]
        rows.append(row)
        self._write_metrics(fields, rows)

    def append_episodes(self, step: int, episodes: list[dict[str, Any]]) -> None:
        with self.evaluations_path.open("a") as f:
            append_record(f, {"step": step, "seeds": [e["seed"] for e in episodes],
                              "success": [bool(e["success"]) for e in episodes],
                              "return": [round(float(e["return"]), 4) for e in episodes]})

    def truncate(self, step: int) -> list[float]:
        """Drop what was logged after `step` (the checkpoint a run resumes from); returns the
        success rates of the evaluations kept, in order."""
        if not self.metrics_path.exists():
            return []
        with self.metrics_path.open() as f:
            rows = list(csv.DictReader(f))
        keep = [r for r in rows if int(r["step"]) <= step]
        if rows:
            self._write_metrics(list(rows[0].keys()), keep)
        if self.evaluations_path.exists():
            lines = [l for l in self.evaluations_path.read_text().splitlines() if l.strip()]
            kept = []
            for line in lines:
                try:
                    if json.loads(line)["step"] <= step:
                        kept.append(line)
                except (json.JSONDecodeError, KeyError, TypeError):
                    break  # a torn last line of an interrupted write
            write_atomic(self.evaluations_path, "".join(l + "\n" for l in kept))
        return [float(r["success_rate"]) for r in keep]

    def _write_metrics(self, fields: list[str], rows: list[dict[str, Any]]) -> None:
        with atomic_path(self.metrics_path) as tmp, tmp.open("w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=fields)
            writer.writeheader()
            writer.writerows(rows)
