"""modbot: fault-tolerance experiments on modular robots (MuJoCo plant, Pinocchio controller)."""

from modbot.envs import make_env, register_envs
from modbot.errors import UserError

__version__ = "0.2.0"

register_envs()


def make_parallel_env(experiment: str, compiled: bool = True, faults: str | None = None,
                      fault_seed: int = 0):
    """A PettingZoo ParallelEnv of an experiment (one agent per cluster); `compiled=False` runs
    its step in Python (the same values, a few µs slower); `faults`: a fault scenario (name or
    YAML path) injected into every episode, as `modbot evaluate --faults` does."""
    from modbot.agents.parallel_env import make_parallel_env as make

    wrap = None
    if faults is not None:
        from modbot.faults.scenario import FaultInjector, load_scenario

        def wrap(env):
            return FaultInjector(env, load_scenario(faults, env), seed=fault_seed)
    return make(experiment, compiled, wrap)


def __getattr__(name: str):
    """The Python API (modbot/api.py), imported on first use: `import modbot` stays light."""
    if name in ("load_policy", "inject", "evaluate", "record", "export", "train_experiment",
                "TrainedPolicy", "Partition"):
        from modbot import api

        return getattr(api, name)
    raise AttributeError(f"module 'modbot' has no attribute {name!r}")


__all__ = ["__version__", "make_env", "make_parallel_env", "register_envs", "UserError",
           "load_policy", "inject", "evaluate", "record", "export", "train_experiment",
           "TrainedPolicy", "Partition"]
