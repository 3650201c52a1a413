"""Benchmark: recording an episode as a Rerun trace against evaluating it without recording,
side by side in one run (see docs/benchmarks.md).

    tools/venv.sh modbot bench record [--episodes 5]

Both sides run the same seeded episodes of the shipped decentralized policy and of the scripted
expert; the recording side also writes them to one .rrd (in a temporary folder), its setup (the
robot's meshes, the blueprint) and the final write included.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from modbot.eval.rollout import run_episode, scripted_policy
from modbot.train.policy import policy_from_run
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.viz.record import record


def bench(policy, episodes: int, rounds: int = 5) -> dict:
    """`modbot record --episodes N` (one file, setup included) against N evaluation episodes;
    interleaved rounds, best of each side."""
    evals, recs = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(rounds):
            start = time.perf_counter()
            for i in range(episodes):
                run_episode(policy.env, policy, seed=i)
            evals.append(time.perf_counter() - start)
            start = time.perf_counter()
            record(policy, Path(tmp) / f"r{r}.rrd", episodes=episodes, seed=0)
            recs.append(time.perf_counter() - start)
    t_eval, t_rec = min(evals), min(recs)
    return {"episodes": episodes, "eval_s": t_eval, "record_s": t_rec,
            "overhead": t_rec / t_eval - 1.0}


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=5)
    args = parser.parse_args(argv)
    for label, policy in (("scripted expert, grasp and lift (600 steps)", scripted_policy()),
                          ("shipped reach-two-sac (40 steps)",
                           policy_from_run(PACKAGE_EXAMPLES / "reach-two-sac"))):
        r = bench(policy, args.episodes)
        print(f"{label}: evaluation {r['eval_s'] / r['episodes'] * 1e3:.0f} ms/episode, "
              f"with recording {r['record_s'] / r['episodes'] * 1e3:.0f} ms/episode: "
              f"overhead {r['overhead']:+.0%}")


if __name__ == "__main__":
    main()
