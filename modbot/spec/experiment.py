"""Config stage: an experiment = robot/task preset + partition + training budget + evaluation
schedule + seed (`scenarios/experiments/**/*.yaml`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, PrivateAttr

from modbot.errors import UserError
from modbot.spec.base import SafeName, Seed, StrictModel, deep_merge, read_yaml, resolve_scenario, validate
from modbot.spec.env import EnvSpec, env_spec_from_dict


class StopSpec(StrictModel):
    """Stop training early once the evaluation success rate has been ≥ `success_rate` at
    `consecutive` evaluations in a row (a saved budget, not a different result: the run's
    metrics show that it held)."""

    success_rate: float = Field(0.8, gt=0, le=1)
    consecutive: int = Field(5, ge=1)


class WeightedScenario(StrictModel):
    name: str = Field(min_length=1)  # a fault scenario (scenarios/faults/) or a YAML path
    weight: float = Field(1.0, gt=0)  # relative: the weights need not add up to 1


class TrainFaultsSpec(StrictModel):
    """Fault-randomized training (modbot/faults/randomized.py): each training episode runs one
    scenario, drawn by weight, with probability `probability`, else it is nominal."""

    scenario: str | list[WeightedScenario]
    probability: float = Field(0.5, ge=0, le=1)
    # Curriculum: the probability grows linearly from 0 over the first `ramp_steps` env steps.
    ramp_steps: int | None = Field(None, ge=1)
    # The scripted expert's demonstrations: recorded nominal, or under the same fault draws.
    demonstrations: Literal["nominal", "faulted"] = "nominal"

    def model_post_init(self, context: Any) -> None:
        if isinstance(self.scenario, list) and not self.scenario:
            raise ValueError("scenario: an empty list (name one scenario, or a list of them)")


class TrainSpec(StrictModel):
    steps: int = Field(2_000_000, ge=1)  # env steps (control steps)
    checkpoint_every: int = Field(60_000, ge=1)  # env steps between checkpoints
    save_replay_buffers: bool = True  # in checkpoints, so --resume continues off-policy learning
    keep_checkpoints: int = Field(2, ge=1)
    # Record one deterministic evaluation episode as a Rerun trace every N training episodes
    # (run_dir/traces/episode_<N>.rrd); None: no traces.
    trace_every_episodes: int | None = Field(None, ge=1)
    stop_when: StopSpec | None = None  # None: train all `steps`
    # How independent SAC agents take their gradient steps: `stacked` (all agents in one
    # batched, written-out update, the same computation: modbot/train/stacked_sac.py,
    # tests/test_stacked_sac.py), `separate` (each its own SB3 `train()`, the reference), or
    # `auto`: stacked where every learner is a SAC agent that qualifies (no PPO, no meta-agent,
    # not adapting some agents only), else separate.
    sac_updates: Literal["auto", "separate", "stacked"] = "auto"
    # Faults during training (TrainFaultsSpec); None: every training episode is nominal.
    faults: TrainFaultsSpec | None = None


class EvalSpec(StrictModel):
    every: int = Field(30_000, ge=1)  # env steps between evaluations
    episodes: int = Field(20, ge=1)  # deterministic policy, start noise of `preset`
    seed: Seed = 1_000_000  # evaluation episode i uses seed + i: the same episodes every time
    preset: str | None = None  # task preset for evaluation; None → the training preset


class NormalizationSpec(StrictModel):
    """Running mean/std of the observation (as the original code), saved with the policy."""

    enabled: bool = True
    std_floor: float = Field(0.01, gt=0)
    clip: float = Field(5.0, gt=0)


class DemonstrationSpec(StrictModel):
    """Scripted-expert episodes (modbot/expert) mixed into every SAC batch (docs/training.md).

    Each agent's demonstration buffer holds its own observation view, its own cluster's slice
    of the expert's action and its own reward, as if it had acted itself."""

    episodes: int = Field(40, ge=1, le=10_000)
    # Std of Gaussian noise added to the expert's actions before they are executed (action
    # units; the result is clipped to [−1, 1]): demonstrations that also show recoveries.
    action_noise: float = Field(0.0, ge=0, le=1)
    batch_share: float = Field(0.5, gt=0, lt=1)  # share of each batch drawn from them
    seed: Seed = 2_000_000  # demonstration episode i uses seed + 10 000·seed_exp + i


class AllAgentsSpec(StrictModel):
    """Settings applied to every agent of the partition, so that experiments that compare
    partitions train each agent with identical hyper-parameters."""

    preset: str | None = None  # replaces each agent's hyper-parameter preset
    hyperparameters: dict[str, Any] = {}  # merged over each agent's own overrides


class TransferSpec(StrictModel):
    """Agents that start as another run's agents of the same name, on this experiment's robot
    (docs/training.md, "Transfer across robots"): the wrist-and-gripper agent of a Panda policy
    on an xArm7 carrying the same hand. The run must have been trained with the same
    observation size and the agents' action sizes and networks; this run then normalizes its
    observations with that run's statistics, frozen (what the transferred agents were trained
    on), and, with `freeze`, the transferred agents act as trained and never update."""

    run: str = Field(min_length=1)  # a run folder of modbot train, or a shipped example's name
    agents: list[SafeName] = Field(min_length=1)
    freeze: bool = True


class ExperimentSpec(StrictModel):
    name: SafeName
    description: str = ""
    env: str = "default"  # task preset name or YAML path
    env_overrides: dict[str, Any] = {}  # deep-merged onto the preset
    partition: str  # partition name in scenarios/partitions/ or YAML path
    all_agents: AllAgentsSpec = AllAgentsSpec()
    demonstrations: DemonstrationSpec | None = None  # None: learn from own experience only
    train: TrainSpec = TrainSpec()
    evaluation: EvalSpec = EvalSpec()
    normalize_observations: NormalizationSpec = NormalizationSpec()
    transfer: TransferSpec | None = None  # None: every agent starts from scratch
    seed: Seed = 0
    _source: str | None = PrivateAttr(None)  # the file it was read from, for errors and paths

    def where(self) -> str:
        """What an error about this experiment names first: its file, else its name."""
        return self._source or f"experiment {self.name!r}"

    def reference(self, key: str, value: str) -> str:
        """A name or path this experiment's `key` refers to: a relative YAML path is taken
        relative to the experiment file's folder where the file is there (else as given)."""
        path = Path(value)
        if self._source and not path.is_absolute() and path.suffix in (".yaml", ".yml"):
            beside = Path(self._source).parent / path
            if beside.is_file():
                return str(beside)
        return value

    def load_referenced(self, key: str, value: str, load):
        """`load(reference)`, with an error that names this file and `key` as well."""
        try:
            return load(self.reference(key, value))
        except UserError as err:
            raise UserError(f"{self._source or f'experiment {self.name!r}'}: key '{key}' "
                            f"({value!r}): {err}") from None


def load_experiment_spec(path: str, overrides: dict[str, Any] | None = None
                         ) -> tuple[ExperimentSpec, str]:
    resolved = resolve_scenario(path, "experiments")
    data = read_yaml(resolved)
    if overrides:
        data = deep_merge(data, overrides)
    spec = validate(ExperimentSpec, data, str(resolved))
    spec._source = str(resolved)
    return spec, str(resolved)


def experiment_dir(path: str | Path) -> Path:
    return Path(path).parent


def load_env_for(spec: ExperimentSpec, preset: str | None = None) -> EnvSpec:
    """The experiment's env spec: its task preset (or `preset`, its evaluation preset) with its
    env overrides; errors name the experiment file and its key as well."""
    def load(reference: str) -> EnvSpec:
        path = resolve_scenario(reference, "tasks")
        data = read_yaml(path)
        if spec.env_overrides:
            data = deep_merge(data, spec.env_overrides)
        return env_spec_from_dict(data, str(path))

    key = "env" if preset is None else "evaluation.preset"
    return spec.load_referenced(key, preset or spec.env, load)


def load_experiment_partition(spec: ExperimentSpec):
    """(PartitionSpec, its source) of the experiment; errors name the experiment file too."""
    from modbot.spec.partition import load_partition_spec

    return spec.load_referenced("partition", spec.partition, load_partition_spec)
