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
                                            "early_scale_lifted": None}), bad)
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
