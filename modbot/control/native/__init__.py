"""Control stage, compiled: the per-substep torque law and substep loop in C++ (torque_law.cpp).

Why: at 20 Hz over 25 substeps the Python loop (one `pin.rnea` call, NumPy glue and two MuJoCo
calls per substep) costs about 5 µs against a 15-20 µs `mj_step`. The same law compiled, calling
Pinocchio's own RNEA templates and MuJoCo's mj_step2/mj_step1 through function pointers, costs
under 1 µs per substep.

The library is built once per installation with the system C++ compiler against the installed
Pinocchio headers (and the Eigen headers of the `cmeel-eigen` package) and cached (modbot.compiled:
where, and the MODBOT_NATIVE switch). `tools/venv.sh` builds it when it installs; otherwise the
first env builds it (about 45 s, once). Without a compiler modbot uses the Python law, with the
same results to rounding (tests/test_native.py).
"""

from __future__ import annotations

import ctypes
import sys
from functools import lru_cache
from pathlib import Path

from modbot.compiled import (PARTS, NativeUnavailable, build_cached, cached_path, compiler,
                             mode)

SOURCE = PARTS["modbot_torque_law"][0]
# Pinocchio's joint variant has 25 types: boost.MPL needs the limits Pinocchio's CMake exports.
DEFINES = ("-DNDEBUG", "-DBOOST_MPL_LIMIT_LIST_SIZE=30", "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
           "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", "-DBOOST_FUSION_INVOKE_MAX_ARITY=12")
FLAGS = ("-O3", "-std=c++17", "-shared", "-fPIC", "-fvisibility=hidden",
         "-fvisibility-inlines-hidden")


def _include_dirs() -> list[Path]:
    """Pinocchio's, boost's and Eigen's headers, found from the installed `pinocchio` module."""
    import pinocchio

    roots = [p for p in Path(pinocchio.__file__).resolve().parents
             if (p / "include" / "pinocchio" / "multibody.hpp").is_file()]
    if not roots:
        raise NativeUnavailable("the installed Pinocchio ships no C++ headers")
    include = roots[0] / "include"
    dirs = [include]
    for eigen in (include / "eigen3", Path(sys.prefix) / "include" / "eigen3",
                  Path("/usr/include/eigen3")):
        if (eigen / "Eigen" / "Core").is_file():
            dirs.append(eigen)
            break
    else:
        raise NativeUnavailable("no Eigen headers (pip install cmeel-eigen)")
    return dirs


def library_path() -> tuple[Path, list[str]]:
    """Where the library for this source, compiler and Pinocchio lives, and the build command."""
    import pinocchio

    includes = [f"-I{d}" for d in _include_dirs()]
    command = [compiler("c++"), *FLAGS, *DEFINES, *includes, str(SOURCE)]
    return cached_path(SOURCE, "modbot_torque_law", command, pinocchio.__version__), command


def build(verbose: bool = True) -> Path:
    """Compile the library if it is not cached yet."""
    path, command = library_path()
    return build_cached(SOURCE, path, command, "compiling the controller's torque law against "
                        "Pinocchio (once per installation, about a minute)..." if verbose else None)


def _mujoco_library() -> ctypes.CDLL:
    """The libmujoco the `mujoco` module already loaded (same file, so the same instance)."""
    import mujoco

    candidates = sorted(Path(mujoco.__file__).parent.glob("libmujoco.so*"))
    if not candidates:
        raise NativeUnavailable("no libmujoco.so next to the mujoco module")
    return ctypes.CDLL(str(candidates[-1]))


def _declare(lib: ctypes.CDLL) -> ctypes.CDLL:
    vp, i = ctypes.c_void_p, ctypes.c_int
    signatures = {
        "modbot_joint_types": ([], ctypes.c_char_p),
        "modbot_struct_layouts": ([], ctypes.c_char_p),
        # The structures (ModelSpec, Config, …) are passed by pointer (law.py).
        "modbot_controller_new": ([vp], vp),
        "modbot_controller_free": ([vp], None),
        "modbot_controller_set_bodies": ([vp, vp, vp], None),
        "modbot_controller_configure": ([vp, vp], None),
        "modbot_controller_bind": ([vp, vp], None),
        "modbot_controller_torque": ([vp, vp, vp], None),
        "modbot_controller_bind_step": ([vp, vp], None),
        "modbot_controller_step": ([vp, vp], i),
        "modbot_controller_bind_motors": ([vp, vp, vp], None),
        "modbot_controller_bind_observer": ([vp, vp], None),
    }
    for name, (args, res) in signatures.items():
        fn = getattr(lib, name)
        fn.argtypes, fn.restype = args, res
    return lib


@lru_cache(maxsize=1)
def _load_once() -> tuple[ctypes.CDLL, ctypes.CDLL] | NativeUnavailable:
    try:
        # The cache is keyed by the source text (modbot.compiled), so the library loaded is
        # always this source's build: no version number to keep in step.
        lib = _declare(ctypes.CDLL(str(build())))
        from modbot.control.native.law import check_layouts

        check_layouts(lib)
        return lib, _mujoco_library()
    except (NativeUnavailable, OSError, AttributeError) as err:  # remembered, not retried
        return err if isinstance(err, NativeUnavailable) else NativeUnavailable(str(err))


def load() -> tuple[ctypes.CDLL, ctypes.CDLL]:
    """(modbot's compiled law, libmujoco), building the former if needed."""
    result = _load_once()
    if isinstance(result, NativeUnavailable):
        raise result
    return result


_warned = False


def try_load() -> tuple[ctypes.CDLL, ctypes.CDLL] | None:
    """`load()`, or None (with one warning on stderr) where it is off or cannot be built."""
    global _warned
    if mode() == "off":
        return None
    try:
        return load()
    except NativeUnavailable as err:
        if mode() == "on":
            raise
        if not _warned:
            print(f"modbot: using the Python torque law ({err}). It is slower at many "
                  "substeps; results are the same.", file=sys.stderr)
            _warned = True
        return None
