"""CLI contracts (stable: later tools rely on them) and user errors, through real processes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

MODBOT = [sys.executable, "-m", "modbot.cli.main"]


def run(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    proc = subprocess.run([*MODBOT, *args], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "PYTHONUNBUFFERED": "1"})
    if check:
        assert proc.returncode == 0, proc.stderr
    return proc


def run_json(*args: str) -> dict:
    proc = run(*args, "--json")
    return json.loads(proc.stdout)  # exactly one JSON object on stdout


def test_console_script_is_installed():
    exe = shutil.which("modbot", path=os.path.dirname(sys.executable))
    assert exe is not None
    proc = subprocess.run([exe, "--help"], capture_output=True, text=True)
    assert proc.returncode == 0 and "simulate" in proc.stdout


def test_robot_show_contract():
    r = run_json("robot", "show")
    assert r["name"] == "panda"
    assert {"name", "type", "lower", "upper", "velocity", "effort"} <= set(r["joints"][0])
    assert r["arm_joints"] == [f"panda_joint{i}" for i in range(1, 8)]
    assert r["gripper_joints"] == ["panda_finger_joint1", "panda_finger_joint2"]
    check = r["dynamics_check"]
    assert check["states"] >= 100
    assert check["max_mass_matrix_error"] <= 1e-8 and check["max_bias_error"] <= 1e-8


def test_robot_show_with_a_user_urdf(data_dir):
    r = run_json("robot", "show", "--urdf", str(data_dir / "two_link.urdf"))
    assert r["arm_joints"] == ["shoulder", "elbow"] and r["gripper_joints"] == []


def test_env_show_contract():
    r = run_json("env", "show", "--config", "paper")
    assert r["preset"] == "paper" and r["observation_dim"] == 46 and r["action_dim"] == 8
    assert r["observation"][0] == {"name": "joint_sin", "start": 0, "stop": 7, "unit": "1"}
    assert r["observation"][-1]["stop"] == 46
    assert [a["name"] for a in r["action"]][-1] == "gripper"


def test_simulate_contract():
    r = run_json("simulate", "--policy", "scripted", "--episodes", "2", "--seed", "5")
    assert [e["seed"] for e in r["episodes"]] == [5, 6]
    assert {"seed", "return", "success", "steps"} <= set(r["episodes"][0])
    assert r["success_rate"] == pytest.approx(sum(e["success"] for e in r["episodes"]) / 2)
    assert r["episodes"][0]["steps"] == 600


def test_bench_env_contract():
    r = run_json("bench", "env", "--rounds", "1", "--breakdown")
    names = [c["name"] for c in r["cases"]]
    assert len(names) == 2 and {c["substeps"] for c in r["cases"]} == {2, 25}
    for case in r["cases"]:
        assert {"name", "substeps", "env_steps_per_s", "physics_steps_per_s", "ratio"} <= set(case)
        # A ratio of two timings: no bound on it here (a busy shared host can push one round of
        # it either way); the benchmark scripts report it. The contract is the keys and values.
        assert case["ratio"] > 0 and np.isfinite(case["ratio"]) and case["env_steps_per_s"] > 0
    assert r["reset_ms"] > 0
    # The breakdown: each part timed on its own; the physics grows with the substeps (12.5
    # times as many mj_step calls), the observation and reward terms do not depend on them.
    parts = {c["substeps"]: c["breakdown_us"] for c in r["cases"]}
    for b in parts.values():
        assert set(b) == {"physics", "controller", "observation", "reward", "rest", "env_step"}
        assert min(b["physics"], b["observation"], b["reward"]) > 0
    assert parts[25]["physics"] > 3 * parts[2]["physics"]


def _assert_user_error(proc, *fragments):
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    for fragment in fragments:
        assert fragment in proc.stderr, proc.stderr


def test_missing_urdf(tmp_path):
    missing = tmp_path / "none.urdf"
    _assert_user_error(run("robot", "show", "--urdf", str(missing), check=False), str(missing))


def test_malformed_urdf(tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text("<robot name='x'><link name='a'>")
    _assert_user_error(run("robot", "show", "--urdf", str(path), check=False), str(path),
                       "not a valid XML")


def test_urdf_without_serial_chain(data_dir):
    path = str(data_dir / "branching.urdf")
    _assert_user_error(run("robot", "show", "--urdf", path, check=False), path,
                       "no serial chain", "arm_joints")


def test_mistyped_yaml_key(tmp_path):
    path = tmp_path / "preset.yaml"
    path.write_text("task: grasp_lift\ntiming:\n  substep: 4\n")
    _assert_user_error(run("env", "show", "--config", str(path), check=False), str(path),
                       "timing.substep", "Did you mean 'substeps'")


def test_bad_yaml_value(tmp_path):
    path = tmp_path / "preset.yaml"
    path.write_text("controller:\n  law: pid\n")
    _assert_user_error(run("env", "show", "--config", str(path), check=False), str(path),
                       "controller.law", "computed_torque", "paper_code")


def test_unknown_preset_name():
    _assert_user_error(run("env", "show", "--config", "papr", check=False),
                       "Did you mean 'paper'")


def test_invalid_yaml_syntax(tmp_path):
    path = tmp_path / "preset.yaml"
    path.write_text("timing: [1, 2\n")
    _assert_user_error(run("env", "show", "--config", str(path), check=False), str(path),
                       "not valid YAML")


def test_bad_flag_exits_non_zero_without_traceback():
    proc = run("simulate", "--policy", "genius", check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr and "scripted" in proc.stderr


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "reach"
    exp = os.path.join(os.path.dirname(__file__), "..", "scenarios", "experiments",
                       "reach-two-sac.yaml")
    r = run_json("train", exp, "--steps", "600", "--out", str(out))
    assert r["steps"] == 600 and r["run_dir"] == str(out)
    return out


def test_evaluate_contract(tiny_run):
    r = run_json("evaluate", str(tiny_run), "--episodes", "3", "--seed", "7")
    assert {"success_rate", "success_ci95", "mean_return", "episodes", "agents"} <= set(r)
    assert [e["seed"] for e in r["episodes"]] == [7, 8, 9]
    low, high = r["success_ci95"]
    assert 0.0 <= low <= r["success_rate"] <= high <= 1.0
    assert set(r["agents"]) == {"A", "B"}


def test_plot_writes_a_png(tiny_run, tmp_path):
    out = tmp_path / "curves.png"
    r = run_json("plot", str(tiny_run), "--out", str(out))
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert r["experiments"] == {"reach-two-sac": 1}


def test_train_refuses_to_overwrite_a_run(tiny_run):
    exp = os.path.join(os.path.dirname(__file__), "..", "scenarios", "experiments",
                       "reach-two-sac.yaml")
    _assert_user_error(run("train", exp, "--steps", "600", "--out", str(tiny_run), check=False),
                       "already holds a run", "--resume")


def test_bad_experiment_file(tmp_path):
    path = tmp_path / "exp.yaml"
    path.write_text("name: x\npartition: two-sac\ntrain: {stepz: 10}\n")
    _assert_user_error(run("train", str(path), check=False), str(path), "train.stepz",
                       "Did you mean 'steps'")


def test_evaluate_a_folder_that_is_not_a_run(tmp_path):
    _assert_user_error(run("evaluate", str(tmp_path), check=False), "not a modbot run folder")


def test_faults_compare_of_a_folder_that_is_not_a_sweep(tmp_path):
    _assert_user_error(run("faults", "compare", str(tmp_path), "--a", "x", "--b", "y",
                           check=False), "has no cells.jsonl")


def test_a_benchmark_command_takes_its_own_flags_and_refuses_bad_ones():
    # `modbot bench NAME` hands the rest to the benchmark's own parser (modbot/bench/).
    ok = run("bench", "updates", "--help")
    assert ok.stdout.startswith("usage: modbot bench updates") and "--layer-norm" in ok.stdout
    bad = run("bench", "updates", "--agents", "9", check=False)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr and "Traceback" not in bad.stderr


@pytest.mark.parametrize("seed", ["-1", "4294967296", "x"])
def test_seed_flags_outside_0_to_2_32_are_usage_errors(seed):
    for command in (["simulate", "--policy", "zero"], ["demo"]):
        proc = run(*command, "--seed", seed, check=False)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr
        assert "--seed" in proc.stderr


@pytest.mark.parametrize("args", [
    ["robot", "show", "--states", "0"], ["bench", "env", "--rounds", "0"],
    ["simulate", "--policy", "zero", "--episodes", "-2"], ["demo", "--episodes", "0"],
    ["faults", "sweep", "--policy", "scripted", "--workers", "0", "--out", "x"],
    ["simulate", "--policy", "zero", "--episodes", "1000000000000"],
])
def test_count_flags_take_1_to_a_billion(args):
    proc = run(*args, check=False)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "must be from 1 to" in proc.stderr


@pytest.mark.parametrize("command", [
    ["train", "reach-two-sac", "--steps", "10"],
    ["faults", "sweep", "--policy", "scripted", "--sweep", "bench"],
    ["study", "run", "smoke"],
    ["demo"],
])
def test_an_output_folder_that_is_a_plain_file_is_a_user_error(command, tmp_path):
    """Issue 27, class 4: `--out` naming an existing plain file gave a FileExistsError
    traceback; every command now says which path, in one line, and changes nothing."""
    taken = tmp_path / "taken"
    taken.write_text("mine\n")
    _assert_user_error(run(*command, "--out", str(taken), check=False), str(taken))
    assert taken.read_text() == "mine\n"


@pytest.mark.parametrize("command, kind", [
    (["diagnose", "calibrate", "--policy", "scripted"], "file"),
    (["diagnose", "bench", "--policy", "scripted", "--calibration", "c.json"], "file"),
    (["diagnose", "tradeoff", "--policy", "scripted", "--calibration", "c.json"], "folder"),
    (["diagnose", "library", "a"], "file"),
    (["record", "--policy", "scripted"], "file"),
    (["faults", "compare", "s", "--a", "a", "--b", "b"], "file"),
    (["plot", "a"], "file"),
])
def test_an_output_file_that_is_a_folder_is_refused_before_any_work(command, kind, tmp_path,
                                                                     capsys):
    """A file output naming a folder was found at the write, after the work (a calibration's
    50 episodes), and named the temporary file; a folder output naming a file, likewise. Now
    the flag is refused as it is parsed, naming the path."""
    from modbot.cli.main import main

    target = tmp_path / "taken"
    if kind == "file":
        target.mkdir()
    else:
        target.write_text("mine\n")
    with pytest.raises(SystemExit) as exit_:
        main([*command, "--out", str(target)])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert f"{target} is a {'folder' if kind == 'file' else 'file'}" in err


@pytest.mark.parametrize("old, new, fragment", [
    ('<origin xyz="0.5 0 0"', '<origin xyz="nan 0 0"', "origin xyz: expected 3 finite numbers"),
    ('effort="50.0"', 'effort="lots"', "limit effort: expected 1 numbers"),
    ('<mass value="2.0"', '<mass value="inf"', "mass: expected 1 finite numbers"),
])
def test_a_urdf_with_a_non_number_is_a_user_error_naming_the_file(data_dir, tmp_path, old, new,
                                                                   fragment):
    """Issue 27, classes 6-7: a NaN origin reached Pinocchio (its ValueError, a traceback), and
    the messages of links' and joints' numbers did not name the file."""
    text = (data_dir / "two_link.urdf").read_text()
    assert old in text
    path = tmp_path / "bad.urdf"
    path.write_text(text.replace(old, new, 1))
    _assert_user_error(run("robot", "show", "--urdf", str(path), check=False), str(path),
                       fragment)


def test_resume_below_the_checkpoint_and_the_expert_on_reach_are_user_errors(tiny_run):
    exp = os.path.join(os.path.dirname(__file__), "..", "scenarios", "experiments",
                       "reach-two-sac.yaml")
    _assert_user_error(run("train", exp, "--steps", "100", "--out", str(tiny_run), "--resume",
                           check=False), "--steps 100 is below the 600 steps")
    _assert_user_error(run("bench", "env", "--config", "reach", check=False),
                       "the scripted expert solves the grasp_lift task, not 'reach'")


def test_a_section_given_as_a_list_is_refused_even_beside_a_flag(tmp_path):
    """Issue 27, class 7: `train: []` was replaced by the `--steps` override's mapping and
    trained; now the file's value is kept and refused."""
    path = tmp_path / "e.yaml"
    path.write_text("name: x\npartition: two-sac\ntrain: []\n")
    _assert_user_error(run("train", str(path), "--steps", "10", "--out", str(tmp_path / "o"),
                           check=False), str(path), "key 'train'")


def test_an_unknown_experiment_in_a_study_suggests_nested_names(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text("name: s\nexperiments: [grasp/two-sack]\nseeds: [0]\n")
    _assert_user_error(run("study", "plan", str(path), check=False), "Did you mean 'grasp/two-sac'")


def test_a_bad_experiment_file_is_refused_before_torch_is_imported(tmp_path):
    """Issue 27: `modbot train` validates the YAML first; torch and SB3 (about a second of
    imports) load only for a file that will train."""
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nenv: learn\npartition: two-sac\ntrain: {stepz: 3}\n")
    probe = ("import sys; from modbot.cli.main import main; rc = main(['train', sys.argv[1]]); "
             "print(rc, 'torch' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", probe, str(bad)], capture_output=True,
                          text=True, timeout=120)
    assert proc.stdout.split() == ["2", "False"], proc.stdout + proc.stderr
    assert "train.stepz" in proc.stderr and "steps" in proc.stderr


def test_profile_train_timers_time_the_parts_of_a_real_run(capsys):
    """`modbot bench profile-train --timers`: timers around the parts of a short real training
    run, and MuJoCo's own timers of the evaluation env's last episode, whose mj_step count is
    that episode's control steps × substeps."""
    from modbot.bench.profile_train import main
    from modbot.envs import make_env
    from modbot.spec.experiment import load_experiment_spec

    main(["--experiment", "reach-two-sac", "--steps", "200", "--every", "200", "--timers"])
    out = capsys.readouterr().out
    assert "reach-two-sac: 200 steps in" in out
    parts = {line.split("  ")[1].strip() for line in out.splitlines() if " calls, " in line}
    assert {"control steps (MuJoCo + torque law)", "evaluations"} <= parts
    spec, _ = load_experiment_spec("reach-two-sac")
    env = make_env(spec.env)
    steps = env.unwrapped.episode_steps * env.unwrapped.substeps
    step_line = next(line for line in out.splitlines() if "mjTIMER_STEP " in line)
    assert step_line.split("×")[1].strip() == str(steps)
