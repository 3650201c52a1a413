"""Training stage: demonstrations: scripted-expert episodes (modbot/expert) recorded in the
training env, then cut into each agent's own transitions (its observation view, its cluster's
slice of the expert's action, its reward) for the SAC buffers (modbot/train/replay.py).

Recorded raw, like every SAC transition: the replay buffer normalizes at sampling time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from modbot.train.replay import ReplayBuffer

from modbot.errors import UserError
from modbot.eval.rollout import Policy, run_episode
from modbot.spec.experiment import DemonstrationSpec


@dataclass(frozen=True)
class Demonstrations:
    """T transitions of the expert, in episode order (arrays of T rows)."""

    observations: np.ndarray  # raw env observation before the step
    previous_actions: np.ndarray  # the joint action of the step before (zeros at a reset)
    actions: np.ndarray  # the executed joint action (expert + noise, clipped)
    next_actions: np.ndarray  # the noiseless expert action at the next state (joint critics)
    rewards: np.ndarray
    terms: dict[str, np.ndarray]  # the env's weighted reward terms
    next_observations: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray
    episodes: int
    successes: int  # episodes that end in success
    mean_return: float

    def __len__(self) -> int:
        return len(self.rewards)

    def summary(self) -> dict[str, float | int]:
        return {"episodes": self.episodes, "transitions": len(self),
                "successes": self.successes, "mean_return": self.mean_return}


def collect_demonstrations(env, spec: DemonstrationSpec, experiment_seed: int) -> Demonstrations:
    """Run the scripted expert for `spec.episodes` seeded episodes in `env`."""
    from modbot.expert.scripted import ScriptedExpert

    try:
        expert = ScriptedExpert(env)
    except ValueError as exc:
        raise UserError(f"demonstrations: {exc} (the experiment's task cannot be "
                        "demonstrated; remove `demonstrations:`).") from None
    if env.unwrapped.spec_config.task != "grasp_lift":
        raise UserError(f"demonstrations: the scripted expert solves the grasp_lift task, not "
                        f"'{env.unwrapped.spec_config.task}'; remove `demonstrations:`.")
    first_seed = spec.seed + 10_000 * experiment_seed
    rng = np.random.default_rng(first_seed)
    rows: dict[str, list] = {k: [] for k in ("obs", "prev", "act", "clean", "rew", "next",
                                              "term", "trunc")}
    terms: dict[str, list[float]] = {}
    # The expert is asked once per observation, as in an episode of its own: its action at the
    # next state is both the critic's next action (recorded) and the next step's clean action.
    clean: dict[str, np.ndarray | None] = {"next": None}
    previous = np.zeros(env.action_space.shape[0])

    def act(obs, step):
        action = clean["next"] if step > 0 else expert.act(obs)
        if spec.action_noise > 0:
            action = np.clip(action + rng.normal(0.0, spec.action_noise, action.shape), -1, 1)
        return action

    def reset(seed):
        nonlocal previous
        expert.reset()
        previous = np.zeros(env.action_space.shape[0])

    def on_transition(obs, action, reward, next_obs, terminated, truncated, info):
        nonlocal previous
        clean["next"] = expert.act(next_obs)
        for key, value in (("obs", obs), ("prev", previous), ("act", action),
                           ("clean", clean["next"]), ("rew", reward), ("next", next_obs),
                           ("term", terminated), ("trunc", truncated)):
            rows[key].append(value)
        for key, value in info.get("reward_terms", {}).items():
            terms.setdefault(key, []).append(value)
        previous = action

    policy = Policy(act, reset, env.unwrapped, "scripted expert (demonstrations)")
    episodes = [run_episode(env, policy, first_seed + i, on_transition=on_transition)
                for i in range(spec.episodes)]
    successes = sum(e["success"] for e in episodes)
    returns = [e["return"] for e in episodes]
    return Demonstrations(
        observations=np.array(rows["obs"]), previous_actions=np.array(rows["prev"]),
        actions=np.array(rows["act"]), next_actions=np.array(rows["clean"]),
        rewards=np.array(rows["rew"], dtype=float), terms={k: np.array(v) for k, v in terms.items()},
        next_observations=np.array(rows["next"]), terminated=np.array(rows["term"], dtype=bool),
        truncated=np.array(rows["trunc"], dtype=bool), episodes=spec.episodes,
        successes=successes, mean_return=float(np.mean(returns)))


def agent_buffer(demos: Demonstrations, buffer_indices: np.ndarray, action_indices: np.ndarray,
                 critic_extra: np.ndarray, rewards: np.ndarray) -> ReplayBuffer:
    """One agent's demonstration buffer: its view of each (raw) observation and previous action
    (`buffer_indices` into concatenate([obs, previous_action])), then, for a joint-action critic,
    the other agents' actions (`critic_extra`); its own slice of the action; its reward."""
    n = len(demos)
    obs = np.concatenate([demos.observations, demos.previous_actions], axis=1)[:, buffer_indices]
    # At the next state, the previous action is the one just executed.
    nxt = np.concatenate([demos.next_observations, demos.actions], axis=1)[:, buffer_indices]
    if len(critic_extra):
        obs = np.concatenate([obs, demos.actions[:, critic_extra]], axis=1)
        nxt = np.concatenate([nxt, demos.next_actions[:, critic_extra]], axis=1)
    buffer = ReplayBuffer(n, obs.shape[1], len(action_indices))
    buffer.observations[:, 0] = obs
    buffer.next_observations[:, 0] = nxt
    buffer.actions[:, 0] = demos.actions[:, action_indices]
    buffer.rewards[:, 0] = rewards
    buffer.dones[:, 0] = demos.terminated | demos.truncated
    buffer.timeouts[:, 0] = demos.truncated & ~demos.terminated
    buffer.pos, buffer.full = 0, True
    return buffer
