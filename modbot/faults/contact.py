"""Faults stage: what a force at the grip point does to the residual, and what it hides
(docs/diagnosis.md §2). Used by the diagnoser (modbot.faults.diagnosis) under the `force`
contact model.

A force f at the grip point puts Jᵀ f on the joints (J: its 3 × n linear Jacobian), 3 of a
7-joint arm's directions. A joint fault e_j·s seen beside an unknown such force is only what is
left of e_j after projecting off those directions, P e_j. On the Panda's usual working pose,
where joints 2, 4 and 6 have parallel axes (and 1 and 3 too), their projected directions are
parallel: pressed on the table, a weak wrist and a weak elbow leave the same projected residual
(the table pushes back what the motor no longer holds, and the deficit shows on the other
joints). No threshold or fit can tell them apart there from one step's residual; once the hand
leaves the table, nothing but a held object's weight (a vertical force) touches the grip
point, and the raw residual shows the joint again.
"""

from __future__ import annotations

import numpy as np

# Two joints whose projected directions are more parallel than this are not told apart under
# an unknown grip force.
PARALLEL_COS = 0.95
# A projected direction shorter than this (of a unit joint torque) is a joint a grip force
# reproduces almost whole: it is no candidate in the projected space.
MIN_PROJECTED = 0.05


def contact_basis(linear: np.ndarray) -> np.ndarray:
    """An orthonormal basis [n, k] of the joint torques a force at the grip point gives
    (the column space of Jᵀ, J its 3 × n linear Jacobian), k ≤ 3."""
    u, sv, _ = np.linalg.svd(linear.T, full_matrices=False)
    return u[:, sv > 1e-9 * max(float(sv[0]), 1e-12)]


def project_off_basis(r: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """r without any force at the grip point: r − U Uᵀ r for the orthonormal basis U."""
    return r - basis @ (basis.T @ r)


def projected_fit(r: np.ndarray, linear: np.ndarray) -> tuple[int, np.ndarray, float]:
    """One joint's fault beside an unknown grip force: (the joint j whose projected direction
    P e_j explains P r best, every joint's |cos| with P e_j (0 where P e_j is too short to be a
    candidate), its fault torque s_j [N·m])."""
    n = len(r)
    basis = contact_basis(linear)
    projector = np.eye(n) - basis @ basis.T  # column j: P e_j
    seen = projector @ r
    norms = np.linalg.norm(projector, axis=0)
    usable = norms > MIN_PROJECTED
    explained = np.where(usable, (projector.T @ seen) ** 2 / np.maximum(norms ** 2, 1e-12), 0.0)
    best = int(np.argmax(explained))
    cos = np.where(usable, np.abs(projector.T @ projector[:, best])
                   / np.maximum(norms * norms[best], 1e-12), 0.0)
    return best, cos, projected_torque(r, linear, best)


def _joint_beside_force(r: np.ndarray, linear: np.ndarray, joint: int
                        ) -> tuple[float, np.ndarray, np.ndarray]:
    """(s, P r, P e_j): the least-squares s of P r ≈ s P e_j, P the projector off the torques
    a grip force gives."""
    basis = contact_basis(linear)
    column = project_off_basis(np.eye(len(r))[joint], basis)
    seen = project_off_basis(r, basis)
    return float(column @ seen) / max(float(column @ column), 1e-12), seen, column


def projected_torque(r: np.ndarray, linear: np.ndarray, joint: int) -> float:
    """Joint `joint`'s fault torque s [N·m] beside an unknown grip force: the least-squares s
    of P r ≈ s P e_j."""
    return _joint_beside_force(r, linear, joint)[0]


def projected_reach(linear: np.ndarray, joint: int) -> float:
    """|P e_j|: how much of a unit fault torque at `joint` a grip force cannot reproduce (the
    diagnoser fits a joint's severity beside a grip force only where it is not tiny)."""
    return float(np.linalg.norm(_joint_beside_force(np.zeros(linear.shape[1]), linear,
                                                    joint)[2]))


def projected_unexplained(r: np.ndarray, linear: np.ndarray, joint: int) -> float:
    """The share of P r's energy that joint `joint`'s fault beside an unknown grip force leaves
    (0: the joint and a grip force explain r; the model-mismatch test of a projected fit)."""
    s, seen, column = _joint_beside_force(r, linear, joint)
    left = seen - s * column
    return float(left @ left) / (float(seen @ seen) + 1e-12)


def hidden_joints(r: np.ndarray, linear: np.ndarray) -> list[int]:
    """The joints a grip force makes indistinguishable from the best projected fit of r (the
    best one included); one joint: the projected space singles it out."""
    _, cos, _ = projected_fit(r, linear)
    return [int(j) for j in np.flatnonzero(cos > PARALLEL_COS)]


def joint_with_vertical_force(r: np.ndarray, jz: np.ndarray
                              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each joint's fault beside a free vertical force at the grip point (a held object whose
    weight is not known): per joint j, the least-squares error of r ≈ e_j s_j + J_zᵀ f_z,
    s_j [N·m] and f_z [N]."""
    n = len(r)
    errors, torques, forces = np.zeros(n), np.zeros(n), np.zeros(n)
    for j in range(n):
        columns = np.stack([np.eye(n)[j], jz], axis=1)
        (s, f), *_ = np.linalg.lstsq(columns, r, rcond=None)
        errors[j] = float(np.sum((r - columns @ np.array([s, f])) ** 2))
        torques[j], forces[j] = s, f
    return errors, torques, forces


# The grip force below which an early-warning threshold stops shrinking [N] (docs/diagnosis.md
# §2: the calibration's early_scale_* are per newton above it).
EARLY_FORCE_FLOOR = 5.0


def grip_force(r: np.ndarray, linear: np.ndarray) -> float:
    """The size of the force at the grip point that explains r best [N] (least squares of
    r ≈ Jᵀ f)."""
    force, *_ = np.linalg.lstsq(linear.T, r, rcond=None)
    return float(np.linalg.norm(force))


def early_thresholds(scale: np.ndarray, force: float, margin: float) -> np.ndarray:
    """Per-joint early-warning thresholds [N·m] at a grip force [N]: (1 + margin) · scale ·
    max(force, EARLY_FORCE_FLOOR) + 0.2, as the fixed ones are (1 + margin) · peak + 0.2."""
    return (1 + margin) * scale * max(force, EARLY_FORCE_FLOOR) + 0.2
