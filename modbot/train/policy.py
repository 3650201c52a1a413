"""Training stage: a learning system (or a run folder's) as the Policy every rollout runs
(modbot.eval.rollout): its deterministic joint action, one action group per agent."""

from __future__ import annotations

from pathlib import Path

from modbot.eval.rollout import Policy
from modbot.train.system import LearningSystem


def system_policy(system: LearningSystem, label: str | None = None) -> Policy:
    part = system.partition
    groups = {a: [int(i) for i in part.cluster(a)] for a in part.agents}
    return Policy(system.act_deterministic, lambda seed: system.reset_episode(), system.env,
                  label or system.spec.name, groups, system)


def policy_from_run(run_dir: str | Path) -> Policy:
    """A run folder's policy (its latest checkpoint), labelled with its experiment's name."""
    from modbot.train.runs import system_from_run

    system, spec = system_from_run(Path(run_dir))
    return system_policy(system, spec.name)
