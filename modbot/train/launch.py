"""Training stage: start a run, or continue it from its latest checkpoint as it was recorded
(`modbot train [--resume]`, and each training task of a study)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.spec.experiment import ExperimentSpec


def train_run(spec: ExperimentSpec, out: Path, resume: bool, progress: bool = True
              ) -> dict[str, Any]:
    """Train `spec` into `out` for `spec.train.steps` env steps. With `resume`, the run goes on
    as its config.yaml recorded it (experiment, env, partition), not as the scenario files read
    now; only the step budget may grow. Raises TrainingInterrupted (checkpoint saved) on
    SIGINT / SIGTERM."""
    from modbot.train.trainer import Trainer

    spec, system = run_to_train(spec, out, resume)
    trainer = Trainer(spec, out, resume=resume, progress=progress, system=system)
    return trainer.train(spec.train.steps)


def run_to_train(spec: ExperimentSpec, out: Path, resume: bool):
    """(spec, system or None): on resume, the run as its config.yaml recorded it, with the new
    step budget, and its system."""
    from modbot.train.runs import system_from_config

    if not resume:
        return spec, None
    system, stored = system_from_config(out)
    if stored.name != spec.name:
        raise UserError(f"--resume: {out} holds a run of '{stored.name}', not '{spec.name}'.")
    reached = _checkpoint_step(out)
    if reached is not None and spec.train.steps < reached:
        raise UserError(f"--resume: --steps {spec.train.steps} is below the {reached} steps the "
                        f"latest checkpoint of {out} has trained; give --steps ≥ {reached} "
                        "(the budget only grows on resume).")
    return stored.model_copy(update={"train": stored.train.model_copy(
        update={"steps": spec.train.steps})}), system


def _checkpoint_step(out: Path) -> int | None:
    """The step of the run's latest checkpoint (None where it cannot tell: the trainer's own
    load then names what is wrong)."""
    import json

    try:
        latest = (out / "checkpoints" / "latest").read_text().strip()
        step = json.loads((out / "checkpoints" / latest / "state.json").read_text())["step"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return step if isinstance(step, int) and not isinstance(step, bool) else None
