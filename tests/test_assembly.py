"""Robots assembled from modules (issue 26): composition, the same dynamics in both builders, the
task on three arms, module swaps and the agents a swap reaches, and bad assemblies."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import subprocess
import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
import yaml

from modbot.cli.main import main
from modbot.envs import make_env
from modbot.errors import UserError
from modbot.robot.chain import build_robot
from modbot.robot.dynamics import build_pinocchio
from modbot.robot.sources import example_robot_data_dir
from modbot.sim.report import robot_report
from modbot.sim.world import build_world
from modbot.spec.robot import RobotSpec, load_robot_spec
from modbot.spec.scene import SceneSpec



def cli(args: list, cwd=None) -> subprocess.CompletedProcess:
    """`modbot ARGS` through the CLI's own main in this process (exit code, stdout, stderr; an
    exception other than a user error fails the test as a traceback would): a process per call
    cost a torch import each. `cwd`: the current folder to run it from."""
    out, err, here = io.StringIO(), io.StringIO(), os.getcwd()
    try:
        if cwd is not None:
            os.chdir(cwd)
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main([str(a) for a in args])
    finally:
        os.chdir(here)
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())
PANDA_URDF = example_robot_data_dir() / "robots/panda_description/urdf/panda.urdf"


def _mujoco_mass_matrix(robot, q):
    return _mass_matrix_of(build_world(robot, SceneSpec(), 0.002), robot, q)


def _mass_matrix_of(model, robot, q):
    """MuJoCo's M(q) over the robot's joints, in modbot's joint order."""
    data = mujoco.MjData(model)
    ids = [model.joint(n).id for n in robot.joint_names]
    data.qpos[[model.jnt_qposadr[i] for i in ids]] = q
    mujoco.mj_forward(model, data)
    full = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, full)
    dofs = [model.jnt_dofadr[i] for i in ids]
    return full[np.ix_(dofs, dofs)]


def test_the_panda_assembled_from_modules_is_the_panda():
    panda, assembled = build_robot(load_robot_spec("panda")), build_robot(load_robot_spec("panda_modules"))
    assert assembled.joint_names == panda.joint_names and assembled.tip_link == panda.tip_link
    a, b = build_pinocchio(panda), build_pinocchio(assembled)
    rng = np.random.default_rng(0)
    for _ in range(20):
        q, v = rng.uniform(-1.5, 1.5, 9), rng.uniform(-2, 2, 9)
        q[7:] = rng.uniform(0, 0.04, 2)
        np.testing.assert_allclose(b.mass_matrix(q), a.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(b.bias(q, v), a.bias(q, v), atol=1e-11)
        np.testing.assert_allclose(_mujoco_mass_matrix(assembled, q),
                                   _mujoco_mass_matrix(panda, q), atol=1e-12)


def _urdf_mass(path, links):
    root = ET.parse(path).getroot()
    return sum(float(el.find("inertial/mass").get("value")) for el in root.findall("link")
               if el.get("name") in links and el.find("inertial") is not None)


@pytest.mark.parametrize("name, arm_joints", [
    ("ur5_hand", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
                  "wrist_2_joint", "wrist_3_joint"]),
    ("xarm7_hand", [f"joint{i}" for i in range(1, 8)]),
])
def test_an_arm_with_the_franka_hand_is_one_robot_in_both_builders(name, arm_joints):
    report = robot_report(load_robot_spec(name), states=30)
    assert report["arm_joints"] == arm_joints
    assert report["gripper_joints"] == ["panda_finger_joint1", "panda_finger_joint2"]
    assert report["tip_link"] == "panda_hand"
    assert [m["kind"] for m in report["modules"]] == ["arm", "tool"]
    check = report["dynamics_check"]
    assert check["max_mass_matrix_error"] < 1e-9 and check["max_bias_error"] < 1e-8
    # The hand's mass, read from panda.urdf's own text, is on the assembly's tool.
    hand = _urdf_mass(PANDA_URDF, {"panda_hand", "panda_leftfinger", "panda_rightfinger",
                                   "panda_hand_tcp"})
    assert report["modules"][1]["mass"] == pytest.approx(hand, abs=1e-9)


BAXTER_URDF = example_robot_data_dir() / "robots/baxter_description/urdf/baxter.urdf"


def test_baxters_gripper_is_a_second_tool_of_the_module_set():
    report = robot_report(load_robot_spec("panda_baxter_gripper"), states=30)
    assert report["gripper_joints"] == ["l_gripper_l_finger_joint", "l_gripper_r_finger_joint"]
    assert [m["kind"] for m in report["modules"]] == ["arm", "tool"]
    assert report["tip_link"] == "left_gripper_base_link"
    check = report["dynamics_check"]
    assert check["max_mass_matrix_error"] < 1e-9 and check["max_bias_error"] < 1e-8
    # The gripper's mass, read from baxter.urdf's own text: its sub-tree below the base.
    gripper = _urdf_mass(BAXTER_URDF, {
        "left_gripper_base_link", "left_gripper", "l_gripper_l_finger", "l_gripper_r_finger",
        "l_gripper_l_finger_tip", "l_gripper_r_finger_tip"})
    assert report["modules"][1]["mass"] == pytest.approx(gripper, abs=1e-9)


def _pad_gap(env) -> float:
    """Distance between the two fingertip pads' centres [m]."""
    left, right = (env.data.geom_xpos[g] for g in env.index.pads)
    return float(np.linalg.norm(left - right))


def test_one_command_opens_and_closes_baxters_mirrored_fingers():
    """The right finger's range is the left's mirror image ([−2.08, 0] cm against [0, 2.08]):
    one gripper command drives both, apart when opening, together when closing."""
    env = make_env("learn_baxter_gripper")
    np.testing.assert_array_equal(env.robot.finger_signs(), [1.0, -1.0])
    env.reset(seed=0)
    fingers = env.index.gripper_qpos
    gaps = {}
    for command in (-1.0, 1.0):  # open, then closed
        action = np.zeros(env.action_space.shape)
        action[-1] = command
        for _ in range(15):
            env.step(action)
        q = env.data.qpos[fingers]
        target = 0.020833 if command < 0 else 0.0
        np.testing.assert_allclose(q, [target, -target], atol=1e-3)
        gaps[command] = _pad_gap(env)
    assert gaps[-1.0] - gaps[1.0] == pytest.approx(2 * 0.020833, abs=2e-3)


def test_fingers_one_command_cannot_drive_are_refused(tmp_path):
    """A gripper whose second finger's range is neither the first's nor its mirror."""
    text = PANDA_URDF.read_text()
    joint = text.index('<joint name="panda_finger_joint2"')
    end = text.index("</joint>", joint)
    part = text[joint:end].replace('upper="0.04"', 'upper="0.03"')
    assert part != text[joint:end]
    (tmp_path / "hand.urdf").write_text(text[:joint] + part + text[end:])
    (tmp_path / "hand.yaml").write_text(yaml.safe_dump({
        "kind": "tool", "urdf": "hand.urdf", "root_link": "panda_hand",
        "finger_joints": ["panda_finger_joint1", "panda_finger_joint2"]}))
    robot = tmp_path / "robot.yaml"
    robot.write_text(yaml.safe_dump({"name": "odd", "assembly": {
        "arm": "panda_arm", "tool": str(tmp_path / "hand.yaml")}}))
    with pytest.raises(UserError, match="neither finger panda_finger_joint1's .* nor its mirror"):
        build_robot(load_robot_spec(str(robot)))


def _assembly_file(tmp_path, name="ext", links=(("link-10cm", "panda_joint4"),), **extra):
    data = {"name": name, "assembly": {
        "arm": "panda_arm", "tool": "panda_hand",
        "links": [{"module": m, "at": at} for m, at in links]}, **extra}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_an_extension_link_moves_every_joint_after_it_by_its_length(tmp_path):
    panda = build_robot(load_robot_spec("panda_modules"))
    longer = build_robot(load_robot_spec(str(_assembly_file(tmp_path))))
    model = build_world(longer, SceneSpec(), 0.002)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    gap = np.linalg.norm(data.xpos[model.body("panda_link4").id] - data.xpos[model.body("panda_link3").id])
    assert gap == pytest.approx(0.0825 + 0.10, abs=1e-9)  # panda.urdf's 8.25 cm + the module's 10
    def total_mass(robot):
        model = build_pinocchio(robot).model
        return sum(model.inertias[i].mass for i in range(1, model.njoints))

    assert total_mass(longer) - total_mass(panda) == pytest.approx(0.6, abs=1e-9)
    check = robot_report(longer.spec, states=20)["dynamics_check"]
    assert check["max_mass_matrix_error"] < 1e-9 and check["max_bias_error"] < 1e-8


@pytest.mark.parametrize("preset", ["learn_ur5", "learn_xarm7", "learn_baxter_gripper"])
def test_the_scripted_expert_grasps_and_lifts_with_another_arm(preset):
    from modbot.expert.scripted import ScriptedExpert

    env = make_env(preset)
    expert = ScriptedExpert(env)
    wins = 0
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(expert.act(obs))
            done = terminated or truncated
        wins += bool(info["success"])
    assert wins >= 9, wins


def _shipped(rel):
    from modbot.spec.base import SCENARIOS_DIR

    return SCENARIOS_DIR / rel


def _ur5_ext(tmp_path):
    path = tmp_path / "ur5_ext.yaml"
    robot = yaml.safe_load(_shipped("robots/ur5_hand.yaml").read_text())
    robot["name"] = "ur5_ext"
    robot["assembly"]["links"] = [{"module": "link-10cm", "at": "wrist_1_joint"}]
    path.write_text(yaml.safe_dump(robot))
    task = yaml.safe_load(_shipped("tasks/learn_ur5.yaml").read_text())
    task.update({"preset": "ext", "robot": str(path)})
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    return tmp_path / "task.yaml"


def test_a_module_swap_makes_the_simulated_robot_the_swapped_assembly(tmp_path):
    from modbot.faults.scenario import FaultInjector, load_scenario
    from modbot.robot.assembly import swap_module

    base = make_env(str(_ur5_ext(tmp_path)))
    q = base.robot.q0.tolist() + [0.02, 0.02]
    before = _mass_matrix_of(base.model, base.robot, q)
    path = tmp_path / "swap.yaml"
    path.write_text(yaml.safe_dump({"name": "swap", "faults": [{
        "type": "module_swap", "params": {"at": "wrist_1_joint", "module": "link-20cm"}}]}))
    env = FaultInjector(base, load_scenario(str(path), base), seed=0)
    env.reset(seed=0)  # the swap starts at the episode's first step
    swapped = build_robot(swap_module(base.robot.spec, "wrist_1_joint", "link-20cm"))
    expected = _mujoco_mass_matrix(swapped, q)
    np.testing.assert_allclose(_mass_matrix_of(base.model, base.robot, q), expected, atol=1e-12)
    assert np.abs(expected - before).max() > 1e-3  # the swap changed the plant
    env.close()  # the old module is back, exactly
    np.testing.assert_array_equal(_mass_matrix_of(base.model, base.robot, q), before)


def test_a_module_swap_reaches_the_joints_after_the_module_only():
    from modbot.faults.library import FAULTS

    order = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
             "wrist_2_joint", "wrist_3_joint", "gripper")
    swap = FAULTS["module_swap"]
    assert swap.affected_dofs({"at": "wrist_1_joint", "module": "link-20cm"}, order) == {
        "wrist_1_joint", "wrist_2_joint", "wrist_3_joint", "gripper"}
    assert swap.affected_dofs({"at": "elbow_joint", "module": "link-20cm"}, order) == set(order[2:])


def test_adapt_after_a_module_swap_trains_only_the_wrist_agent(tmp_path):
    task = _ur5_ext(tmp_path)
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(yaml.safe_dump({
        "name": "ur5-ext-two-sac", "env": str(task), "partition": "ur5-two-sac",
        "train": {"steps": 200, "checkpoint_every": 200},
        "evaluation": {"every": 200, "episodes": 1}, "seed": 0}))
    faults = tmp_path / "swap.yaml"
    faults.write_text(yaml.safe_dump({"name": "swap-wrist-link", "faults": [{
        "type": "module_swap", "params": {"at": "wrist_1_joint", "module": "link-20cm"}}]}))
    run = tmp_path / "run"
    r = cli(["train", str(experiment), "--out", str(run)])
    assert r.returncode == 0, r.stderr
    r = cli(["adapt", str(run), "--faults", str(faults), "--steps", "200",
                              "--out", str(tmp_path / "adapted"), "--json"])
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["trained"] == ["B"] and result["frozen"] == ["A"]  # wrist 1-3 + gripper: B


def _user_error(path, *fragments):
    proc = cli(["robot", "show", "--robot", str(path), "--states", "2"])
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in proc.stderr, proc.stderr
    return proc.stderr


def _module(tmp_path, name, data):
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return str(path)


BAD = {
    "a missing flange": (
        lambda t: {"arm": _module(t, "arm", {"kind": "arm", "urdf": "example-robot-data:ur_description/urdf/ur5_robot.urdf", "flange": "tool1"})},
        ["arm.yaml", "flange", "tool1", "tool0"]),
    "a link at a joint the arm lacks": (
        lambda t: {"arm": "panda_arm", "links": [{"module": "link-10cm", "at": "panda_joint9"}]},
        ["assembly.links[0].at", "panda_joint9", "panda_joint1"]),
    "a tool with no finger joints": (
        lambda t: {"arm": "ur5", "tool": _module(t, "tool", {"kind": "tool", "urdf": "example-robot-data:panda_description/urdf/panda.urdf", "root_link": "panda_hand_tcp", "finger_joints": ["panda_finger_joint1", "panda_finger_joint2"]})},
        ["tool.yaml", "finger_joints", "panda_finger_joint1", "none"]),
    "a negative length": (
        lambda t: {"arm": "panda_arm", "links": [{"module": _module(t, "neg", {"kind": "link", "length": -0.1, "mass": 1.0}), "at": "panda_joint4"}]},
        ["neg.yaml", "length"]),
    "a NaN mass": (
        lambda t: {"arm": "panda_arm", "links": [{"module": _module(t, "nan", {"kind": "link", "length": 0.1, "mass": float("nan")}), "at": "panda_joint4"}]},
        ["nan.yaml", "mass"]),
    "a tool module in the arm slot": (
        lambda t: {"arm": "panda_hand"}, ["panda_hand", "tool module", "'arm'"]),
    "an unknown module": (
        lambda t: {"arm": "ur6"}, ["ur6", "ur5"]),
    "an arm that is no chain to its flange": (
        lambda t: {"arm": _module(t, "branchy", {"kind": "arm", "urdf": "example-robot-data:panda_description/urdf/panda.urdf", "flange": "panda_leftfinger"})},
        ["branchy.yaml", "not a serial chain", "panda_finger_joint2"]),
}


@pytest.mark.parametrize("case", list(BAD))
def test_a_bad_assembly_is_one_error_naming_the_file_and_key(case, tmp_path):
    make, fragments = BAD[case]
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump({"name": "bad", "assembly": make(tmp_path)}))
    _user_error(path, *fragments)


def test_a_partition_that_does_not_cover_the_assembly_is_refused(tmp_path):
    from modbot.agents.partition import build_partition, load_partition_spec

    env = make_env("learn_ur5")
    spec, source = load_partition_spec("two-sac")  # the Panda's joints
    with pytest.raises(UserError, match="panda_joint1|shoulder_pan_joint"):
        build_partition(spec, tuple(s.name for s in env.action_slices), source)


def test_urdf_and_assembly_together_are_refused(tmp_path):
    path = tmp_path / "both.yaml"
    path.write_text(yaml.safe_dump({"name": "both", "urdf": str(PANDA_URDF),
                                    "assembly": {"arm": "panda_arm"}}))
    _user_error(path, "both.yaml", "'urdf' or 'assembly'")


def test_the_shipped_ur5_policy_grasps_from_any_folder(tmp_path):
    """The shipped two-agent UR5 policy (100 % on 50 episodes when shipped) still grasps, read
    from its own folder with another current folder."""
    from modbot.spec.base import PACKAGE_EXAMPLES

    proc = cli(["evaluate", str(PACKAGE_EXAMPLES / "grasp-ur5-two-sac"),
                                 "--episodes", "10", "--json"], cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["success_rate"] >= 0.7


def test_training_can_draw_a_module_swap_per_episode(tmp_path):
    """A swap as a design change for training: train.faults draws it per episode, and every
    evaluation also scores the policy on the swapped robot (the faulted columns)."""
    task = yaml.safe_load(_shipped("tasks/learn.yaml").read_text())
    task.update({"preset": "learn_ext", "robot": "panda_ext"})
    (tmp_path / "task.yaml").write_text(yaml.safe_dump(task))
    experiment = tmp_path / "exp.yaml"
    experiment.write_text(yaml.safe_dump({
        "name": "ext-swap", "env": "task.yaml", "partition": "two-sac", "seed": 0,
        "train": {"steps": 200, "checkpoint_every": 200,
                  "faults": {"scenario": "swap-link-20cm", "probability": 1.0}},
        "evaluation": {"every": 200, "episodes": 1}}))
    r = cli(["train", str(experiment), "--out", str(tmp_path / "run")])
    assert r.returncode == 0, r.stderr
    with (tmp_path / "run" / "metrics.csv").open() as f:
        first = next(csv.DictReader(f))
    # The same untrained policy on the same seed, on the robot as built and as swapped.
    assert float(first["eval_return_faulted"]) != float(first["eval_return"])


def test_an_assembly_exported_as_urdf_is_the_same_robot(tmp_path):
    """`robot show --urdf-out` writes the composed tree as one URDF; read back by modbot's
    parser (MuJoCo) and Pinocchio's, as any user URDF is, it has the assembly's dynamics."""
    out = tmp_path / "ur5_hand.urdf"
    r = cli(["robot", "show", "--robot", "ur5_hand", "--states", "2",
                              "--urdf-out", str(out)])
    assert r.returncode == 0, r.stderr
    assembled = build_robot(load_robot_spec("ur5_hand"))
    exported = build_robot(RobotSpec(name="exported", urdf=str(out), q0=None))
    assert exported.joint_names == assembled.joint_names and exported.tip_link == "panda_hand"
    q = np.concatenate([assembled.q0, [0.01, 0.03]])
    np.testing.assert_allclose(build_pinocchio(exported).mass_matrix(q),
                               build_pinocchio(assembled).mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(_mujoco_mass_matrix(exported, q), _mujoco_mass_matrix(assembled, q),
                               atol=1e-12)
    bad = cli(["robot", "show", "--robot", "ur5_hand", "--urdf-out",
                                             str(tmp_path / "no" / "x.urdf")])
    assert bad.returncode == 2 and "--urdf-out" in bad.stderr
    assert "Traceback" not in bad.stderr


def _robot(tmp_path, name, **assembly):
    data = {"name": name, "assembly": {"arm": "ur5", "tool": "panda_hand", **assembly},
            "q0": [-0.2539, -1.5157, 2.2027, -2.3809, -1.5389, -1.0373]}
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump(data))
    return build_robot(load_robot_spec(str(path))), path


def test_a_reconfiguration_reaches_the_joints_from_the_first_changed_module(tmp_path):
    from modbot.robot.assembly import changed_dofs

    plain, _ = _robot(tmp_path, "plain")
    at_wrist, _ = _robot(tmp_path, "wrist", links=[{"module": "link-10cm", "at": "wrist_1_joint"}])
    longer, _ = _robot(tmp_path, "longer", links=[{"module": "link-20cm", "at": "wrist_1_joint"}])
    both, _ = _robot(tmp_path, "both", links=[{"module": "link-10cm", "at": "elbow_joint"},
                                              {"module": "link-10cm", "at": "wrist_1_joint"}])
    wrist = ("wrist_1_joint", "wrist_2_joint", "wrist_3_joint", "gripper")
    assert changed_dofs(plain, plain) == ()
    assert changed_dofs(plain, at_wrist) == wrist  # a link put in
    assert changed_dofs(at_wrist, longer) == wrist  # a link swapped for another
    assert changed_dofs(at_wrist, both) == ("elbow_joint",) + wrist
    assert changed_dofs(plain, build_robot(load_robot_spec("ur5"))) == plain.arm_joints  # no
    # assembly to compare with (and no gripper): every joint
    # Another tool from the set (Baxter's gripper for the Franka hand): the gripper alone.
    franka = build_robot(load_robot_spec("panda_modules"))
    baxter = build_robot(load_robot_spec("panda_baxter_gripper"))
    assert changed_dofs(franka, baxter) == ("gripper",)


def test_adapt_on_a_reconfigured_assembly_trains_only_the_agents_after_the_change(tmp_path):
    """A link inserted before the wrist of the shipped UR5 policy's robot: a change of bodies,
    so a new robot file rather than a fault; `adapt --robot` retrains only the wrist agent."""
    from modbot.spec.base import PACKAGE_EXAMPLES

    _, path = _robot(tmp_path, "ur5_hand_ext",
                     links=[{"module": "link-10cm", "at": "wrist_1_joint"}])
    r = cli(["adapt", str(PACKAGE_EXAMPLES / "grasp-ur5-two-sac"), "--robot",
                              str(path), "--steps", "300", "--evaluate-every", "300",
                              "--eval-episodes", "1", "--out", str(tmp_path / "adapted"),
                              "--json"])
    assert r.returncode == 0, r.stderr
    result = json.loads(r.stdout)
    assert result["trained"] == ["B"] and result["frozen"] == ["A"]
    assert result["reached_dofs"] == ["wrist_1_joint", "wrist_2_joint", "wrist_3_joint", "gripper"]
    # The adapted run lives on the new assembly: its own folder says so.
    config = yaml.safe_load((tmp_path / "adapted" / "config.yaml").read_text())
    assert config["env"]["robot"]["name"] == "ur5_hand_ext"
    bad = cli(["adapt", str(PACKAGE_EXAMPLES / "grasp-two-sac"), "--robot",
                                "ur5_hand", "--steps", "10"])
    assert bad.returncode == 2 and "Traceback" not in bad.stderr
    assert "panda_joint1" in bad.stderr and "shoulder_pan_joint" in bad.stderr


@pytest.mark.parametrize("robot, fragment", [
    ("nope", "No robots scenario 'nope'"),
    ("ur5_hand", "not an actuated DoF of this robot"),  # not an assembly of this run's robot
])
def test_adapt_to_a_robot_that_is_not_this_runs_names_the_flag(robot, fragment, tmp_path):
    from modbot.spec.base import PACKAGE_EXAMPLES

    result = cli(["adapt", str(PACKAGE_EXAMPLES / "grasp-two-sac"), "--robot", robot,
                  "--steps", "10", "--out", str(tmp_path / "a")])
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert f"--robot {robot}: " in result.stderr and fragment in result.stderr
    assert not (tmp_path / "a").exists()
