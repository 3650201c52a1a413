"""Faults stage: a joint that stands still while the controller asks it to move (docs/diagnosis.md
§2, "Stalls"), from what a real robot has: its encoders' velocity and its own reference.

A locked joint shows in the momentum observer's residual only as the constraint torque that holds
it, which is small where the policy moves the joint gently (a learned policy at mid-episode: a
locked elbow detected in 21 % of episodes from the residual alone). Its velocity is another
matter: it is zero at once, while the reference keeps asking for motion. Nominal episodes show
such stalls too (a joint at its range limit, a hand pressed on the table), but short ones, and
per joint: the calibration records the longest, and a stall longer than that is a locked joint.
"""

from __future__ import annotations

import numpy as np

from modbot.envs.manipulator import ManipulatorEnv

STILL_VELOCITY = 1e-3  # [rad/s]: a joint measured slower than this stands still
MOVE_REFERENCE = 0.05  # [rad/s]: a reference this large asks the joint to move (classes)
# [rad/s]: a stall counts the steps whose reference asks at least this, ten times the still
# velocity: a velocity-controlled joint follows such a reference unless something holds it (a
# learned policy moves a joint this gently at times, 0.01-0.06 rad/s).
STALL_REFERENCE = 0.01
AT_LIMIT = 0.01  # [rad]: within this of its range limit, a joint pushed outward is no stall
# A stall is a fault once it lasts more than STALL_FACTOR × the calibration's longest plus
# STALL_MARGIN control steps: nominal stalls have a long tail (the shipped two-agent policy's
# joint 5: at most 2 steps in 50 calibration episodes, 4 in one of 30 others), a lock's grows
# without end, so the margin costs a few steps of delay, not detections.
STALL_FACTOR, STALL_MARGIN = 2, 2
# [rad/s] A joint at least this fast one control step and standing still (STILL_VELOCITY) the
# next stopped dead: a lock's signature (a joint slowing to rest under its controller takes
# several steps of 40 ms for it).
STOP_FROM = 10 * STILL_VELOCITY


def stopped_dead(previous_speed: np.ndarray, speed: np.ndarray, reference: np.ndarray,
                 over: np.ndarray) -> int | None:
    """At an alarm, the arm joint that a lock explains better than its residual can: the one
    joint that stopped dead at this step (|q̇| [rad/s] at least STOP_FROM a control step
    before, under STILL_VELOCITY now) while its reference [rad/s] asks it to move
    (STALL_REFERENCE), provided its own residual is past its threshold and the furthest past
    of all (`over`: |seen r_j| / threshold_j). Else None. Where the table or the held object
    spreads a lock's constraint torque over the chain, the residual at its first step fits a
    load as well as the lock (a locked elbow under a carried cube, docs/diagnosis.md §2); the
    encoders do not."""
    stopped = _still_asked(speed, reference) & (previous_speed >= STOP_FROM) & (over > 1.0)
    if stopped.sum() != 1:
        return None
    j = int(np.flatnonzero(stopped)[0])
    return j if _furthest_past(j, over) else None


def _still_asked(speed: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Per arm joint: standing still (|q̇| under STILL_VELOCITY [rad/s]) while its reference
    asks it to move (more than STALL_REFERENCE)."""
    return (speed < STILL_VELOCITY) & (np.abs(reference) > STALL_REFERENCE)


def _furthest_past(j: int, over: np.ndarray) -> bool:
    """Joint j's residual past its threshold and the furthest past of all (`over`:
    |seen r_j| / threshold_j)."""
    return bool(over[j] > 1.0 and int(np.argmax(over)) == j)


# [rad/s] RecentStops' motion before a stop: half STOP_FROM, since a learned policy may move a
# joint at 5 mrad/s when it locks (two-sac's locked joint 4, seed 31, found 5 steps late at
# STOP_FROM); weight-if-stopped still asks the weight alone to pass its thresholds and a lock at
# that joint to explain it (docs/diagnosis.md §2).
RECENT_STOP_FROM = 0.5 * STOP_FROM

# [control steps] A joint that stopped this many asked steps ago or fewer, still since and
# asked to move now, has "just stopped" (RecentStops): the goal's 2 steps from a lock's first.
STOP_RECENT = 2


# A lock at the joint that just stopped explains the residual where a torque at that joint
# alone leaves at most this share of |r|² unexplained (lock_explains): under the weight
# model a lock at joint 2 spreads onto joints 4 and 6, e_2 and e_4 judged off J_z are nearly
# parallel, and which of them fits best, or passes its threshold first, is noise.
STOP_FIT_SHARE = 0.2


def single_joint_shares(seen: np.ndarray, seen_axes: np.ndarray) -> np.ndarray:
    """Per arm joint j, the share of |seen|² that a torque at j alone leaves unexplained:
    `seen` is r as its regime judges it (less what its contact model takes out), row j of
    `seen_axes` the same of e_j, so the fit is e_j beside that contact. 1 where e_j has no
    part left to fit with, or there is nothing to fit."""
    energy = float(seen @ seen)
    shares = np.ones(len(seen_axes))
    if energy < 1e-12:
        return shares
    for j, axis in enumerate(seen_axes):
        norm = float(axis @ axis)
        if norm > 1e-12:
            shares[j] = 1.0 - float(axis @ seen) ** 2 / (norm * energy)
    return shares


def lock_explains(j: int, over: np.ndarray, shares: np.ndarray) -> bool:
    """Whether a lock at joint j explains a residual: it is past its threshold and the furthest
    past of all (`over`: |seen r_j| / threshold_j), or a torque at j alone leaves at most
    STOP_FIT_SHARE of it unexplained (`shares`: single_joint_shares). A weak motor elsewhere
    while j comes to rest by chance does neither."""
    return _furthest_past(j, over) or bool(shares[j] <= STOP_FIT_SHARE)


class RecentStops:
    """Per arm joint, the control steps asked to move since it stopped: still (under
    STILL_VELOCITY) while its reference asks it to move (over STALL_REFERENCE), having moved at
    RECENT_STOP_FROM or more one or two steps before (stopped dead) or rested on a resting
    reference the step before (a start refused). Counted while it stays still, a step that
    does not ask holding the count; -1 for a joint that has not stopped."""

    def __init__(self, n: int):
        self.since = np.full(n, -1)
        self.older = np.zeros(n)  # |q̇| two control steps ago [rad/s]
        self.asked = np.zeros(n, dtype=bool)  # this step's reference asks it to move

    def reset(self) -> None:
        self.since[:] = -1
        self.older[:] = 0.0
        self.asked[:] = False

    def push(self, previous_speed: np.ndarray, speed: np.ndarray,
             reference: np.ndarray) -> None:
        """Count this control step (|q̇| a step before and now [rad/s], the reference
        [rad/s]). Two steps of motion are looked back at: a lock brings a joint from 0.13
        rad/s to 1.2 mrad/s in its first step, still only at the next."""
        still = speed < STILL_VELOCITY
        asked = np.abs(reference) > STALL_REFERENCE
        moved = np.maximum(previous_speed, self.older) >= RECENT_STOP_FROM
        self.older = previous_speed.copy()  # reset() writes into it
        # Stopped dead, or asked to start from rest and not starting: a lock while the joint
        # rested (two-sac's locked joint 2, seed 27) shows when the reference asks again.
        stopped = still & asked & (moved | ~self.asked) & (self.since < 0)
        # A step whose reference lets the joint rest holds the count, as in a stall: a policy
        # that reverses a locked joint asks ~0 on the way through (the centralized policy's
        # locked joint 2, whose lock torque passes 1 N·m only after the reversal).
        self.since = np.where(stopped, 0, np.where(still & (self.since >= 0),
                                                   self.since + asked, -1))
        self.asked = asked

    def recent(self) -> int | None:
        """The one joint that stopped at most STOP_RECENT asked steps ago and is asked to
        move now, if exactly one did (a joint resting on a resting reference is no lock's)."""
        hits = (self.since >= 0) & (self.since <= STOP_RECENT) & self.asked
        return int(np.flatnonzero(hits)[0]) if hits.sum() == 1 else None


class StallWatch:
    """Per arm joint, the control steps it has been asked to move since it last moved."""

    def __init__(self, env: ManipulatorEnv):
        self.env = env
        self.run = np.zeros(env.n_arm, dtype=int)
        self.lower, self.upper = env.robot.arm_lower, env.robot.arm_upper  # [rad]

    def reset(self) -> None:
        self.run[:] = 0

    def push(self) -> np.ndarray:
        """Count this control step; the runs so far."""
        env = self.env
        velocity, q, ref = env.data.qvel[env.index.arm_qvel], env.data.qpos[env.index.arm_qpos], \
            env.last_ref
        # A joint held at its range limit by the reference pushing on is the robot's own stop.
        at_limit = ((q < self.lower + AT_LIMIT) & (ref < 0)) | ((q > self.upper - AT_LIMIT) & (ref > 0))
        still = np.abs(velocity) < STILL_VELOCITY
        asked = (np.abs(ref) > STALL_REFERENCE) & ~at_limit
        # Steps asked to move, since the joint last moved: a gentle policy's reference dips
        # under MOVE_REFERENCE now and then, which holds the count rather than clearing it.
        self.run = np.where(still & ~at_limit, self.run + asked, 0)
        return self.run

    def stalled(self, longest_nominal: np.ndarray) -> int | None:
        """The joint whose stall has outlasted the nominal ones (STALL_FACTOR × the longest +
        STALL_MARGIN steps), if any: the longest-running such joint."""
        over = self.run > STALL_FACTOR * longest_nominal + STALL_MARGIN
        if not over.any():
            return None
        return int(np.argmax(np.where(over, self.run, -1)))


def at_limit(env: ManipulatorEnv, j: int) -> bool:
    """Whether arm joint j's measured angle is within AT_LIMIT of a range limit, or past it (a
    fast joint sinks into its soft stop): its residual then holds the stop's torque whatever
    its sign, since r lags the stop's impulse by 1/K_O (a free elbow landing on its stop at
    −2.5 rad/s: r −10 N·m where the lost torque was −87), so a motor's k is not fitted there."""
    q = float(env.data.qpos[env.index.arm_qpos[j]])
    return bool(q < env.robot.arm_lower[j] + AT_LIMIT or q > env.robot.arm_upper[j] - AT_LIMIT)


def on_stop(r: np.ndarray, q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """Per arm joint, whether its residual r_j [N·m] is its range stop pushing back: within
    AT_LIMIT of the lower limit with r_j > 0, of the upper with r_j < 0. The stop's torque acts
    on that joint alone and is no fault of the robot's; the robot knows its limits and its
    encoders, so the diagnoser takes it out (a learned policy's elbow driven onto its stop puts
    40-60 N·m on joint 4 in one control step, which isolation gave to joint 4 over the locked
    wrist that drove it there; docs/diagnosis.md §2)."""
    return ((q < lower + AT_LIMIT) & (r > 0)) | ((q > upper - AT_LIMIT) & (r < 0))


def off_stops(env: ManipulatorEnv, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """r [N·m] with the joints resting on their range stops (`on_stop`, at the env's measured
    angles and its robot's limits) set to 0, and which those joints are."""
    stopped = on_stop(r, env.data.qpos[env.index.arm_qpos], env.robot.arm_lower,
                      env.robot.arm_upper)
    return np.where(stopped, 0.0, r), stopped
