"""Training stage: the registry of learners (modbot's SAC, SB3's PPO) and their hyper-parameter
presets, and the check of an experiment's hyper-parameters (no torch imported: a typo in a
file is refused in well under a second).

`faithful` reproduces the original code's settings (paper-notes §3) with its defects fixed:
PPO's entropy term has the right sign (coefficient 0), SAC's target Q is not clamped (the
original clamp to ±100 saturates in the lift phase; `target_q_clamp: 100` reproduces it).
`learn` is modbot's recommended SAC for the `learn` task preset (1 gradient step per env step,
LayerNorm critics). `fast` is for cheap learning checks. `actor_average_tau` (SAC, off unless
set) deploys a moving average of the actor's weights (learners.SacLearner).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from modbot.errors import UserError, did_you_mean
from modbot.spec.experiment import AllAgentsSpec, ExperimentSpec, load_experiment_partition
from modbot.spec.partition import ALGORITHM_NAMES, PartitionSpec
from modbot.train.hyperparameters import NO_GSDE, RULES, valid

# The meta-agent's PPO settings where its spec leaves them out (a short rollout per update).
META_DEFAULTS = {"n_steps": 60, "batch_size": 60, "n_epochs": 10}

@dataclass(frozen=True)
class AlgorithmEntry:
    name: str
    presets: dict[str, dict[str, Any]]

    def valid_keys(self) -> list[str]:
        return sorted(RULES[self.name])


ALGORITHMS: dict[str, AlgorithmEntry] = {
    "sac": AlgorithmEntry("sac", {
        "faithful": dict(
            net_arch=[64, 64], learning_rate=3e-4, gamma=0.99, tau=0.005,
            batch_size=256,  # the code's value (the paper says 512)
            train_freq=600, gradient_steps=50,  # 50 gradient steps after each 600-step episode
            buffer_size=600_000, learning_starts=0, ent_coef="auto_1.0",
            target_entropy="auto",  # −|A| of the agent's own action
            target_q_clamp=None,  # the original clamped target Q to ±100: set 100 to reproduce
        ),
        # modbot's learnable grasp-and-lift (docs/training.md): the faithful settings with one
        # gradient step per env step and LayerNorm in the critics.
        "learn": dict(
            net_arch=[64, 64], learning_rate=3e-4, gamma=0.99, tau=0.005, batch_size=256,
            train_freq=1, gradient_steps=1, buffer_size=300_000, learning_starts=0,
            ent_coef="auto_1.0", target_entropy="auto", target_q_clamp=None,
            critic_layer_norm=True,
        ),
        "fast": dict(
            net_arch=[64, 64], learning_rate=1e-3, gamma=0.9, tau=0.01, batch_size=128,
            train_freq=1, gradient_steps=1, buffer_size=100_000, learning_starts=500,
            ent_coef="auto_0.1",
        ),
    }),
    "ppo": AlgorithmEntry("ppo", {
        "faithful": dict(
            net_arch=[64, 64], learning_rate=3e-4, n_steps=600, batch_size=256,
            n_epochs=21,  # 50 minibatches of 256 per 600-step update, as the code ran
            gamma=0.99, gae_lambda=0.95, clip_range=0.2,
            max_grad_norm=1e9,  # no gradient clipping, as the code ran
            ent_coef=0.0,  # the code's entropy term had the wrong sign: fixed by leaving it out
        ),
        "fast": dict(
            net_arch=[64, 64], learning_rate=3e-4, n_steps=1024, batch_size=128, n_epochs=10,
            gamma=0.95, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
        ),
    }),
}
assert set(ALGORITHMS) == set(ALGORITHM_NAMES), "modbot.spec.partition.ALGORITHM_NAMES"


def resolve_hyperparameters(algorithm: str, preset: str, overrides: dict[str, Any],
                            where: str) -> dict[str, Any]:
    """Preset + overrides, each override checked against its rule (modbot/train/hyperparameters.py:
    a type and a range per key, strict)."""
    if algorithm not in ALGORITHMS:
        raise UserError(f"{where}: unknown algorithm '{algorithm}'. "
                        f"{did_you_mean(algorithm, list(ALGORITHMS))}")
    entry = ALGORITHMS[algorithm]
    if preset not in entry.presets:
        raise UserError(f"{where}: unknown {algorithm} preset '{preset}'. "
                        f"{did_you_mean(preset, list(entry.presets))}")
    rules = RULES[algorithm]
    for key, value in overrides.items():
        if key not in rules:
            raise UserError(f"{where}: unknown {algorithm} hyper-parameter '{key}'. "
                            f"{did_you_mean(key, sorted(rules))}")
        if not valid(rules[key], value):
            raise UserError(f"{where}: hyper-parameter {key}: {value!r} should be "
                            f"{rules[key].describe()}.")
    if algorithm == "sac" and overrides.get("use_sde"):
        raise UserError(f"{where}: {NO_GSDE}")
    out = {**entry.presets[preset], **overrides}
    if algorithm == "sac" and out["batch_size"] > out["buffer_size"]:
        raise UserError(f"{where}: hyper-parameter batch_size: {out['batch_size']} is more than "
                        f"buffer_size {out['buffer_size']}: no batch could ever be drawn.")
    return out


def apply_all_agents(partition: PartitionSpec, settings: AllAgentsSpec) -> PartitionSpec:
    """The partition with the experiment's `all_agents` preset and hyper-parameters applied to
    every agent (idempotent: a run folder's recorded partition already has them)."""
    if settings.preset is None and not settings.hyperparameters:
        return partition
    agents = {}
    for name, agent in partition.agents.items():
        update = {"hyperparameters": {**agent.hyperparameters, **settings.hyperparameters}}
        if settings.preset is not None:
            update["preset"] = settings.preset
        agents[name] = agent.model_copy(update=update)
    return partition.model_copy(update={"agents": agents})


def check_all_agents(spec: ExperimentSpec, partition: PartitionSpec) -> None:
    """The experiment's `all_agents` preset and hyper-parameters checked against each agent's
    learner before they are merged in, so that an error names the experiment's file and key
    rather than the partition file they were merged into."""
    settings = spec.all_agents
    if settings.preset is None and not settings.hyperparameters:
        return
    where = f"{spec._source or f'experiment {spec.name!r}'}: key 'all_agents'"
    for name, agent in partition.agents.items():
        resolve_hyperparameters(agent.algorithm, settings.preset or agent.preset,
                                settings.hyperparameters, f"{where} (agent {name})")


def check_hyperparameters(spec: ExperimentSpec) -> None:
    """Every learner's hyper-parameters of an experiment, resolved as `build_system` resolves
    them (its partition's agents, `all_agents`, a split head, a meta-agent), before any model is
    built."""
    partition_spec, source = load_experiment_partition(spec)
    check_all_agents(spec, partition_spec)
    ps = apply_all_agents(partition_spec, spec.all_agents)
    try:
        if ps.meta is not None:
            resolve_hyperparameters("ppo", ps.meta.preset, ps.meta.hyperparameters,
                                    f"{source}: meta")
        agents = ps.agents.items()
        if ps.learners == "split_head":
            agents = [next(iter(agents))]
        for name, agent in agents:
            resolve_hyperparameters(agent.algorithm, agent.preset, agent.hyperparameters,
                                    f"{source}: agents" if ps.learners == "split_head"
                                    else f"{source}: agents.{name}")
    except UserError as err:  # as build_system names it: the experiment's key, then the file
        raise UserError(f"{spec._source or f'experiment {spec.name!r}'}: key 'partition' "
                        f"({spec.partition!r}): {err}") from None
