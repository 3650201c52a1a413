"""Early-warning thresholds (docs/diagnosis.md §2): under the force contact model a nominal
residual that is large comes with a large grip force, so a threshold that grows with the force
detects a fault sooner while the hand barely touches. Checked on the shipped two-agent policy
with a calibration made here; the expected orderings follow from the thresholds' definition
(early ≤ fixed), not from the diagnoser's output."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from modbot.errors import UserError
from modbot.eval.rollout import run_episode
from modbot.faults.contact import EARLY_FORCE_FLOOR, early_thresholds
from modbot.faults.diagnosis import Diagnoser, load_calibration, save_calibration
from modbot.faults.diagnosis_bench import calibrate
from modbot.faults.scenario import FaultInjector
from modbot.spec.faults import FaultScenario
from modbot.train.policy import policy_from_run

EXAMPLE = Path(__file__).resolve().parents[1] / "modbot" / "examples" / "grasp-two-sac"


@pytest.fixture(scope="module")
def two_sac():
    policy = policy_from_run(EXAMPLE)
    return policy, calibrate(policy, episodes=15, progress=False, contact="force")


def test_the_early_threshold_grows_with_the_grip_force_from_its_floor():
    scale = np.array([0.02, 0.1])
    low = early_thresholds(scale, 0.0, 0.5)
    assert np.allclose(low, 1.5 * scale * EARLY_FORCE_FLOOR + 0.2)
    assert np.allclose(early_thresholds(scale, EARLY_FORCE_FLOOR / 2, 0.5), low)
    assert np.allclose(early_thresholds(scale, 40.0, 0.5), 1.5 * scale * 40 + 0.2)


def test_a_force_calibration_records_early_scales_and_a_vertical_one_does_not(two_sac, tmp_path):
    policy, force = two_sac
    env = policy.env.unwrapped
    assert len(force.early_scale_holding) == env.n_arm
    assert min(force.early_scale_holding) >= 0 and max(force.early_scale_holding) > 0
    # Below the floor force the early thresholds sit under the fixed ones somewhere.
    assert np.any(early_thresholds(np.array(force.early_scale_holding), 0.0, force.margin)
                  < np.array(force.thresholds_holding))
    vertical = calibrate(policy, episodes=2, progress=False, contact="vertical")
    assert vertical.early_scale_free is None and vertical.early_scale_holding is None
    # A file whose early scales do not fit is refused, naming the key.
    bad = vertical.model_copy(update={"early_scale_free": [0.1] * env.n_arm})
    save_calibration(bad, tmp_path / "bad.json")
    with pytest.raises(UserError, match="early_scale_free.*'force' contact model"):
        load_calibration(tmp_path / "bad.json", env)
    data = json.loads(json.dumps(force.model_dump()))
    data["early_scale_holding"] = [0.1, -1.0]
    (tmp_path / "short.json").write_text(json.dumps(data))
    with pytest.raises(UserError, match="early_scale_holding.*finite scales"):
        load_calibration(tmp_path / "short.json", env)


def _detections(policy, calibration, fault, seeds):
    env = policy.env.unwrapped
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "t", "faults": [fault]}))
    steps = []
    for seed in seeds:
        diagnoser = Diagnoser(env, calibration, policy.groups)
        diagnoser.reset()
        run_episode(injector, policy, seed, on_step=lambda *_: diagnoser.update())
        d = diagnoser.outcome()
        steps.append(None if d is None else d.step)
    injector.close()
    return steps


def test_early_warning_detects_a_mid_episode_fault_no_later_and_sometimes_sooner(two_sac):
    """A weak joint 3 from step 50, while the policy holds the cube: with the early thresholds
    the detection step is never later than with the fixed ones alone (they are the lower of
    the two), never before the onset, and sooner in some episodes. (Near the table: without
    the lifted regime, whose thresholds see this fault at once once the cube is carried.)"""
    policy, calibration = two_sac
    calibration = calibration.model_copy(update={
        "thresholds_lifted": None, "persistent_lifted": None, "force_floor_lifted": None,
        "early_scale_lifted": None})
    fixed_only = calibration.model_copy(update={"early_scale_free": None,
                                                "early_scale_holding": None})
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint3", "scale": 0.5},
             "onset_step": 50}
    seeds = range(6)
    early = _detections(policy, calibration, fault, seeds)
    late = _detections(policy, fixed_only, fault, seeds)
    assert all(e is not None for e in early), early
    assert all(e >= 50 for e in early)
    assert all(l is None or e <= l for e, l in zip(early, late)), (early, late)
    assert sum(l is None or e < l for e, l in zip(early, late)) >= 1, (early, late)
