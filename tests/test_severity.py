"""A motor's k where the torque law asks more than the drive's limit (modbot.faults.residual's
SeverityFit): the two hypotheses of where the limit acts, by hand, and a weak shoulder of the
scripted expert whose law passes the drive's 87 N·m (docs/diagnosis.md §2)."""

from __future__ import annotations

import numpy as np
import pytest

from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.diagnosis import Diagnoser
from modbot.faults.diagnosis_bench import calibrate
from modbot.faults.residual import SeverityFit
from modbot.faults.scenario import FaultInjector
from modbot.spec.faults import FaultScenario

LIMIT = 87.0  # [N·m]


def _fit(rows):
    fit = SeverityFit()
    fit.start(*rows[0])
    for row in rows[1:]:
        fit.push(*row)
    return fit.k()


def test_below_the_limit_k_is_one_plus_the_fault_torque_over_the_commanded():
    # k = 0.5 at commanded torques of 10, 20, 30 N·m: s = −5, −10, −15
    assert _fit([(-5.0, 10.0, 10.0), (-10.0, 20.0, 20.0), (-15.0, 30.0, 30.0)]) == \
        pytest.approx(0.5, abs=1e-12)
    assert SeverityFit().k() is None  # nothing fitted yet


def test_a_motor_that_scales_the_laws_torque_past_the_limit():
    # The law asks 120, 160, 200 N·m; the drive commands its 87; the motor gives 0.25 × the law.
    law = np.array([120.0, 160.0, 200.0])
    s = 0.25 * law - LIMIT
    rows = [(si, LIMIT, li) for si, li in zip(s, law)]
    assert _fit(rows) == pytest.approx(0.25, abs=1e-12)
    # against the clipped command alone it would have been 1 + Σ s·τ / Σ τ²
    assert 1 + np.sum(s * LIMIT) / (3 * LIMIT ** 2) == pytest.approx(0.46, abs=0.01)


def test_one_step_fits_both_hypotheses_exactly_and_keeps_the_clipped_ones_k():
    # 0.25 × 200 against a command of 87 and a law of 200: one step cannot tell them apart
    assert _fit([(0.25 * 200.0 - LIMIT, LIMIT, 200.0)]) == pytest.approx(50.0 / LIMIT)


def test_a_motor_that_scales_the_clipped_command():
    # The motor gives 0.25 × the drive's 87 whatever the law asks: the clipped fit explains it.
    law = np.array([120.0, 160.0, 200.0])
    rows = [(0.25 * LIMIT - LIMIT, LIMIT, li) for li in law]
    assert _fit(rows) == pytest.approx(0.25, abs=1e-12)


def test_a_weak_shoulder_whose_law_passes_the_drives_limit_is_estimated_at_its_k():
    """The scripted expert with the shoulder at k = 0.25 from the start: the arm sags, the law
    asks up to about 200 N·m of the drive's 87 within a few control steps, and the motor map
    scales that (the clipped fit alone said 0.29-0.30)."""
    policy = scripted_policy("learn")
    env = policy.env.unwrapped
    calibration = calibrate(policy, episodes=3, progress=False)
    j = env.robot.arm_joints.index("panda_joint2")
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "weak-shoulder", "faults": [
        {"type": "weak_motor", "params": {"joint": "panda_joint2", "scale": 0.25}}]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    asked = []

    def on_step(action, reward, info):
        asked.append(abs(float(env.last_commanded_torque[j])))
        diagnoser.update()

    run_episode(faulted, policy, 0, on_step=on_step)
    d = diagnoser.outcome()
    assert max(asked[:8]) > 1.5 * env.controller.effort[j]  # the law passed the limit
    assert d is not None and d.joint == "panda_joint2" and d.fault_class == "weak"
    assert d.severity == pytest.approx(0.25, abs=0.02)
