"""Agents stage: a PettingZoo `ParallelEnv` view of any experiment, so that other multi-agent
libraries can drive modbot's env: one PettingZoo agent per partition agent, each with its own
observation view and action cluster; rewards are shared, or weighted by the agent's own terms.

    env = modbot.make_parallel_env("scenarios/experiments/paper/two-sac.yaml")
"""

from __future__ import annotations

import functools

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from modbot.agents.partition import build_partition, load_partition_spec
from modbot.agents.views import ViewGather, build_views
from modbot.envs import make_env
from modbot.sim.indices import as_slice
from modbot.spec.experiment import load_experiment_spec


class ModbotParallelEnv(ParallelEnv):
    metadata = {"name": "modbot_parallel_v0", "render_modes": []}

    def __init__(self, experiment: str):
        from modbot.train.system import load_env_for

        spec, _ = load_experiment_spec(experiment)
        self.env = make_env(load_env_for(spec))
        partition_spec, source = load_partition_spec(spec.partition)
        action_names = tuple(s.name for s in self.env.action_slices)
        self.partition = build_partition(partition_spec, action_names, source)
        self.views = build_views(partition_spec, self.partition, self.env.observation_slices,
                                 self.env.robot.arm_joints)
        self._gather = ViewGather(self.views)
        self.reward_weights = {a: dict(partition_spec.agents[a].reward_terms)
                               for a in self.partition.agents}
        self._weighted = [(a, [(k, wk - 1.0) for k, wk in w.items() if wk != 1.0])
                          for a, w in self.reward_weights.items() if w]
        self.possible_agents = list(self.partition.agents)
        self.agents: list[str] = []
        self._previous = np.zeros(len(action_names))
        # Contiguous clusters are written through slices (a fancy-index write costs 3× more).
        self._targets = [(agent, as_slice(idx))
                         for agent, idx in zip(self.partition.agents, self.partition.indices)]
        self._in_order = np.array_equal(np.concatenate(self.partition.indices),
                                        np.arange(len(action_names)))

    @functools.lru_cache(maxsize=None)
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-np.inf, np.inf, (self.views[agent].size,), np.float64)

    @functools.lru_cache(maxsize=None)
    def action_space(self, agent: str) -> gym.spaces.Box:
        return gym.spaces.Box(-1.0, 1.0, (self.partition.size(agent),), np.float32)

    def _observations(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        views = self._gather(obs, self._previous)
        return {a: views[a].copy() for a in self.agents}

    def reset(self, seed=None, options=None):
        obs, info = self.env.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._previous = np.zeros(len(self.partition.action_names))
        return self._observations(obs), {a: dict(info) for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]):
        # Hot path (tools/bench_train.py): one concatenation or slice writes for the joint action,
        # one gather for all views, dict.fromkeys for the per-agent dicts, one shared info.
        if self._in_order:  # clusters are consecutive action ranges: one concatenation
            action = np.concatenate([actions[agent] for agent in self.possible_agents])
        else:
            action = np.empty(len(self._previous))
            for agent, target in self._targets:
                action[target] = actions[agent]
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._previous = action
        agents = self.agents
        observations = self._gather(obs, action)  # views of one fresh array
        rewards = dict.fromkeys(agents, reward)
        if self._weighted:  # reward + Σ (wₖ − 1)·termₖ over the agent's weighted terms
            terms = info.get("reward_terms", {})
            for agent, extra in self._weighted:
                if agent in rewards:
                    r = reward
                    for term, dw in extra:
                        r += dw * terms.get(term, 0.0)
                    rewards[agent] = r
        terminations = dict.fromkeys(agents, terminated)
        truncations = dict.fromkeys(agents, truncated)
        infos = dict.fromkeys(agents, info)
        if terminated or truncated:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def close(self):
        self.env.close()


def make_parallel_env(experiment: str) -> ModbotParallelEnv:
    return ModbotParallelEnv(experiment)
