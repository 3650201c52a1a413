"""Faults stage: calibrating the fault diagnosis on nominal episodes, and its benchmark
(`modbot diagnose calibrate | bench`, docs/diagnosis.md).

The benchmark runs a policy under every cell of a fault grid (arm joint × locked / free / weak k,
onsets at the start and mid-episode, payloads, swapped modules, encoder faults) with the
diagnoser watching, and scores it against the injected fault. A fault counts from the first
control step at which it removes more than 1 N·m (|clip(τ_cmd) − τ_applied| of a motor fault,
the constraint torque of a locked joint, read from MuJoCo for the scoring only: the diagnoser
never sees them); faults that never do are reported apart (`effective: false`), with whether
they changed the episode's outcome.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np
from tqdm import tqdm

from modbot.eval.rollout import Policy, run_episode, wilson_interval
from modbot.faults.diagnosis import (NEAR_HEIGHT, REFINE_STEPS, Calibration, Diagnoser,
                                     EmptyHand, LoadDirection, RegimeWindow,
                                     controller_fingerprint, hand_empty, project_off, regime,
                                     seen_residual, vertical_force)
from modbot.faults.diagnosis_calibration import THRESHOLD_KEYS
from modbot.faults.contact import EARLY_FORCE_FLOOR, grip_force
from modbot.faults.scenario import FaultInjector
from modbot.faults.stall import StallWatch, off_stops
from modbot.spec.contact import CONTACT_MODELS, FORCE_MODELS, LIFTED_CONTACTS
from modbot.spec.faults import FaultScenario

EFFECTIVE_TORQUE = 1.0  # [N·m]: a fault counts once it removes more than this
WEAK_SCALES = (0.75, 0.5, 0.25)


def _partition(policy: Policy) -> list[list[str]] | None:
    if policy.system is None:
        return None
    names = [s.name for s in policy.env.action_slices]
    return [[names[i] for i in idx] for idx in policy.groups.values()]


def calibrate(policy: Policy, episodes: int = 50, seed: int = 10_000, margin: float = 0.5,
              progress: bool = True, window: int = 4,
              near_height: float = NEAR_HEIGHT, contact: str = "force",
              stalls: bool = False, lifted: str = "weight-if-stopped") -> Calibration:
    """Thresholds from `episodes` nominal episodes of `policy`: per regime (gripper open far
    above the table, open near it, closed near it, closed far above it: see `regime`) and
    joint, (1 + margin) × the largest |r_j| seen (closed: projected off J_z) plus 0.2 N·m, and
    the same of its mean over `window` steps; the most downward vertical force seen per
    regime. A regime never seen gets the thresholds of the one next to it (far: the open
    gripper's near the table, lifted: the closed gripper's near it). The seeds
    default to a range no evaluation uses (evaluations start at 0), so calibration and
    benchmark episodes differ. `contact`: what is taken out of r near the table and while
    holding before the peaks are taken (Calibration.contact); `lifted`: what the lifted regime
    takes out under a force model (Calibration.lifted). `stalls`: also record each
    joint's longest stall (Calibration.stall_steps, modbot/faults/stall.py), which turns on
    the diagnosis of a longer one as a locked joint."""
    from modbot.errors import UserError

    if contact not in CONTACT_MODELS:  # before any episode runs
        raise UserError(f"calibration: contact model '{contact}' is not one of "
                        + ", ".join(f"'{m}'" for m in CONTACT_MODELS) + ".")
    if lifted not in LIFTED_CONTACTS:
        raise UserError(f"calibration: lifted '{lifted}' is not one of "
                        + ", ".join(f"'{m}'" for m in LIFTED_CONTACTS) + ".")
    env = policy.env.unwrapped
    if env.control_step.residual is None:
        raise UserError("calibration needs the momentum observer "
                        "(controller.observer.enabled: true).")
    load = LoadDirection(env)
    n = env.n_arm
    keys = ("far", "free", "holding", "lifted")
    peak = {k: np.zeros(n) for k in keys}
    lasting = {k: np.zeros(n) for k in keys}
    seen_in = dict.fromkeys(keys, 0)  # steps per regime
    floor = dict.fromkeys(keys, 0.0)

    recent = RegimeWindow(window, n)
    empty_hand = EmptyHand()
    early = {k: np.zeros(n) for k in ("free", "holding", "lifted")}  # max |seen_j| per N of grip
    # max |r off J_z| per regime ('weight-if-stopped'; the holding one where none lifted)
    weighed = {k: np.zeros(n) for k in ("holding", "lifted")}
    # (not named `stalls`: that is the switch, read again below)
    stall_watch, longest_stall = StallWatch(env), np.zeros(n, dtype=int)

    def on_step(action, reward, info):
        np.maximum(longest_stall, stall_watch.push(), out=longest_stall)
        r, _ = off_stops(env, env.control_step.residual)  # as the diagnoser sees it
        jz = load()
        holding = env.robot.has_gripper and env.last_action[n] > 0.0
        key = regime(holding, empty_hand.push(hand_empty(env)), load.height, near_height)
        seen = seen_residual(r, jz, load.linear, key, contact, load.twist, lifted)
        np.maximum(peak[key], np.abs(seen), out=peak[key])
        seen_in[key] += 1
        mean = recent.push(seen, key)
        if mean is not None:
            np.maximum(lasting[key], np.abs(mean), out=lasting[key])
        floor[key] = min(floor[key], vertical_force(r, jz))
        if lifted == "weight-if-stopped" and key in weighed:
            np.maximum(weighed[key], np.abs(project_off(r, jz)[0]), out=weighed[key])
        if contact in FORCE_MODELS and key in early:
            force = max(grip_force(r, load.linear), EARLY_FORCE_FLOOR)
            np.maximum(early[key], np.abs(seen) / force, out=early[key])

    def threshold(values: np.ndarray) -> list[float]:
        return ((1 + margin) * values + 0.2).round(4).tolist()

    for i in tqdm(range(episodes), desc="calibrating", unit="ep",
                  disable=not (progress and sys.stderr.isatty()), leave=False):
        recent.reset()
        stall_watch.reset()
        empty_hand.reset()
        run_episode(env, policy, seed + i, on_step=on_step)
    spec = env.spec_config
    return Calibration(robot=spec.robot.name, preset=spec.preset,
                       controller=controller_fingerprint(env), partition=_partition(policy),
                       policy=policy.label, episodes=episodes, margin=margin,
                       thresholds_free=threshold(peak["free"]),
                       thresholds_holding=threshold(peak["holding"]), window=window,
                       near_height=near_height, contact=contact, lifted=lifted,
                       # far: where nominal episodes never left the table, the near ones
                       thresholds_far=threshold(peak["far"] if seen_in["far"] else peak["free"]),
                       persistent_far=threshold(lasting["far"] if seen_in["far"]
                                                else lasting["free"]),
                       force_floor_far=round(floor["far"] if seen_in["far"] else floor["free"], 4),
                       persistent_free=threshold(lasting["free"]),
                       persistent_holding=threshold(lasting["holding"]),
                       force_floor_free=round(floor["free"], 4),
                       force_floor_holding=round(floor["holding"], 4),
                       # lifted: where nominal episodes never carried anything up, the closed
                       # gripper's near the table
                       **_lifted(peak, lasting, floor, seen_in, threshold),
                       stall_steps=[int(v) for v in longest_stall] if stalls else None,
                       thresholds_lifted_weight=threshold(weighed[_seen("lifted", seen_in)])
                       if lifted == "weight-if-stopped" else None,
                       # rounded up: a scale is an envelope, rounding down would cut it
                       **({f"early_scale_{k}": (np.ceil(early[_seen(k, seen_in)] * 1e5)
                                                / 1e5).tolist()
                           for k in early} if contact in FORCE_MODELS else {}))


def _seen(key: str, seen_in: dict[str, int]) -> str:
    """The regime whose peaks stand for `key`'s: lifted, never seen, takes the closed
    gripper's near the table."""
    return "holding" if key == "lifted" and not seen_in["lifted"] else key


def _lifted(peak, lasting, floor, seen_in, threshold) -> dict[str, Any]:
    key = _seen("lifted", seen_in)
    return {"thresholds_lifted": threshold(peak[key]),
            "persistent_lifted": threshold(lasting[key]),
            "force_floor_lifted": round(floor[key], 4)}


def default_cells(env, onsets: tuple[int, ...] | None = None) -> list[dict[str, Any]]:
    """The benchmark grid: every arm joint × locked / free / weak k ∈ WEAK_SCALES × onsets,
    payloads of 0.5 and 1.0 kg, swapped modules at the elbow and wrist, and each encoder fault
    at the shoulder; plus the nominal cell (false alarms)."""
    mid = env.episode_steps // 2
    onsets = onsets if onsets is not None else (0, mid)
    cells = [{"name": "nominal", "faults": []}]
    for onset in onsets:
        for joint in env.robot.arm_joints:
            kinds = [("locked", {"type": "locked_joint", "params": {"joint": joint}}),
                     ("free", {"type": "free_joint", "params": {"joint": joint}})]
            kinds += [(f"weak{k}", {"type": "weak_motor", "params": {"joint": joint, "scale": k}})
                      for k in WEAK_SCALES]
            for kind, fault in kinds:
                cells.append({"name": f"{kind}-{joint}-at{onset}",
                              "faults": [{**fault, "onset_step": onset}]})
        for mass in (0.5, 1.0):
            cells.append({"name": f"payload{mass}-at{onset}", "faults": [
                {"type": "payload", "params": {"mass": mass}, "onset_step": onset}]})
    joints = env.robot.arm_joints
    for joint in (joints[len(joints) // 2], joints[-2]):
        cells.append({"name": f"swapped-{joint}", "faults": [
            {"type": "swapped_module", "params": {"joint": joint, "mass_scale": 3.0,
                                                  "length_scale": 1.3}}]})
    for kind in ("encoder_bias", "encoder_noise", "encoder_stuck", "encoder_dropout"):
        cells.append({"name": f"{kind}-{joints[1]}", "faults": [
            {"type": kind, "params": {"joint": joints[1]}, "onset_step": mid}]})
    return cells


def _truth(cell: dict[str, Any], env) -> dict[str, Any]:
    if not cell["faults"]:
        return {"kind": "nominal", "joint": None, "onset": None, "scale": None,
                "joint_index": None}
    fault = cell["faults"][0]
    joint = fault["params"].get("joint")
    scale = fault["params"].get("scale", 0.0 if fault["type"] == "free_joint" else None)
    return {"kind": fault["type"], "joint": joint, "onset": fault.get("onset_step", 0),
            "scale": scale,
            "joint_index": list(env.robot.arm_joints).index(joint) if joint else None}


def lock_torque(env, joint: str) -> float:
    """What a locked joint's lock holds [N·m] (scoring only): the lesser of its equality
    constraint's force and the joint's whole constraint torque. The whole torque alone also
    holds the contacts' share at that joint (a held cube loads the elbow by about 1 N·m), which
    no lock causes; the lock's force alone, where the lock closes a loop through the grasped
    cube and the table, carries internal forces of up to thousands of N·m that the contacts
    cancel and nothing outside the loop feels."""
    data = env.data
    eq = env.model.equality(f"lock_{joint}").id
    n = data.nefc
    rows = (data.efc_type[:n] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & (data.efc_id[:n] == eq)
    lock = float(np.abs(data.efc_force[:n][rows]).sum())
    whole = abs(float(data.qfrc_constraint[env.index.arm_qvel[env.robot.arm_joints.index(joint)]]))
    return min(lock, whole)


EXPECTED_CLASS = {"locked_joint": "locked", "free_joint": "free", "weak_motor": "weak",
                  "payload": "payload", "swapped_module": "model_mismatch"}


def run_cell(policy: Policy, cell: dict[str, Any], calibration: Calibration, episodes: int,
             seed: int, lasting: bool = False, defer_steps: int = 0,
             refine_steps: int = REFINE_STEPS) -> dict[str, Any]:
    base = policy.env.unwrapped
    truth = _truth(cell, base)
    env = base if not cell["faults"] else FaultInjector(
        base, FaultScenario.model_validate({"name": cell["name"], "faults": cell["faults"]}),
        seed=seed)
    diagnoser = Diagnoser(base, calibration, policy.groups, lasting=lasting,
                          defer_steps=defer_steps, refine_steps=refine_steps)
    agent_of = {j: a for a, idx in policy.groups.items() for j in idx}
    records = []
    for i in range(episodes):
        state = {"step": 0, "effective": None, "visible": None, "diagnosis": None}
        diagnoser.reset()

        def on_step(action, reward, info, state=state):
            t = state["step"]
            state["step"] += 1
            j = truth.get("joint_index")
            torque = None  # what the fault takes from (or holds at) its joint [N·m]
            if truth["kind"] in ("weak_motor", "free_joint") and t >= truth["onset"]:
                c = base.controller
                torque = abs(float(np.clip(base.last_commanded_torque[j], -c.effort[j],
                                           c.effort[j])) - float(base.applied_torque[j]))
            elif truth["kind"] == "locked_joint" and t >= truth["onset"]:
                torque = lock_torque(base, truth["joint"])
            elif truth["kind"] not in ("nominal",) and t >= (truth["onset"] or 0) and \
                    state["effective"] is None and truth["kind"] not in (
                        "weak_motor", "free_joint", "locked_joint"):
                state["effective"] = t
            if torque is not None and torque > EFFECTIVE_TORQUE and state["effective"] is None:
                state["effective"] = t
            found = diagnoser.update()
            # Visible: the fault's torque alone, as a residual at its joint, would pass this
            # step's fixed thresholds (after what the regime takes out for contact): before
            # that no threshold with these false alarms sees it. A secondary figure beside the
            # goal's 1 N·m. Scoring only, like the effective step: the torque is MuJoCo's,
            # which the diagnoser never reads.
            if torque is not None and state["visible"] is None and torque > EFFECTIVE_TORQUE:
                alone = np.zeros(base.n_arm)
                alone[j] = torque
                if diagnoser.passes_thresholds(alone):
                    state["visible"] = t
            if found is not None and state["diagnosis"] is None:
                state["diagnosis"] = found

        episode = run_episode(env, policy, seed + i, on_step=on_step)
        d = diagnoser.outcome()  # a detection still waiting for the lift: its fit at the alarm
        rec = {"seed": seed + i, "success": episode["success"],
               "effective_step": state["effective"], "visible_step": state["visible"],
               "diagnosis": None if d is None else
               d.as_dict()}
        if d is not None:
            onset = truth["onset"]
            rec["false_alarm"] = onset is None or d.step < onset
            rec["delay_steps"] = None if state["effective"] is None else \
                d.step - state["effective"]
            if truth["joint_index"] is not None:
                rec["correct_joint"] = d.joint_index == truth["joint_index"]
                rec["correct_agent"] = d.joint_index is not None and \
                    agent_of.get(d.joint_index) == agent_of.get(truth["joint_index"])
            rec["correct_class"] = d.fault_class == EXPECTED_CLASS.get(truth["kind"])
            if truth["scale"] is not None and d.fault_class in ("weak", "free") and \
                    d.severity is not None:
                rec["severity_error"] = d.severity - truth["scale"]
        else:
            rec["false_alarm"] = False
        records.append(rec)
    if env is not base:
        env.close()
    return {"cell": cell["name"], "truth": {k: v for k, v in truth.items()
                                            if k != "joint_index"},
            **cell_figures(records, truth, base.control_dt), "episodes": records}


def _rate(values: list[bool]) -> float | None:
    return float(np.mean(values)) if values else None


def cell_figures(records: list[dict[str, Any]], truth: dict[str, Any],
                 control_dt: float) -> dict[str, Any]:
    """The figures of one cell, over its effective episodes (nominal: false alarms)."""
    if truth["kind"] == "nominal":
        # Where the alarms fall: in the episodes the policy failed (a learned policy pressing
        # the held cube on the table, docs/diagnosis.md §3) or in ones it succeeded.
        failed = [r for r in records if not r["success"]]
        return {"episodes_n": len(records), "false_alarm_rate":
                _rate([r["diagnosis"] is not None for r in records]),
                "failed_n": len(failed),
                "false_alarms_in_failed_n": sum(r["diagnosis"] is not None for r in failed)}
    effective = [r for r in records if r["effective_step"] is not None]
    detected = [r for r in effective if r["diagnosis"] is not None and not r["false_alarm"]]
    delays = [r["delay_steps"] for r in detected if r["delay_steps"] is not None]
    # Control steps from the effective step to the isolation (later than the detection where
    # the table's contact hid the joint and isolation waited for the lift).
    isolation_delays = [r["diagnosis"]["isolated_step"] - r["effective_step"] for r in detected
                        if r["diagnosis"]["isolated_step"] is not None]
    within = [r for r in detected if r["delay_steps"] is not None and r["delay_steps"] <= 2]
    # Of the episodes where the fault's torque rose above its joint's threshold: detected at
    # most 2 steps after it did (files before the field have no visible steps: None).
    visible = [r for r in effective if r.get("visible_step") is not None]
    prompt = [r for r in visible if r in detected and
              r["diagnosis"]["step"] - r["visible_step"] <= 2]
    severity = [abs(r["severity_error"]) for r in detected if "severity_error" in r]
    ineffective = [r for r in records if r["effective_step"] is None]
    return {
        "episodes_n": len(records), "effective_n": len(effective),
        "detection_rate": _rate([r in detected for r in effective]),
        "detected_within_2_steps_rate": _rate([r in within for r in effective]),
        "visible_n": len(visible),
        "detected_within_2_steps_of_visible_rate": _rate([r in prompt for r in visible]),
        "median_delay_steps": float(np.median(delays)) if delays else None,
        "median_delay_ms": float(np.median(delays)) * control_dt * 1e3 if delays else None,
        "isolation_accuracy": _rate([r["correct_joint"] for r in detected
                                     if "correct_joint" in r]),
        "median_isolation_delay_steps": float(np.median(isolation_delays))
        if isolation_delays else None,
        "agent_accuracy": _rate([r["correct_agent"] for r in detected if "correct_agent" in r]),
        "class_accuracy": _rate([r["correct_class"] for r in detected]),
        "severity_within_0.1_rate": _rate([e <= 0.1 for e in severity]),
        "median_severity_error": float(np.median(severity)) if severity else None,
        "false_alarm_rate": _rate([r["false_alarm"] for r in records]),
        "ineffective_n": len(ineffective),
        "ineffective_success_rate": _rate([r["success"] for r in ineffective]),
    }


def bench(policy: Policy, calibration: Calibration, cells: list[dict[str, Any]],
          episodes: int, seed: int = 0, progress: bool = True, lasting: bool = False,
          defer_steps: int = 0, refine_steps: int = REFINE_STEPS) -> dict[str, Any]:
    """Every cell on the same seeded episodes; overall figures pooled over the fault cells."""
    results = [run_cell(policy, cell, calibration, episodes, seed, lasting, defer_steps,
                        refine_steps)
               for cell in tqdm(cells, desc="diagnosis cells", unit="cell",
                                disable=not (progress and sys.stderr.isatty()))]
    faulted = [r for r in results if r["truth"]["kind"] not in ("nominal",)]
    pooled = [e for r in faulted for e in r["episodes"]]
    nominal = [r for r in results if r["truth"]["kind"] == "nominal"]
    figures = cell_figures(pooled, {"kind": "pooled"}, policy.env.unwrapped.control_dt) \
        if pooled else {}
    false_alarm = nominal[0]["false_alarm_rate"] if nominal else None
    return {"policy": policy.label, "episodes_per_cell": episodes, "seed": seed,
            "settings": {"lasting": lasting, "defer_steps": defer_steps,
                         "refine_steps": refine_steps},
            "calibration": {"policy": calibration.policy, "episodes": calibration.episodes},
            "detection_rate": figures.get("detection_rate"),
            "median_delay_steps": figures.get("median_delay_steps"),
            "isolation_accuracy": figures.get("isolation_accuracy"),
            "false_alarm_rate": false_alarm,
            "overall": figures, "cells": results}


def _alarmed_episodes(records: list[dict[str, Any]], most: int = 20) -> list[str]:
    """With --per-episode: the nominal episodes that raised an alarm, to replay one with
    `modbot record ... --calibration CAL --seed SEED` and look at its residual panels."""
    alarmed = [r for r in records if r.get("diagnosis") is not None]
    if not alarmed:
        return []
    lines = ["    alarmed (seed: step, diagnosis, outcome; `modbot record --seed SEED` "
             "replays one):"]
    for r in alarmed[:most]:
        d = r["diagnosis"]
        what = d["fault_class"] + (f" at {d['joint']}" if d.get("joint") else "")
        lines.append(f"      {r['seed']}: step {d['step']}, {what}, "
                     f"{'succeeded' if r['success'] else 'failed'}")
    if len(alarmed) > most:
        lines.append(f"      ... and {len(alarmed) - most} more (in --json and the --out file)")
    return lines


def format_bench(result: dict[str, Any]) -> str:
    def pct(x):
        return "–" if x is None else f"{x:.0%}"

    lines = [f"diagnosis benchmark: policy '{result['policy']}', {result['episodes_per_cell']} "
             f"episodes per cell (seeds {result['seed']}+)",
             f"  {'cell':<34} {'eff':>4} {'detect':>7} {'≤2 st':>6} {'≤2 vis':>6} {'delay':>6} "
             f"{'isol.':>6} {'joint':>6} {'agent':>6} {'class':>6} {'k±0.1':>6} {'false':>6}"]
    for r in result["cells"]:
        if r["truth"]["kind"] == "nominal":  # the count too: 1 of 200 is no "0%"
            n, rate = r["episodes_n"], r["false_alarm_rate"]
            count = "–" if rate is None else f"{round(rate * n)}"
            share = "–" if rate is None else f"{rate:.1%}, Wilson 95 % interval " + \
                "{:.1%}-{:.1%}".format(*wilson_interval(round(rate * n), n))
            failed = r.get("failed_n")  # absent in files before the field
            where = "" if failed is None or rate is None else "; no failed episode" \
                if failed == 0 else f"; {failed} failed episodes, " \
                f"{r['false_alarms_in_failed_n']} of them with an alarm"
            lines.append(f"  {r['cell']:<34} false alarms in {count} of {n} nominal episodes "
                         f"({share}{where})")
            lines.extend(_alarmed_episodes(r.get("episodes", [])))
            continue
        delay = "–" if r["median_delay_steps"] is None else f"{r['median_delay_steps']:.0f}"
        isolated = r.get("median_isolation_delay_steps")  # absent in files before the field
        isolated = "–" if isolated is None else f"{isolated:.0f}"
        lines.append(f"  {r['cell']:<34} {r['effective_n']:>4} {pct(r['detection_rate']):>7} "
                     f"{pct(r['detected_within_2_steps_rate']):>6} "
                     f"{pct(r.get('detected_within_2_steps_of_visible_rate')):>6} "
                     f"{delay:>6} {isolated:>6} "
                     f"{pct(r['isolation_accuracy']):>6} {pct(r['agent_accuracy']):>6} "
                     f"{pct(r['class_accuracy']):>6} {pct(r['severity_within_0.1_rate']):>6} "
                     f"{pct(r['false_alarm_rate']):>6}")
    lines.append("  (delay: control steps from the fault's effective step to the detection; "
                 "isol.: to the isolation; ≤2 vis: detected within 2 steps of the fault's "
                 "torque passing its joint's threshold)")
    lines.append(f"overall: detection {pct(result['detection_rate'])}, median delay "
                 f"{result['median_delay_steps']} control steps, isolation "
                 f"{pct(result['isolation_accuracy'])}, false alarms in "
                 + ("–" if result["false_alarm_rate"] is None else
                    f"{result['false_alarm_rate']:.1%}") + " of nominal episodes")
    return "\n".join(lines)


def write_json(path: Path, data: dict[str, Any]) -> None:
    import json

    from modbot.files import write_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(data, indent=1, default=float) + "\n")


def with_margin(calibration: Calibration, margin: float) -> Calibration:
    """The calibration's thresholds for another margin: (1 + margin) × the same nominal peaks
    + 0.2 N·m (the peaks are recovered from the thresholds), every per-joint threshold list of
    the file (`thresholds_*`, `persistent_*`: one added later is scaled too); the early
    warning's scales read the margin where they are used."""
    def scale(values: list[float]) -> list[float]:
        return [round((v - 0.2) / (1 + calibration.margin) * (1 + margin) + 0.2, 4)
                for v in values]

    return calibration.model_copy(update={
        "margin": margin, **{key: scale(getattr(calibration, key)) for key in THRESHOLD_KEYS
                             if getattr(calibration, key) is not None}})


def tradeoff(policy: Policy, calibration: Calibration, margins: list[float],
             cells: list[dict[str, Any]], episodes: int, seed: int = 0,
             progress: bool = True) -> dict[str, Any]:
    """False alarms against detection delay over threshold margins: the benchmark per margin."""
    points = []
    for margin in margins:
        result = bench(policy, with_margin(calibration, margin), cells, episodes, seed,
                       progress=False)
        points.append({"margin": margin, "false_alarm_rate": result["false_alarm_rate"],
                       "median_delay_steps": result["median_delay_steps"],
                       "detection_rate": result["detection_rate"],
                       "detected_within_2_steps_rate":
                           result["overall"].get("detected_within_2_steps_rate"),
                       "isolation_accuracy": result["isolation_accuracy"]})
        if progress and sys.stderr.isatty():
            print(f"margin {margin}: {points[-1]}", file=sys.stderr)
    return {"policy": policy.label, "episodes_per_cell": episodes, "points": points}


def plot_tradeoff(result: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    points = result["points"]
    margins = [p["margin"] for p in points]
    fig, ax = plt.subplots(figsize=(7, 4))
    for key, label in (("false_alarm_rate", "nominal episodes with a false alarm"),
                       ("detected_within_2_steps_rate", "faults detected within 2 control steps"),
                       ("isolation_accuracy", "detected faults at the correct joint")):
        ax.plot(margins, [100 * (p[key] or 0.0) for p in points], "o-", label=label)
    ax.set_xlabel("threshold margin m (threshold = (1 + m) × nominal peak + 0.2 N·m)")
    ax.set_ylabel("%")
    ax.set_ylim(-3, 103)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"diagnosis thresholds: {result['policy']}, {result['episodes_per_cell']} "
                 "episodes per cell", fontsize=10)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    from modbot.files import atomic_path

    with atomic_path(out) as tmp:
        fig.savefig(tmp, dpi=120)
    plt.close(fig)
