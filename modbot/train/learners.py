"""Training stage: one SB3 model driven step by step in lockstep with the other agents.

Each learner is a real SB3 `SAC` or `PPO` (its own policy, optimizer and buffer); the runner
feeds it its own observation view, its own action, its reward, and calls SB3's own `train()` on
the learner's schedule: SAC every `train_freq` steps for `gradient_steps`, PPO when its rollout
buffer is full. Nothing of SB3's update code is re-implemented.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.logger import Logger

from modbot.errors import UserError
from modbot.train.algorithms import ALGORITHMS
from modbot.train.checkpoint_files import read_model_file
from modbot.train.inference import NumpyActor
from modbot.train.replay import ModbotReplayBuffer, ViewNormalization
from modbot.train.sac_policy import ModbotSACPolicy
from modbot.train.sb3_private import clamp_target_critic, set_progress, set_update_count
from modbot.train.split_policy import (JointActionCriticSACPolicy, SplitHeadActorCriticPolicy,
                                       SplitHeadSACPolicy)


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
    """Base: an SB3 model for one agent (or one split-head learner) over its action cluster."""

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
        self.model = self._make_model(SpacesOnly(obs_dim, act_dim), hp, net_arch, seed,
                                      head_sizes)
        self.model.set_logger(_silent_logger())
        self.rng = np.random.default_rng(seed)
        self.losses: dict[str, float] = {}
        self.total_steps = 1
        self._fast = None  # NumpyActor of the current weights, rebuilt after each update

    def _make_model(self, env, hp, net_arch, seed, head_sizes):
        raise NotImplementedError

    def set_progress(self, step: int, total: int) -> None:
        self.total_steps = total
        set_progress(self.model, step, total)

    def _collect_losses(self) -> None:
        self._fast = None  # the weights changed
        values = dict(self.model.logger.name_to_value)
        self.model.logger.dump()  # clears
        self.losses = {k.split("/", 1)[-1]: float(v) for k, v in values.items()
                       if k.startswith("train/") and "n_updates" not in k}

    def save(self, folder: Path, with_buffer: bool) -> None:
        self.model.save(folder / f"{self.name}.zip")

    def load(self, folder: Path, with_buffer: bool) -> None:
        """The weights, optimizer states, temperature and update count of a checkpoint, read
        without unpickling anything (modbot/train/checkpoint_files.py)."""
        path = folder / f"{self.name}.zip"
        params, variables, data = read_model_file(path)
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
        if hasattr(self.model, "log_ent_coef") and "log_ent_coef" in variables:
            with th.no_grad():
                self.model.log_ent_coef.copy_(variables["log_ent_coef"])
        self._fast = None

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

    def _make_model(self, env, hp, net_arch, seed, head_sizes):
        clamp = hp.pop("target_q_clamp", None)
        self.target_q_clamp = None if clamp is None else float(clamp)
        average_tau = hp.pop("actor_average_tau", None)
        self.train_freq = int(hp.pop("train_freq", 1))
        self.gradient_steps = int(hp.pop("gradient_steps", 1))
        self.learning_starts = int(hp.get("learning_starts", 0))
        policy = ModbotSACPolicy
        kwargs = {"net_arch": net_arch,
                  "critic_layer_norm": bool(hp.pop("critic_layer_norm", False))}
        if head_sizes is not None:
            policy, kwargs["head_sizes"] = SplitHeadSACPolicy, head_sizes
        if self.actor_obs_dim is not None:
            policy, kwargs["actor_obs_dim"] = JointActionCriticSACPolicy, self.actor_obs_dim
        model = SAC(policy, env, policy_kwargs=kwargs, seed=seed, device="cpu", verbose=0,
                    train_freq=self.train_freq, gradient_steps=self.gradient_steps,
                    replay_buffer_class=ModbotReplayBuffer, **hp)
        if clamp is not None:
            clamp_target_critic(model, float(clamp))
        self._init_average(model, average_tau)
        return model

    # ------------------------------------------------------------ the averaged actor
    def _init_average(self, model: SAC, tau: float | None) -> None:
        """`actor_average_tau` set: the deployed policy (evaluation, saved policy, ONNX, frozen
        agents) is an exponential moving average of the actor's weights, moved towards the
        current weights by `tau` after every gradient step; exploration and SAC's own losses
        keep the current actor, so training is unchanged (docs/training.md)."""
        self.average_tau = None if tau is None else float(tau)
        self.averaged_actor = None
        self.deploy_average = True  # False: numpy_actor() gives the current weights
        self._fast_average = None
        if self.average_tau is not None:
            self.averaged_actor = copy.deepcopy(model.actor).requires_grad_(False)

    @th.no_grad()
    def update_average(self, gradient_steps: int) -> None:
        """Move the average towards the current weights, as `gradient_steps` steps of weight
        tau would if the weights had been where they are now at each of them."""
        if self.averaged_actor is None:
            return
        weight = 1.0 - (1.0 - self.average_tau) ** gradient_steps
        averaged = list(self.averaged_actor.parameters())
        th._foreach_lerp_(averaged, list(self.model.actor.parameters()), weight)
        self._fast_average = None

    def numpy_actor(self) -> NumpyActor:
        if self.averaged_actor is None or not self.deploy_average:
            return super().numpy_actor()
        if self._fast_average is None:
            self._fast_average = NumpyActor(self.model, actor=self.averaged_actor)
        return self._fast_average

    def normalize_batches(self, normalization: ViewNormalization) -> None:
        """Normalize sampled batches (of the raw views the runner stores) with `normalization`."""
        self.model.replay_buffer.normalization = normalization

    def set_demonstrations(self, buffer, share: float) -> None:
        """Mix `buffer` (a filled ReplayBuffer of this learner's shapes) into every batch."""
        self.model.replay_buffer.demonstrations = buffer
        self.model.replay_buffer.demo_share = share

    def act(self, obs: np.ndarray, step: int) -> np.ndarray:
        if step < self.learning_starts:
            return self.rng.uniform(-1.0, 1.0, self.model.action_space.shape)
        action, _ = self.model.predict(obs, deterministic=False)
        return np.asarray(action, dtype=np.float64)

    def store(self, obs, action, reward, next_obs, terminated: bool, truncated: bool) -> None:
        done = terminated or truncated
        self.model.replay_buffer.add(
            obs[None], next_obs[None], action[None].astype(np.float32), np.array([reward]),
            np.array([done]), [{"TimeLimit.truncated": truncated and not terminated}])

    def ready(self, step: int) -> bool:
        """True when SAC's schedule takes gradient steps after env step `step`."""
        if step % self.train_freq or step <= self.learning_starts:
            return False
        return self.model.replay_buffer.size() >= self.model.batch_size

    def after_stacked_update(self, losses: dict[str, float]) -> None:
        """The stacked update (outside SB3's `train()`, which also moves the averaged actor)
        took gradient steps: its losses."""
        self.losses = losses

    def weights_changed(self) -> None:
        """The stacked update copied new weights (and their average) into this model."""
        self._fast = None
        self._fast_average = None

    def after_step(self, step: int, next_obs: np.ndarray, done: bool) -> bool:
        """Train on SAC's schedule; True when gradient steps were taken."""
        if not self.ready(step):
            return False
        self.model.train(gradient_steps=self.gradient_steps, batch_size=self.model.batch_size)
        self._collect_losses()
        self.update_average(self.gradient_steps)
        return True

    _BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones",
                      "timeouts")

    def _average_path(self, folder: Path) -> Path:
        return folder / f"{self.name}.actor_average.npz"

    def save(self, folder: Path, with_buffer: bool) -> None:
        super().save(folder, with_buffer)
        if self.averaged_actor is not None:
            np.savez(self._average_path(folder), **{
                k: v.numpy() for k, v in self.averaged_actor.state_dict().items()})
        if with_buffer:
            # Only the filled part: SB3's own pickle would write the whole allocated buffer.
            buf = self.model.replay_buffer
            n = buf.size()
            arrays = {f: getattr(buf, f)[:n] for f in self._BUFFER_FIELDS}
            np.savez(folder / f"{self.name}.replay.npz", pos=buf.pos, full=buf.full, **arrays)

    def load(self, folder: Path, with_buffer: bool) -> None:
        super().load(folder, with_buffer)
        self._load_average(folder)
        path = folder / f"{self.name}.replay.npz"
        if with_buffer and path.exists():
            from modbot.train.checkpoint_files import read_npz

            data = read_npz(path, ("pos", "full", *self._BUFFER_FIELDS), "a replay buffer")
            buf = self.model.replay_buffer
            for f in self._BUFFER_FIELDS:
                values, target = data[f], getattr(buf, f)
                if values.shape[1:] != target.shape[1:] or len(values) > len(target):
                    raise UserError(f"{path}: {f} of shape {values.shape} does not fit agent "
                                    f"'{self.name}''s buffer {target.shape}; the checkpoint "
                                    "belongs to another experiment or is damaged.")
                target[: len(values)] = values
            pos, stored = data["pos"], len(data["observations"])
            if pos.shape != () or not 0 <= int(pos) <= len(buf.observations) or (
                    not bool(data["full"]) and int(pos) != stored):
                raise UserError(f"{path}: position {pos.tolist()!r} does not fit its "
                                f"{stored} stored transitions in agent '{self.name}''s buffer of "
                                f"{len(buf.observations)}; the checkpoint is damaged.")
            buf.pos, buf.full = int(pos), bool(data["full"])

    def _load_average(self, folder: Path) -> None:
        if self.averaged_actor is None:
            return
        from modbot.train.checkpoint_files import read_npz

        path = self._average_path(folder)
        if not path.is_file():  # a checkpoint from before the switch: start at its weights
            self.averaged_actor.load_state_dict(self.model.actor.state_dict())
            self._fast_average = None
            return
        target = self.averaged_actor.state_dict()
        data = read_npz(path, tuple(target), "an averaged actor")
        for key, values in target.items():
            if data[key].shape != tuple(values.shape):
                raise UserError(f"{path}: {key} of shape {data[key].shape} does not fit agent "
                                f"'{self.name}''s actor {tuple(values.shape)}; the checkpoint "
                                "belongs to another experiment or is damaged.")
        self.averaged_actor.load_state_dict({k: th.as_tensor(data[k]) for k in target})
        self._fast_average = None


class PpoLearner(Learner):
    algorithm = "ppo"

    def _make_model(self, env, hp, net_arch, seed, head_sizes):
        policy = "MlpPolicy"
        kwargs = {"net_arch": dict(pi=list(net_arch), vf=list(net_arch))}
        if head_sizes is not None:
            policy, kwargs["head_sizes"] = SplitHeadActorCriticPolicy, head_sizes
        model = PPO(policy, env, policy_kwargs=kwargs, seed=seed, device="cpu", verbose=0, **hp)
        self._episode_start = True
        self._pending: tuple[th.Tensor, th.Tensor, np.ndarray] | None = None
        return model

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
        super().save(folder, with_buffer)
        if with_buffer:
            buf = self.model.rollout_buffer
            arrays = {f: getattr(buf, f)[: buf.pos] for f in self._ROLLOUT_FIELDS}
            np.savez(folder / f"{self.name}.rollout.npz", pos=buf.pos,
                     episode_start=self._episode_start, **arrays)

    def load(self, folder: Path, with_buffer: bool) -> None:
        super().load(folder, with_buffer)
        path = folder / f"{self.name}.rollout.npz"
        if not (with_buffer and path.exists()):
            return  # a checkpoint without one: the rollout starts again
        from modbot.train.checkpoint_files import read_npz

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
