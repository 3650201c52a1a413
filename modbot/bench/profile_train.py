"""Where a training step's time goes: cProfile of a real training run (acting, env steps,
storing, gradient steps, evaluations), sorted by cumulative or own time.

    tools/venv.sh modbot bench profile-train [--experiment grasp/averaged/two-sac]
        [--steps 3000] [--every 1500] [--sort cumulative|tottime] [--top 45]

`--every`: the evaluation interval of the profiled run (the experiment's own episode count);
shorter than a real run's, so that evaluations show in a short profile.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from pathlib import Path

from modbot.spec.experiment import load_experiment_spec
from modbot.train.trainer import Trainer


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--experiment", default="grasp/averaged/two-sac")
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--every", type=int, default=1500)
    ap.add_argument("--sort", choices=["cumulative", "tottime"], default="cumulative")
    ap.add_argument("--top", type=int, default=45)
    args = ap.parse_args(argv)
    spec, _ = load_experiment_spec(args.experiment, {
        "train": {"steps": args.steps, "checkpoint_every": 10**9, "stop_when": None},
        "evaluation": {"every": args.every}})
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer(spec, Path(folder) / "run", progress=False)
        profile = cProfile.Profile()
        start = time.perf_counter()
        profile.enable()
        trainer.train(args.steps)
        profile.disable()
        print(f"{args.experiment}: {args.steps} steps in {time.perf_counter() - start:.1f} s "
              "(profiled)")
    pstats.Stats(profile).sort_stats(args.sort).print_stats(args.top)


if __name__ == "__main__":
    main()
