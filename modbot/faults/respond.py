"""Faults stage: the closed loop. At a detection, the diagnosed agent switches to a policy adapted
to the diagnosed fault, taken from a policy library built from `modbot adapt` runs, while every
other agent keeps its own (a centralized policy, one agent, switches whole).

Responses (`modbot evaluate RUN --faults S --respond ...`):
* `none`: nothing changes (zero-shot robustness);
* `oracle`: at the injected fault's onset, switch on its identity (its class and joint), the
  assumption `modbot adapt --agents affected` makes;
* `diagnosed`: switch when the diagnoser (modbot.faults.diagnosis) detects, on what it isolated;
* `oracle-late`: the oracle's switch one control step after the onset: the first step at which
  any detector could act, since a fault shows in the measurements only after the first step it
  acts in (the diagnoser reads the state the previous action reached); `diagnosed` −
  `oracle-late` is what the diagnosis costs beyond that unavoidable step.

A library file (`modbot diagnose library`) lists, per adapted run, its parent run, the fault
class and joint it was adapted to and the agents it trained; paths are relative to the file, so
a library folder can move. A diagnosis the library has no entry for falls back to `none` with a
warning in the result, never an error.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from modbot.errors import UserError
from modbot.eval.rollout import Policy
from modbot.faults.diagnosis import Calibration, Diagnoser
from modbot.spec.responses import RESPONSES, Response
from modbot.spec.base import StrictModel, read_format_json

FORMAT = "modbot-policy-library/1"
# The injected fault type → the class the diagnoser names (the oracle's identity).
CLASS_OF_FAULT = {"locked_joint": "locked", "free_joint": "free", "weak_motor": "weak",
                  "payload": "payload", "swapped_module": "model_mismatch"}


class LibraryEntry(StrictModel):
    run: str  # the adapted run folder, relative to the library file
    parent: str  # its parent run folder, relative to the library file
    fault_class: str
    joint: str | None
    agents: list[str]  # the agents the adaptation trained
    scenario: str


class PolicyLibrary(StrictModel):
    format: str = FORMAT
    entries: list[LibraryEntry]


def _relative(path: Path, folder: Path) -> str:
    return os.path.relpath(path.resolve(), folder.resolve())


def build_library(adapt_runs: list[Path], out: Path, parent: Path | None = None) -> PolicyLibrary:
    """A library of `modbot adapt` run folders, written to `out` (JSON, atomically). `parent`:
    the folder of their parent's policy, where it is not the one their configs record (a study
    adapts from a run's folder, then evaluates the run's policy copy)."""
    entries = []
    for run in adapt_runs:
        config = run / "config.yaml"
        try:
            data = yaml.safe_load(config.read_text())
            adaptation = data["adaptation"]
            fault = adaptation["scenario"]["faults"][0]
        except (OSError, yaml.YAMLError, KeyError, IndexError, TypeError):
            raise UserError(f"{run}: not a run folder of `modbot adapt` (its config.yaml has no "
                            "'adaptation' with a fault scenario).") from None
        # Relative to the adapted run folder (older runs: absolute, or as typed, beside it).
        recorded = Path(adaptation["parent_run"])
        if not recorded.is_absolute():
            recorded = next((c for c in (run / recorded, recorded, run.parent / recorded)
                             if c.is_dir()), run / recorded)
        entries.append(LibraryEntry(
            run=_relative(run, out.parent), parent=_relative(parent or recorded, out.parent),
            fault_class=CLASS_OF_FAULT.get(fault["type"], fault["type"]),
            joint=(fault.get("params") or {}).get("joint"), agents=adaptation["trained"],
            scenario=adaptation["scenario"].get("name", "")))
    library = PolicyLibrary(entries=entries)
    from modbot.files import write_atomic

    out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(out, json.dumps(library.model_dump(), indent=2) + "\n")
    return library


def load_library(path: str | Path) -> tuple[PolicyLibrary, Path]:
    """A library file and the folder its paths are relative to."""
    path = Path(path)
    return read_format_json(path, FORMAT, PolicyLibrary, "policy library",
                            "modbot diagnose library"), path.parent


class RespondingPolicy:
    """Wraps a trained run's policy; `policy()` is the Policy the episode loop runs."""

    def __init__(self, parent: Policy, parent_dir: Path, response: Response,
                 env, library: tuple[PolicyLibrary, Path] | None = None,
                 calibration: Calibration | None = None):
        if response not in RESPONSES:
            raise UserError(f"--respond {response!r}: valid choices: {', '.join(RESPONSES)}.")
        if response != "none" and library is None:
            raise UserError(f"--respond {response} needs --library (a file of `modbot diagnose "
                            "library`).")
        if response == "diagnosed" and calibration is None:
            raise UserError("--respond diagnosed needs --calibration (a file of `modbot "
                            "diagnose calibrate`).")
        self.parent, self.response, self.env = parent, response, env  # env: the FaultInjector
        self.parent_dir = Path(parent_dir).resolve()
        self.base = env.unwrapped
        self.diagnoser = Diagnoser(self.base, calibration, parent.groups) \
            if response == "diagnosed" else None
        self.entries, self.folder = ([], None) if library is None else \
            (library[0].entries, library[1])
        self._systems: dict[str, Any] = {}
        self.warnings: list[str] = []
        self.switches: list[dict[str, Any]] = []
        self._reset(0)

    def policy(self) -> Policy:
        return Policy(self._act, self._reset, self.base, self.parent.label + f" ({self.response})",
                      self.parent.groups, self.parent.system)

    # ----------------------------------------------------------------------------- episodes
    def _reset(self, seed: int) -> None:
        self.parent.reset(seed)
        self.active = None  # (system, action indices) of the switched agent(s)
        self.decided = False
        if self.diagnoser is not None:
            self.diagnoser.reset()
        for system in self._systems.values():
            system.reset_episode()

    def _identity(self, step: int) -> tuple[str, str | None, int] | None:
        """(fault class, joint, step) once a fault is known: the injected one (oracle) or the
        diagnosed one."""
        if self.response in ("oracle", "oracle-late"):
            # oracle-late: a fault that has acted for one whole control step (the step before)
            acted = step if self.response == "oracle" else step - 1
            for fault, window, name in getattr(self.env, "faults", []):
                if acted >= 0 and window.active(acted):
                    return (CLASS_OF_FAULT.get(name, name),
                            getattr(fault.params, "joint", None), step)
            return None
        if step == 0:
            return None
        d = self.diagnoser.update()  # the state the previous action reached
        return None if d is None else (d.fault_class, d.joint, step)

    def _entry(self, fault_class: str, joint: str | None) -> LibraryEntry | None:
        mine = [e for e in self.entries
                if (self.folder / e.parent).resolve() == self.parent_dir]
        exact = [e for e in mine if e.fault_class == fault_class and e.joint == joint]
        same_joint = [e for e in mine if joint is not None and e.joint == joint]
        return (exact or same_joint or [None])[0]

    def _system(self, entry: LibraryEntry):
        if entry.run not in self._systems:
            from modbot.train.runs import system_from_run

            system, _ = system_from_run(self.folder / entry.run)
            system.reset_episode()
            self._systems[entry.run] = system
        return self._systems[entry.run]

    def _decide(self, step: int) -> None:
        found = self._identity(step)
        if found is None:
            return
        self.decided = True
        fault_class, joint, at = found
        entry = self._entry(fault_class, joint)
        record = {"step": at, "fault_class": fault_class, "joint": joint,
                  "entry": None if entry is None else entry.run}
        self.switches.append(record)
        if entry is None:
            self.warnings.append(f"step {at}: no library entry for {fault_class} at {joint} of "
                                 f"{self.parent_dir.name}; responding as 'none'")
            return
        indices = sorted(i for agent in entry.agents for i in self.parent.groups.get(agent, []))
        self.active = (self._system(entry), np.array(indices, dtype=int))

    def _act(self, obs: np.ndarray, step: int) -> np.ndarray:
        if self.response != "none" and not self.decided:
            self._decide(step)
        action = np.array(self.parent.act(obs, step), dtype=float)
        if self.active is not None:
            system, indices = self.active
            adapted = system.act_deterministic(obs, step)
            action[indices] = adapted[indices]
            system.previous_action = action.copy()  # both see the action the robot got
        if self.parent.system is not None:
            self.parent.system.previous_action = action.copy()
        return action


def evaluate_response(run_dir: str | Path, faults: str, response: Response, episodes: int,
                      seed: int, library: str | Path | None = None,
                      calibration: str | Path | Calibration | None = None,
                      progress: bool = True) -> dict[str, Any]:
    """`modbot evaluate RUN --faults S --respond R`: the run's policy under the fault scenario
    with response R, on the seeded episodes every response shares. `calibration`: a file of
    `modbot diagnose calibrate`, or one made in this process for this run."""
    from modbot.eval.rollout import run_episodes
    from modbot.faults.diagnosis import load_calibration
    from modbot.faults.diagnosis_bench import _partition
    from modbot.faults.evaluate import fault_summary
    from modbot.faults.scenario import FaultInjector, load_scenario
    from modbot.train.policy import policy_from_run

    parent = policy_from_run(run_dir)
    env = FaultInjector(parent.env, load_scenario(faults, parent.env), seed=seed)
    cal = calibration
    if isinstance(calibration, (str, Path)):
        cal = load_calibration(calibration, parent.env.unwrapped, _partition(parent))
    lib = None if library is None else load_library(library)
    responder = RespondingPolicy(parent, Path(run_dir), response, env, lib, cal)
    switches_per_episode = []
    episodes_out = []
    policy = responder.policy()
    for i in range(episodes):
        before = len(responder.switches)
        episodes_out += run_episodes(env, policy, 1, seed + i, progress=False)
        switches_per_episode.append(responder.switches[before:])
    for record, switches in zip(episodes_out, switches_per_episode):
        record["response"] = switches[0] if switches else None
    return {"run_dir": str(run_dir), "faults": faults, "respond": response,
            **fault_summary(episodes_out), "episodes": episodes_out,
            "switched_episodes": sum(bool(s and s[0]["entry"]) for s in switches_per_episode),
            "warnings": sorted(set(w.split(": ", 1)[1] for w in responder.warnings))}
