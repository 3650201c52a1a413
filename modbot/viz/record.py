"""Traces stage: record a policy's episodes (the one episode loop, modbot.eval.rollout, with a
trace recorder observing it) to a Rerun .rrd file (see rerun_trace.py for the layout). Faulted
episodes: pass the fault-injected env (modbot.faults.evaluate.record_under_faults does)."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.eval.rollout import Policy, run_episode
from modbot.viz.rerun_trace import TraceRecorder


def record(policy: Policy, out: Path, env=None, episodes: int = 1, seed: int = 0,
           faults: str | None = None, watch=None) -> dict[str, Any]:
    """Episodes seed, seed + 1, ... of `policy` in `env` (default: its own) to `out`; `faults`
    names the scenario `env` injects, for the result. `watch`: an object with `reset()` and
    `step(info)`, called after every step before the recorder (a fault diagnoser adds its
    thresholds and detection to `info`)."""
    if episodes < 1:
        raise UserError(f"--episodes must be at least 1, got {episodes}.")
    out = Path(out)
    if out.suffix != ".rrd":
        raise UserError(f"--out must be a .rrd file, got {out}.")
    out.parent.mkdir(parents=True, exist_ok=True)
    env = env if env is not None else policy.env
    system = policy.system
    tmp = out.with_name(out.stem + ".tmp.rrd")
    recorder = TraceRecorder(env.unwrapped, policy.groups, tmp,
                             application_id=f"modbot_{policy.label}")

    def on_step(action, reward, info):
        if watch is not None:
            watch.step(info)
        meta = system.meta_weights if system is not None and system.meta else None
        recorder.record_step(action, reward, info, meta)

    results = []
    try:
        for i in range(episodes):
            def on_reset(info, i=i):  # after the reset: the pose the episode starts from
                if watch is not None:
                    watch.reset()
                recorder.begin_episode(i, seed + i)
                recorder.fault_events(info)

            e = run_episode(env, policy, seed + i, on_reset=on_reset, on_step=on_step)
            recorder.end_episode()
            results.append({k: e[k] for k in ("seed", "return", "success", "steps")})
    finally:
        recorder.close()
    os.replace(tmp, out)
    return {"out": str(out), "policy": policy.label, "faults": faults, "episodes": results}
