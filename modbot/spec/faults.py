"""Config stage: fault scenarios (`scenarios/faults/*.yaml`) and fault sweeps
(`scenarios/sweeps/*.yaml`), as validated, frozen specs. What each fault type's `params` may
hold is the fault's own business (modbot.faults.library: `Params`); modbot.faults checks a
scenario against it and against the robot (check_scenario, load_sweep)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from modbot.spec.base import SafeName, Seed, StrictModel


class FaultEntry(StrictModel):
    type: str  # a registered fault type (`modbot faults list`)
    params: dict[str, Any] = {}
    onset_step: int = Field(0, ge=0)  # control step of the episode
    duration_steps: int | None = Field(None, ge=1)  # None: to the end of the episode
    # key → [low, high] (two numbers: uniform per episode) or a list of choices (one per episode).
    randomize: dict[str, list[bool | int | float | str]] = Field({}, max_length=16)


class FaultScenario(StrictModel):
    # Free text (a sweep names its cells "weak_motor scale=0.5 @ panda_joint4"); where a
    # scenario's name becomes a file name, it is made safe there (safe_file_name).
    name: str
    description: str = ""
    faults: list[FaultEntry] = Field(min_length=1)


class CellSpec(StrictModel):
    """One family of sweep cells: a fault type over joints (or pairs of them) and severities."""

    type: str
    joints: Literal["all"] | list[str] = "all"
    param: str | None = None  # the severity parameter swept (e.g. scale)
    values: list[float] = []
    params: dict[str, Any] = {}  # fixed parameters
    pairs: bool = False  # every two-joint combination of `joints`, faulted together


class SweepSpec(StrictModel):
    name: SafeName
    description: str = ""
    preset: str = "default"  # task preset for the scripted expert (runs use their own)
    episodes: int = Field(10, ge=1)  # per cell: seeds seed .. seed + episodes − 1
    seed: Seed = 0
    onset_step: int = Field(0, ge=0)
    cells: list[CellSpec] = Field(min_length=1)
