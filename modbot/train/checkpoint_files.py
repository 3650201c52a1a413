"""Training stage: read checkpoint files without running any code from them: modbot's NPZ
files (SAC agents, normalizers, replay buffers, random states; `np.load(allow_pickle=False)`)
and SB3 model files (.zip: PPO agents, and SAC agents of modbot before its own SAC).

SB3's own `load` unpickles parts of the file (the `data` entry's serialized spaces and schedules),
so a downloaded run folder could execute code when evaluated. modbot's learners are rebuilt from
the run's config, so all a checkpoint has to give are tensors: its `*.pth` state dicts, read with
`torch.load(weights_only=True)` (tensors and plain containers only), and two plain numbers from
the JSON `data` entry. Nothing serialized in it is ever decoded. The files stay SB3 zips, so SB3
(or any tool that reads them) can still load them where it trusts them.
"""

from __future__ import annotations

import io
import json
import math
import zipfile
from pathlib import Path
from typing import Any

import torch as th

from modbot.errors import UserError


def read_model_file(path: Path) -> tuple[dict[str, Any], dict[str, th.Tensor], dict[str, Any]]:
    """(state dicts by SB3 name, e.g. "policy", "actor.optimizer"; the pytorch variables, e.g.
    log_ent_coef; the plain JSON values of `data`) of one SB3 model file."""
    try:
        with zipfile.ZipFile(path) as z:
            names = set(z.namelist())
            if "policy.pth" not in names or "data" not in names:
                raise UserError(f"{path}: not an SB3 model file (no policy.pth or data entry).")

            def tensors(name: str):
                try:
                    return th.load(io.BytesIO(z.read(name)), map_location="cpu",
                                   weights_only=True)
                except Exception as exc:  # torch's refusal of a pickle, or a torn entry
                    raise UserError(f"{path}: entry {name} is not plain tensors "
                                    f"({type(exc).__name__}: {str(exc)[:200]}); modbot does "
                                    "not run code from checkpoints.") from None

            params = {n[:-4]: tensors(n) for n in sorted(names)
                      if n.endswith(".pth") and n != "pytorch_variables.pth"}
            variables = tensors("pytorch_variables.pth") if "pytorch_variables.pth" in names else {}
            try:
                data = json.loads(z.read("data"))
            except (json.JSONDecodeError, UnicodeDecodeError) as exc:
                raise UserError(f"{path}: its data entry is not JSON ({exc}).") from None
    except zipfile.BadZipFile as exc:
        raise UserError(f"{path}: not a zip file ({exc}); the checkpoint is damaged.") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot be read ({exc}).") from None
    for name, value in [*params.items(), ("pytorch_variables", variables)]:
        _check_finite(value, f"{path}: entry {name}")
    plain = {k: v for k, v in data.items() if isinstance(v, (int, float, str, bool))}
    return params, variables, plain


def _check_finite(value: Any, where: str, key: str = "") -> None:
    """Every tensor in a (nested) state dict is a number tensor with finite values: a NaN or
    infinite weight would make every action NaN (and an exported ONNX policy with it)."""
    if isinstance(value, th.Tensor):
        if value.is_complex():
            raise UserError(f"{where}: {key or 'a tensor'} is not a real number tensor.")
        if value.is_floating_point() and not bool(th.isfinite(value).all()):
            raise UserError(f"{where}: {key or 'a tensor'} holds NaN or infinite values; the "
                            "checkpoint is damaged (or training diverged before it was saved).")
    elif isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, where, f"{key}.{k}" if key else str(k))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_finite(v, where, f"{key}[{i}]")


MANIFEST = "manifest.json"


def write_manifest(folder: Path) -> None:
    """Size and SHA-256 of every file of a checkpoint folder, into manifest.json (written last,
    in the not-yet-renamed folder: a checkpoint with a manifest is complete)."""
    import hashlib

    files = {}
    for path in sorted(p for p in Path(folder).iterdir() if p.is_file() and p.name != MANIFEST):
        files[path.name] = {"bytes": path.stat().st_size,
                            "sha256": hashlib.sha256(path.read_bytes()).hexdigest()}
    (Path(folder) / MANIFEST).write_text(json.dumps({"files": files}, indent=1) + "\n")


def verify_manifest(folder: Path) -> None:
    """Check a checkpoint folder against its manifest (where it has one: shipped examples and
    checkpoints of older versions have none); a missing, resized or altered file is an error
    that says which."""
    import hashlib

    path = Path(folder) / MANIFEST
    if not path.is_file():
        return
    try:
        files = json.loads(path.read_text())["files"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise UserError(f"{path}: not a checkpoint manifest ({exc}).") from None
    for name, expected in files.items():
        file = Path(folder) / name
        if not file.is_file():
            raise UserError(f"{folder}: {name} is missing (listed in {MANIFEST}); the "
                            "checkpoint is incomplete.")
        size = file.stat().st_size
        if size != expected["bytes"]:
            raise UserError(f"{file}: {size} bytes, but {expected['bytes']} when it was saved; "
                            "the checkpoint is damaged.")
        if hashlib.sha256(file.read_bytes()).hexdigest() != expected["sha256"]:
            raise UserError(f"{file}: its content changed since it was saved (SHA-256 differs "
                            f"from {MANIFEST}); the checkpoint is damaged or was edited.")


def read_arrays(path: Path, what: str) -> dict:
    """Every array of an NPZ file (a modbot SAC agent's: modbot/train/learners.py), never
    unpickling; numbers only, floats finite; a damaged or foreign file is a UserError."""
    import zipfile

    import numpy as np

    try:
        with np.load(path, allow_pickle=False) as z:
            keys = tuple(z.files)
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise UserError(f"{path}: not {what}, or damaged ({exc}).") from None
    return read_npz(path, keys, what)


def read_npz(path: Path, keys: tuple[str, ...], what: str, text: tuple[str, ...] = ()) -> dict:
    """The arrays `keys` of an NPZ file (the one reader of modbot's NPZ files: normalizers,
    replay buffers, random-number states), never unpickling; a missing, damaged or foreign file
    is a UserError that names it and says what it should have been. Every array but those in
    `text` must be numbers (bool, integer or float), floats finite."""
    import zipfile

    import numpy as np

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{path}: missing ({what} of this checkpoint).")
    try:
        with np.load(path, allow_pickle=False) as z:
            missing = [k for k in keys if k not in z.files]
            if missing:
                raise UserError(f"{path}: not {what}: no {', '.join(missing)} in it "
                                f"(it holds {', '.join(z.files) or 'nothing'}).")
            out = {k: np.array(z[k]) for k in keys}
    except (OSError, ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise UserError(f"{path}: not {what}, or damaged ({exc}).") from None
    for key, value in out.items():
        if key in text:
            continue
        if value.dtype.kind not in "biuf":
            raise UserError(f"{path}: {key} holds {value.dtype} values, not numbers; not {what}, "
                            "or damaged.")
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            raise UserError(f"{path}: {key} holds NaN or infinite values; not {what}, or damaged.")
    return out


RANDOM_STATE = "random_state.npz"


def save_random_state(path: Path, system) -> None:
    """The generators training draws from: torch's (SAC's action sampling), NumPy's global one
    (SB3's replay sampling), and each learner's own (warm-up actions), as plain arrays."""
    import numpy as np

    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    learners = {l.name: l.rng.bit_generator.state for l in system.learners if hasattr(l, "rng")}
    np.savez(path, torch=th.get_rng_state().numpy(), numpy_keys=keys,
             numpy_rest=np.array([pos, has_gauss], dtype=np.int64),
             numpy_gauss=np.array(gauss, dtype=np.float64), numpy_kind=np.array(kind),
             learners=np.array(json.dumps(learners)))


def load_random_state(path: Path, system) -> None:
    import numpy as np

    z = read_npz(path, ("torch", "numpy_rest", "numpy_kind", "numpy_keys", "numpy_gauss",
                        "learners"), "a random-number state", text=("numpy_kind", "learners"))
    try:
        th.set_rng_state(th.from_numpy(z["torch"].copy()))
        pos, has_gauss = (int(v) for v in z["numpy_rest"])
        np.random.set_state((str(z["numpy_kind"]), z["numpy_keys"], pos, has_gauss,
                             float(z["numpy_gauss"])))
        learners = json.loads(str(z["learners"]))
    except (ValueError, TypeError, RuntimeError) as exc:
        raise UserError(f"{path}: not a random-number state ({exc}).") from None
    for learner in system.learners:
        if learner.name in learners and hasattr(learner, "rng"):
            learner.rng.bit_generator.state = learners[learner.name]


def _count(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _finite(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


# state.json of a checkpoint: each field and what it must hold (None allowed where optional).
STATE_FIELDS: dict[str, tuple[Any, bool, str]] = {
    "step": (_count, False, "a step count (an integer ≥ 0)"),
    "episode": (_count, False, "an episode count (an integer ≥ 0)"),
    "first_success_step": (_count, True, "a step count or null"),
    "wall_s": (lambda v: _finite(v) and v >= 0, True, "seconds (a number ≥ 0)"),
    "stopped_early": (lambda v: isinstance(v, bool), True, "true or false"),
    "recent_train_returns": (lambda v: isinstance(v, list) and all(map(_finite, v)), True,
                             "a list of finite numbers"),
    "max_train_return": (_finite, True, "a finite number or null"),
}


def read_state(folder: Path) -> dict[str, Any]:
    """A checkpoint's state.json, every field checked (a damaged or hand-edited one is an error
    naming the file and the field, not a traceback inside a resumed training)."""
    path = Path(folder) / "state.json"
    try:
        state = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: not a checkpoint state ({exc}).") from None
    if not isinstance(state, dict):
        raise UserError(f"{path}: not a checkpoint state (a JSON object).")
    for key, (ok, optional, what) in STATE_FIELDS.items():
        if key not in state:
            if optional:
                continue
            raise UserError(f"{path}: no field '{key}' ({what}).")
        value = state[key]
        if not ((optional and value is None) or ok(value)):
            raise UserError(f"{path}: field '{key}' is {value!r}; it must be {what}.")
    return state
