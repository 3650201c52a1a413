"""Faults stage: fault scenarios (`scenarios/faults/*.yaml`) → a gymnasium wrapper that injects
them, with per-episode randomization of joint, onset and severity.

```yaml
name: locked-wrist
description: Joint 6 locks at its angle 200 steps into the episode.
faults:
  - type: locked_joint
    params: {joint: panda_joint6}
    onset_step: 200          # control step; default 0
    duration_steps: null     # null: to the end of the episode
    randomize:               # per episode: a list → one of its values, [low, high] → uniform
      onset_step: [150, 250]
```
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from pydantic import ValidationError

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError, did_you_mean
from modbot.faults.base import Fault, FaultWindow
from modbot.faults.library import FAULTS
from modbot.spec.base import format_validation_error, read_yaml, resolve_scenario, validate
from modbot.spec.faults import FaultEntry, FaultScenario  # noqa: F401  (the scenario schema)


def _sample(choices: list[Any], rng: np.random.Generator, integer: bool) -> Any:
    """Two numbers are a range [low, high] (uniform); anything else is a list of choices."""
    numeric = len(choices) == 2 and all(isinstance(c, (int, float)) and not isinstance(c, bool)
                                        for c in choices)
    if numeric:
        low, high = choices
        if integer:
            return int(rng.integers(int(low), int(high) + 1))
        return float(rng.uniform(low, high))
    return choices[int(rng.integers(len(choices)))]


def check_scenario(scenario: FaultScenario, env: ManipulatorEnv, source: str) -> None:
    """Validate every entry against its fault's parameters, the robot and the episode length."""
    for i, entry in enumerate(scenario.faults):
        where = f"{source}: faults[{i}]"
        if entry.type not in FAULTS:
            raise UserError(f"{where}.type: unknown fault '{entry.type}'. "
                            f"{did_you_mean(entry.type, list(FAULTS))}")
        cls = FAULTS[entry.type]
        for key, choices in entry.randomize.items():
            if key not in ("onset_step", "duration_steps") and key not in cls.Params.model_fields:
                valid = ["onset_step", "duration_steps", *cls.Params.model_fields]
                raise UserError(f"{where}.randomize: unknown key '{key}'. {did_you_mean(key, valid)}")
            if not choices:
                raise UserError(f"{where}.randomize.{key}: no values to choose from.")
            numeric = len(choices) == 2 and all(isinstance(c, (int, float)) and
                                                not isinstance(c, bool) for c in choices)
            if numeric and choices[0] > choices[1]:
                raise UserError(f"{where}.randomize.{key}: the range [{choices[0]}, "
                                f"{choices[1]}] is empty (two numbers are [low, high]).")
            if key in ("onset_step", "duration_steps") and not all(
                    isinstance(c, int) and not isinstance(c, bool) and c >= (key == "duration_steps")
                    for c in choices):
                raise UserError(f"{where}.randomize.{key}: {choices!r}: control steps are "
                                f"whole numbers ≥ {int(key == 'duration_steps')}.")
        onsets = [entry.onset_step] + [v for v in entry.randomize.get("onset_step", [])
                                       if isinstance(v, (int, float))]
        if max(onsets) >= env.episode_steps:
            raise UserError(f"{where}.onset_step: {max(onsets)} is at or after the end of the "
                            f"episode ({env.episode_steps} steps).")
        # Validate the parameters with every randomized extreme.
        variants = [dict(entry.params)]
        for key, choices in entry.randomize.items():
            if key in cls.Params.model_fields:
                variants += [{**entry.params, key: c} for c in choices]
        for params in variants:
            try:
                p = cls.Params.model_validate(params)
            except ValidationError as exc:
                raise UserError(format_validation_error(exc, cls.Params, f"{where}.params")
                                ) from None
            for field in ("joint",):
                if hasattr(p, field):
                    names = list(env.robot.arm_joints)
                    if getattr(p, field) not in names:
                        raise UserError(f"{where}.params.joint: unknown joint "
                                        f"'{getattr(p, field)}'. {did_you_mean(p.joint, names)}")
            cls.check_robot(p, env.robot, f"{where}.params")


def load_scenario(name_or_path: str, env: ManipulatorEnv) -> FaultScenario:
    path = resolve_scenario(name_or_path, "faults")
    scenario = validate(FaultScenario, read_yaml(path), str(path))
    check_scenario(scenario, env, str(path))
    return scenario


class FaultFigures:
    """An episode's fault figures (modbot.envs.figures' protocol): the step of the first
    fault's onset (None: no fault started) and, after a mid-episode onset, the steps from it to
    the first step that grasps or succeeds again (recovery; None: never)."""

    def reset(self, info: dict[str, Any]) -> None:
        self.onset = next((e["step"] for e in info.get("fault_events", [])
                           if e["event"] == "onset"), None)
        self.recovery = None

    def step(self, steps: int, info: dict[str, Any]) -> None:
        for event in info.get("fault_events", []):
            if event["event"] == "onset" and self.onset is None:
                self.onset = event["step"]
        if self.onset is not None and self.onset > 0 and self.recovery is None \
                and steps >= self.onset and (info.get("success") or info.get("grasp")):
            self.recovery = steps - self.onset

    def result(self) -> dict[str, Any]:
        return {"fault_onset": self.onset, "recovery_time": self.recovery}


class FaultInjector(gym.Wrapper):
    """Injects a scenario's faults into a modbot env; `info["faults"]` lists the active ones and
    `info["fault_events"]` the onsets and ends of this step."""

    def __init__(self, env: ManipulatorEnv, scenario: FaultScenario, seed: int = 0):
        super().__init__(env)
        self.base: ManipulatorEnv = env.unwrapped
        self.scenario = scenario
        self.rng = np.random.default_rng(seed)
        self.faults: list[tuple[Fault, FaultWindow, str]] = []
        self.active: list[Fault] = []
        self.step_index = 0

    def episode_figures(self) -> list:
        """The task's figure collectors and the fault figures (FaultFigures)."""
        return [*self.env.episode_figures(), FaultFigures()]

    def _instantiate(self) -> None:
        self.faults = []
        for entry in self.scenario.faults:
            cls = FAULTS[entry.type]
            params = dict(entry.params)
            window = {"onset_step": entry.onset_step, "duration_steps": entry.duration_steps}
            for key, choices in entry.randomize.items():
                integer = key in ("onset_step", "duration_steps") or isinstance(choices[0], int)
                value = _sample(choices, self.rng, integer)
                (window if key in window else params)[key] = value
            self.faults.append((cls(cls.Params.model_validate(params), self.base, self.rng),
                                FaultWindow(**window), entry.type))

    def _stop_all(self) -> None:
        for fault in self.active:
            fault.stop()
        self.active = []
        self.base.motors.reset()

    def _update(self, step: int) -> list[dict[str, Any]]:
        events = []
        for fault, window, name in self.faults:
            on = window.active(step)
            if on and fault not in self.active:
                fault.start()
                self.active.append(fault)
                events.append({"fault": name, "event": "onset", "step": step})
            elif not on and fault in self.active:
                fault.stop()
                self.active.remove(fault)
                events.append({"fault": name, "event": "end", "step": step})
        self._set_motors()  # also for code that steps the base env directly
        return events

    def _set_motors(self) -> None:
        """The motor map of this control step: the active motor faults composed in order."""
        motors = self.base.motors
        motors.reset()
        for f in self.active:
            if f.uses_motor:
                f.motor(motors)

    def _observe(self, obs: np.ndarray) -> np.ndarray:
        for f in self.active:
            if f.uses_observation:
                obs = f.observation(obs, self.step_index)
        return obs

    def reset(self, *, seed: int | None = None, options=None):
        self._stop_all()
        if seed is not None:
            self.rng = np.random.default_rng(seed + 7_777_777)
        obs, info = self.env.reset(seed=seed, options=options)
        self._instantiate()
        self.step_index = 0
        events = self._update(0)
        info = {**info, "faults": [n for f, _, n in self.faults if f in self.active],
                "fault_events": events}
        return self._observe(obs), info

    def step(self, action):
        action = np.asarray(action, dtype=float)
        for f in self.active:
            if f.uses_action:
                action = f.action(action, self.step_index)
        self._set_motors()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.step_index += 1
        events = self._update(self.step_index) if not (terminated or truncated) else []
        obs = self._observe(obs)
        info = {**info, "faults": [n for f, _, n in self.faults if f in self.active],
                "fault_events": events}
        if terminated or truncated:
            self._stop_all()
        return obs, reward, terminated, truncated, info

    def close(self):
        self._stop_all()
        super().close()
