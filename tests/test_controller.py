"""The torque controller on the real plant: pose hold, step response, effort limits, both laws."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from modbot.control.torque import PAPER_KV
from modbot.envs import make_env
from modbot.spec.env import load_env_spec


def _set_arm(env, q):
    env.data.qpos[env.index.arm_qpos] = q
    env.data.qvel[:] = 0.0
    mujoco.mj_forward(env.model, env.data)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_holds_a_random_pose_for_one_second(seed):
    env = make_env("paper")
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    q = np.clip(env.robot.q0 + rng.uniform(-0.4, 0.4, 7), env.robot.arm_lower + 0.05,
                env.robot.arm_upper - 0.05)
    _set_arm(env, q)
    steps = round(1.0 / env.control_dt)
    for _ in range(steps):
        env.step(np.zeros(8))
    drift = np.abs(env.data.qpos[env.index.arm_qpos] - q).max()
    assert drift < 1e-3, f"drift {drift:.2e} rad"


def test_without_compensation_the_arm_falls():
    """The hold test can fail: with gravity compensation removed, the same pose is not held."""
    env = make_env("paper")
    env.reset(seed=0)
    q = env.robot.q0.copy()
    for _ in range(50):
        tau = np.zeros(7)  # no controller at all
        env.data.ctrl[env.index.arm_actuator] = tau
        mujoco.mj_step(env.model, env.data)
    assert np.abs(env.data.qpos[env.index.arm_qpos] - q).max() > 1e-3


@pytest.mark.parametrize("joint", range(7))
def test_velocity_step_reaches_90_percent_within_the_time_constant(joint):
    """Computed torque makes each joint first order with time constant 1/kv: 90 % at 2.303/kv
    (plus one control step for the reference ramp), with no coupling into the other joints."""
    env = make_env("paper")
    env.reset(seed=0)
    kv = env.controller.kv[joint]
    action = np.zeros(8)
    action[joint] = 0.5
    t90 = None
    for k in range(1, 60):
        env.step(action)
        qd = env.data.qvel[env.index.arm_qvel]
        if t90 is None and qd[joint] >= 0.9 * 0.5 * env.velocity_scale:
            t90 = k * env.control_dt
    assert t90 is not None and t90 <= 2.303 / kv + env.control_dt
    others = np.delete(env.data.qvel[env.index.arm_qvel], joint)
    assert np.abs(others).max() < 0.01
    assert env.data.qvel[env.index.arm_qvel][joint] == pytest.approx(0.5, abs=0.01)


def test_applied_torque_respects_the_effort_limits():
    spec = load_env_spec("paper", {"controller": {"kv": 2000.0}})
    env = make_env(spec)
    env.reset(seed=0)
    action = np.array([1, -1, 1, 1, 1, -1, 1, 0.0])
    exceeded = False
    for _ in range(20):
        env.step(action)
        commanded = env.controller.torque(env.data.qpos, env.data.qvel, action[:7])
        exceeded |= bool(np.any(np.abs(commanded) > env.robot.arm_effort))
        assert np.all(np.abs(env.applied_torque) <= env.robot.arm_effort + 1e-9)
    assert exceeded  # the law asked for more than the motors can give, and was clamped


def _moving_state(env, seed):
    """Random arm velocities and reference; the robot's q and q̇ in modbot's joint order."""
    env.reset(seed=0)
    rng = np.random.default_rng(seed)
    env.data.qvel[env.index.arm_qvel] = rng.uniform(-1, 1, 7)
    ref = rng.uniform(-1, 1, 7)
    q = env.data.qpos[np.r_[env.index.arm_qpos, env.index.gripper_qpos]]
    v = env.data.qvel[np.r_[env.index.arm_qvel, env.index.gripper_qvel]]
    return ref, q, v


def test_computed_torque_equals_the_papers_equation(paper_env):
    """τ = B(q)·kv(q̇_ref − q̇) + τ_f + C q̇ + g, with B, C, g from Pinocchio's crba and nle."""
    env = paper_env
    ref, q, v = _moving_state(env, 3)
    pr = env.assembly.pin_robot
    B = pr.mass_matrix(q)[:7, :7]
    h = pr.bias(q, v)[:7]
    qd = v[:7]
    expected = B @ (env.controller.kv * (ref - qd)) + env.robot.arm_damping * qd + h
    np.testing.assert_allclose(env.controller.torque(env.data.qpos, env.data.qvel, ref),
                               expected, atol=1e-9)


def test_paper_code_law():
    env = make_env("paper_code")
    np.testing.assert_allclose(env.controller.kv, PAPER_KV)
    ref, q, v = _moving_state(env, 4)
    pr = env.assembly.pin_robot
    expected = np.array(PAPER_KV) * (ref - v[:7]) + pr.bias(q, v)[:7]
    np.testing.assert_allclose(env.controller.torque(env.data.qpos, env.data.qvel, ref),
                               expected, atol=1e-9)


@pytest.mark.parametrize("backend", ["python", "auto"])
@pytest.mark.parametrize("preset", ["default", "paper_code"])
def test_hot_path_equals_the_reference_implementation(preset, backend):
    env = make_env(load_env_spec(preset, {"controller": {"backend": backend}}))
    ref, _, _ = _moving_state(env, 5)
    slow = env.controller.torque(env.data.qpos, env.data.qvel, ref).copy()
    env.controller.kv_refs[0] = env.controller.kv * ref
    fast = env.controller.substep_torque(0)
    np.testing.assert_allclose(fast, slow, atol=1e-12)


def test_friction_model_can_be_wrong_on_purpose():
    spec = load_env_spec("paper", {"controller": {"friction": {"viscous": 0.0}}})
    env = make_env(spec)
    env.reset(seed=0)
    env.data.qvel[env.index.arm_qvel] = 0.5
    right = make_env("paper")
    right.reset(seed=0)
    right.data.qvel[right.index.arm_qvel] = 0.5
    ref = np.full(7, 0.5)
    diff = right.controller.torque(right.data.qpos, right.data.qvel, ref) - \
        env.controller.torque(env.data.qpos, env.data.qvel, ref)
    np.testing.assert_allclose(diff, 0.1 * 0.5)  # the simulated damping 0.1 N·m·s/rad × 0.5 rad/s
