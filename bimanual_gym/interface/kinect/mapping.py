"""001's joint mapping from the operator's arm to Baxter's (eq. 14-15):

    θ_robot = T θ_human + B,  T = diag(1, −1, 1, −1, 1, 1, 1),
    B = (−2.46, π/2, −π, π, −0.89, −π, 0)                                      (001 eq. 15)

θ_human are the geometry vector method's φ1…φ7 (:mod:`~bimanual_gym.interface.kinect.geometry`),
θ_robot Baxter's s0 s1 e0 e1 w0 w1 w2, clipped to Rethink's joint limits (001: the motions are
"similar but not identical because of the different size of them").
"""

from __future__ import annotations

import math

import numpy as np

from bimanual_gym.robots.baxter import BAXTER_JOINT_RANGES_RAD

MAPPING_T = np.diag([1.0, -1.0, 1.0, -1.0, 1.0, 1.0, 1.0])
MAPPING_B_RAD = np.array([-2.46, math.pi / 2, -math.pi, math.pi, -0.89, -math.pi, 0.0])
_LOW = np.array([lo for lo, _ in BAXTER_JOINT_RANGES_RAD])
_HIGH = np.array([hi for _, hi in BAXTER_JOINT_RANGES_RAD])


def human_to_robot(phi: np.ndarray) -> np.ndarray:
    """Eq. 14 within Baxter's joint limits [rad]."""
    return np.clip(MAPPING_T @ np.asarray(phi, dtype=float) + MAPPING_B_RAD, _LOW, _HIGH)


def robot_to_human(q: np.ndarray) -> np.ndarray:
    """The inverse of eq. 14 (T is its own inverse): the operator's φ for Baxter's ``q``."""
    return MAPPING_T @ (np.asarray(q, dtype=float) - MAPPING_B_RAD)
