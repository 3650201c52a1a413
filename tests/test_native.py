"""The compiled torque law (modbot.control.native) against the Python one (pin.rnea from Python).

Both evaluate the same law with Pinocchio's RNEA; the compiled one rebuilds the Pinocchio model
from numbers, so these tests check that copy (joint types, axes, placements, inertias, armature,
gravity) and the compiled substep loop against MuJoCo stepped from Python.
"""

from __future__ import annotations

import shutil

import mujoco
import numpy as np
import pytest

from modbot.control import native
from modbot.envs import make_env
from modbot.errors import UserError
from modbot.faults.scenario import FaultInjector, load_scenario
from modbot.spec.env import load_env_spec

pytestmark = pytest.mark.skipif(shutil.which("c++") is None and shutil.which("g++") is None,
                                reason="no C++ compiler: modbot runs the Python law here")


def _pair(preset: str, overrides: dict | None = None):
    envs = []
    for backend in ("python", "native"):
        spec = load_env_spec(preset, {**(overrides or {}), "controller": {
            **(overrides or {}).get("controller", {}), "backend": backend}})
        envs.append(make_env(spec).unwrapped)
    assert not envs[0].controller.compiled and envs[1].controller.compiled
    return envs


def _random_state(env, rng):
    d = env.data
    d.qpos[env.index.arm_qpos] = rng.uniform(env.robot.arm_lower, env.robot.arm_upper)
    d.qvel[env.index.arm_qvel] = rng.uniform(-2.0, 2.0, env.n_arm)
    if env.robot.has_gripper:
        d.qpos[env.index.gripper_qpos] = rng.uniform(0.0, 0.04, len(env.index.gripper_qpos))
        d.qvel[env.index.gripper_qvel] = rng.uniform(-0.1, 0.1, len(env.index.gripper_qvel))
    mujoco.mj_forward(env.model, d)


@pytest.mark.parametrize("preset,robot", [("default", None), ("paper_code", None),
                                          ("reach", "ur5"), ("reach", "xarm7")])
def test_compiled_torque_equals_pinocchio_from_python(preset, robot):
    overrides = {"robot": robot} if robot else {}
    python_env, native_env = _pair(preset, overrides)
    rng = np.random.default_rng(0)
    for _ in range(50):
        _random_state(native_env, rng)
        ref = rng.uniform(-1.0, 1.0, native_env.n_arm)
        native_env.controller.kv_refs[0] = native_env.controller.kv * ref
        expected = python_env.controller.torque(native_env.data.qpos, native_env.data.qvel, ref)
        np.testing.assert_allclose(native_env.controller.substep_torque(0), expected,
                                   rtol=0, atol=1e-10)


@pytest.mark.parametrize("substeps", [2, 25])
def test_compiled_substep_loop_equals_the_python_loop(substeps):
    overrides = {"timing": {"substeps": substeps, "episode_steps": 20}}
    envs = _pair("default", overrides)
    for env in envs:
        env.reset(seed=3)
    rng = np.random.default_rng(1)
    for _ in range(20):
        action = rng.uniform(-1.0, 1.0, 8)
        obs = [env.step(action)[0] for env in envs]
        # Same law to rounding, so the two trajectories stay within rounding of each other.
        np.testing.assert_allclose(obs[1], obs[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(envs[1].data.ctrl, envs[0].data.ctrl, rtol=0, atol=1e-8)


MOTOR_FAULTS = {  # every fault that acts through the motor map, active from step 0
    "weak_motor": {"joint": "panda_joint4", "scale": 0.25},
    "free_joint": {"joint": "panda_joint2"},
    "torque_limit": {"joint": "panda_joint2", "limit": 5.0},
    "intermittent_motor": {"joint": "panda_joint6", "duty": 0.5, "period_steps": 4},
    "swapped_module": {"joint": "panda_joint6", "gear_scale": 0.6, "mass_scale": 2.0},
}


@pytest.mark.parametrize("fault", sorted(MOTOR_FAULTS))
def test_motor_faults_run_the_compiled_step_and_match_the_python_one(fault):
    from modbot.faults.scenario import FaultInjector, FaultScenario

    scenario = FaultScenario.model_validate({"name": "t", "faults": [
        {"type": fault, "params": MOTOR_FAULTS[fault]}]})
    envs = [FaultInjector(e, scenario) for e in _pair("default", {"timing": {"episode_steps": 20}})]
    for env in envs:
        env.reset(seed=4)
    assert not envs[1].unwrapped.motors.nominal or fault == "intermittent_motor"

    def python_loop():
        raise AssertionError("a motor fault sent the compiled env to the Python loop")

    envs[1].unwrapped.control_step._python_step = python_loop
    rng = np.random.default_rng(5)
    for _ in range(20):
        action = rng.uniform(-1.0, 1.0, 8)
        obs = [env.step(action)[0] for env in envs]
        np.testing.assert_allclose(obs[1], obs[0], rtol=0, atol=1e-8)
    base = [env.unwrapped for env in envs]
    np.testing.assert_allclose(base[1].last_commanded_torque, base[0].last_commanded_torque,
                               rtol=0, atol=1e-6)
    np.testing.assert_allclose(base[1].applied_torque, base[0].applied_torque, rtol=0, atol=1e-6)


def test_compiled_law_follows_a_swapped_module_the_controller_knows(tmp_path):
    path = tmp_path / "knows.yaml"
    path.write_text("name: knows\ndescription: heavier forearm, known to the controller\n"
                    "faults:\n  - type: swapped_module\n    onset_step: 0\n    params:\n"
                    "      joint: panda_joint4\n      mass_scale: 2.0\n      length_scale: 1.2\n"
                    "      controller_knows: true\n")
    python_env, native_env = _pair("default")
    for env in (python_env, native_env):
        FaultInjector(env, load_scenario(str(path), env)).reset(seed=0)  # onset 0: swapped now
    rng = np.random.default_rng(2)
    _random_state(native_env, rng)
    ref = rng.uniform(-1.0, 1.0, 7)
    native_env.controller.kv_refs[0] = native_env.controller.kv * ref
    expected = python_env.controller.torque(native_env.data.qpos, native_env.data.qvel, ref)
    np.testing.assert_allclose(native_env.controller.substep_torque(0), expected, atol=1e-10)
    unknown = make_env(load_env_spec("default", {"controller": {"backend": "python"}}))
    nominal = unknown.controller.torque(native_env.data.qpos, native_env.data.qvel, ref)
    assert np.abs(nominal - expected).max() > 0.1  # the swap changed the model the law uses


def test_native_backend_that_cannot_load_is_a_clear_error(monkeypatch):
    monkeypatch.setenv("MODBOT_NATIVE", "0")
    assert not make_env("default").unwrapped.controller.compiled
    with pytest.raises(UserError, match="backend is 'native'.*auto, native, python"):
        make_env(load_env_spec("default", {"controller": {"backend": "native"}}))


def test_the_structures_crossing_the_boundary_are_laid_out_alike_and_drift_is_refused(
        monkeypatch):
    """The compiled library reports its structures' sizes and field offsets; law.py's ctypes
    mirrors must match them, and a mirror that drifted (two fields swapped) is refused."""
    import ctypes

    from modbot.control.native import law

    lib, _ = native.load()
    reported = lib.modbot_struct_layouts().decode()
    assert reported == law.layouts()
    assert "ModbotStepArrays=" in reported and "coulomb_velocity@" in reported

    class Drifted(ctypes.Structure):  # prev_ref and last_ref swapped, an int widened
        _fields_ = [("substeps", ctypes.c_int64), ("ramp", ctypes.c_void_p),
                    ("last_ref", ctypes.c_void_p), ("prev_ref", ctypes.c_void_p),
                    ("kv_refs", ctypes.c_void_p), ("tau", ctypes.c_void_p),
                    ("bad_qpos", ctypes.c_void_p), ("bad_qvel", ctypes.c_void_p),
                    ("bad_qacc", ctypes.c_void_p)]

    law.check_layouts(lib)
    monkeypatch.setitem(law.STRUCTS, "ModbotStepArrays", Drifted)
    with pytest.raises(native.NativeUnavailable, match="structures .* differ"):
        law.check_layouts(lib)


def test_library_is_cached_per_source_and_compiler():
    path, command = native.library_path()
    assert path.is_file() and path.suffix == ".so"
    assert str(native.SOURCE) in command
