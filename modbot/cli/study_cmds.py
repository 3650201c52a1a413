"""CLI: `modbot study plan|run|status|report` (thin: parse, call library code, print)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from modbot.cli import count_arg


def _study_run(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.study.runner import run_study

    return run_study(args.study, Path(args.out) if args.out else None, backend=args.backend,
                     workers=args.workers, address=args.address,
                     work=Path(args.work) if args.work else None, storage=args.storage,
                     adopt=Path(args.adopt) if args.adopt else None, progress=not args.json)


def _study_run_text(r: dict[str, Any]) -> str:
    return (f"study {r['study']}: {r['finished']} of {r['tasks']} tasks finished "
            f"({r['ran_now']} run now, {r['wall_s'] / 60:.1f} min) in {r['out']}:\n  "
            + "\n  ".join(r["files"])
            + f"\nnext: modbot study report {r['out']}")


def _study_plan(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.study.plan import load_study, plan_study, start_order

    spec, path = load_study(args.study)
    out = Path(args.out or Path("runs") / "studies" / spec.name)
    tasks = plan_study(spec, path, out, out / "work")
    tasks.sort(key=start_order)  # the order the runner hands them out in
    return {"study": spec.name, "source": str(path),
            "tasks": [{"id": t.id, "kind": t.kind, "needs": t.needs,
                       **({"after": list(t.after)} if t.after else {}),
                       **({"steps": t.payload["steps"]} if t.kind in ("train", "adapt") else {})}
                      for t in tasks]}


def _plan_text(r: dict[str, Any]) -> str:
    from modbot.study.plan import TASK_KINDS

    kinds = [t["kind"] for t in r["tasks"]]
    lines = [f"study {r['study']} ({r['source']}): {len(kinds)} tasks: "
             + ", ".join(f"{kinds.count(k)} {k}" for k in TASK_KINDS
                         if k in kinds)]
    lines += ["training runs, in the order they start:"]
    lines += [f"  {t['id']} ({t['steps']:,} steps at most)" for t in r["tasks"]
              if t["kind"] == "train"]
    return "\n".join(lines)


def _study_status(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.study.runner import study_status

    return study_status(Path(args.folder), Path(args.work) if args.work else None)


def _status_text(r: dict[str, Any]) -> str:
    from modbot.study.runner import status_text

    return status_text(r)


def _study_report(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.study.report import write_report
    from modbot.study.runner import refresh_tables

    if (Path(args.folder) / "tasks.jsonl").is_file():  # the tables as the journal has it now
        refresh_tables(Path(args.folder))
    return write_report(Path(args.folder), Path(args.out) if args.out else None)


def _study_report_text(r: dict[str, Any]) -> str:
    return f"report of study {r['study']}:\n  " + "\n  ".join(r["files"])


def add_study_commands(sub, emit) -> None:
    study = sub.add_parser("study", help="experiments × seeds × faults as one resumable job "
                                         "(local process pool or Ray)").add_subparsers(
        dest="action", required=True, metavar="ACTION")
    run = study.add_parser("run", help="run (or resume) a study: every training run, "
                                       "evaluation and sweep cell is one task")
    run.add_argument("study", help="study name in scenarios/studies/ or a YAML path")
    run.add_argument("--backend", choices=("local", "ray"), default="local",
                     help="local: worker processes on this machine (default); ray: a Ray cluster")
    run.add_argument("--address", default=None,
                     help="Ray cluster address (e.g. 'auto' or ray://HOST:10001; default: a "
                          "private Ray instance on this machine, bound to 127.0.0.1)")
    run.add_argument("--workers", type=count_arg, default=None,
                     help="tasks at once on this machine (default: one per core)")
    run.add_argument("--out", default=None,
                     help="output folder (default: runs/studies/<name>): journal, tables, "
                          "small policy copies")
    run.add_argument("--work", default=None,
                     help="training run folders with replay buffers (default: <out>/work)")
    run.add_argument("--adopt", default=None, metavar="DIR",
                     help="finished runs to use instead of training (DIR/<experiment>/seed<S>, "
                          "e.g. a committed study's policies/): read, never written; a run there "
                          "of other settings is an error")
    run.add_argument("--storage", choices=("shared", "ship"), default="shared",
                     help="shared: workers write --out/--work directly (one filesystem); "
                          "ship (Ray only): workers train in their own scratch folder and the "
                          "policy copies travel back through Ray")
    run.add_argument("--json", action="store_true", help="print one JSON object")
    run.set_defaults(func=lambda a: emit(_study_run(a), a.json, _study_run_text))
    def command(name, help, target, target_help, run, text, options=()):
        """A subcommand on one study (name or folder), with its options and --json."""
        parser = study.add_parser(name, help=help)
        parser.add_argument(target, help=target_help)
        for flag, flag_help in options:
            parser.add_argument(flag, default=None, help=flag_help)
        parser.add_argument("--json", action="store_true", help="print one JSON object")
        parser.set_defaults(func=lambda a: emit(run(a), a.json, text))

    command("plan", "the tasks a study would run (checks it; runs nothing)", "study",
            "study name in scenarios/studies/ or a YAML path", _study_plan, _plan_text,
            [("--out", "as for `run` (default: runs/studies/<name>)")])
    command("status", "where a study stands (also while it runs)", "folder",
            "the study's output folder", _study_status, _status_text,
            [("--work", "its --work folder, if not <folder>/work")])
    command("report", "Markdown report and plots of a study's results", "folder",
            "the study's output folder", _study_report, _study_report_text,
            [("--out", "where to write it (default: the folder)")])
