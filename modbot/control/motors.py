"""Control stage: the motor map, the one hook through which motor faults act on the robot.

Between the controller's torques τ (commanded) and MuJoCo's actuators (which then clip to the
URDF effort limits), every physics substep applies, per arm joint j,

    applied_j = clamp(scale_j · τ_j, −limit_j, +limit_j)        [N·m]

Nominal: scale 1, limit +inf, which leaves τ bit for bit unchanged. The compiled control step
(modbot.control.native) and the Python one read the same two arrays, so a faulted episode runs
the same code as a nominal one. Every built-in motor fault is such a map (weak motor: scale k;
free joint: scale 0; torque limit: limit L; intermittent motor: scale 0 or 1 per control step;
a swapped module's gear: scale g), and maps compose: (s₁, L₁) then (s₂, L₂) is
(s₁s₂, min(s₂L₁, L₂)) for s₂ ≥ 0.
"""

from __future__ import annotations

import numpy as np


class MotorMap:
    def __init__(self, n_arm: int):
        self.scale = np.ones(n_arm)  # [1]
        self.limit = np.full(n_arm, np.inf)  # [N·m]
        self.nominal = True  # False once anything changed since the last `reset`

    def reset(self) -> None:
        """Back to nominal (in place: the compiled step keeps pointing at the arrays)."""
        if not self.nominal:
            self.scale.fill(1.0)
            self.limit.fill(np.inf)
            self.nominal = True

    def compose(self, joint: int, scale: float = 1.0, limit: float = np.inf) -> None:
        """Apply (scale, limit) on `joint` after what the map already does."""
        if scale < 0 or limit < 0:
            raise ValueError(f"motor map needs scale ≥ 0 and limit ≥ 0, got {scale}, {limit}")
        # scale 0 gives 0 torque whatever the limit (and inf · 0 would be NaN)
        scaled_limit = self.limit[joint] * scale if scale > 0 else 0.0
        self.scale[joint] *= scale
        self.limit[joint] = min(scaled_limit, limit)
        self.nominal = False

    def apply(self, tau: np.ndarray, out: np.ndarray) -> None:
        """The Python backend's version of the compiled loop's map: applied torques into `out`."""
        np.multiply(tau, self.scale, out=out)
        np.clip(out, -self.limit, self.limit, out=out)
