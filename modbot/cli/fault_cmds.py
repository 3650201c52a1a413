"""CLI: `modbot faults list|sweep`, `modbot adapt`, `modbot record` (thin: parse, call library
code, print)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from modbot.cli.train_cmds import ci_text
from modbot.cli import count_arg, file_out_arg, seed_arg
from modbot.errors import UserError
from modbot.spec.responses import RESPONSES


def _faults_list(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.base import describe
    from modbot.faults.library import FAULTS

    return {"faults": [describe(cls) for cls in FAULTS.values()]}


def _faults_text(r: dict[str, Any]) -> str:
    lines = []
    for f in r["faults"]:
        params = ", ".join(p["name"] + ("" if p["required"] else f"={p['default']}")
                           for p in f["parameters"])
        lines.append(f"{f['name']:<20} {f['description']}\n{'':<20} parameters: {params}")
    return "\n".join(lines)


def _faults_sweep(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.sweep import load_sweep
    from modbot.study.sweep import run_sweep

    policies = list(args.run_dirs) + (["scripted"] if args.policy == "scripted" else [])
    if not policies:
        raise UserError("modbot faults sweep: give RUN_DIRs and/or --policy scripted.")
    if args.workers < 1:
        raise UserError(f"--workers must be at least 1, got {args.workers}.")
    spec, source = load_sweep(args.sweep)
    out = Path(args.out or f"runs/sweeps/{spec.name}")
    absolute = lambda path: None if path is None else str(Path(path).resolve())  # noqa: E731
    rows = run_sweep(spec, policies, out, args.workers, progress=not args.json,
                     trace_cells=tuple(args.trace or ()), respond=args.respond,
                     library=absolute(args.library), calibration=absolute(args.calibration),
                     source=source)
    files = ["results.csv", "results.md", "degradation.png", "heatmap.png"]
    if (out / "results_by_experiment.csv").is_file():  # several seeds of one experiment
        files.insert(2, "results_by_experiment.csv")
    return {"out": str(out), "cells": len(rows), "policies": sorted({r["policy"] for r in rows}),
            "files": [str(out / f) for f in files]}


def _sweep_text(r: dict[str, Any]) -> str:
    return (f"{r['cells']} cells for {', '.join(r['policies'])} in {r['out']}:\n  "
            + "\n  ".join(r["files"]))


def _adapt(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.adapt import adapt

    for flag in ("steps", "evaluate_every", "eval_episodes"):
        value = getattr(args, flag)
        if value is not None and value < 1:
            raise UserError(f"--{flag.replace('_', '-')} must be at least 1, got {value}.")
    return adapt(Path(args.run_dir), args.faults, args.steps, args.agents,
                 Path(args.out) if args.out else None, progress=not args.json,
                 evaluate_every=args.evaluate_every, eval_episodes=args.eval_episodes,
                 replay=args.replay, demonstrations=args.demonstrations, robot=args.robot)


def _adapt_text(r: dict[str, Any]) -> str:
    ev = r["final_evaluation"]
    return (f"adapted {', '.join(r['trained'])} (frozen: {', '.join(r['frozen']) or 'none'}) "
            f"under {' and '.join(x for x in (r['faults'], r.get('robot')) if x)} for "
            f"{r['steps']} steps in {r['run_dir']}\n"
            f"success rate under the fault: {ev['success_rate']:.0%} "
            f"(95 % CI {ci_text(ev)})")


def viewer_command(rrd: str) -> list[str]:
    """The local Rerun viewer on `rrd`, its server listening on 127.0.0.1 only."""
    return [sys.executable, "-m", "rerun", "--bind", "127.0.0.1", rrd]


def _record(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.api import record
    from modbot.faults.evaluate import policy_from_cli

    policy = policy_from_cli(args.run_dir, args.policy, args.config, "record")
    result = record(policy, Path(args.out), args.faults, args.episodes, args.seed,
                    args.calibration)
    if args.open:
        import subprocess

        # The viewer also starts a gRPC server (0.0.0.0 by default): bind it to this machine.
        subprocess.Popen(viewer_command(args.out))
    return result


def _record_text(r: dict[str, Any]) -> str:
    wins = sum(e["success"] for e in r["episodes"])
    return (f"recorded {len(r['episodes'])} episodes of {r['policy']}"
            + (f" under {r['faults']}" if r["faults"] else "")
            + f" ({wins} successes) to {r['out']}\nopen it with: tools/venv.sh rerun {r['out']}")


def _faults_compare(args) -> dict:
    """Per cell, the difference in success of --a and --b on the same episode seeds, with a
    95 % bootstrap interval over training seeds and episodes (modbot/faults/compare.py)."""
    import dataclasses
    import sys
    from pathlib import Path

    from modbot.errors import UserError
    from modbot.faults.compare import compare, comparison_table
    from modbot.files import read_journal
    from modbot.files import write_atomic

    path = Path(args.sweep) / "cells.jsonl"
    if not path.is_file():
        raise UserError(f"{args.sweep} has no cells.jsonl (is it a sweep's output folder?)")
    rows = read_journal(path, repair=False)  # decoding errors name the file and line
    cells, overall = compare(rows, args.a, args.b, args.draws)
    table = comparison_table(cells, overall, args.a, args.b)
    if args.out:
        command = "modbot " + " ".join(sys.argv[1:])
        write_atomic(Path(args.out), f"{table}\n\nMade by: `{command}`\n")
    return {"a": args.a, "b": args.b, "table": table,
            "overall": dataclasses.asdict(overall), "cells": [dataclasses.asdict(c) for c in cells]}


def add_fault_commands(sub, emit) -> None:
    rec = sub.add_parser("record", help="record episodes as a Rerun trace (.rrd)")
    rec.add_argument("run_dir", nargs="?", help="a run folder of modbot train")
    rec.add_argument("--policy", choices=("scripted",), help="record the scripted expert")
    rec.add_argument("--config", default=None, help="task preset for --policy scripted")
    rec.add_argument("--faults", help="fault scenario name or YAML path")
    rec.add_argument("--calibration", help="a file of modbot diagnose calibrate: the residual "
                                           "panels show its thresholds, the log its detection")
    rec.add_argument("--episodes", type=count_arg, default=1)
    rec.add_argument("--seed", type=seed_arg, default=0)
    rec.add_argument("--out", required=True, type=file_out_arg, help="the .rrd file to write")
    rec.add_argument("--open", action="store_true", help="open the local Rerun viewer on it")
    rec.add_argument("--json", action="store_true", help="print one JSON object")
    rec.set_defaults(func=lambda a: emit(_record(a), a.json, _record_text))

    ad = sub.add_parser("adapt", help="fine-tune a trained run under a fault scenario")
    ad.add_argument("run_dir")
    ad.add_argument("--faults", help="fault scenario name or YAML path")
    ad.add_argument("--robot", help="another assembly of the run's robot (a robot file: a "
                                    "reconfiguration, docs/modules.md); with --agents affected, "
                                    "the agents of the joints in or after the changed module")
    ad.add_argument("--steps", type=count_arg, required=True)
    ad.add_argument("--agents", choices=("affected", "all"), default="affected",
                    help="train only the agents whose cluster holds a faulty DoF, or all")
    ad.add_argument("--evaluate-every", type=count_arg, metavar="STEPS",
                    help="steps between evaluations under the fault (default: the run's, ≥ 5 points)")
    ad.add_argument("--eval-episodes", type=count_arg, metavar="N",
                    help="episodes per evaluation (default: the run's)")
    ad.add_argument("--replay", choices=("fresh", "keep"), default="fresh",
                    help="start from empty replay buffers, or keep the run's (its latest "
                         "checkpoint's) and add the fault's transitions to them")
    ad.add_argument("--demonstrations", choices=("none", "nominal", "faulted"), default="none",
                    help="the run's scripted-expert demonstrations: none, recorded in the "
                         "nominal env, or recorded under the fault")
    ad.add_argument("--out", help="run folder (default beside RUN_DIR)")
    ad.add_argument("--json", action="store_true", help="print one JSON object")
    ad.set_defaults(func=lambda a: emit(_adapt(a), a.json, _adapt_text))

    faults = sub.add_parser("faults", help="fault injection").add_subparsers(
        dest="action", required=True, metavar="ACTION")
    flist = faults.add_parser("list", help="the registered fault types and their parameters")
    flist.add_argument("--json", action="store_true", help="print one JSON object")
    flist.set_defaults(func=lambda a: emit(_faults_list(a), a.json, _faults_text))
    sweep = faults.add_parser("sweep", help="grid of fault × joint × severity × policy")
    sweep.add_argument("run_dirs", nargs="*", help="run folders of modbot train")
    sweep.add_argument("--policy", choices=("scripted",), help="also sweep the scripted expert")
    sweep.add_argument("--sweep", default="default", help="sweep (scenarios/sweeps/) or YAML path")
    sweep.add_argument("--workers", type=count_arg, default=1, help="parallel processes")
    sweep.add_argument("--out", help="output folder (default runs/sweeps/<name>); rerun the "
                                     "same command to resume")
    sweep.add_argument("--trace", action="append", metavar="CELL",
                       help="also record this cell's first episode as a Rerun trace (the cell "
                            "key as in results.csv, e.g. 'locked_joint @ panda_joint6'); repeatable")
    sweep.add_argument("--respond", choices=RESPONSES, default="none",
                       help="each run's closed loop, as `modbot evaluate --respond`: rows "
                            "labelled '<run> (<respond>)' beside the others in --out")
    sweep.add_argument("--library", help="policy library of `modbot diagnose library` "
                                         "(for --respond oracle|oracle-late|diagnosed)")
    sweep.add_argument("--calibration", help="thresholds of `modbot diagnose calibrate` "
                                             "(for --respond diagnosed)")
    sweep.add_argument("--json", action="store_true", help="print one JSON object")
    sweep.set_defaults(func=lambda a: emit(_faults_sweep(a), a.json, _sweep_text))
    fcmp = faults.add_parser("compare", help="paired comparison of two experiments over a "
                                             "sweep's cells (bootstrap over training seeds)")
    fcmp.add_argument("sweep", help="a sweep's output folder (with cells.jsonl)")
    fcmp.add_argument("--a", required=True, help="experiment name (as in results.csv)")
    fcmp.add_argument("--b", required=True, help="the other experiment")
    fcmp.add_argument("--draws", type=count_arg, default=10_000, help="bootstrap draws")
    fcmp.add_argument("--out", type=file_out_arg, help="also write the table here (Markdown)")
    fcmp.add_argument("--json", action="store_true", help="print one JSON object")
    fcmp.set_defaults(func=lambda a: emit(_faults_compare(a), a.json, lambda r: r["table"]))
