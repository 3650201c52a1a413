"""Control stage: the generalized-momentum observer, the controller's fault detector.

With p = B(q)q̇ the generalized momentum, the robot's dynamics give ṗ = τ + Cᵀ(q, q̇)q̇ − g(q)
− τ_f(q̇) + τ_ext, where τ_ext is every torque the controller's model does not explain (a weak
motor's missing torque, a locked joint's constraint, a payload, a contact). The observer of De Luca
& Mattone (ICRA 2003)

    r(t) = K_O [p(t) − p(0) − ∫ (τ_cmd + Cᵀq̇ − g − τ_f + r) dt]

obeys ṙ = K_O (τ_ext − r): a first-order filtered estimate of τ_ext per joint [N·m], without
accelerations. Since Ḃ = C + Cᵀ, the integrand is τ_cmd − n(q, q̇) − τ_f + Ḃq̇ with
n = Cq̇ + g, and p(t) − p(0) − ∫Ḃq̇ dt = ∫B dq̇; integrated over one physics substep of length
Δt that is

    r ← r + K_O [B(qₖ)(q̇ₖ₊₁ − q̇ₖ) − Δt (τ_cmd,k − nₖ − τ_f,k + r)]

which needs one mass matrix (Pinocchio's CRBA) per substep and nothing the torque law has not
already computed: the law's RNEA gives n + τ_f = τ_law − B·a (computed torque, a = kv⊙(q̇_ref − q̇))
or n = τ_law − kv⊙(q̇_ref − q̇) (paper_code). The compiled twin forms no mass matrix: it takes
B·(Δq̇ − Δt·a) as the velocity- and gravity-free half of RNEA on the placements the law's RNEA
left (`mass_times` in torque_law.cpp), cheaper than the CRBA.

It reads only what a real robot has: the measured q and q̇ the controller reads, the torque the
controller commanded (clipped to the drive's effort limit, which the drive knows), and the
controller's Pinocchio model (a swapped module the controller knows about included). Never
MuJoCo's applied torque, constraint or contact forces. This is the Python twin of the compiled
observer in torque_law.cpp (the same update, equal to rounding: tests/test_diagnosis.py).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from modbot.control.torque import TorqueController


class MomentumObserver:
    """The residual r [N·m] of each arm joint, updated around every physics substep."""

    def __init__(self, controller: TorqueController, gain: float, dt: float):
        self.controller = controller
        self.gain = float(gain)  # K_O [1/s]
        self.dt = float(dt)  # physics substep [s]
        n, nv = len(controller.kv), controller.nominal_pin_model.nv
        self.residual = np.zeros(n)  # r [N·m], read by the env after each control step
        self._rows = np.zeros((n, nv))  # the arm rows of B(q) at the substep [kg·m²]
        self._u = np.zeros(n)  # τ_cmd − n − τ_f at the substep [N·m]
        self._v = np.zeros(nv)  # q̇ before the substep [rad/s]
        # The last substep's measured acceleration Δq̇/Δt [rad/s²] (Pinocchio's velocity order):
        # the encoders' velocity difference at the physics rate, for the module watch's
        # regressor (modbot.faults.module_watch); not used by the residual itself.
        self.acceleration = np.zeros(nv)
        # Through the residual's own first-order filter [N·m], row 0 the clipped commanded
        # torque (a weak motor's r is (k − 1)·row 0 at every substep: the severity fit's τ),
        # row 1 the law's unclipped torque (where the law asks more than the drive gives, the
        # motor map scales that: the fit's other hypothesis, docs/diagnosis.md §2).
        self.filtered_torque = np.zeros((2, n))

    def reset(self) -> None:
        self.residual[:] = 0.0
        self.acceleration[:] = 0.0
        self.filtered_torque[:] = 0.0

    def before_substep(self, qpos: np.ndarray, qvel: np.ndarray, tau_law: np.ndarray,
                       kv_ref: np.ndarray) -> None:
        """At a substep, after the law gave `tau_law` for the reference row `kv_ref`
        (kv⊙q̇_ref) and before MuJoCo steps."""
        c = self.controller
        q = np.ascontiguousarray(qpos[c.pin_qpos])
        v = np.ascontiguousarray(qvel[c.pin_qvel])
        upper = pin.crba(c.pin_model, c.pin_data, q)  # CRBA fills the upper triangle
        full = np.triu(upper) + np.triu(upper, 1).T
        self._rows[:] = full[c.arm_pin]
        qd = v[c.arm_pin]
        commanded = np.clip(tau_law, -c.effort, c.effort)
        self.filtered_torque[0] += self.gain * self.dt * (commanded - self.filtered_torque[0])
        self.filtered_torque[1] += self.gain * self.dt * (tau_law - self.filtered_torque[1])
        if c.law == "computed_torque":
            acc = np.zeros(len(v))
            acc[c.arm_pin] = kv_ref - c.kv * qd
            self._u[:] = commanded - tau_law + self._rows @ acc
        else:
            self._u[:] = commanded - tau_law + (kv_ref - c.kv * qd) - c.friction_torque(qd)
        self._v[:] = v

    def after_substep(self, qvel: np.ndarray) -> None:
        """After MuJoCo stepped: integrate the residual over the substep."""
        dv = qvel[self.controller.pin_qvel] - self._v
        np.divide(dv, self.dt, out=self.acceleration)
        r = self.residual
        r += self.gain * (self._rows @ dv - self.dt * (self._u + r))
