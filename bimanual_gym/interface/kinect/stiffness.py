"""The operator's stiffness: postural stiffness (001 eq. 1-2) scaled by the hand-posture index P,
which gestures set (001 §4, Fig. 12: fist raises the stiffness up to a threshold, thumb-up
holds it, finger spread lowers it, "according to time of posture maintenance").

**Postural stiffness** (eq. 2): K_c = J_h^{+T} λ J_h^{+} + σ with λ = P ε. ε (7x7, diagonal)
are the intrinsic joint stiffness coefficients; ours are Baxter's initial joint stiffnesses of
001 §3 (S0 30, S1 30, E0 30, E1 20, W0 20, W1 15, W2 10 N m/rad), so that at P = 1 the
operator's arm asks for what 001's robot starts with. σ, the gravity contribution, is 0: 001
gives neither the arm's masses nor σ's form. J_h^{+} is the damped pseudo-inverse
J^T (J J^T + μ² I)^{-1}. K_c is in the hand frame (J_h is eq. 5's tool-frame Jacobian). Eq. 1,
the difference form with the external force f_ex, needs the force on the operator's hand,
which a Kinect does not measure (teleoperation: none); with f_ex = 0 it is eq. 2.

"Calibrated within robot empirical stability region" (001 §1): K_b = κ K_c, κ = ``robot_scale`` —
our calibration: at ShelfBricks' start posture and P = 1 it gives Baxter's S0 the achieved joint
stiffness (eq. 20) of 001's initial 30 N m/rad (``tests/test_shelf_bricks.py`` checks it); then
K_b's translational and rotational 3x3 blocks are each clipped, eigenvalue by eigenvalue, to
``StiffnessConfig``'s ranges; the coupling blocks are dropped (our simplification: a mixed N/rad
block has no range to clip it to, and 001's task is translational).

**Gestures** (recognised by :func:`recognise_gesture`, the rule in its docstring) drive P:
fist raises it at ``raise_rate_per_s`` up to ``max_index`` (the threshold), spread lowers it at
``lower_rate_per_s`` down to 1, thumb-up and every other hand hold it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum

import numpy as np

from bimanual_gym.interface.kinect.skeleton import HandState

_EYE6 = np.eye(6)
# 001 §3: Baxter's initial joint stiffness, S0 S1 E0 E1 W0 W1 W2 [N m/rad] (001: "N/m-rad").
INITIAL_JOINT_STIFFNESS = (30.0, 30.0, 30.0, 20.0, 20.0, 15.0, 10.0)


class Gesture(IntEnum):
    """The hand postures of 001 Fig. 12 (NONE: any other hand)."""

    NONE = 0
    FIST = 1
    THUMB_UP = 2
    SPREAD = 3


@dataclass(frozen=True)
class GestureRule:
    """Thresholds of :func:`recognise_gesture`, as ratios to the palm (wrist → hand centre):
    fingers curled below ``curled_ratio``, extended above ``extended_ratio`` (hand → hand tip),
    thumb out above ``thumb_out_ratio`` (the thumb tip's distance from the wrist-hand line).
    Our choices, from a Kinect v2 hand: palm ≈ 7 cm, hand tip 7-9 cm beyond the hand centre when
    open, 2-3 cm in a fist, the thumb tip 2-4 cm off the palm line when closed against the hand
    and 7-10 cm when spread or raised."""

    curled_ratio: float = 0.6
    extended_ratio: float = 0.9
    thumb_out_ratio: float = 0.85
    frames_to_confirm: int = 3  # a gesture counts once seen in this many frames in a row

    def __post_init__(self) -> None:
        if not 0.0 < self.curled_ratio < self.extended_ratio:
            raise ValueError("GestureRule: need 0 < curled_ratio < extended_ratio")
        if not self.thumb_out_ratio > 0.0 or self.frames_to_confirm < 1:
            raise ValueError("GestureRule: thumb_out_ratio > 0 and frames_to_confirm >= 1")


def recognise_gesture(
    wrist: np.ndarray,
    hand: np.ndarray,
    hand_tip: np.ndarray,
    thumb: np.ndarray,
    reported: HandState,
    rule: GestureRule,
) -> Gesture:
    """One frame's hand posture from the hand joints and the state Kinect reports.

    Geometry (ratios to the palm |hand − wrist|): fingers *curled* when |hand_tip − hand| is
    below ``curled_ratio``, *extended* above ``extended_ratio``; thumb *out* when the thumb tip
    is farther than ``thumb_out_ratio`` from the line wrist → hand. Then:

    * FIST: fingers curled, thumb not out, and Kinect does not report OPEN;
    * THUMB_UP: fingers curled, thumb out, and Kinect does not report OPEN (Kinect v2 has no
      thumb-up state; it reports a raised thumb over a fist as CLOSED or LASSO);
    * SPREAD: fingers extended, thumb out, and Kinect does not report CLOSED;
    * NONE otherwise (a relaxed hand: fingers extended, thumb along the palm; any posture the
      geometry and the reported state disagree on).

    UNKNOWN or NOT_TRACKED hand states leave the decision to the geometry.
    """
    palm = float(np.linalg.norm(hand - wrist))
    if not (math.isfinite(palm) and palm > 1e-3):
        return Gesture.NONE
    fingers = float(np.linalg.norm(hand_tip - hand)) / palm
    axis = (hand - wrist) / palm
    rel = thumb - wrist
    thumb_off = float(np.linalg.norm(rel - (rel @ axis) * axis)) / palm
    thumb_out = thumb_off > rule.thumb_out_ratio
    if fingers < rule.curled_ratio and reported is not HandState.OPEN:
        return Gesture.THUMB_UP if thumb_out else Gesture.FIST
    if fingers > rule.extended_ratio and thumb_out and reported is not HandState.CLOSED:
        return Gesture.SPREAD
    return Gesture.NONE


@dataclass(frozen=True)
class StiffnessConfig:
    """Postural stiffness and the gesture index (module docstring)."""

    epsilon: tuple[float, ...] = INITIAL_JOINT_STIFFNESS  # ε of eq. 2 [N m/rad]
    # Our choices (001 Fig. 12 names a threshold and rates but gives no numbers; set once when
    # the interface was written, before study 001 ran, and not changed against its outcome).
    max_index: float = 12.0  # P's threshold (001 Fig. 12: "increasing stiffness with a threshold")
    raise_rate_per_s: float = 4.0  # dP/dt while a fist is held
    lower_rate_per_s: float = 8.0  # −dP/dt while fingers are spread
    pinv_damping: float = 1e-3  # μ of the damped pseudo-inverse
    robot_scale: float = 0.023  # κ: the operator's K_c → Baxter's K_b (module docstring)
    # The robot's stability region (001 §1), per block of K_c [N/m], [N m/rad]: ours, from
    # Baxter's 1 kHz torque loop and wrist torque limits (15 N m).
    translation_range: tuple[float, float] = (20.0, 2500.0)
    rotation_range: tuple[float, float] = (0.5, 40.0)

    def __post_init__(self) -> None:
        eps = np.asarray(self.epsilon, dtype=float)
        if eps.shape != (7,) or not np.all(np.isfinite(eps)) or np.any(eps <= 0.0):
            raise ValueError("StiffnessConfig.epsilon: 7 finite values > 0 [N m/rad]")
        if not (math.isfinite(self.max_index) and self.max_index >= 1.0):
            raise ValueError("StiffnessConfig.max_index must be >= 1")
        for name in ("raise_rate_per_s", "lower_rate_per_s", "pinv_damping", "robot_scale"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"StiffnessConfig.{name} must be finite and > 0")
        for name in ("translation_range", "rotation_range"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo < hi):
                raise ValueError(f"StiffnessConfig.{name} must be 0 < low < high")


def step_index(index: float, gesture: Gesture, dt: float, config: StiffnessConfig) -> float:
    """P after one frame of ``gesture`` (fist raises, spread lowers, the rest hold)."""
    if gesture is Gesture.FIST:
        return min(config.max_index, index + config.raise_rate_per_s * dt)
    if gesture is Gesture.SPREAD:
        return max(1.0, index - config.lower_rate_per_s * dt)
    return index


def postural_stiffness(jac_tool: np.ndarray, index: float, config: StiffnessConfig) -> np.ndarray:
    """κ K_c (6, 6) in the hand frame: eq. 2 with λ = P ε, σ = 0, scaled to the robot and its
    blocks clipped (module docstring)."""
    # J^+ = J^T A with A = (J J^T + μ² I)^-1, so J^{+T} λ J^+ = A (J λ J^T) A.
    a = np.linalg.inv(jac_tool @ jac_tool.T + config.pinv_damping**2 * _EYE6)
    lam = index * np.asarray(config.epsilon)
    k = config.robot_scale * (a @ ((jac_tool * lam) @ jac_tool.T) @ a)
    # Both blocks' eigen-decompositions in one call; each clipped to its range.
    blocks = np.stack([k[:3, :3], k[3:, 3:]])
    w, v = np.linalg.eigh(0.5 * (blocks + blocks.transpose(0, 2, 1)))
    low, high = np.array([config.translation_range, config.rotation_range]).T[:, :, None]
    w = np.clip(w, low, high)
    out = np.zeros((6, 6))
    clipped = (v * w[:, None, :]) @ v.transpose(0, 2, 1)
    out[:3, :3], out[3:, 3:] = clipped
    return out
