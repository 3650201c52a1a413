"""Transfer across robots (experiment key `transfer`, modbot/train/transfer.py): the shipped Panda
policy's wrist-and-gripper agent B on an xArm7 carrying the same hand, the other agent trained
there. Expected values are the source checkpoint's own tensors, read back from the files."""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest
import yaml

from modbot.cli.main import main
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.train.checkpoint_files import read_model_file

SOURCE = PACKAGE_EXAMPLES / "grasp-two-sac"


def _experiment(tmp_path: Path, transfer: str, env: str = "learn_xarm7",
                partition: str = "xarm7-two-sac") -> Path:
    path = tmp_path / "transfer.yaml"
    path.write_text(
        f"name: transfer-test\nenv: {env}\npartition: {partition}\n"
        "all_agents: {preset: learn, hyperparameters: {actor_average_tau: 0.0002}}\n"
        f"transfer: {transfer}\n"
        "demonstrations: {episodes: 2, action_noise: 0.1, batch_share: 0.5}\n"
        "train: {steps: 400, checkpoint_every: 200}\n"
        "evaluation: {every: 200, episodes: 1}\nseed: 0\n")
    return path


def _cli(*args: str) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(list(args))
    return code, err.getvalue()


def _actor(checkpoint: Path, agent: str) -> dict[str, np.ndarray]:
    """An agent's actor weights in a checkpoint, read back from its file."""
    path = checkpoint / f"{agent}.sac.npz"  # modbot's SAC file: plain arrays
    if path.is_file():
        with np.load(path) as data:
            return {k[len("networks/"):]: data[k].copy() for k in data.files
                    if k.startswith("networks/actor.")}
    params, _, _ = read_model_file(checkpoint / f"{agent}.zip")  # a shipped SB3-era example
    return {k: v.numpy() for k, v in params["policy"].items() if k.startswith("actor.")}


def _same(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> bool:
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def _latest(run: Path) -> Path:
    return run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()


def _normalizer(checkpoint: Path) -> dict[str, np.ndarray]:
    with np.load(checkpoint / "normalizer.npz") as data:
        return {k: data[k].copy() for k in ("count", "mean", "m2")}


@pytest.fixture(scope="module")
def transferred(tmp_path_factory):
    """A 200-step xArm7 run with the Panda's agent B frozen, resumed to 400 steps."""
    tmp = tmp_path_factory.mktemp("transfer")
    experiment = _experiment(tmp, "{run: grasp-two-sac, agents: [B]}")
    run = tmp / "run"
    assert _cli("train", str(experiment), "--out", str(run), "--steps", "200")[0] == 0
    first = _latest(run)
    assert _cli("train", str(experiment), "--out", str(run), "--steps", "400", "--resume")[0] == 0
    return run, first


def test_a_frozen_transferred_agent_is_the_source_agent_and_the_other_one_learns(transferred):
    run, first = transferred
    source = _latest(SOURCE)
    last = _latest(run)
    assert last != first  # the resume went on to a later checkpoint
    # B: the Panda policy's actor, exactly, at both checkpoints (it never updated).
    assert _same(_actor(first, "B"), _actor(source, "B"))
    assert _same(_actor(last, "B"), _actor(source, "B"))
    # A: trained from scratch on the xArm7 (updates from step 0 with demonstrations in every
    # batch): neither the Panda's A nor still its state at the first checkpoint.
    assert not _same(_actor(last, "A"), _actor(source, "A"))
    assert not _same(_actor(last, "A"), _actor(first, "A"))
    # The observation statistics are the Panda run's, frozen through demonstrations, training
    # and the resume.
    for key, value in _normalizer(source).items():
        np.testing.assert_array_equal(_normalizer(last)[key], value)


def test_config_records_the_source_relative_to_the_run_folder(transferred):
    run, _ = transferred
    recorded = yaml.safe_load((run / "config.yaml").read_text())["transfer"]
    assert recorded["agents"] == ["B"] and recorded["freeze"] is True
    assert (run / recorded["source"]).resolve() == SOURCE.resolve()
    assert recorded["checkpoint"] == _latest(SOURCE).name


def test_an_unfrozen_transferred_agent_starts_as_the_source_and_then_learns(tmp_path):
    experiment = _experiment(tmp_path, "{run: grasp-two-sac, agents: [B], freeze: false}")
    run = tmp_path / "run"
    assert _cli("train", str(experiment), "--out", str(run))[0] == 0  # past learning_starts
    assert not _same(_actor(_latest(run), "B"), _actor(_latest(SOURCE), "B"))


@pytest.mark.parametrize("transfer, env, partition, fragment", [
    ("{run: grasp-two-sac, agents: [C]}", "learn_xarm7", "xarm7-two-sac",
     "key 'transfer'.agents: this experiment has no agent 'C'. Valid choices: A, B"),
    ("{run: grasp-centralized-sac, agents: [B]}", "learn_xarm7", "xarm7-two-sac",
     "has no agent 'B'"),
    ("{run: no-such-run, agents: [B]}", "learn_xarm7", "xarm7-two-sac",
     "key 'transfer.run' ('no-such-run'): no such run folder, nor a shipped example. Valid "
     "examples: grasp-centralized-sac, grasp-two-sac"),
    # The UR5 observes 43 values, the Panda 46: its agents cannot take the Panda's whole view.
    ("{run: grasp-two-sac, agents: [B]}", "learn_ur5", "ur5-two-sac",
     "must observe `local` in both partitions"),
    ("{run: grasp-two-sac, agents: []}", "learn_xarm7", "xarm7-two-sac", "transfer.agents"),
])
def test_a_transfer_that_does_not_fit_is_one_error_naming_the_file_and_key(
        tmp_path, transfer, env, partition, fragment):
    experiment = _experiment(tmp_path, transfer, env, partition)
    run = tmp_path / "run"
    code, err = _cli("train", str(experiment), "--out", str(run))
    assert code == 2 and "Traceback" not in err, err
    assert str(experiment) in err and fragment in err, err
    assert not run.exists()  # nothing written before the check


def test_an_agent_moves_to_an_arm_of_another_size_with_its_statistics(tmp_path):
    """The Panda's wrist agent B, observing `local` (its 3 joints, the gripper, the task: 34
    values on both arms), onto the UR5 (6 joints, 43 values against 46): its weights as they
    were, and the observation statistics carried over by meaning, written out here by hand:
    the UR5's A joints 1-3 from the Panda's A joints 1-3, its B joints 4-6 from the Panda's B
    joints 5-7, every entry after the joints from the same entry of the Panda's."""
    source = tmp_path / "panda"
    panda = _experiment(tmp_path, "null", "learn", "two-sac-local-wrist")
    assert _cli("train", str(panda), "--out", str(source), "--steps", "200")[0] == 0
    target = tmp_path / "ur5"
    ur5 = tmp_path / "ur5.yaml"
    ur5.write_text(panda.read_text().replace("env: learn", "env: learn_ur5").replace(
        "partition: two-sac-local-wrist", "partition: ur5-two-sac-local-wrist").replace(
        "transfer: null", f"transfer: {{run: {source}, agents: [B]}}"))
    code, err = _cli("train", str(ur5), "--out", str(target), "--steps", "200")
    assert code == 0, err
    assert _same(_actor(_latest(target), "B"), _actor(_latest(source), "B"))
    # A is the UR5's own, observing the UR5's whole 43 values (the Panda's A took 46).
    assert _actor(_latest(target), "A")["actor.latent_pi.0.weight"].shape[1] == 43
    assert _actor(_latest(source), "A")["actor.latent_pi.0.weight"].shape[1] == 46
    theirs, mine = _normalizer(_latest(source)), _normalizer(_latest(target))
    assert theirs["mean"].shape == (46,) and mine["mean"].shape == (43,)
    joint = [0, 1, 2, 4, 5, 6]  # the Panda joint each UR5 joint takes its statistics from
    pairs = [(block_t + k, block_s + j) for block_t, block_s in ((0, 0), (6, 7), (12, 14))
             for k, j in enumerate(joint)] + [(18 + i, 21 + i) for i in range(25)]
    assert len(pairs) == 43
    for key in ("mean", "m2"):
        np.testing.assert_array_equal(mine[key], [theirs[key][j] for _, j in pairs])
    assert mine["count"] == theirs["count"]
