"""Training stage: an experiment → the learning system: env, partition, observation views,
normalizer and learners (and the meta-agent), with one `act` for training and for evaluation.

Shapes of learning system (partition `learners:`):
* one agent → the centralized learner (plain SB3);
* `split_head` → one learner over all clusters with one policy head per cluster;
* `independent` → one learner per agent, stepped in lockstep, each with its own buffer.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field

import numpy as np

from modbot.agents.partition import Partition, PartitionSpec, build_partition, weighted_reward
from modbot.errors import UserError, did_you_mean
from modbot.agents.views import ObservationView, build_views
from modbot.envs import make_env
from modbot.envs.manipulator import ManipulatorEnv
from modbot.spec.env import EnvSpec
from modbot.spec.experiment import ExperimentSpec, load_env_for, load_experiment_partition
from modbot.train.algorithms import (  # noqa: F401  (apply_all_agents: re-exported)
    META_DEFAULTS, apply_all_agents, check_all_agents, resolve_hyperparameters)
from modbot.train.demonstrations import Demonstrations, agent_buffer
from modbot.train.inference import BatchedActors, CompiledActors
from modbot.train.learners import LEARNERS, Learner, PpoLearner
from modbot.train.normalizer import ObservationNormalizer
from modbot.train.replay import ViewNormalization

# PPO's faithful preset (600-step rollouts, minibatches of 256) leaves a short last minibatch;
# SB3 warns about it, and that is how the original code ran.
warnings.filterwarnings("ignore", message=".*mini-batch size.*", module="stable_baselines3")
warnings.filterwarnings("ignore", message=".*You have specified a mini-batch size.*")



@dataclass
class Slot:
    """A learner and the env action indices (and observation view) it owns."""

    learner: Learner
    action_indices: np.ndarray
    view: ObservationView
    agents: tuple[str, ...]  # partition agents it stands for (several for split_head)
    reward_weights: dict[str, float] = field(default_factory=dict)
    # Joint-action critic: env action indices of the other agents, appended to the critic's
    # input (empty: the critic sees only the agent's own action).
    critic_extra: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=int))


class LearningSystem:
    def __init__(self, spec: ExperimentSpec, env: ManipulatorEnv, partition_spec: PartitionSpec,
                 partition_source: str):
        self.spec = spec
        self.env = env
        check_all_agents(spec, partition_spec)
        partition_spec = apply_all_agents(partition_spec, spec.all_agents)
        self.partition_spec = partition_spec
        action_names = tuple(s.name for s in env.action_slices)
        self.partition: Partition = build_partition(partition_spec, action_names,
                                                    partition_source)
        self.views = build_views(partition_spec, self.partition, env.observation_slices,
                                 env.robot.arm_joints)
        terms = tuple(env.reward_term_names)
        for agent, agent_spec in partition_spec.agents.items():
            for term in agent_spec.reward_terms:
                if term not in terms:  # a weight on a term the env never pays would do nothing
                    raise UserError(f"{partition_source}: agents.{agent}.reward_terms.{term}: "
                                    f"this env ({env.spec_config.task}) has no reward term "
                                    f"'{term}'. {did_you_mean(term, list(terms))}")
        norm = spec.normalize_observations
        self.normalizer = ObservationNormalizer(env.observation_space.shape[0], norm.std_floor,
                                                norm.clip, norm.enabled)
        self.slots = self._build_slots(partition_source)
        for slot in self.slots:
            if slot.learner.stores_raw_observations:  # SAC: normalized when sampled
                slot.learner.normalize_batches(ViewNormalization(lambda: self.normalizer,
                                                                 slot.view.indices))
        if spec.demonstrations is not None and (partition_spec.meta is not None or any(
                not s.learner.stores_raw_observations for s in self.slots)):
            raise UserError(f"{spec.where()}: key 'demonstrations': they are mixed into SAC "
                            f"replay batches; {partition_source} has a PPO learner or a "
                            "meta-agent, which learn on-policy. Remove `demonstrations:` or "
                            "use SAC agents only.")
        self.meta: PpoLearner | None = None
        if partition_spec.meta is not None:
            meta = partition_spec.meta
            hp = resolve_hyperparameters("ppo", meta.preset, meta.hyperparameters,
                                         f"{partition_source}: meta")
            hp.update({k: v for k, v in META_DEFAULTS.items() if k not in meta.hyperparameters})
            self.meta = PpoLearner("meta", env.observation_space.shape[0], len(self.slots), hp,
                                   spec.seed + 7919)
            self.meta_period = meta.period
        self.previous_action = np.zeros(len(action_names))
        self.meta_weights = np.ones(len(self.slots))
        self._slot_action_indices = np.concatenate([s.action_indices for s in self.slots])
        self._batched: tuple[tuple, BatchedActors | None] = ((), None)
        self._compiled: tuple[tuple, CompiledActors | None] = ((), None)
        self.use_compiled_actors = True  # False: the NumPy path (modbot bench faults compares)

    def _build_slots(self, source: str) -> list[Slot]:
        ps, part, seed = self.partition_spec, self.partition, self.spec.seed
        if ps.learners == "split_head":
            first = next(iter(ps.agents.values()))
            hp = resolve_hyperparameters(first.algorithm, first.preset, first.hyperparameters,
                                         f"{source}: agents")
            indices = np.concatenate(part.indices)
            sizes = [len(i) for i in part.indices]
            view = self.views[part.agents[0]]
            learner = LEARNERS[first.algorithm]("split", view.size, len(indices), hp, seed,
                                                head_sizes=sizes)
            return [Slot(learner, indices, view, part.agents, dict(first.reward_terms))]
        slots = []
        for i, agent in enumerate(part.agents):
            a = ps.agents[agent]
            hp = resolve_hyperparameters(a.algorithm, a.preset, a.hyperparameters,
                                         f"{source}: agents.{agent}")
            view = self.views[agent]
            extra = (np.setdiff1d(np.arange(len(part.action_names)), part.indices[i])
                     if a.critic == "joint_action" else np.zeros(0, dtype=int))
            learner = LEARNERS[a.algorithm](
                agent, view.size + len(extra), len(part.indices[i]), hp, seed + 1000 * i,
                actor_obs_dim=view.size if len(extra) else None)
            slots.append(Slot(learner, part.indices[i], view, (agent,), dict(a.reward_terms),
                              extra))
        return slots

    @property
    def has_joint_critic(self) -> bool:
        return any(len(s.critic_extra) for s in self.slots)

    @staticmethod
    def with_actions(slot: Slot, view: np.ndarray, action: np.ndarray | None) -> np.ndarray:
        """The model input of a slot: its view, then (joint-action critic) the others' actions;
        zeros when acting, since the actor reads only the view."""
        if not len(slot.critic_extra):
            return view
        tail = np.zeros(len(slot.critic_extra)) if action is None else action[slot.critic_extra]
        return np.concatenate([view, tail]).astype(np.float32)

    @property
    def learners(self) -> list[Learner]:
        return [s.learner for s in self.slots] + ([self.meta] if self.meta else [])

    # ---------------------------------------------------------------------------------- acting
    def observe(self, raw_obs: np.ndarray) -> list[np.ndarray]:
        """Each slot's actor input (its observation view)."""
        norm = self.normalizer(raw_obs)  # float32 already
        return [slot.view(norm, self.previous_action) for slot in self.slots]

    def stored_views(self, raw_obs: np.ndarray, normalized: list[np.ndarray]) -> list[np.ndarray]:
        """What each slot stores for this observation: the raw view for learners that normalize
        their sampled batches (SAC), the normalized view it acted on otherwise (PPO)."""
        raw = None
        out = []
        for slot, view in zip(self.slots, normalized):
            if slot.learner.stores_raw_observations:
                if raw is None:
                    raw = raw_obs.astype(np.float32)
                view = slot.view(raw, self.previous_action)
            out.append(view)
        return out

    def load_demonstrations(self, demos: Demonstrations, share: float) -> None:
        """Give each learner its own cut of the demonstrations (demonstrations.agent_buffer)."""
        for slot in self.slots:
            rewards = weighted_reward(demos.rewards, demos.terms, slot.reward_weights)
            buffer = agent_buffer(demos, slot.view.buffer_indices, slot.action_indices,
                                  slot.critic_extra, rewards)
            slot.learner.set_demonstrations(buffer, share)

    def deterministic_parts(self, views: list[np.ndarray]) -> list[np.ndarray]:
        return [s.learner.deterministic_action(self.with_actions(s, v, None))
                for s, v in zip(self.slots, views)]

    def _actors(self) -> tuple:
        """The current weights' NumPy actors. The caches below hold these objects (not their
        ids, which a rebuilt actor may reuse) and compare them by identity."""
        return tuple(s.learner.numpy_actor() for s in self.slots)

    def batched_actors(self) -> BatchedActors | None:
        """All agents' actors as one batch (inference.BatchedActors), for the current weights;
        None for a single learner or actors of different shapes."""
        if len(self.slots) < 2:
            return None
        actors = self._actors()
        cached, batched = self._batched
        if len(cached) != len(actors) or any(a is not b for a, b in zip(cached, actors)):
            try:
                batched = BatchedActors(list(actors), [s.view.buffer_indices for s in self.slots])
            except ValueError:  # different hidden sizes or activations: one actor at a time
                batched = None
            self._batched = (actors, batched)
        return batched

    def compiled_actors(self) -> CompiledActors | None:
        """Normalizer, actors and joint action in one compiled call (inference.CompiledActors),
        for the current weights and statistics; None with a meta-agent, or where not compiled."""
        if self.meta is not None or not self.use_compiled_actors:
            return None
        norm = self.normalizer
        key = (*self._actors(), norm.mean, norm.cached_std() if norm.enabled else None)
        cached, compiled = self._compiled
        if len(cached) != len(key) or any(a is not b for a, b in zip(cached, key)):
            compiled = CompiledActors.build(
                list(key[:-2]), [s.view.buffer_indices for s in self.slots],
                [s.action_indices for s in self.slots], norm, len(self.previous_action))
            self._compiled = (key, compiled)
        return compiled

    def joint_action(self, cluster_actions: list[np.ndarray] | np.ndarray) -> np.ndarray:
        """The env action from each slot's part (a list, or all parts concatenated)."""
        action = np.zeros(len(self.partition.action_names))
        if self.meta is None:  # no weighting: one scatter
            action[self._slot_action_indices] = (cluster_actions if isinstance(
                cluster_actions, np.ndarray) else np.concatenate(cluster_actions))
            return action
        if isinstance(cluster_actions, np.ndarray):
            cluster_actions = np.split(cluster_actions, np.cumsum(
                [len(s.action_indices) for s in self.slots])[:-1])
        n_arm = self.env.n_arm
        for slot, part, w in zip(self.slots, cluster_actions, self.meta_weights):
            scaled = part.copy()
            # The meta-agent weighs velocity commands only; the gripper passes through.
            scaled[slot.action_indices < n_arm] *= w
            action[slot.action_indices] = scaled
        return action

    def act_deterministic(self, raw_obs: np.ndarray, step_in_episode: int) -> np.ndarray:
        compiled = self.compiled_actors()
        if compiled is not None:
            self.previous_action = action = compiled(raw_obs, self.previous_action)
            return action
        norm = self.normalizer(raw_obs)
        if self.meta is not None and step_in_episode % self.meta_period == 0:
            meta_action = self.meta.deterministic_action(norm)
            self.meta_weights = 0.5 * (np.clip(meta_action, -1, 1) + 1.0)
        batched = self.batched_actors()
        if batched is not None:
            parts = batched(norm, self.previous_action)
        else:
            parts = self.deterministic_parts([slot.view(norm, self.previous_action)
                                              for slot in self.slots])
        action = self.joint_action(parts)
        self.previous_action = action
        return action

    def reset_episode(self) -> None:
        self.previous_action = np.zeros(len(self.partition.action_names))
        self.meta_weights = np.ones(len(self.slots))

    def agent_reward(self, slot: Slot, reward: float, terms: dict[str, float]) -> float:
        return float(weighted_reward(reward, terms, slot.reward_weights))


def build_system(spec: ExperimentSpec, env_spec: EnvSpec | None = None) -> LearningSystem:
    env_spec = env_spec or load_env_for(spec)
    env = make_env(env_spec)
    partition_spec, source = load_experiment_partition(spec)
    try:
        return LearningSystem(spec, env, partition_spec, source)
    except UserError as err:  # the partition does not fit this robot: name the experiment too
        if str(err).startswith(source):
            raise UserError(f"{spec._source or f'experiment {spec.name!r}'}: key 'partition' "
                            f"({spec.partition!r}): {err}") from None
        raise
