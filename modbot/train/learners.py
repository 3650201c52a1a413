"""Training stage: the learners the runner drives step by step, in lockstep with the other agents.

A SAC learner is modbot's own (modbot/train/sac_model.py: networks, buffer and settings as plain
tensors; its update modbot/train/stacked_sac.py, alone or stacked with the other agents'). A PPO
learner is a real SB3 `PPO` (its own policy, optimizer and rollout buffer): the runner feeds it
its observation view, its action and its reward, and calls SB3's own `train()` when its rollout
buffer is full. Nothing of SB3's PPO update is re-implemented.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import PPO
from stable_baselines3.common.logger import Logger

from modbot.errors import UserError
from modbot.train.algorithms import ALGORITHMS
from modbot.train.checkpoint_files import read_model_file, read_npz
from modbot.train.sac_files import (SAC_SUFFIX, read_agent, read_buffer, write_agent,
                                    write_buffer)
from modbot.train.inference import NumpyActor
from modbot.train.replay import ReplayBuffer, ViewNormalization
from modbot.train.sac_model import SacModel, SacSettings
from modbot.train.sb3_private import set_progress, set_update_count
from modbot.train.split_policy import SplitHeadActorCriticPolicy
from modbot.train.stacked_sac import StackedSAC


class SpacesOnly(gym.Env):
    """Carries an agent's spaces to SB3's constructor; never stepped."""

    def __init__(self, obs_dim: int, act_dim: int):
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (obs_dim,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (act_dim,), np.float32)

    def reset(self, *, seed=None, options=None):
        return np.zeros(self.observation_space.shape, np.float32), {}

    def step(self, action):
        raise RuntimeError("SpacesOnly is never stepped: modbot's runner drives the model")


def _silent_logger() -> Logger:
    return Logger(folder=None, output_formats=[])


class Learner:
    """Base: one agent's (or one split-head learner's) model over its action cluster."""

    algorithm: str
    # True: the runner stores raw observation views and the learner normalizes its batches
    # (SAC, modbot/train/replay.py); False: it stores what the policy acted on (PPO).
    stores_raw_observations = False

    def __init__(self, name: str, obs_dim: int, act_dim: int, hp: dict[str, Any], seed: int,
                 head_sizes: list[int] | None = None, actor_obs_dim: int | None = None):
        self.name = name
        hp = dict(hp)
        net_arch = hp.pop("net_arch", [64, 64])
        self.hp = hp
        self.actor_obs_dim = actor_obs_dim  # set: a joint-action critic sees obs_dim values
        self.model = self._make_model(obs_dim, act_dim, hp, net_arch, seed, head_sizes)
        self.rng = np.random.default_rng(seed)
        self.losses: dict[str, float] = {}
        self.total_steps = 1
        self._fast = None  # NumpyActor of the current weights, rebuilt after each update

    def _make_model(self, obs_dim, act_dim, hp, net_arch, seed, head_sizes):
        raise NotImplementedError

    def set_progress(self, step: int, total: int) -> None:
        """Where training stands (a PPO learning-rate schedule reads it; SAC's rate is fixed)."""
        self.total_steps = total

    def numpy_actor(self) -> NumpyActor:
        """The current weights' NumPy actor (modbot/train/inference.py), rebuilt after updates."""
        if self._fast is None:
            self._fast = NumpyActor(self.model)
        return self._fast

    def deterministic_action(self, obs: np.ndarray) -> np.ndarray:
        """The policy's deterministic action, computed with NumPy."""
        return self.numpy_actor()(obs)


class SacLearner(Learner):
    algorithm = "sac"
    stores_raw_observations = True

    def _make_model(self, obs_dim, act_dim, hp, net_arch, seed, head_sizes):
        try:
            settings = SacSettings.from_hyperparameters({**hp, "net_arch": net_arch})
        except UserError as err:
            raise UserError(f"agent '{self.name}': {err}") from None
        self.target_q_clamp = settings.target_q_clamp
        self.train_freq, self.gradient_steps = settings.train_freq, settings.gradient_steps
        self.learning_starts = settings.learning_starts
        model = SacModel(obs_dim, act_dim, settings, seed, head_sizes, self.actor_obs_dim)
        self._init_average(model, settings.actor_average_tau)
        self._own_update: StackedSAC | None = None  # this agent's update when it trains alone
        self._own_stale = False  # its stacked weights lag the model (another update moved it)
        self._pending_moments: tuple | None = None  # (Adam moments, file) of a checkpoint
        return model

    # ------------------------------------------------------------ the averaged actor
    def _init_average(self, model: SacModel, tau: float | None) -> None:
        """`actor_average_tau` set: the deployed policy (evaluation, saved policy, ONNX, frozen
        agents) is an exponential moving average of the actor's weights, moved towards the
        current weights by `tau` after every gradient step; exploration and SAC's own losses
        keep the current actor, so training is unchanged (docs/training.md)."""
        self.average_tau = None if tau is None else float(tau)
        self.averaged_actor = None
        self.deploy_average = True  # False: numpy_actor() gives the current weights
        self._fast_average = None
        if self.average_tau is not None:
            self.averaged_actor = copy.deepcopy(model.actor)

    def numpy_actor(self) -> NumpyActor:
        if self.averaged_actor is None or not self.deploy_average:
            return super().numpy_actor()
        if self._fast_average is None:
            self._fast_average = NumpyActor(self.model, actor=self.averaged_actor)
        return self._fast_average

    # ------------------------------------------------------------ this agent's own update
    def own_update(self) -> StackedSAC:
        """The update of this agent alone (a stack of one), built when first needed; the
        trainer stacks every agent into one instead where they all train together."""
        if self._own_update is None:
            self._own_update = StackedSAC(
                [self.model], averaged_actors=[self.averaged_actor])
            if self._pending_moments is not None:
                moments, path = self._pending_moments
                try:
                    self._own_update.load_optimizer_state(moments, f"{path}: Adam moments")
                except (ValueError, TypeError, RuntimeError) as exc:
                    raise UserError(f"{exc}: the checkpoint belongs to another experiment or "
                                    "is damaged.") from None
                self._pending_moments = None
        elif self._own_stale:
            self._own_update.copy_in()
        self._own_stale = False
        return self._own_update

    def normalize_batches(self, normalization: ViewNormalization) -> None:
        """Normalize sampled batches (of the raw views the runner stores) with `normalization`."""
        self.model.replay_buffer.normalization = normalization

    def set_demonstrations(self, buffer: ReplayBuffer, share: float) -> None:
        """Mix `buffer` (a filled ReplayBuffer of this learner's shapes) into every batch."""
        self.model.replay_buffer.demonstrations = buffer
        self.model.replay_buffer.demo_share = share

    def act(self, obs: np.ndarray, step: int) -> np.ndarray:
        if step < self.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.model.act_dim)
        return self.sample_action(obs)

    def sample_action(self, obs: np.ndarray) -> np.ndarray:
        """An exploring action: a squashed-Gaussian sample of the current policy."""
        return self.own_update().act([np.asarray(obs, dtype=np.float32)])[0]

    def store(self, obs, action, reward, next_obs, terminated: bool, truncated: bool) -> None:
        self.model.replay_buffer.add(obs, next_obs, action, reward, terminated or truncated,
                                     truncated and not terminated)

    def ready(self, step: int) -> bool:
        """True when SAC's schedule takes gradient steps after env step `step`."""
        if step % self.train_freq or step <= self.learning_starts:
            return False
        return self.model.replay_buffer.size() >= self.model.settings.batch_size

    def after_stacked_update(self, losses: dict[str, float]) -> None:
        """The trainer's stacked update took gradient steps: their losses."""
        self.losses = losses

    def weights_changed(self) -> None:
        """Another update (the trainer's stack, a load) moved this model's weights."""
        self._fast = None
        self._fast_average = None
        self._own_stale = True

    def after_step(self, step: int, next_obs: np.ndarray, done: bool) -> bool:
        """Train on SAC's schedule with this agent's own update; True when it took steps."""
        if not self.ready(step):
            return False
        losses = self.own_update().train(self.gradient_steps)
        self.losses = {k: float(v[0]) for k, v in losses.items()}
        self._fast = None
        self._fast_average = None
        return True

    # ------------------------------------------------------------ checkpoints
    def save(self, folder: Path, with_buffer: bool) -> None:
        """`<name>.sac.npz` (plain arrays: modbot/train/sac_files.py), and `<name>.replay.npz`
        with the buffer."""
        write_agent(folder / f"{self.name}{SAC_SUFFIX}", self.model.state(),
                    None if self.averaged_actor is None else self.averaged_actor.state_dict(),
                    None if self._own_update is None else self._own_update.optimizer_state())
        if with_buffer:
            write_buffer(folder / f"{self.name}.replay.npz", self.model.replay_buffer)

    def load(self, folder: Path, with_buffer: bool) -> None:
        """A checkpoint's weights, temperature, update count (and moments, buffer), read
        without unpickling anything; an SB3 zip of modbot before its own SAC loads too."""
        average_keys = (None if self.averaged_actor is None
                        else tuple(self.averaged_actor.state_dict()))
        saved = read_agent(folder, self.name, average_keys)
        self.model.load_networks(saved.networks, str(saved.path), f"agent '{self.name}'")
        if saved.log_ent_coef is not None:
            self.model.log_ent_coef.copy_(saved.log_ent_coef)
        self.model.n_updates = saved.n_updates
        if self.averaged_actor is not None:
            self._set_average(saved.average, saved.path)
        self._pending_moments = (saved.moments, saved.path) if saved.moments else None
        self._own_update = None  # rebuilt from these weights (and moments) when next needed
        self.weights_changed()
        path = folder / f"{self.name}.replay.npz"
        if with_buffer and path.exists():
            read_buffer(path, self.model.replay_buffer, self.name)

    def _set_average(self, average: dict[str, np.ndarray] | None, path: Path) -> None:
        """The averaged actor's weights, or (a checkpoint from before the switch) the actor's."""
        target = self.averaged_actor.state_dict()
        if average is None:
            self.averaged_actor.load_state_dict(self.model.actor.state_dict())
            return
        if set(average) != set(target):
            raise UserError(f"{path}: its averaged actor holds {sorted(average)[:4]}..., not "
                            f"agent '{self.name}''s actor; damaged or of another experiment.")
        for key, values in target.items():
            if average[key].shape != tuple(values.shape):
                raise UserError(f"{path}: {key} of shape {average[key].shape} does not fit agent "
                                f"'{self.name}''s actor {tuple(values.shape)}; the checkpoint "
                                "belongs to another experiment or is damaged.")
        self.averaged_actor.load_state_dict({k: th.as_tensor(average[k]) for k in target})


class PpoLearner(Learner):
    """SB3's PPO, driven step by step (SB3's private API it needs: modbot/train/sb3_private.py)."""

    algorithm = "ppo"

    def _make_model(self, obs_dim, act_dim, hp, net_arch, seed, head_sizes):
        policy = "MlpPolicy"
        kwargs = {"net_arch": dict(pi=list(net_arch), vf=list(net_arch))}
        if head_sizes is not None:
            policy, kwargs["head_sizes"] = SplitHeadActorCriticPolicy, head_sizes
        model = PPO(policy, SpacesOnly(obs_dim, act_dim), policy_kwargs=kwargs, seed=seed,
                    device="cpu", verbose=0, **hp)
        model.set_logger(_silent_logger())
        self._episode_start = True
        self._pending: tuple[th.Tensor, th.Tensor, np.ndarray] | None = None
        return model

    def set_progress(self, step: int, total: int) -> None:
        self.total_steps = total
        set_progress(self.model, step, total)

    def sample_action(self, obs: np.ndarray) -> np.ndarray:
        """An exploring action (SB3's stochastic predict, clipped to the action box)."""
        action, _ = self.model.predict(obs, deterministic=False)
        return np.asarray(action, dtype=np.float64)

    def _collect_losses(self) -> None:
        self._fast = None  # the weights changed
        values = dict(self.model.logger.name_to_value)
        self.model.logger.dump()  # clears
        self.losses = {k.split("/", 1)[-1]: float(v) for k, v in values.items()
                       if k.startswith("train/") and "n_updates" not in k}

    def _save_model(self, folder: Path) -> None:
        self.model.save(folder / f"{self.name}.zip")

    def _load_model(self, folder: Path) -> None:
        """The weights, optimizer state and update count of a checkpoint, read without
        unpickling anything (modbot/train/checkpoint_files.py)."""
        path = folder / f"{self.name}.zip"
        if not path.is_file():
            raise UserError(f"{folder}: no model for agent '{self.name}' (no {path.name}).")
        params, _, data = read_model_file(path)
        expected = set(self.model.get_parameters())
        if set(params) != expected:
            raise UserError(f"{path}: holds {sorted(params)}, but agent '{self.name}' of this "
                            f"run's config needs {sorted(expected)} (a checkpoint of another "
                            "experiment?).")
        try:
            self.model.set_parameters(params, exact_match=True)
        except (RuntimeError, ValueError) as exc:  # shapes that do not fit the config
            raise UserError(f"{path}: its weights do not fit agent '{self.name}' as this run's "
                            f"config builds it ({str(exc).splitlines()[0][:300]}).") from None
        set_update_count(self.model, int(data.get("_n_updates", 0)))
        self._fast = None

    def act(self, obs: np.ndarray, step: int) -> np.ndarray:
        policy = self.model.policy
        policy.set_training_mode(False)
        with th.no_grad():
            actions, values, log_probs = policy(th.as_tensor(obs[None], dtype=th.float32))
        raw = actions.numpy()[0]
        self._pending = (values, log_probs, raw)
        return np.clip(raw, -1.0, 1.0).astype(np.float64)

    def _value(self, obs: np.ndarray) -> th.Tensor:
        with th.no_grad():
            return self.model.policy.predict_values(th.as_tensor(obs[None], dtype=th.float32))

    def store(self, obs, action, reward, next_obs, terminated: bool, truncated: bool) -> None:
        values, log_probs, raw = self._pending
        if truncated and not terminated:  # bootstrap the time limit, as SB3's PPO does
            reward = reward + self.model.gamma * float(self._value(next_obs)[0, 0])
        self.model.rollout_buffer.add(obs[None], raw[None], np.array([reward]),
                                      np.array([self._episode_start]), values, log_probs)
        self._episode_start = terminated or truncated

    def after_step(self, step: int, next_obs: np.ndarray, done: bool) -> bool:
        buffer = self.model.rollout_buffer
        if not buffer.full:
            return False
        buffer.compute_returns_and_advantage(last_values=self._value(next_obs),
                                             dones=np.array([done]))
        self.model.train()
        buffer.reset()
        self._collect_losses()
        return True

    # The rollout collected so far (a checkpoint between PPO updates), so that a resumed run
    # goes on with it instead of starting the rollout again.
    _ROLLOUT_FIELDS = ("observations", "actions", "rewards", "episode_starts", "values",
                       "log_probs")

    def save(self, folder: Path, with_buffer: bool) -> None:
        self._save_model(folder)
        if with_buffer:
            buf = self.model.rollout_buffer
            arrays = {f: getattr(buf, f)[: buf.pos] for f in self._ROLLOUT_FIELDS}
            np.savez(folder / f"{self.name}.rollout.npz", pos=buf.pos,
                     episode_start=self._episode_start, **arrays)

    def load(self, folder: Path, with_buffer: bool) -> None:
        self._load_model(folder)
        path = folder / f"{self.name}.rollout.npz"
        if not (with_buffer and path.exists()):
            return  # a checkpoint without one: the rollout starts again
        data = read_npz(path, ("pos", "episode_start", *self._ROLLOUT_FIELDS), "a PPO rollout")
        buf = self.model.rollout_buffer
        buf.reset()
        pos = int(data["pos"])
        for f in self._ROLLOUT_FIELDS:
            values, target = data[f], getattr(buf, f)
            if values.shape[1:] != target.shape[1:] or len(values) != pos or pos >= len(target):
                raise UserError(f"{path}: {f} of shape {values.shape} does not fit agent "
                                f"'{self.name}''s rollout {target.shape} at position {pos}; the "
                                "checkpoint belongs to another experiment or is damaged.")
            target[:pos] = values
        buf.pos = pos
        self._episode_start = bool(data["episode_start"])


LEARNERS = {"sac": SacLearner, "ppo": PpoLearner}
assert set(LEARNERS) == set(ALGORITHMS)
