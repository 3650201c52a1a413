"""Gradient-step benchmark: N agents' SAC updates as N separate SB3 `SAC.train()` calls against
modbot's own update of all N at once (modbot/train/stacked_sac.py), side by side in one process,
same batch size and networks (2×64, batch 256, one torch thread).

    tools/venv.sh modbot bench updates [--agents 1 2 3] [--steps 300] [--rounds 3] [--layer-norm]

`--against CHECKOUT` instead times this checkout's update against another checkout's (a `git
worktree` of main before a change): each runs in its own process, importing only its own
checkout's modbot (so any two versions compare, whatever their APIs), and the two are driven
in alternating blocks of 50 steps: the ratio after/before per block is robust to a noisy machine.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch as th

from modbot.train.learners import SacLearner
from modbot.train.stacked_sac import StackedSAC

SHAPES = {1: [(46, 8)], 2: [(46, 4), (46, 4)], 3: [(27, 2), (27, 2), (35, 4)]}
HP = {"buffer_size": 5000, "batch_size": 256}


def _fill(buf, rng: np.random.Generator) -> None:
    buf.observations[:] = rng.normal(size=buf.observations.shape)
    buf.next_observations[:] = rng.normal(size=buf.next_observations.shape)
    buf.actions[:] = rng.uniform(-1, 1, buf.actions.shape)
    buf.rewards[:] = rng.normal(size=buf.rewards.shape)
    buf.full = True


def learners(n: int, layer_norm: bool) -> list[SacLearner]:
    """N SAC learners of the benchmark's shapes, their buffers full of random transitions."""
    hp = {**HP, "critic_layer_norm": layer_norm}
    out = [SacLearner(f"a{i}", o, a, hp, i) for i, (o, a) in enumerate(SHAPES[n])]
    rng = np.random.default_rng(0)
    for learner in out:
        _fill(learner.model.replay_buffer, rng)
    return out


def sb3_models(n: int, layer_norm: bool) -> list:
    """SB3's own SAC for the same shapes (LayerNorm critics by overriding `make_critic`, as
    modbot did before it had its own SAC), buffers filled the same way."""
    from stable_baselines3 import SAC
    from stable_baselines3.common.logger import Logger
    from stable_baselines3.sac.policies import SACPolicy
    from torch import nn

    from modbot.train.learners import SpacesOnly

    class LayerNormCritics(SACPolicy):
        def make_critic(self, features_extractor=None):
            critic = super().make_critic(features_extractor)
            width = critic.q_networks[0][0].in_features
            for i in range(critic.n_critics):
                layers, last = [], width
                for h in self.critic_kwargs["net_arch"]:
                    layers += [nn.Linear(last, h), nn.LayerNorm(h), nn.ReLU()]
                    last = h
                q = nn.Sequential(*layers, nn.Linear(last, 1))
                critic.add_module(f"qf{i}", q)
                critic.q_networks[i] = q
            return critic

    rng = np.random.default_rng(0)
    out = []
    for i, (o, a) in enumerate(SHAPES[n]):
        model = SAC(LayerNormCritics if layer_norm else "MlpPolicy", SpacesOnly(o, a), seed=i,
                    device="cpu", verbose=0, policy_kwargs={"net_arch": [64, 64]}, **HP)
        model.set_logger(Logger(folder=None, output_formats=[]))
        _fill(model.replay_buffer, rng)
        out.append(model)
    return out


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    ap = argparse.ArgumentParser(prog=prog, description=__doc__.split("\n\n")[0])
    ap.add_argument("--agents", type=int, nargs="+", default=[1, 2, 3], choices=[1, 2, 3])
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--layer-norm", action="store_true", help="LayerNorm critics (preset learn)")
    ap.add_argument("--against", metavar="CHECKOUT",
                    help="another checkout of modbot (a git worktree) to compare with")
    args = ap.parse_args(argv)
    th.set_num_threads(1)
    if args.against:
        against(args.against, args.agents, args.layer_norm)
        return
    ours = "modbot's ms/step"
    print(f"{'agents':>6} {'SB3 ms/step':>12} {ours:>17} {'ratio':>7}  (per gradient "
          f"step of all agents; {args.steps} steps, best of {args.rounds} rounds)")
    for n in args.agents:
        sb3, ours = sb3_models(n, args.layer_norm), learners(n, args.layer_norm)
        update = StackedSAC([l.model for l in ours])
        best_sb3 = best_ours = float("inf")
        for _ in range(args.rounds):  # alternate, so that load changes hit both
            t0 = time.perf_counter()
            for _ in range(args.steps):
                for model in sb3:
                    model.train(gradient_steps=1, batch_size=256)
            best_sb3 = min(best_sb3, (time.perf_counter() - t0) / args.steps)
            t0 = time.perf_counter()
            for _ in range(args.steps):
                update.train(1, copy_out=False)
            best_ours = min(best_ours, (time.perf_counter() - t0) / args.steps)
        print(f"{n:>6} {best_sb3 * 1e3:>12.2f} {best_ours * 1e3:>17.2f} "
              f"{best_ours / best_sb3:>7.2f}")


# The timing worker: run with a checkout's root first on sys.path, it builds that checkout's
# update (StackedSAC and the benchmark's `learners` exist in every version since the stacked
# update: modbot.bench.updates_bench, before it tools/bench_updates.py) and answers each line "k" on stdin with the seconds of k gradient steps.
_WORKER = """
import inspect, json, sys, time
import torch as th
th.set_num_threads(1)
try:
    from modbot.bench.updates_bench import learners
except ImportError:  # a checkout from before `modbot bench`: the script it had
    import importlib.util
    spec = importlib.util.spec_from_file_location("bench_updates", "tools/bench_updates.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    learners = module.learners
from modbot.train.stacked_sac import StackedSAC
n, layer_norm = int(sys.argv[1]), sys.argv[2] == "1"
update = StackedSAC([l.model for l in learners(n, layer_norm)])
kw = {"copy_out": False} if "copy_out" in inspect.signature(update.train).parameters else {}
update.train(20, **kw)
print("ready", flush=True)
for line in sys.stdin:
    t0 = time.perf_counter()
    for _ in range(int(line)):
        update.train(1, **kw)
    print(json.dumps(time.perf_counter() - t0), flush=True)
"""


def _worker(checkout: Path, n: int, layer_norm: bool) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": str(checkout), "OMP_NUM_THREADS": "1"}
    proc = subprocess.Popen([sys.executable, "-c", _WORKER, str(n), "1" if layer_norm else "0"],
                            cwd=checkout, env=env, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                            text=True)
    if proc.stdout.readline().strip() != "ready":
        raise SystemExit(f"modbot bench updates: the worker of {checkout} did not start")
    return proc


def against(checkout: str, agents: list[int], layer_norm: bool, blocks: int = 10,
            steps: int = 50) -> None:
    here = Path(__file__).resolve().parents[2]
    other = Path(checkout).resolve()
    if not (other / "modbot" / "train" / "stacked_sac.py").is_file():
        raise SystemExit(f"modbot bench updates --against {checkout}: not a modbot checkout "
                         "(no modbot/train/stacked_sac.py)")
    print(f"{'agents':>6} {'before ms':>10} {'after ms':>9} {'after/before':>13}  (median of "
          f"{blocks} alternating blocks of {steps} steps, one process each; min-max of the "
          "block ratios)")
    for n in agents:
        procs = {"old": _worker(other, n, layer_norm), "new": _worker(here, n, layer_norm)}
        times: dict[str, list[float]] = {"old": [], "new": []}
        try:
            for _ in range(blocks):
                for key, proc in procs.items():  # one side at a time: never both at once
                    proc.stdin.write(f"{steps}\n")
                    proc.stdin.flush()
                    times[key].append(json.loads(proc.stdout.readline()) / steps)
        finally:
            for proc in procs.values():
                proc.stdin.close()
                proc.wait(timeout=60)
        ratios = sorted(b / a for a, b in zip(times["old"], times["new"]))
        print(f"{n:>6} {np.median(times['old']) * 1e3:>10.2f} {np.median(times['new']) * 1e3:>9.2f} "
              f"{np.median(ratios):>13.2f}  ({ratios[0]:.2f}-{ratios[-1]:.2f})")


if __name__ == "__main__":
    main()
