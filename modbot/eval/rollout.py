"""Evaluation stage: run a policy for N seeded episodes and summarize returns and successes."""

from __future__ import annotations

import sys

from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError

Policy = Callable[[np.ndarray], np.ndarray]
POLICIES = ("scripted", "random", "zero")


class _RandomPolicy:
    def __init__(self, env: ManipulatorEnv):
        self.space = env.action_space

    def reset(self, seed: int) -> None:
        self.space.seed(seed)

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.space.sample()


class _ZeroPolicy:
    def __init__(self, env: ManipulatorEnv):
        self.dim = env.action_space.shape[0]

    def reset(self, seed: int) -> None:
        pass

    def act(self, obs: np.ndarray) -> np.ndarray:
        return np.zeros(self.dim)


class _ExpertPolicy:
    def __init__(self, env: ManipulatorEnv):
        from modbot.expert.scripted import ScriptedExpert

        try:
            self.expert = ScriptedExpert(env)
        except ValueError as exc:
            raise UserError(f"--policy scripted: {exc}; this robot has no gripper.") from None

    def reset(self, seed: int) -> None:
        self.expert.reset()

    def act(self, obs: np.ndarray) -> np.ndarray:
        return self.expert.act(obs)


def make_policy(name: str, env: ManipulatorEnv):
    table = {"scripted": _ExpertPolicy, "random": _RandomPolicy, "zero": _ZeroPolicy}
    if name not in table:
        raise UserError(f"unknown policy '{name}'; valid choices: {', '.join(POLICIES)}.")
    return table[name](env)


def run_episode(env: ManipulatorEnv, policy, seed: int) -> dict[str, Any]:
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    total, steps, success, ever_success, diverged = 0.0, 0, False, False, False
    while True:
        obs, reward, terminated, truncated, info = env.step(policy.act(obs))
        total += reward
        steps += 1
        ever_success |= bool(info.get("success", False))
        if terminated or truncated:
            success = bool(info.get("success", False))
            diverged = bool(info.get("diverged", False))
            break
    # An episode succeeds when the success condition holds at its end (the cube is still up).
    return {"seed": seed, "return": total, "success": success, "steps": steps,
            "reached_success": ever_success, "diverged": diverged}


def simulate(env: ManipulatorEnv, policy_name: str, episodes: int, seed: int = 0,
             progress: bool = True) -> dict[str, Any]:
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    policy = make_policy(policy_name, env)
    results = [run_episode(env, policy, seed + i)
               for i in tqdm(range(episodes), desc=f"{policy_name} episodes", unit="ep",
                             disable=not (progress and sys.stderr.isatty()), leave=False)]
    returns = np.array([r["return"] for r in results])
    return {"policy": policy_name, "preset": env.spec_config.preset, "episodes": results,
            "success_rate": float(np.mean([r["success"] for r in results])),
            "mean_return": float(returns.mean()), "std_return": float(returns.std())}
