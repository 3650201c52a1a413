"""Mutation fuzz over a real study folder (the committed arms-ur5 study): with any one of its
files damaged (study.json, study.yaml, the journal tasks.jsonl), `modbot study status` and the
table refresh of `modbot study report` either work or raise one UserError naming the file,
never another exception, and they change no file outside the folder.

Seeded like tests/test_fuzz_scenarios.py (a failure is reproducible): a JSON or YAML value
replaced by another type or a non-finite number, a key deleted, the text cut short, a byte that
is not UTF-8. It found the journal fields that went unchecked into status lines and pyarrow
(a success rate that is a list, a cell key that is a mapping).
"""

from __future__ import annotations

import json
import math
import random
import shutil
from pathlib import Path

import pytest
import yaml

from modbot.errors import UserError
from modbot.spec.base import PACKAGE
from modbot.study.runner import refresh_tables, study_status
from test_fuzz_scenarios import _paths, damage_bytes  # the scenario fuzz's document walk

SOURCE = PACKAGE.parent / "docs" / "results" / "studies" / "arms-ur5"
FILES = ("study.json", "study.yaml", "tasks.jsonl", "results.csv")
MUTATIONS_PER_FILE = 10
STRANGE = [None, True, -1, 2**70, math.nan, math.inf, "", "x", [], {}, [1, "a"], {"y": []}]


def _mutate_document(doc, rng: random.Random):
    paths = [p for p, _ in _paths(doc) if p]
    if not paths:
        return rng.choice(STRANGE)
    path = rng.choice(paths)
    node = doc
    for key in path[:-1]:
        node = node[key]
    if isinstance(node, dict) and rng.random() < 0.25:
        del node[path[-1]]
    else:
        node[path[-1]] = rng.choice(STRANGE)
    return doc


def mutate(name: str, text: str, rng: random.Random) -> bytes:
    kind = rng.choice(["value", "value", "value", "cut", "bytes"])
    damaged = damage_bytes(kind, text, rng)
    if damaged is not None:
        return damaged
    if name == "tasks.jsonl":  # one journal line's result
        lines = text.splitlines()
        i = rng.randrange(len(lines))
        lines[i] = json.dumps(_mutate_document(json.loads(lines[i]), rng))
        return ("\n".join(lines) + "\n").encode()
    if name == "study.json":
        return json.dumps(_mutate_document(json.loads(text), rng)).encode()
    if name == "study.yaml":
        return yaml.safe_dump(_mutate_document(yaml.safe_load(text), rng)).encode()
    lines = text.splitlines()  # results.csv: one cell of one row
    i = rng.randrange(1, len(lines))
    cells = lines[i].split(",")
    cells[rng.randrange(len(cells))] = str(rng.choice(STRANGE))
    lines[i] = ",".join(cells)
    return ("\n".join(lines) + "\n").encode()


@pytest.fixture(scope="module")
def study_folder(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("study") / "arms-ur5"
    folder.mkdir()
    for name in (*FILES, "curves.csv", "timing.csv"):
        shutil.copy2(SOURCE / name, folder / name)
    return folder


@pytest.mark.parametrize("name", FILES)
def test_a_damaged_study_folder_reads_or_raises_a_user_error(name, study_folder, tmp_path):
    rng = random.Random(f"{name}-2026")
    text = (study_folder / name).read_text()
    for trial in range(MUTATIONS_PER_FILE):
        folder = tmp_path / f"t{trial}"
        shutil.copytree(study_folder, folder)
        (folder / name).write_bytes(mutate(name, text, rng))
        before = sorted(p.name for p in tmp_path.iterdir())
        for command in (study_status, refresh_tables):
            try:
                command(folder)
            except UserError as exc:
                assert str(folder) in str(exc), f"{command.__name__}: {exc}"
        assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written beside it
        shutil.rmtree(folder)
