"""Benchmark: the env step (controller at every substep, observation, reward) against raw
`mj_step` of the same substeps, measured side by side in one run, and the reset time.

The action sequence is the scripted expert's (so contacts, grasp and lift are all exercised).
Each control step of that episode is replayed twice from the same recorded state: once through
`env.step`, once as `substeps` plain `mj_step` calls holding the controls the env started from.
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
    """Expert actions, and the full state each control step started from."""
    expert = ScriptedExpert(env)
    obs, _ = env.reset(seed=seed)
    actions, states = [], []
    d = env.data
    for _ in range(env.episode_steps):
        a = expert.act(obs)
        states.append((d.qpos.copy(), d.qvel.copy(), d.act.copy(), d.ctrl.copy(),
                       d.qacc_warmstart.copy(), env.control_step.prev_ref.copy()))
        obs, *_ = env.step(a)
        actions.append(a)
    return np.array(actions), states


def _restore(env, state) -> None:
    d = env.data
    qpos, qvel, act, ctrl, warmstart, prev_ref = state
    d.qpos[:], d.qvel[:], d.act[:], d.ctrl[:], d.qacc_warmstart[:] = qpos, qvel, act, ctrl, warmstart
    env.control_step.prev_ref[:] = prev_ref
    mujoco.mj_forward(env.model, d)


def _paired_round(env, actions, states, substeps: int) -> tuple[float, float]:
    """Per control step, from the same restored state: one env step, then the raw substeps.

    Pairing at millisecond granularity makes the ratio robust to a shared machine's noise.
    """
    m, d = env.model, env.data
    step, mj_step, clock = env.step, mujoco.mj_step, time.perf_counter
    t_env = t_raw = 0.0
    for a, state in zip(actions, states):
        _restore(env, state)
        start = clock()
        step(a)
        t_env += clock() - start
        _restore(env, state)
        start = clock()
        for _ in range(substeps):
            mj_step(m, d)
        t_raw += clock() - start
    return t_env, t_raw


# Where an env step's time goes, in the order env.step spends it (modbot.envs.manipulator).
PARTS = ("physics", "controller", "observation", "reward", "rest")


def _breakdown_round(env, actions, states, substeps: int) -> dict[str, float]:
    """Per control step, from the same restored state: raw physics; the control step alone
    (gripper command, torque law at every substep, physics); then the observation and the reward
    terms of the state it reached; and a whole env step. `controller` is the control step less
    the raw physics, `rest` the env step less the other parts (action checks, the divergence
    check, the info dict). Total seconds over the episode."""
    u = env.unwrapped
    m, d, clock = u.model, u.data, time.perf_counter
    control, cmd, scale, n_arm = u.control_step, u.control_step.cmd, u.velocity_scale, u.n_arm
    t = dict.fromkeys(("physics", "control_step", "observation", "reward", "env_step"), 0.0)
    for a, state in zip(actions, states):
        _restore(env, state)
        start = clock()
        for _ in range(substeps):
            mujoco.mj_step(m, d)
        t["physics"] += clock() - start
        _restore(env, state)
        clipped = np.minimum(np.maximum(a, -1.0), 1.0)
        start = clock()
        u._set_gripper(clipped)
        np.multiply(clipped[:n_arm], scale, out=cmd)
        control.step()
        t["control_step"] += clock() - start
        start = clock()
        u._observe()
        t["observation"] += clock() - start
        start = clock()
        u._task_reward(clipped)
        t["reward"] += clock() - start
        _restore(env, state)
        start = clock()
        env.step(a)
        t["env_step"] += clock() - start
    return t


def _bench_cases(config: str, rounds: int, episode_steps: int | None, seed: int,
                 backend: str, breakdown: bool = False) -> tuple[list[dict[str, Any]], float]:
    cases, reset_ms = [], None
    for name, substeps, dt in CASES:
        # Keep the simulated duration of the expert's episode (2.4 s) whatever the substeps.
        steps = episode_steps or max(1, round(2.4 / (dt * substeps)))
        spec = load_env_spec(config, {"timing": {"physics_dt": dt, "substeps": substeps,
                                                 "episode_steps": steps},
                                      "controller": {"backend": backend}})
        env = make_env(spec)
        actions, states = _record_episode(env, seed)
        timings = [_paired_round(env, actions, states, substeps) for _ in range(rounds)]
        t_env = float(np.median([t for t, _ in timings]))
        t_raw = float(np.median([t for _, t in timings]))
        n = len(actions)
        cases.append({"name": name, "substeps": substeps, "control_hz": 1.0 / (dt * substeps),
                      "backend": "compiled" if env.unwrapped.controller.compiled else "python",
                      "env_steps_per_s": n / t_env, "physics_steps_per_s": n * substeps / t_raw,
                      "sim_seconds_per_s": n * dt * substeps / t_env,
                      "ratio": t_env / t_raw})
        if breakdown:
            parts = [_breakdown_round(env, actions, states, substeps) for _ in range(rounds)]
            us = {k: float(np.median([p[k] for p in parts])) / n * 1e6 for k in parts[0]}
            cases[-1]["breakdown_us"] = {
                "physics": us["physics"], "controller": us["control_step"] - us["physics"],
                "observation": us["observation"], "reward": us["reward"],
                "rest": us["env_step"] - us["control_step"] - us["observation"] - us["reward"],
                "env_step": us["env_step"]}
        if reset_ms is None:
            t0 = time.perf_counter()
            for i in range(200):
                env.reset(seed=i)
            reset_ms = (time.perf_counter() - t0) / 200 * 1e3
    return cases, reset_ms


def bench_env(config: str = "default", rounds: int = 5, episode_steps: int | None = None,
              seed: int = 0, compare_python: bool = False,
              breakdown: bool = False) -> dict[str, Any]:
    """`cases`: the controller as configured (compiled where it builds); with `compare_python`
    also `python_law_cases`, the same cases with the Python law, measured in the same run; with
    `breakdown` each case also has `breakdown_us`, the µs per env step of each part (PARTS)."""
    cases, reset_ms = _bench_cases(config, rounds, episode_steps, seed, "auto", breakdown)
    result = {"config": config, "rounds": rounds, "cases": cases, "reset_ms": reset_ms}
    if compare_python:
        result["python_law_cases"] = _bench_cases(config, rounds, episode_steps, seed,
                                                  "python")[0]
    return result


def bench_observer(config: str = "learn", rounds: int = 5, seed: int = 0,
                   backend: str = "auto") -> dict[str, Any]:
    """The momentum observer's cost (modbot.control.observer): per control step of the expert's
    episode, from the same restored state, one env step with the observer and one without,
    alternating. `ratio` is on/off of the summed times (goal: ≤ 1.05)."""
    envs = {on: make_env(load_env_spec(config, {"controller": {
        "backend": backend, "observer": {"enabled": on}}})) for on in (True, False)}
    actions, states = _record_episode(envs[True], seed)
    ratios, times = [], {True: [], False: []}
    for _ in range(rounds):
        t = {True: 0.0, False: 0.0}
        for a, state in zip(actions, states):
            for on in (True, False):
                env = envs[on]
                _restore(env, state)
                start = time.perf_counter()
                env.step(a)
                t[on] += time.perf_counter() - start
        ratios.append(t[True] / t[False])
        for on in t:
            times[on].append(t[on] / len(actions) * 1e6)
    u = envs[True].unwrapped
    return {"config": config, "rounds": rounds, "substeps": u.substeps,
            "control_hz": 1.0 / u.control_dt,
            "backend": "compiled" if u.controller.compiled else "python",
            "step_us_observer_on": float(np.median(times[True])),
            "step_us_observer_off": float(np.median(times[False])),
            "ratio": float(np.median(ratios))}


def format_observer_bench(r: dict[str, Any]) -> str:
    return (f"momentum observer cost (preset '{r['config']}', {r['control_hz']:.0f} Hz, "
            f"{r['substeps']} substeps, {r['backend']} step, median of {r['rounds']} rounds, "
            f"paired per control step): {r['step_us_observer_on']:.0f} µs per env step with it, "
            f"{r['step_us_observer_off']:.0f} µs without, ratio {r['ratio']:.3f}")


def format_bench(result: dict[str, Any]) -> str:
    lines = [f"modbot env benchmark (preset '{result['config']}', median of {result['rounds']} "
             "rounds, env and raw paired per control step)"]
    for c in result["cases"] + result.get("python_law_cases", []):
        lines.append(f"  {c['name']}, {c['backend']} law: {c['env_steps_per_s']:.0f} env steps/s, "
                     f"{c['physics_steps_per_s']:.0f} raw mj_step/s, "
                     f"env/raw ratio {c['ratio']:.2f}, {c['sim_seconds_per_s']:.1f} sim-s per wall-s")
        if "breakdown_us" in c:
            b = c["breakdown_us"]
            lines.append("    per env step [µs]: " + ", ".join(
                f"{k} {b[k]:.1f} ({b[k] / b['env_step']:.0%})" for k in PARTS)
                + f"; env step {b['env_step']:.1f}")
    lines.append(f"  reset: {result['reset_ms']:.3f} ms")
    return "\n".join(lines)
