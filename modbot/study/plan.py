"""Studies: a study file → validated spec → the list of tasks (training runs, evaluations,
sweep cells, diagnosis benchmarks, adaptations under faults, closed-loop evaluations), each with
a fingerprint of everything that determines its result."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from modbot.errors import UserError, did_you_mean
from modbot.spec.base import deep_merge, read_yaml, resolve_scenario, validate
from modbot.spec.experiment import (ExperimentSpec, load_env_for, load_experiment_partition,
                                    load_experiment_spec)
from modbot.spec.study import StudySpec

TASK_KINDS = ("train", "evaluate", "sweep", "diagnose", "adapt", "respond")
POLICIES = "policies"  # small copies of the trained runs, under the study's output folder


@dataclass(frozen=True)
class Task:
    id: str  # e.g. "train/grasp-two-sac/seed0"
    kind: str  # one of TASK_KINDS
    experiment: str  # the experiment's name
    seed: int
    payload: dict[str, Any]  # what modbot.study.tasks.execute needs (plain, picklable data)
    fingerprint: str  # SHA-256 of what determines the result (no paths, no machine)
    needs: str | None = None  # the training task whose policy it uses
    after: tuple[str, ...] = ()  # further tasks it waits for (a closed loop: the adaptations)
    order: int = 0  # its place in the study's tables
    start_rank: int = 0  # when a training run starts, before those of higher rank (run_order)
    meta: dict[str, Any] = field(default_factory=dict)  # table columns known before it runs


def start_order(task: Task) -> tuple[bool, int, int]:
    """The order tasks are handed out in: evaluations and sweep cells (once their run is done)
    before any training run, and training runs by start rank (the study's run_order)."""
    return task.kind == "train", task.start_rank, task.order


# Settings added after study folders were first written, with the value that means "as before":
# left out of a training task's fingerprint at that value, so that an off-by-default switch added
# to modbot does not make every existing study's finished tasks look changed (a study folder
# resumes across modbot versions; tests/test_study.py holds a committed study's journal to this).
NEUTRAL_SETTINGS: dict[tuple[str, ...], Any] = {
    ("env", "reward", "lift_height"): 0.0,
    ("experiment", "transfer"): None,
}
# The same for the settings of a diagnose or closed-loop task (its section of the study file):
# the calibration's contact model was 'vertical' before it became a setting, and its lifted
# regime took out every grip force before `lifted` did.
NEUTRAL_DIAGNOSIS: dict[tuple[str, ...], Any] = {
    ("contact",): "vertical",
    ("lifted",): "force",
}


def _without_neutral(resolved: dict[str, Any],
                     neutral_settings: dict[tuple[str, ...], Any] = NEUTRAL_SETTINGS
                     ) -> dict[str, Any]:
    out = json.loads(json.dumps(resolved, default=str))  # a deep copy of plain data
    for path, neutral in neutral_settings.items():
        node = out
        for key in path[:-1]:
            node = node.get(key) if isinstance(node, dict) else None
        if isinstance(node, dict) and path[-1] in node and node[path[-1]] == neutral:
            del node[path[-1]]
    return out


def fingerprint(*parts: Any) -> str:
    text = json.dumps(parts, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def load_study(name_or_path: str) -> tuple[StudySpec, Path]:
    path = resolve_scenario(name_or_path, "studies")
    spec = validate(StudySpec, read_yaml(path), str(path))
    return spec, path


def _beside(source: Path, value: str) -> str:
    """A relative YAML path in a study file is taken beside the file (where it is there)."""
    path = Path(value)
    if not path.is_absolute() and path.suffix in (".yaml", ".yml") and (source.parent / path).is_file():
        return str(source.parent / path)
    return value


def experiment_overrides(spec: StudySpec, seed: int) -> dict[str, Any]:
    """What the study sets on each experiment: its overrides, steps, stop rule and the seed."""
    train: dict[str, Any] = {}
    if spec.steps is not None:
        train["steps"] = spec.steps
    if spec.stop_when is not None:
        train["stop_when"] = spec.stop_when.model_dump()
    return deep_merge(dict(spec.overrides), {"seed": seed, **({"train": train} if train else {})})


def _load_experiment(spec: StudySpec, source: Path, i: int, seed: int
                     ) -> tuple[ExperimentSpec, str, dict[str, Any]]:
    reference = _beside(source, spec.experiments[i])
    overrides = experiment_overrides(spec, seed)
    try:
        experiment, path = load_experiment_spec(reference, overrides)
        env = load_env_for(experiment)
        partition, _ = load_experiment_partition(experiment)
    except UserError as err:
        if spec.overrides and _loads_without_overrides(spec, reference, seed):
            raise UserError(f"{source}: key 'overrides' (merged onto experiment "
                            f"{spec.experiments[i]!r}): {err}") from None
        raise UserError(f"{source}: key 'experiments.{i}' ({spec.experiments[i]!r}): {err}") from None
    resolved = {"experiment": experiment.model_dump(mode="json"),
                "env": env.model_dump(mode="json"), "partition": partition.model_dump(mode="json")}
    return experiment, path, _without_neutral(resolved)


def _loads_without_overrides(spec: StudySpec, reference: str, seed: int) -> bool:
    """Whether the experiment loads once the study's `overrides` are left out: then they are
    what broke it, and the error names them."""
    try:
        load_experiment_spec(reference, experiment_overrides(spec.model_copy(
            update={"overrides": {}}), seed))
    except UserError:
        return False
    return True


def plan_study(spec: StudySpec, source: Path, out: Path, work: Path) -> list[Task]:
    """Every task of the study, in table order; fails before any work on a bad reference."""
    from modbot.faults.sweep import expand, load_sweep

    tasks: list[Task] = []
    names: dict[str, int] = {}
    trains: list[tuple[str, int, Task]] = []
    for i in range(len(spec.experiments)):
        # Loaded and validated once: the seeds differ only in the experiment's own `seed`
        # (a study of 10 000 seeds once reread each experiment's files per seed: a minute).
        first, path, first_resolved = _load_experiment(spec, source, i, spec.seeds[0])
        for seed in spec.seeds:
            experiment = first.model_copy(update={"seed": seed})
            resolved = {**first_resolved,
                        "experiment": {**first_resolved["experiment"], "seed": seed}}
            if names.setdefault(experiment.name, i) != i:
                raise UserError(f"{source}: experiments {names[experiment.name]} and {i} are both "
                                f"named '{experiment.name}'; their run folders would be one.")
            where = Path(experiment.name) / f"seed{seed}"
            task = Task(
                id=f"train/{experiment.name}/seed{seed}", kind="train", experiment=experiment.name,
                seed=seed, order=len(tasks),
                payload={"experiment_path": path, "overrides": experiment_overrides(spec, seed),
                         "run_dir": str(work / where), "policy_dir": str(out / POLICIES / where),
                         "steps": experiment.train.steps},
                fingerprint=fingerprint("train", resolved),
                meta={"agents": len(resolved["partition"]["agents"])},
                start_rank=(spec.seeds.index(seed) * len(spec.experiments) + i
                            if spec.run_order == "seeds" else len(tasks)))
            tasks.append(task)
            trains.append((experiment.name, seed, task))
    for a, b in spec.compare:
        for name in (a, b):
            if name not in names:
                raise UserError(f"{source}: key 'compare': no experiment '{name}' in this study. "
                                f"{did_you_mean(name, list(names))}")
    if spec.evaluation is not None:
        ev = spec.evaluation.model_dump()
        for name, seed, train in trains:
            tasks.append(Task(
                id=f"evaluate/{name}/seed{seed}", kind="evaluate", experiment=name, seed=seed,
                order=len(tasks), needs=train.id,
                payload={"policy_dir": train.payload["policy_dir"], **ev},
                fingerprint=fingerprint("evaluate", ev, train.fingerprint)))
    if spec.diagnosis is not None:
        diag = spec.diagnosis.model_dump()
        if diag["faults"] is not None:
            try:  # a relative path beside the study file; a name must exist
                diag["faults"] = str(resolve_scenario(_beside(source, diag["faults"]), "faults"))
            except UserError as err:
                raise UserError(f"{source}: key 'diagnosis.faults': {err}") from None
            # The scenario's text, not its path, determines the result.
            scenario_text = Path(diag["faults"]).read_text()
        for name, seed, train in trains:
            tasks.append(Task(
                id=f"diagnose/{name}/seed{seed}", kind="diagnose", experiment=name, seed=seed,
                order=len(tasks), needs=train.id,
                payload={"policy_dir": train.payload["policy_dir"], **diag},
                fingerprint=fingerprint("diagnose", _without_neutral({**diag, "faults": (
                    scenario_text if diag["faults"] is not None else None)}, NEUTRAL_DIAGNOSIS),
                    train.fingerprint)))
    for j, reference in enumerate(spec.sweeps):
        from modbot.envs import make_env

        try:
            sweep, where = load_sweep(_beside(source, reference))
            cells = expand(sweep, make_env(sweep.preset).robot.arm_joints, where)
        except UserError as err:
            raise UserError(f"{source}: key 'sweeps.{j}' ({reference!r}): {err}") from None
        settings = {"sweep": sweep.name, "preset": sweep.preset, "episodes": sweep.episodes,
                    "seed": sweep.seed}
        for name, seed, train in trains:
            for cell in cells:
                job = {"policy": train.payload["policy_dir"], "policy_label": f"{name}-seed{seed}",
                       "experiment": name, "preset": sweep.preset, "cell": cell,
                       "episodes": sweep.episodes, "seed": sweep.seed, "trace_dir": None}
                tasks.append(Task(
                    id=f"sweep/{sweep.name}/{name}/seed{seed}/{cell['key']}", kind="sweep",
                    experiment=name, seed=seed, order=len(tasks), needs=train.id,
                    payload={"job": job},
                    fingerprint=fingerprint("sweep", settings, cell, train.fingerprint),
                    meta={"sweep": sweep.name}))
    adapts = _adaptation_tasks(spec, source, out, work, trains, tasks)
    _closed_loop_tasks(spec, source, trains, adapts, tasks)
    return tasks


def _scenario(source: Path, key: str, reference: str) -> tuple[str, str, str]:
    """(path, label, text) of a fault scenario a study names; its text, not its path, is what
    determines a result."""
    try:
        path = resolve_scenario(_beside(source, reference), "faults")
    except UserError as err:
        raise UserError(f"{source}: key '{key}' ({reference!r}): {err}") from None
    return str(path), Path(path).stem, Path(path).read_text()


def _adaptation_tasks(spec: StudySpec, source: Path, out: Path, work: Path,
                      trains: list[tuple[str, int, Task]], tasks: list[Task]
                      ) -> dict[tuple[str, int], list[Task]]:
    """One `modbot adapt` per trained run × fault × agents mode; returns each run's
    `affected` adaptations (the closed loop's library)."""
    library: dict[tuple[str, int], list[Task]] = {}
    if spec.adaptation is None:
        return library
    settings = spec.adaptation.model_dump(exclude={"faults", "agents"})
    scenarios = [_scenario(source, f"adaptation.faults.{k}", f)
                 for k, f in enumerate(spec.adaptation.faults)]
    for name, seed, train in trains:
        one_agent = train.meta["agents"] == 1
        modes = spec.adaptation.agents
        if one_agent:  # its only agent is the affected one: one mode, not two equal runs
            modes = ["affected"] if "affected" in modes else modes[:1]
        for path, label, text in scenarios:
            for mode in modes:
                where = Path("adapt") / name / f"seed{seed}" / f"{label}-{mode}"
                parent = (train.payload["run_dir"] if settings["replay"] == "keep"
                          else train.payload["policy_dir"])  # keep: the buffers of the run
                task = Task(
                    id=f"adapt/{name}/seed{seed}/{label}/{mode}", kind="adapt", experiment=name,
                    seed=seed, order=len(tasks), needs=train.id,
                    payload={"parent": parent, "faults": path, "agents": mode, **settings,
                             "run_dir": str(work / where), "policy_dir": str(out / POLICIES / where)},
                    fingerprint=fingerprint("adapt", settings, mode, text, train.fingerprint),
                    meta={"fault": label, "agents": mode})
                tasks.append(task)
                if mode == "affected":
                    library.setdefault((name, seed), []).append(task)
    return library


def _closed_loop_tasks(spec: StudySpec, source: Path, trains: list[tuple[str, int, Task]],
                       library: dict[tuple[str, int], list[Task]], tasks: list[Task]) -> None:
    """Each trained run × fault × response, the oracle and diagnosed ones after the run's
    adaptations (their policies are the library they switch to)."""
    if spec.closed_loop is None:
        return
    settings = spec.closed_loop.model_dump(exclude={"faults", "responses"})
    scenarios = [_scenario(source, f"closed_loop.faults.{k}", f)
                 for k, f in enumerate(spec.closed_loop.faults)]
    for name, seed, train in trains:
        entries = library.get((name, seed), [])
        for path, label, text in scenarios:
            for response in spec.closed_loop.responses:
                uses = [] if response == "none" else entries
                tasks.append(Task(
                    id=f"respond/{name}/seed{seed}/{label}/{response}", kind="respond",
                    experiment=name, seed=seed, order=len(tasks), needs=train.id,
                    after=tuple(t.id for t in uses),
                    payload={"policy_dir": train.payload["policy_dir"], "faults": path,
                             "respond": response, **settings,
                             "library": [t.payload["policy_dir"] for t in uses]},
                    fingerprint=fingerprint("respond", _without_neutral(settings, NEUTRAL_DIAGNOSIS),
                                            response, text,
                                            train.fingerprint,
                                            [t.fingerprint for t in uses]),
                    meta={"fault": label, "response": response}))
