"""Fault injection on the real env: every registered fault leaves the trajectory bit-identical
while inactive and has its documented effect while active; bad scenarios give clear errors."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from modbot.envs import make_env
from modbot.errors import UserError
from modbot.expert.scripted import ScriptedExpert
from modbot.faults.library import FAULTS
from modbot.faults.scenario import FaultInjector, FaultScenario, check_scenario, load_scenario
from modbot.spec.base import SCENARIOS_DIR
from modbot.spec.env import load_env_spec

PARAMS = {  # the parameters each fault needs in these tests
    "locked_joint": {"joint": "panda_joint4"}, "free_joint": {"joint": "panda_joint2"},
    "weak_motor": {"joint": "panda_joint4", "scale": 0.25},
    "torque_limit": {"joint": "panda_joint2", "limit": 5.0},
    "intermittent_motor": {"joint": "panda_joint2", "duty": 0.5, "period_steps": 4},
    "encoder_noise": {"joint": "panda_joint1"}, "encoder_bias": {"joint": "panda_joint1"},
    "encoder_stuck": {"joint": "panda_joint1"}, "encoder_dropout": {"joint": "panda_joint1"},
    "action_delay": {"steps": 3}, "observation_delay": {"steps": 2},
    "agent_dropout": {"dofs": ["panda_joint5", "panda_joint6", "panda_joint7", "gripper"]},
    "gripper_failure": {"mode": "stuck_open"},
    "swapped_module": {"joint": "panda_joint4", "mass_scale": 1.5, "length_scale": 1.1},
    "payload": {"mass": 1.0},
    "module_swap": {"at": "panda_joint4", "module": "link-20cm"},
}
# A fault that needs another robot than the preset's: a module swap needs an assembly.
ROBOTS = {"module_swap": "panda_ext"}


def test_every_fault_has_test_parameters():
    assert set(PARAMS) == set(FAULTS)


def _env(preset: str, backend: str = "auto", robot: str | None = None):
    overrides = {"controller": {"backend": backend}, **({"robot": robot} if robot else {})}
    return make_env(load_env_spec(preset, overrides))


def injected(fault: str, onset: int = 0, params: dict | None = None, preset: str = "paper",
             backend: str = "auto"):
    env = _env(preset, backend, ROBOTS.get(fault))
    scenario = FaultScenario.model_validate({"name": "t", "faults": [
        {"type": fault, "params": params or PARAMS[fault], "onset_step": onset}]})
    check_scenario(scenario, env, "test")
    return FaultInjector(env, scenario, seed=0), env


def rollout(env, steps: int, seed: int = 0):
    """Expert actions (contacts, grasp) from the true state, and the observations returned."""
    base = env.unwrapped
    expert = ScriptedExpert(base)
    obs, _ = env.reset(seed=seed)
    true_obs = base.observation_buffer.copy()  # the unfaulted observation
    states, observations, actions = [], [obs], []
    for _ in range(steps):
        a = expert.act(true_obs)
        obs, *_ = env.step(a)
        true_obs = base.observation_buffer.copy()
        states.append(np.r_[base.data.qpos, base.data.qvel, base.data.ctrl])
        observations.append(obs)
        actions.append(a)
    return np.array(states), np.array(observations), np.array(actions)


BACKENDS = ["python"] + (["native"] if shutil.which("c++") or shutil.which("g++") else [])


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_inactive_fault_is_bit_identical(fault, backend):
    # on both backends: a faulted episode runs the same control step as a nominal one
    env, base = injected(fault, onset=400, backend=backend)
    assert base.controller.compiled == (backend == "native")
    with_fault = rollout(env, 120)
    plain = rollout(_env("paper", backend, ROBOTS.get(fault)), 120)
    for a, b in zip(with_fault, plain):
        np.testing.assert_array_equal(a, b)


def _steps(env, n, action=None):
    info = None
    for _ in range(n):
        a = np.zeros(8) if action is None else action
        obs, _, _, _, info = env.step(a)
    return obs, info


def test_locked_joint_holds_its_angle():
    env, base = injected("locked_joint", onset=10)
    env.reset(seed=0)
    _steps(env, 10)
    j = base.index.arm_qpos[3]
    angle = base.data.qpos[j]
    action = np.zeros(8)
    action[3] = 1.0  # the policy tries to move it at full speed
    for _ in range(100):
        env.step(action)
        assert abs(base.data.qpos[j] - angle) < 2e-3
        assert abs(base.data.qvel[base.index.arm_qvel[3]]) < 0.05
    env.reset(seed=1)  # reset releases the lock (onset 10 again later)
    assert not base.data.eq_active.any()


@pytest.mark.parametrize("fault, check", [
    ("weak_motor", lambda applied, commanded: applied[3] == pytest.approx(0.25 * commanded[3])),
    ("free_joint", lambda applied, commanded: applied[1] == 0.0 and commanded[1] != 0.0),
    ("torque_limit", lambda applied, commanded: abs(applied[1]) <= 5.0 < abs(commanded[1])),
])
def test_motor_faults_change_exactly_their_joints_torque(fault, check):
    env, base = injected(fault)
    env.reset(seed=0)
    _steps(env, 5)
    applied, commanded = base.applied_torque, base.last_commanded_torque
    assert check(applied, commanded)
    others = [i for i in range(7) if i != {"weak_motor": 3}.get(fault, 1)]
    np.testing.assert_allclose(applied[others], np.clip(commanded[others], -base.robot.arm_effort[others],
                                                        base.robot.arm_effort[others]))


def test_intermittent_motor_follows_its_duty_cycle():
    env, base = injected("intermittent_motor")
    env.reset(seed=0)
    zeros = []
    for step in range(8):
        env.step(np.zeros(8))
        zeros.append(base.applied_torque[1] == 0.0)
    assert zeros == [False, False, True, True] * 2  # on 2 of every 4 steps


def test_action_delay_shifts_commands_by_exactly_n_steps():
    env, base = injected("action_delay")
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    sent, applied = [], []
    for _ in range(10):
        a = rng.uniform(-1, 1, 8)
        env.step(a)
        sent.append(a[:7])
        applied.append(base.last_ref / base.velocity_scale)  # the ramp ends on the command
    np.testing.assert_allclose(applied[:3], 0.0)
    np.testing.assert_allclose(applied[3:], sent[:-3])


def test_observation_delay():
    env, base = injected("observation_delay")
    env.reset(seed=0)
    seen, true = [], []
    for _ in range(6):
        obs, *_ = env.step(np.full(8, 0.3))
        seen.append(obs)
        true.append(base._obs.copy())
    np.testing.assert_array_equal(seen[2:], true[:-2])


def _angle(obs, j=0):
    return np.arctan2(obs[j], obs[7 + j])


def test_encoder_faults_change_only_what_the_policy_sees():
    env, base = injected("encoder_stuck")
    obs, _ = env.reset(seed=0)
    stuck = (_angle(obs), obs[14])
    a = np.zeros(8)
    a[0] = 0.5
    for _ in range(20):
        obs, *_ = env.step(a)
        assert (_angle(obs), obs[14]) == pytest.approx(stuck)
    assert abs(base.data.qpos[0] - stuck[0]) > 0.02  # the joint really moved

    env, base = injected("encoder_bias")
    obs, _ = env.reset(seed=0)
    assert _angle(obs) == pytest.approx(base.data.qpos[0] + 0.05)

    env, base = injected("encoder_dropout", params={"joint": "panda_joint1", "probability": 1.0})
    obs, _ = env.reset(seed=0)
    obs, *_ = env.step(a)
    assert obs[0] == 0.0 and obs[7] == 1.0 and obs[14] == 0.0 and base.data.qvel[0] != 0.0

    env, base = injected("encoder_noise")
    obs, _ = env.reset(seed=0)
    assert _angle(obs) != base.data.qpos[0]
    np.testing.assert_array_equal(obs[1:7], base._obs[1:7])  # other joints untouched


@pytest.mark.parametrize("mode, target", [("zeros", 0.0), ("repeat", 0.7)])
def test_agent_dropout(mode, target):
    params = {**PARAMS["agent_dropout"], "mode": mode}
    env, base = injected("agent_dropout", onset=1, params=params)
    env.reset(seed=0)
    env.step(np.full(8, 0.7))  # before onset: the agent's last command
    env.step(np.full(8, -0.2))
    np.testing.assert_allclose(base.last_ref[4:] / base.velocity_scale, target)
    np.testing.assert_allclose(base.last_ref[:4] / base.velocity_scale, -0.2)


def test_gripper_failures():
    env, base = injected("gripper_failure")
    env.reset(seed=0)
    a = np.zeros(8)
    a[7] = 1.0  # close
    env.step(a)
    np.testing.assert_allclose(base.data.ctrl[base.index.gripper_actuator], base.gripper_open)
    env, base = injected("gripper_failure", params={"mode": "weak", "scale": 0.25})
    nominal = base.model.actuator_forcerange[base.index.gripper_actuator].copy()
    env.reset(seed=0)
    np.testing.assert_allclose(base.model.actuator_forcerange[base.index.gripper_actuator],
                               0.25 * nominal)


@pytest.mark.parametrize("knows", [False, True])
def test_swapped_module_changes_mujoco_and_pinocchio_only_if_known(knows):
    params = {**PARAMS["swapped_module"], "controller_knows": knows}
    env, base = injected("swapped_module", params=params)
    body = base.model.body("panda_link4").id
    child = base.model.body("panda_link5").id
    mass, pos = base.model.body_mass[body], base.model.body_pos[child].copy()
    shared = base.assembly.pin_robot.model  # the robot's own, which the scripted expert reads
    jid = shared.getJointId("panda_joint4")
    pin_mass = shared.inertias[jid].mass
    next_joint = shared.jointPlacements[jid + 1].translation.copy()
    env.reset(seed=0)
    assert base.model.body_mass[body] == pytest.approx(1.5 * mass)
    np.testing.assert_allclose(base.model.body_pos[child], 1.1 * pos)
    controller_model = base.controller.pin_model
    assert (controller_model is not shared) == knows  # a copy the fault owns
    assert controller_model.inertias[jid].mass == pytest.approx(1.5 * pin_mass if knows else pin_mass)
    np.testing.assert_allclose(controller_model.jointPlacements[jid + 1].translation,
                               1.1 * next_joint if knows else next_joint)
    assert shared.inertias[jid].mass == pin_mass  # untouched while the fault is active
    env.close()  # restores the MuJoCo model and gives the controller the robot's model back
    assert base.model.body_mass[body] == pytest.approx(mass)
    assert base.controller.pin_model is shared


def test_payload_adds_mass_at_the_hand_and_reset_removes_it():
    env, base = injected("payload", onset=5)
    env.reset(seed=0)
    body = base.model.body("payload").id
    assert base.model.body_mass[body] == 0.0
    _steps(env, 5)
    assert base.model.body_mass[body] == pytest.approx(1.0)
    env.reset(seed=0)
    assert base.model.body_mass[body] == 0.0


def test_info_reports_fault_onsets():
    env, _ = injected("free_joint", onset=3)
    env.reset(seed=0)
    events = []
    for _ in range(5):
        _, _, _, _, info = env.step(np.zeros(8))
        events += info["fault_events"]
    assert events == [{"fault": "free_joint", "event": "onset", "step": 3}]


@pytest.mark.parametrize("path", sorted(SCENARIOS_DIR.glob("faults/*.yaml")), ids=lambda p: p.stem)
def test_shipped_scenarios_load_and_run(path):
    import yaml

    types = {f["type"] for f in yaml.safe_load(path.read_text())["faults"]}
    robots = {ROBOTS[t] for t in types if t in ROBOTS}
    base = make_env(load_env_spec("default", {"robot": robots.pop()} if robots else None))
    env = FaultInjector(base, load_scenario(str(path), base), seed=0)
    env.reset(seed=0)
    for _ in range(20):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert np.isfinite(reward) and not info["diverged"]


def test_shipped_scenarios_cover_every_fault_type():
    import yaml

    types = {f["type"] for p in SCENARIOS_DIR.glob("faults/*.yaml")
             for f in yaml.safe_load(p.read_text())["faults"]}
    assert types == set(FAULTS)


@pytest.mark.parametrize("text, fragments", [
    ("name: x\nfaults:\n  - type: lockd_joint\n    params: {joint: panda_joint1}\n",
     ["faults[0].type", "'lockd_joint'", "Did you mean 'locked_joint'"]),
    ("name: x\nfaults:\n  - type: locked_joint\n    params: {joint: panda_joint9}\n",
     ["faults[0].params.joint", "'panda_joint9'", "panda_joint1"]),
    ("name: x\nfaults:\n  - type: free_joint\n    params: {joint: panda_joint1}\n    onset_step: 600\n",
     ["faults[0].onset_step", "600", "600 steps"]),
    ("name: x\nfaults:\n  - type: weak_motor\n    params: {joint: panda_joint1, scale: -0.5}\n",
     ["faults[0].params", "scale", "greater than or equal to 0"]),
    ("name: x\nfaults:\n  - type: weak_motor\n    params: {joint: panda_joint1, scal: 0.5}\n",
     ["unknown key 'scal'", "Did you mean 'scale'"]),
    ("name: x\nfaults:\n  - type: weak_motor\n    params: {joint: panda_joint1}\n    onset: 3\n",
     ["unknown key 'faults.0.onset'", "onset_step"]),
])
def test_bad_scenario_files(tmp_path, text, fragments):
    path = tmp_path / "scenario.yaml"
    path.write_text(text)
    with pytest.raises(UserError) as info:
        load_scenario(str(path), make_env("paper"))
    message = str(info.value)
    assert str(path) in message
    for fragment in fragments:
        assert fragment in message, message


def test_cli_faults_list_and_evaluate_under_faults():
    import json
    import subprocess
    import sys

    cmd = [sys.executable, "-m", "modbot.cli.main"]
    listed = json.loads(subprocess.run(cmd + ["faults", "list", "--json"], capture_output=True,
                                       text=True, check=True).stdout)
    assert {f["name"] for f in listed["faults"]} == set(FAULTS)
    weak = next(f for f in listed["faults"] if f["name"] == "weak_motor")
    assert {"name": "scale", "default": 0.5} .items() <= next(
        p for p in weak["parameters"] if p["name"] == "scale").items()
    out = subprocess.run(cmd + ["evaluate", "--policy", "scripted", "--faults", "locked-wrist",
                                "--episodes", "3", "--json"], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    r = json.loads(out.stdout)
    for key in ("success_rate", "success_ci95", "mean_return", "episodes", "nominal", "faulted"):
        assert key in r
    nominal, faulted = r["nominal"], r["faulted"]
    assert [e["seed"] for e in nominal["episodes"]] == [e["seed"] for e in faulted["episodes"]]
    assert nominal["success_rate"] == 1.0
    for key in ("lift_height", "time_to_grasp", "recovery_time", "max_tracking_error"):
        assert key in faulted
    assert all(150 <= e["fault_onset"] <= 250 for e in faulted["episodes"])  # randomized onset
    bad = subprocess.run(cmd + ["evaluate", "--policy", "scripted", "--faults", "lockd-wrist"],
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "Traceback" not in bad.stderr and "locked-wrist" in bad.stderr


def test_faults_declare_the_dofs_they_affect():
    names = {s.name for s in make_env("paper").action_slices}
    expected = {"action_delay": None, "observation_delay": None, "payload": None,
                "agent_dropout": set(PARAMS["agent_dropout"]["dofs"]),
                "gripper_failure": {"gripper"},
                "module_swap": None}  # without the robot's DoF order: the whole robot
    for fault, params in PARAMS.items():
        declared = FAULTS[fault].affected_dofs(params)
        assert declared == expected.get(fault, {params.get("joint")}), fault
        assert declared is None or declared <= names
    # a randomized joint: every joint it may pick
    assert FAULTS["weak_motor"].affected_dofs({"joint": ["panda_joint1", "panda_joint5"]}) == {
        "panda_joint1", "panda_joint5"}


def _model_arrays(env):
    m = env.model
    out = {}
    for name in dir(m):
        if name.startswith("_"):
            continue
        value = getattr(m, name)
        if isinstance(value, np.ndarray):
            out[name] = value.copy()
    for key, pin_model in (("pin", env.assembly.pin_robot.model),
                           ("controller_pin", env.controller.pin_model)):
        out[f"{key}_inertias"] = np.array([i.toDynamicParameters() for i in pin_model.inertias])
        out[f"{key}_placements"] = np.array([p.homogeneous for p in pin_model.jointPlacements])
    out["viscous"] = env.controller.viscous.copy()
    out["motor_scale"], out["motor_limit"] = env.motors.scale.copy(), env.motors.limit.copy()
    return out


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_a_fault_leaves_the_robot_exactly_as_it_found_it(fault):
    """Structural faults (locks, swapped modules, payloads, weak grippers, motor maps) change
    the model while active and restore every MuJoCo, Pinocchio and controller array bit for bit
    at the reset after: the next episode runs on the robot it started with."""
    params = dict(PARAMS[fault])
    if fault == "swapped_module":
        params.update(controller_knows=True, gear_scale=0.5, damping_scale=2.0)
    if fault == "gripper_failure":
        params.update(mode="weak")
    env, base = injected(fault, params=params)
    before = _model_arrays(base)
    env.reset(seed=0)
    _steps(env, 5, np.full(8, 0.3))
    during = _model_arrays(base)
    changed = [k for k in before if not np.array_equal(before[k], during[k], equal_nan=True)]
    env.reset(seed=1)
    env.close()
    after = _model_arrays(base)
    for k in before:
        np.testing.assert_array_equal(after[k], before[k], err_msg=k)
    structural = {"locked_joint", "swapped_module", "payload", "gripper_failure", "weak_motor",
                  "free_joint", "torque_limit", "module_swap"}
    assert (len(changed) > 0) == (fault in structural), (fault, changed)


def test_episode_figures_come_from_the_task_and_the_fault_injector():
    """Issue 24, item 3: the episode loop counts return, success and actions; the task's figures
    come from the env's collectors and the fault figures from the injector, so a plain env's
    record has no fault keys, and a wrapper of another library is looked through."""
    import gymnasium as gym

    from modbot.eval.rollout import run_episode, scripted_policy
    from modbot.faults.scenario import FaultInjector, load_scenario

    policy = scripted_policy("learn")
    plain = run_episode(policy.env, policy, 0)
    assert "fault_onset" not in plain and plain["lift_height"] > 0.05
    assert plain["time_to_grasp"] is not None and plain["max_tracking_error"] > 0
    wrapped = run_episode(gym.wrappers.RecordEpisodeStatistics(policy.env), policy, 0)
    assert wrapped["lift_height"] == plain["lift_height"]
    injector = FaultInjector(policy.env, load_scenario("weak-elbow-mid", policy.env), seed=0)
    try:
        faulted = run_episode(injector, policy, 0)
    finally:
        injector.close()
    assert faulted["fault_onset"] == 50 and "recovery_time" in faulted
    assert faulted["time_to_grasp"] == plain["time_to_grasp"]  # the same until the onset
