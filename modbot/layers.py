"""The order of modbot's stages: a module may import from its own stage and the stages before
it, never from a later one (tests/test_layers.py checks every import in modbot/, and
docs/architecture.md is checked against this list). The data flow reads left to right:

URDF → robot → sim → controller → env → expert → rollouts → traces → agents → training →
faults → studies → entry points.
"""

from __future__ import annotations

LAYERS: tuple[tuple[str, ...], ...] = (
    ("errors", "markdown", "files"),  # UserError, Markdown tables, atomic writes, journals, locks
    ("spec", "compiled"),  # YAML → validated specs; the build cache of the compiled parts
    ("robot",),  # URDF → canonical joint order, Pinocchio model
    ("sim",),  # robot + scene → MuJoCo world, index maps, robot report
    ("control",),  # state + reference → torques (Pinocchio), the motor map
    ("envs",),  # gymnasium env: action → controller → MuJoCo → observation, reward
    ("expert",),  # the scripted reference policy
    ("eval",),  # the one episode loop and Policy protocol
    ("viz",),  # Rerun traces of episodes
    ("agents",),  # partitions, observation views, the PettingZoo env
    ("train",),  # learners (modbot's SAC, SB3's PPO), run folders
    ("faults",),  # fault hooks, sweeps, adaptation
    ("study",),  # experiments × seeds × faults as tasks, on a local pool or Ray
    ("bench", "demo", "cli", "api", "build", "layers", "__init__", "__main__"),  # entry points
)


def layer_of(module: str) -> int:
    """Index in LAYERS of `modbot.<stage>...` (the first component after `modbot`)."""
    stage = module.split(".")[1] if "." in module else "__init__"
    for i, names in enumerate(LAYERS):
        if stage in names:
            return i
    raise KeyError(f"modbot.{stage} is in no layer of modbot/layers.py")
