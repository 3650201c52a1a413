"""Traces stage: run a policy (a trained run or the scripted expert), optionally under faults,
and record its episodes to a Rerun .rrd file (see rerun_trace.py for the layout)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.faults.evaluate import PolicyAdapter
from modbot.faults.scenario import FaultInjector, load_scenario
from modbot.viz.rerun_trace import TraceRecorder


def record(policy: PolicyAdapter, out: Path, faults: str | None = None, episodes: int = 1,
           seed: int = 0) -> dict[str, Any]:
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    out = Path(out)
    if out.suffix != ".rrd":
        raise UserError(f"--out must be a .rrd file, got {out}.")
    out.parent.mkdir(parents=True, exist_ok=True)
    base = policy.env
    env = FaultInjector(base, load_scenario(faults, base), seed=seed) if faults else base
    system = policy.system
    if system is not None:
        groups = {a: [int(i) for i in system.partition.cluster(a)] for a in system.partition.agents}
    else:
        groups = {policy.label: list(range(base.action_space.shape[0]))}
    tmp = out.with_name(out.stem + ".tmp.rrd")
    recorder = TraceRecorder(base, groups, tmp, application_id=f"modbot_{policy.label}")
    results = []
    try:
        for i in range(episodes):
            obs, info = env.reset(seed=seed + i)
            policy.reset()
            recorder.begin_episode(i, seed + i)
            recorder.fault_events(info)
            total, step = 0.0, 0
            while True:
                action = policy.act(obs, step)
                obs, reward, terminated, truncated, info = env.step(action)
                meta = system.meta_weights if system is not None and system.meta else None
                recorder.record_step(action, reward, info, meta)
                total += reward
                step += 1
                if terminated or truncated:
                    break
            recorder.end_episode()
            results.append({"seed": seed + i, "return": total,
                            "success": bool(info.get("success")), "steps": step})
    finally:
        recorder.close()
        if isinstance(env, FaultInjector):
            env.close()
    os.replace(tmp, out)
    return {"out": str(out), "policy": policy.label, "faults": faults, "episodes": results}
