"""Faults stage: a payload or a swapped module, told apart over several configurations
(docs/diagnosis.md §2). From one configuration a heavier last link before the hand and a mass on
the hand put the same gravity torques on the same joints. As the arm moves they part: a payload
is a mass at the grip point (one parameter: its weight along J_z, the grip point's vertical
Jacobian row, at every step), a swapped module a link of other mass and mass distribution (four
parameters per link, m and m·c, through Pinocchio's joint torque regressor at q̇ = q̈ = 0). Fitted
over a window of steps, a swapped module leaves the payload model several times the error of its
own, while a payload is fitted about as well by either (the hand's mass rides on the last link
too).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

# Steps of the window (0.6 s at 25 Hz), and how much worse than the best module's fit the
# payload's must be to call it a swapped module (measured: about 3 for the swapped wrist and
# forearm, 1.0-1.1 for payloads of 0.5-1.5 kg, scripted expert; docs/diagnosis.md §3).
WINDOW_STEPS = 15
MODULE_RATIO = 2.0
# Both fits are of gravity alone (q̇ = q̈ = 0): they mean something only where the arm moves
# slowly enough for gravity to explain the window, the module's fit leaving at most this share
# of its energy (the scripted expert: 0.1-0.3 %; a learned policy's fast motion: 4-25 %, where
# the decision stays a payload).
MODULE_FIT = 0.02


class ModuleWatch:
    """Collects, after a payload alarm with an empty hand, each step's residual r [N·m], J_z [m]
    and gravity regressor rows, and then tells a payload from a swapped module."""

    def __init__(self, env, columns: list[slice]):
        self.env = env
        self.columns = columns  # the regressor's 4 columns (m, m·c) of each arm joint's link
        self.rows: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def reset(self) -> None:
        self.rows = []

    def push(self, r: np.ndarray, jz: np.ndarray) -> None:
        c = self.env.controller
        q = np.ascontiguousarray(self.env.data.qpos[c.pin_qpos])  # the measured angles
        zeros = np.zeros(c.pin_model.nv)
        regressor = pin.computeJointTorqueRegressor(c.pin_model, c.pin_data, q, zeros, zeros)
        self.rows.append((r.copy(), jz.copy(), regressor[c.arm_pin].copy()))

    @property
    def full(self) -> bool:
        return len(self.rows) >= WINDOW_STEPS

    def decide(self) -> tuple[int, float] | None:
        """(module j, payload error / module j's error) where a swapped module at joint j
        explains the window MODULE_RATIO times better than a payload does, and gravity explains
        it (MODULE_FIT), else None."""
        if len(self.rows) < 2:
            return None
        r = np.concatenate([x[0] for x in self.rows])
        jz = np.concatenate([x[1] for x in self.rows])
        force = float(jz @ r) / max(float(jz @ jz), 1e-12)
        payload_error = float(np.sum((r - force * jz) ** 2))
        best = None
        for j in range(self.env.n_arm - 1):  # the hand's own module is a payload's place
            a = np.concatenate([x[2][:, self.columns[j]] for x in self.rows])
            theta, *_ = np.linalg.lstsq(a, r, rcond=None)
            error = float(np.sum((r - a @ theta) ** 2))
            if best is None or error < best[1]:
                best = (j, error)
        if best is None:
            return None
        ratio = payload_error / max(best[1], 1e-12)
        static = best[1] <= MODULE_FIT * (float(r @ r) + 1e-12)
        return (best[0], ratio) if static and ratio > MODULE_RATIO else None
