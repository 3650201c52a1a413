"""`modbot bench <name>`: the benchmarks of docs/benchmarks.md. `bench env` parses its flags
here; every other benchmark is a module of modbot/bench/ with its own flags (`modbot bench NAME
--help`), run in this process, so that a benchmark is a command like any other rather than a
script one has to find."""

from __future__ import annotations

import argparse
import importlib

from modbot.cli import count_arg

# name → (module of modbot/bench/, one line for `modbot bench --help`)
BENCHMARKS: dict[str, tuple[str, str]] = {
    "train": ("train_bench", "partitioned env vs plain env, the runner vs SB3, faithful SAC"),
    "updates": ("updates_bench", "SAC gradient steps: SB3's SAC against modbot's update"),
    "throughput": ("throughput_bench", "training steps per second against another checkout"),
    "learn": ("learn_bench", "train experiments over seeds and report their learning"),
    "faults": ("faults_bench", "fault sweeps on 1 and 2 workers, inference and fault cost"),
    "record": ("record_bench", "the cost of recording Rerun traces"),
    "study": ("study_bench", "a small study on the local pool and on Ray"),
    "profile-train": ("profile_train", "cProfile of a real training run"),
    "profile-updates": ("profile_updates", "cProfile or torch profile of the stacked update"),
}


def run_benchmark(name: str, argv: list[str]) -> int:
    module = importlib.import_module(f"modbot.bench.{BENCHMARKS[name][0]}")
    code = module.main(argv, prog=f"modbot bench {name}")
    return int(code or 0)


def add_bench_commands(sub: argparse._SubParsersAction, emit) -> None:
    bench = sub.add_parser("bench", help="benchmarks (docs/benchmarks.md)").add_subparsers(
        dest="action", required=True, metavar="ACTION")
    benv = bench.add_parser("env", help="env step vs raw mj_step, reset time")
    benv.add_argument("--config", default="default", help="task preset or YAML path")
    benv.add_argument("--rounds", type=count_arg, default=5, help="interleaved timing rounds")
    benv.add_argument("--breakdown", action="store_true",
                      help="also time each part of an env step (physics, controller, "
                           "observation, reward, the rest)")
    benv.add_argument("--python-law", action="store_true",
                      help="also the same cases with the Python torque law (what runs without "
                           "a C compiler)")
    benv.add_argument("--observer", action="store_true",
                      help="instead: the momentum observer's cost, env steps with it against "
                           "without, paired per control step (use --config learn for 25 Hz)")
    benv.add_argument("--json", action="store_true", help="print one JSON object")
    benv.set_defaults(func=lambda args: _bench_env(args, emit))
    for name, (_, text) in BENCHMARKS.items():
        # Its flags are the module's own: main() hands everything after the name to it.
        p = bench.add_parser(name, help=text, add_help=False)
        p.add_argument("args", nargs=argparse.REMAINDER)
        p.set_defaults(func=lambda args, name=name: run_benchmark(name, args.args))


def _bench_env(args: argparse.Namespace, emit) -> None:
    from modbot.bench.env_bench import (bench_env, bench_observer, format_bench,
                                        format_observer_bench)

    if args.observer:
        emit(bench_observer(args.config, rounds=args.rounds), args.json, format_observer_bench)
        return
    emit(bench_env(args.config, rounds=args.rounds, compare_python=args.python_law,
                   breakdown=args.breakdown), args.json, format_bench)
