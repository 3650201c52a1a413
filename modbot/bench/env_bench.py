"""Benchmark: the env step (controller at every substep, observation, reward) against raw
`mj_step` of the same substeps, measured side by side in one run, and the reset time.

The action sequence is the scripted expert's (so contacts, grasp and lift are all exercised);
the raw loop runs the same substeps from the same recorded states, with the env's torques.
"""

from __future__ import annotations

import time
from typing import Any

import mujoco
import numpy as np

from modbot.envs import make_env
from modbot.expert.scripted import ScriptedExpert
from modbot.spec.env import load_env_spec

CASES = (("paper timing: 2 ms x 2 substeps (250 Hz)", 2, 0.002),
         ("robosuite timing: 2 ms x 25 substeps (20 Hz)", 25, 0.002))


def _record_episode(env, seed: int) -> tuple[np.ndarray, list[tuple[np.ndarray, ...]]]:
    """Expert actions, and per control step the state it started from and the last controls."""
    expert = ScriptedExpert(env)
    obs, _ = env.reset(seed=seed)
    actions, states = [], []
    d = env.data
    for _ in range(env.episode_steps):
        a = expert.act(obs)
        start = (d.qpos.copy(), d.qvel.copy(), d.act.copy())
        obs, *_ = env.step(a)
        actions.append(a)
        states.append(start + (d.ctrl.copy(),))
    return np.array(actions), states


def _time_env(env, actions: np.ndarray, seed: int) -> float:
    env.reset(seed=seed)
    step = env.step
    start = time.perf_counter()
    for a in actions:
        step(a)
    return time.perf_counter() - start


def _time_raw(env, states, seed: int, substeps: int) -> float:
    """Raw physics over the same states: each control step restarts from the env's recorded
    state (so contacts match the env's trajectory), then `substeps` plain `mj_step` calls."""
    env.reset(seed=seed)
    m, d = env.model, env.data
    total = 0.0
    for qpos, qvel, act, ctrl in states:
        d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:] = qpos, qvel, act, ctrl
        start = time.perf_counter()
        for _ in range(substeps):
            mujoco.mj_step(m, d)
        total += time.perf_counter() - start
    return total


def bench_env(config: str = "default", rounds: int = 5, episode_steps: int | None = None,
              seed: int = 0) -> dict[str, Any]:
    cases = []
    reset_ms = None
    for name, substeps, dt in CASES:
        # Keep the simulated duration of the expert's episode (2.4 s) whatever the substeps.
        steps = episode_steps or max(1, round(2.4 / (dt * substeps)))
        spec = load_env_spec(config, {"timing": {"physics_dt": dt, "substeps": substeps,
                                                 "episode_steps": steps}})
        env = make_env(spec)
        actions, ctrls = _record_episode(env, seed)
        env_times, raw_times = [], []
        for _ in range(rounds):  # interleaved, so machine noise hits both alike
            env_times.append(_time_env(env, actions, seed))
            raw_times.append(_time_raw(env, ctrls, seed, substeps))
        t_env, t_raw = float(np.median(env_times)), float(np.median(raw_times))
        n = len(actions)
        cases.append({"name": name, "substeps": substeps, "control_hz": 1.0 / (dt * substeps),
                      "env_steps_per_s": n / t_env, "physics_steps_per_s": n * substeps / t_raw,
                      "sim_seconds_per_s": n * dt * substeps / t_env,
                      "ratio": t_env / t_raw})
        if reset_ms is None:
            t0 = time.perf_counter()
            for i in range(200):
                env.reset(seed=i)
            reset_ms = (time.perf_counter() - t0) / 200 * 1e3
    return {"config": config, "rounds": rounds, "cases": cases, "reset_ms": reset_ms}


def format_bench(result: dict[str, Any]) -> str:
    lines = [f"modbot env benchmark (preset '{result['config']}', median of {result['rounds']} "
             "interleaved rounds)"]
    for c in result["cases"]:
        lines.append(f"  {c['name']}: {c['env_steps_per_s']:.0f} env steps/s, "
                     f"{c['physics_steps_per_s']:.0f} raw mj_step/s, "
                     f"env/raw ratio {c['ratio']:.2f}, {c['sim_seconds_per_s']:.1f} sim-s per wall-s")
    lines.append(f"  reset: {result['reset_ms']:.3f} ms")
    return "\n".join(lines)
