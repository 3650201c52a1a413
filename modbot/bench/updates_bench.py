"""Gradient-step benchmark: N agents' SAC updates as N separate SB3 `train()` calls against one
stacked update (modbot/train/stacked_sac.py), side by side in one process, same batch size and
networks (2×64, batch 256, one torch thread).

    tools/venv.sh modbot bench updates [--agents 1 2 3] [--steps 300] [--rounds 3]

`--against CHECKOUT` instead times this checkout's stacked update against the one of another
checkout (a `git worktree` of main before a change; its stacked_sac.py and the sac_math.py it
imports), both in this process, in alternating blocks
of 50 steps: the ratio after/before per block is robust to a noisy machine.
"""

from __future__ import annotations

import argparse
import inspect
import time

import numpy as np
import torch as th

from modbot.train.learners import SacLearner
from modbot.train.stacked_sac import StackedSAC

SHAPES = {1: [(46, 8)], 2: [(46, 4), (46, 4)], 3: [(27, 2), (27, 2), (35, 4)]}


def learners(n: int, layer_norm: bool) -> list[SacLearner]:
    hp = {"buffer_size": 5000, "batch_size": 256, "critic_layer_norm": layer_norm}
    out = [SacLearner(f"a{i}", o, a, hp, i) for i, (o, a) in enumerate(SHAPES[n])]
    rng = np.random.default_rng(0)
    for l in out:
        buf = l.model.replay_buffer
        buf.observations[:] = rng.normal(size=buf.observations.shape)
        buf.next_observations[:] = rng.normal(size=buf.next_observations.shape)
        buf.actions[:] = rng.uniform(-1, 1, buf.actions.shape)
        buf.rewards[:] = rng.normal(size=buf.rewards.shape)
        buf.full = True
    return out


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--layer-norm", action="store_true", help="LayerNorm critics (preset learn)")
    ap.add_argument("--against", metavar="CHECKOUT",
                    help="another checkout's modbot/train/stacked_sac.py to compare with")
    args = ap.parse_args(argv)
    th.set_num_threads(1)
    if args.against:
        against(args.against, args.agents, args.layer_norm)
        return
    print(f"{'agents':>6} {'SB3 ms/step':>12} {'stacked ms/step':>16} {'ratio':>7}  (per gradient "
          f"step of all agents; {args.steps} steps, best of {args.rounds} rounds)")
    for n in args.agents:
        sep, stk = learners(n, args.layer_norm), learners(n, args.layer_norm)
        stacked = StackedSAC([l.model for l in stk])
        best_sep = best_stk = float("inf")
        for _ in range(args.rounds):  # alternate, so that load changes hit both
            t0 = time.perf_counter()
            for _ in range(args.steps):
                for l in sep:
                    l.model.train(gradient_steps=1, batch_size=256)
            best_sep = min(best_sep, (time.perf_counter() - t0) / args.steps)
            t0 = time.perf_counter()
            for _ in range(args.steps):
                stacked.train(1, copy_out=False)
            best_stk = min(best_stk, (time.perf_counter() - t0) / args.steps)
        print(f"{n:>6} {best_sep * 1e3:>12.2f} {best_stk * 1e3:>16.2f} {best_stk / best_sep:>7.2f}")


def against(checkout: str, agents: list[int], layer_norm: bool, blocks: int = 10) -> None:
    import importlib.util
    import sys
    from pathlib import Path

    # The other checkout's update and the arithmetic it imports (sac_math.py, where it has one):
    # while its stacked_sac.py runs, `modbot.train.sac_math` names that checkout's file.
    own_math = sys.modules.get("modbot.train.sac_math")
    math_path = Path(checkout) / "modbot" / "train" / "sac_math.py"
    try:
        if math_path.is_file():
            spec = importlib.util.spec_from_file_location("modbot.train.sac_math", math_path)
            math_before = importlib.util.module_from_spec(spec)
            sys.modules["modbot.train.sac_math"] = math_before
            spec.loader.exec_module(math_before)
        path = Path(checkout) / "modbot" / "train" / "stacked_sac.py"
        spec = importlib.util.spec_from_file_location("stacked_sac_before", path)
        before = importlib.util.module_from_spec(spec)
        sys.modules[spec.name] = before
        spec.loader.exec_module(before)
    finally:
        if own_math is not None:
            sys.modules["modbot.train.sac_math"] = own_math
    print(f"{'agents':>6} {'before ms':>10} {'after ms':>9} {'after/before':>13}  (median of "
          f"{blocks} alternating blocks of 50 steps; min-max of the block ratios)")
    for n in agents:
        old = before.StackedSAC([l.model for l in learners(n, layer_norm)])
        new = StackedSAC([l.model for l in learners(n, layer_norm)])
        times: dict[str, list[float]] = {"old": [], "new": []}
        # As the trainer calls each: an update that leaves copying its weights into the SB3
        # models to their next reader is timed that way (its copies are not part of a step).
        kwargs = {key: {"copy_out": False} if "copy_out" in inspect.signature(u.train).parameters
                  else {} for key, u in (("old", old), ("new", new))}
        for key, update in (("old", old), ("new", new)):
            update.train(20, **kwargs[key])
        for _ in range(blocks):
            for key, update in (("old", old), ("new", new)):
                t0 = time.perf_counter()
                for _ in range(50):
                    update.train(1, **kwargs[key])
                times[key].append((time.perf_counter() - t0) / 50)
        ratios = sorted(b / a for a, b in zip(times["old"], times["new"]))
        print(f"{n:>6} {np.median(times['old']) * 1e3:>10.2f} {np.median(times['new']) * 1e3:>9.2f} "
              f"{np.median(ratios):>13.2f}  ({ratios[0]:.2f}-{ratios[-1]:.2f})")


if __name__ == "__main__":
    main()
