"""CLI: `modbot <command>`. Each subcommand parses its flags, calls library code, and prints.

User errors (`modbot.errors.UserError`) print one paragraph to stderr and exit with code 2,
without a traceback. `--json` prints exactly one JSON object on stdout.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Callable

from modbot.cli import count_arg, seed_arg
from modbot.errors import UserError


def _emit(result: dict[str, Any], as_json: bool, text: Callable[[dict[str, Any]], str]) -> None:
    if as_json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        print(text(result))


# ----------------------------------------------------------------------------- robot show
def _robot_show(args: argparse.Namespace) -> None:
    from modbot.sim.report import robot_report
    from modbot.spec.robot import RobotSpec, load_robot_spec

    if args.urdf:
        spec = RobotSpec(name=Path(args.urdf).stem, urdf=args.urdf, q0=None)
    else:
        spec = load_robot_spec(args.robot)
    if args.urdf_out and not Path(args.urdf_out).expanduser().resolve().parent.is_dir():
        raise UserError(f"--urdf-out {args.urdf_out}: the folder it goes in does not exist.")
    report = robot_report(spec, states=args.states)
    if args.urdf_out:  # the robot as one URDF (an assembly's composed tree), for other tools
        from modbot.robot.assembly import to_urdf_xml
        from modbot.robot.chain import build_robot
        from modbot.files import write_atomic

        write_atomic(Path(args.urdf_out).expanduser(), to_urdf_xml(build_robot(spec).urdf))
    _emit(report, args.json, _robot_text)


def _robot_text(r: dict[str, Any]) -> str:
    lines = [f"robot '{r['name']}' from {r['urdf']}", "",
             f"  {'joint':<24} {'type':<10} {'lower':>8} {'upper':>8} {'vel':>7} {'effort':>7}"]
    for j in r["joints"]:
        lines.append(f"  {j['name']:<24} {j['type']:<10} {j['lower']:>8.3f} {j['upper']:>8.3f} "
                     f"{j['velocity']:>7.2f} {j['effort']:>7.1f}")
    if r["modules"]:
        lines += ["", f"  {'module':<20} {'kind':<5} {'mass [kg]':>9}  joints it carries / place"]
        for m in r["modules"]:
            where = f"before {m['before_joint']}" if m["before_joint"] else ", ".join(m["joints"])
            lines.append(f"  {m['slot'] + ' ' + m['name']:<20} {m['kind']:<5} {m['mass']:>9.3f}  "
                         f"{where}  ({m['file']})")
    c = r["dynamics_check"]
    lines += ["", f"  arm joints:     {', '.join(r['arm_joints'])}",
              f"  gripper joints: {', '.join(r['gripper_joints']) or '(none)'}",
              f"  hand (tip) link: {r['tip_link']}",
              f"  Pinocchio vs MuJoCo over {c['states']} random states: "
              f"max |ΔM| = {c['max_mass_matrix_error']:.2e}, "
              f"max |Δ(Cq̇+g)| = {c['max_bias_error']:.2e}"]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- env show
def _env_show(args: argparse.Namespace) -> None:
    from modbot.envs import make_env

    env = make_env(args.config)
    result = {
        "preset": env.spec_config.preset,
        "task": env.spec_config.task,
        "robot": env.robot.name,
        "observation": [{"name": s.name, "start": s.start, "stop": s.stop, "unit": s.unit}
                        for s in env.observation_slices],
        "observation_dim": int(env.observation_space.shape[0]),
        "action": [{"name": s.name, "start": s.start, "stop": s.stop}
                   for s in env.action_slices],
        "action_dim": int(env.action_space.shape[0]),
        "control_dt": env.control_dt,
        "episode_steps": env.episode_steps,
        "controller": env.spec_config.controller.law,
    }
    _emit(result, args.json, _env_text)


def _env_text(r: dict[str, Any]) -> str:
    lines = [f"preset '{r['preset']}': task {r['task']}, robot {r['robot']}, controller "
             f"{r['controller']}, {r['episode_steps']} steps of {r['control_dt'] * 1e3:.1f} ms",
             "", f"observation ({r['observation_dim']}):"]
    lines += [f"  [{s['start']:>2}:{s['stop']:<2}] {s['name']:<18} {s['unit']}"
              for s in r["observation"]]
    lines += ["", f"action ({r['action_dim']}):"]
    lines += [f"  [{s['start']:>2}] {s['name']}" for s in r["action"]]
    return "\n".join(lines)


# ----------------------------------------------------------------------------- simulate
def _simulate(args: argparse.Namespace) -> None:
    from modbot.envs import make_env
    from modbot.eval.rollout import simulate

    env = make_env(args.config)
    result = simulate(env, args.policy, args.episodes, args.seed, progress=not args.json)
    _emit(result, args.json, _simulate_text)


def _simulate_text(r: dict[str, Any]) -> str:
    lines = [f"policy '{r['policy']}' on preset '{r['preset']}': {len(r['episodes'])} episodes",
             f"  {'seed':>6} {'return':>9} {'success':>8} {'steps':>6}"]
    for e in r["episodes"]:
        lines.append(f"  {e['seed']:>6} {e['return']:>9.1f} {str(e['success']):>8} {e['steps']:>6}")
    lines.append(f"success rate {r['success_rate']:.0%}, mean return {r['mean_return']:.1f} "
                 f"± {r['std_return']:.1f}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="modbot", description="Fault-tolerance experiments on modular robots.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    robot = sub.add_parser("robot", help="inspect a robot").add_subparsers(
        dest="action", required=True, metavar="ACTION")
    show = robot.add_parser("show", help="joints, chain, gripper, Pinocchio vs MuJoCo check")
    show.add_argument("--urdf", help="a URDF file (default: the robot spec --robot)")
    show.add_argument("--urdf-out", metavar="FILE",
                      help="also write the robot as one URDF file (an assembly's composed tree)")
    show.add_argument("--robot", default="panda",
                      help="robot spec name in scenarios/robots/ or a YAML path (default: panda)")
    show.add_argument("--states", type=count_arg, default=100, help="random states for the check")
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=_robot_show)

    env = sub.add_parser("env", help="inspect an environment").add_subparsers(
        dest="action", required=True, metavar="ACTION")
    show = env.add_parser("show", help="observation and action layouts")
    show.add_argument("--config", default="default",
                      help="task preset name in scenarios/tasks/ or a YAML path (default: default)")
    show.add_argument("--json", action="store_true", help="print one JSON object")
    show.set_defaults(func=_env_show)

    sim = sub.add_parser("simulate", help="run a non-learning policy for a few episodes")
    sim.add_argument("--config", default="default", help="task preset or YAML path")
    sim.add_argument("--policy", required=True, choices=("scripted", "random", "zero"))
    sim.add_argument("--episodes", type=count_arg, default=10)
    sim.add_argument("--seed", type=seed_arg, default=0, help="episode i uses seed + i")
    sim.add_argument("--json", action="store_true", help="print one JSON object")
    sim.set_defaults(func=_simulate)

    from modbot.cli.bench_cmds import add_bench_commands
    from modbot.cli.diagnose_cmds import add_diagnose_commands
    from modbot.cli.fault_cmds import add_fault_commands
    from modbot.cli.study_cmds import add_study_commands
    from modbot.cli.train_cmds import add_train_commands

    add_train_commands(sub, _emit)
    add_fault_commands(sub, _emit)
    add_diagnose_commands(sub, _emit)
    add_study_commands(sub, _emit)
    add_bench_commands(sub, _emit)

    demo = sub.add_parser("demo", help="modbot's main job: the shipped grasp-and-lift policies "
                                       "(decentralized, centralized) and the scripted expert, "
                                       "nominal and under faults, with traces and a plot")
    demo.add_argument("--episodes", type=count_arg, default=20, help="per condition")
    demo.add_argument("--seed", type=seed_arg, default=0)
    demo.add_argument("--out", default="runs/demo", help="folder for the trace and the plot")
    demo.add_argument("--json", action="store_true", help="print one JSON object")
    demo.set_defaults(func=_demo)
    return parser


def _demo(args: argparse.Namespace) -> None:
    from pathlib import Path

    from modbot.demo import format_demo, run_demo

    _emit(run_demo(Path(args.out), args.episodes, args.seed), args.json, format_demo)


def main(argv: list[str] | None = None) -> int:
    from modbot.cli.bench_cmds import BENCHMARKS, run_benchmark

    argv = sys.argv[1:] if argv is None else list(argv)
    if len(argv) >= 2 and argv[0] == "bench" and argv[1] in BENCHMARKS:
        # A benchmark parses its own flags (--help included): hand it the rest untouched.
        args = argparse.Namespace(func=lambda _: run_benchmark(argv[1], argv[2:]))
    else:
        args = build_parser().parse_args(argv)
    try:
        code = args.func(args)
    except UserError as exc:
        print(f"modbot: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("modbot: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # e.g. `modbot faults list | head`
        sys.stderr.close()
        return 0
    except (FileExistsError, NotADirectoryError, IsADirectoryError, PermissionError) as exc:
        # A path the user named (an --out that is a plain file, a folder where a file goes, a
        # folder they may not write): theirs to fix, in one line, whichever command met it.
        where = exc.filename if exc.filename is not None else "a path"
        print(f"modbot: error: {where}: {exc.strerror or exc} (an output path must be a folder "
              "you can write, or not exist yet; an input, a file you can read)", file=sys.stderr)
        return 2
    return code if isinstance(code, int) else 0


def run() -> None:
    """Console-script entry point."""
    sys.exit(main())


if __name__ == "__main__":
    run()
