"""Config stage: a study = experiments × seeds, trained (with an optional early stop), then
optionally evaluated, swept under faults, re-adapted under faults and run in the closed loop
(`scenarios/studies/*.yaml`; docs/studies.md). What the names refer to is checked by
modbot.study.plan, which loads them."""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import AfterValidator, Field, Strict, field_validator, model_validator

from modbot.spec.contact import ContactModel, LiftedContact
from modbot.spec.responses import RESPONSES, Response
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
    # The calibration's contact model (docs/diagnosis.md §2): 'vertical', what studies have
    # used from the start (so that finished studies keep their meaning), 'force' or
    # 'force-torsion'.
    contact: ContactModel = "vertical"
    # Under a force model, what the lifted regime takes out: 'force' (every grip force; what
    # studies did before the key), 'weight' (the held object's weight alone) or
    # 'weight-if-stopped' (both, the weight where a joint has just stopped; the default of
    # `modbot diagnose calibrate --lifted`).
    lifted: LiftedContact = "force"


def _no_repeats(values: list) -> list:
    twice = sorted({v for v in values if values.count(v) > 1})
    if twice:
        raise ValueError(f"given twice: {twice}")
    return values


Distinct = AfterValidator(_no_repeats)  # a list whose entries are each given once


class StudyAdaptation(StrictModel):
    """Re-adaptation of each trained run under each fault scenario (`modbot adapt`, from the
    run's policy copy): each fault × each agents mode is one task. A one-agent run has one mode
    (its only agent is the affected one): `affected` where listed, else `all`."""

    # fault scenario names or YAML paths (relative: beside the study file)
    faults: Annotated[list[str], Distinct] = Field(min_length=1, max_length=100)
    agents: Annotated[list[Literal["affected", "all"]], Distinct] = Field(
        ["affected"], min_length=1, max_length=2)
    steps: int = Field(10_000, ge=1, le=10**8)  # env steps of each adaptation
    replay: Literal["fresh", "keep"] = "fresh"  # keep: the run's own replay buffers
    demonstrations: Literal["none", "nominal", "faulted"] = "none"
    evaluate_every: int | None = Field(None, ge=1, le=10**8)  # default: as `modbot adapt`
    eval_episodes: int | None = Field(None, ge=1, le=100_000)


class StudyClosedLoop(StrictModel):
    """The closed loop (docs/diagnosis.md §5): each trained run under each fault scenario with
    each response (`modbot evaluate --respond`), on the same seeded episodes for every response.
    The policy library is the run's own `affected` adaptations (`adaptation:`); the diagnosis is
    calibrated on the run's own nominal episodes."""

    faults: Annotated[list[str], Distinct] = Field(min_length=1, max_length=100)
    responses: Annotated[list[Response], Distinct] = Field(
        ["none", "oracle", "diagnosed"], min_length=1, max_length=len(RESPONSES))
    episodes: int = Field(50, ge=1, le=100_000)
    seed: Seed = 0  # episode i uses seed + i, the same for every run and response
    calibration_episodes: int = Field(50, ge=1, le=100_000)
    calibration_seed: Seed = 10_000  # as `modbot diagnose calibrate`
    contact: ContactModel = "vertical"  # as StudyDiagnosis.contact
    lifted: LiftedContact = "force"  # as StudyDiagnosis.lifted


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
    adaptation: StudyAdaptation | None = None  # re-adapt each run under faults
    closed_loop: StudyClosedLoop | None = None  # respond to faults: none / oracle / diagnosed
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
        responds = self.closed_loop is not None and set(self.closed_loop.responses) - {"none"}
        if responds and (self.adaptation is None or "affected" not in self.adaptation.agents):
            raise ValueError("closed_loop: the responses oracle and diagnosed switch to the "
                             "run's adaptations, so the study needs `adaptation:` with "
                             "'affected' among its `agents` (or only `responses: [none]`)")
        return self
