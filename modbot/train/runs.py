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
from modbot.train.checkpoint_files import verify_manifest, write_manifest
from modbot.train.sac_files import model_path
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


def system_from_config(run_dir: Path, robot: dict[str, Any] | None = None
                       ) -> tuple[LearningSystem, ExperimentSpec]:
    """The learning system a run folder's config.yaml records (its experiment, env and
    partition as they were resolved when it started), with fresh weights: what `--resume`
    continues, whatever `scenarios/` holds now. `robot` (a robot spec, dumped): the same
    system on another robot, e.g. a reconfigured assembly."""
    config = read_run_config(run_dir)
    source = str(Path(run_dir) / "config.yaml")
    for key in ("experiment", "env", "partition"):
        if not isinstance(config, dict) or not isinstance(config.get(key), dict):
            raise UserError(f"{source}: no '{key}' section; is it a modbot run folder?")
    spec = validate(ExperimentSpec, config["experiment"], f"{source} (experiment)")
    env_data = config["env"] if robot is None else {**config["env"], "robot": robot}
    env_spec = validate(EnvSpec, env_data, f"{source} (env)")
    partition = validate(PartitionSpec, config["partition"], f"{source} (partition)")
    named = spec.partition  # a name (not a path) must be the recorded partition's own
    if "/" not in named and not named.endswith((".yaml", ".yml")) and named != partition.name:
        raise UserError(f"{source}: key 'experiment.partition' is '{named}', but the partition "
                        f"recorded beside it (key 'partition') is '{partition.name}': the file "
                        "was edited after the run, whose checkpoints are of the recorded one. "
                        "Restore config.yaml.")
    try:
        return LearningSystem(spec, make_env(env_spec), partition, source), spec
    except UserError as err:
        text = str(err)  # it may name the file already (LearningSystem was given `source`)
        where = "" if text.startswith(str(source)) else f"{source}: "
        raise UserError(f"{where}{text} (this run's config.yaml no longer builds a system: "
                        "was it edited after the run?)") from None


def system_from_run(run_dir: Path, robot: dict[str, Any] | None = None
                    ) -> tuple[LearningSystem, ExperimentSpec]:
    """The learning system of a run, with the weights and normalizer of its latest checkpoint
    (on another `robot`, see system_from_config, where its joints are the run's)."""
    from modbot.train.normalizer import ObservationNormalizer

    system, spec = system_from_config(run_dir, robot)
    folder = latest_checkpoint(run_dir)
    verify_manifest(folder)
    for learner in system.learners:
        if model_path(folder, learner.name) is None:
            raise UserError(f"checkpoint {folder} has no model for agent '{learner.name}' of "
                            f"{Path(run_dir) / 'config.yaml'} (was it edited after the run?).")
        try:
            learner.load(folder, with_buffer=False)
        except UserError as err:
            raise UserError(f"{err} The agents are built from {Path(run_dir) / 'config.yaml'}: "
                            "was it edited after the run?") from None
    system.normalizer = ObservationNormalizer.load(folder / "normalizer.npz",
                                                   system.env.observation_space.shape[0])
    return system, spec


def read_metrics(run_dir: Path) -> list[dict[str, str]]:
    path = Path(run_dir) / "metrics.csv"
    if not path.is_file():
        raise UserError(f"{run_dir} has no metrics.csv.")
    with path.open() as f:
        return list(csv.DictReader(f))


# ----------------------------------------------------------------------------- figures
GOAL = 0.8  # the learning benchmarks' success goal


def stopped_early(run_dir: Path) -> bool:
    """The run's latest checkpoint says `train.stop_when` ended it."""
    import json

    try:  # a run still in its first checkpoint interval has no state yet
        state = json.loads((latest_checkpoint(run_dir) / "state.json").read_text())
    except (UserError, OSError, ValueError):
        return False
    return bool(state.get("stopped_early"))


def run_finished(run_dir: Path, steps: int) -> bool:
    """All `steps` trained (the last evaluation is at `steps`), or stopped early by the
    experiment's `train.stop_when`."""
    try:
        rows = read_metrics(run_dir)
    except UserError:
        return False
    return bool(rows) and (int(rows[-1]["step"]) >= steps or stopped_early(run_dir))


# The success columns of metrics.csv a run's figures can be read from, with their return column:
# the deployed policy's, and (runs with SAC's actor_average_tau) the current weights' beside it.
SUCCESS_COLUMNS = {"success_rate": "eval_return",
                   "success_rate_current_actor": "eval_return_current_actor"}


def run_figures(run_dir: Path, at: int | None = None, column: str = "success_rate"
                ) -> dict[str, Any]:
    """A run's learning figures from its metrics.csv (its evaluations up to step `at` only,
    when given: a comparison at a fixed budget): steps to first success, steps to 80 % (the
    first of two consecutive evaluations ≥ 80 %), whether it held ≥ 80 % at every later
    evaluation, final and best success, the paper's Table 1 statistic (the highest training
    episode return) and wall times. `column`: which policy's success (SUCCESS_COLUMNS)."""
    if column not in SUCCESS_COLUMNS:
        raise UserError(f"unknown success column '{column}'. Valid choices: "
                        f"{', '.join(SUCCESS_COLUMNS)}.")
    rows = [r for r in read_metrics(run_dir) if at is None or int(r["step"]) <= at]
    if not rows:
        raise UserError(f"{run_dir}/metrics.csv has no evaluation" +
                        (f" up to step {at}." if at is not None else "."))
    if not rows[0].get(column):
        raise UserError(f"{run_dir}/metrics.csv has no column {column} (it is written by runs "
                        "whose SAC agents set actor_average_tau).")
    config = read_run_config(run_dir)
    steps = [int(r["step"]) for r in rows]
    success = [float(r[column]) for r in rows]
    wall = [float(r["wall_s"]) if r.get("wall_s") else None for r in rows]
    first = next((s for s, p in zip(steps, success) if p > 0), None)
    at_goal = next((i for i in range(len(rows) - 1)
                    if success[i] >= GOAL and success[i + 1] >= GOAL), None)
    last = rows[-1]
    best_return = [float(r["max_train_episode_return"]) for r in rows
                   if r.get("max_train_episode_return")]
    return {
        "run": str(run_dir), "experiment": config["experiment"]["name"],
        "seed": config["experiment"]["seed"], "steps": steps[-1],
        "eval_episodes": config["experiment"]["evaluation"]["episodes"],
        "first_success_step": first,
        "steps_to_80": steps[at_goal] if at_goal is not None else None,
        "wall_s_to_80": wall[at_goal] if at_goal is not None else None,
        # Held: every evaluation from the first ≥ 80 % pair on is ≥ 80 %.
        "held_80": (min(success[at_goal:]) >= GOAL) if at_goal is not None else None,
        "min_after_80": min(success[at_goal:]) if at_goal is not None else None,
        # Stricter: the lowest evaluation from the first single one ≥ 80 % on.
        "min_after_first_80": next((min(success[i:]) for i, p in enumerate(success)
                                    if p >= GOAL), None),
        "final_success": success[-1],
        "final_ci95": _final_interval(last, column, config["experiment"]["evaluation"]["episodes"]),
        "final_return": float(last[SUCCESS_COLUMNS[column]]),
        "best_success": max(success),
        "max_train_episode_return": best_return[-1] if best_return else None,
        "stopped_early": stopped_early(run_dir),
        "wall_s": wall[-1],
    }


def _final_interval(last: dict[str, str], column: str, episodes: int) -> list[float]:
    if column == "success_rate":
        return [float(last["success_ci_low"]), float(last["success_ci_high"])]
    from modbot.eval.rollout import wilson_interval

    return list(wilson_interval(round(float(last[column]) * episodes), episodes))


# ----------------------------------------------------------------------------- policy copies
RUN_FILES = ("config.yaml", "versions.json", "seed.txt", "metrics.csv")


def copy_policy(run_dir: Path, dest: Path) -> Path:
    """A small copy of a run at `dest`: its config, versions, seed, metrics and latest
    checkpoint without replay buffers (what evaluating, sweeping or shipping it needs; a few
    hundred KB). Written beside `dest` and renamed, so `dest` is whole or absent."""
    import os
    import shutil

    run_dir, dest = Path(run_dir), Path(dest)
    ckpt = latest_checkpoint(run_dir)
    verify_manifest(ckpt)  # copy only what was saved whole
    tmp = dest.with_name(dest.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "checkpoints" / ckpt.name).mkdir(parents=True)
    for name in RUN_FILES:
        if (run_dir / name).is_file():
            shutil.copy2(run_dir / name, tmp / name)
    for f in ckpt.iterdir():
        # Replay buffers and the stacked update's Adam moments serve only a resumed training.
        if f.is_file() and not f.name.endswith((".replay.npz", ".rollout.npz")) \
                and f.name not in ("stacked_sac_optimizers.npz", "stacked_sac_optimizers.pt"):
            shutil.copy2(f, tmp / "checkpoints" / ckpt.name / f.name)
    write_manifest(tmp / "checkpoints" / ckpt.name)  # of the files the copy holds
    (tmp / "checkpoints" / "latest").write_text(ckpt.name + "\n")
    if dest.exists():
        old = dest.with_name(dest.name + ".old")
        shutil.rmtree(old, ignore_errors=True)
        os.replace(dest, old)
        os.replace(tmp, dest)
        shutil.rmtree(old, ignore_errors=True)
    else:
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(tmp, dest)
    return dest
