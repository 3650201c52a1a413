"""Faults stage: evaluate a policy (a trained run or the scripted expert) nominally and under a
fault scenario, on the same seeded episodes (the one episode loop, modbot.eval.rollout), with
fault-specific figures (grasp rate, recovery time after a mid-episode onset, tracking error)."""

from __future__ import annotations

from typing import Any

import numpy as np

from modbot.errors import UserError
from modbot.eval.rollout import Policy, run_episodes, scripted_policy, summarize
from modbot.faults.scenario import FaultInjector, load_scenario
from modbot.train.policy import policy_from_run

SUMMARY_KEYS = ("success_rate", "success_ci95", "mean_return", "lift_height", "time_to_grasp",
                "grasp_rate", "recovery_time", "recovered_fraction", "max_tracking_error")


def fault_summary(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    """What fault tables report about a set of episodes."""
    s = summarize(episodes)
    return {k: s[k] for k in SUMMARY_KEYS}


class DiagnosisWatch:
    """For `modbot record --calibration`: the diagnoser's thresholds of each step's regime and
    its detection, put into `info` for the trace recorder."""

    def __init__(self, policy: Policy, calibration: str):
        from modbot.faults.diagnosis import Diagnoser, load_calibration
        from modbot.faults.diagnosis_bench import _partition

        base = policy.env.unwrapped
        self.diagnoser = Diagnoser(base, load_calibration(calibration, base, _partition(policy)),
                                   policy.groups)

    def reset(self) -> None:
        self.diagnoser.reset()

    def step(self, info: dict[str, Any]) -> None:
        d = self.diagnoser
        before = d.diagnosis
        found = d.update()
        info["residual_threshold"] = d.current_thresholds()
        if found is not None and before is None:
            where = found.joint or "the grip point"
            info["diagnosis"] = (f"{found.fault_class} fault at {where}"
                                 + (f" (agent {found.agent})" if found.agent else "")
                                 + f", detected at step {found.step}")


def record_under_faults(policy: Policy, out, faults: str | None = None, episodes: int = 1,
                        seed: int = 0, calibration: str | None = None) -> dict[str, Any]:
    """`modbot record`: episodes of `policy` as a Rerun trace, under `faults` if given (a
    scenario name or YAML path); with `calibration` (a file of `modbot diagnose calibrate`) the
    trace also shows the diagnosis thresholds and the detection. The robot is restored
    afterwards."""
    from modbot.viz.record import record

    watch = None if calibration is None else DiagnosisWatch(policy, calibration)
    if faults is None:
        return record(policy, out, episodes=episodes, seed=seed, watch=watch)
    env = FaultInjector(policy.env, load_scenario(faults, policy.env), seed=seed)
    try:
        return record(policy, out, env, episodes, seed, faults, watch=watch)
    finally:
        env.close()


def policy_from_cli(run_dir: str | None, policy: str | None, preset: str | None,
                    command: str) -> Policy:
    """The policy a CLI command names: a run folder, or `--policy scripted` (exactly one)."""
    if (run_dir is None) == (policy is None):
        raise UserError(f"modbot {command}: give a RUN_DIR or --policy scripted (one of them).")
    return policy_from_run(run_dir) if run_dir else scripted_policy(preset)


def evaluate(policy: Policy, faults: str | None, episodes: int, seed: int,
             progress: bool = True) -> dict[str, Any]:
    env = policy.env
    runs = [("nominal", env)]
    if faults is not None:
        scenario = load_scenario(faults, env)
        runs.append(("faulted", FaultInjector(env, scenario, seed=seed)))
    out: dict[str, Any] = {"policy": policy.label, "faults": faults}
    for label, e in runs:
        eps = run_episodes(e, policy, episodes, seed, progress, desc=f"{policy.label} {label}")
        out[label] = {**fault_summary(eps), "episodes": eps}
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
