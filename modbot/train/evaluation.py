"""Training stage: evaluate a learning system's deterministic policy over seeded episodes."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from modbot.envs.manipulator import ManipulatorEnv
from modbot.train.system import LearningSystem


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95 % Wilson score interval of a success rate."""
    if n == 0:
        return 0.0, 1.0
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def evaluate_system(system: LearningSystem, env: ManipulatorEnv, episodes: int, seed: int
                    ) -> dict[str, Any]:
    results, term_sums = [], {}
    agent_abs = {a: [] for s in system.slots for a in s.agents}
    for i in range(episodes):
        obs, _ = env.reset(seed=seed + i)
        system.reset_episode()
        total, step, first_success = 0.0, 0, None
        terms_episode: dict[str, float] = {}
        while True:
            action = system.act_deterministic(obs, step)
            for slot in system.slots:
                for agent in slot.agents:
                    idx = system.partition.cluster(agent)
                    agent_abs[agent].append(float(np.abs(action[idx]).mean()))
            obs, reward, terminated, truncated, info = env.step(action)
            total += reward
            for k, v in info.get("reward_terms", {}).items():
                terms_episode[k] = terms_episode.get(k, 0.0) + v
            if info.get("success") and first_success is None:
                first_success = step
            step += 1
            if terminated or truncated:
                break
        for k, v in terms_episode.items():
            term_sums.setdefault(k, []).append(v)
        results.append({"seed": seed + i, "return": total, "success": bool(info.get("success")),
                        "steps": step, "first_success_step": first_success})
    successes = sum(r["success"] for r in results)
    low, high = wilson_interval(successes, len(results))
    returns = np.array([r["return"] for r in results])
    return {
        "episodes": results,
        "success_rate": successes / len(results),
        "success_ci95": [low, high],
        "mean_return": float(returns.mean()),
        "std_return": float(returns.std()),
        "reward_terms": {k: float(np.mean(v)) for k, v in term_sums.items()},
        "agents": {a: {"mean_abs_action": float(np.mean(v)) if v else 0.0}
                   for a, v in agent_abs.items()},
    }
