"""The scripted expert proves the task is physically achievable through the action interface."""

from __future__ import annotations

import pytest

from modbot.envs import make_env
from modbot.eval.rollout import simulate


@pytest.mark.parametrize("preset", ["default", "paper"])
def test_scripted_expert_succeeds_in_at_least_9_of_10_episodes(preset):
    result = simulate(make_env(preset), "scripted", episodes=10, seed=0, progress=False)
    successes = sum(e["success"] for e in result["episodes"])
    assert successes >= 9, result["episodes"]


def test_baseline_policies_do_not_succeed():
    """The same success rule rejects doing nothing and acting at random."""
    for policy in ("zero", "random"):
        result = simulate(make_env("default"), policy, episodes=3, seed=0, progress=False)
        assert result["success_rate"] == 0.0


def test_the_expert_on_a_task_it_cannot_do_is_a_clear_refusal():
    import subprocess
    import sys

    for command in (["simulate", "--policy", "scripted", "--config", "reach"],
                    ["evaluate", "--policy", "scripted", "--config", "reach", "--episodes", "1"]):
        proc = subprocess.run([sys.executable, "-m", "modbot.cli.main", *command],
                              capture_output=True, text=True, timeout=300)
        assert proc.returncode != 0 and "Traceback" not in proc.stderr
        assert "solves the grasp_lift task, not 'reach'" in proc.stderr
