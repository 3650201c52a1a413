"""Stalls (modbot/faults/stall.py, docs/diagnosis.md §2): a joint standing still against its
velocity reference for longer than any nominal episode showed is a locked joint, found from the
encoders and the controller's own reference where the momentum observer's residual is too small.
Expected values come from the injected fault and from states set by hand, never from the
diagnoser."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modbot.envs import make_env
from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.diagnosis import Diagnoser
from modbot.faults.diagnosis_bench import calibrate
from modbot.faults.scenario import FaultInjector
from modbot.faults.stall import AT_LIMIT, StallWatch, on_stop
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.spec.faults import FaultScenario
from modbot.train.policy import policy_from_run


def test_a_joint_pushed_on_at_its_range_limit_is_no_stall():
    env = make_env("learn").unwrapped
    env.reset(seed=0)
    watch = StallWatch(env)
    q, v = env.index.arm_qpos[0], env.index.arm_qvel[0]
    env.data.qvel[v] = 0.0
    env.last_ref[:] = 0.0
    env.last_ref[0] = 0.5  # [rad/s] asked of joint 1
    env.data.qpos[q] = env.robot.arm_upper[0] - 0.001  # at its upper stop, pushed outward
    assert watch.push()[0] == 0
    env.data.qpos[q] = 0.5 * (env.robot.arm_lower[0] + env.robot.arm_upper[0])
    assert watch.push()[0] == 1 and watch.push()[0] == 2  # mid-range: standing still
    for steps in range(3, 6):
        assert watch.push()[0] == steps
    assert watch.stalled(np.full(env.n_arm, 1)) == 0  # 5 steps: more than 2 × 1 + 2
    assert watch.stalled(np.full(env.n_arm, 2)) is None  # not more than 2 × 2 + 2
    env.last_ref[0] = -0.5  # pushed the other way at the lower stop: no stall either
    env.data.qpos[q] = env.robot.arm_lower[0] + 0.001
    assert watch.push()[0] == 0


@pytest.fixture(scope="module")
def two_sac():
    policy = policy_from_run(PACKAGE_EXAMPLES / "grasp-two-sac")
    return policy, calibrate(policy, episodes=20, progress=False, stalls=True)


def _outcomes(policy, calibration, fault, seeds):
    env = policy.env.unwrapped
    target = env if fault is None else FaultInjector(
        env, FaultScenario.model_validate({"name": "t", "faults": [fault]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    found = []
    for seed in seeds:
        diagnoser.reset()
        run_episode(target, policy, seed, on_step=lambda *_: diagnoser.update())
        found.append(diagnoser.outcome())
    if target is not env:
        target.close()
    return found


def test_a_locked_elbow_the_residual_misses_is_found_by_its_stall(two_sac):
    """The shipped two-agent policy moves its elbow gently at step 50: a lock there holds little
    torque, and from the residual alone it was detected in 21 % of 50 episodes (bench at
    0c5ea68). Standing still against its reference, it is found at once, at joint 4, as locked;
    the calibration without the stall record (an older file) does not see it."""
    policy, calibration = two_sac
    assert calibration.stall_steps is not None and len(calibration.stall_steps) == 7
    fault = {"type": "locked_joint", "params": {"joint": "panda_joint4"}, "onset_step": 50}
    found = _outcomes(policy, calibration, fault, range(5))
    right = [d for d in found if d is not None and d.joint == "panda_joint4"
             and d.fault_class == "locked" and 50 <= d.step <= 60]
    assert len(right) >= 4, [None if d is None else (d.joint, d.fault_class, d.step)
                             for d in found]
    without = _outcomes(policy, calibration.model_copy(update={"stall_steps": None}), fault,
                        range(5))
    assert sum(d is not None and d.step <= 60 for d in without) < len(right)


def test_nominal_episodes_raise_no_stall(two_sac):
    """(A stall is a locked joint; the residual's own false alarms, 0-2 % of nominal episodes
    with this 20-episode calibration, are the benchmark's figure, not this test's.)"""
    policy, calibration = two_sac
    found = _outcomes(policy, calibration, None, range(100, 130))
    assert not any(d is not None and d.fault_class == "locked" for d in found), \
        [None if d is None else (d.fault_class, d.joint, d.step) for d in found]


def test_a_residual_is_a_range_stops_only_at_the_stop_and_pushing_inward():
    lower, upper = np.array([-1.0, -1.0]), np.array([1.0, 1.0])  # [rad]
    at_lower, mid = np.array([-1.0 + 0.5 * AT_LIMIT, 0.0]), np.array([0.0, 0.0])
    assert on_stop(np.array([5.0, 5.0]), at_lower, lower, upper).tolist() == [True, False]
    assert not on_stop(np.array([-5.0, 5.0]), at_lower, lower, upper).any()  # pulled off it
    assert not on_stop(np.array([5.0, -5.0]), mid, lower, upper).any()
    at_upper = np.array([0.0, 1.0 - 0.5 * AT_LIMIT])
    assert on_stop(np.array([-5.0, -5.0]), at_upper, lower, upper).tolist() == [False, True]


def test_a_joint_driven_onto_its_range_stop_raises_no_alarm():
    """The stop holds the elbow with tens of N·m that the model of its free motion does not
    contain (a learned policy's elbow driven onto it was isolated as the fault, over the locked
    wrist that drove it there); the robot knows its limits and encoders, so no alarm."""
    policy = scripted_policy("learn")
    calibration = calibrate(policy, episodes=3, progress=False)
    env = policy.env.unwrapped
    env.reset(seed=0)
    j = 3  # the elbow, 0.03 rad above its lower stop, asked for full speed down
    env.data.qpos[env.index.arm_qpos[j]] = env.robot.arm_lower[j] + 0.03
    mujoco.mj_forward(env.model, env.data)
    diagnoser = Diagnoser(env, calibration, policy.groups)
    action = np.zeros(env.action_space.shape)
    action[j], action[env.n_arm:] = -1.0, -1.0  # the gripper open
    held = []
    for _ in range(8):
        env.step(action)
        assert diagnoser.update() is None
        held.append(env.control_step.residual[j])
    assert max(held) > 10 * max(calibration.thresholds_free[j], calibration.thresholds_far[j])
