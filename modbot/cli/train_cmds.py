"""CLI: `modbot train`, `modbot evaluate`, `modbot plot` (thin: parse, call library code, print)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from modbot.cli import count_arg, file_out_arg, seed_arg
from modbot.errors import UserError
from modbot.spec.responses import RESPONSES


def _train(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.spec.experiment import load_experiment_spec

    overrides: dict[str, Any] = {}
    if args.seed is not None:
        overrides["seed"] = args.seed
    if args.steps is not None:
        overrides.setdefault("train", {})["steps"] = args.steps
    spec, _ = load_experiment_spec(args.experiment, overrides)
    if not args.resume:  # a resume rebuilds the run from its own config.yaml
        from modbot.train.algorithms import check_hyperparameters

        check_hyperparameters(spec)
    # Only now torch and SB3 (seconds of imports): a bad YAML file is refused without them.
    from modbot.faults.randomized import train_run_with_faults as train_run
    from modbot.train.trainer import TrainingInterrupted
    out = Path(args.out) if args.out else Path("runs") / spec.name / f"seed{spec.seed}"
    try:
        return train_run(spec, out, resume=args.resume, progress=not args.json)
    except TrainingInterrupted as exc:
        print(f"modbot: {exc}", file=sys.stderr)
        raise SystemExit(130) from None


def _export(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.api import export

    return export(args.run_dir, args.format, args.out)


def _export_text(r: dict[str, Any]) -> str:
    if r.get("format") == "sb3":
        critics = "".join(f"\n  {name}: critics {what}" for name, what in r["critics"].items())
        return (f"exported {r['policy']} as Stable-Baselines3 zips (SAC.load opens them; model "
                f"inputs in export.json, usage in README.md):\n  " + "\n  ".join(r["files"])
                + critics)
    return (f"exported {r['policy']} as ONNX (inputs: observation [{r['observation']}], "
            f"previous_action [{len(r['actions'])}]):\n  " + "\n  ".join(r["files"]))


def ci_text(figures: dict[str, Any]) -> str:
    """`success_ci95` as "low–high" percentages."""
    low, high = figures["success_ci95"]
    return f"{low:.0%}–{high:.0%}"


def _train_text(r: dict[str, Any]) -> str:
    ev = r["final_evaluation"]
    if ev is None:  # a resumed run already at its budget: nothing was trained
        return f"{r['run_dir']} is already at {r['steps']} steps: nothing to train"
    return (f"trained {r['steps']} steps ({r['episodes']} episodes) in {r['run_dir']}\n"
            f"final evaluation: success rate {ev['success_rate']:.0%} "
            f"(95 % CI {ci_text(ev)}), "
            f"mean return {ev['mean_return']:.1f}")


def _evaluate(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.api import evaluate, load_policy
    from modbot.faults.evaluate import policy_from_cli

    if args.episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {args.episodes}.")
    if args.respond is not None:
        from modbot.faults.respond import evaluate_response

        if args.run_dir is None or args.faults is None:
            raise UserError("--respond needs a RUN_DIR and --faults (it responds to a fault of "
                            "a trained run).")
        result = evaluate_response(args.run_dir, args.faults, args.respond, args.episodes,
                                   args.seed, args.library, args.calibration,
                                   progress=not args.json)
        return {"experiment": Path(args.run_dir).name, **result}
    if args.run_dir is not None and args.policy is None and args.faults is None:
        policy = load_policy(args.run_dir)
        result = evaluate(policy, None, args.episodes, args.seed)
        return {"run_dir": args.run_dir, "experiment": policy.label, **result}
    policy = policy_from_cli(args.run_dir, args.policy, args.config, "evaluate")
    result = evaluate(policy, args.faults, args.episodes, args.seed, progress=not args.json)
    return {"run_dir": args.run_dir, "experiment": policy.label, **result}


def _pct(x):
    return "–" if x is None else f"{x:.0%}"


def _num(x, unit=""):
    return "–" if x is None else f"{x:.3g}{unit}"


def _evaluate_text(r: dict[str, Any]) -> str:
    lines = [f"{r['experiment']}: {len(r['episodes'])} episodes"
             + (f" under faults {r['faults']}" if r.get("faults") else "")]
    if "nominal" in r:
        lines.append(f"  {'condition':<10} {'success':>8} {'95 % CI':>12} {'return':>8} "
                     f"{'lift [m]':>9} {'grasp at':>9} {'recovery':>9} {'max |Δq̇|':>10}")
        for label in ("nominal", "faulted"):
            if label in r:
                s = r[label]
                ci = ci_text(s)
                lines.append(f"  {label:<10} {_pct(s['success_rate']):>8} {ci:>12} "
                             f"{s['mean_return']:>8.1f} {s['lift_height']:>9.3f} "
                             f"{_num(s['time_to_grasp']):>9} {_num(s['recovery_time']):>9} "
                             f"{s['max_tracking_error']:>10.3f}")
    else:
        lines.append(f"success rate {r['success_rate']:.0%} (95 % CI {ci_text(r)}), "
                     f"mean return {r['mean_return']:.1f}")
    if r.get("respond"):
        lines.append(f"  response '{r['respond']}': switched in {r['switched_episodes']} of "
                     f"{len(r['episodes'])} episodes")
        lines += [f"  warning: {w}" for w in r.get("warnings", [])]
    for agent, figures in r.get("agents", {}).items():
        lines.append(f"  agent {agent}: mean |action| {figures['mean_abs_action']:.3f}")
    return "\n".join(lines)


def _plot(args: argparse.Namespace) -> dict[str, Any]:
    from modbot.train.plots import plot_runs

    groups = plot_runs([Path(p) for p in args.run_dirs], Path(args.out), args.title)
    return {"out": args.out, "experiments": groups}


def _plot_text(r: dict[str, Any]) -> str:
    parts = ", ".join(f"{k} ({v} runs)" for k, v in r["experiments"].items())
    return f"wrote {r['out']}: {parts}"


def add_train_commands(sub, emit) -> None:
    train = sub.add_parser("train", help="train the agents of an experiment")
    train.add_argument("experiment", help="experiment YAML (scenarios/experiments/...) or name")
    train.add_argument("--steps", type=count_arg, help="env steps (overrides train.steps)")
    train.add_argument("--seed", type=seed_arg, help="overrides the experiment's seed")
    train.add_argument("--out", help="run folder (default runs/<name>/seed<seed>)")
    train.add_argument("--resume", action="store_true", help="continue from the last checkpoint")
    train.add_argument("--json", action="store_true", help="print one JSON object")
    train.set_defaults(func=lambda a: emit(_train(a), a.json, _train_text))

    ev = sub.add_parser("evaluate", help="evaluate a trained run or the scripted expert, "
                                        "optionally under faults")
    ev.add_argument("run_dir", nargs="?", help="a run folder of modbot train")
    ev.add_argument("--policy", choices=("scripted",), help="evaluate the scripted expert instead")
    ev.add_argument("--config", default=None, help="task preset for --policy scripted")
    ev.add_argument("--faults", help="fault scenario (scenarios/faults/) name or YAML path")
    ev.add_argument("--episodes", type=count_arg, default=20)
    ev.add_argument("--seed", type=seed_arg, default=2_000_000,
                    help="episode i uses seed + i (default 2000000: apart from the 1000000 + i "
                         "of in-training evaluations, which select checkpoints)")
    ev.add_argument("--respond", choices=RESPONSES,
                    help="the closed loop (docs/diagnosis.md): at the fault (oracle), one "
                         "control step after it (oracle-late: the first step a detector could "
                         "act) or at its detection (diagnosed) the affected agent switches to "
                         "its adapted policy from --library")
    ev.add_argument("--library", help="policy library of adapted runs (modbot diagnose library)")
    ev.add_argument("--calibration", help="diagnosis calibration (modbot diagnose calibrate), "
                                          "for --respond diagnosed")
    ev.add_argument("--json", action="store_true", help="print one JSON object")
    ev.set_defaults(func=lambda a: emit(_evaluate(a), a.json, _evaluate_text))

    export = sub.add_parser("export", help="a trained run's policy as ONNX (normalizer folded "
                                           "in) or as Stable-Baselines3 zips")
    export.add_argument("run_dir")
    export.add_argument("--format", choices=("onnx", "sb3"), default="onnx",
                        help="onnx: <agent>.onnx and policy.onnx; sb3: <agent>.zip per SAC "
                             "agent that SB3's SAC.load opens, with export.json and README.md")
    export.add_argument("--out", help="output folder (default RUN_DIR/export, or "
                                      "RUN_DIR/export-sb3 for --format sb3)")
    export.add_argument("--json", action="store_true", help="print one JSON object")
    export.set_defaults(func=lambda a: emit(_export(a), a.json, _export_text))

    plot = sub.add_parser("plot", help="learning curves of run folders (mean ± std over seeds)")
    plot.add_argument("run_dirs", nargs="+")
    plot.add_argument("--out", required=True, type=file_out_arg, help="PNG file")
    plot.add_argument("--title")
    plot.add_argument("--json", action="store_true", help="print one JSON object")
    plot.set_defaults(func=lambda a: emit(_plot(a), a.json, _plot_text))
