"""A person in front of a Kinect: the 25 skeleton joints of a body whose left arm has the angles
φ1…φ7, with per-user anthropometry — the inverse of the geometry vector method
(:func:`~bimanual_gym.interface.kinect.geometry.arm_angles` of :func:`skeleton_points` gives
φ back; ``tests/test_kinect_interface.py``). What simulated operators and ``action_for`` emit.

Segment lengths are Drillis & Contini's ratios to the standing height (upper arm 0.186 H,
forearm 0.146 H, hand 0.108 H); Kinect's joints split the hand: wrist → hand centre 0.045 H,
hand centre → hand tip 0.05 H, wrist → thumb tip 0.055 H (ours). The person stands facing
the sensor, ``distance_m`` from it, upright (001 §2's first condition).

Hand postures (:class:`~bimanual_gym.interface.kinect.stiffness.Gesture`): relaxed (fingers
extended, thumb along the palm), fist (hand tip close to the hand centre, thumb against it),
spread (fingers and thumb out), thumb-up (fist, thumb raised out of the palm plane — 001's
second condition, the thumb in the palm's plane, no longer holds).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.kinect.geometry import base_frame, cross
from bimanual_gym.interface.kinect.human_arm import SegmentLengths
from bimanual_gym.interface.kinect.skeleton import JOINT_INDEX, JOINTS
from bimanual_gym.interface.kinect.stiffness import Gesture


@dataclass(frozen=True)
class Anthropometry:
    """One operator's body (module docstring) and where they stand."""

    height_m: float = 1.75
    distance_m: float = 2.0  # from the sensor (001 §2: "about 2 meters")
    sensor_height_m: float = 0.9  # the sensor above the floor
    lateral_m: float = 0.0  # along the sensor's x axis
    thumb_angle_rad: float = math.radians(25.0)  # relaxed thumb from the forearm, palm plane

    def __post_init__(self) -> None:
        for name in ("height_m", "distance_m"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"Anthropometry.{name} must be finite and > 0")
        if not 0.2 < self.thumb_angle_rad < 0.6:
            raise ValueError("Anthropometry.thumb_angle_rad must be in (0.2, 0.6)")

    @property
    def segments(self) -> SegmentLengths:
        h = self.height_m
        return SegmentLengths(0.186 * h, 0.146 * h, 0.045 * h)

    @property
    def fingers_m(self) -> float:
        return 0.05 * self.height_m

    @property
    def thumb_m(self) -> float:
        return 0.055 * self.height_m


SPREAD_THUMB_RAD = math.radians(80.0)  # the spread thumb from the forearm, palm plane


def _rotate(v: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``v`` ⟂ unit ``axis`` turned by ``angle`` about it."""
    return math.cos(angle) * v + math.sin(angle) * cross(axis, v)


def _torso(body: Anthropometry) -> dict[str, np.ndarray]:
    """The trunk and legs in the camera frame: the person faces the sensor (their left is the
    sensor's −x, their forward −z)."""
    h = body.height_m
    left, up = np.array([-1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])
    base = np.array([body.lateral_m, 0.53 * h - body.sensor_height_m, body.distance_m])
    p = {
        "SpineBase": base,
        "SpineMid": base + 0.17 * h * up,
        "SpineShoulder": base + 0.30 * h * up,
        "Neck": base + 0.33 * h * up,
        "Head": base + 0.41 * h * up,
        "HipLeft": base + 0.05 * h * left - 0.02 * h * up,
        "HipRight": base - 0.05 * h * left - 0.02 * h * up,
        "ShoulderLeft": base + 0.10 * h * left + 0.28 * h * up,
        "ShoulderRight": base - 0.10 * h * left + 0.28 * h * up,
    }
    for side, sign in (("Left", 1.0), ("Right", -1.0)):
        hip = p[f"Hip{side}"]
        p[f"Knee{side}"] = hip - 0.245 * h * up
        p[f"Ankle{side}"] = hip - 0.49 * h * up
        p[f"Foot{side}"] = hip - 0.51 * h * up + np.array([0.0, 0.0, -0.08 * h])
        del sign
    # The right arm hangs at the side, elbow slightly bent.
    s = p["ShoulderRight"]
    p["ElbowRight"] = s - 0.186 * h * up
    p["WristRight"] = p["ElbowRight"] - 0.14 * h * up + np.array([0.0, 0.0, -0.03 * h])
    p["HandRight"] = p["WristRight"] - 0.045 * h * up
    p["HandTipRight"] = p["HandRight"] - 0.05 * h * up
    p["ThumbRight"] = p["WristRight"] - 0.04 * h * up + np.array([0.0, 0.0, -0.03 * h])
    return p


def _hand_direction(f, g, n3, delta, gamma):
    return (
        math.cos(delta) * math.cos(gamma) * f
        + math.cos(delta) * math.sin(gamma) * g
        + math.sin(delta) * n3
    )


def _phi7(f, g, n3, t, h) -> float:
    """φ7 of :func:`~bimanual_gym.interface.kinect.geometry.arm_angles` for these directions."""
    z7 = cross(t, h)
    z7 /= np.linalg.norm(z7)
    x5 = float(t @ f) * h - float(h @ f) * t
    x5 /= np.linalg.norm(x5)
    if x5 @ cross(f, n3) < 0.0:
        x5 = -x5
    y7 = cross(z7, h)
    return math.atan2(float(cross(x5, y7) @ z7), float(x5 @ y7))


def skeleton_points(
    phi: np.ndarray, body: Anthropometry, gesture: Gesture = Gesture.NONE
) -> np.ndarray:
    """The 25 joints (25, 3) [m, camera frame] of ``body`` with its left arm at ``phi`` and its
    left hand in ``gesture`` (module docstring). ``phi`` within the geometry vector method's
    ranges; φ6 within (π/2, 3π/2) (the hand's flexion below 90°); φ7 within what a hand
    deviation of −1.2 rad up to 0.2 rad short of the thumb gives at that flexion (at a straight
    wrist φ7 = −γ, about −0.25 … 1.2 rad; the nearest is taken outside)."""
    phi = np.asarray(phi, dtype=float)
    p = _torso(body)
    frame = base_frame(p["HipRight"], p["HipLeft"], p["ShoulderLeft"])
    x0, y0, z0 = frame[:, 0], frame[:, 1], frame[:, 2]
    s1, c1 = math.sin(phi[0]), math.cos(phi[0])
    s2, c2 = math.sin(phi[1]), math.cos(phi[1])
    u = -s2 * c1 * x0 - c2 * y0 + s2 * s1 * z0
    n1 = cross(y0, u)
    n1 /= np.linalg.norm(n1)
    n2 = _rotate(n1, u, phi[2])
    flexion = math.pi - phi[3]
    f = math.cos(flexion) * u + math.sin(flexion) * cross(n2, u)
    n3 = _rotate(n2, f, phi[4])
    g = cross(n3, f)
    delta = math.pi - phi[5]
    seg = body.segments
    thumb_angle = {
        Gesture.FIST: 0.6 * body.thumb_angle_rad,
        Gesture.SPREAD: SPREAD_THUMB_RAD,
    }.get(gesture, body.thumb_angle_rad)
    t_plane = math.cos(thumb_angle) * f + math.sin(thumb_angle) * g
    # The hand's deviation γ giving φ7: φ7 falls with γ from γ = −1.2 rad to the
    # minimum before the hand's line crosses the thumb's (bisection; the nearest end outside).
    lo, hi = -1.2, thumb_angle - 0.2
    if delta == 0.0 and lo < -phi[6] < hi:  # a straight wrist: φ7 = −γ exactly
        lo = hi = -phi[6]
    for _ in range(0 if lo == hi else 50):
        mid = 0.5 * (lo + hi)
        if _phi7(f, g, n3, t_plane, _hand_direction(f, g, n3, delta, mid)) > phi[6]:
            lo = mid
        else:
            hi = mid
    h = _hand_direction(f, g, n3, delta, 0.5 * (lo + hi))
    shoulder = p["ShoulderLeft"]
    elbow = shoulder + seg.upper_arm_m * u
    wrist = elbow + seg.forearm_m * f
    hand = wrist + seg.palm_m * h
    curled = gesture in (Gesture.FIST, Gesture.THUMB_UP)
    # Curled fingers: the tip folds back towards the palm side (−n3), 0.3 of their length out.
    finger_dir = h if not curled else (0.5 * h - 0.85 * n3) / np.linalg.norm(0.5 * h - 0.85 * n3)
    tip = hand + (0.3 if curled else 1.0) * body.fingers_m * finger_dir
    if gesture is Gesture.THUMB_UP:
        thumb = hand + body.thumb_m * (0.25 * h + 0.97 * n3) / np.linalg.norm(0.25 * h + 0.97 * n3)
    else:
        length = 0.75 * body.thumb_m if gesture is Gesture.FIST else body.thumb_m
        thumb = wrist + length * t_plane
    p.update({"ElbowLeft": elbow, "WristLeft": wrist, "HandLeft": hand, "HandTipLeft": tip})
    p["ThumbLeft"] = thumb
    return np.array([p[name] for name in JOINTS])


__all__ = ["JOINT_INDEX", "Anthropometry", "skeleton_points"]
