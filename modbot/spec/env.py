"""Config stage: the environment spec (robot, scene, controller, timing, reward, success, noise).

Task presets live as YAML files in `scenarios/tasks/`; this module holds the schema and modbot's
defaults. Every key is documented in docs/environment.md.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field, model_validator

from modbot.errors import UserError
from modbot.spec.base import StrictModel, read_yaml, resolve_scenario, validate
from modbot.spec.robot import RobotSpec, load_robot_spec
from modbot.spec.scene import SceneSpec

CONTROL_LAWS = ("computed_torque", "paper_code")
TASKS = ("grasp_lift", "reach")
OBSERVATION_EXTRAS = ("phase", "grasp", "residual")


class FrictionModelSpec(StrictModel):
    """The controller's friction model τ_f(q̇) = viscous·q̇ + coulomb·tanh(q̇/coulomb_velocity).

    `match` uses the simulated joint friction of the robot spec; a number makes it wrong on
    purpose (model mismatch experiments).
    """

    viscous: Literal["match"] | float | list[float] = "match"  # [N·m·s/rad]
    coulomb: Literal["match"] | float | list[float] = "match"  # [N·m]
    coulomb_velocity: float = Field(0.01, gt=0)  # smoothing of the sign function [rad/s]


class ObserverSpec(StrictModel):
    """The generalized-momentum observer (modbot.control.observer, docs/diagnosis.md): a per-joint
    estimate [N·m] of the torque the controller's model does not explain, integrated at every
    physics substep from the measured state, the commanded torque and the Pinocchio model."""

    enabled: bool = True
    gain: float = Field(100.0, gt=0, le=10_000)  # K_O [1/s]: the residual's bandwidth


class ControllerSpec(StrictModel):
    law: Literal["computed_torque", "paper_code"] = "computed_torque"
    # Velocity gains: accelerations per velocity error [1/s] for computed_torque (time constant
    # 1/kv), torques per velocity error [N·m·s/rad] for paper_code. None → the law's default.
    kv: float | list[float] | None = None
    velocity_scale: float = Field(1.0, gt=0)  # action 1.0 → this joint velocity reference [rad/s]
    ramp: bool = True  # ramp the reference linearly from the last one over the substeps
    friction: FrictionModelSpec = FrictionModelSpec()
    # Who evaluates the law at each substep: `native` (compiled C++ calling Pinocchio's RNEA,
    # modbot.control.native), `python` (pin.rnea from Python), `auto` (native where it builds).
    # Same law and model either way; results agree to rounding (tests/test_native.py).
    backend: Literal["auto", "native", "python"] = "auto"
    observer: ObserverSpec = ObserverSpec()


class TimingSpec(StrictModel):
    physics_dt: float = Field(0.002, gt=0, le=0.05)  # [s]
    # Bounded by what a run can finish and hold in memory (a control period of at most
    # 1000 physics steps; episodes of at most a million control steps).
    substeps: int = Field(2, ge=1, le=1000)  # physics steps per control step
    episode_steps: int = Field(600, ge=1, le=1_000_000)  # control steps; truncated, never terminated


class RewardSpec(StrictModel):
    """Weights of the named reward terms (docs/environment.md has the formulas)."""

    reach_dist: float = 0.6
    reach_vel: float = 0.3
    reach_grip: float = 0.1
    lift_dist: float = 1.0
    lift_vel: float = 1.0
    lift_grip: float = 0.1  # the paper: 0.1; the original code: 0.5
    grasp: float = 0.5
    # modbot's, not the paper's (0 there and in every shipped preset): a dense height term in
    # the lift phase, w · clip(lift / success.lift_height, 0, 1) while grasped, for the
    # grasp-and-hold plateau where the sparse success bonus is the only reward for height.
    lift_height: float = Field(0.0, ge=0)
    success: float = 2.0
    dist_sharpness: float = Field(10.0, gt=0)  # r_dist = 1 − tanh(dist_sharpness · d) [1/m]
    vel_sharpness: float = Field(10.0, gt=0)  # r_vel = 1 − tanh(vel_sharpness · Σ|twist| / 6)
    vel_radius: float = Field(0.08, gt=0)  # r_vel only while d < vel_radius [m]
    phase_switch_distance: float = Field(0.025, gt=0)  # latch into the lift phase [m]


class SuccessSpec(StrictModel):
    lift_height: float = Field(0.10, gt=0)  # cube centre above its start [m]
    require_grasp: bool = True  # both fingertip pads touch the cube
    require_off_table: bool = True  # the cube does not touch the table (a tipped cube fails)
    reach_tolerance: float = Field(0.02, gt=0)  # reach task: grip point within this of the target [m]


class StartNoiseSpec(StrictModel):
    cube_xy: float = Field(0.0, ge=0)  # cube start offset, uniform in ±cube_xy per axis [m]
    cube_yaw: float = Field(0.0, ge=0)  # uniform in ±cube_yaw [rad]
    joints: float = Field(0.0, ge=0)  # arm start angles, uniform in ±joints [rad]
    reach_target: float = Field(0.05, ge=0)  # reach task: target offset per axis [m]


class ObservationSpec(StrictModel):
    # appended after the paper's layout; residual: the momentum observer's per-joint residual
    # [N·m] (modbot.control.observer), the fault-aware observation
    extras: list[Literal["phase", "grasp", "residual"]] = []


class EnvSpec(StrictModel):
    preset: str = "default"
    description: str = ""
    task: Literal["grasp_lift", "reach"] = "grasp_lift"
    robot: RobotSpec = Field(default_factory=lambda: load_robot_spec("panda"))
    scene: SceneSpec = SceneSpec()
    controller: ControllerSpec = ControllerSpec()
    timing: TimingSpec = TimingSpec()
    reward: RewardSpec = RewardSpec()
    success: SuccessSpec = SuccessSpec()
    start_noise: StartNoiseSpec = StartNoiseSpec()
    observation: ObservationSpec = ObservationSpec()
    reach_height: float = Field(0.10, ge=0)  # reach task: target above the cube start [m]

    @model_validator(mode="after")
    def _check(self) -> "EnvSpec":
        kv = self.controller.kv
        if isinstance(kv, list) and self.robot.q0 is not None and len(kv) != len(self.robot.q0):
            raise ValueError(f"controller.kv has {len(kv)} values, the arm has "
                             f"{len(self.robot.q0)} joints")
        if "residual" in self.observation.extras and not self.controller.observer.enabled:
            raise ValueError("observation.extras has 'residual', which needs the momentum "
                             "observer: set controller.observer.enabled: true")
        return self

    @property
    def control_dt(self) -> float:
        """Duration of one control step [s]."""
        return self.timing.physics_dt * self.timing.substeps


def env_spec_from_dict(data: dict[str, Any], source: str) -> EnvSpec:
    data = dict(data)
    robot = data.get("robot")
    if isinstance(robot, str):  # a robot by name (scenarios/robots/) or path
        reference = robot
        if reference.endswith((".yaml", ".yml")) and not Path(reference).is_absolute():
            beside = Path(source).parent / reference  # relative to the task file first
            reference = str(beside) if beside.is_file() else reference
        try:
            data["robot"] = load_robot_spec(reference).model_dump()
        except UserError as err:  # name the task file and its key too
            raise UserError(f"{source}: key 'robot' ({robot!r}): {err}") from None
    return validate(EnvSpec, data, source)


def load_env_spec(name_or_path: str | None = None, overrides: dict[str, Any] | None = None) -> EnvSpec:
    """Load a task preset by name (`default`, `paper`, `paper_code`, `reach`) or YAML path."""
    if name_or_path is None:
        name_or_path = "default"
    path = resolve_scenario(name_or_path, "tasks")
    data = read_yaml(path)
    if overrides:
        from modbot.spec.base import deep_merge

        data = deep_merge(data, overrides)
    return env_spec_from_dict(data, str(path))
