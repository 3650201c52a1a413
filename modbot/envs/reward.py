"""Env stage: the reward terms of the grasp-and-lift and reach tasks, as pure functions.

Each function returns the *unweighted* term; the env multiplies by the weights of `RewardSpec` and
reports the weighted terms in `info["reward_terms"]`, whose sum is the reward.
"""

from __future__ import annotations

import math

import numpy as np

GRASP_LIFT_TERMS = ("reach_dist", "reach_vel", "reach_grip", "lift_dist", "lift_vel", "lift_grip",
                    "grasp", "lift_height", "success")
REACH_TERMS = ("reach_dist", "success")


def distance_reward(distance: float, sharpness: float) -> float:
    """r_dist = 1 − tanh(sharpness · d), d [m]."""
    return 1.0 - math.tanh(sharpness * distance)


def velocity_reward(twist: np.ndarray, distance: float, sharpness: float, radius: float) -> float:
    """r_vel = 1 − tanh(sharpness · Σ|twist| / 6) while d < radius, else 0 (slow approach)."""
    if distance >= radius:
        return 0.0
    return 1.0 - math.tanh(sharpness * float(np.abs(twist).sum()) / 6.0)


def grip_reward(gripper_action: float, closing: bool) -> float:
    """|a_g| when the gripper opens (reach phase) or closes (lift phase), else 0."""
    if closing:
        return gripper_action if gripper_action > 0 else 0.0
    return -gripper_action if gripper_action < 0 else 0.0
