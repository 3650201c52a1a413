"""Compiled speed-ups: built once per installation with the system compiler, cached, optional.

modbot has four, each with a pure-Python twin that gives the same results (tests compare them):

* the controller's torque law and substep loop (modbot/control/native/torque_law.cpp, C++ against
  Pinocchio's headers, loaded with ctypes);
* the PettingZoo view's step (modbot/agents/parallel_step.c, a CPython extension: the per-agent
  dicts and views are what its Python twin spends its time on);
* the agents' deterministic actions (modbot/train/compiled_actors.c, a CPython extension: the
  normalizer, every agent's MLP and the joint action in one call, for evaluation and sweeps);
* the critics' LayerNorm → affine → ReLU layers of the SAC update, forward and backward
  (modbot/train/fused_layers.c, a CPython extension: one pass over memory per row where torch
  makes a dozen passes over the whole batch).

Each library is cached under `<sys.prefix>/share/modbot/native/` (or `$MODBOT_NATIVE_CACHE`) with
a hash of its source, compiler and build command in its name, written to a temporary file and
renamed. `tools/venv.sh` builds them when it installs (`python -m modbot.build`); otherwise the
first use does. `MODBOT_NATIVE=0` turns them all off, `MODBOT_NATIVE=1` makes a failed
build an error.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
from functools import lru_cache
from pathlib import Path
from types import ModuleType

PACKAGE = Path(__file__).parent
# The one table of modbot's compiled parts: name → (source, what it is, its Python twin). The
# build (modbot.build), the setup script's rebuild check (tools/venv.sh runs
# `python -m modbot.build --fingerprint`) and the wheel's package-data (checked by
# tests/test_packaging.py) all read it.
PARTS = {
    "modbot_torque_law": (PACKAGE / "control" / "native" / "torque_law.cpp",
                          "the controller's torque law", "Python law"),
    "modbot_parallel_step": (PACKAGE / "agents" / "parallel_step.c", "the PettingZoo step",
                             "Python step"),
    "modbot_compiled_actors": (PACKAGE / "train" / "compiled_actors.c", "the agents' actors",
                               "NumPy actors"),
    "modbot_fused_layers": (PACKAGE / "train" / "fused_layers.c",
                            "the SAC update's fused passes", "torch operations"),
}
# CPython extensions: module name → source. No fused multiply-add, so that their sums are the
# ones NumPy computes.
EXTENSIONS = {name: part[0] for name, part in PARTS.items() if part[0].suffix == ".c"}
EXTENSION_FLAGS = ("-O3", "-shared", "-fPIC", "-ffp-contract=off", "-fno-math-errno")


class NativeUnavailable(RuntimeError):
    """A compiled part cannot be built or loaded here (the reason is the message)."""


def mode() -> str:
    """'off', 'on' (required) or 'auto', from $MODBOT_NATIVE."""
    value = os.environ.get("MODBOT_NATIVE", "auto").strip().lower()
    return {"0": "off", "false": "off", "off": "off", "1": "on", "true": "on", "on": "on"}.get(
        value, "auto")


def compiler(language: str = "c++") -> str:
    names = (("CXX", "c++", "g++", "clang++") if language == "c++" else ("CC", "cc", "gcc", "clang"))
    found = os.environ.get(names[0]) or next(filter(None, map(shutil.which, names[1:])), None)
    if not found:
        raise NativeUnavailable(f"no {language} compiler (set {names[0]} or install "
                                f"{names[2]})")
    return found


def cache_dir() -> Path:
    if os.environ.get("MODBOT_NATIVE_CACHE"):
        return Path(os.environ["MODBOT_NATIVE_CACHE"])
    prefix = Path(sys.prefix) / "share" / "modbot" / "native"
    try:
        prefix.mkdir(parents=True, exist_ok=True)
        if os.access(prefix, os.W_OK):
            return prefix
    except OSError:
        pass
    return Path.home() / ".cache" / "modbot" / "native"


def cached_path(source: Path, stem: str, command: list[str], *key_parts: str) -> Path:
    """Where the build of `source` with `command` (and anything else in `key_parts`) lives."""
    version = subprocess.run([command[0], "--version"], capture_output=True, text=True).stdout
    # Keyed by the source's text, not its path: checkouts of the same code share one build.
    portable = [source.name if part == str(source) else part for part in command]
    key = hashlib.sha256("\0".join([source.read_text(), version, *portable, *key_parts])
                         .encode()).hexdigest()[:16]
    return cache_dir() / f"{stem}_{key}.so"


def build_cached(source: Path, path: Path, command: list[str], message: str | None) -> Path:
    """Run `command -o TMP` unless `path` exists, then rename TMP to `path` (never half-written)."""
    if path.is_file():
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    if message:
        print(f"modbot: {message}", file=sys.stderr, flush=True)
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=path.parent)
    os.close(fd)
    try:
        result = subprocess.run([*command, "-o", tmp], capture_output=True, text=True)
        if result.returncode != 0:
            raise NativeUnavailable(f"compiling {source.name} failed:\n" + result.stderr[-2000:])
        # Builds of other sources stay: another checkout sharing this environment may load
        # them (they are small, and a fresh venv starts empty).
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return path


def extension_path(module: str) -> tuple[Path, list[str]]:
    """Where the build of one of `EXTENSIONS` lives for this Python and NumPy, and its command."""
    import numpy

    source = EXTENSIONS[module]
    include = sysconfig.get_paths()["include"]
    if not (Path(include) / "Python.h").is_file():
        raise NativeUnavailable(f"no Python headers in {include}")
    command = [compiler("c"), *EXTENSION_FLAGS, f"-I{include}", f"-I{numpy.get_include()}",
               str(source)]
    return cached_path(source, module, command, sys.version, numpy.__version__,
                       sysconfig.get_config_var("EXT_SUFFIX") or ""), command


def build_extension(module: str) -> Path:
    path, command = extension_path(module)
    return build_cached(EXTENSIONS[module], path, command, None)


@lru_cache(maxsize=None)
def _load_extension(module: str) -> ModuleType | NativeUnavailable:
    try:
        path = build_extension(module)
        loader = importlib.machinery.ExtensionFileLoader(module, str(path))
        spec = importlib.util.spec_from_file_location(module, path, loader=loader)
        loaded = importlib.util.module_from_spec(spec)
        loader.exec_module(loaded)
        return loaded
    except (NativeUnavailable, OSError, ImportError) as err:  # remembered, not retried
        return err if isinstance(err, NativeUnavailable) else NativeUnavailable(str(err))


def load_extension(module: str) -> ModuleType | None:
    """One of `EXTENSIONS`, built if needed; None where MODBOT_NATIVE=0 or it cannot be built
    (silently: its Python twin is only microseconds slower; MODBOT_NATIVE=1 makes it an error)."""
    if mode() == "off":
        return None
    result = _load_extension(module)
    if isinstance(result, NativeUnavailable):
        if mode() == "on":
            raise result
        return None
    return result
