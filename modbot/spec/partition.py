"""Config stage: partitions (`scenarios/partitions/*.yaml`): which agent drives which DoFs, with
which learner and observation. modbot.agents builds and checks the clusters against a robot
(build_partition); modbot.train implements the algorithms named here (ALGORITHMS there must
hold exactly ALGORITHM_NAMES, checked at import)."""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field

from modbot.spec.base import SafeName, StrictModel, read_yaml, resolve_scenario, validate

ALGORITHM_NAMES = ("sac", "ppo")


class AgentSpec(StrictModel):
    """One RL agent: the DoFs it drives, its learner, and what it observes."""

    joints: list[str] = Field(min_length=1)  # action names: arm joint names and/or "gripper"
    algorithm: str = "sac"
    preset: str = "faithful"  # hyper-parameter preset (modbot/train/algorithms.py)
    hyperparameters: dict[str, Any] = {}  # overrides of the preset, SB3 constructor names
    observe: Literal["full", "local"] = "full"  # full: the paper's 46 values
    observe_previous_actions: bool = False  # append the other agents' previous actions
    # Multipliers on the env's weighted reward terms for this agent (1.0 where absent).
    reward_terms: dict[str, float] = {}
    # own_action: the critic sees the agent's own action (the paper); joint_action: it also sees
    # the other agents' actions (a centralized critic, SAC only; docs/training.md).
    critic: Literal["own_action", "joint_action"] = "own_action"


class MetaSpec(StrictModel):
    """A PPO meta-agent that every `period` steps weighs the low-level agents' commands."""

    period: int = Field(10, ge=1)  # control steps per meta decision
    preset: str = "faithful"
    hyperparameters: dict[str, Any] = {}


class PartitionSpec(StrictModel):
    name: SafeName
    description: str = ""
    # independent: one learner per agent (the paper's multi-agent runs);
    # split_head: one learner whose policy has one output head per agent (the paper's
    # "decentralized single agent"; all agents then share one algorithm and its settings).
    learners: Literal["independent", "split_head"] = "independent"
    agents: dict[SafeName, AgentSpec] = Field(min_length=1)  # agent names name files
    meta: MetaSpec | None = None


def load_partition_spec(name_or_path: str) -> tuple[PartitionSpec, str]:
    path = resolve_scenario(name_or_path, "partitions")
    return validate(PartitionSpec, read_yaml(path), str(path)), str(path)
