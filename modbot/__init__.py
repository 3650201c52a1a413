"""modbot: fault-tolerance experiments on modular robots (MuJoCo plant, Pinocchio controller)."""

from modbot.envs import make_env, register_envs

__version__ = "0.1.0"

register_envs()

__all__ = ["__version__", "make_env", "register_envs"]
