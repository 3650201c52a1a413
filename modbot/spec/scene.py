"""Config stage: the scene around the robot (table, cube, floor), with the paper's dimensions."""

from __future__ import annotations

from pydantic import Field

from modbot.spec.base import StrictModel


class SceneSpec(StrictModel):
    table_height: float = Field(0.82, gt=0)  # table top above the floor [m] (original scene)
    table_size: list[float] = Field([0.8, 0.8, 0.05], min_length=3, max_length=3)  # [m]
    table_position: list[float] = Field([0.0, 0.0], min_length=2, max_length=2)  # centre xy [m]
    pedestal_xy: list[float] = Field([-0.56, 0.0], min_length=2, max_length=2)  # [m]
    pedestal_height: float = Field(0.912, gt=0)  # [m]
    cube_half_size: float = Field(0.03, gt=0)  # a 6 cm cube [m]
    cube_mass: float = Field(0.324, gt=0)  # [kg]
    cube_friction: list[float] = Field([0.95, 0.3, 0.1], min_length=3, max_length=3)
    pad_friction: list[float] = Field([1.0, 0.3, 0.1], min_length=3, max_length=3)
    # Cube centre relative to the grip point at q0, in the horizontal plane [m]; z is on the table.
    # The default puts the Panda's cube centre 19 cm from the grip point, as in the original scene.
    cube_offset_xy: list[float] = Field([0.11, 0.0], min_length=2, max_length=2)
    noslip_iterations: int = Field(0, ge=0)
