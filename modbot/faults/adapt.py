"""Faults stage: re-adaptation: fine-tune a trained run under a fault scenario, either only the
agents whose cluster holds a faulty DoF (the others frozen: deterministic, no updates, weights
unchanged byte for byte) or all of them. Writes a run folder like `modbot train`, whose
metrics.csv is the success rate under the fault against adaptation steps (step 0: unadapted).

Affected DoFs: a fault's `joint` (and, for `agent_dropout`, its `dofs`; for `gripper_failure`,
`gripper`). Faults without a joint (delays, payload) affect every agent.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from modbot.errors import UserError
from modbot.faults.scenario import FaultInjector, FaultScenario, load_scenario
from modbot.train.runs import system_from_run
from modbot.train.system import LearningSystem


def affected_agents(system: LearningSystem, scenario: FaultScenario) -> set[str]:
    dofs: set[str] = set()
    everything = False
    for entry in scenario.faults:
        p = entry.params
        joints = list(entry.randomize.get("joint", [])) + ([p["joint"]] if "joint" in p else [])
        if joints:
            dofs.update(joints)
        elif entry.type == "agent_dropout":
            dofs.update(p.get("dofs", []))
        elif entry.type == "gripper_failure":
            dofs.add("gripper")
        else:
            everything = True
    names = system.partition.action_names
    out = set()
    for slot in system.slots:
        owned = {names[i] for i in slot.action_indices}
        if everything or owned & dofs:
            out.add(slot.learner.name)
    if system.meta is not None and everything:
        out.add("meta")
    return out


def adapt(run_dir: Path, faults: str, steps: int, agents: Literal["affected", "all"] = "affected",
          out: Path | None = None, progress: bool = True, evaluate_every: int | None = None,
          eval_episodes: int | None = None) -> dict[str, Any]:
    """Fine-tune `run_dir`'s policy under `faults` for `steps` env steps. Evaluation under the
    fault every `evaluate_every` steps (default: the parent's schedule, at least 5 points) with
    `eval_episodes` episodes (default: the parent's); no early stop, so that runs of different
    modes give curves over the same steps."""
    from modbot.train.trainer import Trainer

    system, spec = system_from_run(run_dir)
    scenario = load_scenario(faults, system.env)
    learner_names = {l.name for l in system.learners}
    trained = learner_names if agents == "all" else affected_agents(system, scenario)
    if not trained:
        raise UserError(f"no agent of {run_dir} drives a DoF that {faults} faults.")
    frozen = frozenset(learner_names - trained)
    for learner in system.learners:  # adapt from the trained policy: no random warm-up
        if hasattr(learner, "learning_starts"):
            learner.learning_starts = 0
    name = f"{spec.name}-adapt-{agents}"
    out = Path(out) if out else Path(run_dir).parent / f"{Path(run_dir).name}-adapt-{scenario.name}-{agents}"
    spec = spec.model_copy(update={
        "name": name,
        "demonstrations": None,  # the nominal expert's episodes would teach nominal behaviour
        "train": spec.train.model_copy(update={"steps": steps, "stop_when": None,
                                               "checkpoint_every": min(spec.train.checkpoint_every, steps)}),
        "evaluation": spec.evaluation.model_copy(update={
            "every": evaluate_every or max(1, min(spec.evaluation.every, steps // 5 or 1)),
            "episodes": eval_episodes or spec.evaluation.episodes}),
    })
    train_env = FaultInjector(system.env, scenario, seed=spec.seed)
    from modbot.envs import make_env

    eval_env = FaultInjector(make_env(system.env.spec_config), scenario, seed=spec.evaluation.seed)
    trainer = Trainer(spec, out, system=system, train_env=train_env, eval_env=eval_env,
                      frozen=frozen, progress=progress,
                      extra_config={"adaptation": {"parent_run": str(run_dir), "faults": faults,
                                                   "scenario": scenario.model_dump(mode="json"),
                                                   "agents": agents, "trained": sorted(trained),
                                                   "frozen": sorted(frozen)}})
    result = trainer.train(steps)
    return {**result, "trained": sorted(trained), "frozen": sorted(frozen), "faults": faults}
