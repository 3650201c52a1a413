"""Training throughput: env steps per second of a real training run (acting, env steps,
storing, gradient steps, evaluations at the experiment's own cadence), this checkout against
another one (a `git worktree` of main before a change), in fresh processes, alternating.

    tools/venv.sh modbot bench throughput --against ../wt-before \\
        [--experiment grasp/averaged/two-sac] [--steps 5000] [--rounds 2]

Each run trains `--steps` steps from scratch in a temporary folder on one torch thread: the
experiment's demonstrations, its evaluations (at step 0 and every `evaluation.every` steps, with
its episode count), one checkpoint at the end; the time is that of `Trainer.train` (set-up
excluded on both sides). Ratios are this checkout's steps/s over the other's, per round, so
that a change in the machine's load hits both sides of a round alike.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path

from modbot.errors import UserError

ROOT = Path(__file__).resolve().parents[2]  # this checkout: modbot/bench/ → the root

CHILD = r"""
import json, sys, tempfile, time
from pathlib import Path

from modbot.errors import UserError
import torch as th
from modbot.spec.experiment import load_experiment_spec
from modbot.train.trainer import Trainer
name, steps = sys.argv[1], int(sys.argv[2])
spec, _ = load_experiment_spec(name, {"train": {"steps": steps, "checkpoint_every": 10**9,
                                                "stop_when": None}})
with tempfile.TemporaryDirectory() as folder:
    trainer = Trainer(spec, Path(folder) / "run", progress=False)
    start = time.perf_counter()
    trainer.train(steps)
    wall = time.perf_counter() - start
import modbot
print(json.dumps({"wall_s": wall, "steps": steps, "module": modbot.__file__}))
"""


def run(checkout: Path, experiment: str, steps: int) -> dict:
    env = {**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", CHILD, experiment, str(steps)], env=env,
                         cwd=checkout, capture_output=True, text=True, check=False)
    if out.returncode:
        raise UserError(f"{checkout}: the training run failed:\n{out.stderr[-3000:]}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    if not result["module"].startswith(str(checkout)):
        raise UserError(f"{checkout}: the run imported modbot from {result['module']}")
    return result


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--against", required=True, type=Path, help="the other checkout")
    ap.add_argument("--experiment", default="grasp/averaged/two-sac")
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--rounds", type=int, default=2)
    args = ap.parse_args(argv)
    sides = {"before": args.against.resolve(), "after": ROOT}
    print(f"{args.experiment}, {args.steps} steps per run (training loop wall time, "
          "evaluations included)")
    print(f"{'round':>5} {'before steps/s':>15} {'after steps/s':>14} {'after/before':>13}")
    ratios = []
    for r in range(args.rounds):
        order = ("before", "after") if r % 2 == 0 else ("after", "before")
        rate = {}
        for side in order:
            res = run(sides[side], args.experiment, args.steps)
            rate[side] = res["steps"] / res["wall_s"]
        ratios.append(rate["after"] / rate["before"])
        print(f"{r:>5} {rate['before']:>15.1f} {rate['after']:>14.1f} {ratios[-1]:>13.2f}",
              flush=True)
    # The median: on a shared machine a single round's ratio moves by ±0.3 (docs/benchmarks.md).
    print(f"after/before: median {statistics.median(ratios):.2f}, {min(ratios):.2f}-"
          f"{max(ratios):.2f} over {len(ratios)} rounds")


if __name__ == "__main__":
    main()
