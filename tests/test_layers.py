"""Imports point one way (modbot/layers.py): every `import modbot.x` in modbot/, at module
level or inside a function, goes to the importer's own stage or an earlier one; no circles."""

from __future__ import annotations

import ast
from pathlib import Path

import modbot
from modbot.layers import LAYERS, layer_of

PACKAGE = Path(modbot.__file__).parent


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1] if len(parts) > 1 else parts
        yield ".".join(parts), path


def _imports(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module == "modbot":
                yield from (f"modbot.{a.name}" for a in node.names)
            elif node.module.startswith("modbot."):
                yield node.module
        elif isinstance(node, ast.Import):
            yield from (a.name for a in node.names if a.name.startswith("modbot."))


def test_every_stage_is_in_a_layer():
    stages = {m.split(".")[1] for m, _ in _modules() if "." in m}
    listed = {s for names in LAYERS for s in names}
    assert stages <= listed, f"add these to modbot/layers.py: {sorted(stages - listed)}"


def test_imports_never_point_to_a_later_stage():
    wrong = []
    for module, path in _modules():
        here = layer_of(module)
        for target in _imports(path):
            if layer_of(target) > here:
                wrong.append(f"{path.relative_to(PACKAGE.parent)} imports {target}")
    assert not wrong, "imports against the layer order (modbot/layers.py):\n" + "\n".join(wrong)


def test_no_import_circles_between_stages_of_one_layer():
    edges: dict[str, set[str]] = {}
    for module, path in _modules():
        stage = module.split(".")[1] if "." in module else "__init__"
        for target in _imports(path):
            other = target.split(".")[1]
            if other != stage and layer_of(target) == layer_of(module):
                edges.setdefault(stage, set()).add(other)
    for a, targets in edges.items():
        for b in targets:
            assert a not in edges.get(b, set()), f"modbot.{a} and modbot.{b} import each other"


def test_the_architecture_doc_lists_the_layers_in_order():
    doc = (PACKAGE.parent / "docs" / "architecture.md").read_text()
    line = next(l for l in doc.splitlines() if l.startswith("Layers (modbot/layers.py):"))
    expected = " → ".join("/".join(names) for names in LAYERS)
    assert line == f"Layers (modbot/layers.py): {expected}", (
        f"docs/architecture.md should say:\nLayers (modbot/layers.py): {expected}")


def test_the_check_sees_an_import_against_the_order(tmp_path):
    # the test above can fail: an env module importing training is caught
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from modbot.train.system import LearningSystem\n")
    assert [t for t in _imports(bad)] == ["modbot.train.system"]
    assert layer_of("modbot.train.system") > layer_of("modbot.envs.manipulator")
