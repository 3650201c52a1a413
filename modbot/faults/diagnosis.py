"""Faults stage: fault diagnosis from the momentum observer (docs/diagnosis.md).

The observer (modbot.control.observer) gives, after every control step, the per-joint residual
r [N·m]: the torque the controller's Pinocchio model does not explain. This module turns it into
a diagnosis with what a real robot knows and nothing else:

* **The load it knows of.** While the gripper is commanded closed the robot may hold an object
  (or press on the table), whose force at the grip point shows in r as J_zᵀ f_z (J_z: the
  vertical row of the grip point's Jacobian, from the controller's Pinocchio model). In that
  regime the residual is first projected off J_z; with the gripper open it is used as it is.
  A free 6-D wrench would explain almost any residual of a 7-joint arm, so only the vertical
  force, the weight of a held object and the push of the table, is taken out. The `force`
  contact model (`Calibration.contact`) takes out, for detection only, any 3-D force at the grip
  point near the table and while holding (the column space of the grip point's Jᵀ: 3 of 7
  directions): a learned policy pushes the cube and the table with open fingers, which puts
  tens of N·m on r there.
* **Detection.** A joint alarm when any projected |r_j| passes its threshold, a load alarm when
  the vertical force f_z = J_zᵀr / J_zᵀJ_z is more downward than any seen nominally; both
  thresholds per regime, calibrated from nominal episodes of the task (`calibrate`).
* **Isolation.** The hypothesis that explains r best in least squares: one joint e_j (with the
  vertical force free in the holding regime), or the load direction J_z alone (a payload).
  Under the `force` contact model near the table, where r is no single joint's, the fit is
  made beside an unknown grip force (modbot.faults.contact); where that leaves several joints
  alike (a pressed hand: the table carries what the motor lost), isolation waits for the hand
  to leave the table and then fits each joint beside a free vertical force (the held object).
* **Identification.** The joint's fault torque s_j [N·m]; with the commanded torque τ_j it gives
  a motor's k = 1 + s_j/τ_j (refined by least squares over the steps after detection); a joint
  that stays at rest against a velocity command is `locked`, k < 0.15 `free`, k < 0.95 `weak`,
  a poor single-joint fit `model_mismatch`; a load alarm gives `payload` with m = −Δf_z/g.

Bad calibration files are refused with a UserError naming the file and what differs. The
pieces the residual is judged by (the load direction, the regimes, the module fit) are
modbot.faults.residual.
"""

from __future__ import annotations

import numpy as np

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError
from modbot.faults.contact import (  # noqa: F401  (contact_basis, project_off_basis: re-exported)
    contact_basis, early_thresholds, grip_force, hidden_joints, joint_with_vertical_force,
    project_off_basis, projected_fit, projected_reach, projected_torque, projected_unexplained)
from modbot.faults.module_watch import ModuleWatch
from modbot.faults.residual import (  # noqa: F401  (the residual's pieces, re-exported)
    CLEAR, EARLY_WAIT, FAULT_CLASSES, GRAVITY, LIFT_WAIT, MISMATCH_SHARE, NEAR_HEIGHT, RAW_FIT,
    RELEASE_STEPS, SETTLE_STEPS, SEVERITY_REACH, Diagnosis, EmptyHand, LoadDirection, ModuleFit,
    RegimeWindow, SeverityFit, hand_empty, letting_go, project_off, regime, seen_residual,
    vertical_force)
from modbot.faults.stall import (MOVE_REFERENCE, STILL_VELOCITY, RecentStops, StallWatch,
                                 at_limit, lock_explains, off_stops, single_joint_shares,
                                 stopped_dead)
from modbot.faults.diagnosis_calibration import (  # noqa: F401  (the file, re-exported)
    FORMAT, Calibration, controller_fingerprint, load_calibration, save_calibration)
from modbot.spec.contact import FORCE_MODELS

# How much better than a single joint and than the load direction alone a joint beside a free
# vertical force must explain r to be taken where the hand may hold something (the fit has one
# more parameter than either), and the |cos| to J_z above which a joint is taken from that fit
# but keeps its single-joint fault torque (the free force would absorb part of it).
FREE_FORCE_GAIN = 0.25
FREE_FORCE_MAX_COS = 0.7
# [kg]: a payload is isolated as one where the vertical force says the hand carries at least
# this much more than nominal episodes ever showed (or the load alarm fired); a load-direction
# fit with no weight behind it is a joint's (docs/diagnosis.md §2).
MIN_PAYLOAD_MASS = 0.1
FREE_K = 0.15  # a motor fitted below this k gives no torque to speak of: `free`
# Control steps after the detection over which a motor's class and k are refitted, and up to
# which k alone goes on being refitted while nothing changes: the same regime, the joint moving
# and off its stops (docs/diagnosis.md §2: a free wrist under a held cube reads k ≈ 0.2 over
# the first 5 steps of its fall, the cube's lag in the grip, and ≈ 0.05 over 12).
REFINE_STEPS = 5
SEVERITY_STEPS = 12
# [N·m] A fit whose REFINE_STEPS saw no fault torque this large goes on up to WEAK_FIT_STEPS,
# until that many of its steps have: below it the grasp's own moments at the fingers (up to
# 1.6 N·m at the centralized policy's wrist) bias k (a wrist at k = 0.25 detected at its first
# 0.5 N·m read 0.35, docs/diagnosis.md §2).
STRONG_FAULT_TORQUE = 1.0
WEAK_FIT_STEPS = 40


class Diagnoser:
    """Per control step: `update()` after `env.step`; returns the Diagnosis at detection and
    refines its severity for `refine_steps` more steps. `groups` maps agent → action indices.
    The defaults (no lasting alarm, isolation at once) gave the best isolation in the benchmark
    (docs/diagnosis.md); the other settings trade it for earlier detection."""

    def __init__(self, env: ManipulatorEnv, calibration: Calibration,
                 groups: dict[str, list[int]] | None = None,
                 refine_steps: int = REFINE_STEPS,
                 lasting: bool = False, defer_steps: int = 0,
                 severity_steps: int = SEVERITY_STEPS):
        self.env = env.unwrapped
        if self.env.control_step.residual is None:
            raise UserError("fault diagnosis needs the momentum observer "
                            "(controller.observer.enabled: true in the task preset).")
        self.cal = calibration
        self.free = np.array(calibration.thresholds_free)
        self.holding = np.array(calibration.thresholds_holding)
        far = calibration.thresholds_far
        self.thresholds = {"free": self.free, "holding": self.holding,
                           "far": None if far is None else np.array(far)}
        self.persistent = {"free": np.array(calibration.persistent_free),
                           "holding": np.array(calibration.persistent_holding),
                           "far": None if calibration.persistent_far is None else np.array(
                               calibration.persistent_far)}
        far_floor = calibration.force_floor_far
        self.floors = {"free": calibration.force_floor_free,
                       "far": calibration.force_floor_free if far_floor is None else far_floor,
                       "holding": calibration.force_floor_holding}
        self.early = {k: None if v is None else np.array(v) for k, v in (
            ("free", calibration.early_scale_free), ("holding", calibration.early_scale_holding))}
        # A file without the lifted regime judges a lifted hand by the closed gripper's.
        self.has_lifted = calibration.thresholds_lifted is not None
        if self.has_lifted:
            self.thresholds["lifted"] = np.array(calibration.thresholds_lifted)
            self.persistent["lifted"] = np.array(calibration.persistent_lifted)
            self.floors["lifted"] = calibration.force_floor_lifted
            self.early["lifted"] = None if calibration.early_scale_lifted is None else \
                np.array(calibration.early_scale_lifted)
        # lifted 'weight-if-stopped': where a joint has just stopped, r less the weight
        # alone is judged too, by these thresholds [N·m] (the lock's own check, below).
        self.weight_if_stopped = None if calibration.lifted != "weight-if-stopped" else \
            np.array(calibration.thresholds_lifted_weight)
        self.stops = RecentStops(env.unwrapped.n_arm)
        self.window = RegimeWindow(calibration.window, env.unwrapped.n_arm)
        self.empty_hand = EmptyHand()
        self.load = LoadDirection(self.env)
        self.stalls = StallWatch(self.env)
        self.stall_limit = None if calibration.stall_steps is None else np.array(
            calibration.stall_steps)
        self.modules = ModuleFit(self.env)
        self.watch = ModuleWatch(self.env, self.modules.columns)
        self.groups = groups or {}
        self.refine_steps = refine_steps
        self.severity_steps = max(severity_steps, refine_steps)
        # lasting: also alarm on the window mean (earlier detection of small lasting faults,
        # worse isolation under contact: docs/diagnosis.md); defer_steps: wait up to that many
        # steps after an alarm for one hypothesis to explain the residual.
        self.lasting = lasting
        self.defer_steps = defer_steps
        self.reset()

    def reset(self) -> None:
        self.step = 0
        self._speed = np.zeros(self.env.n_arm)  # the arm joints' |q̇| at the last update [rad/s]
        self.diagnosis: Diagnosis | None = None
        self._fit = SeverityFit()  # the k estimate
        self._refine_regime: str | None = None  # the regime of the first refitted step
        self._extending = True  # k still refitted past refine_steps (until something changes)
        self._rest_steps = 0
        self.held_force = 0.0  # the held object's vertical force, estimated while held [N]
        self._alarm_step: int | None = None  # the first alarm, while isolation waits
        self._after_lift = False  # isolation waits for the hand to leave the table
        self._fallback: Diagnosis | None = None  # ... and would take this if it never does
        self._watching: Diagnosis | None = None  # a payload, until the window tells a module
        self._early_only = False  # the pending alarm passed only early-warning thresholds
        self._last_alarm = -1  # the last step any threshold was passed
        self.watch.reset()
        self.stalls.reset()
        self.stops.reset()
        self._vertical_free = False  # the diagnosis's joint was fitted beside a free f_z
        self._projected = False  # ... or beside an unknown grip force
        self._regime = "free"
        self.window.reset()
        self.empty_hand.reset()

    def _agent_of(self, joint: int) -> str | None:
        return next((a for a, idx in self.groups.items() if joint in idx), None)

    def is_holding(self) -> bool:
        env = self.env
        return env.robot.has_gripper and env.last_action[env.n_arm] > 0.0

    def current_thresholds(self) -> np.ndarray:
        """The per-joint thresholds of the regime of the last update [N·m]."""
        return self.thresholds[self._regime]

    def passes_thresholds(self, torques: np.ndarray) -> bool:
        """Whether a residual of exactly `torques` [N·m] would pass the last update's fixed
        thresholds, after what its regime takes out for contact (the benchmark's "visible")."""
        seen = seen_residual(torques, self.load.linear[2], self.load.linear, self._regime,
                             self.cal.contact, self.load.twist, self.cal.lifted)
        return bool(np.any(np.abs(seen) > self.current_thresholds()))

    def update(self) -> Diagnosis | None:
        env = self.env
        r = self._off_stops(env.control_step.residual)
        step, self.step = self.step, self.step + 1
        previous_speed, self._speed = self._speed, np.abs(env.data.qvel[env.index.arm_qvel])
        if self.weight_if_stopped is not None:  # only its weight check asks for stops
            self.stops.push(previous_speed, self._speed, env.last_ref)
        jz = self.load()
        holding = self.is_holding()
        settled = self.empty_hand.push(hand_empty(env))
        where = regime(holding, settled, self.load.height, self.cal.near_height)
        letting = letting_go(env, settled, self.load.height, self.cal.near_height)
        self._regime = where = where if where != "lifted" or self.has_lifted else "holding"
        seen = seen_residual(r, jz, self.load.linear, where, self.cal.contact, self.load.twist,
                             self.cal.lifted)
        force = vertical_force(r, jz)
        if self.stall_limit is not None:  # the stall watch is on (calibrated with --stalls)
            self.stalls.push()
        if self.diagnosis is not None:
            self._refine(r, jz, holding)
            return self.diagnosis
        stalled = None if self.stall_limit is None else self.stalls.stalled(self.stall_limit)
        # A stall is the joint's own unless the residual points elsewhere: past a threshold at
        # another joint and not at this one (a weak wrist's arm pressing the elbow still).
        over = np.abs(seen) > self.thresholds[where]
        if stalled is not None and (over[stalled] or not over.any()):
            # A joint standing still longer than any nominal stall: locked, whatever else the
            # residual is waiting for (its alarm, if one came first, is the detection).
            first = step if self._alarm_step is None else min(self._alarm_step, step)
            self._after_lift, self._watching = False, None
            return self._locked(first, stalled, r, step)
        if self._watching is not None:
            self.watch.push(r, self._contact_free(where))
            if not self.watch.full:
                return None
            self.diagnosis = self._watched(r)
            self.diagnosis.isolated_step = step
            return self.diagnosis
        if self._after_lift:
            lifted = self.load.height >= self.cal.near_height
            if not lifted and step - self._alarm_step < LIFT_WAIT:
                return None
            self._after_lift = False
            # Lifted: the joint beside the held object's weight; never lifted: the fit of r as
            # it was at the alarm.
            self.diagnosis = self._isolate_lifted(self._alarm_step, r, jz) if lifted \
                else self._fallback
            self.diagnosis.isolated_step = step
            return self.diagnosis
        thresholds = self.thresholds[where]
        # Letting go high up, the object may still weigh on the hand: the carried weight's floor.
        floor = min(self.floors[where], self.floors["lifted" if self.has_lifted else "holding"]) \
            if letting else self.floors[where]
        mean = self.window.push(seen, where)
        fixed = bool(np.any(np.abs(seen) > thresholds))
        early = self._early_alarm(seen, r, where) and not fixed
        instant = fixed or early
        lasting = self.lasting and mean is not None and bool(
            np.any(np.abs(mean) > self.persistent[where]))
        load_alarm = force < floor * (1 + self.cal.margin) - 0.5  # 0.5 N below the floor
        if not (instant or lasting or load_alarm) and where == "lifted" and \
                self.weight_if_stopped is not None:
            locked = self._stopped_under_weight(r, jz)
            if locked is not None:
                first = step if self._alarm_step is None else self._alarm_step
                return self._locked(first, locked, r, step)
        if not (instant or lasting or load_alarm):
            if self._early_only and step - self._last_alarm >= EARLY_WAIT:
                # an early warning that stayed away EARLY_WAIT steps: a transient, not a fault
                self._alarm_step, self._early_only = None, False
            # The object's weight (and the table's push) while held: a running estimate from
            # the steps without alarm, which isolation subtracts instead of fitting a free force.
            self.held_force = 0.7 * self.held_force + 0.3 * force if holding else 0.0
            return None
        self._last_alarm = step
        if self._alarm_step is None:
            self._alarm_step, self._early_only = step, early and not (lasting or load_alarm)
        elif not early:
            self._early_only = False
        # An early warning is isolated on a residual past the fixed thresholds, or once it has
        # lasted EARLY_WAIT steps: a small first residual under contact isolates poorly.
        if self._early_only and step - self._alarm_step < EARLY_WAIT:
            return None
        # Isolate once one hypothesis explains the residual (a contact can hide a joint's
        # deficit for a few steps: the table pushes back what the weak motor no longer holds),
        # or after `defer_steps` anyway; the detection step stays the first alarm's.
        if self._unexplained(r, jz, holding) > 0.2 and step - self._alarm_step < self.defer_steps:
            return None
        # A residual barely over its thresholds (an onset's first step: the observer still
        # settling) that no hypothesis explains is not yet a model mismatch: wait up to
        # SETTLE_STEPS for it to grow (a weak motor it already fits is isolated at once).
        if step - self._alarm_step < SETTLE_STEPS and \
                not np.any(np.abs(seen) > CLEAR * thresholds) and \
                self._unexplained(r, jz, holding) > MISMATCH_SHARE:
            return None
        if self._near_contact(where) and not self._vertical_explains(r, jz) and \
                self._raw_unexplained(r) > RAW_FIT and len(hidden_joints(r, self.load.linear)) > 1:
            self._after_lift = True  # the contact hides which joint: wait for the lift
            self._fallback = self._isolate(self._alarm_step, r, jz, holding, force - floor,
                                           load_alarm, beside_contact=False)
            return None
        stopped = stopped_dead(previous_speed, self._speed, env.last_ref,
                               np.abs(seen) / thresholds)
        if stopped is not None:  # a joint stopped dead where r is largest: locked
            return self._locked(self._alarm_step, stopped, r, step)
        self.diagnosis = self._isolate(self._alarm_step, r, jz, holding, force - floor,
                                       load_alarm)
        if self.diagnosis.fault_class == "payload" and not holding and hand_empty(env):
            # A load on an empty hand, or a heavier last link: the window of configurations
            # tells them apart (modbot.faults.module_watch); the detection step stays.
            self._watching, self.diagnosis = self.diagnosis, None
            self.watch.push(r, self._contact_free(where))
            return None
        self.diagnosis.isolated_step = step
        return self.diagnosis

    def _locked(self, first: int, j: int, r: np.ndarray, step: int) -> Diagnosis:
        """A lock at joint j, detected at `first` and isolated at `step` (no severity)."""
        self.diagnosis = Diagnosis(first, "locked", self.env.robot.arm_joints[j], j,
                                   self._agent_of(j), None, 1.0, float(r[j]),
                                   isolated_step=step)
        return self.diagnosis

    def _stopped_under_weight(self, r: np.ndarray, jz: np.ndarray) -> int | None:
        """lifted 'weight-if-stopped': the joint that has just stopped (RecentStops) where
        r less the carried weight alone passes its thresholds and a lock there explains it
        (stall.lock_explains), else None. A lock under the carried object puts its constraint
        torque mostly in the span of a grip force's, which 'force' takes out; the weight alone
        leaves it, and with it the grasp's horizontal forces as the hand swings, which no
        fault needs a joint to stop for."""
        joint = self.stops.recent()
        if joint is None:
            return None
        over, shares = self.weight_check(r, jz)
        if not np.any(over > 1.0):
            return None
        return joint if lock_explains(joint, over, shares) else None

    def weight_check(self, r: np.ndarray, jz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """weight-if-stopped's figures of a residual r [N·m]: per arm joint, |r less the
        carried weight alone (off J_z)| over its weight threshold, and the share of that a
        torque at the joint alone leaves unexplained (stall.single_joint_shares)."""
        weighed = project_off(r, jz)[0]
        axes = np.array([project_off(axis, jz)[0] for axis in np.eye(len(r))])
        return np.abs(weighed) / self.weight_if_stopped, single_joint_shares(weighed, axes)

    def _off_stops(self, r: np.ndarray) -> np.ndarray:
        """r with the joints resting on a range stop taken out (`off_stops`): what the stop
        holds is neither a joint's nor the load's torque."""
        return off_stops(self.env, r)[0]

    def _watched(self, r: np.ndarray) -> Diagnosis:
        """The payload being watched, or the swapped module the window's fit found."""
        payload, self._watching = self._watching, None
        module = self.watch.decide()
        if module is None:
            return payload
        return self._mismatch(payload.step, module, r, payload.confidence)

    def _contact_free(self, where: str) -> bool:
        """Nothing but the robot touches the robot: the far regime, or every step where the
        calibration has none (no near height)."""
        return where == "far" or self.cal.near_height is None

    def _early_alarm(self, seen: np.ndarray, r: np.ndarray, where: str) -> bool:
        """The early-warning thresholds (force-scaled, calibration's early_scale_*) passed."""
        scale = self.early.get(where)
        if scale is None:
            return False
        limit = early_thresholds(scale, grip_force(r, self.load.linear), self.cal.margin)
        return bool(np.any(np.abs(seen) > np.minimum(limit, self.thresholds[where])))

    @property
    def pending_step(self) -> int | None:
        """The detection step of an alarm whose isolation waits for the lift, else None."""
        return self._alarm_step if (self._after_lift or self._watching is not None) else None

    def outcome(self) -> Diagnosis | None:
        """What an episode ended with: the diagnosis; for a detection still waiting for the
        lift, the fit of r as it was at the alarm (isolated_step None); or None."""
        if self.diagnosis is None and self._after_lift:
            return self._fallback
        if self.diagnosis is None and self._watching is not None:
            watching = self._watching
            d = self._watched(self._off_stops(self.env.control_step.residual))
            self._watching = watching  # outcome() only looks: the watch goes on
            return d
        return self.diagnosis

    def _near_contact(self, where: str) -> bool:
        """Under the `force` contact model, a step where the table or a held object may push
        the grip point: near the table, or holding (not the far regime)."""
        return (self.cal.contact in FORCE_MODELS and where != "far"
                and self.cal.near_height is not None
                and self.load.height < self.cal.near_height)

    def _vertical_explains(self, r: np.ndarray, jz: np.ndarray) -> bool:
        """A vertical force at the grip point (a load) explains r: what it leaves passes no
        threshold of the current regime."""
        rest, _ = project_off(r, jz)
        return bool(np.all(np.abs(rest) <= self.thresholds[self._regime]))

    @staticmethod
    def _raw_unexplained(r: np.ndarray) -> float:
        """The fraction of r's energy its largest joint leaves (0: one joint's residual)."""
        return 1.0 - float(np.max(r ** 2)) / (float(r @ r) + 1e-12)

    def _isolate_lifted(self, step: int, r: np.ndarray, jz: np.ndarray) -> Diagnosis:
        """Isolation after the lift of an alarm the table's contact hid: each joint beside a
        free vertical force (the held object, whose weight the table carried until now), or
        the vertical force alone (a payload) where what it leaves passes no threshold."""
        errors, torques, _ = joint_with_vertical_force(r, jz)
        _, f = project_off(r, jz)
        load_error = float(np.sum((r - f * jz) ** 2))
        order = np.argsort(errors)
        j = int(order[0])
        confidence = float(1.0 - errors[j] / max(float(errors[order[1]]), 1e-12))
        if self._vertical_explains(r, jz):
            return Diagnosis(step, "payload", None, None, None, 0.0, confidence, float(f))
        self._vertical_free = True
        self._fit.start(torques[j], *self._commanded(j))
        d = Diagnosis(step, "weak", self.env.robot.arm_joints[j], j, self._agent_of(j), None,
                      confidence, float(torques[j]))
        self._classify(d, float(errors[j]) / max(load_error, 1e-12))
        return d

    def _unexplained(self, r: np.ndarray, jz: np.ndarray, holding: bool) -> float:
        """The fraction of the (load-free) residual's energy the best hypothesis leaves."""
        rest = self._load_free(r, jz, holding)
        total = float(rest @ rest) + 1e-12
        _, f = project_off(rest, jz)
        return min(float(total - np.max(rest ** 2)), float(np.sum((rest - f * jz) ** 2))) / total

    def _load_free(self, r: np.ndarray, jz: np.ndarray, holding: bool) -> np.ndarray:
        """r less the held object's estimated force (holding), else r."""
        return r - self.held_force * jz if holding else r

    def _isolate(self, step: int, r: np.ndarray, jz: np.ndarray, holding: bool,
                 excess_force: float, load_alarm: bool, beside_contact: bool = True
                 ) -> Diagnosis:
        env, n = self.env, self.env.n_arm
        rest = self._load_free(r, jz, holding)
        total = float(rest @ rest) + 1e-12
        errors = np.append(total - rest ** 2, 0.0)  # one joint e_j: the rest of r unexplained
        _, f = project_off(rest, jz)
        errors[n] = float(np.sum((rest - f * jz) ** 2))  # a force along the load direction
        static_load_error = errors[n]  # what a swapped module is weighed against, as before
        if self._contact_free(self._regime) and self.cal.near_height is not None:
            # Nothing touches the robot: a load at the hand is a mass there, whose inertia
            # shows while the arm accelerates (a payload from the start, at the first step of
            # a learned policy's fast approach: r at joints 1 and 3, which J_z does not reach).
            column = self.watch.point_column()
            _, m = project_off(rest, column)
            errors[n] = min(errors[n], float(np.sum((rest - m * column) ** 2)))
        torques = rest.copy()
        order = np.argsort(errors)
        best, second = int(order[0]), int(order[1])
        if beside_contact and best < n and self._near_contact(self._regime) and \
                not self._vertical_explains(rest, jz) and self._raw_unexplained(rest) > RAW_FIT:
            # Near the table r is not one joint's: fit the joint beside an unknown grip force
            # (here it singles one out; where it does not, update() waited for the lift).
            best, _, torques[best] = projected_fit(rest, self.load.linear)
            second = int(next(k for k in order if k != best))
            self._projected = True
            # What the class reads is what the projected fit leaves, not the raw fit's rest
            # (which holds the grip force: a weak joint 2 pressed on the table is no mismatch).
            errors[best] = projected_unexplained(rest, self.load.linear, best) * total
        thresholds = self.thresholds[self._regime]
        # Something may be in the hand whose weight the running estimate no longer gives (a
        # wrist that gives way tilts, drops or lets the object slip): each joint beside a free
        # vertical force.
        maybe_held = not self._projected and (holding or not hand_empty(env))
        free_errors, free_torques, _ = joint_with_vertical_force(r, jz) if maybe_held \
            else (None, None, None)

        def beside_free_force(j: int) -> None:
            # The joint, but not its fault torque, for a joint whose own direction lies near
            # J_z (the shoulder, which carries the arm: |cos| 0.83 on the working pose): there
            # the free force takes part of the torque, and k would be off.
            if abs(jz[j]) <= FREE_FORCE_MAX_COS * (np.linalg.norm(jz) + 1e-12):
                torques[j], errors[j] = free_torques[j], free_errors[j]
                self._vertical_free = True

        if maybe_held:  # taken where it explains r far better than both fits above
            j = int(np.argmin(free_errors))
            if free_errors[j] < FREE_FORCE_GAIN * min(errors[best], errors[n]) and \
                    abs(free_torques[j]) > thresholds[j]:
                second, best = best if best != j else n, j
                beside_free_force(j)
        confidence = float(np.clip(1.0 - errors[best] / max(errors[second], 1e-12), 0, 1))
        if best == n or (load_alarm and errors[n] < 0.1 * total):
            # A load at the hand would reach the joints after the last one the residual
            # reaches; where it stops short of them, a swapped module it reaches explains it.
            module = self.modules(rest, thresholds)
            if module is not None and module[1] < static_load_error / total and self._stops_short(
                    rest, f * jz, thresholds):
                return self._mismatch(step, module, rest, confidence)
            mass = float(max(0.0, -excess_force) / GRAVITY)  # [kg]
            if load_alarm or mass >= MIN_PAYLOAD_MASS:
                return Diagnosis(step, "payload", None, None, None, mass, confidence, float(f))
            # No heavier than nominal: the load's direction fits, but no load weighs there (a
            # weak wrist under a held cube: the cube's weight on the grip point changes as the
            # hand tips): the best joint, alone or beside a free vertical force.
            best = int(np.argmin(errors[:n]))
            if maybe_held:
                j = int(np.argmin(free_errors))
                if free_errors[j] < errors[best]:
                    best = j
                    beside_free_force(j)
            second = n
            confidence = float(np.clip(1.0 - errors[best] / max(errors[n], 1e-12), 0, 1))
        j = best
        name = env.robot.arm_joints[j]
        if not self._projected and self._near_contact(self._regime) and \
                projected_reach(self.load.linear, j) > SEVERITY_REACH:
            # The joint singled out, its fault torque is still fitted beside an unknown grip
            # force near the table: a table that takes part of the load leaves r looking like
            # one joint's, only smaller (a weak joint 2 pressing the cube: 5 of 12 N·m).
            torques[j] = projected_torque(rest, self.load.linear, j)
            errors[best] = projected_unexplained(rest, self.load.linear, j) * total
            self._projected = True
        self._fit.start(torques[j], *self._commanded(j))
        d = Diagnosis(step, "weak", name, j, self._agent_of(j), None, confidence,
                      float(torques[j]))
        self._classify(d, errors[best] / total)
        return d

    @staticmethod
    def _stops_short(rest: np.ndarray, load: np.ndarray, thresholds: np.ndarray) -> bool:
        """True where the load's torque `load` would pass twice the threshold at some joint
        after the last joint `rest` passes its threshold (rest is quiet there), for a residual
        clear of its thresholds (5× at some joint: not an onset's first, unsettled step)."""
        reached = np.flatnonzero(np.abs(rest) > thresholds)
        if len(reached) == 0 or not np.any(np.abs(rest) > CLEAR * thresholds):
            return False
        after = slice(int(reached[-1]) + 1, None)
        return bool(np.any(np.abs(load[after]) > 2 * thresholds[after]))

    def _mismatch(self, step: int, module: tuple[int, float], rest: np.ndarray,
                  confidence: float) -> Diagnosis:
        """A swapped module at joint j: severity the residual's size [N·m] (the mass and its
        distribution are not told apart from one configuration)."""
        j, _ = module
        d = Diagnosis(step, "model_mismatch", self.env.robot.arm_joints[j], j,
                      self._agent_of(j), float(np.linalg.norm(rest)), confidence,
                      float(rest[j]))
        d.module = True
        return d

    def _commanded(self, j: int) -> tuple[float, float]:
        """The torque the controller commanded of joint j, clipped as the drive clips, and the
        law's unclipped torque, both through the residual's own filter [N·m]: r lags a changing
        fault torque by 1/K_O, and the same lag on τ keeps k = 1 + s/τ unbiased (against the
        last substep's τ a learned policy's fast torques put k off by 0.1-0.3;
        docs/diagnosis.md §2)."""
        step = self.env.control_step
        return float(step.filtered_commanded_torque[j]), float(step.filtered_law_torque[j])

    def _k(self) -> float | None:
        return self._fit.k()

    def _classify(self, d: Diagnosis, unexplained: float) -> None:
        env, j = self.env, d.joint_index
        moving_cmd = abs(env.last_ref[j]) > MOVE_REFERENCE  # [rad/s] asked of the joint
        at_rest = abs(env.data.qvel[env.index.arm_qvel[j]]) < STILL_VELOCITY  # [rad/s] measured
        self._rest_steps = self._rest_steps + 1 if (moving_cmd and at_rest) else 0
        k = self._k()
        if self._rest_steps >= 1:
            d.fault_class, d.severity = "locked", None
        elif unexplained > MISMATCH_SHARE:
            d.fault_class, d.severity = "model_mismatch", d.fault_torque
        elif k is not None and k < FREE_K:
            d.fault_class, d.severity = "free", k
        else:
            d.fault_class, d.severity = "weak", k

    def _refine(self, r: np.ndarray, jz: np.ndarray, holding: bool) -> None:
        d = self.diagnosis
        if d is None or d.joint_index is None or d.module:
            return
        since = self.step - d.step
        extended = since > self.refine_steps
        if extended and not self._keeps_refining(d):
            return
        j = d.joint_index
        if at_limit(self.env, j):  # what the joint's own torque is, its stop hides: no fit
            return
        if self._refine_regime is None:
            self._refine_regime = self._regime
        rest = self._load_free(r, jz, holding)
        # Fitted beside an unknown grip force: since the isolation, or from the step a contact
        # may have arrived (a weak joint 2 lets the hand down onto the table).
        projected = self._projected or (self._near_contact(self._regime)
                                        and projected_reach(self.load.linear, j) > SEVERITY_REACH)
        if self._vertical_free:  # the held object's weight unknown: fitted beside the joint
            rest = rest.copy()
            rest[j] = joint_with_vertical_force(r, jz)[1][j]
        elif projected:
            rest = rest.copy()
            rest[j] = projected_torque(r, self.load.linear, j)
        self._fit.push(float(rest[j]), *self._commanded(j))
        d.history.append(float(rest[j]))
        if extended:  # k alone: the class stays what the first steps made it, free or weak
            k = self._k()
            if k is not None:
                d.fault_class, d.severity = ("free" if k < FREE_K else "weak"), k
            return
        total = float(rest @ rest) + 1e-12
        unexplained = projected_unexplained(r, self.load.linear, j) if projected \
            and not self._vertical_free else float(total - rest[j] ** 2) / total
        if d.fault_class != "locked":
            self._classify(d, unexplained)

    def _keeps_refining(self, d: Diagnosis) -> bool:
        """Past refine_steps: k goes on being refitted, up to severity_steps, while the motor
        fault's setting holds: the regime of the first refitted step, the joint moving (a
        resting joint leans on something) and off its stops; where none of the refine_steps
        saw a fault torque of STRONG_FAULT_TORQUE, up to WEAK_FIT_STEPS while fewer than
        refine_steps of its steps have. Once not, never again; a step in another regime is
        only left out (a policy that opens its gripper command for one step as the wrist drops
        under its cube: docs/diagnosis.md §2)."""
        env, j = self.env, d.joint_index
        moving = abs(env.data.qvel[env.index.arm_qvel[j]]) >= STILL_VELOCITY  # [rad/s]
        strong = [abs(s) >= STRONG_FAULT_TORQUE for s in d.history]
        weak_start = not any(strong[:self.refine_steps]) and sum(strong) < self.refine_steps
        last = max(self.severity_steps, WEAK_FIT_STEPS) if weak_start else self.severity_steps
        self._extending = self._extending and d.fault_class in ("weak", "free") and \
            self.step - d.step <= last and moving and not at_limit(env, j)
        return self._extending and self._regime == self._refine_regime
