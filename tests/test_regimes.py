"""The regimes a residual is judged in (modbot/faults/residual.py `regime`, docs/diagnosis.md
§2): open or closed gripper, near the table or more than `near_height` above it. Expected
values come from hand-set states, the injected fault and the calibration's own peaks, never
from the diagnoser."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from modbot.errors import UserError
from modbot.faults.diagnosis import load_calibration, save_calibration
from modbot.faults.diagnosis_bench import bench, calibrate
from modbot.faults.residual import regime
from modbot.train.policy import policy_from_run


def test_the_regime_of_a_step():
    near = 0.10  # [m]
    assert regime(True, False, 0.30, near) == "lifted"  # closed, carrying, 30 cm up
    assert regime(True, False, 0.05, near) == "holding"  # closed, at the table
    assert regime(False, True, 0.30, near) == "far"  # open, empty, 30 cm up
    assert regime(False, False, 0.30, near) == "free"  # open, something between the fingers
    assert regime(False, True, 0.05, near) == "free"
    # A file from before the split by height: one open and one closed regime.
    assert regime(True, False, 0.30, None) == "holding"
    assert regime(False, True, 0.30, None) == "free"


@pytest.fixture(scope="module")
def two_sac():
    policy = policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                             / "grasp-two-sac")
    return policy, calibrate(policy, episodes=20, progress=False)


def test_a_payload_on_the_carried_cube_is_seen_at_once_by_the_lifted_thresholds(two_sac):
    """The shipped two-agent policy grasps with the cube pressed on the table, which puts up to
    2 N·m on the closed gripper's thresholds; carried more than 10 cm up, the hand touches
    nothing but the cube, and its thresholds are 0.2-0.6 N·m. A 0.5 kg payload added at step
    50, while the cube is carried, is then detected within 2 control steps; judged by the
    closed gripper's thresholds everywhere (a file from before the split), mostly later (the
    benchmark: 12 % within 2 steps before the split, docs/diagnosis.md §3)."""
    policy, cal = two_sac
    assert max(cal.thresholds_lifted) < 0.5 * max(cal.thresholds_holding)  # [N·m]
    before = cal.model_copy(update={"thresholds_lifted": None, "persistent_lifted": None,
                                    "force_floor_lifted": None, "early_scale_lifted": None})
    cells = [{"name": "nominal", "faults": []},
             {"name": "payload", "faults": [{"type": "payload", "onset_step": 50,
                                             "params": {"mass": 0.5}}]}]
    split = bench(policy, cal, cells, episodes=6, seed=0, progress=False)["cells"]
    single = bench(policy, before, cells, episodes=6, seed=0, progress=False)["cells"]
    assert split[1]["detected_within_2_steps_rate"] >= 5 / 6
    assert (single[1]["detected_within_2_steps_rate"] or 0.0) <= 3 / 6
    assert split[1]["class_accuracy"] >= 5 / 6  # still a payload
    assert split[0]["false_alarm_rate"] == 0.0


def test_the_lifted_keys_come_together(two_sac, tmp_path):
    policy, cal = two_sac
    env = policy.env.unwrapped
    bad = tmp_path / "cal.json"
    save_calibration(cal.model_copy(update={"persistent_lifted": None}), bad)
    with pytest.raises(UserError, match="'thresholds_lifted', 'persistent_lifted' and "
                                        "'force_floor_lifted' come together"):
        load_calibration(bad, env)
    save_calibration(cal.model_copy(update={"thresholds_lifted": [0.3] * (env.n_arm - 1)}),
                     bad)
    with pytest.raises(UserError, match="'thresholds_lifted' needs 7 positive finite"):
        load_calibration(bad, env)
    # A file from before the split loads, and judges a lifted hand by the closed gripper's.
    save_calibration(cal.model_copy(update={"thresholds_lifted": None, "persistent_lifted": None,
                                            "force_floor_lifted": None,
                                            "early_scale_lifted": None, "lifted": "force",
                                            "thresholds_lifted_weight": None}), bad)
    assert load_calibration(bad, env).thresholds_lifted is None


def test_a_hand_that_just_let_go_is_not_yet_far_from_everything():
    """An emptied hand reads 'far' only after RELEASE_STEPS more empty control steps; an
    episode starts settled."""
    from modbot.faults.residual import RELEASE_STEPS, EmptyHand

    hand = EmptyHand()
    assert hand.push(True)  # nothing let go since the reset
    assert not hand.push(False)
    assert [hand.push(True) for _ in range(RELEASE_STEPS + 2)] == \
        [False] * RELEASE_STEPS + [True, True]
    hand.push(False)
    hand.reset()
    assert hand.push(True)


def test_letting_go_of_the_cube_in_the_air_raises_no_alarm():
    """The scripted expert lifts the cube, then opens its gripper slowly (its command ramped down
    by 0.05 a control step) 12-23 cm above the table. In the control step the hand first reads
    empty the residual still carries the leaving cube's weight at joint 2, several times the
    far regime's threshold (the physics: read from the residual the diagnoser gets, against
    the calibration of nominal episodes). That step and the next RELEASE_STEPS − 1 are judged
    as an open hand near something ('free'), then 'far'; while it lets go, the cube's weight is
    allowed as the lifted regime allows it (the expert's open hand never carries anything in
    its calibration episodes); the episode ends with no alarm."""
    from modbot.eval.rollout import scripted_policy
    from modbot.expert.scripted import ScriptedExpert
    from modbot.faults.diagnosis import Diagnoser
    from modbot.faults.residual import RELEASE_STEPS, hand_empty

    policy = scripted_policy("learn")
    cal = calibrate(policy, episodes=6, progress=False)
    env = policy.env.unwrapped
    expert, diagnoser = ScriptedExpert(env), Diagnoser(env, cal)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        expert.reset()
        diagnoser.reset()
        command, first_empty, regimes = None, None, []
        for t in range(env.episode_steps):
            action = np.array(expert.act(obs), dtype=float)
            if command is None and diagnoser.load.height > 0.12 and action[env.n_arm] > 0:
                command = 0.3  # let go: open slowly from here
            if command is not None:
                command = max(-1.0, command - 0.05)
                action[env.n_arm] = command
            obs, _, terminated, truncated, info = env.step(action)
            assert diagnoser.update() is None, f"seed {seed}: an alarm at step {t}"
            regimes.append(diagnoser._regime)
            if command is not None and first_empty is None and hand_empty(env):
                first_empty = t
                assert abs(info["residual"][1]) > 1.5 * cal.thresholds_far[1]  # [N·m]
            if terminated or truncated:
                break
        assert first_empty is not None, f"seed {seed}: the hand never let go"
        assert set(regimes[first_empty - 3:first_empty + RELEASE_STEPS]) == {"free"}
        assert set(regimes[first_empty + RELEASE_STEPS:]) == {"far"}
        assert diagnoser.outcome() is None


def test_carrying_under_the_weight_model_only_the_held_objects_weight_is_taken_out():
    """`lifted: weight`: in the lifted regime a force model takes out a vertical force at the
    grip point (the held object's weight) and nothing else; a horizontal force stays, which
    `lifted: force` takes out with it. Near the table both take out every grip force."""
    from modbot.envs import make_env
    from modbot.faults.residual import LoadDirection, seen_residual
    from modbot.spec.env import load_env_spec

    env = make_env(load_env_spec("learn", {})).unwrapped
    env.reset(seed=3)
    load = LoadDirection(env)
    jz = load()
    weight = load.linear.T @ np.array([0.0, 0.0, -3.4])  # [N·m] from a 3.4 N weight
    sideways = load.linear.T @ np.array([2.0, -1.0, 0.0])  # [N·m] from a horizontal 2.2 N
    for contact in ("force", "force-torsion"):
        assert np.abs(seen_residual(weight, jz, load.linear, "lifted", contact,
                                    load.twist, "weight")).max() < 1e-9
        kept = seen_residual(sideways, jz, load.linear, "lifted", contact, load.twist, "weight")
        assert np.linalg.norm(kept) > 0.5 * np.linalg.norm(sideways)
        assert np.abs(seen_residual(sideways, jz, load.linear, "lifted", contact,
                                    load.twist, "force")).max() < 1e-9
        assert np.abs(seen_residual(sideways, jz, load.linear, "holding", contact,
                                    load.twist, "weight")).max() < 1e-9


def test_a_joint_that_stops_dead_at_an_alarm_where_its_residual_is_largest_is_the_lock():
    """stall.stopped_dead: one joint moving a step ago, standing still now, asked to move, with
    the residual furthest past its threshold; not a joint that was already still, not one whose
    reference lets it rest, not one whose residual another joint's outweighs, not two."""
    from modbot.faults.stall import STILL_VELOCITY, stopped_dead

    before = np.array([0.05, 0.03, 0.0, 0.04, 0.02, 0.0, 0.0])  # [rad/s]
    now = np.array([0.05, 0.03, 0.0, 0.0, 0.02, 0.0, 0.0])
    ref = np.full(7, 0.05)  # [rad/s]
    over = np.array([0.1, 0.8, 0.1, 2.0, 0.1, 0.5, 0.1])  # |seen r| / threshold
    assert stopped_dead(before, now, ref, over) == 3
    assert stopped_dead(now, now, ref, over) is None  # still before: no stop to see
    assert stopped_dead(before, now, np.where(np.arange(7) == 3, 0.0, ref), over) is None
    assert stopped_dead(before, now, ref, np.where(np.arange(7) == 1, 3.0, over)) is None
    assert stopped_dead(before, now, ref, np.where(np.arange(7) == 3, 0.9, over)) is None
    two = now.copy()
    two[1] = 0.5 * STILL_VELOCITY  # joint 2 stops too, its residual past its threshold
    assert stopped_dead(before, two, ref, np.where(np.arange(7) == 1, 1.5, over)) is None


def test_a_joint_has_just_stopped_dead_for_two_control_steps_while_it_stays_still():
    """stall.RecentStops: a joint that stopped dead (fast one or two steps before, still now,
    asked to move), or that its reference asks to start from rest and does not, counts as just
    stopped for STOP_RECENT asked steps while it stays still; a step whose reference lets it
    rest holds the count, and does not count as stopped itself; not after, not once it moves,
    not after creeping slower than RECENT_STOP_FROM, and not while another has too."""
    from modbot.faults.stall import RECENT_STOP_FROM, STILL_VELOCITY, STOP_RECENT, RecentStops

    stops = RecentStops(7)
    ref = np.full(7, 0.05)  # [rad/s]
    moving, stopped = np.full(7, 0.05), np.full(7, 0.05)  # [rad/s]
    stopped[3] = 0.0
    stops.push(moving, moving, ref)
    assert stops.recent() is None
    stops.push(moving, stopped, ref)
    assert stops.recent() == 3
    for _ in range(STOP_RECENT):
        stops.push(stopped, stopped, ref)
        assert stops.recent() == 3
    stops.push(stopped, stopped, ref)
    assert stops.recent() is None  # stopped too long ago: a stall, the stall watch's
    stops.reset()
    stops.push(moving, stopped, ref)
    stops.push(stopped, moving, ref)
    assert stops.recent() is None  # moving again
    stops.push(moving, stopped, ref)
    resting = np.where(np.arange(7) == 3, 0.0, ref)
    stops.push(stopped, stopped, resting)
    assert stops.recent() is None  # its reference lets it rest
    stops.push(stopped, stopped, ref)
    assert stops.recent() == 3  # asked again, still: the rest held the count (1 asked step)
    stops.push(stopped, stopped, ref)
    assert stops.recent() == 3
    stops.push(stopped, stopped, ref)
    assert stops.recent() is None  # 3 asked steps since
    # Asked to start from rest and not starting: a lock that came while the joint rested.
    stops.reset()
    stops.push(stopped, stopped, resting)
    assert stops.recent() is None
    stops.push(stopped, stopped, ref)
    assert stops.recent() == 3
    # Creeping under RECENT_STOP_FROM, asked all along, then still: no stop; a little faster
    # than it, a stop.
    for speed, expected in ((0.8 * RECENT_STOP_FROM, None), (1.2 * RECENT_STOP_FROM, 3)):
        stops.reset()
        creeping = np.where(np.arange(7) == 3, speed, moving)
        for _ in range(3):
            stops.push(creeping, creeping, ref)
        stops.push(creeping, stopped, ref)
        assert stops.recent() == expected, speed
    both = stopped.copy()
    both[1] = 0.0
    stops.push(moving, both, ref)
    assert stops.recent() is None  # two joints: no one lock
    # A lock's first step may leave the joint a hair over still (1.2 mrad/s): it stops dead at
    # the next, where it moved fast two steps before.
    stops.reset()
    slowing = moving.copy()
    slowing[3] = 1.2 * STILL_VELOCITY
    stops.push(moving, slowing, ref)
    assert stops.recent() is None
    stops.push(slowing, stopped, ref)
    assert stops.recent() == 3


def test_a_lock_explains_a_residual_furthest_past_its_threshold_or_fitted_by_its_joint_alone():
    """stall.lock_explains: joint 2 is the lock where its residual is the furthest past its
    threshold, or where a torque at it alone leaves at most STOP_FIT_SHARE unexplained though
    another joint passes first; not where neither holds (a weak motor elsewhere)."""
    from modbot.faults.stall import STOP_FIT_SHARE, lock_explains

    over = np.array([0.1, 2.0, 0.1, 1.5, 0.1, 0.5, 0.1])  # |seen r| / threshold
    poor = np.full(7, 0.9)  # shares of |seen r|² left unexplained
    assert lock_explains(1, over, poor)
    assert not lock_explains(3, over, poor)  # past its threshold, but not the furthest
    fits = np.where(np.arange(7) == 3, 0.5 * STOP_FIT_SHARE, poor)
    assert lock_explains(3, over, fits)
    assert not lock_explains(5, over, np.where(np.arange(7) == 5, 2 * STOP_FIT_SHARE, poor))


def test_a_lock_fits_its_own_joint_beside_the_weight_though_another_joint_passes_first(two_sac):
    """stall.single_joint_shares on r as the lifted regime judges it under `weight`: a lock's
    torque at joint 2 less its part along J_z spreads onto joints 4 and 6 (parallel axes; here
    more of it at joint 4 than at 2), yet a torque at joint 2 beside the weight leaves none of
    it unexplained, and every other joint's more than a tenth."""
    from modbot.faults.residual import LoadDirection, seen_residual
    from modbot.faults.stall import single_joint_shares

    policy, _ = two_sac
    env = policy.env.unwrapped
    env.reset(seed=0)
    load = LoadDirection(env)
    jz = load()
    lock = np.zeros(7)
    lock[1] = 6.0  # [N·m] a constraint torque at joint 2

    def seen(r):
        return seen_residual(r, jz, load.linear, "lifted", "force", load.twist, "weight")
    assert abs(seen(lock)[3]) > abs(seen(lock)[1])
    shares = single_joint_shares(seen(lock), np.array([seen(e) for e in np.eye(7)]))
    assert shares[1] < 1e-9
    assert shares.min() == shares[1] and np.sort(shares)[1] > 0.1
    assert np.all(single_joint_shares(np.zeros(7), np.eye(7)) == 1.0)  # nothing to fit


@pytest.fixture(scope="module")
def centralized():
    return policy_from_run(Path(__file__).resolve().parents[1] / "modbot" / "examples"
                           / "grasp-centralized-sac")


@pytest.fixture(scope="module")
def centralized_calibrations(centralized):
    """The shipped centralized policy calibrated on the same 20 episodes under each lifted
    model."""
    return {lifted: calibrate(centralized, episodes=20, progress=False, lifted=lifted)
            for lifted in ("force", "weight", "weight-if-stopped")}


def test_a_lock_under_the_carried_cube_is_found_at_once_under_the_weight_model(
        centralized, centralized_calibrations):
    """The shipped centralized policy carries the cube up by step 50; joint 4 locked there puts
    its constraint torque mostly in the span of a grip force's (joints 2, 4, 6 have parallel
    axes), which `lifted: force` takes out: the lock is found late or not at all in most of 12
    episodes (here 3 of 11 effective within 2 control steps of its first 1 N·m). Judged less
    the weight alone (`lifted: weight`) it is detected within 2 steps in most of them (8 of
    11), and isolated to joint 4 by its stop (the residual alone fits a load at the hand as
    well: the benchmark, docs/diagnosis.md §6); so it is under `weight-if-stopped`, which
    judges by the weight alone only where a joint has just stopped dead (here 8 of 11)."""
    cells = [{"name": "nominal", "faults": []},
             {"name": "locked", "faults": [{"type": "locked_joint", "onset_step": 50,
                                            "params": {"joint": "panda_joint4"}}]}]
    figures, cals = {}, centralized_calibrations
    for lifted, cal in cals.items():
        assert cal.lifted == lifted
        figures[lifted] = bench(centralized, cal, cells, episodes=12, seed=0,
                                progress=False)["cells"][1]
    force, weight = figures["force"], figures["weight"]
    assert weight["detected_within_2_steps_rate"] >= 0.5
    assert (force["detected_within_2_steps_rate"] or 0.0) <= 0.45
    assert weight["isolation_accuracy"] >= 0.75 and weight["class_accuracy"] >= 0.75
    # 'weight-if-stopped' judges the lifted regime as 'force' does, and where a joint has
    # just stopped dead by the weight model's thresholds too: the lock found as soon.
    both = cals["weight-if-stopped"]
    assert both.thresholds_lifted == cals["force"].thresholds_lifted
    assert both.thresholds_lifted_weight == cals["weight"].thresholds_lifted
    assert cals["force"].thresholds_lifted_weight is None
    stopped = figures["weight-if-stopped"]
    assert stopped["detected_within_2_steps_rate"] >= 0.5
    assert stopped["isolation_accuracy"] >= 0.75 and stopped["class_accuracy"] >= 0.75


def test_a_lock_the_policy_reverses_through_a_resting_reference_is_found_in_time(
        centralized, centralized_calibrations):
    """The shipped centralized policy carries the cube up by step 50 and, in these episodes,
    reverses joint 2 there: its reference passes under 0.01 rad/s on the way, and a lock at
    step 50 puts more than 1 N·m on the joint only after the reversal (step 54-56). The stop
    test holds its count through the resting reference (stall.RecentStops), so the lock is
    found within 2 control steps of that step, at joint 2; where the rest ended the count
    (before the twenty-third session) it was found 3-4 steps late in each of the three."""
    cal = centralized_calibrations["weight-if-stopped"]
    cells = [{"name": "locked", "faults": [{"type": "locked_joint", "onset_step": 50,
                                            "params": {"joint": "panda_joint2"}}]}]
    in_time = 0
    for seed in (20, 24, 38):  # docs/diagnosis.md §3, "The stop test widened"
        record = bench(centralized, cal, cells, episodes=1, seed=seed,
                       progress=False)["cells"][0]["episodes"][0]
        assert record["diagnosis"]["joint"] == "panda_joint2", record
        assert record["diagnosis"]["fault_class"] == "locked", record
        in_time += record["delay_steps"] is not None and record["delay_steps"] <= 2
    assert in_time >= 2  # 3 of 3 on this machine, 3-5 steps before the old test's


def test_a_calibration_file_names_its_lifted_model_and_older_files_load_as_force(two_sac,
                                                                                 tmp_path):
    import json

    policy, cal = two_sac
    env = policy.env.unwrapped
    path = tmp_path / "cal.json"
    assert cal.lifted == "weight-if-stopped"  # the default since the twenty-second session
    save_calibration(cal.model_copy(update={"lifted": "weight",
                                            "thresholds_lifted_weight": None}), path)
    assert load_calibration(path, env).lifted == "weight"
    data = json.loads(path.read_text())
    del data["lifted"]  # a file from before the key
    path.write_text(json.dumps(data))
    assert load_calibration(path, env).lifted == "force"
    data["lifted"] = "sideways"
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="key 'lifted'.*'force', 'weight' or 'weight-if-stopped'"):
        load_calibration(path, env)
    # 'weight-if-stopped' needs the weight model's lifted thresholds, and only it has them
    data["lifted"] = "weight-if-stopped"
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="cal.json: key 'thresholds_lifted_weight' comes with"):
        load_calibration(path, env)
    data["thresholds_lifted_weight"] = [0.5] * 7
    path.write_text(json.dumps(data))
    assert load_calibration(path, env).thresholds_lifted_weight == [0.5] * 7
    data["lifted"] = "force"
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="the file's lifted is 'force'"):
        load_calibration(path, env)
    data["lifted"], data["thresholds_lifted_weight"] = "weight-if-stopped", [0.5] * 6
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="key 'thresholds_lifted_weight' needs 7 positive"):
        load_calibration(path, env)
