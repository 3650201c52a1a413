"""Studies: a fault sweep run as study tasks (`modbot faults sweep`): every (policy, cell) of a
sweep grid (modbot.faults.sweep) is a `sweep` task of the study runner, the one executor of
modbot: the same worker processes, scheduling, fsynced journal (the sweep folder's cells.jsonl,
one cell row per line, which `modbot faults compare` reads), failure files and folder lock as a
study. Finished cells are never redone; the tables and plots are this grid and these policies."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from modbot.errors import UserError, did_you_mean
from modbot.faults.plots import plot_sweep
from modbot.faults.sweep import SETTINGS, _responder, expand, policy_labels
from modbot.faults.tables import write_tables
from modbot.files import hold_folder, read_journal, release_folder, write_atomic
from modbot.spec.faults import SweepSpec
from modbot.study.backends import InProcessBackend, LocalBackend
from modbot.study.plan import Task, fingerprint
from modbot.study.runner import execute_tasks


def _check_settings(spec: SweepSpec, out: Path) -> None:
    path = out / "sweep.json"
    mine = {k: getattr(spec, k) for k in SETTINGS}
    if path.exists():
        try:
            theirs = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as exc:
            raise UserError(f"{path}: not a sweep settings file ({exc}).") from None
        differ = {k: (theirs.get(k), v) for k, v in mine.items() if theirs.get(k) != v}
        if differ:
            text = ", ".join(f"{k}: {a!r} there, {b!r} now" for k, (a, b) in differ.items())
            raise UserError(f"{out} holds cells of a sweep with other settings ({text}); its "
                            "finished cells would be mixed with new ones. Use another --out, "
                            "or the same settings.")
    else:
        write_atomic(path, json.dumps(mine, indent=2) + "\n")


def _run_cells(spec: SweepSpec, jobs: list[dict[str, Any]], total: int, out: Path,
               done_path: Path, done: dict[tuple[str, str], dict[str, Any]], workers: int,
               progress: bool) -> None:
    """The cells still to run, as tasks of the study runner (modbot.study.runner, the one
    executor): `workers` processes (or this one), each finished cell appended to cells.jsonl."""

    if not jobs:
        return
    tasks = [Task(id=f"sweep/{j['policy_label']}/{j['cell']['key']}", kind="sweep",
                  experiment=j["experiment"], seed=spec.seed, payload={"job": j},
                  fingerprint=fingerprint("sweep", {k: getattr(spec, k) for k in SETTINGS},
                                          j["cell"], j["policy_label"], j["respond"]))
             for j in jobs]
    workers = max(1, min(workers, len(tasks)))
    lock = hold_folder(out, "the sweep")  # two sweeps into one folder would run cells twice
    try:
        runner = InProcessBackend() if workers == 1 else LocalBackend(workers)
        header = (f"sweep {spec.name}: {len(tasks)} of {total} cells to run "
                  f"({'in this process' if workers == 1 else f'{workers} worker processes'})"
                  f" → {out}")
        finished: dict[str, dict[str, Any]] = {}

        def keep(row: dict[str, Any]) -> dict[str, Any]:
            cell = row["result"]
            done[(cell["policy"], cell["key"])] = cell
            return cell  # cells.jsonl holds the cells' rows (modbot faults compare reads them)

        failures = execute_tasks(f"sweep {spec.name}", tasks, finished, out, runner, done_path,
                                 header, progress=progress, record=keep, unit="cell")
    finally:
        release_folder(lock)
    if failures:
        lines = [f"  {tid}: {text.strip().splitlines()[-1]}" for tid, text in failures.items()]
        raise UserError(f"sweep {spec.name}: {len(failures)} cells failed (full messages in "
                        f"{out / 'failures'}); the finished ones are kept in {done_path}, and "
                        "the same command runs the others:\n" + "\n".join(lines))


def run_sweep(spec: SweepSpec, policies: list[str], out: Path, workers: int = 1,
              progress: bool = True, trace_cells: tuple[str, ...] = (),
              respond: str = "none", library: str | None = None,
              calibration: str | None = None, source: str | None = None
              ) -> list[dict[str, Any]]:
    """Every (policy, cell) of the sweep into `out`, resumable. `respond` (none | oracle | diagnosed, with
    a `library` and for `diagnosed` a `calibration`): each run's closed loop, as `modbot
    evaluate --respond`; its rows are labelled '<run> (<respond>)', so that the responses of one
    run sit side by side in one folder on the same seeded episodes."""
    from modbot.envs import make_env

    if respond != "none" and "scripted" in policies:
        raise UserError("--respond switches a trained run's agents; the scripted expert has "
                        "none: sweep it without --respond.")
    labels = policy_labels(policies)
    if respond != "none":
        from modbot.train.policy import policy_from_run

        for p in policies:  # refuse a missing library or calibration here, not in every worker
            checked = policy_from_run(p)
            _responder(checked, checked.env, {"policy": p, "respond": respond,
                                              "library": library, "calibration": calibration})
        labels = {p: (f"{label} ({respond})", f"{name} ({respond})")
                  for p, (label, name) in labels.items()}
    arm_joints = make_env(spec.preset).robot.arm_joints
    cells = expand(spec, arm_joints, source)
    keys = [c["key"] for c in cells]
    for key in trace_cells:  # refused before the folder is made
        if key not in keys:
            raise UserError(f"--trace: no cell '{key}' in sweep '{spec.name}'. "
                            f"{did_you_mean(key, keys)}")
    out.mkdir(parents=True, exist_ok=True)
    done_path = out / "cells.jsonl"
    _check_settings(spec, out)
    done: dict[tuple[str, str], dict[str, Any]] = {
        (row["policy"], row["key"]): row for row in read_journal(done_path)}
    jobs = [{"policy": p, "policy_label": labels[p][0], "experiment": labels[p][1],
             "preset": spec.preset, "cell": c,
             "episodes": spec.episodes, "seed": spec.seed,
             "respond": respond, "library": library, "calibration": calibration,
             "trace_dir": str(out / "traces") if c["key"] in trace_cells else None}
            for p in policies for c in cells if (labels[p][0], c["key"]) not in done]
    _run_cells(spec, jobs, len(policies) * len(cells), out, done_path, done, workers, progress)
    # The tables are this grid and these policies; cells.jsonl may hold others from earlier
    # invocations into the same folder (kept, for a later rerun that asks for them again).
    rows = [done[(label, c["key"])] for label, _ in sorted(labels.values()) for c in cells]
    write_tables(rows, out)
    plot_sweep(rows, out)
    return rows
