"""Agents stage: a partition spec (YAML) + the env's action names → `Partition`, the algebra of
clusters: `split` a joint action into per-agent actions and `merge` them back.

Every actuated DoF (each arm joint, and the mirrored gripper as one DoF named `gripper`) belongs
to exactly one agent.
"""

from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from modbot.errors import UserError, did_you_mean
# The schemas live in the config package; re-exported here for the agents stage's users.
from modbot.spec.partition import (ALGORITHM_NAMES, AgentSpec, MetaSpec, PartitionSpec,  # noqa: F401
                                   load_partition_spec)

@dataclass(frozen=True)
class Partition:
    """Clusters of the env's action vector, one per agent (in the spec's agent order)."""

    action_names: tuple[str, ...]
    agents: tuple[str, ...]
    indices: tuple[np.ndarray, ...]  # action indices of each agent's cluster

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]:
        return {agent: action[idx] for agent, idx in zip(self.agents, self.indices)}

    def merge(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        action = np.zeros(len(self.action_names))
        for agent, idx in zip(self.agents, self.indices):
            action[idx] = parts[agent]
        return action

    def cluster(self, agent: str) -> np.ndarray:
        return self.indices[self.agents.index(agent)]

    def size(self, agent: str) -> int:
        return len(self.cluster(agent))


def build_partition(spec: PartitionSpec, action_names: tuple[str, ...], source: str) -> Partition:
    """Check that the clusters are disjoint and complete, and that names exist."""
    owner: dict[str, str] = {}
    for agent, agent_spec in spec.agents.items():
        if agent_spec.algorithm not in ALGORITHM_NAMES:
            raise UserError(f"{source}: agents.{agent}.algorithm is '{agent_spec.algorithm}'. "
                            f"{did_you_mean(agent_spec.algorithm, ALGORITHM_NAMES)}")
        for joint in agent_spec.joints:
            if joint not in action_names:
                raise UserError(f"{source}: agents.{agent}.joints names '{joint}', which is not "
                                f"an actuated DoF of this robot. {did_you_mean(joint, action_names)}")
            if joint in owner:
                raise UserError(f"{source}: '{joint}' is assigned to both agents '{owner[joint]}' "
                                f"and '{agent}'; every DoF belongs to exactly one agent.")
            owner[joint] = agent
    missing = [name for name in action_names if name not in owner]
    if missing:
        raise UserError(f"{source}: DoFs {missing} belong to no agent; assign each of "
                        f"{list(action_names)} to exactly one agent.")
    for agent, agent_spec in spec.agents.items():
        if agent_spec.critic == "joint_action" and (agent_spec.algorithm != "sac"
                                                     or spec.learners != "independent"):
            raise UserError(f"{source}: agents.{agent}.critic: joint_action needs "
                            "algorithm: sac and learners: independent (PPO's value function "
                            "sees no action).")
    if spec.learners == "split_head":
        settings = {(a.algorithm, a.preset, repr(sorted(a.hyperparameters.items())), a.observe)
                    for a in spec.agents.values()}
        if len(settings) > 1:
            raise UserError(f"{source}: learners: split_head is one learner with one head per "
                            "agent, so all agents need the same algorithm, preset, "
                            "hyperparameters and observation.")
        if spec.meta is not None:
            raise UserError(f"{source}: a meta-agent needs learners: independent.")
    agents = tuple(spec.agents)
    indices = tuple(np.array([action_names.index(j) for j in spec.agents[a].joints], dtype=int)
                    for a in agents)
    return Partition(tuple(action_names), agents, indices)


def weighted_reward(reward, terms, weights):
    """An agent's reward, the one formula (the training system, its demonstrations, the
    PettingZoo view and its compiled step all give this): the env's shared reward, plus
    (w_k − 1)·term_k for each term the agent weighs by w_k ≠ 1 (partition key `reward_terms`;
    a term it does not list weighs 1, a term the step did not report counts 0). Since the
    reward is the sum of its terms, that is Σ_k w_k·term_k. Scalars, or arrays (a
    demonstration's rewards and terms)."""
    for term, weight in weights.items():
        if weight != 1.0:
            reward = reward + (float(weight) - 1.0) * terms.get(term, 0.0)
    return reward
