"""001's geometry vector method (eq. 8-13): the seven angles φ1…φ7 of the operator's left arm
from the skeleton points of Fig. 4, and the test of each angle's geometry.

Points (001 Fig. 4): O = HipLeft (the origin), A = HipRight (our reading: 001 names A only in
the figure; the x axis is "the same direction of vector AO", from the right hip to the left),
C = ShoulderLeft, D = ElbowLeft, E = WristLeft, F = HandLeft, H = ThumbLeft.

Base frame (eq. 8): X0 = AO/|AO|, Y0 = OC/|OC|, Z0 = X0 x Y0. 001 assumes the operator stands
straight, so X0 ⟂ Y0; we keep Y0 and take X0's part perpendicular to it (Gram-Schmidt), so the
frame is orthonormal for any stance: x the operator's left, y up, z forward.

The angles (eq. 9: each from the cosine of two vectors or two planes' normals; our readings where
001 leaves a sign or a direction open — each is the one under which 001's eq. 15 offsets B map
Fig. 5's straight horizontal arm and a straight wrist to Baxter's zero angles):

* φ1, shoulder yaw: the supplement of the angle between planes COD and xOy, i.e. π − α with α
  the azimuth of the upper arm CD from X0 towards Z0 (signed: an arm swung behind the frontal
  plane gives φ1 > π, not a fold back);
* φ2, shoulder pitch: the angle between Y0 and the upper arm, read as the vector DC (001 writes
  CD; with CD eq. 14-15 would raise Baxter's arm when the operator lowers theirs);
* φ3, shoulder roll: the angle between planes COD and CDE, signed about CD, in [0, 2π);
* φ4, elbow: the angle between DC and DE (π: a straight arm);
* φ5, elbow roll: the angle between planes CDE and DEH, signed about DE;
* φ6, wrist pitch: π minus the hand's flexion out of the forearm-thumb plane DEH — 001's "angle
  between vector ED and plane EFH" is 0, not π, for a straight wrist, where eq. 15's offset
  −π must give Baxter's w1 = 0;
* φ7, wrist yaw (eq. 10-13): X7 = EF/|EF|, Z7 = (EH x EF)/|...|, Y7 = Z7 x X7, X5 = k1 EF + k2 EH
  with X5 ⟂ DE, |X5| = 1 (eq. 11-12; of its two solutions the one away from the thumb side,
  X5 · (DE x n_DEH) >= 0); φ7 the angle from X5 to Y7 signed about Z7 (001's text names Y7,
  eq. 13 X7; with X7 a straight hand would read π/2).

Degenerate geometry (001 §2: "the plane consisting of points ShoulderLeft, ElbowLeft, and
WristLeft does not exist"; Fig. 5's jitter of φ5 with a straight arm): an angle whose vectors
are within ``min_angle_rad`` of parallel is not computed; :func:`arm_angles` reports it as
invalid and the interface holds its last valid value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# Below this angle between two vectors a plane through them is taken not to exist [rad]: 5°,
# beyond the ±1 cm joint jitter of a Kinect v2 over a 25 cm forearm (2.3°).
MIN_PLANE_ANGLE_RAD = math.radians(5.0)
ANGLE_NAMES = ("phi1", "phi2", "phi3", "phi4", "phi5", "phi6", "phi7")


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The cross product of two 3-vectors (``np.cross``'s general machinery costs ten times
    more on one pair, and the skeleton model calls it thousands of times a frame)."""
    a0, a1, a2 = a
    b0, b1, b2 = b
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _unit(v: np.ndarray) -> tuple[np.ndarray, float]:
    n = math.sqrt(float(v @ v))
    return (v / n if n > 0.0 else np.zeros_like(v)), n


def base_frame(hip_right: np.ndarray, hip_left: np.ndarray, shoulder_left: np.ndarray):
    """001 eq. 8, orthonormalised (module docstring): the rotation [X0 Y0 Z0] (columns) of the
    operator's base frame in the camera frame, or None where the points do not span one."""
    y0, ny = _unit(shoulder_left - hip_left)
    x_raw = hip_left - hip_right
    x_perp = x_raw - (x_raw @ y0) * y0
    x0, nx = _unit(x_perp)
    if ny < 1e-3 or nx < 1e-3 * max(1.0, float(np.linalg.norm(x_raw))):
        return None
    return np.column_stack([x0, y0, cross(x0, y0)])


def _signed_angle(a: np.ndarray, b: np.ndarray, axis: np.ndarray) -> float:
    """Angle from unit ``a`` to unit ``b`` about unit ``axis`` (both ⟂ axis), in (−π, π]."""
    return math.atan2(float(cross(a, b) @ axis), float(a @ b))


def _wrap(angle: float, centre: float) -> float:
    """``angle`` moved by whole turns into [centre − π, centre + π)."""
    return centre - math.pi + (angle - centre + math.pi) % (2.0 * math.pi)


@dataclass(frozen=True)
class ArmAngles:
    """φ1…φ7 [rad] and which of them the geometry defined (``valid``; an invalid one is 0)."""

    phi: np.ndarray
    valid: np.ndarray


def arm_angles(
    frame: np.ndarray,
    shoulder: np.ndarray,
    elbow: np.ndarray,
    wrist: np.ndarray,
    hand: np.ndarray,
    thumb: np.ndarray,
    min_angle_rad: float = MIN_PLANE_ANGLE_RAD,
) -> ArmAngles:
    """The geometry vector method (001 eq. 9-13, readings in the module docstring).

    ``frame``: :func:`base_frame`'s rotation; the points in the camera frame [m]. Centres of the
    wrapped angles: φ1 and φ3 in [0, 2π), φ5 in [0.89 − π, 0.89 + π) (eq. 15's offset −0.89
    maps it to Baxter's w0 range), φ6 in (0, 2π), the others in their cosine range.
    """
    phi = np.zeros(7)
    valid = np.zeros(7, dtype=bool)
    sin_min = math.sin(min_angle_rad)
    x0, y0, z0 = frame[:, 0], frame[:, 1], frame[:, 2]
    u, nu = _unit(elbow - shoulder)  # upper arm, C → D
    f, nf = _unit(wrist - elbow)  # forearm, D → E
    h, nh = _unit(hand - wrist)  # hand, E → F
    t, nt = _unit(thumb - wrist)  # thumb, E → H
    if min(nu, nf, nh, nt) < 1e-4:  # coincident points: nothing is defined
        return ArmAngles(phi, valid)

    # φ2: angle between Y0 and DC.
    phi[1] = math.acos(max(-1.0, min(1.0, float(-u @ y0))))
    valid[1] = True
    horizontal = math.hypot(float(u @ x0), float(u @ z0))
    n1 = None
    if horizontal >= sin_min:  # planes COD and xOy exist
        alpha = math.atan2(float(u @ z0), float(u @ x0))
        phi[0] = (math.pi - alpha) % (2.0 * math.pi)
        valid[0] = True
        n1, _ = _unit(cross(y0, u))  # normal of plane COD
    # φ4: angle between DC and DE.
    cos4 = max(-1.0, min(1.0, float(-u @ f)))
    phi[3] = math.acos(cos4)
    valid[3] = True
    n2, s2 = _unit(cross(u, f))  # normal of plane CDE
    elbow_plane = s2 >= sin_min
    if elbow_plane and n1 is not None:
        phi[2] = _signed_angle(n1, n2, u) % (2.0 * math.pi)
        valid[2] = True
    n3, s3 = _unit(cross(f, t))  # normal of plane DEH
    thumb_plane = s3 >= sin_min
    if elbow_plane and thumb_plane:
        phi[4] = _wrap(_signed_angle(n2, n3, f), 0.89)
        valid[4] = True
    if thumb_plane:
        # φ6: π minus the hand's flexion out of plane DEH.
        phi[5] = math.pi - math.asin(max(-1.0, min(1.0, float(h @ n3))))
        valid[5] = True
        # φ7 (eq. 10-13).
        z7, s7 = _unit(cross(t, h))
        x5_raw = float(t @ f) * h - float(h @ f) * t  # k1 EF + k2 EH with X5 · DE = 0
        x5, s5 = _unit(x5_raw)
        if s7 >= sin_min and s5 >= 1e-6:
            if x5 @ cross(f, n3) < 0.0:
                x5 = -x5
            y7 = cross(z7, h)
            phi[6] = _signed_angle(x5, y7, z7)
            valid[6] = True
    return ArmAngles(phi, valid)
