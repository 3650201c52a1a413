"""The grasp-and-lift and reach envs: layout, reward terms, phase latch, success rules, API."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from modbot.envs import make_env, register_envs
from modbot.errors import UserError
from modbot.expert.scripted import ScriptedExpert
from modbot.spec.env import load_env_spec

PAPER_LAYOUT = [("joint_sin", 7), ("joint_cos", 7), ("joint_vel", 7), ("finger_pos", 2),
                ("hand_pos", 3), ("hand_quat", 4), ("hand_linvel", 3), ("hand_angvel", 3),
                ("cube_pos", 3), ("cube_quat", 4), ("grip_minus_cube", 3)]


def _slices(env):
    return {s.name: s.as_slice() for s in env.observation_slices}


def test_observation_is_the_papers_46_d_layout(paper_env):
    assert [(s.name, s.size) for s in paper_env.observation_slices] == PAPER_LAYOUT
    assert paper_env.observation_space.shape == (46,)
    assert paper_env.action_space.shape == (8,)


def test_observation_values_match_the_simulation(default_env):
    env = default_env
    obs, _ = env.reset(seed=3)
    env.action_space.seed(3)
    for _ in range(20):
        obs, *_ = env.step(env.action_space.sample())
    for _ in range(30):  # then a steady joint velocity, for the finite difference below
        obs, *_ = env.step(np.r_[np.full(7, 0.3), 0.0])
    s, d, idx = _slices(env), env.data, env.index
    q = d.qpos[idx.arm_qpos]
    np.testing.assert_allclose(obs[s["joint_sin"]], np.sin(q))
    np.testing.assert_allclose(obs[s["joint_cos"]], np.cos(q))
    np.testing.assert_allclose(obs[s["joint_vel"]], d.qvel[idx.arm_qvel])
    np.testing.assert_allclose(obs[s["finger_pos"]], d.qpos[idx.gripper_qpos])
    np.testing.assert_allclose(obs[s["hand_pos"]], d.body("panda_hand").xpos)
    w, x, y, z = d.body("panda_hand").xquat
    np.testing.assert_allclose(obs[s["hand_quat"]], [x, y, z, w])
    np.testing.assert_allclose(obs[s["cube_pos"]], d.body("cube").xpos)
    grip = d.site("grip_point").xpos
    np.testing.assert_allclose(obs[s["grip_minus_cube"]], grip - obs[s["cube_pos"]])
    # Hand velocity against a finite difference of the hand position over one substep.
    before = d.body("panda_hand").xpos.copy()
    mujoco.mj_step(env.model, d)
    mujoco.mj_forward(env.model, d)
    fd = (d.body("panda_hand").xpos - before) / env.model.opt.timestep
    np.testing.assert_allclose(obs[s["hand_linvel"]], fd, atol=0.005)


def test_start_geometry_matches_the_original_scene(paper_env):
    paper_env.reset(seed=0)
    assert np.linalg.norm(paper_env.grip_point - paper_env.cube_position) == pytest.approx(0.19,
                                                                                       abs=0.005)
    np.testing.assert_allclose(paper_env.data.qpos[paper_env.index.gripper_qpos], 0.02)


@pytest.mark.parametrize("command, target", [(1.0, 0.0), (-1.0, 0.04), (0.0, 0.02)])
def test_gripper_command_is_mirrored(paper_env, command, target):
    paper_env.reset(seed=0)
    action = np.zeros(8)
    action[7] = command
    for _ in range(60):
        paper_env.step(action)
    ctrl = paper_env.data.ctrl[paper_env.index.gripper_actuator]
    np.testing.assert_allclose(ctrl, [target, target])
    fingers = paper_env.data.qpos[paper_env.index.gripper_qpos]
    assert fingers[0] == pytest.approx(fingers[1], abs=1e-6)
    assert fingers[0] == pytest.approx(target, abs=2e-3)


def _expected_terms(env, obs, action, lift_phase):
    """The paper's reward terms recomputed from the observation (not from env internals)."""
    s, w = _slices(env), env.spec_config.reward
    d = float(np.linalg.norm(obs[s["grip_minus_cube"]]))
    r_dist = 1 - math.tanh(10 * d)
    twist = np.concatenate([obs[s["hand_linvel"]], obs[s["hand_angvel"]]])
    r_vel = 1 - math.tanh(10 * np.abs(twist).sum() / 6) if d < 0.08 else 0.0
    a_g = action[7]
    if not lift_phase:
        return {"reach_dist": 0.6 * r_dist, "reach_vel": 0.3 * r_vel,
                "reach_grip": 0.1 * (-a_g if a_g < 0 else 0.0)}
    return {"lift_dist": r_dist, "lift_vel": r_vel,
            "lift_grip": w.lift_grip * (a_g if a_g > 0 else 0.0)}


def test_reward_is_the_weighted_sum_of_its_terms_and_the_latch_holds(paper_env):
    env = paper_env
    expert = ScriptedExpert(env)
    obs, _ = env.reset(seed=0)
    phases, latched_at, saw_grasp_bonus = [], None, False
    for t in range(env.episode_steps):
        action = expert.act(obs)
        obs, reward, terminated, truncated, info = env.step(action)
        terms = info["reward_terms"]
        assert reward == pytest.approx(sum(terms.values()), abs=1e-12)
        lift = info["phase"] == "lift"
        for name, value in _expected_terms(env, obs, action, lift).items():
            assert terms[name] == pytest.approx(value, abs=1e-9), name
        saw_grasp_bonus |= terms["grasp"] == pytest.approx(0.5) and info["grasp"]
        phases.append(info["phase"])
        if latched_at is None and info["distance"] < 0.025:
            latched_at = t
        assert not terminated
    assert latched_at is not None and saw_grasp_bonus
    assert phases[latched_at] == "reach" and phases[latched_at + 1] == "lift"
    assert all(p == "lift" for p in phases[latched_at + 1:])  # one-way latch
    assert truncated and info["success"]
    assert info["reward_terms"]["success"] == pytest.approx(2.0)


def test_a_tipped_cube_is_not_a_lift():
    """paper_code counts a 1 cm rise; a cube tipped onto an edge rises 1.2 cm but is no lift."""
    env = make_env("paper_code")
    env.reset(seed=0)
    half = env.spec_config.scene.cube_half_size
    qc = env.index.cube_qpos
    pos = env.cube_start.copy()
    pos[2] += half * (math.sqrt(2) - 1)  # resting on an edge
    angle = math.pi / 4
    env.data.qpos[qc] = np.r_[pos, math.cos(angle / 2), math.sin(angle / 2), 0, 0]
    mujoco.mj_forward(env.model, env.data)
    _, _, _, _, info = env.step(np.zeros(8))
    assert info["lift"] > env.spec_config.success.lift_height
    assert not info["success"]


@pytest.mark.parametrize("preset, height", [("paper", 0.10), ("default", 0.10),
                                            ("paper_code", 0.01)])
def test_success_threshold_per_preset(preset, height):
    env = make_env(preset)
    assert env.spec_config.success.lift_height == height
    env.reset(seed=0)
    expert = ScriptedExpert(env)
    obs, _ = env.reset(seed=0)
    lifts_at_first_success = None
    for _ in range(env.episode_steps):
        obs, _, _, _, info = env.step(expert.act(obs))
        if info["success"] and lifts_at_first_success is None:
            lifts_at_first_success = info["lift"]
            assert info["grasp"]
    assert lifts_at_first_success is not None
    assert height < lifts_at_first_success < height + 0.01


def test_paper_code_preset_differs_as_documented():
    spec = load_env_spec("paper_code")
    assert spec.controller.law == "paper_code" and spec.reward.lift_grip == 0.5
    assert spec.start_noise.cube_xy == 0.0 and spec.start_noise.joints == 0.0
    assert load_env_spec("default").start_noise.cube_xy > 0


@pytest.mark.parametrize("preset", ["default", "reach"])
def test_gymnasium_check_env(preset):
    env = make_env(preset)
    check_env(env, skip_render_check=True)


def test_registered_with_gymnasium():
    register_envs()
    env = gym.make("modbot/GraspLift-v0", config="paper")
    obs, _ = env.reset(seed=0)
    assert obs.shape == (46,)
    env.close()


def test_same_seed_same_trajectory():
    runs = []
    for _ in range(2):
        env = make_env("default")
        obs, _ = env.reset(seed=11)
        env.action_space.seed(11)
        trajectory = [obs]
        for _ in range(100):
            obs, reward, *_ = env.step(env.action_space.sample())
            trajectory.append(np.r_[obs, reward])
        runs.append(np.concatenate(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])
    other = make_env("default")
    obs_other, _ = other.reset(seed=12)
    assert not np.array_equal(obs_other, runs[0][:46])  # start noise depends on the seed


def test_episode_is_truncated_never_terminated(paper_env):
    paper_env.reset(seed=0)
    for t in range(paper_env.episode_steps):
        _, _, terminated, truncated, _ = paper_env.step(np.zeros(8))
        assert not terminated
        assert truncated == (t == paper_env.episode_steps - 1)


def test_divergence_ends_the_episode_without_crashing(paper_env):
    obs, _ = paper_env.reset(seed=0)
    paper_env.step(np.zeros(8))
    paper_env.data.qvel[0] = 1e12  # MuJoCo flags this state as bad and resets itself
    obs, reward, terminated, truncated, info = paper_env.step(np.zeros(8))
    assert info["diverged"] and truncated and not terminated
    assert reward == 0.0 and np.all(np.isfinite(obs))
    obs, _ = paper_env.reset(seed=0)  # and the env is usable again
    _, _, _, _, info = paper_env.step(np.zeros(8))
    assert not info["diverged"]


def test_nan_action_is_rejected(paper_env):
    paper_env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN"):
        paper_env.step(np.full(8, np.nan))


def test_reach_task_on_an_arm_without_gripper():
    env = make_env("reach_ur5")
    obs, info = env.reset(seed=0)
    assert env.action_space.shape == (6,)
    s = _slices(env)
    np.testing.assert_allclose(obs[s["target_pos"]], info["target"])
    obs, reward, _, _, info = env.step(np.zeros(6))
    d = np.linalg.norm(obs[s["grip_minus_target"]])
    assert info["distance"] == pytest.approx(d)
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    # The reach preset: weight 5, sharpness 3 [1/m] (scenarios/tasks/reach_ur5.yaml).
    assert info["reward_terms"]["reach_dist"] == pytest.approx(5.0 * (1 - math.tanh(3 * d)))


def test_grasp_task_needs_a_gripper(tmp_path):
    path = tmp_path / "grasp_ur5.yaml"
    path.write_text("task: grasp_lift\nrobot: ur5\n")
    with pytest.raises(UserError, match="needs one.*reach"):
        make_env(str(path))


def test_the_lift_height_switch_pays_for_height_while_grasped_and_is_off_by_default():
    """reward.lift_height (modbot's, 0 in every preset): w · clip(lift / success.lift_height,
    0, 1) in the lift phase while grasped, recomputed here from info's lift and grasp."""
    spec = load_env_spec("learn")
    assert spec.reward.lift_height == 0.0
    on = make_env(spec.model_copy(update={"reward": spec.reward.model_copy(
        update={"lift_height": 1.5})}))
    off = make_env(spec)
    goal = spec.success.lift_height
    for env, weight in ((on, 1.5), (off, 0.0)):
        expert = ScriptedExpert(env)
        obs, _ = env.reset(seed=0)
        paid = []
        for _ in range(env.episode_steps):
            grasped_before = env.is_grasped()  # the term reads the grasp of the step's start
            obs, reward, terminated, truncated, info = env.step(expert.act(obs))
            term = info["reward_terms"]["lift_height"]
            assert reward == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
            if info["phase"] == "lift" and grasped_before:
                expected = weight * min(1.0, max(0.0, info["lift"] / goal))
                assert term == pytest.approx(expected, abs=1e-9)
            else:
                assert term == 0.0
            paid.append(term)
            if terminated or truncated:
                break
        assert (max(paid) == pytest.approx(weight)) if weight else max(paid) == 0.0
