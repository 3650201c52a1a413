"""Mutation fuzz over every shipped scenario file: a damaged file either loads or raises a
UserError (a message naming the file), never another exception.

The mutations are seeded, so a failure is reproducible: a value replaced by another type, a
number by NaN / infinity / a huge or negative one, a key deleted or misspelt, a mapping by a
list, the text cut short or given bytes that are not UTF-8. A well-kept property-testing library
(Hypothesis) would shrink failures; this seeded mutator needs no new dependency and found the
defects it guards against (an unbounded substep count, NaN onsets, empty ranges, references that
did not name the referring file).
"""

from __future__ import annotations

import math
import random
from pathlib import Path

import pytest
import yaml

from modbot.envs import make_env
from modbot.errors import UserError
from modbot.spec.base import SCENARIOS_DIR

# A NumPy warning (NaN from an accepted absurd value) fails the test too: silent acceptance.
pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")

FILES = sorted(SCENARIOS_DIR.rglob("*.yaml"))
MUTATIONS_PER_FILE = 60
STRANGE = [None, True, -1, 0, 2**40, -(2**70), 1e308, math.nan, math.inf, -math.inf, "",
           "../../x", "é\u0000", [], {}, [1, "a", None], {"x": {"y": []}}, 3.5, "panda_joint9"]


def _paths(node, prefix=()):
    """Every (path, value) in a YAML document."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


def _set(doc, path, value):
    if not path:
        return value
    node = doc
    for p in path[:-1]:
        node = node[p]
    node[path[-1]] = value
    return doc


def _delete(doc, path):
    node = doc
    for p in path[:-1]:
        node = node[p]
    del node[path[-1]]
    return doc


def damage_bytes(kind: str, text: str, rng: random.Random) -> bytes | None:
    """`cut`: the text cut short (a write interrupted); `bytes`: one byte that is not UTF-8;
    any other kind: None (a change to the document, made by the caller)."""
    if kind == "cut":
        return text[: rng.randrange(len(text))].encode()
    if kind == "bytes":
        raw = bytearray(text.encode())
        raw[rng.randrange(len(raw))] = 0xFF
        return bytes(raw)
    return None


def mutate(text: str, rng: random.Random) -> bytes:
    kind = rng.choice(["value", "value", "value", "delete", "rename", "shape", "cut", "bytes"])
    damaged = damage_bytes(kind, text, rng)
    if damaged is not None:
        return damaged
    doc = yaml.safe_load(text)
    paths = [p for p, _ in _paths(doc) if p]
    if not paths:
        return b"[]"
    path = rng.choice(paths)
    if kind == "value":
        doc = _set(doc, path, rng.choice(STRANGE))
    elif kind == "delete":
        doc = _delete(doc, path)
    elif kind == "rename" and isinstance(path[-1], str):
        parent = doc
        for p in path[:-1]:
            parent = parent[p]
        parent[path[-1] + "x"] = parent.pop(path[-1])
    else:
        doc = _set(doc, path, [doc] if not path else ["a", "b"])
    return yaml.safe_dump(doc, allow_unicode=True).encode()


@pytest.fixture(scope="module")
def env():
    return make_env("default")


def _load(kind: str, path: Path, env) -> None:
    if kind == "tasks":
        make_env(str(path))
    elif kind == "robots":
        from modbot.robot.chain import build_robot
        from modbot.spec.robot import load_robot_spec

        build_robot(load_robot_spec(str(path)))
    elif kind == "modules":  # a module file, put into an assembly in its own slot
        from modbot.robot.chain import build_robot
        from modbot.spec.modules import load_module_file
        from modbot.spec.robot import RobotSpec

        _, module = load_module_file(str(path))
        assembly = {"arm": {"arm_module": str(path), "tool": "panda_hand"},
                    "tool": {"arm": "panda_arm", "tool": str(path)},
                    "link": {"arm": "panda_arm", "tool": "panda_hand",
                             "links": [{"module": str(path), "at": "panda_joint4"}]}}[module.kind]
        assembly = {("arm" if k == "arm_module" else k): v for k, v in assembly.items()}
        build_robot(RobotSpec(name="fuzz", assembly=assembly))
    elif kind == "partitions":
        from modbot.agents.partition import build_partition, load_partition_spec

        spec, source = load_partition_spec(str(path))
        build_partition(spec, tuple(s.name for s in env.action_slices), source)
    elif kind == "experiments":
        from modbot.spec.experiment import (load_env_for, load_experiment_partition,
                                            load_experiment_spec)

        spec, _ = load_experiment_spec(str(path))
        load_env_for(spec)
        load_experiment_partition(spec)
    elif kind == "faults":
        from modbot.faults.scenario import FaultInjector, load_scenario

        injector = FaultInjector(env, load_scenario(str(path), env), seed=0)
        injector.reset(seed=0)
        injector.step(env.action_space.sample() * 0)
        injector.close()
    elif kind == "sweeps":
        from modbot.faults.sweep import expand, load_sweep

        spec, _ = load_sweep(str(path))
        expand(spec, env.robot.arm_joints)
    elif kind == "studies":
        from modbot.study.plan import load_study, plan_study

        spec, source = load_study(str(path))
        plan_study(spec, source, Path("runs/unused"), Path("runs/unused/work"))  # writes nothing
    else:
        raise AssertionError(kind)


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(SCENARIOS_DIR)) for p in FILES])
def test_damaged_scenario_files_load_or_raise_a_user_error(path, env, tmp_path):
    kind = path.relative_to(SCENARIOS_DIR).parts[0]
    text = path.read_text()
    rng = random.Random(f"{path.name}-fuzz")
    for i in range(MUTATIONS_PER_FILE):
        damaged = tmp_path / kind / f"{path.stem}.yaml"
        damaged.parent.mkdir(exist_ok=True)
        damaged.write_bytes(mutate(text, rng))
        try:
            _load(kind, damaged, env)
        except UserError as err:
            assert str(damaged) in str(err) or damaged.stem in str(err), (i, str(err)[:300])
        except Exception as exc:  # noqa: BLE001 - the point of the test
            pytest.fail(f"mutation {i} of {path.name} raised {type(exc).__name__}: {exc}\n"
                        f"--- file ---\n{damaged.read_bytes()[:2000]!r}")
