"""Faults: fault-randomized training (experiment key `train.faults`, docs/faults.md). Each episode
draws, with probability P (optionally growing over the first `ramp_steps` training steps), one
scenario of a weighted list and runs it with that scenario's own randomization of joint,
severity and onset; otherwise the episode is nominal.

The draw is a function of the episode's reset seed and the training step alone (no generator
state of its own), so an interrupted and resumed run draws the same faults as the uninterrupted
one, and an evaluation's episodes get the same faults at every evaluation.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from modbot.envs.manipulator import ManipulatorEnv
from modbot.errors import UserError
from modbot.faults.scenario import FaultInjector, load_scenario

DRAW_STREAM = 0xFA17  # mixed into the reset seed: the draw's own random stream


class FaultRandomizer(gym.Wrapper):
    """`env` with, per episode, one scenario of `scenarios` [(name, weight)] at probability
    `probability` (× min(1, step / ramp_steps) with a ramp). `info["training_fault"]`: the
    scenario of this episode, or None."""

    def __init__(self, env: ManipulatorEnv, scenarios: list[tuple[str, float]],
                 probability: float, ramp_steps: int | None = None, where: str = "train.faults"):
        super().__init__(env)
        names = [name for name, _ in scenarios]
        weights = np.array([w for _, w in scenarios], dtype=float)
        if not len(names) or not np.isfinite(weights).all() or (weights <= 0).any():
            raise UserError(f"{where}: every scenario needs a weight > 0 (got "
                            f"{[w for _, w in scenarios]}).")
        self.names = names
        self.weights = weights / weights.sum()
        self.probability = float(probability)
        self.ramp_steps = ramp_steps
        self.training_step = 0  # the trainer's step at the next reset (the ramp reads it)
        self.injectors = []
        for name in names:
            try:
                scenario = load_scenario(name, env.unwrapped)
            except UserError as exc:
                raise UserError(f"{where}: {exc}") from None
            self.injectors.append(FaultInjector(env, scenario))
        self.current: FaultInjector | None = None
        self.current_name: str | None = None

    def probability_now(self) -> float:
        if self.ramp_steps is None:
            return self.probability
        return self.probability * min(1.0, self.training_step / self.ramp_steps)

    def draw(self, seed: int | None) -> int | None:
        """The index of this episode's scenario, or None (nominal)."""
        rng = np.random.default_rng([0 if seed is None else int(seed), DRAW_STREAM])
        if rng.random() >= self.probability_now():
            return None
        return int(rng.choice(len(self.names), p=self.weights))

    def reset(self, *, seed: int | None = None, options=None):
        if self.current is not None:
            self.current._stop_all()  # an episode cut short: its faults end here
        index = self.draw(seed)
        self.current = None if index is None else self.injectors[index]
        self.current_name = None if index is None else self.names[index]
        obs, info = (self.env if self.current is None else self.current).reset(
            seed=seed, options=options)
        return obs, {**info, "training_fault": self.current_name}

    def step(self, action):
        out = (self.env if self.current is None else self.current).step(action)
        obs, reward, terminated, truncated, info = out
        return obs, reward, terminated, truncated, {**info, "training_fault": self.current_name}

    def close(self):
        if self.current is not None:
            self.current._stop_all()
        super().close()


def randomizer_for(env: ManipulatorEnv, spec, always: bool = False,
                   where: str = "train.faults") -> FaultRandomizer:
    """The FaultRandomizer of a TrainFaultsSpec (`always`: every episode faulted, the mix of
    the faulted evaluations); `where` names the experiment file and key in errors."""
    return FaultRandomizer(env, _weighted(spec), 1.0 if always else spec.probability,
                           None if always else spec.ramp_steps, where)


def _weighted(spec) -> list[tuple[str, float]]:
    return ([(spec.scenario, 1.0)] if isinstance(spec.scenario, str)
            else [(s.name, s.weight) for s in spec.scenario])


def train_run_with_faults(spec, out, resume: bool, progress: bool = True) -> dict:
    """`modbot.train.launch.train_run` for every experiment: one with `train.faults` trains on
    its fault draws, records the demonstrations as it says, and scores every evaluation also
    under the faults (every episode faulted, the same seeds: metrics column
    success_rate_faulted); one without trains as train_run does."""
    from pathlib import Path

    from modbot.train.launch import train_run

    if spec.train.faults is None:
        return train_run(spec, Path(out), resume, progress)
    trainer = fault_trainer(spec, Path(out), resume, progress)
    return trainer.train(trainer.spec.train.steps)


def fault_trainer(spec, out, resume: bool = False, progress: bool = True):
    """The Trainer of an experiment with `train.faults`: its fault-randomized training env,
    its faulted evaluation env, its demonstrations env and the ramp's step hook."""
    from pathlib import Path

    from modbot.envs import make_env
    from modbot.spec.experiment import load_env_for
    from modbot.train.launch import run_to_train
    from modbot.train.system import build_system
    from modbot.train.trainer import Trainer

    spec, system = run_to_train(spec, Path(out), resume)
    system = system or build_system(spec)
    faults = spec.train.faults
    where = f"{spec.where()}: key 'train.faults'"
    train_env = randomizer_for(system.env, faults, where=where)
    eval_spec = (system.env.spec_config if spec.evaluation.preset is None
                 else load_env_for(spec, spec.evaluation.preset))
    faulted_eval = randomizer_for(make_env(eval_spec), faults, always=True, where=where)
    # Faulted demonstrations draw at the full probability (recorded before training starts,
    # where a ramp would still be at 0).
    demo_env = (FaultRandomizer(make_env(system.env.spec_config), _weighted(faults),
                                faults.probability, where=where)
                if faults.demonstrations == "faulted" else None)

    def before_reset(step: int) -> None:
        train_env.training_step = step

    return Trainer(spec, Path(out), resume=resume, progress=progress, system=system,
                   train_env=train_env, demonstration_env=demo_env,
                   extra_evaluations={"faulted": faulted_eval}, on_episode_start=before_reset)
