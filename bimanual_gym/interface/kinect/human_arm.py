"""001's human arm model (§2.2, Table 1, eq. 3-7): 7-DoF D-H chain, forward kinematics and the
Jacobian J_h, with the operator's own segment lengths d3 (upper arm), d5 (forearm), l7 (palm).

Table 1 (θ_i the joint variable q_i, which is φ_i of the geometry vector method; the values in
its brackets are the joints at Fig. 3's initial posture): d = (0, 0, d3, 0, d5, 0, 0),
l = (0, 0, 0, 0, 0, 0, l7), α = (90°, 90°, 90°, 90°, 90°, 90°, 0°).

The Jacobian (eq. 4-6) is the tool-frame one of Paul's method: column i from the transform
from joint i's frame to the end effector, n, o, a its rotation's columns and p its position,
``[−n_x p_y + n_y p_x, −o_x p_y + o_y p_x, −a_x p_y + a_y p_x, n_z, o_z, a_z]`` (linear
rows, then angular), expressed in frame 7. 001 writes the transform ``^iT_7``; joint i turns
about z_{i−1}, so the transform that makes the column exact is ``^{i−1}T_7`` (tested against
finite differences).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

ALPHA_RAD = (math.pi / 2,) * 6 + (0.0,)


@dataclass(frozen=True)
class SegmentLengths:
    """d3 upper arm, d5 forearm, l7 palm [m] (Table 1), the operator's own."""

    upper_arm_m: float
    forearm_m: float
    palm_m: float

    def __post_init__(self) -> None:
        for name in ("upper_arm_m", "forearm_m", "palm_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"SegmentLengths.{name} must be finite and > 0, got {v!r}")

    def as_array(self) -> np.ndarray:
        return np.array([self.upper_arm_m, self.forearm_m, self.palm_m])


def dh_transform(theta: float, d: float, length: float, alpha: float) -> np.ndarray:
    """001 eq. 3: ^{i−1}T_i (4x4)."""
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [
            [ct, -ca * st, sa * st, length * ct],
            [st, ca * ct, -sa * ct, length * st],
            [0.0, sa, ca, d],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )


def _links(q: np.ndarray, lengths: SegmentLengths) -> list[np.ndarray]:
    d = (0.0, 0.0, lengths.upper_arm_m, 0.0, lengths.forearm_m, 0.0, 0.0)
    a = (0.0,) * 6 + (lengths.palm_m,)
    return [dh_transform(float(q[i]), d[i], a[i], ALPHA_RAD[i]) for i in range(7)]


def forward_kinematics(q: np.ndarray, lengths: SegmentLengths) -> np.ndarray:
    """^0T_7 (4x4) of the arm at joint angles ``q`` (7,) [rad]."""
    out = np.eye(4)
    for link in _links(q, lengths):
        out = out @ link
    return out


_CA = np.cos(ALPHA_RAD)
_SA = np.sin(ALPHA_RAD)


def _link_array(q: np.ndarray, lengths: SegmentLengths) -> np.ndarray:
    """Eq. 3 for all seven links at once, (7, 4, 4)."""
    ct, st = np.cos(q), np.sin(q)
    a7 = lengths.palm_m
    t = np.zeros((7, 4, 4))
    t[:, 0, 0], t[:, 0, 1], t[:, 0, 2] = ct, -_CA * st, _SA * st
    t[:, 1, 0], t[:, 1, 1], t[:, 1, 2] = st, _CA * ct, -_SA * ct
    t[:, 2, 1], t[:, 2, 2] = _SA, _CA
    t[6, 0, 3], t[6, 1, 3] = a7 * ct[6], a7 * st[6]
    t[2, 2, 3], t[4, 2, 3] = lengths.upper_arm_m, lengths.forearm_m
    t[:, 3, 3] = 1.0
    return t


def jacobian_tool(q: np.ndarray, lengths: SegmentLengths) -> np.ndarray:
    """J_h (6, 7) in the end-effector frame, linear rows then angular (eq. 4-6)."""
    links = _link_array(np.asarray(q, dtype=float), lengths)
    to_end = np.empty((7, 4, 4))  # ^{i-1}T_7, built from the end backwards
    to_end[6] = links[6]
    for i in range(5, -1, -1):
        to_end[i] = links[i] @ to_end[i + 1]
    n, o, a, p = (to_end[:, :3, k] for k in range(4))
    jac = np.empty((6, 7))
    jac[0] = -n[:, 0] * p[:, 1] + n[:, 1] * p[:, 0]
    jac[1] = -o[:, 0] * p[:, 1] + o[:, 1] * p[:, 0]
    jac[2] = -a[:, 0] * p[:, 1] + a[:, 1] * p[:, 0]
    jac[3], jac[4], jac[5] = n[:, 2], o[:, 2], a[:, 2]
    return jac
