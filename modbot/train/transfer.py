"""Training stage: agents that start as another run's agents of the same name (the experiment key
`transfer`, docs/training.md "Transfer across robots"), for reusing a module's agent on another
assembly: the wrist-and-gripper agent of a Panda policy on an xArm7 that carries the same hand.

What moves: each named agent's weights, optimizer states, temperature and update count (its
checkpoint, read without unpickling), and the run's observation statistics, frozen: the
transferred agents see observations normalized as they were trained on. What must match: the
observation size, and each agent's action size and networks (a mismatch names the agent and the
file). The other agents start from scratch.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.spec.base import PACKAGE_EXAMPLES
from modbot.spec.experiment import ExperimentSpec
from modbot.train.normalizer import ObservationNormalizer
from modbot.train.sac_files import SAC_SUFFIX, model_path
from modbot.train.runs import latest_checkpoint
from modbot.train.system import LearningSystem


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
                            f"experiment's: {err}") from None
    try:
        normalizer = ObservationNormalizer.load(folder / "normalizer.npz",
                                                system.env.observation_space.shape[0])
    except UserError as err:
        raise UserError(f"{where}: {source} observes another robot or task: {err}") from None
    normalizer.enabled_updates = False  # the transferred agents' view of the world stays
    system.normalizer = normalizer
    return {"transfer": {
        "source": os.path.relpath(source.resolve(), Path(run_dir).resolve()),
        "checkpoint": folder.name, "agents": list(spec.transfer.agents),
        "freeze": spec.transfer.freeze}}


def transfer_frozen(spec: ExperimentSpec) -> frozenset[str]:
    """The agents a transfer freezes (none without one, or with `freeze: false`)."""
    if spec.transfer is None or not spec.transfer.freeze:
        return frozenset()
    return frozenset(spec.transfer.agents)
