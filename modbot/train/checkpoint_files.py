"""Training stage: read an SB3 model file (.zip) without running any code from it.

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
    plain = {k: v for k, v in data.items() if isinstance(v, (int, float, str, bool))}
    return params, variables, plain
