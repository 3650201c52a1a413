"""Control stage: the control step, the one owner of the loop that runs between two actions.

One control step for an arm velocity command q̇_cmd [rad/s]: at every physics substep s the
reference ramps from the last command to the new one (q̇_ref = q̇_prev + ramp_s·(q̇_cmd − q̇_prev)),
the torque law computes τ (modbot.control.torque), the motor map turns it into the applied
torque (modbot.control.motors: where motor faults act), and MuJoCo advances (mj_step2 then
mj_step1, dm_control's order: the work of one mj_step, but positions, velocities and contacts
stay consistent with the new qpos for the observation).

Two backends behind the one `step`: the compiled one (modbot.control.native: the whole step in
one C++ call) where the compiled torque law runs, else the Python loop; both read the same
motor map and give the same trajectory to rounding (tests/test_native.py).
"""

from __future__ import annotations

import mujoco
import numpy as np

from modbot.control.motors import MotorMap
from modbot.control.observer import MomentumObserver
from modbot.control.torque import TorqueController
from modbot.sim.indices import as_slice

# mjtWarning indices of MuJoCo's bad-state warnings (it resets the state when one occurs).
BAD_STATE_WARNINGS = (int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
                      int(mujoco.mjtWarning.mjWARN_BADQACC))


class ControlStep:
    def __init__(self, controller: TorqueController, model: mujoco.MjModel, data: mujoco.MjData,
                 arm_actuator, substeps: int, ramp: bool, observer_gain: float | None = None):
        self.controller, self.model, self.data = controller, model, data
        n = len(controller.kv)
        self.substeps = substeps
        # Fraction of the way from the last reference to the new one at each substep.
        self.ramp = np.arange(1, substeps + 1) / substeps if ramp else np.ones(substeps)
        self.prev_ref = np.zeros(n)  # last arm velocity command [rad/s]
        self.last_ref = np.zeros(n)  # reference at the last substep [rad/s]
        self.cmd = np.zeros(n)  # this step's arm velocity command [rad/s], written by the env
        self.motors = MotorMap(n)
        self._arm_actuator = as_slice(arm_actuator)
        self._applied = np.zeros(n)  # the Python backend's mapped torques [N·m]
        self._commanded = np.zeros(n)  # the Python backend's last commanded torques [N·m]
        self._warnings = data.warning.number  # a view of MjData's warning counters
        self.native = controller.native  # the compiled backend, or None
        # The momentum observer (modbot.control.observer): None where the spec turns it off.
        self.observer = None if observer_gain is None else MomentumObserver(
            controller, observer_gain, model.opt.timestep)
        if self.native is not None:
            self.native.bind_step(self.ramp, self.prev_ref, self.last_ref, controller.kv_refs,
                                  self._warnings, BAD_STATE_WARNINGS)
            self.native.bind_motors(self.motors.scale, self.motors.limit)
            if self.observer is not None:
                self.native.bind_observer(self.observer.gain, self.observer.dt, controller.effort,
                                          self.observer.residual, self.observer.acceleration,
                                          self.observer.filtered_torque)
            self._cmd_address = self.cmd.__array_interface__["data"][0]

    @property
    def compiled(self) -> bool:
        return self.native is not None

    def reset(self) -> None:
        """At an episode start: the reference starts from rest."""
        self.prev_ref[:] = 0.0
        self.last_ref[:] = 0.0
        if self.observer is not None:
            self.observer.reset()

    def step(self) -> bool:
        """One control step for the command in `self.cmd`; True where MuJoCo raised a bad-state
        warning (it then reset its state: the episode should end)."""
        if self.native is not None:
            return self.native.step(self._cmd_address) != 0
        before = self._bad_state_warnings()
        self._python_step()
        return self._bad_state_warnings() != before

    @property
    def residual(self) -> np.ndarray | None:
        """The observer's residual r per arm joint after the last substep [N·m] (a view that
        the next step overwrites), or None where the observer is off."""
        return None if self.observer is None else self.observer.residual

    @property
    def acceleration(self) -> np.ndarray | None:
        """The joints' measured acceleration over the last substep, Δq̇/Δt [rad/s²], in the
        controller's Pinocchio velocity order (a view), or None where the observer is off."""
        return None if self.observer is None else self.observer.acceleration

    @property
    def filtered_commanded_torque(self) -> np.ndarray | None:
        """The clipped commanded arm torques through the residual's own filter [N·m] (a view):
        what a weak motor's residual is (k − 1) times. None where the observer is off."""
        return None if self.observer is None else self.observer.filtered_torque[0]

    @property
    def filtered_law_torque(self) -> np.ndarray | None:
        """The torque law's unclipped arm torques through the same filter [N·m] (a view): where
        the law asks more than the drive's limit, the motor map scales this, not the clipped
        torque (modbot.control.motors). None where the observer is off."""
        return None if self.observer is None else self.observer.filtered_torque[1]

    @property
    def last_commanded_torque(self) -> np.ndarray:
        """The controller's arm torques at the last substep, before the motor map [N·m]."""
        return self.native.tau if self.native is not None else self._commanded

    def _bad_state_warnings(self) -> int:
        w = self._warnings
        return int(sum(w[k] for k in BAD_STATE_WARNINGS))

    def _python_step(self) -> None:
        """The Python backend: what modbot_controller_step (torque_law.cpp) does in C++."""
        m, d, cmd = self.model, self.data, self.cmd
        refs = self.prev_ref + self.ramp[:, None] * (cmd - self.prev_ref)  # (substeps, n)
        controller, motors, applied = self.controller, self.motors, self._applied
        np.multiply(refs, controller.kv, out=controller.kv_refs)
        arm_act, torque, ctrl = self._arm_actuator, controller.substep_torque, d.ctrl
        step1, step2 = mujoco.mj_step1, mujoco.mj_step2
        observer = self.observer
        for row in range(self.substeps):
            tau = torque(row)  # the compiled law's torque where it runs, else pin.rnea
            if observer is not None:
                observer.before_substep(d.qpos, d.qvel, tau, controller.kv_refs[row])
            if motors.nominal:  # the identity map: skip its two NumPy calls
                ctrl[arm_act] = tau
            else:
                motors.apply(tau, applied)
                ctrl[arm_act] = applied
            step2(m, d)
            step1(m, d)
            if observer is not None:
                observer.after_substep(d.qvel)
        self._commanded[:] = tau
        self.last_ref[:] = refs[-1]
        self.prev_ref[:] = cmd
