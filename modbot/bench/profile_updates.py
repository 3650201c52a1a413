"""Where one stacked SAC gradient step of N agents spends its time (2×64 networks, batch 256,
LayerNorm critics, one torch thread): cProfile of `StackedSAC.train(1)` over many steps, the
operations with the most time of their own first.

    tools/venv.sh modbot bench profile-updates [--agents 2] [--steps 300] [--top 15] [--torch]

`--torch`: torch's own profiler instead, per aten operation (matmuls against elementwise
passes, with input shapes), where cProfile sees only the Python calls.
"""

from __future__ import annotations

import argparse
import cProfile
import pstats
import time

import torch as th

from modbot.bench.updates_bench import learners  # the benchmark's agents and filled buffers
from modbot.train.stacked_sac import StackedSAC


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, default=2, choices=[1, 2, 3])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--torch", action="store_true", help="torch.profiler per aten operation")
    args = ap.parse_args(argv)
    th.set_num_threads(1)
    stacked = StackedSAC([l.model for l in learners(args.agents, layer_norm=True)])
    for _ in range(30):  # warm up
        stacked.train(1, copy_out=False)
    start = time.perf_counter()
    for _ in range(args.steps):
        stacked.train(1, copy_out=False)  # as the trainer calls it
    per_step = (time.perf_counter() - start) / args.steps
    print(f"{args.agents} agents: {per_step * 1e3:.2f} ms per gradient step (unprofiled)")
    if args.torch:
        from torch.profiler import ProfilerActivity, profile as torch_profile

        with torch_profile(activities=[ProfilerActivity.CPU], record_shapes=True) as prof:
            for _ in range(args.steps):
                stacked.train(1, copy_out=False)
        print(prof.key_averages(group_by_input_shape=True).table(
            sort_by="self_cpu_time_total", row_limit=args.top))
        return
    profile = cProfile.Profile()
    profile.enable()
    for _ in range(args.steps):
        stacked.train(1, copy_out=False)
    profile.disable()
    pstats.Stats(profile).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
