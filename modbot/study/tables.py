"""Studies: the finished tasks as tidy tables in the output folder.

* results.csv (and results.parquet: pyarrow comes with rerun-sdk): one row per trained run
  (its last in-training evaluation and its learning figures), per final evaluation, per
  sweep cell and per diagnosis benchmark. Only what the seeds determine: the same study gives the same file on any backend.
* curves.csv: every in-training evaluation of every run.
* timing.csv: wall time, host and backend of each task (what differs between machines).
"""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path
from typing import Any

from modbot.study.plan import Task
from modbot.train.run_folder import write_atomic

RESULT_COLUMNS = (
    "study", "task", "kind", "experiment", "seed", "sweep", "condition", "fault", "joints",
    "severity", "episodes", "steps", "success_rate", "success_ci_low", "success_ci_high",
    "mean_return", "lift_height", "grasp_rate", "first_success_step", "steps_to_80", "held_80",
    "min_after_80", "best_success", "max_train_episode_return", "stopped_early",
    # diagnosis rows (pooled over the fault cells; false alarms from the nominal cell)
    "detection_rate", "median_delay_steps", "isolation_accuracy", "agent_accuracy",
    "false_alarm_rate")
CURVE_COLUMNS = ("study", "experiment", "seed", "step", "success_rate", "success_ci_low",
                 "success_ci_high", "eval_return", "max_train_episode_return")
TIMING_COLUMNS = ("task", "kind", "wall_s", "training_wall_s", "host", "backend")


def result_row(study: str, task: Task, row: dict[str, Any]) -> dict[str, Any]:
    r = row["result"]
    base = {"study": study, "task": task.id, "kind": task.kind, "experiment": task.experiment,
            "seed": task.seed}
    if task.kind == "train":
        f = r["figures"]
        return {**base, "condition": "training (last evaluation)", "episodes": f["eval_episodes"],
                "steps": f["steps"], "success_rate": f["final_success"],
                "success_ci_low": f["final_ci95"][0], "success_ci_high": f["final_ci95"][1],
                "mean_return": f["final_return"],
                **{k: f[k] for k in ("first_success_step", "steps_to_80", "held_80",
                                     "min_after_80", "best_success", "max_train_episode_return",
                                     "stopped_early")}}
    if task.kind == "diagnose":
        overall = r["overall"]
        return {**base, "condition": "diagnosis", "episodes": r["episodes"],
                **{k: r[k] for k in ("detection_rate", "median_delay_steps",
                                     "isolation_accuracy", "false_alarm_rate")},
                "agent_accuracy": overall.get("agent_accuracy")}
    out = {**base, "episodes": r["episodes"], "success_rate": r["success_rate"],
           "success_ci_low": r["success_ci95"][0], "success_ci_high": r["success_ci95"][1],
           "mean_return": r["mean_return"], "lift_height": r["lift_height"],
           "grasp_rate": r["grasp_rate"]}
    if task.kind == "evaluate":
        return {**out, "condition": "evaluation"}
    return {**out, "sweep": task.meta["sweep"], "condition": r["key"], "fault": r["fault"],
            "joints": "+".join(r["joints"]), "severity": r["severity"]}


def _readable(study: str, task: Task, row: dict[str, Any]) -> bool:
    try:
        result_row(study, task, row)
        if task.kind == "train":
            [dict(point) for point in row["result"]["curve"]]
        return True
    except (KeyError, TypeError, ValueError, IndexError):
        return False


def _csv(columns: tuple[str, ...], rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in columns})
    return buffer.getvalue()


def write_tables(study: str, tasks: list[Task], done: dict[str, dict[str, Any]], out: Path
                 ) -> list[str]:
    finished = [(t, done[t.id]) for t in tasks if t.id in done]
    try:
        results = [result_row(study, t, row) for t, row in finished]
        curves = [{"study": study, "experiment": t.experiment, "seed": t.seed, **point}
                  for t, row in finished if t.kind == "train" for point in row["result"]["curve"]]
    except (KeyError, TypeError, ValueError, IndexError) as exc:  # a journal row edited or cut
        bad = next(t.id for t, row in finished if not _readable(study, t, row))
        from modbot.errors import UserError

        raise UserError(f"{out / 'tasks.jsonl'}: the result of task '{bad}' lacks a field or has "
                        f"one of the wrong type ({type(exc).__name__}: {exc}); remove its line "
                        "to run that task again. The tables are kept as they were.") from None
    timing = [{"task": t.id, "kind": t.kind, "wall_s": row["wall_s"],
               "training_wall_s": (row["result"]["training_wall_s"]["wall_s"]
                                   if t.kind == "train" else None),
               "host": row.get("host"), "backend": row.get("backend")} for t, row in finished]
    write_atomic(out / "results.csv", _csv(RESULT_COLUMNS, results))
    write_atomic(out / "curves.csv", _csv(CURVE_COLUMNS, curves))
    write_atomic(out / "timing.csv", _csv(TIMING_COLUMNS, timing))
    files = [str(out / f) for f in ("results.csv", "curves.csv", "timing.csv")]
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # Parquet is a convenience; the CSV holds the same table
        return files
    columns = {k: [r.get(k) for r in results] for k in RESULT_COLUMNS}
    columns["severity"] = [None if v is None else float(v) for v in columns["severity"]]
    tmp = out / "results.parquet.tmp"
    pq.write_table(pa.table(columns), tmp)
    os.replace(tmp, out / "results.parquet")
    return files + [str(out / "results.parquet")]


def read_csv(path: Path, columns: tuple[str, ...]) -> list[dict[str, str]]:
    """A study table, with (at least) `columns`."""
    from modbot.errors import UserError

    if not path.is_file():
        raise UserError(f"{path.parent} is not a study output folder (no {path.name}); run "
                        "`modbot study run` first.")
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            missing = [c for c in columns if c not in (reader.fieldnames or [])]
            if missing:
                raise UserError(f"{path}: not a study table: no column {', '.join(missing)}.")
            return list(reader)
    except (UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path}: not a CSV table ({exc}).") from None
