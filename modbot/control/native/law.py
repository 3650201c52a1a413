"""The compiled torque law bound to one env's Pinocchio model and MuJoCo data (see __init__.py)."""

from __future__ import annotations

import ctypes

import mujoco
import numpy as np
import pinocchio as pin

from modbot.control.native import NativeUnavailable, try_load



_p, _i32, _f64 = ctypes.c_void_p, ctypes.c_int32, ctypes.c_double


class ModelSpec(ctypes.Structure):  # torque_law.cpp's ModbotModelSpec
    _fields_ = [("njoints", _i32), ("parents", _p), ("types", _p), ("axes", _p),
                ("placements", _p), ("inertias", _p), ("armature", _p), ("gravity", _p)]


class Config(ctypes.Structure):  # ModbotConfig
    _fields_ = [("law", _i32), ("n_arm", _i32), ("qpos_adr", _p), ("qvel_adr", _p),
                ("arm_dof", _p), ("arm_ctrl", _p), ("kv", _p), ("viscous", _p),
                ("coulomb", _p), ("coulomb_velocity", _f64)]


class Mujoco(ctypes.Structure):  # ModbotMujoco
    _fields_ = [("model", _p), ("data", _p), ("qpos", _p), ("qvel", _p), ("ctrl", _p),
                ("step1", _p), ("step2", _p)]


class StepArrays(ctypes.Structure):  # ModbotStepArrays
    _fields_ = [("substeps", _i32), ("ramp", _p), ("prev_ref", _p), ("last_ref", _p),
                ("kv_refs", _p), ("tau", _p), ("bad_qpos", _p), ("bad_qvel", _p),
                ("bad_qacc", _p)]


class Observer(ctypes.Structure):  # ModbotObserver
    _fields_ = [("gain", _f64), ("dt", _f64), ("effort", _p), ("residual", _p),
                ("acceleration", _p), ("filtered_torque", _p)]


STRUCTS = {"ModbotModelSpec": ModelSpec, "ModbotConfig": Config, "ModbotMujoco": Mujoco,
           "ModbotStepArrays": StepArrays, "ModbotObserver": Observer}


def layouts() -> str:
    """This side's layouts, in the form of torque_law.cpp's modbot_struct_layouts()."""
    return "".join(f"{name}={ctypes.sizeof(s)}:" + "".join(
        f"{f}@{getattr(s, f).offset}," for f, _ in s._fields_) + ";"
        for name, s in STRUCTS.items())


def check_layouts(lib: ctypes.CDLL) -> None:
    """Refuse a library whose structures are not laid out as the ones above."""
    theirs = lib.modbot_struct_layouts().decode()
    if theirs != layouts():
        raise NativeUnavailable(f"the compiled torque law's structures ({theirs}) differ from "
                                f"modbot/control/native/law.py's ({layouts()})")


def joint_types(lib: ctypes.CDLL) -> dict[str, int]:
    """Pinocchio joint model name → the type code of torque_law.cpp, read from the library."""
    return {name: code for code, name in enumerate(lib.modbot_joint_types().decode().split(","))}


def _address(array: np.ndarray) -> int:
    return array.__array_interface__["data"][0]


def _bodies(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Joint placements (rotation row-major, translation) and inertias (mass, lever, I at the
    centre of mass), one row per joint after the universe."""
    placements = np.array([np.concatenate([model.jointPlacements[i].rotation.reshape(-1),
                                           model.jointPlacements[i].translation])
                           for i in range(1, model.njoints)], dtype=np.float64)
    inertias = np.array([np.concatenate([[model.inertias[i].mass], model.inertias[i].lever,
                                         model.inertias[i].inertia.reshape(-1)])
                         for i in range(1, model.njoints)], dtype=np.float64)
    return np.ascontiguousarray(placements), np.ascontiguousarray(inertias)


class NativeLaw:
    """One compiled controller: Pinocchio model copy, gains (shared with Python), MuJoCo pointers.

    The gain and friction arrays are the Python controller's own (faults edit them in place);
    `set_model` re-reads placements and inertias from a model a fault hands the controller.
    """

    def __init__(self, lib: ctypes.CDLL, mujoco_lib: ctypes.CDLL, model: pin.Model):
        self.lib, self.model = lib, model
        codes = joint_types(lib)
        unaligned = (codes["JointModelRevoluteUnaligned"], codes["JointModelPrismaticUnaligned"])
        types, axes = [], []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            code = codes.get(joint.shortname())
            if code is None:
                raise NativeUnavailable(f"joint type {joint.shortname()} is not compiled in")
            types.append(code)
            axis = getattr(joint.extract(), "axis", None)  # the unaligned joints have one
            if code in unaligned and axis is None:
                raise NativeUnavailable(f"no axis for joint {model.names[i]}")
            axes.append(np.zeros(3) if axis is None else np.asarray(axis, dtype=float))
        self._keep = [np.array(model.parents[1:], dtype=np.int32), np.array(types, np.int32),
                      np.ascontiguousarray(axes, dtype=np.float64), *_bodies(model),
                      np.ascontiguousarray(model.armature, dtype=np.float64),
                      np.ascontiguousarray(model.gravity.linear, dtype=np.float64)]
        self._spec = ModelSpec(model.njoints - 1, *map(_address, self._keep))
        self.ctx = lib.modbot_controller_new(ctypes.byref(self._spec))
        self._step1 = ctypes.cast(mujoco_lib.mj_step1, ctypes.c_void_p).value
        self._step2 = ctypes.cast(mujoco_lib.mj_step2, ctypes.c_void_p).value
        self.tau = np.zeros(0)

    @staticmethod
    def create(model: pin.Model) -> "NativeLaw | None":
        libs = try_load()
        if libs is None:
            return None
        try:
            return NativeLaw(*libs, model)
        except NativeUnavailable:
            return None

    def configure(self, law: str, qpos_adr: np.ndarray, qvel_adr: np.ndarray,
                  arm_dof: np.ndarray, arm_ctrl: np.ndarray, kv: np.ndarray,
                  viscous: np.ndarray, coulomb: np.ndarray, coulomb_velocity: float) -> None:
        n = len(kv)
        self._config = [np.ascontiguousarray(a, dtype=np.int64)
                        for a in (qpos_adr, qvel_adr, arm_dof, arm_ctrl)]
        for gains in (kv, viscous, coulomb):  # shared, so they must be contiguous float64
            assert gains.dtype == np.float64 and gains.flags.c_contiguous
        self._gains = (kv, viscous, coulomb)
        config = Config(0 if law == "computed_torque" else 1, n, *map(_address, self._config),
                        *map(_address, self._gains), float(coulomb_velocity))
        self.lib.modbot_controller_configure(self.ctx, ctypes.byref(config))
        self.tau = np.zeros(n)
        self._tau_address = _address(self.tau)

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._mj = (model, data)  # keep them alive while the library points into them
        binding = Mujoco(model._address, data._address, _address(data.qpos),
                         _address(data.qvel), _address(data.ctrl), self._step1, self._step2)
        self.lib.modbot_controller_bind(self.ctx, ctypes.byref(binding))

    def bind_step(self, ramp: np.ndarray, prev_ref: np.ndarray, last_ref: np.ndarray,
                  kv_refs: np.ndarray, warning_count: np.ndarray, bad_state: tuple[int, ...]):
        """Arrays `step` reads and writes in place (all owned by the env, kept alive here)."""
        arrays = (ramp, prev_ref, last_ref, kv_refs)
        for a in arrays:
            assert a.dtype == np.float64 and a.flags.c_contiguous
        self._step_arrays = (*arrays, warning_count)
        stride = warning_count.strides[0]
        counters = [_address(warning_count) + stride * k for k in bad_state]
        step = StepArrays(len(ramp), *map(_address, arrays), self._tau_address, *counters)
        self.lib.modbot_controller_bind_step(self.ctx, ctypes.byref(step))

    def bind_motors(self, scale: np.ndarray, limit: np.ndarray) -> None:
        """The motor map every substep applies to the torques (modbot.control.motors)."""
        for a in (scale, limit):
            assert a.dtype == np.float64 and a.flags.c_contiguous and len(a) == len(self.tau)
        self._motor_arrays = (scale, limit)
        self.lib.modbot_controller_bind_motors(self.ctx, _address(scale), _address(limit))

    def bind_observer(self, gain: float, dt: float, effort: np.ndarray,
                      residual: np.ndarray, acceleration: np.ndarray,
                      filtered_torque: np.ndarray) -> None:
        """Run the momentum observer (modbot.control.observer) inside every substep, updating
        `residual` [N·m], `acceleration` (the last substep's Δq̇/Δt [rad/s²], Pinocchio's
        velocity order) and `filtered_torque` (2 × n_arm: the clipped commanded torque and the
        law's unclipped one through the residual's filter [N·m]) in place; `effort` [N·m] is
        the drive's clip of the commanded torque."""
        for a in (effort, residual):
            assert a.dtype == np.float64 and a.flags.c_contiguous and len(a) == len(self.tau)
        assert filtered_torque.dtype == np.float64 and filtered_torque.flags.c_contiguous
        assert filtered_torque.shape == (2, len(self.tau))
        assert acceleration.dtype == np.float64 and acceleration.flags.c_contiguous
        self._observer_arrays = (effort, residual, acceleration, filtered_torque)
        self._observer = Observer(float(gain), float(dt), _address(effort), _address(residual),
                                  _address(acceleration), _address(filtered_torque))
        self.lib.modbot_controller_bind_observer(self.ctx, ctypes.byref(self._observer))

    def step(self, cmd_address: int) -> int:
        """A whole control step for the arm command at `cmd_address` [rad/s]; returns how many
        bad-state warnings MuJoCo raised (0: a sound step)."""
        return self.lib.modbot_controller_step(self.ctx, cmd_address)

    def set_model(self, model: pin.Model) -> None:
        """Placements and inertias from `model` (the same joints as the one it was built from)."""
        self.model = model
        self._bodies = _bodies(self.model)
        self.lib.modbot_controller_set_bodies(self.ctx, *map(_address, self._bodies))

    def torque(self, kv_ref_address: int) -> np.ndarray:
        """Arm torques [N·m] for the bound state; the returned array is reused by the next call."""
        self.lib.modbot_controller_torque(self.ctx, kv_ref_address, self._tau_address)
        return self.tau

    def __del__(self):
        ctx = getattr(self, "ctx", None)
        if ctx:
            self.lib.modbot_controller_free(ctx)
            self.ctx = None
