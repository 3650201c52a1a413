"""Faults stage: re-adaptation: fine-tune a trained run under a fault scenario, either only the
agents whose cluster holds a faulty DoF (the others frozen: deterministic, no updates, weights
unchanged byte for byte) or all of them. Writes a run folder like `modbot train`, whose
metrics.csv is the success rate under the fault against adaptation steps (step 0: unadapted).

Affected DoFs: what each fault type declares (`Fault.affected_dofs`: its `joint`, an
`agent_dropout`'s `dofs`, a `gripper_failure`'s gripper); faults on the whole robot (delays,
payload) affect every agent.
"""

from __future__ import annotations

import os

from pathlib import Path
from typing import Any, Literal

from modbot.errors import UserError
from modbot.spec.base import safe_file_name, validate
from modbot.faults.library import FAULTS
from modbot.faults.scenario import FaultInjector, FaultScenario, load_scenario
from modbot.train.runs import latest_checkpoint, system_from_run
from modbot.train.system import LearningSystem


def affected_agents(system: LearningSystem, scenario: FaultScenario | None,
                    extra_dofs: tuple[str, ...] = ()) -> set[str]:
    """The learners whose cluster holds a DoF that one of the scenario's faults declares it
    affects (Fault.affected_dofs), or one of `extra_dofs` (a reconfiguration's, derived from
    the assembly); a fault on the whole robot affects every learner."""
    dofs: set[str] = set(extra_dofs)
    everything = False
    names = system.partition.action_names
    for entry in (scenario.faults if scenario is not None else ()):
        declared = FAULTS[entry.type].affected_dofs(
            {**entry.params, **({"joint": entry.randomize["joint"]} if "joint" in entry.randomize
                                else {})}, tuple(names))
        if declared is None:
            everything = True
        else:
            dofs |= declared
    out = set()
    for slot in system.slots:
        owned = {names[i] for i in slot.action_indices}
        if everything or owned & dofs:
            out.add(slot.learner.name)
    if system.meta is not None and everything:
        out.add("meta")
    return out


Replay = Literal["fresh", "keep"]
Demonstrations = Literal["none", "nominal", "faulted"]


def adapt(run_dir: Path, faults: str | None, steps: int,
          agents: Literal["affected", "all"] = "affected",
          out: Path | None = None, progress: bool = True, evaluate_every: int | None = None,
          eval_episodes: int | None = None, replay: Replay = "fresh",
          demonstrations: Demonstrations = "none", robot: str | None = None) -> dict[str, Any]:
    """Fine-tune `run_dir`'s policy under `faults` for `steps` env steps. Evaluation under the
    fault every `evaluate_every` steps (default: the parent's schedule, at least 5 points) with
    `eval_episodes` episodes (default: the parent's); no early stop, so that runs of different
    modes give curves over the same steps.

    replay: `fresh` (empty buffers: only experience under the fault) or `keep` (the parent's
    replay buffers from its latest checkpoint, the fault's transitions added to them).
    demonstrations: the parent's `demonstrations:` settings, recorded with the scripted expert
    in the nominal env (`nominal`), under the same fault (`faulted`), or none (`none`).
    robot: a reconfiguration as a design change (a robot file: another assembly of modules with
    the run's joints, e.g. a longer link or another tool); 'affected' then also takes the agents
    of every joint in or after the first changed module (derived from the two assemblies)."""
    from modbot.train.trainer import Trainer

    if faults is None and robot is None:
        raise UserError("modbot adapt: give --faults (a fault scenario), --robot (another "
                        "assembly), or both.")
    reached: tuple[str, ...] = ()
    if robot is not None:
        from modbot.robot.assembly import changed_dofs
        from modbot.robot.chain import build_robot
        from modbot.spec.robot import load_robot_spec

        from modbot.spec.robot import RobotSpec
        from modbot.train.runs import read_run_config

        recorded = validate(RobotSpec, read_run_config(run_dir)["env"]["robot"],
                            f"{Path(run_dir) / 'config.yaml'} (env.robot)")
        try:
            new_spec = load_robot_spec(robot)
            reached = changed_dofs(build_robot(recorded), build_robot(new_spec))
            system, spec = system_from_run(run_dir, new_spec.model_dump())
        except UserError as err:  # name the flag: the robot given may just not be this run's
            raise UserError(f"--robot {robot}: {err}") from None
    else:
        system, spec = system_from_run(run_dir)
    scenario = None if faults is None else load_scenario(faults, system.env)
    if demonstrations != "none" and spec.demonstrations is None:
        raise UserError(f"--demonstrations {demonstrations}: {run_dir} was trained without "
                        "`demonstrations:`, so there are no settings to reuse. Valid choice "
                        "here: none.")
    if replay == "keep":
        folder = latest_checkpoint(run_dir)
        for learner in system.learners:
            if not (folder / f"{learner.name}.replay.npz").is_file():
                raise UserError(f"--replay keep: checkpoint {folder} has no replay buffer for "
                                f"agent '{learner.name}' (saved without buffers, e.g. a shipped "
                                "example). Valid choices: fresh, keep.")
            learner.load(folder, with_buffer=True)
    learner_names = {l.name for l in system.learners}
    trained = learner_names if agents == "all" else affected_agents(system, scenario, reached)
    change = " and ".join(x for x in (faults, robot and f"robot {robot}") if x)
    if not trained:
        raise UserError(f"no agent of {run_dir} drives a DoF that {change} reaches.")
    frozen = frozenset(learner_names - trained)
    for learner in system.learners:  # adapt from the trained policy: no random warm-up
        if hasattr(learner, "learning_starts"):
            learner.learning_starts = 0
    name = f"{spec.name}-adapt-{agents}"
    what = "-".join(x for x in (scenario and scenario.name,
                                 robot and system.env.robot.name) if x)
    out = Path(out) if out else Path(run_dir).parent / safe_file_name(
        f"{Path(run_dir).name}-adapt-{what}-{agents}")
    spec = spec.model_copy(update={
        "name": name,
        "demonstrations": None if demonstrations == "none" else spec.demonstrations,
        "train": spec.train.model_copy(update={"steps": steps, "stop_when": None,
                                               "checkpoint_every": min(spec.train.checkpoint_every, steps)}),
        "evaluation": spec.evaluation.model_copy(update={
            "every": evaluate_every or max(1, min(spec.evaluation.every, steps // 5 or 1)),
            "episodes": eval_episodes or spec.evaluation.episodes}),
    })
    from modbot.envs import make_env

    def faulted(env, seed):  # a reconfiguration alone: the new robot, no fault injected
        return env if scenario is None else FaultInjector(env, scenario, seed=seed)

    train_env = faulted(system.env, spec.seed)
    eval_env = faulted(make_env(system.env.spec_config), spec.evaluation.seed)
    demo_env = None  # no demonstrations: no env to record them in
    if demonstrations == "faulted":
        demo_env = faulted(make_env(system.env.spec_config), spec.seed + 1)
    elif demonstrations == "nominal":  # a fresh env: the training env's motor map is faulted
        demo_env = make_env(system.env.spec_config)
    trainer = Trainer(spec, out, system=system, train_env=train_env, eval_env=eval_env,
                      frozen=frozen, progress=progress, demonstration_env=demo_env, adapting=True,
                      # The parent relative to this run folder: the pair moves together.
                      extra_config={"adaptation": {"parent_run": os.path.relpath(
                          Path(run_dir).resolve(), Path(out).resolve()), "faults": faults,
                                                   "scenario": None if scenario is None else
                                                   scenario.model_dump(mode="json"),
                                                   "robot": robot,
                                                   "reached_dofs": list(reached),
                                                   "agents": agents, "trained": sorted(trained),
                                                   "replay": replay,
                                                   "demonstrations": demonstrations,
                                                   "frozen": sorted(frozen)}})
    result = trainer.train(steps)
    return {**result, "trained": sorted(trained), "frozen": sorted(frozen), "faults": faults,
            "robot": robot, "reached_dofs": list(reached)}
