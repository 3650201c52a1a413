"""Robot stage: the same URDF → a Pinocchio model, the controller's model of the robot.

Pinocchio reads the URDF with its own parser, so comparing it with the MuJoCo world we build is a
check of our builder against a second implementation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from modbot.robot.chain import Robot


@dataclass
class PinocchioRobot:
    """Pinocchio model and data, with the map from modbot's joint order to Pinocchio's."""

    model: pin.Model
    data: pin.Data
    # v index in Pinocchio of each joint in modbot's canonical order (arm, then gripper).
    v_index: np.ndarray

    @property
    def nv(self) -> int:
        return self.model.nv

    def to_pinocchio(self, values_canonical: np.ndarray) -> np.ndarray:
        """Reorder a vector from modbot's joint order into Pinocchio's (nq = nv here)."""
        out = np.zeros(self.model.nv)
        out[self.v_index] = values_canonical
        return out

    def mass_matrix(self, q_canonical: np.ndarray) -> np.ndarray:
        """M(q) in modbot's joint order [kg·m², kg·m, kg]."""
        q = self.to_pinocchio(q_canonical)
        M = pin.crba(self.model, self.data, q)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        return M[np.ix_(self.v_index, self.v_index)]

    def bias(self, q_canonical: np.ndarray, v_canonical: np.ndarray) -> np.ndarray:
        """C(q, q̇)q̇ + g(q) in modbot's joint order [N·m or N]."""
        q, v = self.to_pinocchio(q_canonical), self.to_pinocchio(v_canonical)
        return pin.nle(self.model, self.data, q, v)[self.v_index].copy()


def build_pinocchio(robot: Robot) -> PinocchioRobot:
    """Pinocchio model of `robot`'s URDF; joints outside the arm + gripper are locked at 0."""
    if robot.assembly is not None:  # one tree of modules, written back as URDF
        from modbot.robot.assembly import to_urdf_xml

        model = pin.buildModelFromXML(to_urdf_xml(robot.urdf))
    else:
        model = pin.buildModelFromUrdf(str(robot.urdf.path))
    extra = [name for name in model.names[1:] if name not in robot.joint_names]
    if extra:
        lock_ids = [model.getJointId(n) for n in extra]
        model = pin.buildReducedModel(model, lock_ids, pin.neutral(model))
    assert model.nq == model.nv == len(robot.joint_names), "only 1-DoF joints are supported"
    v_index = np.array([model.joints[model.getJointId(n)].idx_v for n in robot.joint_names])
    model.armature = np.full(model.nv, robot.spec.armature)
    # Gripper joints get no armature in MuJoCo either (see sim.world).
    model.armature[v_index[robot.n_arm:]] = 0.0
    return PinocchioRobot(model, model.createData(), v_index)
