"""modbot as an installed package: the wheel carries the scenarios, the shipped policies and the
sources of every compiled part, and runs outside the checkout (no repository layout needed)."""

from __future__ import annotations

import fnmatch
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tomllib
from pathlib import Path

import pytest

import modbot
from modbot.compiled import PARTS
from modbot.spec.base import SCENARIOS_DIR, SCENARIOS_ENV, resolve_scenario

PACKAGE = Path(modbot.__file__).parent
ROOT = PACKAGE.parent


def _package_data() -> list[str]:
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return config["tool"]["setuptools"]["package-data"]["modbot"]


def _shipped(path: Path) -> bool:
    rel = path.relative_to(PACKAGE).as_posix()
    return any(fnmatch.fnmatch(rel, pattern) for pattern in _package_data())


def test_package_data_holds_every_compiled_part_and_every_scenario():
    for name, (source, _, _) in PARTS.items():
        assert source.is_file(), name
        assert _shipped(source), f"{source} ({name}) is missing from pyproject's package-data"
    scenarios = list(SCENARIOS_DIR.rglob("*.yaml"))
    assert len(scenarios) > 30 and all(_shipped(p) for p in scenarios)
    assert SCENARIOS_DIR.is_relative_to(PACKAGE)  # package data, not the repository layout


def test_user_scenario_folders_come_first(tmp_path, monkeypatch):
    (tmp_path / "faults").mkdir()
    own = tmp_path / "faults" / "weak-joint3.yaml"
    own.write_text((SCENARIOS_DIR / "faults" / "weak-joint3.yaml").read_text())
    assert resolve_scenario("weak-joint3", "faults") == SCENARIOS_DIR / "faults" / "weak-joint3.yaml"
    monkeypatch.setenv(SCENARIOS_ENV, str(tmp_path))
    assert resolve_scenario("weak-joint3", "faults") == own
    assert resolve_scenario("weak-joint5", "faults").parent == SCENARIOS_DIR / "faults"


@pytest.mark.skipif(shutil.which("c++") is None, reason="the wheel test reuses the compiled cache")
def test_the_built_wheel_runs_the_demo_outside_the_checkout(tmp_path):
    wheels = tmp_path / "wheels"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                    "-q", "-w", str(wheels), str(ROOT)], check=True, capture_output=True,
                   timeout=600)
    wheel = next(wheels.glob("modbot-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=300)
    python = venv / "bin" / "python"
    # The dependencies from this environment: its site-packages as a path (first, "00-"), and
    # its .pth hooks (cmeel's puts Pinocchio on the path) except the one of the editable modbot;
    # modbot itself only from the wheel.
    site = Path(subprocess.check_output(
        [str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
        text=True).strip())
    deps = Path(sysconfig.get_paths()["purelib"])
    (site / "00-deps.pth").write_text(f"{deps}\n")
    for pth in deps.glob("*.pth"):
        if not pth.name.startswith("__editable__"):
            shutil.copy(pth, site / pth.name)
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                   check=True, capture_output=True, timeout=600)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    env = {**os.environ, "MODBOT_NATIVE_CACHE": str(Path(sys.prefix) / "share" / "modbot" /
                                                    "native"), "PYTHONPATH": ""}
    env.pop(SCENARIOS_ENV, None)
    probe = subprocess.run(
        [str(python), "-c", "import modbot, json; env = modbot.make_env(); "
         "print(json.dumps([modbot.__file__, env.observation_space.shape[0], "
         "env.unwrapped.controller.compiled]))"],
        cwd=elsewhere, env=env, capture_output=True, text=True, timeout=600)
    assert probe.returncode == 0, probe.stderr
    where, obs_dim, compiled = json.loads(probe.stdout)
    assert Path(where).is_relative_to(venv) and obs_dim > 0 and compiled
    demo = subprocess.run([str(venv / "bin" / "modbot"), "demo", "--episodes", "2", "--out",
                           str(elsewhere / "demo"), "--json"], cwd=elsewhere, env=env,
                          capture_output=True, text=True, timeout=900)
    assert demo.returncode == 0, demo.stderr[-2000:]
    result = json.loads(demo.stdout)
    assert result["rows"] and list((elsewhere / "demo").glob("*.rrd"))
