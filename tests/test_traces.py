"""Rerun traces written to a temporary folder and read back with Rerun's own reader, and the
demo end to end."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from modbot.eval.rollout import scripted_policy
from modbot.faults.evaluate import record_under_faults
from modbot.train.policy import policy_from_run as run_policy
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.viz.record import record
from modbot.viz.rerun_trace import read_series, read_text_log


def _reference(policy, faults, seed):
    """The same seeded episode without recording: joint angles at each step."""
    from modbot.faults.scenario import FaultInjector, load_scenario

    env = FaultInjector(policy.env, load_scenario(faults, policy.env), seed=seed)
    obs, _ = env.reset(seed=seed)
    policy.reset(seed)
    q = []
    for step in range(policy.env.episode_steps):
        obs, *_ = env.step(policy.act(obs, step))
        q.append(policy.env.data.qpos[policy.env.index.arm_qpos].copy())
    env.close()
    return np.array(q)


def test_joint_angles_and_fault_onset_are_in_the_trace(tmp_path):
    policy = scripted_policy("default")
    out = tmp_path / "trace.rrd"
    result = record_under_faults(policy, out, faults="locked-wrist-early", episodes=1, seed=3)
    assert out.is_file() and result["episodes"][0]["steps"] == 600
    steps, q = read_series(out, "agents/scripted/q")  # one column per joint
    assert steps == list(range(1, 601))
    q_ref = _reference(policy, "locked-wrist-early", 3)
    np.testing.assert_allclose(np.array(q), q_ref)  # logged at step t = the env's at step t
    log = read_text_log(out)
    assert (10, "fault locked_joint: onset at step 10") in log
    # Commanded against applied torque, per joint, and the reward terms are there too.
    _, tau_cmd = read_series(out, "agents/scripted/tau_cmd")
    _, tau_app = read_series(out, "agents/scripted/tau_applied")
    assert np.array(tau_cmd).shape == np.array(tau_app).shape == (600, 7)
    # The momentum observer's residual: ~0 in free motion before the onset, the lock's
    # constraint torque on joint 6 after it.
    _, residual = read_series(out, "agents/scripted/residual")
    residual = np.array(residual)
    assert residual.shape == (600, 7)
    assert np.abs(residual[:9]).max() < 0.05 and np.abs(residual[11:60, 5]).max() > 1.0
    _, success = read_series(out, "task/success")
    assert success[-1] == [float(result["episodes"][0]["success"])]
    _, terms = read_series(out, "task/terms")
    _, reward = read_series(out, "task/reward")
    np.testing.assert_allclose(np.sum(terms, axis=1), np.array(reward)[:, 0])


def test_trace_groups_series_by_agent(tmp_path):
    policy = run_policy(str(PACKAGE_EXAMPLES / "reach-two-sac"))
    out = tmp_path / "agents.rrd"
    record(policy, out, episodes=2, seed=0)
    steps, a = read_series(out, "agents/A/action")
    _, b = read_series(out, "agents/B/action")
    assert np.array(a).shape == (2 * policy.env.episode_steps, 4)  # joints 1-4
    assert np.array(b).shape == (2 * policy.env.episode_steps, 4)  # joints 5-7 + gripper
    assert steps[policy.env.episode_steps] == policy.env.episode_steps + 2  # 2nd episode follows


def test_bad_out_path(tmp_path):
    from modbot.errors import UserError

    with pytest.raises(UserError, match=".rrd"):
        record(scripted_policy(), tmp_path / "trace.txt")


def test_demo_end_to_end(tmp_path):
    # 10 episodes: at 2 the plot never met a 0 % condition, whose error bar once came out
    # negative by rounding and crashed the README's command (the expert under the swapped
    # wrist succeeds in none).
    proc = subprocess.run([sys.executable, "-m", "modbot.cli.main", "demo", "--episodes", "10",
                           "--out", str(tmp_path), "--json"], capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout)
    conditions = {(row["policy"].split(" (")[0], row["condition"]) for row in r["rows"]}
    policies = ("decentralized", "centralized", "scripted expert")
    faults = ("nominal", "weak-joint3", "locked-wrist-early", "swapped-wrist")
    assert conditions == {(p, c) for p in policies for c in faults}
    assert {row["preset"] for row in r["rows"]} == {"learn"}  # all on the same task
    for trace in r["traces"].values():
        assert Path(trace).stat().st_size > 0
    assert set(r["traces"]) == {"decentralized", "centralized", "expert"}
    assert Path(r["plot"]).read_bytes()[:4] == b"\x89PNG"
    # The shipped learned policies do lift the cube nominally (the seeded episodes are fixed).
    nominal = {row["policy"].split(" (")[0]: row["success_rate"] for row in r["rows"]
               if row["condition"] == "nominal"}
    assert nominal["decentralized"] > 0 and nominal["scripted expert"] == 1.0


def test_traces_from_training_and_from_sweep_cells(tmp_path):
    from modbot.faults.sweep import load_sweep
    from modbot.study.sweep import run_sweep
    from modbot.spec.base import SCENARIOS_DIR
    from modbot.spec.experiment import load_experiment_spec
    from modbot.train.trainer import Trainer

    spec, _ = load_experiment_spec(str(SCENARIOS_DIR / "experiments" / "reach-two-sac.yaml"),
                                   {"train": {"steps": 80, "trace_every_episodes": 1},
                                    "evaluation": {"every": 80, "episodes": 1}})
    Trainer(spec, tmp_path / "run", progress=False).train(80)
    traces = sorted((tmp_path / "run" / "traces").glob("*.rrd"))
    assert [t.name for t in traces] == ["episode_0000001.rrd", "episode_0000002.rrd"]
    steps, _ = read_series(traces[0], "agents/A/q")
    assert len(steps) == 40

    sweep, _ = load_sweep("quick")
    sweep = sweep.model_copy(update={"episodes": 1})
    run_sweep(sweep, ["scripted"], tmp_path / "sweep", progress=False,
              trace_cells=("locked_joint @ panda_joint6",))
    trace = tmp_path / "sweep" / "traces" / "scripted__locked_joint___panda_joint6.rrd"
    assert (0, "fault locked_joint: onset at step 0") in read_text_log(trace)


def test_trace_layout_gives_each_quantity_its_own_panel_per_agent(tmp_path):
    """No panel mixes units: per agent, angles, velocity reference against velocity, commanded
    against applied torque, actions and the fault window are separate time series views."""
    from modbot.viz.rerun_trace import TraceRecorder

    policy = run_policy(str(PACKAGE_EXAMPLES / "grasp-two-sac"))
    recorder = TraceRecorder(policy.env, {"A": [0, 1, 2, 3], "B": [4, 5, 6, 7]},
                             tmp_path / "t.rrd")
    columns = recorder.blueprint().root_container.contents[1:]
    assert len(columns) == 2
    for agent, column in zip("AB", columns):
        views = {view.name: list(view.contents) for view in column.contents}
        assert views[f"{agent}: joint angles [rad]"] == [f"agents/{agent}/q"]
        assert views[f"{agent}: velocity reference vs velocity [rad/s]"] == [
            f"agents/{agent}/qd_ref", f"agents/{agent}/qd"]
        assert views[f"{agent}: torque commanded vs applied [N·m]"] == [
            f"agents/{agent}/tau_cmd", f"agents/{agent}/tau_applied"]
        assert views[f"{agent}: momentum-observer residual [N·m]"] == [
            f"agents/{agent}/residual", f"agents/{agent}/threshold",
            f"agents/{agent}/neg_threshold"]  # ± the diagnosis thresholds, when calibrated
        assert f"{agent}: fault active" in views
    recorder.close()
