"""Faults stage: the diagnosis's calibration file (`modbot diagnose calibrate`): the thresholds
of one robot, task preset, controller and partition, and the checks that refuse a file of
another (docs/diagnosis.md, Calibration)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import Field

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError
from modbot.spec.base import StrictModel, read_format_json
from modbot.spec.contact import FORCE_MODELS, ContactModel, LiftedContact

FORMAT = "modbot-diagnosis-calibration/1"


class Calibration(StrictModel):
    """The thresholds of one robot, task preset and controller (`modbot diagnose calibrate`)."""

    format: str = FORMAT
    robot: str
    preset: str
    controller: dict[str, Any]  # law, gains, observer gain, timing: what the residual depends on
    partition: list[list[str]] | None = None  # the calibrating policy's agents' DoFs, if any
    policy: str
    episodes: int = Field(ge=1)
    margin: float = Field(gt=0)
    # Per arm joint [N·m]: gripper open (r as it is) and closed (r projected off J_z).
    thresholds_free: list[float]
    thresholds_holding: list[float]
    # The same for the mean over the last `window` control steps of one regime: contacts give
    # short spikes, a fault a lasting offset, so this threshold can sit far lower.
    window: int = Field(4, ge=2, le=50)
    persistent_free: list[float]
    persistent_holding: list[float]
    # The most downward vertical force seen at the grip point per regime [N] (negative: down).
    force_floor_free: float
    force_floor_holding: float
    # The open-gripper regime split by height: above the table top by more than near_height [m]
    # (grip point, from the controller's model) nothing but the robot touches the robot, and
    # its thresholds sit near the model's own accuracy. None (files before the split): one
    # open-gripper regime, the free thresholds everywhere.
    near_height: float | None = Field(None, gt=0, le=10)
    thresholds_far: list[float] | None = None
    persistent_far: list[float] | None = None
    force_floor_far: float | None = None  # [N]; None: the open gripper's
    # What detection takes out of r near the table and while holding, before thresholds:
    # 'vertical' (a vertical force at the grip point while holding, nothing with the hand open)
    # or 'force' (any force at the grip point, the 3 rows of its linear Jacobian, in both: the
    # table's push and friction on an open or closed hand, a held object) or 'force-torsion'
    # (that, and while holding near the table a moment about the vertical at the hand: a cube
    # pressed on the table resists turning; docs/diagnosis.md §3). Isolation fits the residual
    # as it is either way. Files written before the switch are 'vertical'.
    contact: ContactModel = "vertical"
    # What the lifted regime takes out under a force model: every force at the grip point
    # ('force'; files before the key) or the held object's weight alone ('weight'), or every
    # force, and where a joint has just stopped also the weight alone, judged by
    # `thresholds_lifted_weight` ('weight-if-stopped').
    lifted: LiftedContact = "force"
    thresholds_lifted_weight: list[float] | None = None  # [N·m], 'weight-if-stopped' only
    # Early warning (`force` models only; None: files before it, or `vertical`): per regime
    # (free, holding) and joint, the largest nominal |projected r_j| per newton of grip force
    # [N·m/N], the force floored at EARLY_FORCE_FLOOR. A nominal residual that is large comes
    # with a large grip force, so a threshold that grows with the force, (1 + margin) · scale ·
    # max(|f|, floor) + 0.2 N·m, sits far below the fixed one while the hand barely touches:
    # detection uses the lower of the two; isolation waits for the fixed one (or EARLY_WAIT).
    early_scale_free: list[float] | None = None
    early_scale_holding: list[float] | None = None
    # The closed-gripper regime split by height as the open one is: more than near_height [m]
    # above the table top the hand carries what it holds and touches nothing else, so the
    # grasp's pushes on the cube and the table (tens of N·m for a learned policy) are not in
    # its thresholds. None (files before the split): the closed gripper's everywhere.
    thresholds_lifted: list[float] | None = None
    persistent_lifted: list[float] | None = None
    force_floor_lifted: float | None = None  # [N]
    early_scale_lifted: list[float] | None = None
    # Per arm joint, the most control steps in a row it stood still while its reference asked
    # for motion (modbot/faults/stall.py); a longer stall is a locked joint. None: files
    # before the stall watch, which detect locked joints from the residual alone.
    stall_steps: list[int] | None = None


def controller_fingerprint(env: ManipulatorEnv) -> dict[str, Any]:
    spec = env.spec_config
    c = env.controller
    return {"law": c.law, "kv": [round(float(k), 9) for k in c.kv],
            "observer_gain": spec.controller.observer.gain,
            "physics_dt": spec.timing.physics_dt, "substeps": spec.timing.substeps}


def save_calibration(calibration: Calibration, path: Path) -> None:
    from modbot.files import write_atomic

    path.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps(calibration.model_dump(), indent=2) + "\n")


# The file's per-joint threshold lists [N·m] (`thresholds_*`, `persistent_*`): checked on
# load, rescaled together by a margin (diagnosis_bench.with_margin).
THRESHOLD_KEYS: tuple[str, ...] = tuple(
    key for key in Calibration.model_fields if key.startswith(("thresholds_", "persistent_")))


def load_calibration(path: str | Path, env: ManipulatorEnv,
                     partition: list[list[str]] | None = None) -> Calibration:
    """Read a calibration file and check it belongs to `env` (robot, preset, controller) and,
    where both name one, to the same partition."""
    path = Path(path)
    cal = read_format_json(path, FORMAT, Calibration, "diagnosis calibration",
                           "modbot diagnose calibrate")
    n = env.n_arm
    if (cal.near_height is None) != (cal.thresholds_far is None) or \
            (cal.thresholds_far is None) != (cal.persistent_far is None):
        raise UserError(f"{path}: keys 'near_height', 'thresholds_far' and 'persistent_far' "
                        "come together (all three, or none for one open-gripper regime).")
    lifted = ("thresholds_lifted", "persistent_lifted", "force_floor_lifted")
    if len({getattr(cal, key) is None for key in lifted}) > 1 or \
            (cal.thresholds_lifted is not None and cal.near_height is None):
        raise UserError(f"{path}: keys 'thresholds_lifted', 'persistent_lifted' and "
                        "'force_floor_lifted' come together (all three, with 'near_height', or "
                        "none for one closed-gripper regime).")
    if (cal.lifted == "weight-if-stopped") != (cal.thresholds_lifted_weight is not None) or \
            (cal.lifted == "weight-if-stopped" and cal.thresholds_lifted is None):
        raise UserError(f"{path}: key 'thresholds_lifted_weight' comes with lifted "
                        "'weight-if-stopped' and the lifted regime's thresholds, and only with "
                        f"them (the file's lifted is {cal.lifted!r}).")
    for key in THRESHOLD_KEYS:
        values = getattr(cal, key)
        if values is None:
            continue
        if len(values) != n or not all(np.isfinite(values)) or min(values) <= 0:
            raise UserError(f"{path}: key '{key}' needs {n} positive finite thresholds [N·m], "
                            f"got {values!r}.")
    for key in ("early_scale_free", "early_scale_holding", "early_scale_lifted"):
        values = getattr(cal, key)
        if values is None:
            continue
        if cal.contact not in FORCE_MODELS:
            raise UserError(f"{path}: key '{key}' belongs to the 'force' contact model, but "
                            f"the file's contact is {cal.contact!r}.")
        if len(values) != n or not all(np.isfinite(values)) or min(values) < 0:
            raise UserError(f"{path}: key '{key}' needs {n} finite scales ≥ 0 [N·m/N], got "
                            f"{values!r}.")
    mine = {"robot": env.spec_config.robot.name, "preset": env.spec_config.preset,
            "controller": controller_fingerprint(env)}
    for key, value in mine.items():
        if getattr(cal, key) != value:
            raise UserError(f"{path}: calibrated for {key} {getattr(cal, key)!r}, but this env "
                            f"has {key} {value!r}; calibrate again for it (`modbot diagnose "
                            "calibrate`).")
    if partition is not None and cal.partition is not None and cal.partition != partition:
        raise UserError(f"{path}: calibrated with the partition {cal.partition}, but the policy "
                        f"has {partition}; calibrate with this policy.")
    return cal
