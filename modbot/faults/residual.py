"""Faults stage: what the diagnosis judges the momentum observer's residual by (docs/diagnosis.md):
the record of a diagnosis, the load direction J_z of the grip point (from the controller's
Pinocchio model), the regimes a step is judged in, the projections off a known load, and the
swapped-module hypotheses. modbot.faults.diagnosis's Diagnoser puts them together per step.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin

from modbot.envs.manipulator import ManipulatorEnv
from modbot.faults.contact import contact_basis, project_off_basis
from modbot.spec.contact import FORCE_MODELS

GRAVITY = 9.81  # [m/s²]
FAULT_CLASSES = ("locked", "free", "weak", "model_mismatch", "payload")


@dataclass
class Diagnosis:
    step: int  # control step of detection (0-based)
    fault_class: str  # one of FAULT_CLASSES
    joint: str | None  # the isolated arm joint (None for a payload)
    joint_index: int | None
    agent: str | None  # the agent that drives that joint (through the policy's partition)
    severity: float | None  # k of a motor fault, kg of a payload, N·m of a mismatch
    confidence: float  # 1 − (error of the best hypothesis / error of the second best), 0..1
    fault_torque: float  # the isolated joint's fault torque s [N·m] (payload: f_z [N])
    isolated_step: int | None = None  # the control step isolation settled on it
    history: list[float] = field(default_factory=list)
    module: bool = False  # a swapped module's fit isolated it (no motor-fault refinement)

    def as_dict(self) -> dict[str, Any]:
        return {k: getattr(self, k) for k in ("step", "isolated_step", "fault_class", "joint",
                                              "joint_index", "agent", "severity", "confidence",
                                              "fault_torque")}


class SeverityFit:
    """A motor's k by least squares over the steps since its isolation: the torque the motor
    gave, s + τ̄ (fault torque s plus the filtered clipped commanded torque τ̄, both through the
    residual's filter), as k times what it scales. Two hypotheses of where the drive's limit
    acts: the motor scales the clipped command (k·τ̄) or the law's own torque (k·τ̄_law, as
    modbot's motor map does: modbot.control.motors), which differ only where the law asks more
    than the drive's limit (a weak shoulder in a sagging arm asks 200 of its 87 N·m). The law's
    gives k where it fits clearly better (half the error), else the clipped one's; where the
    law never passed the limit they are one and the same, k = 1 + Σ s·τ̄ / Σ τ̄²."""

    def __init__(self):
        self.sums = np.zeros(6)  # Σ y·τ̄, Σ τ̄², Σ y·τ̄_law, Σ τ̄_law², Σ y² (y = s + τ̄), steps

    def start(self, s: float, commanded: float, law: float) -> None:
        self.sums[:] = 0.0
        self.push(s, commanded, law)

    def push(self, s: float, commanded: float, law: float) -> None:
        y = s + commanded
        self.sums += (y * commanded, commanded * commanded, y * law, law * law, y * y, 1)

    def k(self) -> float | None:
        yc, cc, yl, ll, yy, n = self.sums
        if cc < 1e-6:
            return None
        k_clipped = float(yc / cc)
        # Least-squares errors of the two one-parameter fits, Σy² − (Σ y·x)² / Σ x². One step
        # fits either exactly (both errors 0 to rounding), so the law's takes over only from
        # two steps on and where it fits clearly better: never on rounding.
        if n >= 2 and ll >= 1e-6 and \
                yy - yl * yl / ll < 0.5 * (yy - yc * yc / cc) - 1e-9 * yy:
            return float(yl / ll)
        return k_clipped


class RegimeWindow:
    """The last `size` residuals seen in one regime (`regime`: far, free, holding, lifted); a
    change of regime starts it anew. `push` returns their mean once it is full, else None."""

    def __init__(self, size: int, n: int):
        self.values = np.zeros((size, n))
        self.reset()

    def reset(self) -> None:
        self.count, self.regime = 0, None

    def push(self, seen: np.ndarray, regime: bool) -> np.ndarray | None:
        if regime != self.regime:
            self.count, self.regime = 0, regime
        self.values[self.count % len(self.values)] = seen
        self.count += 1
        return self.values.mean(axis=0) if self.count >= len(self.values) else None


class LoadDirection:
    """J_z: the vertical row of the grip point's Jacobian over the arm joints [m], from the
    controller's Pinocchio model (what the robot believes its kinematics are)."""

    def __init__(self, env: ManipulatorEnv):
        self.env = env
        c = env.controller
        self.frame = c.nominal_pin_model.getFrameId(env.robot.tip_link)
        self.offset = env.model.site_pos[env.index.grip_site].copy()  # in the tip frame [m]
        self.base_z = float(env.spec_config.robot.base_position[2])  # base mounting height [m]
        self.table_top = float(env.spec_config.scene.table_height)  # [m]
        self.height = float("inf")  # of the grip point above the table top [m], per call
        self.linear = np.zeros((3, env.n_arm))  # the last call's grip-point Jacobian [m]
        self.twist = np.zeros(env.n_arm)

    def __call__(self) -> np.ndarray:
        c = self.env.controller
        model, data = c.pin_model, c.pin_data
        q = np.ascontiguousarray(self.env.data.qpos[c.pin_qpos])  # the measured angles
        J = pin.computeFrameJacobian(model, data, q, self.frame, pin.LOCAL_WORLD_ALIGNED)
        lever = data.oMf[self.frame].rotation @ self.offset
        # The grip point's height above the table top [m], as the robot believes it: its model's
        # kinematics, its base mounting, the workcell's table.
        self.height = float(data.oMf[self.frame].translation[2] + lever[2] + self.base_z
                            - self.table_top)
        linear = J[:3] - pin.skew(lever) @ J[3:]
        self.linear = linear[:, c.arm_pin]  # [3, n]: the grip point's x, y, z rows [m]
        # The hand's rotation about the vertical per joint [rad/rad]: a moment about it at the
        # hand puts twist · m on the joints (a cube pressed on the table resists turning).
        self.twist = J[5, c.arm_pin]
        return self.linear[2]


def project_off(r: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, float]:
    """r without its component along `direction`, and the coefficient removed."""
    norm = float(direction @ direction)
    if norm < 1e-12:
        return r.copy(), 0.0
    f = float(direction @ r) / norm
    return r - f * direction, f


def seen_residual(r: np.ndarray, jz: np.ndarray, linear: np.ndarray, where: str,
                  contact: str, twist: np.ndarray | None = None,
                  lifted: str = "force") -> np.ndarray:
    """What the thresholds of regime `where` judge: r as it is far from the table; near it and
    while holding, r less the contact that the calibration's `contact` model allows for
    (vertical: only while holding, off J_z; force: off every force at the grip point;
    force-torsion: that, and while holding near the table also off a moment about the
    vertical at the hand, `twist` the row of the hand's Jacobian for it). `lifted`: under a
    force model, what the lifted regime takes out (modbot.spec.contact.LiftedContact):
    every force at the grip point, or the held object's weight alone (off J_z);
    'weight-if-stopped' is judged here as 'force' (its weight check: Diagnoser.update)."""
    if where == "far":
        return r
    if where == "lifted" and lifted == "weight":
        return project_off(r, jz)[0]
    if contact == "force-torsion" and where == "holding":
        if twist is None:
            raise ValueError("seen_residual: the force-torsion model needs the hand's twist row")
        return project_off_basis(r, contact_basis(np.vstack([linear, twist])))
    if contact in FORCE_MODELS:
        return project_off_basis(r, contact_basis(linear))
    return project_off(r, jz)[0] if where in ("holding", "lifted") else r


def vertical_force(r: np.ndarray, jz: np.ndarray) -> float:
    """The vertical force at the grip point that explains r best [N] (τ = J_zᵀ f_z)."""
    norm = float(jz @ jz)
    return float(jz @ r) / norm if norm > 1e-12 else 0.0


NEAR_HEIGHT = 0.10  # [m] above the table top: below it an open hand may touch the cube or table
FINGER_BLOCKED = 0.002  # [m] a finger held this much wider than commanded has something between
# Isolation of an unexplained residual waits up to SETTLE_STEPS control steps for it to pass
# CLEAR × its thresholds somewhere; a single-joint fit leaving more than MISMATCH_SHARE of its
# energy is a model mismatch.
CLEAR, SETTLE_STEPS, MISMATCH_SHARE = 5.0, 2, 0.35
# Near the table under the `force` contact model, a residual whose largest joint leaves more
# than this share of its energy is not taken as that joint's as it is (a grip force is in it).
RAW_FIT = 0.2
# An isolation that waits for the lift takes the fit of r at the alarm after this many control
# steps without one (1 s at 25 Hz; the scripted expert lifts 10-20 steps after a fault).
LIFT_WAIT = 25
# An early-warning alarm (below the fixed thresholds) is isolated once the residual passes a
# fixed threshold, or at its first alarm this many control steps on; one after which no
# threshold is passed for as many steps was a transient and is dropped.
EARLY_WAIT = 5
# Near the table, a singled-out joint's fault torque is fitted beside an unknown grip force
# where a grip force reproduces less than all but this share of a unit torque at it (|P e_j|);
# below it the projected fit is noise over that share (joint 2 on the working pose: 0.035).
SEVERITY_REACH = 0.02


def hand_empty(env: ManipulatorEnv) -> bool:
    """Nothing between the fingers, from what the gripper knows: its fingers' measured
    positions against their commanded ones. An object keeps the fingers wider than commanded;
    opening, they trail the command, which nothing blocks. True for an arm without a gripper."""
    if not env.robot.has_gripper:
        return True
    measured = env.data.qpos[env.index.gripper_qpos]
    commanded = env.data.ctrl[env.index.gripper_actuator]
    opening = np.sign(env.gripper_open - env.gripper_closed)  # per finger: which way is wider
    return bool(np.all((measured - commanded) * opening < FINGER_BLOCKED))


# Control steps a hand that has just let go of something is still judged 'free' (`letting_go`),
# not 'far' from everything: an object leaving the fingers during a step leaves its weight in
# that step's residual (the observer's lag, 1/K_O, and the object sliding off a finger). The scripted expert opening
# slowly 12-23 cm up: 0.45-0.95 N·m at joint 2 in the first step its hand reads empty, up to
# 0.22 in the next, under 0.01 after; the far regime's thresholds are 0.2-0.3 N·m
# (docs/diagnosis.md §2, "Letting go").
RELEASE_STEPS = 2


class EmptyHand:
    """Control steps the hand has read empty in a row (`hand_empty`); `settled` once that is
    more than RELEASE_STEPS. An episode starts settled: nothing was let go."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self.steps = RELEASE_STEPS + 1

    def push(self, empty: bool) -> bool:
        """Count this step's reading; whether the hand is empty and settled."""
        self.steps = self.steps + 1 if empty else 0
        return self.steps > RELEASE_STEPS


def letting_go(env: ManipulatorEnv, settled: bool, height: float,
               near_height: float | None) -> bool:
    """Whether the hand is letting go of something high up: its gripper commanded open more
    than near_height above the table, and the hand not yet empty and settled (`settled`:
    `EmptyHand`). The object still weighs on the hand until it has left (the scripted expert's
    cube: 3.4 N at the first step its gripper is commanded open, 0.9 N in the first step its hand
    reads empty), where the open hand's nominal episodes may have shown no weight at all: the
    diagnoser then allows the carried object's weight (the lifted regime's force floor)."""
    if not env.robot.has_gripper or near_height is None:
        return False
    return bool(env.last_action[env.n_arm] <= 0.0 and not settled and height > near_height)


def regime(holding: bool, empty: bool, height: float, near_height: float | None) -> str:
    """Which thresholds a step is judged by: 'lifted' (gripper commanded closed, the grip
    point more than near_height above the table top: it carries what it holds and touches
    nothing else), 'holding' (closed, nearer the table), 'far' (commanded open, nothing between
    the fingers, more than near_height above the table top: nothing but the robot touches the
    robot) or 'free' (open, near the table or still holding something). `empty`: the hand
    empty and settled (`EmptyHand`: a hand that let go in the last RELEASE_STEPS steps is not
    yet, `letting_go`). Without a near height (calibrations before the split): 'holding' and
    'free' only."""
    high = near_height is not None and height > near_height
    if holding:
        return "lifted" if high else "holding"
    return "far" if high and empty else "free"


class ModuleFit:
    """The swapped-module hypotheses: module j (the link joint j drives) of other mass and mass
    distribution than the controller's model. Its gravity torque is linear in the link's mass m
    and first moment m·c (Pinocchio's joint torque regressor at q̇ = q̈ = 0: 4 columns per
    body) and acts on joint j and the joints before it, never after: a residual that reaches
    joint d rules out the modules before d. The hand's own module is left out, since a mass
    anywhere on the hand is what a payload is."""

    def __init__(self, env: ManipulatorEnv):
        c = env.controller
        self.env = env
        model = c.nominal_pin_model
        self.columns = [slice(10 * (jid - 1), 10 * (jid - 1) + 4)
                        for jid in (model.getJointId(name) for name in env.robot.arm_joints)]

    def __call__(self, rest: np.ndarray, thresholds: np.ndarray
                 ) -> tuple[int, float] | None:
        """(module j, the fraction of rest's energy it leaves) of the best-fitting module that
        could cause `rest`, or None where none can."""
        c, env = self.env.controller, self.env
        reached = np.flatnonzero(np.abs(rest) > thresholds)
        if len(reached) == 0:
            return None
        q = np.ascontiguousarray(env.data.qpos[c.pin_qpos])  # the measured angles
        zeros = np.zeros(c.pin_model.nv)
        regressor = pin.computeJointTorqueRegressor(c.pin_model, c.pin_data, q, zeros, zeros)
        rows = regressor[c.arm_pin]
        total = float(rest @ rest) + 1e-12
        best = None
        for j in range(int(reached[-1]), env.n_arm - 1):
            a = rows[:, self.columns[j]]
            theta, *_ = np.linalg.lstsq(a, rest, rcond=None)
            error = float(np.sum((rest - a @ theta) ** 2)) / total
            if best is None or error < best[1]:
                best = (j, error)
        return best
