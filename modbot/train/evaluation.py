"""Training stage: evaluate a learning system's deterministic policy over seeded episodes (the
one episode loop, modbot.eval.rollout), in the form metrics.csv and `modbot evaluate` report."""

from __future__ import annotations

from typing import Any

from modbot.envs.manipulator import ManipulatorEnv
from modbot.eval.rollout import run_episodes, summarize
from modbot.train.policy import system_policy
from modbot.train.system import LearningSystem

EPISODE_KEYS = ("seed", "return", "success", "steps", "first_success_step")


def evaluate_system(system: LearningSystem, env: ManipulatorEnv, episodes: int, seed: int
                    ) -> dict[str, Any]:
    results = run_episodes(env, system_policy(system), episodes, seed)
    s = summarize(results)
    return {"episodes": [{k: e[k] for k in EPISODE_KEYS} for e in results],
            **{k: s[k] for k in ("success_rate", "success_ci95", "mean_return", "std_return",
                                 "reward_terms")},
            "agents": {a: {"mean_abs_action": v} for a, v in s["mean_abs_action"].items()}}
