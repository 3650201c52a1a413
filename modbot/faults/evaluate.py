"""Faults stage: evaluate a policy (a trained run or the scripted expert) nominally and under a
fault scenario, on the same seeded episodes, with fault-specific figures."""

from __future__ import annotations

import sys

from pathlib import Path
from typing import Any, Callable

import numpy as np
from tqdm import tqdm

from modbot.envs import make_env
from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError
from modbot.faults.scenario import FaultInjector, load_scenario
from modbot.train.evaluation import wilson_interval


class PolicyAdapter:
    """`reset()` then `act(obs, step)`; built for a run folder or the scripted expert."""

    def __init__(self, act: Callable[[np.ndarray, int], np.ndarray], reset: Callable[[], None],
                 env: ManipulatorEnv, label: str, system=None):
        self.act, self.reset, self.env, self.label, self.system = act, reset, env, label, system


def scripted_policy(preset: str | None = None) -> PolicyAdapter:
    from modbot.expert.scripted import ScriptedExpert

    env = make_env(preset or "default")
    try:
        expert = ScriptedExpert(env)
    except ValueError as exc:
        raise UserError(f"--policy scripted: {exc}.") from None
    return PolicyAdapter(lambda obs, step: expert.act(obs), expert.reset, env, "scripted")


def run_policy(run_dir: str) -> PolicyAdapter:
    from modbot.train.runs import system_from_run

    system, spec = system_from_run(Path(run_dir))
    return PolicyAdapter(system.act_deterministic, system.reset_episode, system.env, spec.name,
                         system)


def policy_from_cli(run_dir: str | None, policy: str | None, preset: str | None,
                    command: str) -> PolicyAdapter:
    """The policy a CLI command names: a run folder, or `--policy scripted` (exactly one)."""
    if (run_dir is None) == (policy is None):
        raise UserError(f"modbot {command}: give a RUN_DIR or --policy scripted (one of them).")
    return run_policy(run_dir) if run_dir else scripted_policy(preset)


def _episode(env, policy: PolicyAdapter, seed: int) -> dict[str, Any]:
    base: ManipulatorEnv = env.unwrapped
    obs, info = env.reset(seed=seed)
    policy.reset()
    onset = next((e["step"] for e in info.get("fault_events", []) if e["event"] == "onset"), None)
    total, step, max_lift, max_err = 0.0, 0, 0.0, 0.0
    first_grasp = recovery = None
    success = False
    clusters = ({a: policy.system.partition.cluster(a) for a in policy.system.partition.agents}
                if policy.system is not None else {})
    abs_action = dict.fromkeys(clusters, 0.0)
    while True:
        action = policy.act(obs, step)
        for agent, idx in clusters.items():
            abs_action[agent] += float(np.abs(action[idx]).mean())
        obs, reward, terminated, truncated, info = env.step(action)
        step += 1
        total += reward
        max_lift = max(max_lift, float(info.get("lift", 0.0)))
        err = np.abs(base.last_ref - base.data.qvel[base.index.arm_qvel]).max()
        max_err = max(max_err, float(err))
        if info.get("grasp") and first_grasp is None:
            first_grasp = step
        for event in info.get("fault_events", []):
            if event["event"] == "onset" and onset is None:
                onset = event["step"]
        if onset is not None and onset > 0 and recovery is None and step >= onset and (
                info.get("success") or info.get("grasp")):
            recovery = step - onset
        if terminated or truncated:
            success = bool(info.get("success"))
            break
    return {"seed": seed, "return": total, "success": success, "steps": step,
            "lift_height": max_lift, "time_to_grasp": first_grasp, "fault_onset": onset,
            "recovery_time": recovery, "max_tracking_error": max_err,
            "mean_abs_action": {a: v / step for a, v in abs_action.items()}}


def _summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    n = len(episodes)
    successes = sum(e["success"] for e in episodes)
    low, high = wilson_interval(successes, n)
    grasp = [e["time_to_grasp"] for e in episodes if e["time_to_grasp"] is not None]
    rec = [e["recovery_time"] for e in episodes if e["recovery_time"] is not None]
    mid = [e for e in episodes if e["fault_onset"]]
    return {"success_rate": successes / n, "success_ci95": [low, high],
            "mean_return": float(np.mean([e["return"] for e in episodes])),
            "lift_height": float(np.mean([e["lift_height"] for e in episodes])),
            "time_to_grasp": float(np.mean(grasp)) if grasp else None,
            "grasp_rate": len(grasp) / n,
            "recovery_time": float(np.mean(rec)) if rec else None,
            "recovered_fraction": len(rec) / len(mid) if mid else None,
            "max_tracking_error": float(np.max([e["max_tracking_error"] for e in episodes]))}


def evaluate(policy: PolicyAdapter, faults: str | None, episodes: int, seed: int,
             progress: bool = True) -> dict[str, Any]:
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    env = policy.env
    runs = [("nominal", env)]
    if faults is not None:
        scenario = load_scenario(faults, env)
        runs.append(("faulted", FaultInjector(env, scenario, seed=seed)))
    out: dict[str, Any] = {"policy": policy.label, "faults": faults}
    for label, e in runs:
        eps = [_episode(e, policy, seed + i)
               for i in tqdm(range(episodes), desc=f"{policy.label} {label}", unit="ep",
                             disable=not (progress and sys.stderr.isatty()), leave=False)]
        out[label] = {**_summary(eps), "episodes": eps}
    main = out["faulted" if faults else "nominal"]
    # The training issue's evaluate keys, for the condition evaluated (faulted if given).
    out.update({k: main[k] for k in ("success_rate", "success_ci95", "mean_return")})
    out["episodes"] = main["episodes"]
    if policy.system is not None:
        part = policy.system.partition
        out["agents"] = {a: {"dofs": [part.action_names[i] for i in part.cluster(a)],
                             "mean_abs_action": float(np.mean(
                                 [e["mean_abs_action"][a] for e in main["episodes"]]))}
                         for a in part.agents}
    return out
