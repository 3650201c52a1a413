"""Studies: run every task of a study on a backend, resumable at the task level.

A finished task is a line in `<out>/tasks.jsonl` (written and fsynced as it finishes, never
redone); an interrupted training task resumes from its run folder's checkpoint when the study
is run again. A finished task whose fingerprint differs from the study's plan now (its
experiment, env, partition, steps or sweep changed) is an error before any work starts."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sys
import time
from pathlib import Path
from typing import Any

from tqdm import tqdm

from modbot.errors import UserError
from modbot.spec.base import safe_file_name
from modbot.study.plan import TASK_KINDS, Task, load_study, plan_study, start_order
from modbot.files import append_record, hold_folder, release_folder, write_atomic

JOURNAL = "tasks.jsonl"


def read_tasks_journal(out: Path, repair: bool = False) -> dict[str, dict[str, Any]]:
    from modbot.files import read_journal

    rows = read_journal(out / JOURNAL, repair=repair, required=("id", "fingerprint", "result"),
                        what="task", types={"id": str, "fingerprint": str, "result": dict})
    return {row["id"]: row for row in rows}


def _check_fingerprints(tasks: list[Task], done: dict[str, dict[str, Any]], out: Path) -> None:
    changed = [t.id for t in tasks if t.id in done and done[t.id]["fingerprint"] != t.fingerprint]
    if changed:
        shown = ", ".join(changed[:5]) + (f" and {len(changed) - 5} more" if len(changed) > 5 else "")
        raise UserError(f"{out / JOURNAL}: {len(changed)} finished tasks were run with other "
                        f"settings than the study now asks for ({shown}): their experiment, env, "
                        "partition, steps or sweep changed. Use another --out, or restore the "
                        "settings.")


def _record_study(spec, source: Path, out: Path, backend: str) -> None:
    from modbot.train.run_folder import versions

    write_atomic(out / "study.yaml", source.read_text())
    write_atomic(out / "study.json", json.dumps(
        # The source absolute (a relative one named another file from another folder); the
        # folder's own copy, study.yaml, is what its later commands plan from.
        {"study": spec.model_dump(mode="json"), "source": str(Path(source).resolve()),
         "backend": backend,
         "versions": versions(), "command": " ".join(["modbot", *sys.argv[1:]])},
        indent=2) + "\n")


def _message(row: dict[str, Any]) -> str:
    r = row["result"]
    if row["kind"] == "train":
        f = r["figures"]
        text = f"{f['steps']:,} steps, success {f['final_success']:.0%}"
        if f["steps_to_80"] is not None:
            text += f", 80 % at {f['steps_to_80']:,}"
    elif row["kind"] == "diagnose":
        rate = r["detection_rate"]
        text = f"detection {'–' if rate is None else f'{rate:.0%}'} over {len(r['cells'])} cells"
    elif row["kind"] == "adapt":
        f = r["figures"]
        text = (f"adapted {', '.join(r['trained'])} for {f['steps']:,} steps: success under the "
                f"fault {r['unadapted_success']:.0%} → {f['final_success']:.0%}")
    else:
        text = f"success {r['success_rate']:.0%} over {r['episodes']} episodes"
    return f"done {row['id']}: {text} ({row['wall_s'] / 60:.1f} min)"


def run_study(source: str, out: Path | None = None, backend: str = "local",
              workers: int | None = None, address: str | None = None, work: Path | None = None,
              storage: str = "shared", progress: bool = True, adopt: Path | None = None
              ) -> dict[str, Any]:
    if address is not None:
        from modbot.study.backends import check_address

        check_address(address)
    spec, path = load_study(source)
    # Absolute: a worker may run in another folder (a Ray worker does).
    out = Path(out or Path("runs") / "studies" / spec.name).absolute()
    work = Path(work or out / "work").absolute()
    ship = storage == "ship"
    if ship and backend != "ray":
        raise UserError("--storage ship: only with --backend ray (local workers share this "
                        "machine's disk).")
    if workers is not None and workers < 1:
        raise UserError(f"--workers must be at least 1, got {workers}.")
    tasks = plan_study(spec, path, out, work)
    if adopt is not None:  # finished runs elsewhere stand in for the trainings (read only)
        adopt = Path(adopt).absolute()
        if not adopt.is_dir():
            raise UserError(f"--adopt {adopt}: not a folder (give a folder of finished runs, "
                            "<experiment>/seed<S>, e.g. a study's policies/).")
        if ship:
            raise UserError("--adopt: only with --storage shared (the runs are read from this "
                            "machine's disk).")
        for t in tasks:
            if t.kind == "train":
                t.payload["adopt_dir"] = str(adopt / t.experiment / f"seed{t.seed}")
            elif t.kind == "adapt":  # replay: keep starts from the run folder, adopted or not
                t.payload["adopted_parent"] = str(adopt / t.experiment / f"seed{t.seed}")
    if ship and any(t.kind == "adapt" and t.payload.get("replay") == "keep" for t in tasks):
        raise UserError(f"{path}: key 'adaptation.replay': keep starts from the run's replay "
                        "buffers, which stay in the training worker's folder; with --storage "
                        "ship use replay: fresh, or --storage shared (the default).")
    # One driver per output folder: a second one would hand out the same tasks again, and two
    # trainings would resume one run folder at once.
    lock = hold_folder(out, "the study")
    try:
        return _run_locked(spec, path, tasks, out, work, backend, workers, address, ship,
                           progress)
    finally:
        release_folder(lock)


def _run_locked(spec, path: Path, tasks: list[Task], out: Path, work: Path, backend: str,
                workers: int | None, address: str | None, ship: bool,
                progress: bool) -> dict[str, Any]:
    from modbot.study.tables import write_tables

    done = read_tasks_journal(out, repair=True)
    _check_fingerprints(tasks, done, out)
    if not ship:
        work.mkdir(parents=True, exist_ok=True)
        if not (work / ".gitignore").exists():  # run folders hold replay buffers: not for git
            (work / ".gitignore").write_text("*\n")
    _record_study(spec, path, out, backend)
    started = time.monotonic()
    todo = [t for t in tasks if t.id not in done]
    failures: dict[str, str] = {}
    if todo:
        capped = None
        if workers is not None and workers > len(todo):  # a process per task at most
            capped, workers = workers, len(todo)
        runner = _make_backend(backend, workers, address, ship)
        header = (f"study {spec.name}: {len(todo)} of {len(tasks)} tasks to run on {backend} "
                  f"({runner_workers(runner, workers)}) → {out}"
                  + (f"; --workers {capped} capped at the {len(todo)} tasks to run" if capped
                     else ""))
        failures = execute_tasks(
            spec.name, tasks, done, out, runner, out / JOURNAL, header, ship=ship,
            progress=progress,
            # after every finished task: a study read mid-way is current
            on_done=lambda: write_tables(spec.name, tasks, done, out))
    rows = [done[t.id] for t in tasks if t.id in done]
    files = write_tables(spec.name, tasks, done, out)
    result = {"study": spec.name, "out": str(out), "tasks": len(tasks), "finished": len(rows),
              "ran_now": len(todo) - len(failures), "failed": sorted(failures),
              "wall_s": time.monotonic() - started, "files": files}
    if failures:
        lines = [f"  {tid}: {text.strip().splitlines()[-1]}" for tid, text in failures.items()]
        raise UserError(f"study {spec.name}: {len(failures)} tasks failed (full messages in "
                        f"{out / 'failures'}); the {len(rows)} finished ones are kept, and "
                        "running the study again retries the others:\n" + "\n".join(lines))
    return result


def execute_tasks(name: str, tasks: list[Task], done: dict[str, dict[str, Any]], out: Path,
                  runner, journal: Path, header: str, ship: bool = False, progress: bool = True,
                  on_done=lambda: None, record=lambda row: row, unit: str = "task"
                  ) -> dict[str, str]:
    """Run every task of `tasks` not in `done` on `runner` (the one executor of studies and
    fault sweeps): each in the order of `start_order` once the tasks it needs are done, each
    finished one appended to `journal` as `record(row)` (fsynced) and put in `done`; a failed
    one's message in `out/failures/`. Ctrl-C or SIGTERM stops the runner (training tasks save a
    checkpoint). Returns the failures (task id → message)."""
    todo = [t for t in tasks if t.id not in done]
    failures: dict[str, str] = {}
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), unit=unit, desc=name,
               disable=not (progress and sys.stderr.isatty()), dynamic_ncols=True)
    say = (lambda text: bar.write(text, file=sys.stderr)) if not bar.disable else (
        (lambda text: print(f"modbot: {text}", file=sys.stderr, flush=True)) if progress
        else (lambda text: None))
    say(header)
    previous = _stop_on_signals()
    try:
        _schedule(name, todo, {t.id: t for t in tasks}, done, failures, runner, out, journal,
                  ship, bar, say, on_done, record)
    except KeyboardInterrupt:
        say(f"{name}: stopping; running training tasks save a checkpoint (the same command "
            "resumes them)")
        runner.close(interrupted=True)
        bar.close()
        raise
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
    runner.close()
    bar.close()
    return failures


def _stop_on_signals() -> dict:
    """Ctrl-C, `kill` (SIGTERM) and `kill -INT` (which a shell's background job would otherwise
    ignore) all stop the driver the same way: KeyboardInterrupt, then runner.close(interrupted)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}

    def stop(signum, frame):
        raise KeyboardInterrupt

    return {s: signal.signal(s, stop) for s in (signal.SIGINT, signal.SIGTERM)}


def runner_workers(runner, workers) -> str:
    if runner.name == "local":
        return f"{len(runner.procs)} worker processes"
    return f"{int(runner.ray.cluster_resources().get('CPU', 0))} CPUs"


def _make_backend(name: str, workers: int | None, address: str | None, ship: bool):
    from modbot.study.backends import LocalBackend, RayBackend

    if name == "local":
        if address is not None:
            raise UserError("--address: only with --backend ray.")
        return LocalBackend(workers or os.cpu_count() or 1)
    if name == "ray":
        return RayBackend(workers, address, ship)
    raise UserError(f"--backend: unknown backend '{name}'. Valid: local, ray.")


def shipped_policies(task: Task, by_id: dict[str, Task]) -> list[str]:
    """The driver's policy folders a task needs on a worker without this disk (Ray --storage
    ship): its training run's copy, and a closed loop's library (its run's adaptations)."""
    keys = [] if task.needs is None else [by_id[task.needs].payload["policy_dir"]]
    if task.kind == "respond":
        keys += list(task.payload["library"])
    return keys


def _schedule(study: str, todo: list[Task], by_id: dict[str, Task],
              done: dict[str, dict[str, Any]], failures: dict[str, str], runner, out: Path,
              journal_path: Path, ship: bool, bar, say, on_done, record) -> None:
    """Submit every task whose training task is finished; as each task ends, journal it and
    submit the tasks that waited for it."""
    waiting = {t.id for t in todo}
    running: set[str] = set()

    def message(task: Task) -> dict[str, Any]:
        m = {"id": task.id, "kind": task.kind, "fingerprint": task.fingerprint,
             "payload": task.payload, "study": study, "ship": ship}
        if ship:
            m["policy_keys"] = shipped_policies(task, by_id)
        return m

    def submit_ready() -> None:
        # Hand out no more tasks than there are slots, so that the evaluations and sweep cells
        # of a finished run go before the next training run (a study cut short then holds
        # whole results), not behind every queued training.
        order = sorted(waiting, key=lambda t: start_order(by_id[t]))
        for tid in order:
            task = by_id[tid]
            needed = ([task.needs] if task.needs is not None else []) + list(task.after)
            failed = [n for n in needed if n in failures]
            if failed:
                waiting.discard(tid)
                failures[tid] = f"not run: {failed[0]} failed"
                bar.update(1)
                continue
            if len(running) >= runner.slots:
                continue
            if all(n in done for n in needed):
                for key in shipped_policies(task, by_id) if ship else ():
                    if not runner.has_policy(key):
                        from modbot.study.tasks import pack

                        runner.put_policy(key, pack(Path(key)))
                runner.submit(message(task))
                waiting.discard(tid)
                running.add(tid)

    submit_ready()
    journal = journal_path.open("a")
    try:
        while running:
            got = runner.next_result(timeout=1.0)
            if got is None:
                bar.set_postfix(running=len(running), failed=len(failures), refresh=False)
                continue
            tid, ok, payload = got
            running.discard(tid)
            if ok:
                if ship and payload["kind"] in ("train", "adapt"):  # its copy came as bytes
                    from modbot.study.tasks import unpack

                    data = payload["result"].pop("policy_files")
                    dest = Path(by_id[tid].payload["policy_dir"])
                    if dest.exists():
                        shutil.rmtree(dest)
                    unpack(data, dest)
                    runner.put_policy(str(dest), data)
                payload["backend"] = runner.name
                append_record(journal, record(payload))  # it survives a killed driver
                done[tid] = payload
                (out / "failures" / (safe_file_name(tid) + ".txt")).unlink(missing_ok=True)
                on_done()
                say(_message(payload))
            else:
                failures[tid] = payload
                (out / "failures").mkdir(exist_ok=True)
                write_atomic(out / "failures" / (safe_file_name(tid) + ".txt"), payload + "\n")
                say(f"FAILED {tid}: {payload.strip().splitlines()[-1]}")
            bar.update(1)
            submit_ready()
    finally:
        journal.close()


def _planned(out: Path, work: Path | None = None):
    """(spec, tasks) of the study whose output folder is `out`, from its recorded study file."""
    try:
        info = json.loads((out / "study.json").read_text())
    except (OSError, ValueError) as exc:
        raise UserError(f"{out} is not a study output folder (no readable study.json: {exc}); "
                        "run `modbot study run` first.") from None
    if not isinstance(info, dict):
        raise UserError(f"{out / 'study.json'}: not a study record (a JSON object); run "
                        "`modbot study run` again into a new folder.")
    copy = out / "study.yaml"
    if not copy.is_file():
        raise UserError(f"{out} is not a study output folder (no study.yaml, the copy of its "
                        "study file); run `modbot study run` first.")
    spec, _ = load_study(str(copy.resolve()))
    # Relative experiment and sweep files sit beside the original study file: plan beside it
    # where it still exists (recorded absolute), else beside the folder's copy. Never from a
    # path relative to the current folder, which could name another study.
    source = info.get("source")
    original = Path(source) if isinstance(source, str) and Path(source).is_absolute() else None
    path = original if original is not None and original.is_file() else copy.resolve()
    return spec, plan_study(spec, path, out, Path(work or out / "work"))


def refresh_tables(out: Path) -> list[str]:
    """Rewrite a study's tables from its journal (e.g. of a study still running or stopped)."""
    from modbot.study.tables import write_tables

    out = Path(out)
    spec, tasks = _planned(out)
    done = read_tasks_journal(out)
    finished = sum(t.id in done for t in tasks)
    if finished < _table_rows(out / "results.csv"):
        raise UserError(f"{out / 'results.csv'} holds {_table_rows(out / 'results.csv')} results, "
                        f"but the journal and the study's plan give only {finished}: the tables "
                        "are kept as they are (is this folder's study.yaml or journal not the one "
                        "that made them?).")
    return write_tables(spec.name, tasks, done, out)


def _table_rows(path: Path) -> int:
    try:
        with path.open() as f:
            return max(0, sum(1 for line in f if line.strip()) - 1)
    except (OSError, UnicodeDecodeError):
        return 0


def study_status(out: Path, work: Path | None = None) -> dict[str, Any]:
    """Where a study stands, from its folder (also while it runs): each training task's state
    (finished, training with its last evaluation, or waiting) and counts of the other tasks."""
    from modbot.study.tables import checked_result
    from modbot.train.runs import read_metrics

    out = Path(out)
    spec, tasks = _planned(out, work)
    done = read_tasks_journal(out)
    failed = {p.stem for p in (out / "failures").glob("*.txt")} if (out / "failures").is_dir() else set()
    runs = []
    for t in (t for t in tasks if t.kind == "train"):
        entry = {"task": t.id, "state": "waiting", "step": None, "success_rate": None,
                 "steps": t.payload["steps"]}
        if t.id in done:
            row = checked_result(spec.name, t, done[t.id], out / JOURNAL)
            entry.update(state="finished", step=row["steps"], success_rate=row["success_rate"])
        else:
            try:
                last = read_metrics(Path(t.payload["run_dir"]))[-1]
                entry.update(state="started", step=int(last["step"]),
                             success_rate=float(last["success_rate"]))
            except (UserError, IndexError, KeyError, ValueError):
                pass
            if safe_file_name(t.id) in failed:
                entry["state"] = "failed"
        runs.append(entry)
    counts = {kind: {"finished": sum(t.id in done for t in tasks if t.kind == kind),
                     "total": sum(t.kind == kind for t in tasks)}
              for kind in TASK_KINDS  # the first three always (scripts read them)
              if kind in TASK_KINDS[:3] or any(t.kind == kind for t in tasks)}
    return {"study": spec.name, "out": str(out), "runs": runs, "tasks": counts}


def status_text(r: dict[str, Any]) -> str:
    lines = [f"study {r['study']} ({r['out']}): "
             + ", ".join(f"{kind} {c['finished']}/{c['total']}" for kind, c in r["tasks"].items()
                         if c["total"])]
    for run in r["runs"]:
        where = "" if run["step"] is None else (
            f" at {run['step']:,}/{run['steps']:,} steps, last evaluation {run['success_rate']:.0%}")
        lines.append(f"  {run['state']:<9} {run['task']}{where}")
    return "\n".join(lines)
