"""Rotations and poses, in one place.

Quaternions are **wxyz** everywhere (MuJoCo's order) and every name that holds one says so
(``quat_wxyz``). Rotation matrices are 3x3 numpy arrays, ``R_ab`` maps vectors expressed in
frame ``b`` to frame ``a``. The heavy lifting is MuJoCo's own ``mju_*`` math.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

IDENTITY_QUAT_WXYZ = np.array([1.0, 0.0, 0.0, 0.0])


def quat_to_mat(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation matrix of a unit quaternion (wxyz)."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat_wxyz, dtype=float))
    return mat.reshape(3, 3)


def mat_to_quat(mat: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz, w >= 0) of a rotation matrix."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(mat, dtype=float).reshape(9))
    return quat if quat[0] >= 0.0 else -quat


def quat_mul(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray:
    """Hamilton product a ⊗ b (rotate by b, then by a)."""
    out = np.empty(4)
    mujoco.mju_mulQuat(out, np.asarray(a_wxyz, dtype=float), np.asarray(b_wxyz, dtype=float))
    return out


def quat_conj(quat_wxyz: np.ndarray) -> np.ndarray:
    """Conjugate (the inverse of a unit quaternion)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return np.array([q[0], -q[1], -q[2], -q[3]])


def axis_angle_to_quat(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Quaternion (wxyz) of a rotation by ``angle_rad`` about ``axis`` (need not be unit)."""
    axis = np.asarray(axis, dtype=float)
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis / np.linalg.norm(axis), float(angle_rad))
    return quat


def quat_to_rotvec(quat_wxyz: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle [rad], angle in [0, π]) of a unit quaternion."""
    rotvec = np.empty(3)
    mujoco.mju_quat2Vel(rotvec, np.asarray(quat_wxyz, dtype=float), 1.0)
    # mju_quat2Vel does not pick the short way for w < 0; q and -q are the same rotation.
    if quat_wxyz[0] < 0.0:
        mujoco.mju_quat2Vel(rotvec, -np.asarray(quat_wxyz, dtype=float), 1.0)
    return rotvec


def rotvec_between(
    quat_wxyz: np.ndarray, from_wxyz: np.ndarray, out: np.ndarray | None = None, dt: float = 1.0
) -> np.ndarray:
    """Rotation vector [rad] of q ⊗ q_from⁻¹ (the rotation taking ``from`` to ``quat``, world
    frame), the short way round, divided by ``dt`` (an angular velocity when ``dt`` is the time
    between them); written into ``out`` (3,) when given. MuJoCo's quaternion calls: this runs
    in control loops and per-step metrics."""
    inverse, dq = np.empty(4), np.empty(4)
    mujoco.mju_negQuat(inverse, np.asarray(from_wxyz, dtype=float))
    mujoco.mju_mulQuat(dq, np.asarray(quat_wxyz, dtype=float), inverse)
    if dq[0] < 0.0:  # mju_quat2Vel does not pick the short way for w < 0
        np.negative(dq, out=dq)
    out = np.empty(3) if out is None else out
    mujoco.mju_quat2Vel(out, dq, dt)
    return out


def rotvec_to_quat(rotvec: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz) of a rotation vector [rad]."""
    angle = float(np.linalg.norm(rotvec))
    if angle < 1e-15:
        return IDENTITY_QUAT_WXYZ.copy()
    return axis_angle_to_quat(np.asarray(rotvec) / angle, angle)


def quat_angle(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> float:
    """Angle [rad] of the rotation between two unit quaternions, in [0, π]."""
    dot = abs(float(np.dot(a_wxyz, b_wxyz)))
    return 2.0 * float(np.arccos(min(1.0, dot)))


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(a) @ b == np.cross(a, b)``."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def rot_x(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def adjoint(R_ab: np.ndarray, p_ab: np.ndarray) -> np.ndarray:
    """6x6 adjoint of the pose (R_ab, p_ab) acting on twists ordered [linear; angular].

    Maps a twist expressed in frame b to frame a: ``[v_a; w_a] = Ad @ [v_b; w_b]`` with
    ``v_a = R v_b + p × (R w_b)``, ``w_a = R w_b``.
    """
    ad = np.zeros((6, 6))
    ad[:3, :3] = R_ab
    ad[3:, 3:] = R_ab
    ad[:3, 3:] = skew(p_ab) @ R_ab
    return ad


def quat_dot_angle(a_wxyz: np.ndarray, b_wxyz: np.ndarray) -> np.ndarray | float:
    """arccos(2⟨a, b⟩² − 1) [rad] in [0, π]: the angle of the rotation between unit quaternions,
    in the form of 003 eq. 18 (the same angle as :func:`quat_angle`, written through cos θ =
    2 cos²(θ/2) − 1). ``a`` (4,) or (N, 4), ``b`` (4,): a float, or an (N,) array (the
    per-step form runs in plain ``math``)."""
    a, b = np.asarray(a_wxyz, dtype=float), np.asarray(b_wxyz, dtype=float)
    if a.ndim == 1:
        dot = float(a @ b)
        return math.acos(min(1.0, max(-1.0, 2.0 * dot * dot - 1.0)))
    dot = a @ b
    return np.arccos(np.clip(2.0 * dot * dot - 1.0, -1.0, 1.0))


def quat_z_axis(quat_wxyz: np.ndarray) -> tuple[float, float, float]:
    """The third column of a quaternion's rotation matrix (its frame's z axis), in the
    homogeneous form divided by |q|², so the quaternion need not be exactly unit."""
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).tolist()
    n2 = w * w + x * x + y * y + z * z
    return (
        2.0 * (x * z + w * y) / n2,
        2.0 * (y * z - w * x) / n2,
        (w * w - x * x - y * y + z * z) / n2,
    )


def wrap_to_pi(angle_rad: np.ndarray) -> np.ndarray:
    """Angles [rad] wrapped to [−π, π) (elementwise)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# --- Euler angles (003 §III-A: Z-Y-X) ----------------------------------------------------------


def rpy_to_quat_wxyz(rpy_rad: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz, w >= 0) of Z-Y-X Euler angles o = [φ, θ, ψ] = [roll, pitch, yaw]
    [rad].

    R = R_z(ψ) R_y(θ) R_x(φ) (003 §III-A's Z-Y-X convention, ROS's roll-pitch-yaw). 003 §V writes
    the T1 target o_d = [φ_d θ_d ψ_d]; we read φ, θ, ψ as roll, pitch, yaw. The product
    q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ) written out (it runs every step).
    """
    roll, pitch, yaw = (0.5 * a for a in np.asarray(rpy_rad, dtype=float).tolist())
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    q = np.array(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )
    return q if q[0] >= 0.0 else -q


def quat_wxyz_to_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] [rad] of a unit quaternion (wxyz), pitch in [-π/2, π/2].

    At pitch = ±π/2 (gimbal lock) roll is set to 0 and yaw carries the whole rotation about z.
    The rotation matrix entries it needs, written out from the (normalised) quaternion.
    A quaternion with a non-finite component (a dropout) gives NaN for all three angles (the
    clamp below would otherwise read a NaN as pitch π/2: ``min(1.0, nan)`` is 1.0).
    """
    w, x, y, z = np.asarray(quat_wxyz, dtype=float).tolist()
    if not all(map(math.isfinite, (w, x, y, z))):
        return np.full(3, np.nan)
    s = 2.0 / (w * w + x * x + y * y + z * z)
    r20 = s * (x * z - w * y)
    pitch = math.asin(max(-1.0, min(1.0, -r20)))
    if abs(r20) < 1.0 - 1e-12:
        roll = math.atan2(s * (y * z + w * x), 1.0 - s * (x * x + y * y))
        yaw = math.atan2(s * (x * y + w * z), 1.0 - s * (y * y + z * z))
    else:
        roll = 0.0
        yaw = math.atan2(-s * (x * y - w * z), 1.0 - s * (x * x + z * z))
    return np.array([roll, pitch, yaw])
