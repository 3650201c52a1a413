"""Training stage: agents that start as another run's agents of the same name (the experiment key
`transfer`, docs/training.md "Transfer across robots"), for reusing a module's agent on another
assembly: the wrist-and-gripper agent of a Panda policy on an xArm7 that carries the same hand.

What moves: each named agent's weights, optimizer states, temperature and update count (its
checkpoint, read without unpickling), and the run's observation statistics, frozen: the
transferred agents see observations normalized as they were trained on. What must match: each
agent's input and action sizes and networks (a mismatch names the agent and the file). The
other agents start from scratch.

Between arms of other sizes (the Panda's 7 joints, the UR5's 6) the observations differ in
length, and the statistics are carried over by meaning (`mapped_statistics`): an arm joint's
entries (sin, cos, velocity, residual) from the source joint its agent holds at the same place
in its own joint list (the UR5's wrist joints 4-6 of agent B from the Panda's 5-7 of agent B),
every other entry (fingers, hand, object, task) from the source's entry of the same name. An
agent whose input must carry over then observes `local` (its own joints, the gripper and the
task), so that its input has one size on both arms.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from modbot.errors import UserError
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.spec.experiment import ExperimentSpec
from modbot.train.normalizer import ObservationNormalizer
from modbot.train.sac_files import SAC_SUFFIX, model_path
from modbot.train.runs import latest_checkpoint
from modbot.train.system import LearningSystem

PER_JOINT = ("joint_sin", "joint_cos", "joint_vel", "residual")  # one entry per arm joint


def transfer_source(spec: ExperimentSpec) -> Path:
    """The run folder `transfer.run` names: a path, or the name of a shipped example."""
    value = spec.transfer.run
    path = Path(value)
    if path.is_dir():
        return path
    if (PACKAGE_EXAMPLES / value).is_dir() and "/" not in value:
        return PACKAGE_EXAMPLES / value
    examples = sorted(p.name for p in PACKAGE_EXAMPLES.iterdir() if (p / "config.yaml").is_file())
    raise UserError(f"{spec.where()}: key 'transfer.run' ({value!r}): no such run folder, nor "
                    f"a shipped example. Valid examples: {', '.join(examples)}.")


def apply_transfer(system: LearningSystem, spec: ExperimentSpec, run_dir: Path
                   ) -> dict[str, Any]:
    """Load the transferred agents and statistics into `system`; what config.yaml records of
    it (the source relative to the run folder, so that the pair moves together)."""
    where = f"{spec.where()}: key 'transfer'"
    source = transfer_source(spec)
    try:
        folder = latest_checkpoint(source)
    except UserError as err:
        raise UserError(f"{where} ({spec.transfer.run!r}): {err}") from None
    learners = {learner.name: learner for learner in system.learners}
    for name in spec.transfer.agents:
        if name not in learners:
            raise UserError(f"{where}.agents: this experiment has no agent '{name}'. Valid "
                            f"choices: {', '.join(sorted(learners))}.")
        if model_path(folder, name) is None:
            held = sorted({p.name.split(".")[0] for p in (*folder.glob("*.zip"),
                                                          *folder.glob(f"*{SAC_SUFFIX}"))})
            raise UserError(f"{where}.agents: {source} has no agent '{name}' (it has "
                            f"{', '.join(held) or 'none'}).")
        try:
            learners[name].load(folder, with_buffer=False)
        except UserError as err:
            raise UserError(f"{where}: agent '{name}' of {source} does not fit this "
                            f"experiment's: {err}{_size_hint(source, system)}") from None
    normalizer = ObservationNormalizer.load(folder / "normalizer.npz")
    if len(normalizer.mean) != system.env.observation_space.shape[0]:
        normalizer = mapped_statistics(normalizer, source, system, where)
    normalizer.enabled_updates = False  # the transferred agents' view of the world stays
    system.normalizer = normalizer
    return {"transfer": {
        "source": os.path.relpath(source.resolve(), Path(run_dir).resolve()),
        "checkpoint": folder.name, "agents": list(spec.transfer.agents),
        "freeze": spec.transfer.freeze}}


def _size_hint(source: Path, system: LearningSystem) -> str:
    """Why an agent's input may not fit: the two robots observe different lengths."""
    try:
        theirs = ObservationNormalizer.load(latest_checkpoint(source) / "normalizer.npz")
    except UserError:
        return ""
    if len(theirs.mean) == system.env.observation_space.shape[0]:
        return ""
    return (f" (the source observes {len(theirs.mean)} values, this robot "
            f"{system.env.observation_space.shape[0]}: an agent moved between arms of other "
            "sizes must observe `local` in both partitions)")


def _joint_places(system: LearningSystem) -> dict[str, tuple[str, int]]:
    """Each arm joint's (agent, place among that agent's arm joints)."""
    arm = system.env.robot.arm_joints
    places = {}
    for agent, agent_spec in system.partition_spec.agents.items():
        own = [j for j in agent_spec.joints if j in arm]
        places.update({j: (agent, i) for i, j in enumerate(own)})
    return places


def statistics_index(theirs: LearningSystem, system: LearningSystem, source: Path,
                     where: str) -> np.ndarray:
    """For each entry of this system's observation, the entry of the source system's that means
    the same (module docstring): per-joint entries by the owning agent and place, the rest by
    name; an entry with no counterpart is an error naming it."""
    their_slices = {s.name: s for s in theirs.env.observation_slices}
    their_joints = {place: theirs.env.robot.arm_joints.index(j)
                    for j, place in _joint_places(theirs).items()}
    mine, places = system.env, _joint_places(system)
    index = np.zeros(mine.observation_space.shape[0], dtype=int)
    for piece in mine.observation_slices:
        other = their_slices.get(piece.name)
        if other is None:
            raise UserError(f"{where}: {source} observes no '{piece.name}'; its statistics "
                            "cannot be carried over.")
        if piece.name in PER_JOINT:
            for k, joint in enumerate(mine.robot.arm_joints):
                place = places[joint]
                if place not in their_joints:
                    raise UserError(
                        f"{where}: joint {joint} is agent {place[0]}'s joint {place[1] + 1}, "
                        f"and {source}'s agent {place[0]} has no joint {place[1] + 1}: its "
                        "statistics cannot be carried over (give that agent as many joints "
                        "as there, or fewer).")
                index[piece.start + k] = other.start + their_joints[place]
        elif other.stop - other.start == piece.stop - piece.start:
            index[piece.start:piece.stop] = np.arange(other.start, other.stop)
        else:
            raise UserError(f"{where}: '{piece.name}' has {piece.stop - piece.start} values "
                            f"here and {other.stop - other.start} in {source}.")
    return index


def mapped_statistics(normalizer: ObservationNormalizer, source: Path, system: LearningSystem,
                      where: str) -> ObservationNormalizer:
    """The source run's observation statistics laid out as this system's observation."""
    from modbot.train.runs import system_from_config

    theirs, _ = system_from_config(source)
    if len(normalizer.mean) != theirs.env.observation_space.shape[0]:
        raise UserError(f"{where}: {source}'s normalizer does not fit its own config.yaml's "
                        "observation; the run is damaged.")
    index = statistics_index(theirs, system, source, where)
    mapped = ObservationNormalizer(len(index), normalizer.std_floor, normalizer.clip,
                                   normalizer.enabled)
    mapped.count = normalizer.count
    mapped.mean, mapped.m2 = normalizer.mean[index].copy(), normalizer.m2[index].copy()
    return mapped


def transfer_frozen(spec: ExperimentSpec) -> frozenset[str]:
    """The agents a transfer freezes (none without one, or with `freeze: false`)."""
    if spec.transfer is None or not spec.transfer.freeze:
        return frozenset()
    return frozenset(spec.transfer.agents)
