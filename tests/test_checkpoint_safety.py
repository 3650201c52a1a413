"""A run folder is data, not code: evaluating a downloaded run never executes anything from its
checkpoints (SB3 zips whose `data` entry and `.pth` entries can carry pickles), and a damaged
checkpoint is a clear error."""

from __future__ import annotations

import base64
import contextlib
import io
import json
import pickle
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import torch as th

from modbot.cli.main import main
from modbot.spec.base import PACKAGE_EXAMPLES

CLI = [sys.executable, "-m", "modbot.cli.main"]


class Payload:
    """Unpickling this runs `open(marker, "w")`: proof that code from the file ran."""

    def __init__(self, marker: Path):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _run_copy(tmp_path) -> tuple[Path, Path]:
    run = tmp_path / "run"
    shutil.copytree(PACKAGE_EXAMPLES / "grasp-two-sac", run)
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    return run, latest / "A.zip"


def _rewrite(zip_path: Path, name: str, content: bytes) -> None:
    with zipfile.ZipFile(zip_path) as z:
        entries = {n: z.read(n) for n in z.namelist()}
    entries[name] = content
    with zipfile.ZipFile(zip_path, "w") as z:
        for n, c in entries.items():
            z.writestr(n, c)


def _evaluate(run: Path) -> subprocess.CompletedProcess:
    """`modbot evaluate RUN` in this process (the CLI's own main: its exit code and output; an
    exception other than a user error would fail the test as a traceback would). A process per
    call cost a torch import each."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["evaluate", str(run), "--episodes", "1", "--json"])
    return subprocess.CompletedProcess([], code, out.getvalue(), err.getvalue())


def test_a_pickle_in_the_data_entry_is_never_decoded(tmp_path):
    run, model = _run_copy(tmp_path)
    marker = tmp_path / "pwned"
    with zipfile.ZipFile(model) as z:
        data = json.loads(z.read("data"))
    evil = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    data["observation_space"] = {":type:": "<class 'object'>", ":serialized:": evil}
    _rewrite(model, "data", json.dumps(data).encode())
    # the payload works where a file is unpickled (what SB3's own load would do) ...
    pickle.loads(base64.b64decode(evil))
    assert marker.exists()
    marker.unlink()
    # ... and modbot evaluates the run without decoding it
    result = _evaluate(run)
    assert result.returncode == 0, result.stderr
    assert not marker.exists()


def test_a_pickle_in_the_weights_is_refused_without_running(tmp_path):
    run, model = _run_copy(tmp_path)
    marker = tmp_path / "pwned"
    buffer = io.BytesIO()
    th.save({"payload": Payload(marker)}, buffer)
    _rewrite(model, "policy.pth", buffer.getvalue())
    result = _evaluate(run)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "not plain tensors" in result.stderr and "A.zip" in result.stderr
    assert not marker.exists()


@pytest.mark.parametrize("damage", ["truncated", "empty", "not a zip"])
def test_a_damaged_checkpoint_is_a_clear_error(tmp_path, damage):
    run, model = _run_copy(tmp_path)
    content = model.read_bytes()
    model.write_bytes({"truncated": content[: len(content) // 3], "empty": b"",
                       "not a zip": b"hello"}[damage])
    result = _evaluate(run)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert "A.zip" in result.stderr and "damaged" in result.stderr


@pytest.fixture(scope="module")
def tiny_run(reach_run_200_steps):
    return reach_run_200_steps  # conftest.py: two SAC agents, 200 steps, one checkpoint


@pytest.mark.parametrize("damage, fragment", [
    ("flip a byte", "content changed since it was saved"),
    ("truncate", "bytes, but"),
    ("delete", "is missing"),
])
def test_checkpoints_check_themselves_against_their_manifest(tiny_run, tmp_path, damage,
                                                             fragment):
    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    manifest = json.loads((latest / "manifest.json").read_text())["files"]
    assert {"A.sac.npz", "B.sac.npz", "normalizer.npz", "state.json"} <= set(manifest)
    assert _evaluate(run).returncode == 0  # intact: loads
    target = latest / "normalizer.npz"
    content = bytearray(target.read_bytes())
    if damage == "flip a byte":
        content[len(content) // 2] ^= 0xFF
        target.write_bytes(bytes(content))
    elif damage == "truncate":
        target.write_bytes(bytes(content[:-10]))
    else:
        target.unlink()
    result = _evaluate(run)
    assert result.returncode != 0 and "Traceback" not in result.stderr
    assert fragment in result.stderr and "normalizer.npz" in result.stderr


@pytest.mark.parametrize("damage, fragment", [
    ("junk", "not an observation normalizer, or damaged"),
    ("other arrays", "no count, mean, m2"),
    ("other size", "this run's observation has 46 entries"),
])
def test_a_damaged_normalizer_is_a_clear_error(tmp_path, damage, fragment):
    import numpy as np

    run, model = _run_copy(tmp_path)  # the shipped example: no manifest, so the reader decides
    path = model.parent / "normalizer.npz"
    if damage == "junk":
        path.write_bytes(b"PK\x03\x04 not really a zip")
    elif damage == "other arrays":
        np.savez(path, weights=np.zeros(3))
    else:
        with np.load(path) as z:
            arrays = {k: z[k] for k in z.files}
        arrays["mean"], arrays["m2"] = arrays["mean"][:10], arrays["m2"][:10]
        np.savez(path, **arrays)
    result = _evaluate(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "normalizer.npz" in result.stderr and fragment in result.stderr


def _replay_of_a_copy(tiny_run, tmp_path):
    """A copy of the run without its manifest (so the reader itself must refuse), the path of
    agent A's replay buffer in its latest checkpoint, and its arrays."""
    import numpy as np

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    latest = run / "checkpoints" / (run / "checkpoints" / "latest").read_text().strip()
    (latest / "manifest.json").unlink()
    path = latest / "A.replay.npz"
    with np.load(path) as z:
        return run, path, {k: z[k] for k in z.files}


def _resume(run) -> subprocess.CompletedProcess:
    """`modbot train reach-two-sac --resume` of the damaged copy, in a process of its own."""
    return subprocess.run(CLI + ["train", "reach-two-sac", "--steps", "400", "--out", str(run),
                                 "--resume", "--json"], capture_output=True, text=True,
                          timeout=300)


def test_a_replay_buffer_of_another_shape_is_refused_on_resume(tiny_run, tmp_path):
    import numpy as np

    run, path, arrays = _replay_of_a_copy(tiny_run, tmp_path)
    arrays["observations"] = arrays["observations"][..., :5]
    np.savez(path, **arrays)
    result = _resume(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "A.replay.npz" in result.stderr and "does not fit agent 'A'" in result.stderr


@pytest.mark.parametrize("value", [float("nan"), float("inf")])
def test_non_finite_weights_are_refused_not_evaluated(tmp_path, value):
    """Issue 27, class 3: a checkpoint with a NaN or infinite weight crashed `evaluate` (and
    exported to ONNX silently, a policy of NaN actions). Refused where the file is read."""
    run, model = _run_copy(tmp_path)
    with zipfile.ZipFile(model) as z:
        policy = th.load(io.BytesIO(z.read("policy.pth")), weights_only=True)
    key = next(k for k in policy if k.startswith("actor.") and k.endswith("weight"))
    policy[key].view(-1)[3] = value
    buffer = io.BytesIO()
    th.save(policy, buffer)
    _rewrite(model, "policy.pth", buffer.getvalue())
    result = _evaluate(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "A.zip" in result.stderr and f"policy: {key} holds NaN or infinite" in result.stderr
    exported = subprocess.run(CLI + ["export", str(run), "--out", str(tmp_path / "onnx")],
                              capture_output=True, text=True, timeout=300)
    assert exported.returncode == 2 and "NaN or infinite" in exported.stderr
    assert not (tmp_path / "onnx").exists() or not list((tmp_path / "onnx").glob("*.onnx"))
    as_sb3 = subprocess.run(CLI + ["export", str(run), "--format", "sb3", "--out",
                                   str(tmp_path / "sb3")], capture_output=True, text=True,
                            timeout=300)
    assert as_sb3.returncode == 2 and "NaN or infinite" in as_sb3.stderr
    assert not (tmp_path / "sb3").exists()


@pytest.mark.parametrize("damage", ["text weights", "position far out"])
def test_text_values_and_a_far_out_position_in_a_replay_buffer_are_clear_errors(tiny_run, tmp_path, damage):
    import numpy as np

    run, path, arrays = _replay_of_a_copy(tiny_run, tmp_path)
    if damage == "text weights":
        arrays["rewards"] = np.array(["x"] * len(arrays["rewards"]))
        fragment = "rewards holds <U1 values, not numbers"
    else:
        arrays["pos"] = np.array(10**9)
        fragment = "position 1000000000 does not fit"
    np.savez(path, **arrays)
    result = _resume(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "A.replay.npz" in result.stderr and fragment in result.stderr


@pytest.mark.parametrize("edit, expected", [
    (lambda c: c["experiment"]["all_agents"]["hyperparameters"].update({"net_arch": [32, 32]}),
     "do not fit agent 'A'"),
    (lambda c: c["experiment"].update({"partition": "three-sac"}),
     "key 'experiment.partition' is 'three-sac', but the partition recorded beside it"),
    (lambda c: c["env"]["robot"].update({"arm_joints": [f"panda_joint{i}" for i in range(1, 7)]}),
     "q0 has 7 values, the arm has 6 joints"),
    # The run's all_agents preset ('learn') is no PPO preset: named as what it is merged from.
    (lambda c: c["partition"]["agents"]["A"].update({"algorithm": "ppo"}),
     "key 'all_agents' (agent A): unknown ppo preset 'learn'"),
])
def test_a_config_yaml_edited_after_the_run_is_named_in_the_error(tmp_path, edit, expected):
    """Issue 27, class 7: a run's config.yaml that no longer matches its checkpoints (other
    network sizes, another partition name, another robot) is an error naming config.yaml,
    not a traceback and never an evaluation of something else."""
    import yaml

    run, _ = _run_copy(tmp_path)
    config = yaml.safe_load((run / "config.yaml").read_text())
    edit(config)
    (run / "config.yaml").write_text(yaml.safe_dump(config, sort_keys=False))
    result = _evaluate(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert expected in result.stderr and f"{run / 'config.yaml'}" in result.stderr
    assert result.stderr.count(f"{run / 'config.yaml'}") == 1  # named once, not twice


def _sac_file_of_a_copy(tiny_run, tmp_path):
    """A copy of a run of this modbot (its agents as `<agent>.sac.npz`) without its manifest,
    so that the reader itself must refuse; agent A's file and its arrays."""
    import numpy as np

    run, path, _ = _replay_of_a_copy(tiny_run, tmp_path)
    path = path.parent / "A.sac.npz"
    with np.load(path) as z:
        return run, path, {k: z[k] for k in z.files}


def test_a_sac_agent_file_is_plain_arrays_and_a_pickle_in_it_never_runs(tiny_run, tmp_path):
    import numpy as np

    run, path, arrays = _sac_file_of_a_copy(tiny_run, tmp_path)
    assert all(v.dtype.kind in "biuf" for v in arrays.values())  # no object arrays
    assert any(k.startswith("networks/actor.") for k in arrays) and "log_ent_coef" in arrays
    marker = tmp_path / "pwned"
    arrays["networks/actor.mu.bias"] = np.array([Payload(marker)], dtype=object)
    np.savez(path, **arrays)  # allow_pickle: the object array is pickled into the file
    result = _evaluate(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "A.sac.npz" in result.stderr and not marker.exists()


@pytest.mark.parametrize("damage, fragment", [
    ("nan", "holds NaN or infinite values"),
    ("other shape", "has shape"),
    ("missing weight", "do not fit agent 'A'"),
    ("not npz", "damaged"),
    ("negative update count", "not a count of gradient steps"),
    ("fractional update count", "not a count of gradient steps"),
])
def test_a_damaged_sac_agent_file_is_a_clear_error(tiny_run, tmp_path, damage, fragment):
    import numpy as np

    run, path, arrays = _sac_file_of_a_copy(tiny_run, tmp_path)
    key = "networks/actor.latent_pi.0.weight"
    if damage == "nan":
        arrays[key].reshape(-1)[3] = np.nan
    elif damage == "other shape":
        arrays[key] = arrays[key][:, :5]
    elif damage == "missing weight":
        del arrays[key]
    elif damage == "negative update count":
        arrays["n_updates"] = np.array(-5)
    elif damage == "fractional update count":
        arrays["n_updates"] = np.array(2.5)
    if damage == "not npz":
        path.write_bytes(b"hello")
    else:
        np.savez(path, **arrays)
    result = _evaluate(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "A.sac.npz" in result.stderr and fragment in result.stderr


@pytest.mark.parametrize("damage, fragment", [
    ("negative second moment", "exp_avg_sq holds negative values"),
    ("negative step count", "not a count of Adam steps"),
])
def test_damaged_adam_moments_are_refused_on_resume(tiny_run, tmp_path, damage, fragment):
    """A negative second moment would make every later Adam step NaN (its square root), and a
    negative step count a wrong bias correction: both refused, naming the file."""
    import numpy as np

    run, replay, _ = _replay_of_a_copy(tiny_run, tmp_path)
    path = replay.parent / "stacked_sac_optimizers.npz"
    with np.load(path) as z:
        arrays = {k: z[k] for k in z.files}
    if damage == "negative second moment":
        arrays["critic/exp_avg_sq"].reshape(-1)[7] = -1.0
    else:
        arrays["actor/steps"] = np.array(-3)
    np.savez(path, **arrays)
    result = _resume(run)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "stacked_sac_optimizers.npz" in result.stderr and fragment in result.stderr
