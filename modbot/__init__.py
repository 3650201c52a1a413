"""modbot: fault-tolerance experiments on modular robots (MuJoCo plant, Pinocchio controller)."""

from modbot.envs import make_env, register_envs

__version__ = "0.1.0"

register_envs()


def make_parallel_env(experiment: str, compiled: bool = True):
    """A PettingZoo ParallelEnv of an experiment (one agent per cluster); `compiled=False` runs
    its step in Python (the same values, a few µs slower)."""
    from modbot.agents.parallel_env import make_parallel_env as make

    return make(experiment, compiled)


__all__ = ["__version__", "make_env", "make_parallel_env", "register_envs"]
