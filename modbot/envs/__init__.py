"""Env stage: gymnasium envs of modbot, built from task presets (`scenarios/tasks/*.yaml`)."""

from __future__ import annotations

import gymnasium as gym

from modbot.envs.grasp_lift import GraspLiftEnv
from modbot.envs.manipulator import Assembly, ManipulatorEnv
from modbot.envs.reach import ReachEnv
from modbot.errors import UserError
from modbot.spec.base import resolve_scenario
from modbot.spec.env import EnvSpec, load_env_spec

TASK_ENVS: dict[str, type[ManipulatorEnv]] = {"grasp_lift": GraspLiftEnv, "reach": ReachEnv}


def make_env(config: str | EnvSpec | None = None, **kwargs) -> ManipulatorEnv:
    """An env from a preset name (`default`, `paper`, `paper_code`, `reach`), a YAML path or spec."""
    if isinstance(config, EnvSpec):
        return TASK_ENVS[config.task](config, **kwargs)
    spec = load_env_spec(config)
    try:
        return TASK_ENVS[spec.task](spec, **kwargs)
    except UserError as err:  # e.g. a task its robot cannot do: name the preset file too
        source = resolve_scenario(config or "default", "tasks")
        raise UserError(f"{source}: {err}") from None


def _registered_entry(config: str | None = None, **kwargs) -> ManipulatorEnv:
    return make_env(config, **kwargs)


def register_envs() -> None:
    """`gymnasium.make("modbot/GraspLift-v0", config="paper")` and `modbot/Reach-v0`."""
    if "modbot/GraspLift-v0" in gym.registry:
        return
    gym.register("modbot/GraspLift-v0", entry_point="modbot.envs:_registered_entry",
                 disable_env_checker=False)
    gym.register("modbot/Reach-v0", entry_point="modbot.envs:_registered_entry",
                 kwargs={"config": "reach"})


__all__ = ["Assembly", "EnvSpec", "GraspLiftEnv", "ManipulatorEnv", "ReachEnv", "TASK_ENVS",
           "load_env_spec", "make_env", "register_envs"]
