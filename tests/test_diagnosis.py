"""Fault diagnosis (docs/diagnosis.md): the momentum observer inside the control step, in both
backends, on real MuJoCo and Pinocchio; calibration files and their refusals; detection and
isolation of injected faults by the benchmark; the CLI.

Expected values come from the physics, not from the observer: a weak motor's missing torque is
read from MuJoCo's applied actuator force, which the observer never sees."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest

from modbot.envs import make_env
from modbot.errors import UserError
from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.diagnosis import load_calibration, save_calibration
from modbot.faults.diagnosis_bench import bench, calibrate
from modbot.faults.scenario import FaultInjector
from modbot.spec.env import load_env_spec
from modbot.spec.faults import FaultScenario

has_compiler = shutil.which("c++") is not None or shutil.which("g++") is not None


def _env(backend="auto", **controller):
    return make_env(load_env_spec("learn", {"controller": {"backend": backend,
                                                           **controller}})).unwrapped


def _scripted_run(env, steps, fault=None, seed=3):
    """The scripted expert for `steps` control steps; residual and applied-minus-commanded
    torque after each."""
    from modbot.expert.scripted import ScriptedExpert

    wrapped = env if fault is None else FaultInjector(env, FaultScenario.model_validate(
        {"name": "t", "faults": [fault]}))
    expert = ScriptedExpert(env)
    obs, _ = wrapped.reset(seed=seed)
    expert.reset()
    residuals, missing = [], []
    for _ in range(steps):
        obs, _, _, _, info = wrapped.step(expert.act(obs))
        residuals.append(info["residual"])
        commanded = np.clip(env.last_commanded_torque, -env.controller.effort,
                            env.controller.effort)
        missing.append(env.applied_torque - commanded)
    return np.array(residuals), np.array(missing)


@pytest.mark.skipif(not has_compiler, reason="no C++ compiler: only the Python observer")
@pytest.mark.parametrize("fault", [None, {"type": "weak_motor",
                                          "params": {"joint": "panda_joint4", "scale": 0.5}}])
def test_compiled_observer_equals_the_python_one(fault):
    python_env, native_env = _env("python"), _env("native")
    assert native_env.controller.compiled and not python_env.controller.compiled
    r_py, _ = _scripted_run(python_env, 60, fault)
    r_c, _ = _scripted_run(native_env, 60, fault)
    assert np.abs(r_py).max() > 1.0  # the grasp and the cube's weight show
    np.testing.assert_allclose(r_c, r_py, rtol=0, atol=1e-8)


@pytest.mark.parametrize("backend", ["python", pytest.param("native", marks=pytest.mark.skipif(
    not has_compiler, reason="no C++ compiler"))])
def test_the_measured_acceleration_is_the_last_substeps_velocity_difference(backend):
    """ControlStep.acceleration (the module watch's q̈) is the encoders' velocity difference
    over the last physics substep [rad/s²], in Pinocchio's order: with one substep per control
    step, the difference of the velocities before and after the step; both backends equal."""
    env = make_env(load_env_spec("learn", {"controller": {"backend": backend},
                                           "timing": {"substeps": 1}})).unwrapped
    c = env.controller
    env.reset(seed=2)
    rng = np.random.default_rng(1)
    seen = 0.0
    for _ in range(8):
        before = env.data.qvel[c.pin_qvel].copy()
        env.step(rng.uniform(-1, 1, 8))
        expected = (env.data.qvel[c.pin_qvel] - before) / env.model.opt.timestep
        np.testing.assert_allclose(env.control_step.acceleration, expected, rtol=1e-9,
                                   atol=1e-9)
        seen = max(seen, float(np.abs(expected).max()))
    assert seen > 0.1  # the arm accelerated [rad/s²]


@pytest.mark.skipif(not has_compiler, reason="no C++ compiler: only the Python observer")
def test_both_backends_measure_the_same_acceleration():
    python_env, native_env = _env("python"), _env("native")
    accelerations = []
    for env in (python_env, native_env):
        env.reset(seed=4)
        rng = np.random.default_rng(3)
        rows = []
        for _ in range(20):
            env.step(rng.uniform(-1, 1, 8))
            rows.append(env.control_step.acceleration.copy())
        accelerations.append(np.array(rows))
    assert np.abs(accelerations[0]).max() > 0.1
    np.testing.assert_allclose(accelerations[1], accelerations[0], rtol=0, atol=1e-6)


@pytest.mark.parametrize("backend", ["python", pytest.param("native", marks=pytest.mark.skipif(
    not has_compiler, reason="no C++ compiler"))])
def test_the_filtered_commanded_torque_is_the_residuals_filter_on_the_drives_torque(backend):
    """With one substep per control step the filter's input is each step's clipped commanded
    torque, so the test filters it itself, τ̄ ← τ̄ + K_O Δt (clip(τ_cmd) − τ̄), from zero; and
    the law's unclipped torque through the same filter."""
    env = make_env(load_env_spec("learn", {"controller": {"backend": backend},
                                           "timing": {"substeps": 1}})).unwrapped
    c = env.controller
    env.reset(seed=6)
    observer = env.control_step.observer
    a = observer.gain * observer.dt
    mine, law = np.zeros(env.n_arm), np.zeros(env.n_arm)
    rng = np.random.default_rng(2)
    saturated, apart = 0, 0.0  # steps where a law's torque passed its limit; most |law − mine|
    for _ in range(12):
        env.step(rng.uniform(-1, 1, 8))
        mine += a * (np.clip(env.last_commanded_torque, -c.effort, c.effort) - mine)
        law += a * (env.last_commanded_torque - law)
        saturated += int(np.any(np.abs(env.last_commanded_torque) > c.effort))
        apart = max(apart, float(np.abs(law - mine).max()))
        np.testing.assert_allclose(env.control_step.filtered_commanded_torque, mine,
                                   rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(env.control_step.filtered_law_torque, law,
                                   rtol=1e-12, atol=1e-12)
    assert np.abs(mine).max() > 1.0  # [N·m]
    # random commands at one substep per step ask more than the drives give: the two differ
    assert saturated > 0 and apart > 1.0


@pytest.mark.parametrize("backend", ["python", pytest.param("native", marks=pytest.mark.skipif(
    not has_compiler, reason="no C++ compiler"))])
def test_a_weak_motors_residual_is_k_minus_one_times_the_filtered_torque(backend):
    """The residual is the fault torque through a first-order filter; so is τ̄. For a motor at
    k = 0.5 (the injected fault's k, not an estimate) r_j = (k − 1)·τ̄_j at every control step
    of free motion, to a few hundredths of a N·m, where against the last substep's torque it
    is off by up to 15 % (test below). (Not at the shoulder: there τ_law passes the drive's
    87 N·m, where the drive clips and the motor scales the unclipped torque.)"""
    env = _env(backend)
    from modbot.expert.scripted import ScriptedExpert

    wrapped = FaultInjector(env, FaultScenario.model_validate({"name": "t", "faults": [
        {"type": "weak_motor", "params": {"joint": "panda_joint4", "scale": 0.5}}]}))
    expert = ScriptedExpert(env)
    obs, _ = wrapped.reset(seed=3)
    expert.reset()
    for step in range(10):  # the approach: nothing touched
        obs, _, _, _, info = wrapped.step(expert.act(obs))
        bar = env.control_step.filtered_commanded_torque[3]
        assert abs(bar) > 5.0  # [N·m]: the elbow carries the forearm, under its 87 N·m limit
        assert info["residual"][3] == pytest.approx(-0.5 * bar, abs=0.05), step


def test_residual_is_the_missing_torque_of_a_weak_motor_and_zero_in_free_motion():
    env = _env()
    # Free motion (the approach, before any contact): the model explains everything.
    r, _ = _scripted_run(env, 10)
    assert np.abs(r).max() < 0.05
    # A weak motor on joint 2 from the start: its residual follows (k − 1)·τ_cmd, which MuJoCo's
    # applied force gives; the other joints stay near zero while nothing is touched.
    r, missing = _scripted_run(env, 10, {"type": "weak_motor",
                                         "params": {"joint": "panda_joint2", "scale": 0.5}})
    assert np.abs(missing[:, 1]).min() > 5.0  # it removes several N·m at every step
    # r is the missing torque low-passed (time constant 1/K_O = 10 ms), the missing torque that
    # of the last substep: equal to within 15 % while the torque moves.
    np.testing.assert_allclose(r[2:, 1], missing[2:, 1], rtol=0.15, atol=0.3)
    others = np.delete(r, 1, axis=1)
    assert np.abs(others).max() < 0.1 * np.abs(r[:, 1]).max()


def test_observer_off_gives_no_residual_and_the_same_trajectory():
    on, off = _env(), _env(observer={"enabled": False})
    for env in (on, off):
        env.reset(seed=5)
    rng = np.random.default_rng(0)
    for _ in range(10):
        a = rng.uniform(-1, 1, 8)
        obs_on, _, _, _, info_on = on.step(a)
        obs_off, _, _, _, info_off = off.step(a)
        np.testing.assert_array_equal(obs_on, obs_off)
    assert "residual" in info_on and "residual" not in info_off


@pytest.fixture(scope="module")
def scripted_calibration(tmp_path_factory):
    policy = scripted_policy("learn")
    cal = calibrate(policy, episodes=6, progress=False)
    path = tmp_path_factory.mktemp("cal") / "calibration.json"
    save_calibration(cal, path)
    return policy, cal, path


def test_calibration_refuses_another_preset_and_corrupt_files(scripted_calibration, tmp_path):
    policy, cal, path = scripted_calibration
    assert load_calibration(path, policy.env.unwrapped).preset == "learn"
    # The stall watch is a switch (calibrate --stalls), off by default: no stall record.
    assert cal.stall_steps is None and json.loads(path.read_text())["stall_steps"] is None
    other = make_env("default").unwrapped
    with pytest.raises(UserError, match="calibrated for preset 'learn'.*'default'"):
        load_calibration(path, other)
    gains = _env(kv=20.0)
    with pytest.raises(UserError, match="calibrated for controller"):
        load_calibration(path, gains)
    bad = tmp_path / "bad.json"
    for text, message in (("{", "not a readable"), ("[1, 2]", "not a modbot diagnosis"),
                          (json.dumps({**cal.model_dump(), "thresholds_free": [1.0]}),
                           "thresholds_free")):
        bad.write_text(text)
        with pytest.raises(UserError, match=message):
            load_calibration(bad, policy.env.unwrapped)
    with pytest.raises(UserError, match="partition"):
        foreign = cal.model_copy(update={"partition": [["panda_joint1"], ["gripper"]]})
        save_calibration(foreign, bad)
        load_calibration(bad, policy.env.unwrapped, partition=[["panda_joint2"]])


def test_benchmark_detects_and_isolates_motor_faults_without_false_alarms(scripted_calibration):
    policy, cal, _ = scripted_calibration
    cells = [{"name": "nominal", "faults": []}]
    for joint in ("panda_joint2", "panda_joint4"):
        cells.append({"name": f"weak-{joint}", "faults": [
            {"type": "weak_motor", "params": {"joint": joint, "scale": 0.5}, "onset_step": 0}]})
        cells.append({"name": f"locked-{joint}", "faults": [
            {"type": "locked_joint", "params": {"joint": joint}, "onset_step": 0}]})
    result = bench(policy, cal, cells, episodes=3, seed=100, progress=False)
    by_name = {c["cell"]: c for c in result["cells"]}
    assert by_name["nominal"]["false_alarm_rate"] == 0.0
    for joint in ("panda_joint2", "panda_joint4"):
        weak, locked = by_name[f"weak-{joint}"], by_name[f"locked-{joint}"]
        assert weak["effective_n"] == 3 and weak["detection_rate"] == 1.0
        assert weak["detected_within_2_steps_rate"] == 1.0
        # A weak shoulder or elbow carrying the arm is past its threshold from the start.
        assert weak["visible_n"] == 3 and weak["detected_within_2_steps_of_visible_rate"] == 1.0
        assert weak["isolation_accuracy"] == 1.0 and weak["class_accuracy"] == 1.0
        assert weak["median_severity_error"] < 0.1  # k = 0.5 estimated within ± 0.1
        assert locked["detection_rate"] == 1.0 and locked["isolation_accuracy"] == 1.0
        assert locked["class_accuracy"] == 1.0
    for key in ("detection_rate", "median_delay_steps", "isolation_accuracy", "false_alarm_rate"):
        assert key in result


def test_the_visible_figure_counts_from_where_the_fault_passed_its_threshold():
    """Hand-made episode records: detected 1 step after becoming visible (prompt), never
    visible (left out of that figure), detected 9 steps after becoming visible (late)."""
    from modbot.faults.diagnosis_bench import cell_figures

    def record(visible, detected):
        d = None if detected is None else {"step": detected, "isolated_step": detected}
        return {"seed": 0, "success": False, "effective_step": 50, "visible_step": visible,
                "diagnosis": d, "false_alarm": False, "correct_class": detected is not None,
                "delay_steps": None if detected is None else detected - 50}

    truth = {"kind": "weak_motor", "joint": "panda_joint2", "onset": 50, "scale": 0.5}
    figures = cell_figures([record(52, 53), record(None, None), record(51, 60)], truth, 0.04)
    assert figures["visible_n"] == 2
    assert figures["detected_within_2_steps_of_visible_rate"] == 0.5
    assert figures["detected_within_2_steps_rate"] == 0.0  # 3 and 10 steps after 1 N·m


def test_a_payload_is_told_apart_from_a_joint_fault(scripted_calibration):
    policy, cal, _ = scripted_calibration
    cells = [{"name": "payload", "faults": [{"type": "payload", "params": {"mass": 1.0}}]}]
    cell = bench(policy, cal, cells, episodes=3, seed=200, progress=False)["cells"][0]
    assert cell["detection_rate"] == 1.0
    assert [e["diagnosis"]["fault_class"] for e in cell["episodes"]] == ["payload"] * 3
    masses = [e["diagnosis"]["severity"] for e in cell["episodes"]]
    assert all(0.5 < m < 1.5 for m in masses), masses


def test_a_swapped_forearm_is_isolated_to_its_module_and_a_wrist_payload_stays_a_payload(
        scripted_calibration):
    """A heavier, longer forearm (the module of joint 4) puts gravity torque on joints 1-4 and
    none after: a load at the hand would also reach joint 6, so it is a model mismatch at the
    module of joint 4, not a payload. A payload still reaches the wrist and stays a payload."""
    policy, cal, _ = scripted_calibration
    cells = [{"name": "forearm", "faults": [
                 {"type": "swapped_module", "params": {"joint": "panda_joint4", "mass_scale": 1.5,
                                                       "length_scale": 1.1}}]},
             {"name": "payload", "faults": [{"type": "payload", "params": {"mass": 0.5}}]}]
    result = bench(policy, cal, cells, episodes=3, seed=300, progress=False)
    forearm, payload = result["cells"]
    assert forearm["detection_rate"] == 1.0
    for e in forearm["episodes"]:
        assert e["diagnosis"]["fault_class"] == "model_mismatch"
        assert e["diagnosis"]["joint"] == "panda_joint4"
    assert [e["diagnosis"]["fault_class"] for e in payload["episodes"]] == ["payload"] * 3


def test_far_from_the_table_a_learned_policy_is_judged_by_tight_thresholds(tmp_path):
    """The shipped two-agent policy presses on the cube and table with open fingers, so its
    open-gripper thresholds near the table are tens of N·m; with the gripper open and empty
    more than 10 cm above the table only the robot touches the robot, and its thresholds there
    are the model's accuracy. A weak joint-1 motor from the start is then found in the
    approach, at once; judged by the near-table thresholds everywhere (a calibration file from
    before the split), late or not at all. The far regime adds no false alarm."""
    from modbot.faults.diagnosis import hand_empty
    from modbot.train.policy import policy_from_run

    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-two-sac")
    cal = calibrate(policy, episodes=20, progress=False, contact="vertical")
    assert max(cal.thresholds_far) < 0.5 < max(cal.thresholds_free)  # [N·m]
    one_regime = cal.model_copy(update={"near_height": None, "thresholds_far": None,
                                        "persistent_far": None, "force_floor_far": None})
    cells = [{"name": "nominal", "faults": []},
             {"name": "weak", "faults": [{"type": "weak_motor", "onset_step": 0,
                                          "params": {"joint": "panda_joint1", "scale": 0.5}}]}]
    split = bench(policy, cal, cells, episodes=3, seed=0, progress=False)["cells"]
    single = bench(policy, one_regime, cells, episodes=3, seed=0, progress=False)["cells"]
    assert split[0]["false_alarm_rate"] == single[0]["false_alarm_rate"]  # none added
    assert split[1]["detection_rate"] == 1.0 and split[1]["detected_within_2_steps_rate"] == 1.0
    assert split[1]["isolation_accuracy"] == 1.0
    assert (single[1]["detected_within_2_steps_rate"] or 0.0) < 1.0
    # The gripper's own measurement tells an empty hand: at an episode start it is.
    env = policy.env.unwrapped
    env.reset(seed=0)
    assert hand_empty(env)
    # A calibration with only some of the far keys is refused, naming them.
    bad = tmp_path / "cal.json"
    save_calibration(cal.model_copy(update={"thresholds_far": None}), bad)
    with pytest.raises(UserError, match="'near_height', 'thresholds_far' and 'persistent_far'"):
        load_calibration(bad, env)


def test_cli_calibrate_then_bench_one_scenario(tmp_path):
    cal = tmp_path / "cal.json"
    run = [sys.executable, "-m", "modbot.cli.main", "diagnose"]
    done = subprocess.run(run + ["calibrate", "--policy", "scripted", "--episodes", "3",
                                 "--out", str(cal), "--json"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["episodes"] == 3 and cal.is_file()
    done = subprocess.run(run + ["bench", "--policy", "scripted", "--calibration", str(cal),
                                 "--faults", "weak-elbow", "--episodes", "2", "--json"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout)
    assert {c["cell"] for c in result["cells"]} == {"nominal", "weak-elbow"}
    # False alarms alone; with a fault too, refused.
    done = subprocess.run(run + ["bench", "--policy", "scripted", "--calibration", str(cal),
                                 "--nominal-only", "--episodes", "2", "--json"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert [c["cell"] for c in json.loads(done.stdout)["cells"]] == ["nominal"]
    done = subprocess.run(run + ["bench", "--policy", "scripted", "--calibration", str(cal),
                                 "--nominal-only", "--faults", "weak-elbow"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "drop --faults" in done.stderr
    assert "Traceback" not in done.stderr
    # A calibration of another preset: a clear error, no traceback.
    done = subprocess.run(run + ["bench", "--policy", "scripted", "--config", "default",
                                 "--calibration", str(cal), "--episodes", "1"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "calibrated for preset 'learn'" in done.stderr


# ----------------------------------------------------------------------------- the closed loop
@pytest.fixture(scope="module")
def adapted_library(tmp_path_factory):
    """The shipped two-agent policy adapted 300 steps under weak-elbow (agent A trained, B
    frozen; SAC updates start once its fresh buffer holds a batch of 256), its library and a
    calibration of it."""
    from pathlib import Path

    from modbot.faults.adapt import adapt
    from modbot.faults.respond import build_library
    from modbot.train.policy import policy_from_run

    root = tmp_path_factory.mktemp("loop")
    parent = Path(__file__).resolve().parents[1] / "modbot" / "examples" / "grasp-two-sac"
    adapt(parent, "weak-elbow", 300, out=root / "adapted", progress=False, evaluate_every=300,
          eval_episodes=1)
    build_library([root / "adapted"], root / "lib" / "library.json")
    cal = calibrate(policy_from_run(parent), episodes=3, progress=False)
    save_calibration(cal, root / "cal.json")
    return parent, root


def test_closed_loop_switches_only_the_diagnosed_agent(adapted_library):
    from modbot.faults.respond import evaluate_response

    parent, root = adapted_library
    lib, cal = root / "lib" / "library.json", root / "cal.json"
    runs = {r: evaluate_response(parent, "weak-elbow", r, 2, 50, lib, cal, progress=False)
            for r in ("none", "oracle", "diagnosed")}
    assert runs["none"]["switched_episodes"] == 0
    for r in ("oracle", "diagnosed"):
        assert runs[r]["switched_episodes"] == 2 and not runs[r]["warnings"]
        for e in runs[r]["episodes"]:
            assert e["response"]["joint"] == "panda_joint4"
            assert e["response"]["entry"] == "../adapted"
    assert [e["response"]["step"] for e in runs["oracle"]["episodes"]] == [0, 0]
    # The diagnosis needs one step of the fault to see it (k = 0.25 removes tens of N·m).
    assert all(1 <= e["response"]["step"] <= 3 for e in runs["diagnosed"]["episodes"])


def test_the_late_oracle_switches_one_control_step_after_the_onset(adapted_library):
    """`oracle-late`: the injected identity, at the first step a detector could act on it
    (the step after the first one the fault acts in), from the start and mid-episode."""
    from modbot.faults.respond import evaluate_response

    parent, root = adapted_library
    lib = root / "lib" / "library.json"
    for faults, onset in (("weak-elbow", 0), ("weak-elbow-mid", 50)):
        late = evaluate_response(parent, faults, "oracle-late", 2, 50, lib, progress=False)
        oracle = evaluate_response(parent, faults, "oracle", 2, 50, lib, progress=False)
        assert [e["response"]["step"] for e in oracle["episodes"]] == [onset, onset]
        assert [e["response"]["step"] for e in late["episodes"]] == [onset + 1, onset + 1]
        assert all(e["response"]["entry"] == "../adapted" for e in late["episodes"])


def test_closed_loop_acts_with_the_adapted_agent_and_keeps_the_other(adapted_library):
    from modbot.faults.respond import RespondingPolicy, load_library
    from modbot.faults.scenario import load_scenario
    from modbot.train.policy import policy_from_run

    parent, root = adapted_library
    reference, policy = policy_from_run(parent), policy_from_run(parent)
    env = FaultInjector(policy.env, load_scenario("weak-elbow", policy.env), seed=0)
    responder = RespondingPolicy(policy, parent, "oracle", env, load_library(
        root / "lib" / "library.json"))
    loop = responder.policy()
    obs, _ = env.reset(seed=4)
    loop.reset(4)
    reference.reset(4)
    a_idx, b_idx = policy.groups["A"], policy.groups["B"]
    differs = 0
    for step in range(20):
        action = loop.act(obs, step)
        expected = reference.act(obs, step)  # the parent alone, fed the executed action
        reference.system.previous_action = action.copy()
        np.testing.assert_allclose(action[b_idx], expected[b_idx], atol=1e-6)  # B: the parent's
        differs += np.abs(action[a_idx] - expected[a_idx]).max() > 1e-4  # A: the adapted one's
        obs, *_ = env.step(action)
    assert differs >= 15


def test_closed_loop_without_an_entry_falls_back_and_bad_libraries_are_refused(
        adapted_library, tmp_path):
    from modbot.faults.respond import evaluate_response

    parent, root = adapted_library
    lib = root / "lib" / "library.json"
    run = evaluate_response(parent, "weak-joint3", "oracle", 1, 0, lib, progress=False)
    assert run["switched_episodes"] == 0
    assert run["warnings"] and "no library entry for weak at panda_joint3" in run["warnings"][0]
    bad = tmp_path / "library.json"
    for text, message in (("not json", "not a readable"), ('{"format": "x"}', "policy library"),
                          ('{"format": "modbot-policy-library/1", "entries": [{"run": 3}]}',
                           "entries")):
        bad.write_text(text)
        with pytest.raises(UserError, match=message):
            evaluate_response(parent, "weak-elbow", "oracle", 1, 0, bad, progress=False)
    with pytest.raises(UserError, match="needs --calibration"):
        evaluate_response(parent, "weak-elbow", "diagnosed", 1, 0, lib, progress=False)


def test_a_sweep_runs_the_closed_loop_on_the_episodes_evaluate_does(adapted_library, tmp_path):
    """`faults sweep --respond`: each response's rows beside the plain run's in one folder, on
    the same seeded episodes as `modbot evaluate --respond` (episode for episode)."""
    import yaml

    from modbot.faults.respond import evaluate_response
    from modbot.faults.sweep import load_sweep
    from modbot.study.sweep import run_sweep

    parent, root = adapted_library
    lib, cal = root / "lib" / "library.json", root / "cal.json"
    grid = tmp_path / "elbow.yaml"
    grid.write_text(yaml.safe_dump({
        "name": "elbow", "preset": "learn", "episodes": 2, "seed": 50,
        "cells": [{"type": "weak_motor", "joints": ["panda_joint4"], "param": "scale",
                   "values": [0.25]}]}))
    spec, _ = load_sweep(str(grid))
    out = tmp_path / "sweep"
    rows = {}
    for response in ("none", "oracle", "diagnosed"):
        for row in run_sweep(spec, [str(parent)], out, progress=False, respond=response,
                             library=str(lib), calibration=str(cal)):
            rows[(response, row["key"])] = row
    cell = "weak_motor scale=0.25 @ panda_joint4"
    assert rows[("oracle", cell)]["policy"].endswith("(oracle)")
    assert rows[("none", cell)]["switched_episodes"] is None
    assert rows[("oracle", cell)]["switched_episodes"] == 2
    assert rows[("oracle", "nominal")]["switched_episodes"] == 0  # no fault, no switch
    for response in ("oracle", "diagnosed"):
        direct = evaluate_response(parent, "weak-elbow", response, 2, 50, lib, cal,
                                   progress=False)
        assert rows[(response, cell)]["episode_success"] == [
            bool(e["success"]) for e in direct["episodes"]]
    with pytest.raises(UserError, match="needs --calibration"):
        run_sweep(spec, [str(parent)], tmp_path / "other", progress=False,
                  respond="diagnosed", library=str(lib))


def test_the_residual_is_an_optional_observation_and_needs_the_observer():
    plain = make_env("learn").unwrapped
    env = make_env(load_env_spec("learn", {"observation": {"extras": ["residual"]}})).unwrapped
    assert env.observation_space.shape[0] == plain.observation_space.shape[0] + env.n_arm
    layout = {s.name: s for s in env.observation_slices}
    assert layout["residual"].unit == "N·m" and layout["residual"].size == env.n_arm
    obs, _ = env.reset(seed=0)
    assert not obs[layout["residual"].as_slice()].any()  # zero at the start of an episode
    for _ in range(5):
        obs, _, _, _, info = env.step(np.full(8, 0.3))
        np.testing.assert_array_equal(obs[layout["residual"].as_slice()], info["residual"])
    with pytest.raises(UserError, match="needs the momentum observer"):
        load_env_spec("learn", {"observation": {"extras": ["residual"]},
                                "controller": {"observer": {"enabled": False}}})


def test_a_trace_shows_the_thresholds_and_the_detection(scripted_calibration, tmp_path):
    from modbot.faults.evaluate import record_under_faults
    from modbot.viz.rerun_trace import read_series, read_text_log

    policy, cal, path = scripted_calibration
    out = tmp_path / "t.rrd"
    record_under_faults(policy, out, "weak-elbow", episodes=1, seed=2, calibration=str(path))
    _, residual = read_series(out, "agents/scripted/residual")
    _, high = read_series(out, "agents/scripted/threshold")
    _, low = read_series(out, "agents/scripted/neg_threshold")
    high, low = np.array(high), np.array(low)
    assert high.shape == np.array(residual).shape == (100, 7)
    np.testing.assert_array_equal(low, -high)
    # Each step's regime's: gripper open far above the table, near it, or closed.
    assert set(np.round(high[:, 3], 4)) <= {round(cal.thresholds_far[3], 4),
                                             round(cal.thresholds_free[3], 4),
                                             round(cal.thresholds_holding[3], 4)}
    log = [text for _, text in read_text_log(out)]
    assert any(t.startswith("diagnosis: weak fault at panda_joint4") for t in log), log
    _, detected = read_series(out, "faults/detected")
    detected = np.array(detected)[:, 0]
    first = int(np.argmax(detected))
    assert detected[first:].all() and not detected[:first].any() and first <= 3
    # Where the residual crosses: |r| of joint 4 passes its threshold by the detection.
    assert np.abs(np.array(residual)[first, 3]) > high[first, 3]


def test_tradeoff_rescales_thresholds_and_plots(scripted_calibration, tmp_path):
    from modbot.faults.diagnosis_bench import plot_tradeoff, tradeoff, with_margin

    policy, cal, _ = scripted_calibration
    low, high = with_margin(cal, 0.0), with_margin(cal, 2.0)
    # Every per-joint threshold list the file holds, weight-if-stopped's (the default) too.
    assert cal.thresholds_lifted_weight is not None
    keys = [k for k, v in cal.model_dump().items()
            if k.startswith(("thresholds_", "persistent_")) and v is not None]
    assert {"thresholds_holding", "thresholds_lifted_weight"} <= set(keys)
    for key in keys:  # a joint with a nominal peak moves with the margin, one at 0 stays 0.2
        for a, b, c in zip(getattr(low, key), getattr(high, key), getattr(cal, key)):
            assert (a < b) if c > 0.2 + 1e-6 else (a == b == c), key
    assert with_margin(cal, cal.margin).thresholds_free == cal.thresholds_free
    cells = [{"name": "nominal", "faults": []}, {"name": "weak", "faults": [
        {"type": "weak_motor", "params": {"joint": "panda_joint4", "scale": 0.5}}]}]
    result = tradeoff(policy, cal, [0.0, 5.0], cells, episodes=2, progress=False)
    assert [p["margin"] for p in result["points"]] == [0.0, 5.0]
    assert all(p["detection_rate"] == 1.0 for p in result["points"])
    plot_tradeoff(result, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000


def test_a_force_at_the_grip_point_is_taken_out_and_a_joint_torque_is_not():
    """The force contact model: any force F at the grip point gives τ = Jᵀ F; projected off
    the column space of Jᵀ it leaves nothing, while a torque on most joints leaves most of
    itself (7 joints, 3 force directions)."""
    from modbot.faults.diagnosis import (LoadDirection, contact_basis, project_off_basis,
                                         seen_residual)

    env = _env()
    env.reset(seed=3)
    load = LoadDirection(env)
    jz = load()
    assert np.allclose(load.linear[2], jz)
    basis = contact_basis(load.linear)
    assert basis.shape == (7, 3) and np.allclose(basis.T @ basis, np.eye(3), atol=1e-9)
    force = load.linear.T @ np.array([3.0, -2.0, 15.0])  # [N·m] from a 15 N push and friction
    assert np.abs(project_off_basis(force, basis)).max() < 1e-9
    assert np.abs(seen_residual(force, jz, load.linear, "free", "force")).max() < 1e-9
    assert np.allclose(seen_residual(force, jz, load.linear, "free", "vertical"), force)
    assert np.allclose(seen_residual(force, jz, load.linear, "far", "force"), force)
    # A unit torque at each joint keeps this much of itself; at this pose the shoulder's
    # (joint 2) is nearly a vertical force at the hand, the rest keep a good part.
    kept = np.array([np.linalg.norm(project_off_basis(np.eye(7)[j], basis)) for j in range(7)])
    assert kept[1] < 0.1 and np.sum(kept > 0.3) >= 5 and kept.mean() > 0.5


def test_the_torsion_model_also_takes_out_a_moment_about_the_vertical_while_holding():
    """force-torsion: while holding near the table, a moment m about the vertical at the hand
    (a pressed cube resisting its turn) puts twistᵀ m on the joints, twist the z row of the
    hand's rotational Jacobian: Pinocchio's row is MuJoCo's (mj_jacBody), and the moment with
    a grip force is taken out there, not in another regime nor by the force model."""
    from modbot.faults.diagnosis import LoadDirection, seen_residual

    env = _env()
    env.reset(seed=3)
    load = LoadDirection(env)
    jz = load()
    jacp, jacr = np.zeros((3, env.model.nv)), np.zeros((3, env.model.nv))
    mujoco.mj_forward(env.model, env.data)
    mujoco.mj_jacBody(env.model, env.data, jacp, jacr, env.model.body(env.robot.tip_link).id)
    assert np.allclose(load.twist, jacr[2, env.index.arm_qvel], atol=1e-9)
    contact = load.linear.T @ np.array([3.0, -2.0, 15.0]) + load.twist * 0.8  # [N·m]
    assert np.abs(seen_residual(contact, jz, load.linear, "holding", "force-torsion",
                                load.twist)).max() < 1e-9
    assert np.abs(seen_residual(contact, jz, load.linear, "holding", "force")).max() > 0.1
    for where in ("free", "lifted"):
        assert np.abs(seen_residual(contact, jz, load.linear, where, "force-torsion",
                                    load.twist)).max() > 0.1
    # a joint's own torque keeps most of itself at the joints off the vertical's reach
    joint4 = np.eye(7)[3]
    assert np.linalg.norm(seen_residual(joint4, jz, load.linear, "holding", "force-torsion",
                                        load.twist)) > 0.3


def test_a_torsion_calibration_round_trips_and_diagnoses(tmp_path):
    """A calibration with the force-torsion contact model keeps its model and early-warning
    scales through its file, and the bench diagnoses with it."""
    policy = scripted_policy("learn")
    cal = calibrate(policy, episodes=2, progress=False, contact="force-torsion")
    save_calibration(cal, tmp_path / "cal.json")
    loaded = load_calibration(tmp_path / "cal.json", policy.env.unwrapped)
    assert loaded.contact == "force-torsion" and loaded.early_scale_holding is not None
    result = bench(policy, loaded, [{"name": "weak", "faults": [
        {"type": "weak_motor", "params": {"joint": "panda_joint4", "scale": 0.25}}]}],
        episodes=2, seed=0, progress=False)
    cell = result["cells"][0]
    assert cell["detection_rate"] == 1.0 and cell["isolation_accuracy"] == 1.0


def test_the_force_contact_model_lowers_a_learned_policys_thresholds_and_finds_mid_episode_faults():
    """The shipped two-agent policy pushes the cube and the table with open fingers: under the
    vertical model its near-table thresholds are tens of N·m and a weak joint 3 from mid-episode
    (while it grasps) is mostly missed; taking out any force at the grip point leaves the
    joints' own faults, with thresholds of a few N·m and no false alarm. (Both without the
    lifted regime, whose thresholds see the fault under either model once the cube is carried:
    tests/test_regimes.py.)"""
    from modbot.train.policy import policy_from_run

    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-two-sac")
    unlifted = {"thresholds_lifted": None, "persistent_lifted": None,
                "force_floor_lifted": None, "early_scale_lifted": None}
    vertical = calibrate(policy, episodes=15, progress=False,
                         contact="vertical").model_copy(update=unlifted)
    force = calibrate(policy, episodes=15, progress=False,
                      contact="force").model_copy(update=unlifted)
    assert force.contact == "force" and vertical.contact == "vertical"
    assert max(force.thresholds_free) < 0.25 * max(vertical.thresholds_free)
    assert max(force.thresholds_holding) < 0.5 * max(vertical.thresholds_holding)
    assert force.thresholds_far == vertical.thresholds_far  # far from the table: r as it is
    cells = [{"name": "nominal", "faults": []},
             {"name": "weak3-mid", "faults": [{"type": "weak_motor", "onset_step": 50,
                                               "params": {"joint": "panda_joint3",
                                                          "scale": 0.5}}]}]
    with_force = bench(policy, force, cells, episodes=6, seed=0, progress=False)["cells"]
    with_vertical = bench(policy, vertical, cells, episodes=6, seed=0, progress=False)["cells"]
    assert with_force[0]["false_alarm_rate"] == 0.0
    assert with_force[1]["detection_rate"] >= 5 / 6
    assert with_force[1]["detection_rate"] > (with_vertical[1]["detection_rate"] or 0.0)
    assert with_force[1]["isolation_accuracy"] >= 4 / 6


def test_a_calibration_file_from_before_the_contact_switch_loads_as_vertical(
        scripted_calibration, tmp_path):
    policy, cal, _ = scripted_calibration
    old = cal.model_dump()
    del old["contact"]
    for key in ("early_scale_free", "early_scale_holding", "early_scale_lifted",
                "thresholds_lifted", "persistent_lifted", "force_floor_lifted", "lifted",
                "thresholds_lifted_weight"):
        del old[key]  # later than the contact switch
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    assert load_calibration(path, policy.env.unwrapped).contact == "vertical"
    path.write_text(json.dumps({**old, "contact": "table"}))
    with pytest.raises(UserError, match="contact"):
        load_calibration(path, policy.env.unwrapped)
    with pytest.raises(UserError,
                       match="'table' is not one of 'force', 'force-torsion', 'vertical'"):
        calibrate(policy, episodes=1, progress=False, contact="table")


def test_bench_compare_prints_the_goal_figures_of_two_files(tmp_path):
    """tools/bench_compare.py on two hand-made bench files: means over the goal cells."""
    def bench_file(name, k_start, k_mid, cls):
        cells = [{"cell": "nominal", "false_alarm_rate": 0.0},
                 {"cell": "weak0.5-panda_joint1-at0", "severity_within_0.1_rate": k_start,
                  "class_accuracy": cls, "isolation_accuracy": 1.0},
                 {"cell": "free-panda_joint2-at50", "severity_within_0.1_rate": k_mid,
                  "class_accuracy": cls, "isolation_accuracy": 0.5},
                 {"cell": "locked-panda_joint2-at0", "class_accuracy": 1.0,
                  "isolation_accuracy": 1.0},
                 {"cell": "weak0.75-panda_joint1-at0", "severity_within_0.1_rate": 0.0}]
        path = tmp_path / name
        path.write_text(json.dumps({"cells": cells, "detection_rate": 0.9,
                                    "isolation_accuracy": 0.8, "false_alarm_rate": 0.0}))
        return path

    old, new = bench_file("old.json", 0.5, 0.25, 0.5), bench_file("new.json", 1.0, 0.75, 1.0)
    tool = Path(__file__).resolve().parents[1] / "tools" / "bench_compare.py"
    out = subprocess.run([sys.executable, str(tool), str(old), str(new)], capture_output=True,
                         text=True, check=True).stdout
    lines = {line.split("  ")[0].strip(): " ".join(line.split()) for line in out.splitlines()}
    assert "50.0 % → 100.0 % (1 cells)" in lines["k within ± 0.1, from the start"]
    assert "37.5 % → 87.5 % (2 cells)" in lines["k within ± 0.1, both"]  # weak 0.75 left out
    assert "66.7 % → 100.0 % (3 cells)" in lines["class right"]  # (0.5 + 0.5 + 1) / 3


def test_the_bench_text_counts_false_alarms_a_percentage_would_round_away():
    """1 of 200 nominal episodes is 0.5 %, which a whole-percent figure prints as 0 %."""
    from modbot.faults.diagnosis_bench import format_bench

    nominal = {"cell": "nominal", "truth": {"kind": "nominal"}, "episodes_n": 200,
               "false_alarm_rate": 0.005}
    text = format_bench({"policy": "p", "episodes_per_cell": 200, "seed": 0,
                         "cells": [nominal], "detection_rate": None,
                         "median_delay_steps": None, "isolation_accuracy": None,
                         "false_alarm_rate": 0.005})
    # (the interval is scipy's binomtest(1, 200).proportion_ci(method="wilson"): 0.09-2.8 %)
    assert "false alarms in 1 of 200 nominal episodes (0.5%, Wilson 95 % interval 0.1%-2.8%)" \
        in text
    assert "false alarms in 0.5% of nominal episodes" in text


def test_the_bench_text_says_how_many_false_alarms_fall_in_failed_episodes():
    """A nominal cell counts the episodes the policy failed and the alarms among them (a
    learned policy's alarms come where it presses the held cube on the table and fails)."""
    from modbot.faults.diagnosis_bench import cell_figures, format_bench

    alarm = {"step": 60}
    records = [{"success": False, "diagnosis": alarm}, {"success": False, "diagnosis": None},
               {"success": False, "diagnosis": None}, {"success": True, "diagnosis": alarm}] + \
        [{"success": True, "diagnosis": None}] * 6
    figures = cell_figures(records, {"kind": "nominal"}, 0.04)
    assert figures == {"episodes_n": 10, "false_alarm_rate": 0.2, "failed_n": 3,
                       "false_alarms_in_failed_n": 1}
    nominal = {"cell": "nominal", "truth": {"kind": "nominal"}, **figures}
    text = format_bench({"policy": "p", "episodes_per_cell": 10, "seed": 0,
                         "cells": [nominal], "detection_rate": None,
                         "median_delay_steps": None, "isolation_accuracy": None,
                         "false_alarm_rate": 0.2})
    assert "false alarms in 2 of 10 nominal episodes (20.0%, Wilson 95 % interval " \
        "5.7%-51.0%; 3 failed episodes, 1 of them with an alarm)" in text
    assert "alarmed" not in text  # no per-episode records: no list
    nominal["episodes"] = [{"seed": 7, **records[0]}, {"seed": 8, **records[1]},
                           {"seed": 9, "success": True, "diagnosis": {
                               "step": 81, "fault_class": "weak", "joint": "panda_joint6"}}]
    nominal["episodes"][0]["diagnosis"] = {"step": 60, "fault_class": "payload", "joint": None}
    listed = format_bench({"policy": "p", "episodes_per_cell": 10, "seed": 0,
                           "cells": [nominal], "detection_rate": None,
                           "median_delay_steps": None, "isolation_accuracy": None,
                           "false_alarm_rate": 0.2}).splitlines()
    at = next(i for i, line in enumerate(listed) if "alarmed (seed" in line)
    assert [line.strip() for line in listed[at + 1:at + 3]] == [
        "7: step 60, payload, failed", "9: step 81, weak at panda_joint6, succeeded"]
    del nominal["episodes"]
    nominal.update(failed_n=0, false_alarms_in_failed_n=0)
    assert "interval 5.7%-51.0%; no failed episode)" in format_bench(
        {"policy": "p", "episodes_per_cell": 10, "seed": 0, "cells": [nominal],
         "detection_rate": None, "median_delay_steps": None, "isolation_accuracy": None,
         "false_alarm_rate": 0.2})


def test_a_locks_torque_is_what_it_holds_not_the_contacts_share_nor_a_loops():
    """The benchmark counts a locked joint from the step its lock holds more than 1 N·m: the
    lesser of the lock's own constraint force and the joint's whole constraint torque. In free
    space the two are the same; with the cube held and nothing locked, the joint's constraint
    torque carries the contacts' share (about 1 N·m at the elbow), which counted a lock holding
    nothing as effective; in a loop closed through the grasped cube and the table, the lock's
    own force is internal."""
    from modbot.faults.diagnosis_bench import lock_torque

    env = make_env("learn").unwrapped
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "lock", "faults": [
        {"type": "locked_joint", "params": {"joint": "panda_joint4"}, "onset_step": 0}]}))
    injector.reset(seed=0)
    action = np.zeros(env.action_space.shape)
    action[3] = 1.0  # asked to move: the lock holds it
    injector.step(action)
    others = np.delete(env.data.qfrc_constraint[env.index.arm_qvel], 3)
    assert np.abs(others).max() < 1e-9  # the arm touches nothing
    held = lock_torque(env, "panda_joint4")
    assert held > 1.0
    assert held == pytest.approx(abs(env.data.qfrc_constraint[env.index.arm_qvel[3]]), rel=1e-9)
    injector.close()
    # The scripted expert carrying the cube, nothing locked: no lock torque, though the
    # contacts put torque on the elbow.
    policy = scripted_policy("learn")
    env = policy.env.unwrapped
    seen = []

    def on_step(*_):
        if env.data.ncon and env.last_action[env.n_arm] > 0:  # gripper closed, in contact
            seen.append((lock_torque(env, "panda_joint4"),
                         abs(env.data.qfrc_constraint[env.index.arm_qvel[3]])))

    run_episode(env, policy, 0, on_step=on_step)
    assert seen and all(lock == 0.0 for lock, _ in seen)
    assert max(contacts for _, contacts in seen) > 0.3
    # The hand's rotation (joint 7) locked from the start, the expert grasping the cube on the
    # table: the lock closes a loop through the fingers, the cube and the table, and its own
    # force grows to thousands of N·m that the contacts cancel at the joint.
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "lock7", "faults": [
        {"type": "locked_joint", "params": {"joint": "panda_joint7"}, "onset_step": 0}]}))
    loop = []

    def in_loop(*_):
        data, eq = env.data, env.model.equality("lock_panda_joint7").id
        rows = (data.efc_type[:data.nefc] == mujoco.mjtConstraint.mjCNSTR_EQUALITY) & \
            (data.efc_id[:data.nefc] == eq)
        own = float(np.abs(data.efc_force[:data.nefc][rows]).sum())
        if own > 100.0:
            loop.append(lock_torque(env, "panda_joint7"))

    for seed in (9, 11, 12, 14):
        run_episode(injector, policy, seed, on_step=in_loop)
    injector.close()
    assert loop and max(loop) < 1.0, loop
