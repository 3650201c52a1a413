"""Faults stage: a sweep = a grid of fault type × joint(s) × severity × policy: the grid
(`expand`) and one cell's evaluation (`run_cell`). Running a whole sweep, resumable, with its
tables and plots, is the study runner's job (modbot.study.sweep, `modbot faults sweep`).

Sweep files live in `scenarios/sweeps/`:

```yaml
name: default
preset: default        # task preset for the scripted expert (runs use their own)
episodes: 10           # per cell, seeds seed .. seed + episodes − 1, the same in every cell
seed: 0
cells:
  - {type: locked_joint, joints: all}
  - {type: weak_motor, joints: all, param: scale, values: [0.75, 0.5, 0.25]}
  - {type: locked_joint, joints: all, pairs: true}   # every two-joint combination
```
"""

from __future__ import annotations

import itertools
from collections import Counter
from pathlib import Path
from typing import Any


from modbot.errors import UserError, did_you_mean
from modbot.faults.library import FAULTS
from modbot.spec.base import read_yaml, resolve_scenario, safe_file_name, validate
from modbot.spec.faults import CellSpec, SweepSpec  # noqa: F401  (the sweep schema)

NOMINAL = "nominal"


def load_sweep(name_or_path: str) -> tuple[SweepSpec, str]:
    path = resolve_scenario(name_or_path, "sweeps")
    spec = validate(SweepSpec, read_yaml(path), str(path))
    for i, cell in enumerate(spec.cells):
        if cell.type not in FAULTS:
            raise UserError(f"{path}: cells[{i}].type: unknown fault '{cell.type}'. "
                            f"{did_you_mean(cell.type, list(FAULTS))}")
        fields = FAULTS[cell.type].Params.model_fields
        if cell.param is not None and cell.param not in fields:
            raise UserError(f"{path}: cells[{i}].param: '{cell.type}' has no parameter "
                            f"'{cell.param}'. {did_you_mean(cell.param, list(fields))}")
        if cell.param is not None and not cell.values:
            raise UserError(f"{path}: cells[{i}].values: empty; give the values of "
                            f"'{cell.param}' to sweep.")
        if cell.values and cell.param is None:
            raise UserError(f"{path}: cells[{i}].values: given without `param` (which "
                            f"parameter of '{cell.type}' they are). Valid: {', '.join(fields)}.")
        if "joint" not in fields:
            raise UserError(f"{path}: cells[{i}].type: '{cell.type}' acts on the whole robot "
                            "(it has no joint), and sweep cells are per joint. Put it in a "
                            "fault scenario (scenarios/faults/) and evaluate it with `modbot "
                            "evaluate --faults`, or in a study's `closed_loop: {faults: [...], "
                            "responses: [none]}`.")
        if cell.pairs and cell.joints != "all" and len(set(cell.joints)) < 2:
            raise UserError(f"{path}: cells[{i}].pairs: needs at least two joints, got "
                            f"{cell.joints}.")
    try:
        resolve_scenario(spec.preset, "tasks")
    except UserError as exc:
        raise UserError(f"{path}: key 'preset': {exc}") from None
    return spec, str(path)


def expand(spec: SweepSpec, arm_joints: tuple[str, ...], source: str | None = None
           ) -> list[dict[str, Any]]:
    """The grid's cells (without the policy), nominal first. `source`: the sweep file, which
    an error names."""
    cells = [{"key": NOMINAL, "fault": NOMINAL, "joints": [], "severity": None,
              "scenario": None}]
    for i, c in enumerate(spec.cells):
        joints = list(arm_joints) if c.joints == "all" else list(c.joints)
        for j in joints:
            if j not in arm_joints:
                where = source or f"sweep '{spec.name}'"
                raise UserError(f"{where}: cells[{i}].joints: unknown joint '{j}' (an arm joint "
                                f"of preset '{spec.preset}'). {did_you_mean(j, list(arm_joints))}")
        groups = (list(itertools.combinations(joints, 2)) if c.pairs else [(j,) for j in joints])
        severities = c.values if c.param else [None]
        for group in groups:
            for value in severities:
                faults = []
                for j in group:
                    params = {**c.params, "joint": j}
                    if c.param:
                        params[c.param] = value
                    # Each cell's parameters checked now, before any cell runs or is written.
                    validate(FAULTS[c.type].Params, params,
                             f"{source or f'sweep {spec.name!r}'}: cells[{i}] ({c.type})")
                    faults.append({"type": c.type, "params": params, "onset_step": spec.onset_step})
                label = c.type + (f" {c.param}={value:g}" if c.param else "")
                key = f"{label} @ {'+'.join(group)}"
                cells.append({"key": key, "fault": label, "joints": list(group),
                              "severity": value,
                              "scenario": {"name": key, "faults": faults}})
    return cells


# ----------------------------------------------------------------------------- workers
_POLICIES: dict[str, Any] = {}


def _policy(policy: str, preset: str):
    from modbot.eval.rollout import scripted_policy
    from modbot.train.policy import policy_from_run

    if policy not in _POLICIES:
        _POLICIES[policy] = (scripted_policy(preset) if policy == "scripted"
                             else policy_from_run(policy))
    return _POLICIES[policy]


def forget_policies(keep: int = 4) -> None:
    """Drop all but the `keep` most recently loaded policies of this worker (each holds an env)."""
    for name in list(_POLICIES)[:-keep or None]:
        _POLICIES.pop(name).env.close()


def run_cell(job: dict[str, Any]) -> dict[str, Any]:
    """Evaluate one (policy, cell); runs in a worker process."""
    import torch as th

    th.set_num_threads(1)
    from modbot.eval.rollout import run_episode
    from modbot.faults.evaluate import fault_summary
    from modbot.faults.scenario import FaultInjector, FaultScenario, check_scenario

    policy = _policy(job["policy"], job["preset"])
    env = policy.env
    if job["cell"]["scenario"] is not None:
        scenario = FaultScenario.model_validate(job["cell"]["scenario"])
        check_scenario(scenario, env, job["cell"]["key"])
        env = FaultInjector(env, scenario, seed=job["seed"])
    respond = job.get("respond") or "none"
    responder = None
    if respond != "none":  # the closed loop: the diagnosed (or oracle) agent switches
        responder = _responder(policy, env, job)
    acting = policy if responder is None else responder.policy()
    episodes = [run_episode(env, acting, job["seed"] + i) for i in range(job["episodes"])]
    if job.get("trace_dir"):  # a selected cell: its first episode as a Rerun trace
        _trace_cell(policy, env, job)
    if env is not policy.env:
        env.close()  # restore the robot for the next cell in this worker
    s = fault_summary(episodes)
    return {"policy": job["policy_label"], "experiment": job["experiment"],
            "policy_path": job["policy"], "key": job["cell"]["key"],
            "fault": job["cell"]["fault"], "joints": job["cell"]["joints"],
            "severity": job["cell"]["severity"], "episodes": job["episodes"],
            **{k: s[k] for k in ("success_rate", "success_ci95", "mean_return", "lift_height",
                                 "grasp_rate", "max_tracking_error", "recovery_time",
                                 "recovered_fraction")},
            # Per episode (seed `seed + i`, the same in every cell and policy): paired comparisons.
            "episode_success": [bool(e["success"]) for e in episodes],
            "respond": respond,
            "switched_episodes": None if responder is None else len(
                [sw for sw in responder.switches if sw["entry"] is not None])}


def _responder(policy, env, job: dict[str, Any]):
    """The closed loop of `modbot evaluate --respond` around a swept run's policy."""
    from modbot.faults.diagnosis import load_calibration
    from modbot.faults.diagnosis_bench import _partition
    from modbot.faults.respond import RespondingPolicy, load_library

    calibration = None if job.get("calibration") is None else load_calibration(
        job["calibration"], policy.env.unwrapped, _partition(policy))
    library = None if job.get("library") is None else load_library(job["library"])
    return RespondingPolicy(policy, Path(job["policy"]), job["respond"], env, library,
                            calibration)


def _trace_cell(policy, env, job: dict[str, Any]) -> None:
    """Record the cell's first episode (in its fault-injected `env`) to
    traces/<policy>__<cell>.rrd."""
    from modbot.viz.record import record

    out = Path(job["trace_dir"]) / safe_file_name(f"{job['policy_label']}__{job['cell']['key']}.rrd")
    record(policy, out, env, episodes=1, seed=job["seed"], faults=job["cell"]["key"])


def policy_labels(policies: list[str]) -> dict[str, tuple[str, str]]:
    """Each policy's label in the tables and its experiment: the experiment's name, or
    `name-seedN` where several runs of one experiment are swept (the by-experiment table and the
    plots then pool their seeds)."""
    from modbot.train.runs import read_run_config

    named = {}
    for p in policies:
        if p == "scripted":
            named[p] = ("scripted", None)
        else:
            experiment = read_run_config(Path(p))["experiment"]
            named[p] = (experiment["name"], experiment.get("seed"))
    count = Counter(name for name, _ in named.values())
    labels = {p: (name if count[name] == 1 else f"{name}-seed{seed}", name)
              for p, (name, seed) in named.items()}
    clash = Counter(label for label, _ in labels.values())
    same = [p for p, (label, _) in labels.items() if clash[label] > 1]
    if same:
        raise UserError(f"these runs are of the same experiment and seed: {', '.join(same)}; "
                        "sweep runs of different experiments or seeds.")
    return labels


# What every cell of a sweep folder must share: a rerun into the folder with other values would
# mix cells of different episodes or seeds in one table.
SETTINGS = ("preset", "episodes", "seed", "onset_step")
