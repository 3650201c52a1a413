"""CLI: `modbot diagnose calibrate|bench` (thin: parse, call modbot.faults.diagnosis*, print)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from modbot.cli import count_arg, file_out_arg, folder_out_arg, seed_arg
from modbot.errors import UserError
from modbot.spec.contact import CONTACT_MODELS, LIFTED_CONTACTS


def _policy(args: argparse.Namespace):
    from modbot.faults.evaluate import policy_from_cli

    return policy_from_cli(args.run_dir, args.policy, args.config, "diagnose")


def _calibrate(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.diagnosis import save_calibration
    from modbot.faults.diagnosis_bench import calibrate

    if args.margin <= 0:
        raise UserError(f"--margin must be positive, got {args.margin}.")
    policy = _policy(args)
    cal = calibrate(policy, args.episodes, args.seed, args.margin, progress=not args.json,
                    contact=args.contact, stalls=args.stalls, lifted=args.lifted)
    out = Path(args.out)
    save_calibration(cal, out)
    return {"out": str(out), **cal.model_dump()}


def _calibrate_text(r: dict[str, Any]) -> str:
    fmt = lambda xs: ", ".join(f"{x:.2f}" for x in xs)  # noqa: E731
    return (f"calibrated on {r['episodes']} nominal episodes of '{r['policy']}' (preset "
            f"'{r['preset']}', robot '{r['robot']}') → {r['out']}\n"
            f"  contact model: {r['contact']} (near the table and holding, r less "
            + {"force": "any force at the grip point",
               "force-torsion": "any force at the grip point, and while holding a moment "
                                "about the vertical"}.get(r["contact"],
                                                         "a vertical force while holding")
            + ")" + {"weight": ", carrying: r less the held object's weight alone",
                     "weight-if-stopped": ", carrying: as near it, and where a joint has just "
                                          "stopped also r less the held object's weight "
                                          "alone"}.get(r.get("lifted"), "") + "\n"
            + (f"  thresholds, gripper open, {r['near_height']:.2f} m above the table or "
               f"higher [N·m]: {fmt(r['thresholds_far'])}\n" if r.get("thresholds_far") else "")
            + f"  thresholds, gripper open{' near it' if r.get('thresholds_far') else ''} "
            f"[N·m]: {fmt(r['thresholds_free'])}\n"
            + f"  thresholds, gripper closed{' near it' if r.get('thresholds_lifted') else ''} "
            f"[N·m]: {fmt(r['thresholds_holding'])}\n"
            + (f"  thresholds, gripper closed, {r['near_height']:.2f} m above the table or "
               f"higher [N·m]: {fmt(r['thresholds_lifted'])}\n"
               if r.get("thresholds_lifted") else "")
            + (f"  thresholds, gripper closed and lifted, r less the weight alone, where a "
               f"joint has just stopped [N·m]: {fmt(r['thresholds_lifted_weight'])}\n"
               if r.get("thresholds_lifted_weight") else "")
            + f"  most downward grip force seen [N]: open {r['force_floor_free']:.2f}, "
            f"closed {r['force_floor_holding']:.2f}"
            + (f", closed and lifted {r['force_floor_lifted']:.2f}"
               if r.get("force_floor_lifted") is not None else "")
            + ("" if r.get("stall_steps") is None else "\n  longest stall per joint "
               f"[control steps]: {', '.join(str(v) for v in r['stall_steps'])}"))


def _bench(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.diagnosis import REFINE_STEPS, load_calibration
    from modbot.faults.diagnosis_bench import _partition, bench, default_cells, write_json
    from modbot.faults.scenario import load_scenario

    policy = _policy(args)
    env = policy.env.unwrapped
    cal = load_calibration(args.calibration, env, _partition(policy))
    if args.nominal_only:  # false alarms alone, over many episodes
        if args.faults:
            raise UserError("diagnose bench: --nominal-only runs no fault; drop --faults.")
        cells = [{"name": "nominal", "faults": []}]
    elif args.faults:
        scenario = load_scenario(args.faults, env)
        cells = [{"name": "nominal", "faults": []},
                 {"name": scenario.name, "faults": [f.model_dump() for f in scenario.faults]}]
    else:
        cells = default_cells(env)
    result = bench(policy, cal, cells, args.episodes, args.seed, progress=not args.json,
                   lasting=args.lasting, defer_steps=args.defer_steps,
                   refine_steps=args.refine_steps or REFINE_STEPS)
    if not args.per_episode:
        for cell in result["cells"]:
            cell.pop("episodes", None)
    if args.out:
        write_json(Path(args.out), result)
        result["out"] = args.out
    return result


def add_diagnose_commands(sub, emit) -> None:
    from modbot.faults.diagnosis_bench import format_bench

    diag = sub.add_parser("diagnose", help="fault diagnosis from the momentum observer").\
        add_subparsers(dest="action", required=True, metavar="ACTION")
    for name, help_text in (("calibrate", "thresholds from nominal episodes of a policy"),
                            ("bench", "detection, isolation and identification over a fault "
                                      "grid (or one scenario)")):
        p = diag.add_parser(name, help=help_text)
        p.add_argument("run_dir", nargs="?", help="a run folder of modbot train")
        p.add_argument("--policy", choices=("scripted",), help="the scripted expert instead")
        p.add_argument("--config", default="learn",
                       help="task preset for --policy scripted (default: learn)")
        p.add_argument("--episodes", type=count_arg, default=50,
                       help="nominal episodes (calibrate) or episodes per cell (bench)")
        p.add_argument("--json", action="store_true", help="print one JSON object")
        if name == "calibrate":
            p.add_argument("--seed", type=seed_arg, default=10_000,
                           help="first episode seed (default 10000: apart from evaluations)")
            p.add_argument("--margin", type=float, default=0.5,
                           help="thresholds = (1 + margin) × the largest nominal residual "
                                "+ 0.2 N·m")
            p.add_argument("--contact", choices=CONTACT_MODELS,
                           default="force",
                           help="what is taken out of the residual near the table and while "
                                "holding: any force at the grip point (default), that and, "
                                "holding, a moment about the vertical (force-torsion: a cube "
                                "pressed on the table), or only a vertical force while "
                                "holding (docs/diagnosis.md)")
            p.add_argument("--lifted", choices=LIFTED_CONTACTS, default="weight-if-stopped",
                           help="under a force model, what is taken out while the closed hand "
                                "carries its object above the table: any force at the grip "
                                "point, and where a joint has just stopped also the "
                                "object's weight alone (weight-if-stopped, the default since "
                                "the twenty-second session: a learned policy's locked elbow "
                                "at mid-episode found sooner, the same false alarms), any "
                                "force only (force, the default before), or the weight alone "
                                "everywhere (weight: more false alarms in high lifts); "
                                "docs/diagnosis.md §2-§3")
            p.add_argument("--stalls", action="store_true",
                           help="also record how long each joint stands still against its "
                                "velocity reference; a longer stall is then a locked joint "
                                "(finds a learned policy's gently moved locked joints; a "
                                "table-pressing expert's blocked joints look like locks: "
                                "docs/diagnosis.md §2)")
            p.add_argument("--out", required=True, type=file_out_arg,
                           help="the calibration file to write (.json)")
            p.set_defaults(func=lambda a: emit(_calibrate(a), a.json, _calibrate_text))
        else:
            p.add_argument("--calibration", required=True, help="a file of modbot diagnose "
                                                                "calibrate")
            p.add_argument("--faults", help="one fault scenario (name or YAML) instead of the "
                                            "grid")
            p.add_argument("--seed", type=seed_arg, default=0)
            p.add_argument("--out", type=file_out_arg,
                           help="also write the result as JSON (with --per-episode: its "
                                "per-episode records too)")
            p.add_argument("--lasting", action="store_true",
                           help="also alarm when the mean over the calibration's window passes "
                                "its (lower) threshold: earlier detection of small lasting "
                                "faults, worse isolation under contact")
            p.add_argument("--defer-steps", type=int, default=0, metavar="N",
                           help="after an alarm, wait up to N control steps for one hypothesis "
                                "to explain the residual before isolating (default 0)")
            p.add_argument("--refine-steps", type=count_arg, default=None, metavar="N",
                           help="control steps after the isolation over which a motor's k is "
                                "refitted (default: the diagnoser's, 5)")
            p.add_argument("--nominal-only", action="store_true",
                           help="only the nominal cell: false alarms over --episodes nominal "
                                "episodes (a rate of 1 %% needs hundreds to resolve)")
            p.add_argument("--per-episode", action="store_true",
                           help="keep the per-episode records in the printed JSON and "
                                "the --out file")
            p.set_defaults(func=lambda a: emit(_bench(a), a.json, format_bench))
    add_library_command(diag, emit)
    add_tradeoff_command(diag, emit)


def _library(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.respond import build_library

    runs = [Path(r) for r in args.adapt_runs]
    library = build_library(runs, Path(args.out))
    return {"out": args.out, **library.model_dump()}


def _library_text(r: dict[str, Any]) -> str:
    lines = [f"{len(r['entries'])} adapted policies → {r['out']}"]
    lines += [f"  {e['fault_class']:<15} {str(e['joint']):<14} agents {', '.join(e['agents'])}: "
              f"{e['run']} (parent {e['parent']})" for e in r["entries"]]
    return "\n".join(lines)


def _tradeoff(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.faults.diagnosis import load_calibration
    from modbot.faults.diagnosis_bench import (_partition, default_cells, plot_tradeoff,
                                               tradeoff, write_json)

    if not args.margins or min(args.margins) < 0:
        raise UserError(f"--margins needs numbers ≥ 0, got {args.margins}.")
    policy = _policy(args)
    cal = load_calibration(args.calibration, policy.env.unwrapped, _partition(policy))
    result = tradeoff(policy, cal, sorted(args.margins), default_cells(policy.env.unwrapped),
                      args.episodes, args.seed, progress=not args.json)
    out = Path(args.out)
    write_json(out / "tradeoff.json", result)
    plot_tradeoff(result, out / "tradeoff.png")
    return {**result, "files": [str(out / "tradeoff.json"), str(out / "tradeoff.png")]}


def _tradeoff_text(r: dict[str, Any]) -> str:
    lines = [f"thresholds against false alarms, policy '{r['policy']}':"]
    for p in r["points"]:
        lines.append(f"  margin {p['margin']:<5g} false alarms {p['false_alarm_rate']:.0%}, "
                     f"detected within 2 steps {p['detected_within_2_steps_rate'] or 0:.0%}, "
                     f"median delay {p['median_delay_steps']}, correct joint "
                     f"{p['isolation_accuracy'] or 0:.0%}")
    return "\n".join(lines + ["  " + f for f in r["files"]])


def add_tradeoff_command(diag, emit) -> None:
    p = diag.add_parser("tradeoff", help="false alarms against detection delay over threshold "
                                         "margins (the benchmark grid per margin, a plot)")
    p.add_argument("run_dir", nargs="?", help="a run folder of modbot train")
    p.add_argument("--policy", choices=("scripted",), help="the scripted expert instead")
    p.add_argument("--config", default="learn", help="task preset for --policy scripted")
    p.add_argument("--calibration", required=True, help="a file of modbot diagnose calibrate")
    p.add_argument("--margins", type=float, nargs="+", default=[0.0, 0.25, 0.5, 1.0, 2.0])
    p.add_argument("--episodes", type=count_arg, default=20, help="episodes per cell")
    p.add_argument("--seed", type=seed_arg, default=0)
    p.add_argument("--out", required=True, type=folder_out_arg,
                   help="folder for tradeoff.json and tradeoff.png")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=lambda a: emit(_tradeoff(a), a.json, _tradeoff_text))


def add_library_command(diag, emit) -> None:
    p = diag.add_parser("library", help="a policy library from `modbot adapt` runs, for "
                                        "`modbot evaluate --respond`")
    p.add_argument("adapt_runs", nargs="+", help="run folders written by modbot adapt")
    p.add_argument("--out", required=True, type=file_out_arg,
                   help="the library file to write (.json)")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=lambda a: emit(_library(a), a.json, _library_text))
