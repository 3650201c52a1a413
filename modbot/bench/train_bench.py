"""Benchmark training: partitioned env vs plain env, the multi-agent runner vs SB3 alone, and the
wall time of 100 K steps of faithful SAC, each measured side by side in this one run.

    tools/venv.sh modbot bench train [--sac-steps 100000] [--partition-only] [--json]

1. Env step of a 3-cluster partitioned env (modbot's PettingZoo view: split, merge, per-agent
   observation views, rewards) against the plain env, on the same random actions, interleaved
   step by step; also the view's Python step (what runs without a C compiler).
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


def bench_partitioned_env(steps: int = 3000, rounds: int = 3) -> dict:
    """The PettingZoo view's step as it runs (compiled where it builds) and its Python twin,
    against the plain env, interleaved step by step on the same actions."""
    envs = {"plain": make_env("default"),
            "partitioned": make_parallel_env(str(EXPERIMENTS / "three-sac.yaml")),
            "python": make_parallel_env(str(EXPERIMENTS / "three-sac.yaml"), compiled=False)}
    compiled = envs["partitioned"]._compiled is not None
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, 8))
    split = [envs["partitioned"].partition.split(a) for a in actions]
    clock = time.perf_counter
    seconds = dict.fromkeys(envs, 0.0)
    for env in envs.values():
        env.reset(seed=0)
    for _ in range(rounds):
        for a, parts in zip(actions, split):
            for name, env in envs.items():
                start = clock()
                env.step(a if name == "plain" else parts)
                seconds[name] += clock() - start
            if not envs["partitioned"].agents:  # all three truncate at the same step
                for env in envs.values():
                    env.reset(seed=0)
    n = steps * rounds
    return {"steps": n, "compiled_step": compiled,
            "plain_env_steps_per_s": n / seconds["plain"],
            "partitioned_env_steps_per_s": n / seconds["partitioned"],
            "ratio": seconds["partitioned"] / seconds["plain"],
            "python_step_ratio": seconds["python"] / seconds["plain"],
            "overhead_us": (seconds["partitioned"] - seconds["plain"]) / n * 1e6,
            "python_step_overhead_us": (seconds["python"] - seconds["plain"]) / n * 1e6}


def _format_partitioned(p: dict) -> str:
    kind = "compiled step" if p["compiled_step"] else "Python step (no compiler)"
    return (f"3-cluster partitioned env ({kind}) vs plain env: {p['partitioned_env_steps_per_s']:.0f}"
            f" vs {p['plain_env_steps_per_s']:.0f} steps/s, ratio {p['ratio']:.3f} "
            f"(+{p['overhead_us']:.1f} µs); its Python twin: ratio {p['python_step_ratio']:.3f} "
            f"(+{p['python_step_overhead_us']:.1f} µs)")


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


def main(argv: list[str] | None = None, prog: str | None = None) -> None:
    parser = argparse.ArgumentParser(prog=prog, description=__doc__.splitlines()[0])
    parser.add_argument("--sac-steps", type=int, default=100_000)
    parser.add_argument("--json", action="store_true")
    parser.add_argument("--partition-only", action="store_true",
                        help="only the partitioned-env measurement (a minute)")
    args = parser.parse_args(argv)
    if args.partition_only:
        p = bench_partitioned_env()
        print(json.dumps(p) if args.json else _format_partitioned(p))
        return
    result = {"partitioned_env": bench_partitioned_env(),
              "runner_vs_sb3": bench_runner_vs_sb3(),
              "faithful_sac": bench_faithful_sac(args.sac_steps)}
    if args.json:
        print(json.dumps(result))
        return
    p, r, f = result["partitioned_env"], result["runner_vs_sb3"], result["faithful_sac"]
    print(_format_partitioned(p))
    print(f"SAC inside modbot's runner vs SB3 learn(): {r['runner_ms_per_gradient_step']:.2f} vs "
          f"{r['sb3_ms_per_gradient_step']:.2f} ms per gradient step, ratio {r['ratio']:.3f}")
    print(f"faithful centralized SAC, {f['env_steps']} steps ({f['gradient_steps']} gradient "
          f"steps): {f['wall_s']:.0f} s wall ({f['wall_s_per_100k'] / 60:.1f} min per 100 K steps)")


if __name__ == "__main__":
    main()
