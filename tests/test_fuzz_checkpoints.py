"""Mutation fuzz over a real checkpoint: each file of a trained run's latest checkpoint (the
agents' SB3 zips, entry by entry; the normalizer; state.json) damaged, the manifest rewritten to
match (as a buggy tool, or a hand, would leave it: the damage is then the content's, not a hash
mismatch), then `modbot evaluate` and `modbot export` of the run (`modbot train --resume` for
state.json, which only a resumed training reads): each works or gives exit code 2 with one
error line naming a file of the run, never a traceback.

Seeded like tests/test_fuzz_scenarios.py; tests/test_checkpoint_safety.py has the named cases
(pickles, truncation, NaN weights, foreign shapes) this generalizes.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import random
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest

from modbot.cli.main import main
from modbot.train.checkpoint_files import write_manifest

MUTATIONS = 8
STRANGE = [None, True, -1, 2**70, math.nan, "x", [], {}, [1, "a"]]


@pytest.fixture(scope="module")
def tiny_run(reach_run_200_steps) -> Path:
    return reach_run_200_steps  # conftest.py: two SAC agents, 200 steps, one checkpoint


def _latest(run: Path) -> Path:
    return run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()


def _mutate_json(text: str, rng: random.Random) -> str:
    doc = json.loads(text)
    keys = [k for k in doc] if isinstance(doc, dict) else []
    if not keys:
        return json.dumps(rng.choice(STRANGE))
    key = rng.choice(keys)
    if rng.random() < 0.3:
        del doc[key]
    else:
        doc[key] = rng.choice(STRANGE)
    return json.dumps(doc)


def _mutate_npz(path: Path, rng: random.Random) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    key = rng.choice(sorted(arrays))
    kind = rng.choice(["nan", "shape", "dtype", "drop"])
    if kind == "nan":
        arrays[key] = np.full_like(arrays[key], np.nan, dtype=float)
    elif kind == "shape":
        arrays[key] = np.zeros(arrays[key].size + 3)
    elif kind == "dtype":
        arrays[key] = np.array(["a"] * max(1, arrays[key].size))
    else:
        del arrays[key]
    np.savez(path, **arrays)


def _mutate_zip(path: Path, rng: random.Random) -> None:
    with zipfile.ZipFile(path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    name = rng.choice(sorted(entries))
    content = entries[name]
    if name == "data":
        entries[name] = _mutate_json(content.decode(), rng).encode()
    elif rng.random() < 0.5:
        entries[name] = content[: rng.randrange(len(content))]
    else:
        del entries[name]
    with zipfile.ZipFile(path, "w") as z:
        for n, c in entries.items():
            z.writestr(n, c)


def _run(args: list[str]) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        code = main(args)
    return code, err.getvalue()


@pytest.mark.parametrize("target", ["A.sac.npz", "B.sac.npz", "normalizer.npz", "state.json",
                                    "stacked_sac_optimizers.npz"])
def test_a_damaged_checkpoint_with_a_matching_manifest_is_a_clear_error(target, tiny_run,
                                                                         tmp_path):
    rng = random.Random(f"{target}-2026")
    for trial in range(MUTATIONS):
        run = tmp_path / f"run{trial}"
        shutil.copytree(tiny_run, run)
        folder = _latest(run)
        path = folder / target
        if target.endswith(".zip"):
            _mutate_zip(path, rng)
        elif target.endswith(".npz"):
            _mutate_npz(path, rng)
        else:
            path.write_text(_mutate_json(path.read_text(), rng))
        write_manifest(folder)  # the damage is in the content, not in a stale hash
        commands = [["evaluate", str(run), "--episodes", "1", "--json"],
                    ["export", str(run), "--out", str(tmp_path / f"onnx{trial}")]]
        if target in ("state.json", "stacked_sac_optimizers.npz"):  # read by a resume only
            commands = [["train", "reach-two-sac", "--out", str(run), "--resume", "--steps",
                         "240"]]
        for args in commands:
            code, err = _run(args)
            assert code in (0, 2), f"{args[0]} exited {code}: {err}"
            if code == 2:
                assert str(run) in err and err.count("\n") == 1, err
        shutil.rmtree(run)
