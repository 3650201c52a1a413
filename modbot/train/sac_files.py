"""Training stage: a SAC agent's checkpoint files, as plain arrays (no pickle).

`<agent>.sac.npz`: its networks by SB3's parameter names (`networks/actor.latent_pi.0.weight`,
...), `log_ent_coef`, `n_updates`, the averaged actor where kept (`average/...`) and its own
update's Adam moments where it trained alone (`adam/actor|critic|alpha/steps|exp_avg|
exp_avg_sq`). `<agent>.replay.npz`: the filled part of its replay buffer. Runs of modbot 0.1
hold SB3 zips instead (`<agent>.zip`, `<agent>.actor_average.npz`), read here without unpickling
(modbot/train/checkpoint_files.py). Every reader checks what it reads: a damaged or foreign file
is a UserError naming it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch as th

from modbot.errors import UserError
from modbot.train.checkpoint_files import read_arrays, read_model_file, read_npz
from modbot.train.replay import ReplayBuffer

SAC_SUFFIX = ".sac.npz"
BUFFER_FIELDS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
OPTIMIZERS = ("actor", "critic", "alpha")
MOMENTS = ("steps", "exp_avg", "exp_avg_sq")


def model_path(folder: Path, name: str) -> Path | None:
    """Agent `name`'s model file in a checkpoint folder: modbot's SAC file, or an SB3 zip
    (PPO; SAC of modbot before its own SAC), or None."""
    for path in (folder / f"{name}{SAC_SUFFIX}", folder / f"{name}.zip"):
        if path.is_file():
            return path
    return None


@dataclass
class AgentFile:
    """What a SAC agent's checkpoint holds, checked for its form (shapes against the agent's
    networks are checked where they are loaded)."""
    networks: dict[str, th.Tensor]
    log_ent_coef: th.Tensor | None  # [1]; None: the file has none (a fixed temperature)
    n_updates: int
    average: dict[str, np.ndarray] | None  # the averaged actor's weights, where kept
    moments: dict | None  # Adam moments per optimizer (StackedSAC.load_optimizer_state's form)
    path: Path


def moment_arrays(moments: dict, prefix: str = "") -> dict[str, np.ndarray]:
    """An update's Adam moments (StackedSAC.optimizer_state) as named arrays
    `<prefix><optimizer>/<moment>`."""
    return {f"{prefix}{opt}/{k}": np.asarray(v) for opt in OPTIMIZERS
            for k, v in moments[opt].items()}


def moments_from_arrays(arrays: dict[str, np.ndarray], prefix: str, path: Path) -> dict | None:
    """`moment_arrays`' form read back (StackedSAC.load_optimizer_state's form), None where the
    file holds none; a partial set is a damaged file."""
    found = {opt: {k: th.from_numpy(arrays[f"{prefix}{opt}/{k}"]) for k in MOMENTS
                   if f"{prefix}{opt}/{k}" in arrays} for opt in OPTIMIZERS}
    if not any(found.values()):
        return None
    if any(len(part) != len(MOMENTS) for part in found.values()):
        raise UserError(f"{path}: its Adam moments are incomplete; damaged.")
    return {"format": th.tensor(2), **found}


def write_agent(path: Path, state: dict[str, np.ndarray], average: dict[str, th.Tensor] | None,
                moments: dict | None) -> None:
    arrays = dict(state)
    if average is not None:
        arrays.update({f"average/{k}": v.numpy().copy() for k, v in average.items()})
    if moments is not None:
        arrays.update(moment_arrays(moments, "adam/"))
    np.savez(path, **arrays)


def read_agent(folder: Path, name: str, average_keys: tuple[str, ...] | None) -> AgentFile:
    """Agent `name`'s file in a checkpoint folder (modbot's, or an 0.1 SB3 zip);
    `average_keys`: the averaged actor's parameter names, where the agent keeps one."""
    path = folder / f"{name}{SAC_SUFFIX}"
    if path.is_file():
        return _read_npz(path, read_arrays(path, "a modbot SAC agent"))
    if (folder / f"{name}.zip").is_file():
        return _read_sb3_zip(folder, name, average_keys)
    raise UserError(f"{folder}: no model for agent '{name}' (no {path.name}).")


def _read_npz(path: Path, arrays: dict[str, np.ndarray]) -> AgentFile:
    for key in ("log_ent_coef", "n_updates"):
        if key not in arrays:
            raise UserError(f"{path}: not a modbot SAC agent (no {key} in it).")
    if arrays["log_ent_coef"].shape != (1,) or arrays["n_updates"].shape != ():
        raise UserError(f"{path}: log_ent_coef or n_updates of the wrong shape; damaged.")
    n_updates = float(arrays["n_updates"])
    if n_updates < 0 or n_updates != int(n_updates):
        raise UserError(f"{path}: n_updates is {arrays['n_updates'].tolist()!r}, not a count of "
                        "gradient steps (a whole number ≥ 0); damaged.")
    networks = {k[len("networks/"):]: th.from_numpy(v) for k, v in arrays.items()
                if k.startswith("networks/")}
    average = {k[len("average/"):]: v for k, v in arrays.items() if k.startswith("average/")}
    return AgentFile(networks, th.from_numpy(arrays["log_ent_coef"]), int(arrays["n_updates"]),
                     average or None, moments_from_arrays(arrays, "adam/", path), path)


def _read_sb3_zip(folder: Path, name: str, average_keys: tuple[str, ...] | None) -> AgentFile:
    """An SB3 model file of modbot before its own SAC: its policy weights (the same names),
    temperature and update count; its SB3 optimizer states are not read (an old run's policy
    evaluates and adapts; its training resumes on the version that wrote it)."""
    path = folder / f"{name}.zip"
    params, variables, data = read_model_file(path)
    if "policy" not in params:
        raise UserError(f"{path}: an SB3 zip without a policy entry.")
    log_ent_coef = variables.get("log_ent_coef")
    average = None
    average_path = folder / f"{name}.actor_average.npz"
    if average_keys is not None and average_path.is_file():
        average = read_npz(average_path, average_keys, "an averaged actor")
    return AgentFile(params["policy"],
                     None if log_ent_coef is None else log_ent_coef.detach().reshape(1),
                     int(data.get("_n_updates", 0)), average, None,
                     average_path if average is not None else path)


def write_buffer(path: Path, buf: ReplayBuffer) -> None:
    """The filled part of a replay buffer (the allocated rest would be zeros on disk)."""
    n = buf.size()
    np.savez(path, pos=buf.pos, full=buf.full, **{f: getattr(buf, f)[:n] for f in BUFFER_FIELDS})


def read_buffer(path: Path, buf: ReplayBuffer, agent: str) -> None:
    """`write_buffer`'s file into `buf`, every field checked against its shapes."""
    data = read_npz(path, ("pos", "full", *BUFFER_FIELDS), "a replay buffer")
    for f in BUFFER_FIELDS:
        values, target = data[f], getattr(buf, f)
        if values.shape[1:] != target.shape[1:] or len(values) > len(target):
            raise UserError(f"{path}: {f} of shape {values.shape} does not fit agent "
                            f"'{agent}''s buffer {target.shape}; the checkpoint belongs to "
                            "another experiment or is damaged.")
        target[: len(values)] = values
    pos, stored = data["pos"], len(data["observations"])
    if pos.shape != () or not 0 <= int(pos) <= len(buf.observations) or (
            not bool(data["full"]) and int(pos) != stored):
        raise UserError(f"{path}: position {pos.tolist()!r} does not fit its {stored} stored "
                        f"transitions in agent '{agent}''s buffer of {len(buf.observations)}; "
                        "the checkpoint is damaged.")
    buf.pos, buf.full = int(pos), bool(data["full"])
