"""Control stage: joint-velocity reference + measured state → arm joint torques [N·m].

Two laws, both evaluated at every physics substep with Pinocchio as the controller's model:

* `computed_torque` (the paper's eq. 1-2): τ = B(q)·kv⊙(q̇_ref − q̇) + τ_f(q̇) + C(q, q̇)q̇ + g(q).
  That is one inverse-dynamics call, τ = RNEA(q, q̇, a) + τ_f with a = kv⊙(q̇_ref − q̇), so kv is
  an acceleration gain [1/s] and each joint tracks its reference with time constant 1/kv.
* `paper_code` (what the original code ran): τ = kv⊙(q̇_ref − q̇) + C(q, q̇)q̇ + g(q), kv in
  [N·m·s/rad], no inertia and no friction term.

Both clip to the URDF effort limits. Each runs either compiled (modbot.control.native: the same
law with Pinocchio's RNEA templates in C++, the whole substep loop without Python) or from Python
(`pin.rnea`); `controller.backend` picks, `auto` takes the compiled one where it builds.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin

from modbot.control.native.law import NativeLaw
from modbot.errors import UserError
from modbot.robot.chain import Robot
from modbot.robot.dynamics import PinocchioRobot
from modbot.sim.indices import WorldIndex, as_slice
from modbot.spec.env import ControllerSpec

# Gains chosen by the step-response tuning in docs/controller.md (tools/tune_controller.py).
DEFAULT_KV_COMPUTED_TORQUE = 40.0  # [1/s]: time constant 25 ms, 90 % in 58 ms
PAPER_KV = (8.0, 7.0, 6.0, 4.0, 2.0, 0.5, 0.1)  # [N·m·s/rad], the paper's eq. 3


def _per_joint(value, n: int, name: str) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (n,)) if np.ndim(value) == 0 \
        else np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise ValueError(f"{name} needs {n} values, got {arr.size}")
    return arr.copy()


class TorqueController:
    """Stateless torque law; `torque()` is called once per physics substep."""

    def __init__(self, spec: ControllerSpec, robot: Robot, pin_robot: PinocchioRobot,
                 index: WorldIndex):
        self.spec = spec
        self.law = spec.law
        n = robot.n_arm
        if spec.kv is not None:
            kv = spec.kv
        elif spec.law == "paper_code":
            kv = PAPER_KV if n == len(PAPER_KV) else PAPER_KV[0]
        else:
            kv = DEFAULT_KV_COMPUTED_TORQUE
        self.kv = _per_joint(kv, n, "controller.kv")
        self.effort = robot.arm_effort.copy()  # [N·m]
        f = spec.friction
        self.viscous = _per_joint(robot.arm_damping if f.viscous == "match" else f.viscous, n,
                                  "controller.friction.viscous")
        self.coulomb = _per_joint(robot.arm_frictionloss if f.coulomb == "match" else f.coulomb,
                                  n, "controller.friction.coulomb")
        self.coulomb_velocity = f.coulomb_velocity
        self.has_coulomb = bool(np.any(self.coulomb))
        # The model this law evaluates: the robot's own (shared with the scripted expert) until
        # a fault hands it a copy of its own (use_model).
        self.nominal_pin_model = pin_robot.model
        self.pin_model, self.pin_data = pin_robot.model, pin_robot.data
        # Pinocchio dof k lives at MuJoCo qpos/qvel address pin_qpos[k]/pin_qvel[k].
        order = np.argsort(pin_robot.v_index)  # canonical index of each Pinocchio dof
        mj_qpos = np.concatenate([index.arm_qpos, index.gripper_qpos]).astype(int)
        mj_qvel = np.concatenate([index.arm_qvel, index.gripper_qvel]).astype(int)
        self.pin_qpos, self.pin_qvel = as_slice(mj_qpos[order]), as_slice(mj_qvel[order])
        self.arm_pin = as_slice(pin_robot.v_index[:n])  # Pinocchio dof of each arm joint
        self._acc = np.zeros(pin_robot.nv)
        self._zero = np.zeros(pin_robot.nv)
        self.native = None if spec.backend == "python" else NativeLaw.create(pin_robot.model)
        if self.native is None and spec.backend == "native":
            raise UserError("controller.backend is 'native' but the compiled torque law is "
                            "unavailable here (the reason is printed above; MODBOT_NATIVE=0 also "
                            "turns it off). Valid choices: auto, native, python.")
        if self.native is not None:
            self.native.configure(self.law, mj_qpos[order], mj_qvel[order], pin_robot.v_index[:n],
                                  index.arm_actuator, self.kv, self.viscous, self.coulomb,
                                  self.coulomb_velocity)

    def friction_torque(self, qd_arm: np.ndarray) -> np.ndarray:
        """τ_f(q̇) [N·m]: the controller's friction model."""
        tau = self.viscous * qd_arm
        if self.has_coulomb:
            tau = tau + self.coulomb * np.tanh(qd_arm / self.coulomb_velocity)
        return tau

    def torque(self, qpos: np.ndarray, qvel: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
        """Arm torques [N·m] for MuJoCo's `qpos`/`qvel` and the arm velocity reference [rad/s].

        Not clipped: the MuJoCo motors clamp `ctrl` to ±effort (their ctrlrange), so the applied
        torque respects the URDF effort limits; `clipped_torque` clips for other callers.
        """
        v = np.ascontiguousarray(qvel[self.pin_qvel])
        q = np.ascontiguousarray(qpos[self.pin_qpos])
        qd = v[self.arm_pin]
        if self.law == "computed_torque":
            acc = np.zeros(self.pin_model.nv)
            acc[self.arm_pin] = self.kv * (qd_ref - qd)
            tau = pin.rnea(self.pin_model, self.pin_data, q, v, acc)[self.arm_pin]
            return tau + self.friction_torque(qd)
        return pin.rnea(self.pin_model, self.pin_data, q, v, self._zero)[self.arm_pin] \
            + self.kv * (qd_ref - qd)

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData, substeps: int) -> None:
        """Keep views of MuJoCo's state and a (substeps × n_arm) buffer `kv_refs` of kv⊙q̇_ref,
        so the per-substep calls need no indexing and no allocation (the hot path)."""
        qpos, qvel = data.qpos, data.qvel
        self._qpos, self._qvel = qpos, qvel
        n = len(self.kv)
        self.kv_refs = np.zeros((substeps, n))
        self._views = isinstance(self.pin_qpos, slice) and isinstance(self.pin_qvel, slice) \
            and isinstance(self.arm_pin, slice)
        if self._views:
            self._q, self._v = qpos[self.pin_qpos], qvel[self.pin_qvel]
            self._qd = self._v[self.arm_pin]
            self._acc_arm = self._acc[self.arm_pin]
            self._tmp = np.zeros(n)
        if self.native is not None:
            self.native.bind(model, data)
            base = self.kv_refs.__array_interface__["data"][0]
            self._row_address = [base + i * n * self.kv_refs.itemsize for i in range(substeps)]

    @property
    def compiled(self) -> bool:
        """True where the compiled law (modbot.control.native) runs this controller."""
        return self.native is not None

    def use_model(self, model: pin.Model | None) -> None:
        """Evaluate the law with `model` (a copy a fault owns, e.g. a swapped module the
        controller knows about; same joints), or with the robot's own model again (None). The
        robot's model, which the scripted expert also reads, is never edited."""
        model = self.nominal_pin_model if model is None else model
        if model.nv != self.nominal_pin_model.nv or model.njoints != self.nominal_pin_model.njoints:
            raise ValueError("use_model: the model must have the robot's joints")
        self.pin_model, self.pin_data = model, model.createData()
        if self.native is not None:
            self.native.set_model(model)  # the compiled law rebuilds its bodies from it

    def substep_torque(self, row: int) -> np.ndarray:
        """`torque` for the bound state and row `row` of `kv_refs` (kv⊙q̇_ref, set once per
        control step). Called at every physics substep: no temporaries beyond the result."""
        if self.native is not None:
            return self.native.torque(self._row_address[row])
        kv_ref = self.kv_refs[row]
        if not self._views:
            return self.torque(self._qpos, self._qvel, kv_ref / self.kv)
        qd, tmp = self._qd, self._tmp
        np.multiply(self.kv, qd, out=tmp)
        if self.law == "computed_torque":
            np.subtract(kv_ref, tmp, out=self._acc_arm)
            tau = pin.rnea(self.pin_model, self.pin_data, self._q, self._v, self._acc)[self.arm_pin]
            np.multiply(self.viscous, qd, out=tmp)
            tau += tmp
            if self.has_coulomb:
                tau += self.coulomb * np.tanh(qd / self.coulomb_velocity)
            return tau
        tau = pin.rnea(self.pin_model, self.pin_data, self._q, self._v, self._zero)[self.arm_pin]
        tau += kv_ref
        tau -= tmp
        return tau

    def clipped_torque(self, qpos: np.ndarray, qvel: np.ndarray, qd_ref: np.ndarray) -> np.ndarray:
        """`torque` clipped to the URDF effort limits [N·m]."""
        return np.clip(self.torque(qpos, qvel, qd_ref), -self.effort, self.effort)
