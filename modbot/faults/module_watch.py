"""Faults stage: a payload or a swapped module, told apart over several configurations
(docs/diagnosis.md §2). From one configuration a heavier last link before the hand and a mass on
the hand put the same gravity torques on the same joints. As the arm moves they part: a payload
is a point mass at the grip point (one parameter, its mass), a swapped module a link of other
mass and mass distribution (four parameters per link, m and m·c). Both are fitted through
Pinocchio's joint torque regressor Y(q, q̇, q̈), gravity and motion alike, from what the robot
measures: q and q̇ at the control step, q̈ as the encoders' velocity difference over the last
physics substep (`ControlStep.acceleration`). Fitted over a window of steps away from the table
(where nothing but the robot touches the robot), a swapped module leaves the payload model
several times the error of its own, while a payload is fitted about as well by either (the
hand's mass rides on the last link too).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

# Contact-free steps in the window (0.4 s at 25 Hz), the most steps the watch waits for them,
# and the fewest it decides on (else the payload stays).
WINDOW_STEPS = 10
MAX_WATCH_STEPS = 30
MIN_STEPS = 5
# How much worse than the best module's fit the payload's must be to call it a swapped module,
# and the most of the window's energy the module's fit may leave. Measured with
# tools/module_watch_fits.py, 10 episodes each (docs/diagnosis.md §2): the swapped wrist gives
# ratios of 7.5-18 leaving 0.2-0.7 % with both shipped learned policies; payloads of 0.5-1.5 kg
# 0.31-0.43. With gravity alone (q̇ = q̈ = 0) a learned policy's fast motion left the module
# fit 4-20 %, the ratio 1.1-1.3, and every swap stayed a payload.
MODULE_RATIO = 2.5
MODULE_FIT = 0.02


def point_mass_parameters(model: pin.Model, frame: int, offset: np.ndarray
                          ) -> tuple[int, np.ndarray]:
    """(joint id, its 10 inertial parameters) of a unit point mass [1 kg] at `offset` [m] in
    frame `frame`: a payload held at the grip point, in Pinocchio's regressor order (m, m·c,
    then the rotational inertia about the joint's origin Ixx, Ixy, Iyy, Ixz, Iyz, Izz)."""
    f = model.frames[frame]
    x, y, z = f.placement.act(np.asarray(offset, float))  # in the joint's frame [m]
    return f.parentJoint, np.array([1.0, x, y, z, y * y + z * z, -x * y, x * x + z * z, -x * z,
                                    -y * z, x * x + y * y])


class ModuleWatch:
    """Collects, after a payload alarm with an empty hand, each contact-free step's residual r
    [N·m] and joint torque regressor rows, and then tells a payload from a swapped module."""

    def __init__(self, env, columns: list[slice]):
        self.env = env
        self.columns = columns  # the regressor's 4 columns (m, m·c) of each arm joint's link
        c = env.controller
        joint, self.point = point_mass_parameters(
            c.nominal_pin_model, c.nominal_pin_model.getFrameId(env.robot.tip_link),
            env.model.site_pos[env.index.grip_site])
        self.hand = slice(10 * (joint - 1), 10 * joint)  # the columns of the hand's joint
        self.rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
        self.watched = 0  # steps since the watch began

    def reset(self) -> None:
        self.rows = []
        self.watched = 0

    def measured_state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """q [rad], q̇ [rad/s] and q̈ [rad/s²] as the robot measures them, Pinocchio's order."""
        env, c = self.env, self.env.controller
        return (np.ascontiguousarray(env.data.qpos[c.pin_qpos]),
                np.ascontiguousarray(env.data.qvel[c.pin_qvel]),
                np.ascontiguousarray(env.control_step.acceleration))

    def _regressor(self) -> np.ndarray:
        """Pinocchio's joint torque regressor's arm rows at the measured state (a copy)."""
        c = self.env.controller
        return pin.computeJointTorqueRegressor(c.pin_model, c.pin_data,
                                               *self.measured_state())[c.arm_pin]

    def point_column(self) -> np.ndarray:
        """The joint torques [N·m] a 1 kg point mass at the grip point takes at this step's
        measured q, q̇, q̈: its weight, and its inertia while the arm accelerates."""
        return self._regressor()[:, self.hand] @ self.point

    def push(self, r: np.ndarray, contact_free: bool) -> None:
        """One step's residual r [N·m]; kept where nothing but the robot can touch the robot
        (a contact's force fits neither hypothesis)."""
        self.watched += 1
        if not contact_free:
            return
        rows = self._regressor()
        self.rows.append((r.copy(), rows[:, self.hand] @ self.point, rows))

    @property
    def full(self) -> bool:
        return len(self.rows) >= WINDOW_STEPS or self.watched >= MAX_WATCH_STEPS

    def fits(self) -> tuple[int, float, float, float]:
        """Both fits of the window so far: (the best module j, the payload's error over module
        j's, the share of the window's energy module j leaves, the payload's mass [kg])."""
        r = np.concatenate([x[0] for x in self.rows])
        point = np.concatenate([x[1] for x in self.rows])
        mass = float(point @ r) / max(float(point @ point), 1e-12)
        payload_error = float(np.sum((r - mass * point) ** 2))
        best = None
        for j in range(self.env.n_arm - 1):  # the hand's own module is a payload's place
            a = np.concatenate([x[2][:, self.columns[j]] for x in self.rows])
            theta, *_ = np.linalg.lstsq(a, r, rcond=None)
            error = float(np.sum((r - a @ theta) ** 2))
            if best is None or error < best[1]:
                best = (j, error)
        j, error = best
        return j, payload_error / max(error, 1e-12), error / (float(r @ r) + 1e-12), -mass

    def decide(self) -> tuple[int, float] | None:
        """(module j, payload error / module j's error) where a swapped module at joint j
        explains the window MODULE_RATIO times better than a payload does, and its fit explains
        the window (MODULE_FIT), else None (fewer than MIN_STEPS contact-free steps: None)."""
        if len(self.rows) < MIN_STEPS:
            return None
        j, ratio, share, _ = self.fits()
        return (j, ratio) if share <= MODULE_FIT and ratio > MODULE_RATIO else None
