"""Studies: where tasks run. Both backends take a task (plain data) and hand back, one at a
time, `(task id, ok, journal row or error text)`.

* `LocalBackend`: N worker processes on this machine (spawned: fresh interpreters, as Ray's
  workers are). Each asks the kernel to send it SIGTERM when the driver dies (Linux), so a
  killed driver leaves no orphan training: SIGTERM makes a training task save a checkpoint
  at the next step and stop (modbot.train.trainer).
* `RayBackend`: each task a Ray remote function with one CPU, on a local Ray instance bound to
  127.0.0.1 without a dashboard, or on the cluster at `address`.
"""

from __future__ import annotations

import os
import queue
import signal
import sys
import traceback
from typing import Any

from modbot.errors import UserError


def _run(task: dict[str, Any]) -> tuple[str, bool, Any]:
    from modbot.study.tasks import execute
    from modbot.train.trainer import TrainingInterrupted

    try:
        return task["id"], True, execute(task)
    except TrainingInterrupted as exc:
        return task["id"], False, f"interrupted: {exc}"
    except UserError as exc:
        return task["id"], False, str(exc)
    except KeyboardInterrupt:  # in this process (InProcessBackend): stop, as the pools do
        raise
    except BaseException:  # reported by the driver with the worker's traceback
        return task["id"], False, traceback.format_exc()


def _run_shipped(task: dict[str, Any], *policy_files: bytes) -> tuple[str, bool, Any]:
    """`_run` on a Ray worker; the shipped policy folders arrive as top-level arguments (so
    that Ray hands over the object-store copies instead of one copy per task), in the order of
    the task's `policy_keys` (the driver's folders they stand for)."""
    if not policy_files:
        return _run(task)
    return _run({**task, "policy_files": dict(zip(task["policy_keys"], policy_files))})


# ----------------------------------------------------------------------------- local
class InProcessBackend:
    """Tasks one at a time in this process (a fault sweep with one worker): the scheduling,
    journal and failure handling of the pools, without starting a process."""

    name = "local"
    slots = 1

    def __init__(self):
        self.procs: list = []
        self.queue: list[dict[str, Any]] = []

    def submit(self, task: dict[str, Any]) -> None:
        self.queue.append(task)

    def next_result(self, timeout: float = 1.0) -> tuple[str, bool, Any] | None:
        return _run(self.queue.pop(0)) if self.queue else None

    def close(self, interrupted: bool = False) -> None:
        self.queue.clear()


def _die_with_parent(parent: int) -> None:
    if sys.platform.startswith("linux"):
        import ctypes

        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != parent:  # the driver died before the request took effect
        os._exit(1)


def _worker(tasks, results, parent: int) -> None:
    _die_with_parent(parent)
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    # Ctrl-C reaches the whole process group: an idle worker ignores it (the driver stops the
    # pool); a training task installs its own handler (save a checkpoint, stop).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    while True:
        task = tasks.get()
        if task is None:
            return
        results.put(("start", task["id"], os.getpid()))
        results.put(("done", *_run(task)))
        if os.getppid() != parent:  # the driver died during the task (its SIGTERM stopped it)
            os._exit(1)  # nobody reads the queue; its feeder thread must not hold us


class LocalBackend:
    name = "local"

    def __init__(self, workers: int):
        import multiprocessing as mp

        ctx = mp.get_context("spawn")
        self.tasks, self.results = ctx.Queue(), ctx.Queue()
        self.procs = [ctx.Process(target=_worker, args=(self.tasks, self.results, os.getpid()),
                                  daemon=True, name=f"modbot-study-{i}") for i in range(workers)]
        for p in self.procs:
            p.start()
        self.running: dict[int, str] = {}  # worker pid → task id
        self.slots = workers  # tasks the driver hands out at once

    def submit(self, task: dict[str, Any]) -> None:
        self.tasks.put(task)

    def next_result(self, timeout: float = 1.0) -> tuple[str, bool, Any] | None:
        try:
            message = self.results.get(timeout=timeout)
        except queue.Empty:
            for p in self.procs:  # a worker killed under a task (e.g. out of memory)
                if not p.is_alive() and p.pid in self.running:
                    task_id = self.running.pop(p.pid)
                    return task_id, False, f"its worker process died (exit code {p.exitcode})"
            if not any(p.is_alive() for p in self.procs):
                raise UserError("every study worker process has died; see the messages above.")
            return None
        if message[0] == "start":
            self.running[message[2]] = message[1]
            return None
        _, task_id, ok, payload = message
        self.running = {pid: t for pid, t in self.running.items() if t != task_id}
        return task_id, ok, payload

    def close(self, interrupted: bool = False) -> None:
        if interrupted:  # stop now: a training task saves its checkpoint on SIGTERM
            for p in self.procs:
                if p.is_alive():
                    p.terminate()
        # A worker whose task caught the SIGTERM (a training saves and returns) goes on to the
        # queue: the sentinel ends it there, instead of the kill below after the timeout.
        for _ in self.procs:
            self.tasks.put(None)
        for p in self.procs:
            p.join(timeout=120)
            if p.is_alive():
                p.kill()


# ----------------------------------------------------------------------------- Ray
def ray_available() -> str | None:
    """None where Ray is installed, else why not (without importing it: see `_import_ray`)."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        return ("Ray is not installed; install it with `pip install 'modbot[ray]'` (or "
                "`pip install ray`).")
    return None


def _import_ray(private: bool):
    """Ray, set up for a private instance on this machine where `private`: Ray's switch for
    single-machine use (meant for macOS and Windows) makes every Ray server listen on
    127.0.0.1 instead of all interfaces. Read when Ray is imported (and by the processes it
    starts, which inherit the environment)."""
    if private:
        os.environ["RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER"] = "0"
    import ray

    if private:  # imported earlier in this process: the constant is read at call time
        from ray._private import ray_constants

        ray_constants.ENABLE_RAY_CLUSTER = False
    return ray


def check_address(address: str) -> None:
    """A Ray address modbot can use: 'auto', HOST:PORT or ray://HOST:PORT, a port in 1-65535;
    anything else is refused before the study writes anything (Ray would retry for minutes)."""
    if address == "auto":
        return
    host, _, port = address.removeprefix("ray://").rpartition(":")
    if not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise UserError(f"--address {address!r}: valid forms: auto, HOST:PORT, ray://HOST:PORT "
                        "(a port in 1-65535, e.g. ray://head-node:10001).")


def _probe(address: str, timeout_s: float = 5.0) -> None:
    """A clear error within seconds where HOST:PORT (or ray://HOST:PORT) does not answer; Ray
    itself retries for minutes. `auto` (the cluster this machine belongs to) is Ray's to find."""
    import socket

    target = address.removeprefix("ray://")
    host, _, port = target.rpartition(":")
    if address == "auto" or not host or not port.isdigit():
        return
    try:
        socket.create_connection((host, int(port)), timeout=timeout_s).close()
    except OSError as exc:
        raise UserError(f"--address {address}: nothing answers there ({exc}); start the cluster "
                        "(`ray start --head` on its head node) or check the address.") from None


class RayBackend:
    name = "ray"

    def __init__(self, workers: int | None, address: str | None = None, ship: bool = False):
        why = ray_available()
        if why:
            raise UserError(f"--backend ray: {why}")
        ray = _import_ray(private=address is None)
        self.ray, self.ship = ray, ship
        options: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False,
                                   "configure_logging": False}
        if address is not None:
            _probe(address)
        if address is None:  # a private instance on this machine, reachable from it only
            options.update(num_cpus=workers or os.cpu_count(), _node_ip_address="127.0.0.1")
        else:
            options["address"] = address
        try:
            ray.init(**options)
        except (ConnectionError, ValueError, RuntimeError) as exc:
            raise UserError(f"--backend ray: could not start or reach Ray"
                            f"{f' at {address}' if address else ''}: {exc}") from None
        self.remote = ray.remote(num_cpus=1, max_retries=0)(_run_shipped)
        # Tasks handed out at once: one per CPU of the cluster (a little more would only queue
        # inside Ray, behind the training runs, the evaluations the driver would rather run next).
        self.slots = max(1, int(ray.cluster_resources().get("CPU", 1)))
        self.pending: dict[Any, str] = {}
        self._files: dict[str, Any] = {}  # policy folder → its bytes, put in the object store once

    def put_policy(self, key: str, data: bytes) -> None:
        self._files[key] = self.ray.put(data)

    def has_policy(self, key: str) -> bool:
        return key in self._files

    def submit(self, task: dict[str, Any]) -> None:
        files = [self._files[key] for key in task.get("policy_keys", ())]
        ref = self.remote.options(name=task["id"][:200]).remote(task, *files)
        self.pending[ref] = task["id"]

    def next_result(self, timeout: float = 1.0) -> tuple[str, bool, Any] | None:
        if not self.pending:
            return None
        done, _ = self.ray.wait(list(self.pending), num_returns=1, timeout=timeout)
        if not done:
            return None
        task_id = self.pending.pop(done[0])
        try:
            return self.ray.get(done[0])
        except Exception as exc:  # the worker died, or Ray could not run the task
            return task_id, False, f"Ray: {exc}"

    def close(self, interrupted: bool = False) -> None:
        if interrupted:  # a cancelled training task saves its checkpoint: wait for that
            refs = list(self.pending)
            for ref in refs:
                self.ray.cancel(ref)
            if refs:
                self.ray.wait(refs, num_returns=len(refs), timeout=120)
        self.ray.shutdown()
