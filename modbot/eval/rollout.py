"""Evaluation stage: the one episode loop of modbot, and the one Policy it runs.

Every evaluation runs through `run_episode`: `modbot evaluate` and `modbot simulate`, the
evaluations during training, fault sweeps, adaptation curves, `modbot record` (its trace
recorder is an observer of the loop), the scripted expert's demonstrations for training (their
recorder is one too) and the demo. A policy is anything with
`reset(seed)` and `act(obs, step)`: the scripted expert, random or zero actions
(`make_policy`), or a trained run (modbot.train.policy.system_policy). The loop counts the
return, success and actions; every other figure comes from the env's own collectors (the task's,
and a fault injector's: modbot.envs.figures).
"""

from __future__ import annotations

import math
import sys
from statistics import NormalDist
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from modbot.envs import make_env
from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError

POLICIES = ("scripted", "random", "zero")


class Policy:
    """`reset(seed)` at each episode start, then `act(obs, step)` → action in [-1, 1].

    env: the env it was built for (its robot and task); label: how tables name it;
    groups: agent → its action indices (per-agent figures and trace panels; one group for a
    policy that is not partitioned); system: the learning system of a trained run, else None.
    """

    def __init__(self, act: Callable[[np.ndarray, int], np.ndarray],
                 reset: Callable[[int], None], env: ManipulatorEnv, label: str,
                 groups: dict[str, list[int]] | None = None, system=None):
        self.act, self.reset, self.env, self.label, self.system = act, reset, env, label, system
        self.groups = groups or {label: list(range(env.action_space.shape[0]))}


def scripted_policy(env: ManipulatorEnv | str | None = None) -> Policy:
    """The scripted expert (modbot/expert) in `env`, or in a new env of that task preset."""
    from modbot.expert.scripted import ScriptedExpert

    env = env if isinstance(env, ManipulatorEnv) else make_env(env or "default")
    try:
        expert = ScriptedExpert(env)
    except ValueError as exc:
        raise UserError(f"--policy scripted: {exc}.") from None
    return Policy(lambda obs, step: expert.act(obs), lambda seed: expert.reset(), env, "scripted")


def random_policy(env: ManipulatorEnv) -> Policy:
    space = env.action_space
    return Policy(lambda obs, step: space.sample(), space.seed, env, "random")


def zero_policy(env: ManipulatorEnv) -> Policy:
    zeros = np.zeros(env.action_space.shape[0])
    return Policy(lambda obs, step: zeros, lambda seed: None, env, "zero")


def make_policy(name: str, env: ManipulatorEnv) -> Policy:
    table = {"scripted": scripted_policy, "random": random_policy, "zero": zero_policy}
    if name not in table:
        raise UserError(f"unknown policy '{name}'; valid choices: {', '.join(POLICIES)}.")
    return table[name](env)


Observer = Callable[[np.ndarray, float, dict[str, Any]], None]  # (action, reward, info)
# (obs, action, reward, next_obs, terminated, truncated, info): a whole transition
TransitionObserver = Callable[[np.ndarray, np.ndarray, float, np.ndarray, bool, bool,
                               dict[str, Any]], None]


def run_episode(env, policy: Policy, seed: int, on_reset: Callable[[dict], None] | None = None,
                on_step: Observer | None = None,
                on_transition: TransitionObserver | None = None) -> dict[str, Any]:
    """One seeded episode of `policy` in `env` (a modbot env, fault-injected or not): the
    episode's record. `on_reset(info)` after the reset, `on_step(action, reward, info)` after
    every step (a trace recorder), `on_transition(obs, action, reward, next_obs, terminated,
    truncated, info)` after every step too (a demonstration recorder)."""
    figures = _figure_collectors(env)
    obs, info = env.reset(seed=seed)
    policy.reset(seed)
    if on_reset is not None:
        on_reset(info)
    for f in figures:
        f.reset(info)
    total, step = 0.0, 0
    first_success = None
    reached_success = False
    terms: dict[str, float] = {}
    abs_action = dict.fromkeys(policy.groups, 0.0)  # sum over steps of the group's mean |a|
    while True:
        action = policy.act(obs, step)
        for group, idx in policy.groups.items():
            abs_action[group] += float(np.abs(action[idx]).mean())
        next_obs, reward, terminated, truncated, info = env.step(action)
        if on_step is not None:
            on_step(action, reward, info)
        if on_transition is not None:
            on_transition(obs, action, reward, next_obs, terminated, truncated, info)
        obs = next_obs
        total += reward
        for k, v in info.get("reward_terms", {}).items():
            terms[k] = terms.get(k, 0.0) + v
        if info.get("success"):
            reached_success = True
            if first_success is None:
                first_success = step  # 0-based index of the first successful step
        step += 1
        for f in figures:
            f.step(step, info)
        if terminated or truncated:
            break
    # An episode succeeds when the success condition holds at its end (the cube is still up).
    record = {"seed": seed, "return": total, "success": bool(info.get("success")), "steps": step,
              "reached_success": reached_success, "diverged": bool(info.get("diverged", False)),
              "first_success_step": first_success,
              "reward_terms": terms, "abs_action_sum": abs_action,
              "mean_abs_action": {g: v / step for g, v in abs_action.items()}}
    for f in figures:
        record.update(f.result())
    return record


def _figure_collectors(env) -> list:
    """The figure collectors of the outermost env layer that has them (a fault injector's
    include its task's); a wrapper of another library is looked through."""
    while not hasattr(env, "episode_figures") and hasattr(env, "env"):
        env = env.env
    return env.episode_figures() if hasattr(env, "episode_figures") else []


def run_episodes(env, policy: Policy, episodes: int, seed: int, progress: bool = False,
                 desc: str | None = None) -> list[dict[str, Any]]:
    """Episodes with seeds seed, seed + 1, ...: the same episodes for every policy and fault."""
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    return [run_episode(env, policy, seed + i)
            for i in tqdm(range(episodes), desc=desc or f"{policy.label} episodes", unit="ep",
                          disable=not (progress and sys.stderr.isatty()), leave=False)]


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of a success rate (what scipy's `binomtest(...).proportion_ci`
    gives, tests/test_study.py), (0, 1) for no episodes. Written out: importing scipy.stats
    for it cost every training run 1.5 s at its first evaluation."""
    if n == 0:
        return 0.0, 1.0
    z = NormalDist().inv_cdf(0.5 + level / 2)
    p, z2 = successes / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n)
    # The interval holds p; at p = 0 or 1 its edge is p itself, which rounding can miss by
    # 1e-17 (a negative error bar, which matplotlib refuses: `modbot demo` at 10 episodes).
    return max(0.0, min(p, centre - half)), min(1.0, max(p, centre + half))


def summarize(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate with its 95 % Wilson interval, returns, reward terms, grasp and fault
    figures, and each group's mean |action| over all steps."""
    n = len(episodes)
    successes = sum(e["success"] for e in episodes)
    low, high = wilson_interval(successes, n)
    returns = np.array([e["return"] for e in episodes])
    grasp = [e["time_to_grasp"] for e in episodes if e.get("time_to_grasp") is not None]
    rec = [e["recovery_time"] for e in episodes if e.get("recovery_time") is not None]
    mid = [e for e in episodes if e.get("fault_onset")]
    term_names = sorted({k for e in episodes for k in e["reward_terms"]})
    steps = sum(e["steps"] for e in episodes)
    groups = episodes[0]["abs_action_sum"] if episodes else {}
    return {"success_rate": successes / n, "success_ci95": [low, high],
            "mean_return": float(returns.mean()), "std_return": float(returns.std(ddof=1)) if len(returns) > 1 else 0.0,
            "reward_terms": {k: float(np.mean([e["reward_terms"].get(k, 0.0) for e in episodes]))
                             for k in term_names},
            "lift_height": float(np.mean([e.get("lift_height", 0.0) for e in episodes])),
            "time_to_grasp": float(np.mean(grasp)) if grasp else None,
            "grasp_rate": len(grasp) / n,
            "recovery_time": float(np.mean(rec)) if rec else None,
            "recovered_fraction": len(rec) / len(mid) if mid else None,
            "max_tracking_error": float(np.max([e.get("max_tracking_error", 0.0)
                                                for e in episodes])),
            "mean_abs_action": {g: sum(e["abs_action_sum"][g] for e in episodes) / max(steps, 1)
                                for g in groups}}


def simulate(env: ManipulatorEnv, policy_name: str, episodes: int, seed: int = 0,
             progress: bool = True) -> dict[str, Any]:
    """`modbot simulate`: a reference policy (scripted, random, zero) for N seeded episodes."""
    policy = make_policy(policy_name, env)
    results = run_episodes(env, policy, episodes, seed, progress)
    s = summarize(results)
    return {"policy": policy_name, "preset": env.spec_config.preset, "episodes": results,
            **{k: s[k] for k in ("success_rate", "success_ci95", "mean_return", "std_return")}}
