"""Agents stage: what each agent observes, as index arrays into the env's observation.

`full` is the paper's (all values). `local` keeps the agent's own joints (sin, cos, velocity,
and the momentum observer's residual where the task observes it), the finger positions if it
drives the gripper, the hand state, the object and the task's other extras; optionally the
other agents' previous actions are appended.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modbot.agents.partition import Partition, PartitionSpec



@dataclass(frozen=True)
class ObservationView:
    indices: np.ndarray  # into the env observation
    previous_actions: np.ndarray  # indices into the previous joint action (other agents')
    obs_size: int  # size of the env observation

    @property
    def size(self) -> int:
        return len(self.indices) + len(self.previous_actions)

    @property
    def buffer_indices(self) -> np.ndarray:
        """Indices into `concatenate([obs, previous_action])`: one gather per agent."""
        return np.concatenate([self.indices, self.obs_size + self.previous_actions])

    def __call__(self, obs: np.ndarray, previous_action: np.ndarray) -> np.ndarray:
        if len(self.previous_actions) == 0:
            if len(self.indices) == self.obs_size:  # `full`: the observation itself
                return obs
            return obs[self.indices]
        return np.concatenate([obs[self.indices], previous_action[self.previous_actions]])


def gather_layout(views: dict[str, ObservationView]) -> tuple[np.ndarray, list[tuple[str, slice]]]:
    """One index into `concatenate([obs, previous_action])` for every agent's view at once, and
    each agent's slice of the gathered array: the multi-agent env's hot path is one `take`."""
    index = np.concatenate([v.buffer_indices for v in views.values()])
    edges = np.cumsum([0] + [v.size for v in views.values()])
    return index, [(agent, slice(int(a), int(b)))
                   for agent, a, b in zip(views, edges[:-1], edges[1:])]


def build_views(spec: PartitionSpec, partition: Partition, observation_slices,
                arm_joints: tuple[str, ...]) -> dict[str, ObservationView]:
    slices = {s.name: s for s in observation_slices}
    total = observation_slices[-1].stop
    views = {}
    for agent in partition.agents:
        agent_spec = spec.agents[agent]
        if agent_spec.observe == "full":
            idx = np.arange(total)
        else:
            own = [arm_joints.index(j) for j in agent_spec.joints if j in arm_joints]
            parts = [slices[n].start + np.array(own, dtype=int)
                     for n in ("joint_sin", "joint_cos", "joint_vel")]
            if "gripper" in agent_spec.joints and "finger_pos" in slices:
                parts.append(np.arange(slices["finger_pos"].start, slices["finger_pos"].stop))
            # Hand, object and the task's extras: everything after the finger positions, but
            # of the per-joint residuals (the fault-aware observation) only its own joints'.
            first = slices["hand_pos"].start
            after = np.arange(first, total)
            if "residual" in slices:
                r = slices["residual"]
                after = after[(after < r.start) | (after >= r.stop)]
                parts.append(np.concatenate([after[after < r.start],
                                             r.start + np.array(own, dtype=int),
                                             after[after >= r.stop]]))
            else:
                parts.append(after)
            idx = np.concatenate(parts)
        prev = (np.setdiff1d(np.arange(len(partition.action_names)), partition.cluster(agent))
                if agent_spec.observe_previous_actions else np.zeros(0, dtype=int))
        views[agent] = ObservationView(idx.astype(int), prev.astype(int), total)
    return views
