"""Where a training step's time goes: cProfile of a real training run (acting, env steps,
storing, gradient steps, evaluations), sorted by cumulative or own time.

    tools/venv.sh modbot bench profile-train [--experiment grasp/averaged/two-sac]
        [--steps 3000] [--every 1500] [--sort cumulative|tottime] [--top 45] [--timers]

`--every`: the evaluation interval of the profiled run (the experiment's own episode count);
shorter than a real run's, so that evaluations show in a short profile. `--timers`: no
cProfile (its per-call cost inflates the Python parts); the wall time of each part of the run
(update, batch sampling, acting, control steps, evaluations, demonstrations) by timers around
them, and MuJoCo's own timers (`data.timer`) of the evaluation env's last episode.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import tempfile
import time
from collections import defaultdict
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
    ap.add_argument("--timers", action="store_true",
                    help="timers around the parts of the run instead of cProfile")
    args = ap.parse_args(argv)
    spec, _ = load_experiment_spec(args.experiment, {
        "train": {"steps": args.steps, "checkpoint_every": 10**9, "stop_when": None},
        "evaluation": {"every": args.every}})
    if args.timers:
        return _timed(spec, args)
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



def _timed(spec, args) -> None:
    """The run with `time.perf_counter` around each part (methods wrapped in this process
    only), then MuJoCo's timers of the evaluation env's last episode."""
    import mujoco

    from modbot.control.native.law import NativeLaw
    from modbot.train.stacked_sac import StackedSAC

    spent: dict[str, float] = defaultdict(float)
    calls: dict[str, int] = defaultdict(int)

    def timed(owner, method: str, part: str) -> None:
        inner = getattr(owner, method)

        def wrapper(*a, **k):
            start = time.perf_counter()
            try:
                return inner(*a, **k)
            finally:
                spent[part] += time.perf_counter() - start
                calls[part] += 1
        setattr(owner, method, wrapper)

    for owner, method, part in (
            (StackedSAC, "train", "update (sampling included)"),
            (StackedSAC, "sample", "  batch sampling"), (StackedSAC, "act", "acting"),
            (NativeLaw, "step", "control steps (MuJoCo + torque law)"),
            (Trainer, "evaluate", "evaluations"), (Trainer, "load_demonstrations",
                                                    "demonstrations")):
        timed(owner, method, part)
    with tempfile.TemporaryDirectory() as folder:
        trainer = Trainer(spec, Path(folder) / "run", progress=False)
        start = time.perf_counter()
        trainer.train(args.steps)
        total = time.perf_counter() - start
        data = trainer.eval_env.unwrapped.data
    print(f"{args.experiment}: {args.steps} steps in {total:.1f} s ({args.steps / total:.1f} "
          "steps/s), timed parts (a part's calls inside another part count in both):")
    for part in spent:
        print(f"  {part:38s} {spent[part]:7.2f} s {spent[part] / total:6.1%}  "
              f"{calls[part]:6d} calls, {1e3 * spent[part] / calls[part]:.3f} ms each")
    print("MuJoCo's timers, the evaluation env's last episode (µs per call):")
    for t in range(len(data.timer)):
        timer = data.timer[t]
        if timer.number:
            print(f"  {mujoco.mjtTimer(t).name:28s} {1e6 * timer.duration / timer.number:8.2f}"
                  f"  × {timer.number}")


if __name__ == "__main__":
    main()
