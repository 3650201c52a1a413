"""Agents stage: a PettingZoo `ParallelEnv` view of any experiment, so that other multi-agent
libraries can drive modbot's env: one PettingZoo agent per partition agent, each with its own
observation view and action cluster; rewards are shared, or weighted by the agent's own terms.

    env = modbot.make_parallel_env("scenarios/experiments/paper/two-sac.yaml")
"""

from __future__ import annotations

import functools
from collections import namedtuple

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from modbot.agents.partition import build_partition, weighted_reward
from modbot.agents.views import build_views, gather_layout
from modbot.compiled import load_extension
from modbot.envs import make_env
from modbot.sim.indices import as_slice
from modbot.spec.experiment import load_env_for, load_experiment_partition, load_experiment_spec


def _start_length(target) -> tuple[int, int]:
    """(start, length) of a contiguous slice, else (-1, 0): the compiled step copies into the
    former directly and leaves anything else to NumPy."""
    if isinstance(target, slice) and target.step in (None, 1):
        return target.start, target.stop - target.start
    return -1, 0


StepPlan = namedtuple("StepPlan", "targets joint step agents buffer views weighted owner "
                                   "terms_key agents_attr")


class ModbotParallelEnv(ParallelEnv):
    metadata = {"name": "modbot_parallel_v0", "render_modes": []}

    def __init__(self, experiment: str, compiled: bool = True, wrap=None):
        """`wrap`: a function of the env → a gymnasium wrapper of it that every step and reset
        go through (e.g. modbot.faults' FaultInjector, which `modbot.make_parallel_env(...,
        faults=...)` passes); its observations are what the agents' views gather from."""
        spec, _ = load_experiment_spec(experiment)
        self.env = make_env(load_env_for(spec))
        self.wrapped = wrap(self.env) if wrap is not None else None
        partition_spec, source = load_experiment_partition(spec)
        action_names = tuple(s.name for s in self.env.action_slices)
        self.partition = build_partition(partition_spec, action_names, source)
        self.views = build_views(partition_spec, self.partition, self.env.observation_slices,
                                 self.env.robot.arm_joints)
        self.reward_weights = {a: dict(partition_spec.agents[a].reward_terms)
                               for a in self.partition.agents}
        # partition.weighted_reward, laid out for the compiled step: (agent, ((term, w − 1), ...))
        self._weighted = tuple((a, tuple((k, float(wk) - 1.0) for k, wk in w.items() if wk != 1.0))
                               for a, w in self.reward_weights.items() if w)
        self.possible_agents = list(self.partition.agents)
        self.agents: list[str] = []
        # Hot path (modbot bench train): the env observes into the head of `_buffer`, the
        # agents' joint action is assembled in its tail (it is the previous action every view
        # may observe), and one gather copies out every agent's view.
        n_obs, n_act = self.env.observation_space.shape[0], len(action_names)
        self._buffer = self.env.reserve_observation_tail(n_act)
        self._joint_action = self._buffer[n_obs:]
        self._index, self._agent_slices = gather_layout(self.views)
        # Contiguous clusters are written through slices (a fancy-index write costs 3× more).
        self._targets = tuple((agent, as_slice(idx))
                              for agent, idx in zip(self.partition.agents, self.partition.indices))
        # The same step compiled (parallel_step.c), where it builds: a fifth of the overhead.
        # compiled=False runs the Python twin (tests and modbot bench train compare them).
        self._compiled = load_extension("modbot_parallel_step") if compiled else None
        targets = tuple((agent, target, *_start_length(target)) for agent, target in self._targets)
        views = tuple((agent, np.ascontiguousarray(self._index[s], dtype=np.intp))
                      for agent, s in self._agent_slices)
        self._n_obs = n_obs
        step_in_place = self.env.step_in_place if self.wrapped is None else self._wrapped_step
        # Named fields, in the order the compiled step reads them (its PLAN_FIELDS).
        self._plan = StepPlan(targets=targets, joint=self._joint_action, step=step_in_place,
                              agents=tuple(self.possible_agents), buffer=self._buffer,
                              views=views, weighted=self._weighted, owner=self,
                              terms_key="reward_terms", agents_attr="agents")
        if self._compiled is not None and tuple(self._compiled.PLAN_FIELDS) != StepPlan._fields:
            raise RuntimeError(f"parallel_step.c reads {self._compiled.PLAN_FIELDS}, the plan "
                               f"has {StepPlan._fields}")

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-np.inf, np.inf, (self.views[agent].size,), np.float64)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-1.0, 1.0, (self.partition.size(agent),), np.float32)

    def _observations(self) -> dict[str, np.ndarray]:
        if self._compiled is not None:
            return self._compiled.observe(self._plan)
        flat = self._buffer.take(self._index)  # one fresh array; each agent gets a view of it
        return {agent: flat[s] for agent, s in self._agent_slices}

    def _wrapped_step(self, joint: np.ndarray):
        """`step_in_place` through the wrapper: its observation into the buffer's head."""
        obs, reward, terminated, truncated, info = self.wrapped.step(joint)
        self._buffer[:self._n_obs] = obs
        return reward, terminated, truncated, info

    def reset(self, seed=None, options=None):
        if self.wrapped is not None:
            obs, info = self.wrapped.reset(seed=seed)
            self._buffer[:self._n_obs] = obs
        else:
            _, info = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._joint_action[:] = 0.0
        return self._observations(), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        if self._compiled is not None and self.agents:
            return self._compiled.step(self._plan, actions)
        return self._step_python(actions)

    def _step_python(self, actions: dict[str, np.ndarray]):
        joint = self._joint_action
        for agent, target in self._targets:
            joint[target] = actions[agent]
        reward, terminated, truncated, info = self._plan.step(joint)
        agents = self.agents
        rewards = dict.fromkeys(agents, reward)
        if self._weighted:  # the agents that weigh their own terms (the compiled step: the same)
            terms = info["reward_terms"]
            for agent, _ in self._weighted:
                if agent in rewards:
                    rewards[agent] = weighted_reward(reward, terms, self.reward_weights[agent])
        observations = self._observations()
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        infos = dict.fromkeys(agents, info)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def close(self):
        (self.wrapped or self.env).close()


def make_parallel_env(experiment: str, compiled: bool = True, wrap=None) -> ModbotParallelEnv:
    return ModbotParallelEnv(experiment, compiled, wrap)
