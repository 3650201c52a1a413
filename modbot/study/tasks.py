"""Studies: what one task does, wherever it runs (a local worker process or a Ray worker).
`execute(task)` takes and returns plain data, so either backend can ship it.

A training task trains (or resumes) its run folder, then writes a small copy of the run (config,
metrics, latest checkpoint without replay buffers) for the tasks that use its policy. Where the
workers do not share the driver's filesystem (Ray `--storage ship`), the run folder lives in the
worker's scratch folder and the copy travels back as bytes."""

from __future__ import annotations

import io
import json
import os
import socket
import tarfile
import tempfile
import time
from pathlib import Path
from typing import Any

from modbot.errors import UserError
from modbot.files import write_atomic
from modbot.study.tables import CURVE_KEYS  # the columns of curves.csv a run gives

MARKER = "study_task.json"  # in a run folder: the fingerprint of the task that trains it


def execute(task: dict[str, Any]) -> dict[str, Any]:
    """Run one task; the journal row (without the driver's fields)."""
    import torch as th

    th.set_num_threads(1)  # one torch thread per worker: one core each
    started = time.monotonic()
    kind = task["kind"]
    result = {"train": _train, "evaluate": _evaluate, "sweep": _sweep_cell,
              "diagnose": _diagnose, "adapt": _adapt, "respond": _respond}[kind](task)
    return {"id": task["id"], "kind": kind, "fingerprint": task["fingerprint"],
            "result": result, "wall_s": time.monotonic() - started,
            "host": socket.gethostname(), "pid": os.getpid()}


# ----------------------------------------------------------------------------- training
def _scratch(task: dict[str, Any], key: str) -> Path:
    """A worker-local folder for `key` of a shipped task, under the task's fingerprint and
    modbot's version: a rerun of the same task on this worker resumes its folder, while another
    study of the same name (other settings, another output folder) or another modbot (other
    checkpoint files, other numbers) gets folders of its own."""
    from modbot.train.run_folder import versions

    return (Path(tempfile.gettempdir()) / "modbot-study" / f"{task['study']}-{versions()['modbot']}"
            / task["fingerprint"][:16] / key)


def _train(task: dict[str, Any]) -> dict[str, Any]:
    from modbot.spec.experiment import load_experiment_spec
    from modbot.faults.randomized import train_run_with_faults as train_run
    from modbot.train.runs import run_finished

    p = task["payload"]
    spec, _ = load_experiment_spec(p["experiment_path"], p["overrides"])
    where = Path(p["run_dir"]).relative_to(Path(p["run_dir"]).parents[1])  # <experiment>/seed<S>
    run_dir = _scratch(task, f"work/{where}") if task.get("ship") else Path(p["run_dir"])
    adopted = _adopted(p, spec)
    if adopted is not None and not (run_dir / "config.yaml").is_file():
        return _train_result(task, adopted)
    marker = run_dir / MARKER
    if marker.is_file():
        theirs = json.loads(marker.read_text()).get("fingerprint")
        if theirs != task["fingerprint"]:
            raise UserError(f"{run_dir} holds a run started by this study with other settings "
                            f"(the experiment, its env or partition, or the steps changed); "
                            "remove that folder to retrain it, or restore the settings.")
    elif (run_dir / "config.yaml").is_file():  # a folder this study did not start: adopt it
        from modbot.train.runs import read_run_config  # only if it is this very experiment

        recorded = read_run_config(run_dir).get("experiment")
        if not same_settings(recorded, spec.model_dump(mode="json")):
            raise UserError(f"{run_dir} holds a run of other settings than the study's "
                            f"'{spec.name}' seed {spec.seed}; move it away, or use another --work.")
    resume = (run_dir / "checkpoints" / "latest").is_file()
    if marker.is_file() and not resume:  # ours, stopped before its first checkpoint: nothing
        import shutil  # to resume, so it starts again

        shutil.rmtree(run_dir)
    if not run_finished(run_dir, spec.train.steps):
        run_dir.mkdir(parents=True, exist_ok=True)
        write_atomic(marker, json.dumps({"task": task["id"], "fingerprint": task["fingerprint"]})
                     + "\n")
        train_run(spec, run_dir, resume=resume, progress=False)
    return _train_result(task, run_dir)


def _adopted(p: dict[str, Any], spec) -> Path | None:
    """`--adopt`: the finished run of this very experiment and seed there, or None where it has
    none; a run there of other settings, or unfinished, is an error (never trained into)."""
    from modbot.train.runs import read_run_config, run_finished

    folder = Path(p["adopt_dir"]) if p.get("adopt_dir") else None
    if folder is None or not (folder / "config.yaml").is_file():
        return None
    if not same_settings(read_run_config(folder).get("experiment"), spec.model_dump(mode="json")):
        raise UserError(f"--adopt: {folder} holds a run of other settings than the study's "
                        f"'{spec.name}' seed {spec.seed}; adopt another folder, or none.")
    if not run_finished(folder, spec.train.steps):
        raise UserError(f"--adopt: {folder} holds an unfinished run (its last evaluation is "
                        f"before {spec.train.steps:,} steps, and it did not stop early); "
                        "--adopt only reads finished runs.")
    return folder


def _train_result(task: dict[str, Any], run_dir: Path) -> dict[str, Any]:
    """The journal result of a finished training run, and its policy copy."""
    from modbot.train.runs import copy_policy, run_figures

    p = task["payload"]
    where = Path(p["run_dir"]).relative_to(Path(p["run_dir"]).parents[1])
    figures = run_figures(run_dir)
    wall = {k: figures.pop(k) for k in ("wall_s", "wall_s_to_80")}
    figures.pop("run")
    out: dict[str, Any] = {"figures": figures, "curve": _curve(run_dir), "training_wall_s": wall}
    if task.get("ship"):
        copy = copy_policy(run_dir, _scratch(task, f"policies/{where}"))
        out["policy_files"] = pack(copy)
    else:
        copy_policy(run_dir, Path(p["policy_dir"]))
    return out


def same_settings(recorded: Any, now: Any) -> bool:
    """A recorded experiment equals today's, where a setting the record lacks (added to modbot
    after the run) is off now (None): a run trained before fault-expecting training existed
    is the same run as one with `train.faults: null`."""
    if isinstance(recorded, dict) and isinstance(now, dict):
        return (all(k in now and same_settings(v, now[k]) for k, v in recorded.items())
                and all(now[k] is None for k in now.keys() - recorded.keys()))
    return recorded == now


# ----------------------------------------------------------------------------- policies
def pack(folder: Path) -> bytes:
    """A folder as an uncompressed tar archive (checkpoints are zips already)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        tar.add(folder, arcname=".")
    return buffer.getvalue()


def unpack(data: bytes, dest: Path) -> Path:
    """`pack`'s archive into `dest` (whole or absent: unpacked beside it, then renamed)."""
    import shutil

    tmp = dest.with_name(dest.name + f".tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
        tar.extractall(tmp, filter="data")  # no links out, no absolute paths
    if dest.exists():
        shutil.rmtree(tmp)
    else:
        os.replace(tmp, dest)
    return dest


def _policy_dir(task: dict[str, Any], path: str) -> Path:
    """Where this worker finds the policy folder `path` names: the driver's copy, or its shipped
    bytes unpacked (`policy_files`: the driver's folder → its archive)."""
    shipped = task.get("policy_files")
    if shipped is None:
        return Path(path)
    import hashlib

    files = shipped[path]
    return unpack(files, _scratch(task, f"shipped/{hashlib.sha256(files).hexdigest()[:16]}"))


# ----------------------------------------------------------------------------- evaluation
def _evaluate(task: dict[str, Any]) -> dict[str, Any]:
    from modbot.eval.rollout import run_episodes
    from modbot.faults.evaluate import fault_summary
    from modbot.train.policy import policy_from_run

    p = task["payload"]
    policy = policy_from_run(str(_policy_dir(task, p["policy_dir"])))
    episodes = run_episodes(policy.env, policy, p["episodes"], p["seed"])
    return {**fault_summary(episodes), "episodes": p["episodes"],
            "episode_success": [bool(e["success"]) for e in episodes]}


def _sweep_cell(task: dict[str, Any]) -> dict[str, Any]:
    from modbot.faults.sweep import forget_policies, run_cell

    job = dict(task["payload"]["job"])
    job["policy"] = str(_policy_dir(task, job["policy"]))
    row = run_cell(job)
    forget_policies(keep=4)  # a long-lived worker sees many runs' policies
    row.pop("policy_path")
    return row


# ----------------------------------------------------------------------------- diagnosis
def _diagnose(task: dict[str, Any]) -> dict[str, Any]:
    """Calibrate the diagnosis on the run's own nominal episodes, then run the bench: the
    figures of `modbot diagnose bench --json`, per-episode records left out."""
    from modbot.faults.diagnosis_bench import bench, calibrate, default_cells
    from modbot.faults.scenario import load_scenario
    from modbot.train.policy import policy_from_run

    p = task["payload"]
    policy = policy_from_run(str(_policy_dir(task, p["policy_dir"])))
    env = policy.env.unwrapped
    calibration = calibrate(policy, p["calibration_episodes"], p["calibration_seed"],
                            progress=False, contact=p.get("contact", "vertical"),
                            lifted=p.get("lifted", "force"))
    if p["faults"] is not None:
        scenario = load_scenario(p["faults"], env)
        cells = [{"name": "nominal", "faults": []},
                 {"name": scenario.name, "faults": [f.model_dump() for f in scenario.faults]}]
    else:
        cells = default_cells(env)
    result = bench(policy, calibration, cells, p["episodes"], p["seed"], progress=False)
    for cell in result["cells"]:
        cell.pop("episodes", None)
    return {**result, "episodes": p["episodes"]}


# ----------------------------------------------------------------------------- adaptation
def _curve(run_dir: Path) -> list[dict[str, Any]]:
    from modbot.train.runs import read_metrics

    return [{k: ((int if k == "step" else float)(r[k]) if r.get(k) not in (None, "") else None)
             for k in CURVE_KEYS} for r in read_metrics(run_dir)]


def _adapt(task: dict[str, Any]) -> dict[str, Any]:
    """`modbot adapt` of the run under one fault scenario, then a policy copy for the closed
    loop. An adaptation has no resume: an interrupted one starts again from its parent."""
    import shutil

    from modbot.faults.adapt import adapt
    from modbot.train.runs import copy_policy, read_run_config, run_figures, run_finished

    p = task["payload"]
    shipped = task.get("policy_files") is not None
    # Shipped: the parent arrives as bytes, the adaptation runs in this worker's scratch folder
    # and its policy copy goes back as bytes (as a training's does).
    run_dir = _scratch(task, f"adapt/{Path(p['run_dir']).name}") if shipped else Path(p["run_dir"])
    marker = run_dir / MARKER
    ours = marker.is_file() and json.loads(marker.read_text()).get("fingerprint") == task["fingerprint"]
    if not (ours and run_finished(run_dir, p["steps"])):
        if run_dir.exists():
            if not marker.is_file():
                raise UserError(f"{run_dir} holds a folder this study did not write; move it "
                                "away, or use another --work.")
            shutil.rmtree(run_dir)
        run_dir.parent.mkdir(parents=True, exist_ok=True)
        # The marker first: a folder left by an interrupted adaptation is known to be ours.
        run_dir.mkdir()
        write_atomic(marker, json.dumps({"task": task["id"], "fingerprint": task["fingerprint"]})
                     + "\n")
        parent = _policy_dir(task, p["parent"]) if shipped else Path(p["parent"])
        if not parent.is_dir() and p.get("adopted_parent"):  # its run was adopted (--adopt)
            parent = Path(p["adopted_parent"])
        adapt(parent, p["faults"], p["steps"], p["agents"], out=run_dir,
              progress=False, evaluate_every=p["evaluate_every"],
              eval_episodes=p["eval_episodes"], replay=p["replay"],
              demonstrations=p["demonstrations"])
    figures = run_figures(run_dir)
    for key in ("run", "wall_s", "wall_s_to_80"):
        figures.pop(key)
    curve = _curve(run_dir)
    adaptation = read_run_config(run_dir)["adaptation"]
    out = {"figures": figures, "curve": curve, "trained": adaptation["trained"],
           "frozen": adaptation["frozen"], "unadapted_success": curve[0]["success_rate"]}
    if shipped:
        copy = copy_policy(run_dir, _scratch(task, f"policies/adapt/{Path(p['policy_dir']).name}"))
        import yaml

        # The parent as the driver will find it beside the copy, not this worker's scratch.
        config = read_run_config(copy)
        config["adaptation"]["parent_run"] = os.path.relpath(p["parent"], p["policy_dir"])
        write_atomic(copy / "config.yaml", yaml.safe_dump(config, sort_keys=False))
        out["policy_files"] = pack(copy)
    else:
        copy_policy(run_dir, Path(p["policy_dir"]))
    return out


def _respond(task: dict[str, Any]) -> dict[str, Any]:
    """The run under one fault scenario with one response; the library is the run's own
    adaptations, the calibration made here on the run's own nominal episodes (seeded: every
    diagnosed task of a run gets the same thresholds)."""
    from modbot.faults.diagnosis_bench import calibrate
    from modbot.faults.respond import build_library, evaluate_response
    from modbot.train.policy import policy_from_run

    p = task["payload"]
    parent = _policy_dir(task, p["policy_dir"])
    calibration = None
    if p["respond"] == "diagnosed":
        calibration = calibrate(policy_from_run(str(parent)), p["calibration_episodes"],
                                p["calibration_seed"], progress=False,
                                contact=p.get("contact", "vertical"),
                                lifted=p.get("lifted", "force"))
    with tempfile.TemporaryDirectory(prefix="modbot-library-") as folder:
        library = None
        if p["respond"] != "none":
            library = Path(folder) / "library.json"
            build_library([_policy_dir(task, d) for d in p["library"]], library, parent=parent)
        r = evaluate_response(parent, p["faults"], p["respond"], p["episodes"], p["seed"],
                              library=library, calibration=calibration, progress=False)
    switches = [e["response"] for e in r["episodes"]]
    return {**{k: r[k] for k in ("success_rate", "success_ci95", "mean_return", "lift_height",
                                 "grasp_rate", "switched_episodes", "warnings")},
            "episodes": p["episodes"],
            "episode_success": [bool(e["success"]) for e in r["episodes"]],
            "switch_steps": [None if s is None else s["step"] for s in switches],
            "switched_to": [None if s is None or s["entry"] is None else
                            f"{s['fault_class']}@{s['joint']}" for s in switches]}
