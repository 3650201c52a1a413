"""Studies: the finished tasks as tidy tables in the output folder.

* results.csv (and results.parquet: pyarrow comes with rerun-sdk): one row per trained run
  (its last in-training evaluation and its learning figures), per final evaluation, per
  sweep cell and per diagnosis benchmark. Only what the seeds determine: the same study gives the same file on any backend.
* curves.csv: every in-training evaluation of every run.
* adaptation.csv (studies with `adaptation:`): every evaluation of every adaptation under its
  fault, step 0 being the unadapted policy.
* closed_loop.csv (studies with `closed_loop:`): every episode of every closed-loop evaluation,
  the pairs a comparison of responses needs (the same run and episode seed under each).
* timing.csv: wall time, host and backend of each task (what differs between machines).
"""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path
from typing import Any

from modbot.errors import UserError

from modbot.study.plan import Task
from modbot.files import atomic_path, write_atomic

RESULT_COLUMNS = (
    "study", "task", "kind", "experiment", "seed", "sweep", "condition", "fault", "joints",
    "severity", "episodes", "steps", "success_rate", "success_ci_low", "success_ci_high",
    "mean_return", "lift_height", "grasp_rate", "first_success_step", "steps_to_80", "held_80",
    "min_after_80", "best_success", "max_train_episode_return", "stopped_early",
    # diagnosis rows (pooled over the fault cells; false alarms from the nominal cell)
    "detection_rate", "median_delay_steps", "isolation_accuracy", "agent_accuracy",
    "false_alarm_rate",
    # adaptation rows: which agents it trained (affected / all); closed-loop rows: the response
    "agents", "response", "switched_episodes")
# Columns added after study folders were first written: a table without them still reads (as
# empty cells), so that a study run by an older modbot reports with this one.
LATER_RESULT_COLUMNS = ("detection_rate", "median_delay_steps", "isolation_accuracy",
                        "agent_accuracy", "false_alarm_rate", "agents", "response",
                        "switched_episodes")
CURVE_KEYS = ("step", "success_rate", "success_ci_low", "success_ci_high", "eval_return",
              "max_train_episode_return")
CURVE_COLUMNS = ("study", "experiment", "seed", *CURVE_KEYS)
ADAPTATION_COLUMNS = ("study", "experiment", "seed", "fault", "agents", *CURVE_KEYS)
CLOSED_LOOP_COLUMNS = ("study", "experiment", "seed", "fault", "response", "episode", "success",
                       "switch_step", "switched_to")
TIMING_COLUMNS = ("task", "kind", "wall_s", "training_wall_s", "host", "backend")


# What each column holds: the journal's results are checked against this before a table or a
# status line is made from them (a hand-edited or damaged journal is an error naming its task,
# not a traceback deep in a formatter or in pyarrow).
TEXT_COLUMNS = ("study", "task", "kind", "experiment", "sweep", "condition", "fault", "joints",
                "agents", "response")
FLAG_COLUMNS = ("held_80", "stopped_early")


def _is_number(value: Any) -> bool:
    """A finite number: no bool, no text."""
    return (isinstance(value, (int, float)) and not isinstance(value, bool)
            and math.isfinite(value))


def _check_value(key: str, value: Any) -> None:
    if value is None:
        return
    if key in TEXT_COLUMNS:
        ok = isinstance(value, str)
    elif key in FLAG_COLUMNS:
        ok = isinstance(value, bool)
    else:
        ok = _is_number(value)
    if not ok:
        raise ValueError(f"its {key} is {value!r}")


def result_row(study: str, task: Task, row: dict[str, Any]) -> dict[str, Any]:
    """The row of results.csv of one finished task, its fields type-checked."""
    out = _result_row(study, task, row)
    for key, value in out.items():
        _check_value(key, value)
    return out


def curve_points(row: dict[str, Any]) -> list[dict[str, Any]]:
    """A training task's evaluations (the rows of curves.csv), type-checked."""
    points = [dict(point) for point in row["result"]["curve"]]
    for point in points:
        for key in CURVE_KEYS:
            _check_value(key, point[key])
    return points


def episode_points(row: dict[str, Any]) -> list[tuple[bool, int | None, str | None]]:
    """A closed-loop task's episodes (success, switch step, entry switched to), type-checked."""
    r = row["result"]
    points = list(zip(r["episode_success"], r["switch_steps"], r["switched_to"], strict=True))
    for ok, step, to in points:
        if not (isinstance(ok, bool) and (step is None or (_is_number(step) and step >= 0))
                and (to is None or isinstance(to, str))):
            raise ValueError(f"an episode record is {(ok, step, to)!r}")
    return points


def checked_result(study: str, task: Task, row: dict[str, Any], journal: Path) -> dict[str, Any]:
    """`result_row`, or a UserError naming the journal and the task whose result is damaged."""
    try:
        out = result_row(study, task, row)
        if task.kind in ("train", "adapt"):
            curve_points(row)
        if task.kind == "respond":
            episode_points(row)
        return out
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise UserError(f"{journal}: the result of task '{task.id}' lacks a field or has one of "
                        f"the wrong type ({type(exc).__name__}: {exc}); remove its line to run "
                        "that task again.") from None


def _result_row(study: str, task: Task, row: dict[str, Any]) -> dict[str, Any]:
    r = row["result"]
    base = {"study": study, "task": task.id, "kind": task.kind, "experiment": task.experiment,
            "seed": task.seed}
    if task.kind in ("train", "adapt"):
        f = r["figures"]
        extra = {} if task.kind == "train" else {
            "condition": f"adapted ({task.meta['agents']})", "fault": task.meta["fault"],
            "agents": task.meta["agents"]}
        return {**base, "condition": "training (last evaluation)", **extra,
                "episodes": f["eval_episodes"],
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
    if task.kind == "respond":
        return {**out, "condition": f"respond {task.meta['response']}",
                "fault": task.meta["fault"], "response": task.meta["response"],
                "switched_episodes": r["switched_episodes"]}
    return {**out, "sweep": task.meta["sweep"], "condition": r["key"], "fault": r["fault"],
            "joints": "+".join(r["joints"]), "severity": r["severity"]}


def _number(value: Any) -> float | None:
    # wall times are a record, not a result: a damaged one is left empty, not refused
    return value if _is_number(value) else None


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
        results = [checked_result(study, t, row, out / "tasks.jsonl") for t, row in finished]
    except UserError as exc:
        raise UserError(f"{exc} The tables are kept as they were.") from None
    curves = [{"study": study, "experiment": t.experiment, "seed": t.seed, **point}
              for t, row in finished if t.kind == "train" for point in curve_points(row)]
    timing = [{"task": t.id, "kind": t.kind, "wall_s": _number(row.get("wall_s")),
               "training_wall_s": (_number((row["result"].get("training_wall_s") or {}).get("wall_s"))
                                   if t.kind == "train" else None),
               "host": row.get("host"), "backend": row.get("backend")} for t, row in finished]
    write_atomic(out / "results.csv", _csv(RESULT_COLUMNS, results))
    write_atomic(out / "curves.csv", _csv(CURVE_COLUMNS, curves))
    write_atomic(out / "timing.csv", _csv(TIMING_COLUMNS, timing))
    files = [str(out / f) for f in ("results.csv", "curves.csv", "timing.csv")]
    if any(t.kind == "adapt" for t in tasks):
        adaptation = [{"study": study, "experiment": t.experiment, "seed": t.seed,
                       "fault": t.meta["fault"], "agents": t.meta["agents"], **point}
                      for t, row in finished if t.kind == "adapt" for point in curve_points(row)]
        write_atomic(out / "adaptation.csv", _csv(ADAPTATION_COLUMNS, adaptation))
        files.append(str(out / "adaptation.csv"))
    if any(t.kind == "respond" for t in tasks):
        write_atomic(out / "closed_loop.csv", _csv(CLOSED_LOOP_COLUMNS, [
            {"study": study, "experiment": t.experiment, "seed": t.seed, "fault": t.meta["fault"],
             "response": t.meta["response"], "episode": i, "success": int(bool(ok)),
             "switch_step": step, "switched_to": to}
            for t, row in finished if t.kind == "respond"
            for i, (ok, step, to) in enumerate(episode_points(row))]))
        files.append(str(out / "closed_loop.csv"))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:  # Parquet is a convenience; the CSV holds the same table
        return files
    columns = {k: [r.get(k) for r in results] for k in RESULT_COLUMNS}
    columns["severity"] = [None if v is None else float(v) for v in columns["severity"]]
    with atomic_path(out / "results.parquet") as tmp:
        pq.write_table(pa.table(columns), tmp)
    return files + [str(out / "results.parquet")]


def read_csv(path: Path, columns: tuple[str, ...], later: tuple[str, ...] = ()
             ) -> list[dict[str, str]]:
    """A study table, with (at least) `columns`; those of `later` (added by a later version)
    read as empty where the table lacks them."""
    if not path.is_file():
        raise UserError(f"{path.parent} is not a study output folder (no {path.name}); run "
                        "`modbot study run` first.")
    try:
        with path.open(newline="") as f:
            reader = csv.DictReader(f)
            have = reader.fieldnames or []
            missing = [c for c in columns if c not in have and c not in later]
            if missing:
                raise UserError(f"{path}: not a study table: no column {', '.join(missing)}.")
            absent = {c: "" for c in later if c not in have}
            return [{**row, **absent} for row in reader]
    except (UnicodeDecodeError, csv.Error) as exc:
        raise UserError(f"{path}: not a CSV table ({exc}).") from None
