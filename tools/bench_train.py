"""Benchmark training: partitioned env vs plain env, the multi-agent runner vs SB3 alone, and the
wall time of 100 K steps of faithful SAC, each measured side by side in this one run.

    tools/venv.sh python tools/bench_train.py [--sac-steps 100000] [--partition-only] [--json]

1. Env step of a 3-cluster partitioned env (modbot's PettingZoo view: split, merge, per-agent
   observation views) against the plain env, on the same random actions, paired per step.
2. One SAC agent driven by modbot's runner against the same SB3 SAC trained alone with
   `model.learn` on the same env, same hyper-parameters (1 gradient step per env step, so the
   runner's per-step overhead shows), same number of steps: wall time per gradient step.
3. `centralized-sac` with the faithful preset (50 gradient steps per 600-step episode, batch
   256) on the default grasp-and-lift preset, for `--sac-steps` env steps on one core.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np
import torch as th

from modbot.agents.parallel_env import make_parallel_env
from modbot.envs import make_env
from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.experiment import load_experiment_spec
from modbot.train.trainer import Trainer

EXPERIMENTS = SCENARIOS_DIR / "experiments"


def bench_partitioned_env(steps: int = 3000) -> dict:
    par = make_parallel_env(str(EXPERIMENTS / "three-sac.yaml"))
    plain = make_env("default")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 8))
    split = [par.partition.split(a) for a in actions]
    t_plain = t_par = 0.0
    plain.reset(seed=0)
    par.reset(seed=0)
    for a, parts in zip(actions, split):
        start = time.perf_counter()
        plain.step(a)
        t_plain += time.perf_counter() - start
        start = time.perf_counter()
        par.step(parts)
        t_par += time.perf_counter() - start
        if not par.agents:  # episode over (both envs truncate at the same step)
            plain.reset(seed=0)
            par.reset(seed=0)
    return {"steps": steps, "plain_env_steps_per_s": steps / t_plain,
            "partitioned_env_steps_per_s": steps / t_par, "ratio": t_par / t_plain}


def bench_runner_vs_sb3(steps: int = 3000) -> dict:
    from stable_baselines3 import SAC

    th.set_num_threads(1)
    hp = dict(learning_rate=1e-3, gamma=0.9, tau=0.01, batch_size=128, train_freq=1,
              gradient_steps=1, buffer_size=100_000, learning_starts=500, ent_coef="auto_0.1")
    overrides = {"train": {"steps": steps, "checkpoint_every": 10 * steps},
                 "evaluation": {"every": 10 * steps, "episodes": 1},
                 "normalize_observations": {"enabled": False}}
    spec, _ = load_experiment_spec(str(EXPERIMENTS / "reach-centralized-sac.yaml"), overrides)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(spec, Path(tmp) / "run", progress=False)
        start = time.perf_counter()
        trainer.train(steps)
        t_runner = time.perf_counter() - start
        env = trainer.system.env
    model = SAC("MlpPolicy", env, policy_kwargs={"net_arch": [64, 64]}, seed=0, device="cpu",
                **hp)
    start = time.perf_counter()
    model.learn(steps)
    t_sb3 = time.perf_counter() - start
    grads = steps - hp["learning_starts"]
    return {"env_steps": steps, "gradient_steps": grads,
            "runner_ms_per_gradient_step": t_runner / grads * 1e3,
            "sb3_ms_per_gradient_step": t_sb3 / grads * 1e3, "ratio": t_runner / t_sb3,
            "note": "runner time includes its two evaluations (1 episode each)"}


def bench_faithful_sac(steps: int) -> dict:
    overrides = {"train": {"steps": steps, "checkpoint_every": steps},
                 "evaluation": {"every": steps, "episodes": 1}}
    spec, _ = load_experiment_spec(str(EXPERIMENTS / "paper" / "centralized-sac.yaml"), overrides)
    with tempfile.TemporaryDirectory() as tmp:
        trainer = Trainer(spec, Path(tmp) / "run", progress=False)
        start = time.perf_counter()
        trainer.train(steps)
        wall = time.perf_counter() - start
    return {"env_steps": steps, "gradient_steps": steps // 600 * 50, "wall_s": wall,
            "wall_s_per_100k": wall * 100_000 / steps}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sac-steps", type=int, default=100_000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--partition-only", action="store_true",
                        help="only the partitioned-env measurement (a minute)")
    args = parser.parse_args()
    if args.partition_only:
        p = bench_partitioned_env()
        print(json.dumps(p) if args.json else
              f"3-cluster partitioned env vs plain env: {p['partitioned_env_steps_per_s']:.0f} "
              f"vs {p['plain_env_steps_per_s']:.0f} steps/s, ratio {p['ratio']:.3f}")
        return
    result = {"partitioned_env": bench_partitioned_env(),
              "runner_vs_sb3": bench_runner_vs_sb3(),
              "faithful_sac": bench_faithful_sac(args.sac_steps)}
    if args.json:
        print(json.dumps(result))
        return
    p, r, f = result["partitioned_env"], result["runner_vs_sb3"], result["faithful_sac"]
    print(f"3-cluster partitioned env vs plain env: {p['partitioned_env_steps_per_s']:.0f} vs "
          f"{p['plain_env_steps_per_s']:.0f} steps/s, ratio {p['ratio']:.3f}")
    print(f"SAC inside modbot's runner vs SB3 learn(): {r['runner_ms_per_gradient_step']:.2f} vs "
          f"{r['sb3_ms_per_gradient_step']:.2f} ms per gradient step, ratio {r['ratio']:.3f}")
    print(f"faithful centralized SAC, {f['env_steps']} steps ({f['gradient_steps']} gradient "
          f"steps): {f['wall_s']:.0f} s wall ({f['wall_s_per_100k'] / 60:.1f} min per 100 K steps)")


if __name__ == "__main__":
    main()
