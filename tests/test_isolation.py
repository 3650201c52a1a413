"""Isolation (docs/diagnosis.md §2): under contact (modbot/faults/contact.py), what a force at
the grip point hides of a joint's fault torque on the Panda's working pose, the fits that see
past it, and the diagnoser waiting for the lift where the contact hides which joint failed; and
a payload told from a swapped module over a window of configurations
(modbot/faults/module_watch.py).

Expected values come from the kinematics (a torque built as e_j s + Jᵀ f from chosen s and f) or
from the injected fault, never from the diagnoser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modbot.envs import make_env
from modbot.eval.rollout import run_episode, scripted_policy
from modbot.faults.contact import (hidden_joints, joint_with_vertical_force, projected_fit,
                                   projected_reach, projected_torque, projected_unexplained)
from modbot.faults.diagnosis import Diagnoser, LoadDirection
from modbot.faults.diagnosis_bench import calibrate
from modbot.faults.scenario import FaultInjector
from modbot.spec.faults import FaultScenario


@pytest.fixture(scope="module")
def grip():
    """The grip point's linear Jacobian [m] and its vertical row at the learn preset's start."""
    env = make_env("learn").unwrapped
    env.reset(seed=3)
    load = LoadDirection(env)
    jz = load()
    return load.linear.copy(), jz


def test_a_grip_force_hides_which_of_the_parallel_joints_failed(grip):
    """At the start pose the Panda's joints 2, 4 and 6 have parallel axes (and 1 and 3): beside
    an unknown force at the hand their torques look alike, while joints 5 and 7 stay apart."""
    linear, _ = grip
    unit = np.eye(7)
    assert set(hidden_joints(unit[5], linear)) >= {3, 5}  # joint 6 with joint 4 (0-based)
    assert set(hidden_joints(unit[2], linear)) >= {0, 2}  # joint 3 with joint 1
    assert hidden_joints(unit[4], linear) == [4]  # joint 5 alone
    assert hidden_joints(unit[6], linear) == [6]  # joint 7 alone


@pytest.mark.parametrize("joint", [4, 6])
def test_a_singled_out_joints_torque_is_recovered_beside_any_grip_force(grip, joint):
    linear, _ = grip
    rng = np.random.default_rng(joint)
    for _ in range(5):
        s = rng.uniform(-3, 3)  # [N·m]
        force = rng.uniform(-20, 20, size=3)  # [N] the table's push and friction
        r = np.eye(7)[joint] * s + linear.T @ force
        best, _, torque = projected_fit(r, linear)
        assert best == joint and torque == pytest.approx(s, abs=1e-9)
        assert projected_torque(r, linear, joint) == pytest.approx(s, abs=1e-9)


def test_what_a_joint_and_a_grip_force_leave_unexplained(grip):
    """A joint's torque beside any grip force leaves nothing; two joints' torques leave the
    second's share of the projected energy; |P e_j| is the part of a unit torque at j that no
    grip force reproduces (between 0 and 1, and P e_j · P e_j = |P e_j|²)."""
    linear, _ = grip
    unit = np.eye(7)
    r = unit[4] * 2.0 + linear.T @ np.array([5.0, -3.0, 12.0])
    assert projected_unexplained(r, linear, 4) < 1e-18
    two = r + unit[6] * 2.0  # joints 5 and 7, which the grip force keeps apart
    assert 0.2 < projected_unexplained(two, linear, 4) < 0.8
    for j in range(7):
        reach = projected_reach(linear, j)
        assert 0.0 <= reach <= 1.0 + 1e-12
        torque = projected_torque(unit[j] * 3.0, linear, j)
        assert reach < 1e-6 or torque == pytest.approx(3.0, rel=1e-6)
    # Joint 2 carries the arm: a grip force reproduces nearly all of a torque at it.
    assert projected_reach(linear, 1) < projected_reach(linear, 4)


def test_a_joint_beside_a_held_objects_weight_is_fitted_exactly(grip):
    _, jz = grip
    r = np.eye(7)[5] * -1.7 + jz * -4.9  # a weak wrist holding a 0.5 kg object
    errors, torques, forces = joint_with_vertical_force(r, jz)
    assert int(np.argmin(errors)) == 5 and errors[5] < 1e-18
    assert torques[5] == pytest.approx(-1.7) and forces[5] == pytest.approx(-4.9)


@pytest.fixture(scope="module")
def expert():
    """The scripted expert on `learn` and its calibration (force contact model)."""
    policy = scripted_policy("learn")
    return policy, calibrate(policy, episodes=10, progress=False, contact="force")


def _diagnose(policy, calibration, fault, seeds):
    env = policy.env.unwrapped
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "t", "faults": [fault]}))
    diagnoser = Diagnoser(env, calibration, policy.groups)
    heights = {}
    found = []
    for seed in seeds:
        diagnoser.reset()
        heights.clear()

        def on_step(action, reward, info):
            d = diagnoser.update()
            if d is not None and d.isolated_step not in heights:
                heights[d.isolated_step] = diagnoser.load.height

        run_episode(injector, policy, seed, on_step=on_step)
        d = diagnoser.outcome()
        found.append((d, heights.get(None if d is None else d.isolated_step)))
    injector.close()
    return found


def test_a_weak_wrist_pressed_on_the_table_is_isolated_once_the_hand_lifts(expert):
    """The scripted expert presses the cube on the table at step 50 when the wrist (joint 6)
    loses half its torque: the table pushes back what the motor lost, so the residual is on
    joints 2 and 4 and the wrist's own is near zero; taken as it is, it was a payload or the
    elbow (0 of 50 episodes at the right joint before this fit). The diagnoser detects at once
    and isolates the wrist once the grip point is above the table's near zone."""
    policy, calibration = expert
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint6", "scale": 0.5},
             "onset_step": 50}
    found = _diagnose(policy, calibration, fault, seeds=range(4))
    right = [(d, h) for d, h in found if d is not None and d.joint == "panda_joint6"]
    assert len(right) >= 3, [None if d is None else (d.joint, d.fault_class) for d, _ in found]
    for d, height in right:
        assert d.step >= 50 and d.step <= 52  # detected at the onset
        assert d.isolated_step > d.step  # ... and isolated after the lift
        assert height >= calibration.near_height
        assert d.fault_class == "weak" and abs(d.severity - 0.5) < 0.2


def test_a_fault_the_contact_does_not_hide_is_isolated_without_waiting(expert):
    """A weak elbow (joint 4) at the same moment leaves its own residual on joint 4: no wait."""
    policy, calibration = expert
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint4", "scale": 0.5},
             "onset_step": 50}
    found = _diagnose(policy, calibration, fault, seeds=range(3))
    assert all(d is not None and d.joint == "panda_joint4" for d, _ in found)
    assert all(d.isolated_step - d.step <= 2 for d, _ in found)


def test_a_weak_shoulder_that_lets_the_hand_down_on_the_table_is_weak_with_its_k(expert):
    """Joint 2 loses half its torque at step 50 while the expert presses the cube on the table:
    the arm sinks and the table takes part of the load, so the raw residual at joint 2 shows
    30-70 % of the missing torque and, once the hand lands, a grip force's pattern. Fitted as it
    is, the fault was a model mismatch or k ≈ 0.65 in every one of 50 episodes (bench at
    4b7151a); beside an unknown grip force it is a weak motor with k near 0.5."""
    policy, calibration = expert
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint2", "scale": 0.5},
             "onset_step": 50}
    found = _diagnose(policy, calibration, fault, seeds=range(5))
    right = [d for d, _ in found if d is not None and d.joint == "panda_joint2"
             and d.fault_class == "weak" and abs(d.severity - 0.5) <= 0.15]
    assert len(right) >= 3, [None if d is None else (d.joint, d.fault_class, d.severity)
                             for d, _ in found]


def _shipped(name: str):
    """A shipped grasp policy and its committed calibration (force contact model,
    docs/results/diagnosis/)."""
    from modbot.faults.diagnosis_bench import _partition
    from modbot.faults.diagnosis_calibration import load_calibration
    from modbot.train.policy import policy_from_run

    root = Path(__file__).resolve().parents[1]
    policy = policy_from_run(str(root / "modbot" / "examples" / name))
    cal = load_calibration(root / "docs" / "results" / "diagnosis" /
                           f"calibration-{name}.json", policy.env.unwrapped,
                           _partition(policy))
    return policy, cal


@pytest.fixture(scope="module")
def learned():
    return _shipped("grasp-two-sac")


def _outcomes(policy, calibration, scenario, seeds):
    from modbot.faults.scenario import load_scenario

    env = policy.env.unwrapped
    faults = [f.model_dump() for f in load_scenario(scenario, env).faults]
    outcomes = []
    for seed in seeds:
        injector = FaultInjector(env, FaultScenario.model_validate(
            {"name": scenario, "faults": faults}), seed=seed)
        diagnoser = Diagnoser(env, calibration, policy.groups)
        diagnoser.reset()
        run_episode(injector, policy, seed, on_step=lambda *_: diagnoser.update())
        injector.close()
        outcomes.append(diagnoser.outcome())
    return outcomes


@pytest.mark.parametrize("scenario, fault_class, joint", [
    ("swapped-wrist", "model_mismatch", "panda_joint6"),
    ("payload", "payload", None),
])
def test_a_heavier_wrist_and_a_payload_are_told_apart_over_a_window(expert, scenario,
                                                                    fault_class, joint):
    """From one configuration the wrist module 3 times heavier and a 0.5-1.5 kg payload on the
    hand fit alike (before the window, the swap was taken for a payload in every episode); over
    the contact-free steps of the window, fitted with the dynamic regressor, the payload's
    single mass leaves several times the error of the module's four parameters for the swap,
    and no more than they do for a payload."""
    from modbot.faults.module_watch import WINDOW_STEPS

    policy, calibration = expert
    outcomes = _outcomes(policy, calibration, scenario, range(4))
    right = [d for d in outcomes if d is not None and d.fault_class == fault_class
             and d.joint == joint]
    assert len(right) >= 3, [None if d is None else (d.fault_class, d.joint) for d in outcomes]
    for d in right:
        assert d.step <= 1  # detected at once (a fault from the start)
        assert d.isolated_step - d.step >= WINDOW_STEPS - 1  # decided after the window


def test_a_learned_policys_swapped_wrist_is_a_module_not_a_payload(learned):
    """The shipped two-agent policy moves fast and pushes the cube with open fingers: a fit of
    gravity alone over every step took its swapped wrist for a payload in all 50 benchmark
    episodes. The watch's dynamic fit over contact-free steps finds the module (50 of 50 in the
    benchmark, docs/diagnosis.md §3); a payload it watches stays a payload."""
    from modbot.faults.module_watch import WINDOW_STEPS

    policy, calibration = learned
    swaps = _outcomes(policy, calibration, "swapped-wrist", range(6))
    right = [d for d in swaps if d is not None and d.fault_class == "model_mismatch"
             and d.joint == "panda_joint6" and d.module]
    assert len(right) >= 5, [None if d is None else (d.fault_class, d.joint) for d in swaps]
    payloads = _outcomes(policy, calibration, "payload", range(6))
    # A payload isolated at its alarm never reaches the watch (a minority is taken for a
    # mismatch there, before and after this fit: the benchmark's 88-92 %); every one watched
    # (isolated a window later) must stay a payload.
    watched = [d for d in payloads if d is not None and
               d.isolated_step - d.step >= WINDOW_STEPS - 1]
    assert len(watched) >= 3 and all(d.fault_class == "payload" for d in watched), \
        [None if d is None else (d.fault_class, d.joint, d.step, d.isolated_step)
         for d in payloads]


def test_a_point_mass_at_the_grip_point_is_one_regressor_column():
    """The payload's column (the hand joint's regressor times a unit point mass's parameters)
    equals the torque Pinocchio's RNEA gives for a model with 1 kg added at the grip point,
    less the nominal model's, in motion."""
    import pinocchio as pin

    from modbot.faults.module_watch import point_mass_parameters

    env = make_env("learn").unwrapped
    model = env.controller.nominal_pin_model
    frame = model.getFrameId(env.robot.tip_link)
    offset = env.model.site_pos[env.index.grip_site]
    joint, params = point_mass_parameters(model, frame, offset)
    heavier = model.copy()
    at = model.frames[frame].placement.act(offset)  # the grip point in the joint's frame [m]
    heavier.inertias[joint] = heavier.inertias[joint] + pin.Inertia(1.0, at, np.zeros((3, 3)))
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = pin.randomConfiguration(model)
        v, a = rng.uniform(-1, 1, model.nv), rng.uniform(-3, 3, model.nv)
        column = pin.computeJointTorqueRegressor(model, model.createData(), q, v, a)[
            :, 10 * (joint - 1):10 * joint] @ params
        expected = pin.rnea(heavier, heavier.createData(), q, v, a) - \
            pin.rnea(model, model.createData(), q, v, a)
        np.testing.assert_allclose(column, expected, atol=1e-9)


def test_what_the_observer_sees_of_a_held_cube_is_the_contacts_torque():
    """While a weak wrist lifts the cube, the residual less the motor's own deficit is the
    torque the finger-cube contacts put on the arm (MuJoCo's constraint torque, which the
    observer never reads): the observer is right where the fits of docs/diagnosis.md §3 are
    biased (tools/wrench_at_grip.py prints the wrench)."""
    policy = scripted_policy("learn")
    env = policy.env.unwrapped
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "t", "faults": [
        {"type": "weak_motor", "params": {"joint": "panda_joint6", "scale": 0.5},
         "onset_step": 50}]}))
    gaps, sizes, step = [], [], {"t": 0}

    def on_step(action, reward, info):
        step["t"] += 1
        if 66 <= step["t"] <= 80:  # after the lift's first steps (the filter's lag)
            c, n = env.controller, env.n_arm
            commanded = np.clip(env.last_commanded_torque, -c.effort, c.effort)[:n]
            external = env.control_step.residual - (env.applied_torque[:n] - commanded)
            constraint = env.data.qfrc_constraint[env.index.arm_qvel]
            gaps.append(float(np.max(np.abs(external - constraint))))
            sizes.append(float(np.max(np.abs(constraint))))

    run_episode(injector, policy, 1000, on_step=on_step)
    injector.close()
    assert max(sizes) > 1.0  # the held cube loads the arm [N·m]
    assert max(gaps) < 0.1, gaps  # ... and the observer sees just that [N·m]


def test_a_wrist_that_gives_way_while_holding_is_its_joint_not_a_payload(learned):
    """A free joint 5 at step 50, the shipped two-agent policy holding or releasing the cube:
    the tilting hand drops or lets the cube slip, so the running estimate of its weight goes
    stale and r is joint 5's torque beside another vertical force. Fitted beside a free
    vertical force the joint is found (50 of 50 in the benchmark, from 32 of 50, with 18 taken
    for a payload; docs/diagnosis.md §3); a payload on the held cube stays one."""
    from test_stall import _outcomes as outcomes_of  # one fault, the same diagnoser

    policy, calibration = learned

    def outcomes(fault, seeds):
        return outcomes_of(policy, calibration, fault, seeds)

    wrist = outcomes({"type": "free_joint", "params": {"joint": "panda_joint5"},
                      "onset_step": 50}, range(8))
    at_joint = [d for d in wrist if d is not None and d.joint == "panda_joint5"]
    assert len(at_joint) >= 7, [None if d is None else (d.fault_class, d.joint) for d in wrist]
    payload = outcomes({"type": "payload", "params": {"mass": 1.0}, "onset_step": 50}, range(6))
    assert sum(d is not None and d.fault_class == "payload" for d in payload) >= 5, \
        [None if d is None else (d.fault_class, d.joint) for d in payload]


def test_a_weak_wrist_under_a_held_cube_is_no_weightless_payload(learned):
    """A weak joint 5 (k = 0.25) at step 50 while the shipped two-agent policy holds the cube:
    the hand tips, the cube's weight on the grip point changes, and r lies near the load
    direction, so these four benchmark episodes were isolated as payloads, of 0.0 kg. A
    payload must weigh something beyond what nominal episodes carried (MIN_PAYLOAD_MASS);
    without it the joint is fitted beside a free vertical force, and found."""
    from test_stall import _outcomes as outcomes_of

    policy, calibration = learned
    fault = {"type": "weak_motor", "params": {"joint": "panda_joint5", "scale": 0.25},
             "onset_step": 50}
    found = outcomes_of(policy, calibration, fault, [1, 9, 22, 31])
    at_joint = [d for d in found if d is not None and d.joint == "panda_joint5"]
    assert len(at_joint) >= 3, [None if d is None else (d.fault_class, d.joint, d.severity)
                                for d in found]


def test_a_locked_wrist_is_not_the_elbow_it_drove_onto_its_stop():
    """The shipped centralized policy's wrist locked at step 50: in some episodes the policy
    then drives the elbow onto its lower range stop, whose 40-60 N·m isolated the fault at
    joint 4 (the benchmark's episodes 4, 23, 39 and 49, among others). With the stop's torque
    taken out (`on_stop`), no diagnosis names the elbow in an episode where it reached its stop,
    and most name the wrist. (Whether the elbow reached its stop is read from the encoders by
    the test, per episode: the test holds on a CPU whose episodes differ.)"""
    policy, calibration = _shipped("grasp-centralized-sac")
    # Without the lifted regime, whose thresholds find most of these wrists before the elbow
    # gets to its stop (tests/test_regimes.py): here the stop is what the residual shows first.
    calibration = calibration.model_copy(update={
        "thresholds_lifted": None, "persistent_lifted": None, "force_floor_lifted": None,
        "early_scale_lifted": None})
    env = policy.env.unwrapped
    elbow = env.index.arm_qpos[3]
    lower = env.robot.arm_lower[3]
    reached, found = [], []
    for seed in (4, 23, 39, 49, 27, 44):
        cell = {"name": "locked-wrist", "faults": [{"type": "locked_joint", "onset_step": 50,
                                                    "params": {"joint": "panda_joint6"}}]}
        at_stop = {"any": False}

        def watch_elbow(*_):  # the encoders: at or past the stop after the onset
            at_stop["any"] |= bool(env.data.qpos[elbow] < lower + 0.005)

        injector = FaultInjector(env, FaultScenario.model_validate(cell), seed=0)
        diagnoser = Diagnoser(env, calibration, policy.groups)
        diagnoser.reset()
        run_episode(injector, policy, seed,
                    on_step=lambda *a: (diagnoser.update(), watch_elbow()))
        injector.close()
        if at_stop["any"]:
            reached.append(seed)
            found.append(diagnoser.outcome())
    summary = [None if d is None else (d.fault_class, d.joint) for d in found]
    assert len(reached) >= 2, reached
    assert not any(d is not None and d.joint == "panda_joint4" for d in found), summary
    assert sum(d is not None and d.joint == "panda_joint6" for d in found) >= len(found) / 2, \
        summary



def test_a_payload_in_a_fast_start_is_a_mass_at_the_hand():
    """A 1 kg payload from the start, the arm swung hard about joints 1 and 3 at once (what a
    learned policy's first steps do): the payload's inertia puts r on joints 1 and 3, which a
    vertical force at the hand does not reach, and such episodes were isolated as a model
    mismatch (the shipped two-agent policy: 8-12 % of the benchmark's payloads from the start).
    A mass at the grip point, its weight and inertia from Pinocchio's regressor at the measured
    q, q̇, q̈, explains it; the diagnosis is a payload."""
    from modbot.faults.module_watch import ModuleWatch
    from modbot.faults.residual import ModuleFit

    policy = scripted_policy("learn")
    calibration = calibrate(policy, episodes=3, progress=False)
    env = policy.env.unwrapped
    injector = FaultInjector(env, FaultScenario.model_validate({"name": "p", "faults": [
        {"type": "payload", "params": {"mass": 1.0}, "onset_step": 0}]}))
    injector.reset(seed=0)
    diagnoser = Diagnoser(env, calibration, policy.groups)
    action = np.zeros(env.action_space.shape)
    action[[0, 2]], action[env.n_arm:] = 1.0, -1.0  # joints 1 and 3 at full speed, hand open
    injector.step(action)
    r = env.control_step.residual
    jz = LoadDirection(env)()
    column = ModuleWatch(env, ModuleFit(env).columns).point_column()
    vertical_left = np.sum((r - (jz @ r) / (jz @ jz) * jz) ** 2)
    mass_left = np.sum((r - (column @ r) / (column @ column) * column) ** 2)
    assert abs(r[0]) > 0.3 and mass_left < 0.2 * vertical_left, (r, vertical_left, mass_left)
    found = diagnoser.update()
    for _ in range(40):
        if found is not None:
            break
        injector.step(action)
        found = diagnoser.update()
    injector.close()
    assert found is not None and found.fault_class == "payload", found
