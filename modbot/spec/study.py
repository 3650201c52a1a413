"""Config stage: a study = experiments × seeds, trained (with an optional early stop), then
optionally evaluated and swept under faults (`scenarios/studies/*.yaml`; docs/studies.md).
What the names refer to is checked by modbot.study.plan, which loads them."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, Strict, field_validator, model_validator

from modbot.spec.base import SafeName, Seed, StrictModel
from modbot.spec.experiment import StopSpec


class StudyEvaluation(StrictModel):
    """A final evaluation of each trained run, on its own seeds (not the training's
    evaluation episodes): the deterministic policy, the run's task preset."""

    episodes: int = Field(50, ge=1, le=100_000)
    seed: Seed = 3_000_000  # episode i uses seed + i, the same for every run


class StudyDiagnosis(StrictModel):
    """The fault diagnosis benchmark of each trained run (docs/diagnosis.md): thresholds
    calibrated on the run's own nominal episodes, then `modbot diagnose bench`'s cells."""

    calibration_episodes: int = Field(50, ge=1, le=100_000)
    calibration_seed: Seed = 10_000  # as `modbot diagnose calibrate`
    episodes: int = Field(50, ge=1, le=100_000)  # per cell
    seed: Seed = 0  # as `modbot diagnose bench`
    # A fault scenario (scenarios/faults/ name or YAML path): its cell and a nominal one; None:
    # the default grid of `modbot diagnose bench` (every arm joint × fault, payloads, ...).
    faults: str | None = None


class StudySpec(StrictModel):
    name: SafeName
    description: str = ""
    # Experiment names (scenarios/experiments/) or YAML paths (relative: beside this file).
    experiments: list[str] = Field(min_length=1, max_length=1000)
    seeds: list[Seed] = Field(min_length=1, max_length=10_000)
    steps: int | None = Field(None, ge=1, le=10**9)  # replaces each experiment's train.steps
    # Deep-merged onto every experiment (e.g. {evaluation: {every: 500}}), before steps,
    # stop_when and the seed.
    overrides: dict[str, Any] = {}
    # Replaces each experiment's train.stop_when (e.g. {success_rate: 0.8, consecutive: 2}).
    stop_when: StopSpec | None = None
    evaluation: StudyEvaluation | None = None
    diagnosis: StudyDiagnosis | None = None  # also benchmark the fault diagnosis on each run
    # Fault sweeps (scenarios/sweeps/ names or YAML paths) run on every trained run: each
    # cell of each sweep is one task.
    sweeps: list[str] = Field([], max_length=100)
    # Pairs of experiment names the report tests against each other (steps to 80 %, final
    # success): e.g. [[grasp-two-sac, grasp-centralized-sac]].
    compare: list[Annotated[tuple[str, str], Strict(False)]] = Field([], max_length=1000)  # YAML lists
    # The order training runs start in: 'experiments' (each experiment with all its seeds, in
    # the listed order) or 'seeds' (every experiment's first seed, then every second seed, ...),
    # so that a study cut short holds paired comparisons over its first seeds. Not part of any
    # task's fingerprint, and the tables keep the listed order.
    run_order: Literal["experiments", "seeds"] = "experiments"

    @field_validator("seeds")
    @classmethod
    def _unique_seeds(cls, seeds: list[int]) -> list[int]:
        twice = sorted({s for s in seeds if seeds.count(s) > 1})
        if twice:
            raise ValueError(f"seeds given twice: {twice}")
        return seeds

    @model_validator(mode="after")
    def _unique_lists(self) -> "StudySpec":
        for key in ("experiments", "sweeps"):
            values = getattr(self, key)
            twice = sorted({v for v in values if values.count(v) > 1})
            if twice:
                raise ValueError(f"{key}: given twice: {twice}")
        return self
