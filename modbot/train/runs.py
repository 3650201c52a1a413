"""Training stage: run folders → a learning system restored from its own resolved config and its
latest checkpoint (for `modbot evaluate`, `modbot plot`, and resuming)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

from modbot.agents.partition import PartitionSpec
from modbot.envs import make_env
from modbot.errors import UserError
from modbot.spec.base import read_yaml, validate
from modbot.spec.env import EnvSpec
from modbot.spec.experiment import ExperimentSpec
from modbot.train.checkpoint_files import verify_manifest
from modbot.train.system import LearningSystem


def read_run_config(run_dir: Path) -> dict[str, Any]:
    path = Path(run_dir) / "config.yaml"
    if not path.is_file():
        raise UserError(f"{run_dir} is not a modbot run folder (no config.yaml).")
    return read_yaml(path)  # decoding, syntax and shape errors name the file


def latest_checkpoint(run_dir: Path) -> Path:
    latest = Path(run_dir) / "checkpoints" / "latest"
    if not latest.is_file():
        raise UserError(f"{run_dir} has no checkpoint yet (missing {latest}).")
    folder = latest.parent / latest.read_text().strip()
    if not (folder / "state.json").is_file():
        raise UserError(f"checkpoint {folder} is missing or incomplete.")
    return folder


def system_from_config(run_dir: Path) -> tuple[LearningSystem, ExperimentSpec]:
    """The learning system a run folder's config.yaml records (its experiment, env and
    partition as they were resolved when it started), with fresh weights: what `--resume`
    continues, whatever `scenarios/` holds now."""
    config = read_run_config(run_dir)
    source = str(Path(run_dir) / "config.yaml")
    for key in ("experiment", "env", "partition"):
        if not isinstance(config, dict) or not isinstance(config.get(key), dict):
            raise UserError(f"{source}: no '{key}' section; is it a modbot run folder?")
    spec = validate(ExperimentSpec, config["experiment"], f"{source} (experiment)")
    env_spec = validate(EnvSpec, config["env"], f"{source} (env)")
    partition = validate(PartitionSpec, config["partition"], f"{source} (partition)")
    return LearningSystem(spec, make_env(env_spec), partition, source), spec


def system_from_run(run_dir: Path) -> tuple[LearningSystem, ExperimentSpec]:
    """The learning system of a run, with the weights and normalizer of its latest checkpoint."""
    from modbot.train.normalizer import ObservationNormalizer

    system, spec = system_from_config(run_dir)
    folder = latest_checkpoint(run_dir)
    verify_manifest(folder)
    for learner in system.learners:
        if not (folder / f"{learner.name}.zip").is_file():
            raise UserError(f"checkpoint {folder} has no model for agent '{learner.name}'.")
        learner.load(folder, with_buffer=False)
    system.normalizer = ObservationNormalizer.load(folder / "normalizer.npz")
    return system, spec


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise UserError(f"{run_dir} has no metrics.csv.")
    with path.open() as f:
        return list(csv.DictReader(f))
