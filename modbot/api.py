"""modbot's Python API: load a trained run, inject faults, evaluate, record (docs/api.md).

These are the functions the CLI itself calls, so a script and `modbot evaluate` give the same
figures. Everything not in `modbot.__all__` is internal and may change.

Success, as every modbot table counts it: an episode **succeeds** when the success condition
(the cube lifted 10 cm while grasped and clear of the table, on the grasp presets) holds at its
*last* step (`success`: the cube is still up); `reached_success` is whether it held at *any*
step. A loop of your own that stops at the first successful step counts the second.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from modbot.errors import UserError
from modbot.eval.rollout import Policy


class TrainedPolicy:
    """A trained run's policy (its latest checkpoint), for your own loop.

    `act(observation)` → action in [-1, 1] (8 values for the Panda: 7 joint-velocity
    references × `controller.velocity_scale` [rad/s], then the gripper, +1 closes); call
    `reset()` at each episode start (the agents' views hold the previous action).
    `partition` maps each agent to the DoFs (action names) it drives; `make_env()` builds a new
    env of the task the run was trained on.
    """

    def __init__(self, policy: Policy, run_dir: Path):
        self._policy = policy
        self._system = policy.system
        self.run_dir = run_dir
        self.label = policy.label
        names = [s.name for s in policy.env.action_slices]
        self.partition: dict[str, list[str]] = {
            agent: [names[i] for i in idx] for agent, idx in policy.groups.items()}
        self._step = 0

    @property
    def env(self):
        """The env the policy was loaded with (the run's task preset)."""
        return self._policy.env

    def make_env(self):
        """A new env of the run's task (its resolved EnvSpec)."""
        from modbot.envs import make_env

        return make_env(self._policy.env.spec_config)

    def reset(self, seed: int | None = None) -> None:
        """At an episode start."""
        self._policy.reset(0 if seed is None else seed)
        self._step = 0

    def act(self, observation: np.ndarray, deterministic: bool = True) -> np.ndarray:
        """The joint action for `observation` (the env's raw observation; the run's normalizer is
        applied here). `deterministic=False` samples each agent's stochastic policy."""
        obs = np.asarray(observation, dtype=np.float64)
        expected = self._policy.env.observation_space.shape
        if obs.shape != expected:
            raise UserError(f"act: observation has shape {obs.shape}, the policy expects "
                            f"{expected} (the env of policy.make_env()).")
        if deterministic:
            action = self._policy.act(obs, self._step)
        else:
            action = self._stochastic(obs)
        self._step += 1
        return action

    def _stochastic(self, obs: np.ndarray) -> np.ndarray:
        system = self._system
        if system.meta is not None:
            raise UserError("act(deterministic=False): a meta-agent's policy is offered "
                            "deterministic only.")
        parts = []
        for slot, view in zip(system.slots, system.observe(obs)):
            action = slot.learner.sample_action(system.with_actions(slot, view, None))
            parts.append(np.asarray(action, dtype=np.float64))
        action = system.joint_action(parts)
        system.previous_action = action
        return action

    def as_policy(self) -> Policy:
        """The internal Policy the episode loop runs (for modbot's own functions)."""
        return self._policy


def load_policy(run_dir: str | Path) -> TrainedPolicy:
    """The policy of a `modbot train` run folder (or a shipped one: `modbot/examples/...`)."""
    from modbot.train.policy import policy_from_run

    run_dir = Path(run_dir)
    return TrainedPolicy(policy_from_run(run_dir), run_dir)


def inject(env, scenario: str | Path | dict[str, Any], seed: int = 0):
    """`env` under a fault scenario: a name in `scenarios/faults/`, a YAML path, or a dict of the
    same schema. The result is a gymnasium wrapper: `.active` lists the faults active now,
    `info["faults"]` and `info["fault_events"]` tell each step's."""
    from modbot.faults.scenario import FaultInjector, check_scenario, load_scenario
    from modbot.spec.base import validate
    from modbot.spec.faults import FaultScenario

    base = env.unwrapped
    if isinstance(scenario, dict):
        spec = validate(FaultScenario, scenario, "inject(scenario=...)")
        check_scenario(spec, base, "inject(scenario=...)")
    else:
        spec = load_scenario(str(scenario), base)
    return FaultInjector(env, spec, seed=seed)


def _as_policy(policy) -> Policy:
    if isinstance(policy, TrainedPolicy):
        return policy.as_policy()
    if isinstance(policy, Policy):
        return policy
    if policy == "scripted":
        from modbot.eval.rollout import scripted_policy

        return scripted_policy("learn")
    raise UserError(f"expected a policy of modbot.load_policy or 'scripted', got {policy!r}.")


def evaluate(policy, faults: str | None = None, episodes: int = 20,
             seed: int = 2_000_000, progress: bool = False) -> dict[str, Any]:
    """Seeded episodes of `policy` (a TrainedPolicy, or 'scripted'), nominal or under `faults`
    (a scenario name or path): the object `modbot evaluate --json` prints. Episode i uses seed
    `seed + i`, the same for every policy and fault. Figures: `success_rate` (success at the
    last step) with its 95 % Wilson interval `success_ci95`, `mean_return`, and each episode's
    record (`success`, `reached_success`, `return`, ...)."""
    from modbot.faults.evaluate import evaluate as evaluate_faulted

    if episodes < 1:
        raise UserError(f"episodes must be at least 1, got {episodes}.")
    inner = _as_policy(policy)
    if faults is None and inner.system is not None:
        from modbot.train.evaluation import evaluate_system

        return {"faults": None, **evaluate_system(inner.system, inner.env, episodes, seed)}
    return evaluate_faulted(inner, faults, episodes, seed, progress=progress)


def record(policy, path: str | Path, faults: str | None = None, episodes: int = 1,
           seed: int = 0, calibration: str | Path | None = None) -> dict[str, Any]:
    """Episodes of `policy` as a Rerun trace at `path` (.rrd), as `modbot record`; with
    `calibration` (a file of `modbot diagnose calibrate`) the residual panels also show the
    diagnosis thresholds [N·m] and the fault log its detection."""
    from modbot.faults.evaluate import record_under_faults

    return record_under_faults(_as_policy(policy), Path(path), faults, episodes, seed,
                               None if calibration is None else str(calibration))


def export(policy, format: str = "onnx", out: str | Path | None = None) -> dict[str, Any]:
    """A trained policy (a `TrainedPolicy` or a run folder) written for other tools, as
    `modbot export`: `format="onnx"` (every learner and the joint policy, the normalizer folded
    in) or `"sb3"` (each SAC agent as a zip that plain `stable_baselines3.SAC.load` opens, with
    export.json); `out` defaults to RUN_DIR/export (or export-sb3). Returns the files written."""
    from modbot.train.onnx_export import export_onnx
    from modbot.train.runs import system_from_run
    from modbot.train.sb3_export import export_sb3

    if format not in ("onnx", "sb3"):
        raise UserError(f"export: format '{format}' is not one of 'onnx', 'sb3'.")
    run_dir = policy.run_dir if isinstance(policy, TrainedPolicy) else Path(policy)
    system, spec = system_from_run(Path(run_dir))
    default = "export" if format == "onnx" else "export-sb3"
    folder = Path(out) if out is not None else Path(run_dir) / default
    write = export_onnx if format == "onnx" else export_sb3
    return write(system, folder, spec.name)


def train_experiment(experiment: str | Path, out: str | Path, steps: int | None = None,
          seed: int | None = None, overrides: dict[str, Any] | None = None,
          resume: bool = False, progress: bool = False) -> dict[str, Any]:
    """Train an experiment (a name in `scenarios/experiments/` or a YAML path) into the run
    folder `out`, as `modbot train`; `steps` and `seed` override the experiment's, `overrides`
    any other key (a nested dict). Returns the final evaluation and where the run is; load it
    with `load_policy(out)`."""
    from modbot.spec.base import deep_merge
    from modbot.spec.experiment import load_experiment_spec
    from modbot.faults.randomized import train_run_with_faults as train_run

    changes: dict[str, Any] = dict(overrides or {})
    if seed is not None:
        changes["seed"] = seed
    if steps is not None:
        changes = deep_merge(changes, {"train": {"steps": steps}})
    spec, _ = load_experiment_spec(str(experiment), changes)
    return train_run(spec, Path(out), resume=resume, progress=progress)


class Partition:
    """Which agent drives which DoFs, built from Python or read from YAML, checked against a
    robot (every actuated DoF, the arm joints and `gripper`, in exactly one agent).

    `Partition.from_agents({"A": [...], "B": [...]}, name="mine")` or
    `Partition.from_yaml("two-sac")`; `.agents` (agent → DoF names), `.split(action)` (agent →
    its part of a joint action), `.merge(parts)` and `.to_yaml(path)`, a file an experiment's
    `partition:` key can name (docs/training.md has every key of an agent).
    """

    def __init__(self, spec, robot: str = "panda"):
        from modbot.agents.partition import build_partition
        from modbot.envs import make_env
        from modbot.spec.env import load_env_spec

        env = make_env(load_env_spec("default", {"robot": robot}))
        names = tuple(s.name for s in env.unwrapped.action_slices)
        self.spec = spec
        self._partition = build_partition(spec, names, f"partition '{spec.name}'")
        self.agents: dict[str, list[str]] = {
            agent: [names[i] for i in idx]
            for agent, idx in zip(self._partition.agents, self._partition.indices)}

    @classmethod
    def from_agents(cls, agents: dict[str, list[str]], name: str = "custom",
                    robot: str = "panda", **agent_settings: Any) -> "Partition":
        """Agents named by the DoFs they drive; `agent_settings` (for example
        `algorithm="sac", preset="learn"`) apply to every agent."""
        from modbot.spec.base import validate
        from modbot.spec.partition import PartitionSpec

        data = {"name": name, "agents": {a: {"joints": list(j), **agent_settings}
                                         for a, j in agents.items()}}
        return cls(validate(PartitionSpec, data, f"Partition.from_agents({name!r})"), robot)

    @classmethod
    def from_yaml(cls, name_or_path: str | Path, robot: str = "panda") -> "Partition":
        """A partition of `scenarios/partitions/` by name, or a YAML file."""
        from modbot.spec.partition import load_partition_spec

        spec, _ = load_partition_spec(str(name_or_path))
        return cls(spec, robot)

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]:
        return self._partition.split(np.asarray(action))

    def merge(self, parts: dict[str, np.ndarray]) -> np.ndarray:
        return self._partition.merge(parts)

    def to_yaml(self, path: str | Path) -> Path:
        """Write the partition as YAML (atomically) and return its path."""
        import yaml

        from modbot.files import write_atomic

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_atomic(path, yaml.safe_dump(self.spec.model_dump(mode="json",
                                                               exclude_defaults=True),
                                          sort_keys=False))
        return path
