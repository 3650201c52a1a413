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


@pytest.fixture(scope="module")
def two_sac():
    """The shipped two-agent policy and a small calibration of its own."""
    from pathlib import Path

    from modbot.train.policy import policy_from_run

    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-two-sac")
    return policy, calibrate(policy, episodes=10, progress=False)


def _severity(policy, calibration, fault, seeds, **settings):
    env = policy.env.unwrapped
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "f", "faults": [fault]}))
    diagnoser = Diagnoser(env, calibration, policy.groups, **settings)
    found = []
    for seed in seeds:
        diagnoser.reset()
        run_episode(faulted, policy, seed, on_step=lambda *_: diagnoser.update())
        d = diagnoser.outcome()
        found.append((d.joint, d.fault_class, d.severity) if d is not None else None)
    faulted.close()
    return found


def test_a_free_wrist_under_a_held_cube_is_free_once_its_fall_is_fitted_whole(two_sac):
    """At step 50 the two-agent policy carries the cube; the free wrist's first control steps
    of fall read k ≈ 0.2 (the cube lags in the grip: docs/diagnosis.md §6), the 12 steps to
    SEVERITY_STEPS k ≈ 0.05, while it stays lifted and keeps moving."""
    policy, calibration = two_sac
    fault = {"type": "free_joint", "params": {"joint": "panda_joint6"}, "onset_step": 50}
    seeds = (0, 1, 2)
    whole = _severity(policy, calibration, fault, seeds)
    first = _severity(policy, calibration, fault, seeds, severity_steps=5)
    assert all(f is not None and f[0] == "panda_joint6" for f in whole + first)
    assert all(f[1] == "free" and abs(f[2]) < 0.1 for f in whole)
    assert np.median([f[2] for f in first]) > 0.12  # what the 5 steps alone gave


def test_a_free_shoulder_that_lands_on_the_table_stops_its_fit_at_the_landing(two_sac):
    """A free shoulder from the start drops the open hand onto the table: the regime changes, its
    steps are left out, and k keeps the fit from before the landing (≈ 0); fitted on through
    the landing it reads 0.3."""
    policy, calibration = two_sac
    fault = {"type": "free_joint", "params": {"joint": "panda_joint2"}}
    seeds = (0, 1, 2)
    stopped = _severity(policy, calibration, fault, seeds)
    through = _severity(policy, calibration, fault, seeds, refine_steps=12)
    assert all(f is not None and f[:2] == ("panda_joint2", "free") and abs(f[2]) < 0.05
               for f in stopped)
    fitted = [f[2] for f in through if f is not None and f[1] in ("free", "weak")]
    assert fitted and np.median(fitted) > 0.15  # (one seed's landing reads a model mismatch)


def test_a_free_elbow_landing_on_its_stop_is_not_fitted_there(two_sac):
    """A free elbow from the start falls onto its range stop at about 2.5 rad/s within 5 control
    steps; r lags the stop's impulse (−10 N·m against the −87 lost), which fitted in put k at
    0.22 (seed 2): the steps at the limit are left out of the fit."""
    from modbot.faults.stall import at_limit

    policy, calibration = two_sac
    env = policy.env.unwrapped
    j = env.robot.arm_joints.index("panda_joint4")
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "f", "faults": [
        {"type": "free_joint", "params": {"joint": "panda_joint4"}}]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    landed = []
    for seed in (0, 1, 2):
        diagnoser.reset()
        steps = []

        def on_step(*_):
            steps.append(at_limit(env, j))
            diagnoser.update()

        run_episode(faulted, policy, seed, on_step=on_step)
        d = diagnoser.outcome()
        assert d is not None and d.joint == "panda_joint4" and d.fault_class == "free"
        assert abs(d.severity) < 0.02
        landed.append(any(steps[:8]))
    faulted.close()
    assert all(landed)


def test_a_free_wrist_fit_outlasts_a_one_step_open_gripper_command():
    """The centralized policy, its wrist free at step 50 under the carried cube, commands its
    gripper open for one control step 7-8 steps into the fall (the regime reads `free`) and
    closed again: that step is left out of k's fit, which goes on (k ≈ 0.2 had it ended
    there, and a free wrist read as weak)."""
    from pathlib import Path

    from modbot.train.policy import policy_from_run

    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-centralized-sac")
    calibration = calibrate(policy, episodes=10, progress=False)
    env = policy.env.unwrapped
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "f", "faults": [
        {"type": "free_joint", "params": {"joint": "panda_joint6"}, "onset_step": 50}]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    for seed in (2, 7, 13):
        diagnoser.reset()
        opened = []

        def on_step(*_):
            diagnoser.update()
            opened.append(env.last_action[env.n_arm] <= 0.0)  # the gripper commanded open

        run_episode(faulted, policy, seed, on_step=on_step)
        d = diagnoser.outcome()
        assert d is not None and d.joint == "panda_joint6" and d.step == 50
        assert any(opened[51:60]) and not all(opened[51:62])  # opened, then closed again
        assert d.fault_class == "free" and abs(d.severity) < 0.1
    faulted.close()


def test_a_wrist_detected_at_its_first_half_newton_metre_is_fitted_until_its_fault_is_large():
    """The centralized policy's wrist at k = 0.25 from step 50: its deficit stays under 1 N·m
    for over 10 steps after the detection, where the grasp's own moments at the fingers bias
    the fit (k 0.39-0.40 over SEVERITY_STEPS for these seeds); k goes on being fitted until the
    fault has given refine_steps steps of 1 N·m or more, up to WEAK_FIT_STEPS (0.31-0.32)."""
    from pathlib import Path

    from modbot.faults.diagnosis import SEVERITY_STEPS, STRONG_FAULT_TORQUE
    from modbot.train.policy import policy_from_run

    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-centralized-sac")
    calibration = calibrate(policy, episodes=10, progress=False)
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint5", "scale": 0.25},
             "onset_step": 50}
    seeds = (14, 20, 24)
    env = policy.env.unwrapped
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "f", "faults": [fault]}))
    for seed in seeds:
        diagnoser = Diagnoser(env, calibration, policy.groups)
        run_episode(faulted, policy, seed, on_step=lambda *_: diagnoser.update())
        d = diagnoser.outcome()
        assert d is not None and d.joint == "panda_joint5" and d.fault_class == "weak"
        weak_first = [abs(s) < STRONG_FAULT_TORQUE for s in d.history[:10]]
        assert all(weak_first)  # the first 10 fitted steps saw under 1 N·m of fault torque
        assert len(d.history) > SEVERITY_STEPS
        assert d.severity == pytest.approx(0.25, abs=0.1)
    faulted.close()


def test_a_free_shoulder_that_bounces_off_the_table_keeps_the_fit_of_its_fall():
    """The scripted expert's free shoulder from the start: the arm falls (87 N·m lost at once),
    hits the table near its 6th step and comes off it about 14 steps later. The fall's steps
    saw the fault whole, so the fit stops at SEVERITY_STEPS; fitted on when the regime came
    back, the step off the table (r 14 N·m) read k 0.17, a weak motor (seed 26)."""
    policy = scripted_policy("learn")
    env = policy.env.unwrapped
    calibration = calibrate(policy, episodes=3, progress=False)
    fault = {"type": "free_joint", "params": {"joint": "panda_joint2"}}
    faulted = FaultInjector(env, FaultScenario.model_validate({"name": "f", "faults": [fault]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    regimes = []

    def on_step(*_):
        diagnoser.update()
        regimes.append(diagnoser._regime)

    run_episode(faulted, policy, 26, on_step=on_step)
    d = diagnoser.outcome()
    faulted.close()
    assert regimes[2] == "far" and "free" in regimes[5:12] and "far" in regimes[15:25]
    assert d is not None and d.joint == "panda_joint2" and d.fault_class == "free"
    assert abs(d.severity) < 0.05
