"""001's Kinect interface: a Kinect v2 body frame (30 Hz) → the operator's left arm state: the
human arm angles, Baxter's joint command (eq. 14-15), the hand gesture and the stiffness it
sets, and the endpoint stiffness K (eq. 2) the biomimetic controller executes (eq. 18-20).

Decoding one frame (each rule's reason in its module):

1. The geometry joints (HipRight, HipLeft, ShoulderLeft, ElbowLeft, WristLeft, HandLeft,
   ThumbLeft) must be finite, inside the channel bounds and tracked or inferred (Kinect
   *infers* an occluded joint; we use it); otherwise the frame is a dropout: everything holds
   and the bad joints' position and tracking channels are the faults (all "not tracked": a
   lost body). Faults are action channel names (``info["sensor_faults"]``).
2. **Jumps**: Kinect v2 re-assigns the body when a second person walks in; a frame whose hips or
   shoulder moved more than ``jump_m`` since the last accepted frame, or whose upper arm or
   forearm length differs by more than ``length_tolerance`` from the operator's, is held
   (faults: the hips' and shoulder's channels) until ``relock_frames`` frames in a row agree
   with each other and with the operator's lengths — then they are the operator again (so a
   second person of the operator's build who stays in view for ``relock_frames`` is taken for
   the operator: a skeleton alone cannot tell them apart).
3. The geometry vector method (:mod:`.geometry`); each angle the geometry does not define
   (degenerate planes) holds its last value (faults: the channels of the joints that angle is
   computed from); the others pass a first-order low-pass of time constant ``smoothing_s`` (0.1
   s: a Kinect's hand joints jitter by 0.1 rad of wrist angle from frame to frame; the Kinect
   SDK 1.x smoothed joints itself). While the thumb is raised (thumb-up) φ5…φ7 hold: 001's
   condition that the thumb stays in the palm plane fails.
4. The gesture (:func:`.stiffness.recognise_gesture`), confirmed after
   ``GestureRule.frames_to_confirm`` frames (a flickering hand state does not count), steps the
   index P (:func:`.stiffness.step_index`).
5. q = eq. 14-15 within Baxter's limits; K_c (eq. 2) from the human arm's Jacobian (Table 1,
   with the operator's segment lengths, measured from the accepted frames and averaged), mapped
   from the hand frame of Table 1 (x7 along the hand) to Baxter's end-effector frame (z out of
   the flange): x7 → z, y7 → x, z7 → y.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar, values
from bimanual_gym.control.references import Dispatch, JointReference
from bimanual_gym.interface.kinect.body import Anthropometry, skeleton_points
from bimanual_gym.interface.kinect.geometry import (
    MIN_PLANE_ANGLE_RAD,
    arm_angles,
    base_frame,
)
from bimanual_gym.interface.kinect.human_arm import SegmentLengths, jacobian_tool
from bimanual_gym.interface.kinect.mapping import human_to_robot, robot_to_human
from bimanual_gym.interface.kinect.skeleton import (
    JOINT_INDEX,
    JOINTS,
    KINECT_SAMPLE_PERIOD_S,
    POSITION_HIGH_M,
    POSITION_LOW_M,
    HandState,
    TrackingState,
    kinect_layout,
)
from bimanual_gym.interface.kinect.stiffness import (
    Gesture,
    GestureRule,
    StiffnessConfig,
    postural_stiffness,
    recognise_gesture,
    step_index,
)
from bimanual_gym.interface.operator_command import ArmCommand, Control, check_controls
from bimanual_gym.robots.baxter import BAXTER_NEUTRAL_Q_RAD
from bimanual_gym.robots.ik import solve_ik

GEOMETRY_JOINTS = (
    "HipRight",
    "HipLeft",
    "ShoulderLeft",
    "ElbowLeft",
    "WristLeft",
    "HandLeft",
    "ThumbLeft",
)
HAND_JOINTS = ("WristLeft", "HandLeft", "HandTipLeft", "ThumbLeft")
# The joints each angle of the geometry vector method is computed from (what a degenerate
# angle's fault names).
ANGLE_JOINTS = (
    ("ShoulderLeft", "ElbowLeft"),
    ("ShoulderLeft", "ElbowLeft"),
    ("ShoulderLeft", "ElbowLeft", "WristLeft"),
    ("ShoulderLeft", "ElbowLeft", "WristLeft"),
    ("ShoulderLeft", "ElbowLeft", "WristLeft", "ThumbLeft"),
    ("ElbowLeft", "WristLeft", "HandLeft", "ThumbLeft"),
    ("ElbowLeft", "WristLeft", "HandLeft", "ThumbLeft"),
)


def position_channels(joints) -> tuple[str, ...]:
    """The action channels of the joints' positions (what ``info["sensor_faults"]`` names)."""
    return tuple(f"kinect/{j}/{a}" for j in joints for a in "xyz")


# Table 1's hand frame (x7 along the hand) in Baxter's end-effector frame (z out of the flange).
TOOL_TO_EE = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
KINECT_CONTROLS = (Control("gesture", levels=4, unit="0 none, 1 fist, 2 thumb-up, 3 spread"),)


@dataclass(frozen=True)
class KinectConfig:
    """The interface's parameters (module docstring). ``rest_q``: Baxter's start posture, whose
    skeleton (for ``body``) is what a still operator shows and what is held before the first
    valid frame."""

    sample_period_s: float = KINECT_SAMPLE_PERIOD_S
    stiffness: StiffnessConfig = field(default_factory=StiffnessConfig)
    gestures: GestureRule = field(default_factory=GestureRule)
    min_plane_angle_rad: float = MIN_PLANE_ANGLE_RAD
    jump_m: float = 0.15  # hips/shoulder moving faster than 4.5 m/s: not the same person
    length_tolerance: float = 0.3  # relative, per segment
    relock_frames: int = 15  # 0.5 s of a consistent body
    length_average_frames: int = 30  # the segment lengths' running average (frames)
    segments: SegmentLengths | None = None  # None: measured from the skeleton
    smoothing_s: float = 0.1  # time constant of the angles' first-order low-pass [s]; 0: none
    rest_q: tuple[float, ...] = BAXTER_NEUTRAL_Q_RAD
    body: Anthropometry = field(default_factory=Anthropometry)

    def __post_init__(self) -> None:
        for name in ("sample_period_s", "min_plane_angle_rad", "jump_m", "length_tolerance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"KinectConfig.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.smoothing_s) and self.smoothing_s >= 0.0):
            raise ValueError("KinectConfig.smoothing_s must be finite and >= 0")
        if self.relock_frames < 1 or self.length_average_frames < 1:
            raise ValueError("KinectConfig: relock_frames and length_average_frames >= 1")
        if len(self.rest_q) != 7:
            raise ValueError("KinectConfig.rest_q: Baxter's 7 joint angles")


@dataclass(frozen=True)
class KinectArmState:
    """The decoded operator state of the left arm (one frame)."""

    phi: np.ndarray  # φ1…φ7 [rad]
    q_rad: np.ndarray  # Baxter's joint command (eq. 14-15, within limits)
    index: float  # P
    gesture: Gesture  # confirmed
    stiffness: np.ndarray  # K_b (6, 6), Baxter's end-effector frame [N/m, N m/rad]
    joint_stiffness: np.ndarray  # λ = P ε (7,) [N m/rad], what the operator commands
    segments: np.ndarray  # d3, d5, l7 [m]
    tracked: bool  # this frame was accepted (False: everything held)


def kinect_state_layout() -> ChannelLayout:
    return ChannelLayout(
        [
            values("operator/left/phi", 7, unit="rad, 001 eq. 8-13"),
            values("operator/left/q_cmd", 7, unit="rad, s0..w2 (eq. 14-15)"),
            scalar("operator/left/stiffness_index", 1.0, unit="P (eq. 2)"),
            scalar("operator/left/gesture", 0.0, 3.0, unit="0 none, 1 fist, 2 thumb-up, 3 spread"),
            values("operator/left/joint_stiffness_cmd", 7, 0.0, unit="N m/rad, P eps"),
            values("operator/left/endpoint_stiffness", 6, 0.0, unit="diag K_b, ee frame"),
            values("operator/left/segments", 3, 0.0, unit="m: d3 d5 l7"),
            scalar("operator/left/tracked", 0.0, 1.0, unit="1 frame accepted"),
        ]
    )


class KinectJointMapping:
    """001's direct mapping: the operator's left arm → Baxter's left arm, a
    :class:`JointReference` (eq. 14-15's joint command) carrying the endpoint stiffness K_b
    (eq. 2 → eq. 18). ``correspondence``: interface part → robot part (None: same names)."""

    name = "kinect_joint_mapping"

    def __init__(self, correspondence: Mapping[str, str] | None = None) -> None:
        self.correspondence = None if correspondence is None else dict(correspondence)
        self._reference = Dispatch({KinectArmState: self._joint})

    def reset(self) -> None:
        pass

    def __call__(self, operator: Mapping[str, object], targets: Mapping[str, object]) -> dict:
        parts = self.correspondence or {name: name for name in operator}
        missing = [name for name in operator if name not in parts]
        if missing:
            raise KeyError(f"no robot part for the interface's {missing}; mapped: {tuple(parts)}")
        return {parts[name]: self._reference(name, state) for name, state in operator.items()}

    def _joint(self, name: str, state: KinectArmState) -> JointReference:
        return JointReference(q_rad=state.q_rad, engaged=True, stiffness=state.stiffness)


_TOOL_TO_EE_6 = np.kron(np.eye(2), TOOL_TO_EE)


def _tool_to_ee(k: np.ndarray) -> np.ndarray:
    """A block-diagonal (6, 6) stiffness from Table 1's hand frame to Baxter's end effector's."""
    return _TOOL_TO_EE_6 @ k @ _TOOL_TO_EE_6.T


class KinectSkeleton:
    """A Kinect v2 in front of the operator, leading Baxter's left arm (001 §2-3)."""

    sides = ("left",)

    def __init__(self, config: KinectConfig | None = None) -> None:
        self.config = config if config is not None else KinectConfig()
        c = self.config
        self.sample_period_s = c.sample_period_s
        self.layout = kinect_layout()
        self.action_names = self.layout.names
        self.state_layout = kinect_state_layout()
        self.feedback_layout = ChannelLayout([])
        self._pos = self.layout.slice(f"kinect/{JOINTS[0]}").start
        self._track = self.layout.slice("kinect/tracking")
        self._hand_state = self.layout.slice("kinect/hand_state/left").start
        self._geometry_idx = np.array([JOINT_INDEX[j] for j in GEOMETRY_JOINTS])
        self._low, self._high = np.array(POSITION_LOW_M), np.array(POSITION_HIGH_M)
        self._rest_phi = robot_to_human(np.asarray(c.rest_q))
        rest = skeleton_points(self._rest_phi, c.body)
        self._rest_action = self._channels(rest, Gesture.NONE)
        self._scratch: tuple[Any, mujoco.MjData] | None = None
        self.reset()

    # -- channels ------------------------------------------------------------------------------
    def _channels(self, points: np.ndarray, gesture: Gesture) -> np.ndarray:
        action = np.empty(self.layout.size)
        action[: 3 * len(JOINTS)] = points.reshape(-1)
        action[self._track] = float(TrackingState.TRACKED)
        closed = gesture in (Gesture.FIST, Gesture.THUMB_UP)
        action[self._hand_state] = float(HandState.CLOSED if closed else HandState.OPEN)
        action[self._hand_state + 1] = float(HandState.OPEN)
        return action

    def action_for(self, hand_poses: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """The frame of the operator standing still in the posture that maps to ``rest_q`` (the
        task's start posture), relaxed hand (hand poses are not what a skeleton commands)."""
        return self._rest_action.copy()

    def skeleton_action(self, points: np.ndarray, gesture: Gesture = Gesture.NONE) -> np.ndarray:
        """The channels of skeleton ``points`` (25, 3), every joint tracked, the left hand's
        state as Kinect would report ``gesture`` (closed for a fist or a raised thumb)."""
        return self._channels(np.asarray(points, dtype=float), gesture)

    # -- state ---------------------------------------------------------------------------------
    def reset(self, home_hand_poses: Mapping | None = None) -> None:
        c = self.config
        self._phi = self._rest_phi.copy()
        self._index = 1.0
        self._gesture = Gesture.NONE
        self._candidate, self._candidate_frames = Gesture.NONE, 0
        self._segments = None if c.segments is None else c.segments.as_array()
        self._length_samples = 0
        self._anchor: np.ndarray | None = None  # hips + shoulder of the last accepted frame
        self._relock: np.ndarray | None = None
        self._relock_frames = 0
        self._state = self._make_state(tracked=False)

    def _make_state(self, tracked: bool) -> KinectArmState:
        c = self.config
        segments = self._segments if self._segments is not None else c.body.segments.as_array()
        lengths = SegmentLengths(*segments)
        k_tool = postural_stiffness(jacobian_tool(self._phi, lengths), self._index, c.stiffness)
        return KinectArmState(
            phi=self._phi.copy(),
            q_rad=human_to_robot(self._phi),
            index=self._index,
            gesture=self._gesture,
            stiffness=_tool_to_ee(k_tool),
            joint_stiffness=self._index * np.asarray(c.stiffness.epsilon),
            segments=np.array(segments, dtype=float),
            tracked=tracked,
        )

    def decode(self, action: np.ndarray) -> tuple[dict[str, Any], tuple[str, ...]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.layout.size,):
            raise ValueError(f"action must have shape ({self.layout.size},), got {a.shape}")
        faults = self._update(a)
        return {"left": self._state}, faults

    def _update(self, a: np.ndarray) -> tuple[str, ...]:
        c = self.config
        points = a[: 3 * len(JOINTS)].reshape(len(JOINTS), 3)
        tracking = a[self._track]
        finite = np.isfinite(points).all(axis=1)
        inside = finite & np.all((points >= self._low) & (points <= self._high), axis=1)
        with np.errstate(invalid="ignore"):
            seen = np.isfinite(tracking) & (np.round(tracking) >= TrackingState.INFERRED)
        usable = inside & seen
        bad = [JOINTS[i] for i in self._geometry_idx if not usable[i]]
        if bad:
            self._hold_gesture()
            self._state = self._make_state(tracked=False)
            return position_channels(bad) + tuple(f"kinect/tracking/{name}" for name in bad)
        p = {name: points[JOINT_INDEX[name]] for name in (*GEOMETRY_JOINTS, "HandTipLeft")}
        chain = np.array([p["ShoulderLeft"], p["ElbowLeft"], p["WristLeft"], p["HandLeft"]])
        lengths = np.sqrt((np.diff(chain, axis=0) ** 2).sum(axis=1))
        anchor = np.concatenate([p["HipRight"], p["HipLeft"], p["ShoulderLeft"]])
        if not self._accept(anchor, lengths):
            self._hold_gesture()
            self._state = self._make_state(tracked=False)
            return position_channels(GEOMETRY_JOINTS[:3])
        frame = base_frame(p["HipRight"], p["HipLeft"], p["ShoulderLeft"])
        if frame is None:
            self._hold_gesture()
            self._state = self._make_state(tracked=False)
            return position_channels(GEOMETRY_JOINTS[:3])
        self._learn_lengths(lengths)
        angles = arm_angles(
            frame,
            p["ShoulderLeft"],
            p["ElbowLeft"],
            p["WristLeft"],
            p["HandLeft"],
            p["ThumbLeft"],
            c.min_plane_angle_rad,
        )
        faults: list[str] = []
        hand_state = a[self._hand_state]
        reported = (
            HandState(round(hand_state))
            if math.isfinite(hand_state) and 0.0 <= hand_state <= 4.0
            else HandState.UNKNOWN
        )
        tip_ok = bool(usable[JOINT_INDEX["HandTipLeft"]])
        raw = (
            recognise_gesture(
                p["WristLeft"],
                p["HandLeft"],
                p["HandTipLeft"],
                p["ThumbLeft"],
                reported,
                c.gestures,
            )
            if tip_ok
            else Gesture.NONE
        )
        if not tip_ok:
            faults += position_channels(["HandTipLeft"])
        held = ~angles.valid
        if raw is Gesture.THUMB_UP:
            held[4:] = True  # the thumb is off the palm plane
        degenerate = [j for i in np.flatnonzero(~angles.valid) for j in ANGLE_JOINTS[i]]
        faults += [c for c in position_channels(dict.fromkeys(degenerate)) if c not in faults]
        alpha = c.sample_period_s / (c.smoothing_s + c.sample_period_s)
        step = (angles.phi - self._phi + math.pi) % (2.0 * math.pi) - math.pi  # the short way
        self._phi = np.where(held, self._phi, self._phi + alpha * step)
        self._confirm(raw)
        self._index = step_index(self._index, self._gesture, c.sample_period_s, c.stiffness)
        self._state = self._make_state(tracked=True)
        return tuple(faults)

    def _accept(self, anchor: np.ndarray, lengths: np.ndarray) -> bool:
        """Rule 2 of the module docstring: the same body as before, or a new one that has been
        consistent for ``relock_frames`` frames."""
        c = self.config
        # Upper arm and forearm only: a 7 cm palm jitters by more than any tolerance would allow.
        fits = self._segments is None or bool(
            np.all(np.abs(lengths[:2] / self._segments[:2] - 1.0) <= c.length_tolerance)
        )
        if self._anchor is None or (
            fits and np.max(np.abs(anchor - self._anchor).reshape(3, 3).sum(axis=1)) <= c.jump_m
        ):
            self._anchor, self._relock, self._relock_frames = anchor, None, 0
            return fits or self._anchor is None
        steady = self._relock is not None and (
            np.max(np.abs(anchor - self._relock).reshape(3, 3).sum(axis=1)) <= c.jump_m
        )
        self._relock_frames = self._relock_frames + 1 if (steady and fits) else 0
        self._relock = anchor
        if self._relock_frames >= c.relock_frames:
            self._anchor, self._relock, self._relock_frames = anchor, None, 0
            return True
        return False

    def _learn_lengths(self, lengths: np.ndarray) -> None:
        if self.config.segments is not None:
            return
        n = min(self._length_samples + 1, self.config.length_average_frames)
        self._segments = (
            lengths.copy()
            if self._segments is None
            else (self._segments + (lengths - self._segments) / n)
        )
        self._length_samples += 1

    def _confirm(self, raw: Gesture) -> None:
        if raw is self._candidate:
            self._candidate_frames += 1
        else:
            self._candidate, self._candidate_frames = raw, 1
        if self._candidate_frames >= self.config.gestures.frames_to_confirm:
            self._gesture = self._candidate

    def _hold_gesture(self) -> None:
        """A dropout holds the stiffness: the gesture reads NONE (P holds) until seen again."""
        self._gesture = Gesture.NONE
        self._candidate, self._candidate_frames = Gesture.NONE, 0

    # -- protocol ------------------------------------------------------------------------------
    def default_autonomy(self) -> KinectJointMapping:
        return KinectJointMapping()

    def state_vector(self, state: Mapping[str, Any] | None) -> np.ndarray:
        s = self._state if state is None else state["left"]
        return np.concatenate(
            [
                s.phi,
                s.q_rad,
                [s.index, float(s.gesture)],
                s.joint_stiffness,
                np.diag(s.stiffness),
                s.segments,
                [float(s.tracked)],
            ]
        )

    def feedback(self, env: Any) -> np.ndarray:
        return np.zeros(0)

    def task_controls(self, side: str) -> tuple[Control, ...]:
        """Besides the hand pose: the hand's gesture (001 Fig. 12)."""
        if side not in self.sides:
            raise ValueError(f"unknown side {side!r}; valid sides: {self.sides}")
        return KINECT_CONTROLS

    def _kinematics(self, env: Any) -> tuple[mujoco.MjData, Any]:
        if self._scratch is None or self._scratch[0] is not env.model:
            self._scratch = (env.model, mujoco.MjData(env.model))
        return self._scratch[1], env.arms["left"]

    def operator_command(self, env: Any) -> dict[str, ArmCommand]:
        """The end-effector pose of the last joint command (forward kinematics on ``env``) and
        the confirmed gesture."""
        data, ids = self._kinematics(env)
        data.qpos[ids.qpos_ids] = self._state.q_rad
        mujoco.mj_kinematics(env.model, data)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[ids.site_id])
        return {
            "left": ArmCommand(
                data.site_xpos[ids.site_id].copy(), quat, {"gesture": float(self._state.gesture)}
            )
        }

    def channels_for(self, env: Any, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The frame of an operator (``config.body``) whose arm maps (eq. 14-15) to Baxter's
        joints that put the end effector at the commanded pose (damped least-squares IK from
        the last command), hand in the commanded gesture. Exact where those joints are inside
        the geometry vector method's ranges (module docstring of :mod:`.geometry`)."""
        controls = check_controls("left", commands["left"], KINECT_CONTROLS)
        data, ids = self._kinematics(env)
        q, _ = solve_ik(
            env.model,
            data,
            ids.site_id,
            ids.qpos_ids,
            ids.dof_ids,
            np.asarray(commands["left"].pos, dtype=float),
            np.asarray(commands["left"].quat_wxyz, dtype=float),
            self._state.q_rad,
            iterations=50,
            tol=1e-8,
        )
        gesture = Gesture(int(controls["gesture"]))
        return self._channels(
            skeleton_points(robot_to_human(q), self.config.body, gesture), gesture
        )
