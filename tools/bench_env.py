"""Benchmark the env step against raw mj_step, side by side in one run (see docs/benchmarks.md).

    tools/venv.sh python tools/bench_env.py [--rounds 7] [--json] [--no-python-law] [--breakdown]

Same as `modbot bench env`. Prints ratios measured in the same process, interleaved, so that the
noise of a shared machine hits both sides alike.
"""

from __future__ import annotations

import argparse
import json

from modbot.bench.env_bench import bench_env, format_bench

if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", default="default")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--no-python-law", action="store_true",
                        help="skip the same cases with the Python torque law")
    parser.add_argument("--breakdown", action="store_true",
                        help="also time each part of the compiled-law env step (physics, "
                             "controller, observation, reward, the rest)")
    args = parser.parse_args()
    result = bench_env(args.config, rounds=args.rounds, compare_python=not args.no_python_law,
                       breakdown=args.breakdown)
    print(json.dumps(result) if args.json else format_bench(result))
