"""MediaPipe pose and hand landmarks → the Kinect v2 channels of 001's env (``ShelfBricks-v0``).

A webcam and MediaPipe (Holistic: Pose's 33 landmarks and both hands' 21; the live source is
:mod:`bimanual_gym.inputs.webcam`) stand in for 001's Kinect: this module turns one tracker
result, a :class:`LandmarkFrame`, into the env's action (:func:`kinect_channels`), and a
sequence of them into a recording (:func:`kinect_recording`). It imports no MediaPipe: recorded
landmarks map the same way.

**Frames.** Pose's *world* landmarks are metres with the origin between the hips, axes those of
the image: x to the image's right, y down, z away from the camera. Kinect's camera frame has x
to the sensor's left, y up, z towards the person (:mod:`bimanual_gym.interface.kinect.skeleton`):
the same camera looking the same way, turned half a turn about its optical axis, so
``p_kinect = diag(−1, −1, 1) p_world + hips_m``. MediaPipe gives no distance to the camera; the
hips' centre is placed at ``PoseMapping.hips_m`` (default 2 m in front of the sensor at its
height: 001 §2 "about 2 meters"). The person's walking about is therefore not in the channels
(001's interface reads angles between the body's own vectors, which do not depend on it).
MediaPipe's left is the person's own left in an unmirrored image, as Kinect's is; a mirrored
camera is flipped back by the source (``WebcamSource(mirror=True)``).

**Joints** (:data:`JOINT_RULES`, tabled in docs/inputs.md; Pose indices: 0 nose, 7/8 ears,
11/12 shoulders, 13/14 elbows, 15/16 wrists, 17/18 pinky, 19/20 index and 21/22 thumb knuckles,
23/24 hips, 25/26 knees, 27/28 ankles, 31/32 foot index; first index the person's left):

* Shoulder, Elbow, Wrist, Hip, Knee, Ankle: the landmark of the same name; Foot: the foot index.
* Rules where Pose has no such joint, each a position *we* define, so at best *inferred*:
  SpineBase the hips' midpoint, SpineShoulder the shoulders', SpineMid 0.6 of the way from
  SpineBase to SpineShoulder (Kinect's sits at the lower ribs, above the trunk's middle: 0.6
  puts it within 2 cm of :mod:`~bimanual_gym.interface.kinect.body`'s torso), Head the ears'
  midpoint (the head's centre), Neck the midpoint of SpineShoulder and Head;
  Hand (Kinect's hand centre, where the fingers begin) the midpoint of the index and pinky
  knuckles (17/19, 18/20).
* HandTip and Thumb (Kinect: the tip of the hand, the tip of the thumb) come from the hand's
  landmarks when MediaPipe found that hand: the middle finger's tip (12) and the thumb's tip (4).
  Hand landmarks are image coordinates (x, y in pixels, z relative depth at x's scale, origin
  anywhere); they are placed in the body's frame at the pose's wrist, scaled by the least-squares
  factor that fits their wrist → index and pinky knuckles (5, 17) and thumb knuckle (2) to the
  pose's (19, 17, 21 and their right counterparts). Both frames have the image's axes, so no
  rotation is fitted (four noisy points would turn a rotation's error into the thumb's). A
  hand no positive factor fits (its knuckles on its wrist's point — a degenerate tracker
  result — or pointing away from the pose's) counts as not found. Without the hand: HandTip is
  *not tracked* (Pose has no finger tip; 001's interface then recognises no gesture and holds
  the stiffness) and Thumb is the pose's thumb knuckle, *inferred* (Kinect's Thumb is the tip:
  the forearm-thumb plane of 001 Fig. 4 tilts by the knuckle's offset, and the wrist angles
  φ5…φ7 with it).

**Tracking states** from Pose's visibility v (the likelihood that the landmark is visible, not
occluded): *tracked* v ≥ ``tracked_visibility`` (0.8, ours), *inferred* v ≥
``inferred_visibility`` (0.5: MediaPipe's own drawing threshold, ``drawing_utils``), else *not
tracked* with its position NaN (a source never invents data; the interface holds over and
reports it, README "Bad input"). A joint built from several landmarks takes the worst of their
states, and a rule's joint (second bullet) at most *inferred*; HandTip and Thumb from the hand
take the states of the pose points they were placed by. No person: every joint not tracked,
both hands NOT_TRACKED.

**Hand states** (Kinect's ``HandState``) from the hand's landmarks: each finger (index, middle,
ring, pinky) is *straight* when its tip's distance from its knuckle (MCP) is at least
``straight_ratio`` (0.8) of the finger's length along its joints, *curled* at most
``curled_ratio`` (0.5, ours both: ≈ 1 for an open hand, 0.3-0.45 in a fist). All four straight:
OPEN; all four curled: CLOSED (a raised thumb does not change it: Kinect reports a thumb-up
over a fist as closed); index and middle straight, ring and pinky curled: LASSO (Kinect's
two-finger pointing); anything else UNKNOWN. No hand landmarks: UNKNOWN while the wrist is seen
(the gesture then comes from the hand joints alone, as for a BVH recording), NOT_TRACKED when
it is not.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from bimanual_gym.channels import SIDES
from bimanual_gym.inputs.recording import ChannelRecording
from bimanual_gym.interface.kinect.skeleton import (
    JOINT_INDEX,
    JOINTS,
    HandState,
    TrackingState,
    kinect_layout,
)

# MediaPipe Pose's 33 landmarks, in its order (PoseLandmark).
POSE_LANDMARKS = (
    "nose",
    "left_eye_inner",
    "left_eye",
    "left_eye_outer",
    "right_eye_inner",
    "right_eye",
    "right_eye_outer",
    "left_ear",
    "right_ear",
    "mouth_left",
    "mouth_right",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
    "left_pinky",
    "right_pinky",
    "left_index",
    "right_index",
    "left_thumb",
    "right_thumb",
    "left_hip",
    "right_hip",
    "left_knee",
    "right_knee",
    "left_ankle",
    "right_ankle",
    "left_heel",
    "right_heel",
    "left_foot_index",
    "right_foot_index",
)
POSE_INDEX = {name: i for i, name in enumerate(POSE_LANDMARKS)}
# MediaPipe Hands' 21 landmarks, in its order (HandLandmark).
HAND_LANDMARKS = (
    "wrist",
    "thumb_cmc",
    "thumb_mcp",
    "thumb_ip",
    "thumb_tip",
    "index_finger_mcp",
    "index_finger_pip",
    "index_finger_dip",
    "index_finger_tip",
    "middle_finger_mcp",
    "middle_finger_pip",
    "middle_finger_dip",
    "middle_finger_tip",
    "ring_finger_mcp",
    "ring_finger_pip",
    "ring_finger_dip",
    "ring_finger_tip",
    "pinky_mcp",
    "pinky_pip",
    "pinky_dip",
    "pinky_tip",
)
HAND_INDEX = {name: i for i, name in enumerate(HAND_LANDMARKS)}
FINGERS = ("index_finger", "middle_finger", "ring_finger", "pinky")

# MediaPipe's frame (x image right, y image down, z away) → Kinect's (x sensor's left, y up, z
# towards the person): a half turn about the optical axis.
WORLD_TO_KINECT = np.diag([-1.0, -1.0, 1.0])
# Hand landmark ↔ the pose landmark at the same place (the hand's placement, module docstring).
HAND_TO_POSE = (("index_finger_mcp", "index"), ("pinky_mcp", "pinky"), ("thumb_mcp", "thumb"))


@dataclass(frozen=True)
class JointRule:
    """Where one Kinect joint comes from (module docstring): the mean of Pose ``landmarks``, or
    the point ``fraction`` of the way from joint ``between[0]`` to ``between[1]``; ``hand``:
    the hand landmark that replaces it when the hand was found; ``best``: the best tracking
    state of the pose-built position (a rule's joint is only ever inferred; a hand-placed one
    has the state of the pose points that placed it)."""

    landmarks: tuple[str, ...] = ()
    between: tuple[str, str] | None = None
    fraction: float = 0.5
    hand: str | None = None
    best: TrackingState = TrackingState.TRACKED


_INFERRED = TrackingState.INFERRED
# SpineMid's place from SpineBase to SpineShoulder (module docstring).
SPINE_MID_FRACTION = 0.6


def _joint_rules() -> dict[str, JointRule]:
    """Every Kinect joint's rule, in an order where a joint comes after those it is built on."""
    rules: dict[str, JointRule] = {
        "SpineBase": JointRule(("left_hip", "right_hip"), best=_INFERRED),
        "SpineShoulder": JointRule(("left_shoulder", "right_shoulder"), best=_INFERRED),
        "Head": JointRule(("left_ear", "right_ear"), best=_INFERRED),
        "SpineMid": JointRule(
            between=("SpineBase", "SpineShoulder"), fraction=SPINE_MID_FRACTION, best=_INFERRED
        ),
        "Neck": JointRule(between=("SpineShoulder", "Head"), best=_INFERRED),
    }
    for side in SIDES:
        kin = side.capitalize()
        for joint, landmark in (
            ("Shoulder", "shoulder"),
            ("Elbow", "elbow"),
            ("Wrist", "wrist"),
            ("Hip", "hip"),
            ("Knee", "knee"),
            ("Ankle", "ankle"),
            ("Foot", "foot_index"),
        ):
            rules[f"{joint}{kin}"] = JointRule((f"{side}_{landmark}",))
        rules[f"Hand{kin}"] = JointRule((f"{side}_index", f"{side}_pinky"), best=_INFERRED)
        rules[f"HandTip{kin}"] = JointRule(hand="middle_finger_tip")
        rules[f"Thumb{kin}"] = JointRule((f"{side}_thumb",), hand="thumb_tip", best=_INFERRED)
    return rules


JOINT_RULES = _joint_rules()


@dataclass(frozen=True)
class _CompiledRules:
    """:data:`JOINT_RULES` as arrays, built once: the landmark rules as one averaging matrix
    (25, 33) and the mask of the landmarks each joint uses, then the joints built between
    others, in order."""

    weights: np.ndarray
    uses: np.ndarray
    best: np.ndarray
    between: tuple[tuple[int, int, int, float], ...]


def _compile(rules: Mapping[str, JointRule]) -> _CompiledRules:
    weights = np.zeros((len(JOINTS), len(POSE_LANDMARKS)))
    for joint, rule in rules.items():
        for name in rule.landmarks:
            weights[JOINT_INDEX[joint], POSE_INDEX[name]] += 1.0 / len(rule.landmarks)
    between = tuple(
        (JOINT_INDEX[j], JOINT_INDEX[r.between[0]], JOINT_INDEX[r.between[1]], r.fraction)
        for j, r in rules.items()
        if r.between is not None
    )
    best = np.array([int(rules[j].best) for j in JOINTS])
    return _CompiledRules(weights, weights > 0.0, best, between)


_RULES = _compile(JOINT_RULES)
_LAYOUT = kinect_layout()
_TRACKING = _LAYOUT.slice("kinect/tracking")
_HAND_STATE = {side: _LAYOUT.slice(f"kinect/hand_state/{side}").start for side in SIDES}
_FINGER_CHAINS = np.array(
    [[HAND_INDEX[f"{f}_{n}"] for n in ("mcp", "pip", "dip", "tip")] for f in FINGERS]
)


def joint_rules_table() -> str:
    """The rules as a markdown table (docs/inputs.md, generated)."""
    rows = ["| Kinect joint | from MediaPipe | best tracking state |", "|---|---|---|"]
    for joint in JOINTS:
        rule = JOINT_RULES[joint]
        best = rule.best.name.lower().replace("_", " ")
        if rule.landmarks:
            what = " and ".join(f"`{n}`" for n in rule.landmarks)
            what = f"midpoint of {what}" if len(rule.landmarks) > 1 else what
        elif rule.between is not None:
            what = f"{rule.fraction:g} of the way from {rule.between[0]} to {rule.between[1]}"
        else:
            what, best = "nothing", "not tracked"
        if rule.hand is not None:
            what = f"the hand's `{rule.hand}`, placed by the pose; without the hand {what}"
            best = f"tracked; without the hand {best}"
        rows.append(f"| {joint} | {what} | {best} |")
    return "\n".join(rows)


@dataclass(frozen=True)
class LandmarkFrame:
    """One tracker result (module docstring for the frames).

    ``pose_m``: Pose's 33 world landmarks (33, 3) [m] in MediaPipe's frame, None when no person
    was found; ``visibility`` (33,) in [0, 1]; ``hands``: per side of the person (``"left"``,
    ``"right"``) the 21 hand landmarks (21, 3) in image units (x, y pixels, z at x's scale), or
    None where the hand was not found."""

    pose_m: np.ndarray | None
    visibility: np.ndarray | None = None
    hands: Mapping[str, np.ndarray | None] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.pose_m is not None:
            pose = np.asarray(self.pose_m, dtype=float)
            vis = None if self.visibility is None else np.asarray(self.visibility, dtype=float)
            if pose.shape != (len(POSE_LANDMARKS), 3):
                raise ValueError(f"pose_m must have shape (33, 3), got {pose.shape}")
            if vis is None or vis.shape != (len(POSE_LANDMARKS),):
                raise ValueError("visibility must have shape (33,) when pose_m is given")
            object.__setattr__(self, "pose_m", pose)
            object.__setattr__(self, "visibility", vis)
        unknown = sorted(set(self.hands) - set(SIDES))
        if unknown:
            raise KeyError(f"hands: unknown sides {unknown}; sides: {SIDES}")
        hands = {}
        for side, points in self.hands.items():
            if points is not None:
                points = np.asarray(points, dtype=float)
                if points.shape != (len(HAND_LANDMARKS), 3):
                    raise ValueError(f"hands[{side!r}] must have shape (21, 3), got {points.shape}")
            hands[side] = points
        object.__setattr__(self, "hands", hands)


@dataclass(frozen=True)
class PoseMapping:
    """The mapping's parameters (module docstring)."""

    hips_m: tuple[float, float, float] = (0.0, 0.0, 2.0)  # hips' centre, Kinect camera frame
    tracked_visibility: float = 0.8
    inferred_visibility: float = 0.5
    straight_ratio: float = 0.8
    curled_ratio: float = 0.5

    def __post_init__(self) -> None:
        if len(self.hips_m) != 3 or not all(math.isfinite(v) for v in self.hips_m):
            raise ValueError(f"PoseMapping.hips_m: three finite metres, got {self.hips_m!r}")
        if not 0.0 < self.inferred_visibility <= self.tracked_visibility <= 1.0:
            raise ValueError("PoseMapping: need 0 < inferred_visibility <= tracked_visibility <= 1")
        if not 0.0 < self.curled_ratio < self.straight_ratio <= 1.0:
            raise ValueError("PoseMapping: need 0 < curled_ratio < straight_ratio <= 1")


def tracking_states(visibility: np.ndarray, mapping: PoseMapping) -> np.ndarray:
    """Kinect tracking states (int) of Pose visibilities (module docstring's thresholds)."""
    v = np.asarray(visibility, dtype=float)
    v = np.where(np.isfinite(v), v, 0.0)  # a garbled visibility: not seen
    states = np.full(v.shape, int(TrackingState.NOT_TRACKED))
    states[v >= mapping.inferred_visibility] = TrackingState.INFERRED
    states[v >= mapping.tracked_visibility] = TrackingState.TRACKED
    return states


def hand_state(hand: np.ndarray, mapping: PoseMapping) -> HandState:
    """Kinect's hand state of 21 hand landmarks (module docstring's finger rule)."""
    chains = np.asarray(hand, dtype=float)[_FINGER_CHAINS]  # (finger, joint, xyz)
    along = np.sqrt((np.diff(chains, axis=1) ** 2).sum(axis=2)).sum(axis=1)
    reach = np.sqrt(((chains[:, -1] - chains[:, 0]) ** 2).sum(axis=1))
    ratio = np.divide(reach, along, out=np.zeros(len(FINGERS)), where=along > 0.0)
    straight, curled = ratio >= mapping.straight_ratio, ratio <= mapping.curled_ratio
    if straight.all():
        return HandState.OPEN
    if curled.all():
        return HandState.CLOSED
    if straight[0] and straight[1] and curled[2] and curled[3]:
        return HandState.LASSO
    return HandState.UNKNOWN


# Below this squared knuckle spread [image units²] the hand's landmarks sit on one point: no size
# to scale it by (a degenerate tracker result), so the hand counts as not found.
_MIN_HAND_SPREAD = 1e-12


def _place_hand(hand: np.ndarray, anchors: np.ndarray) -> np.ndarray | None:
    """The hand landmarks (21, 3) in the pose's frame [m]: at the pose's wrist (``anchors[0]``),
    scaled by the least-squares factor fitting the hand's knuckles (index, pinky, thumb) to
    ``anchors[1:]`` (module docstring). None when no positive factor fits (the knuckles on the
    wrist's point, or pointing away from the pose's): the hand is not placed."""
    rel = hand - hand[HAND_INDEX["wrist"]]
    h = rel[[HAND_INDEX[name] for name, _ in HAND_TO_POSE]]
    p = anchors[1:] - anchors[0]
    spread = float((h * h).sum())
    if not spread > _MIN_HAND_SPREAD:
        return None
    scale = float((h * p).sum()) / spread
    if not scale > 0.0:
        return None
    return anchors[0] + scale * rel


def kinect_channels(frame: LandmarkFrame, mapping: PoseMapping | None = None) -> np.ndarray:
    """The env's Kinect channels (``kinect_layout().names`` order) of one tracker result."""
    mapping = mapping if mapping is not None else PoseMapping()
    out = np.full(_LAYOUT.size, np.nan)
    pos = out[: 3 * len(JOINTS)].reshape(len(JOINTS), 3)  # a view
    state = np.full(len(JOINTS), int(TrackingState.NOT_TRACKED))
    hand_states = dict.fromkeys(SIDES, HandState.NOT_TRACKED)
    if frame.pose_m is not None:
        world = frame.pose_m @ WORLD_TO_KINECT.T + np.asarray(mapping.hips_m)
        finite = np.isfinite(world).all(axis=1)
        seen = np.where(finite, tracking_states(frame.visibility, mapping), 0)
        # Landmark rules: the mean of a joint's landmarks, the worst of their states. (Zeros
        # for non-finite landmarks: a joint using one is not tracked, its position NaN below.)
        pos[:] = _RULES.weights @ np.where(finite[:, None], world, 0.0)
        worst = np.where(_RULES.uses, seen, int(TrackingState.TRACKED)).min(axis=1)
        state[:] = np.where(_RULES.uses.any(axis=1), np.minimum(worst, _RULES.best), 0)
        for k, a, b, fraction in _RULES.between:
            pos[k] = pos[a] + fraction * (pos[b] - pos[a])
            state[k] = min(state[a], state[b], _RULES.best[k])
        for side in SIDES:
            _hand_joints(side, frame, world, seen, pos, state, hand_states, mapping)
    pos[state == TrackingState.NOT_TRACKED] = np.nan
    out[_TRACKING] = state
    for side in SIDES:
        out[_HAND_STATE[side]] = float(hand_states[side])
    return out


def _hand_joints(side, frame, world, seen, pos, state, hand_states, mapping) -> None:
    """HandTip, Thumb and the hand state of one side (module docstring)."""
    kin = side.capitalize()
    anchors_idx = [POSE_INDEX[f"{side}_{p}"] for p in ("wrist", *(p for _, p in HAND_TO_POSE))]
    anchor_state = int(seen[anchors_idx].min())
    wrist_seen = seen[anchors_idx[0]] != TrackingState.NOT_TRACKED
    hand = frame.hands.get(side)
    if hand is None or not np.isfinite(hand).all() or anchor_state == TrackingState.NOT_TRACKED:
        hand_states[side] = HandState.UNKNOWN if wrist_seen else HandState.NOT_TRACKED
        return
    # The hand's image axes are the pose's world axes: turned into Kinect's alike.
    placed = _place_hand(hand @ WORLD_TO_KINECT.T, world[anchors_idx])
    if placed is None:  # a degenerate hand: as not found
        hand_states[side] = HandState.UNKNOWN if wrist_seen else HandState.NOT_TRACKED
        return
    for joint in (f"HandTip{kin}", f"Thumb{kin}"):
        k = JOINT_INDEX[joint]
        pos[k] = placed[HAND_INDEX[JOINT_RULES[joint].hand]]
        state[k] = anchor_state
    hand_states[side] = hand_state(hand, mapping)


def kinect_recording(
    time_s: Sequence[float], frames: Sequence[LandmarkFrame], mapping: PoseMapping | None = None
) -> ChannelRecording:
    """Recorded landmarks (one :class:`LandmarkFrame` per capture time [s]) as a recording of
    the env's Kinect channels: write it with ``write_channels`` and drive the env with
    ``--source csv:FILE`` (or :class:`~bimanual_gym.inputs.recording.RecordingSource`)."""
    if len(time_s) != len(frames):
        raise ValueError(f"{len(time_s)} times for {len(frames)} frames")
    values = np.array([kinect_channels(f, mapping) for f in frames])
    return ChannelRecording(np.asarray(time_s, dtype=float), values, kinect_layout().names)


__all__ = [
    "HAND_LANDMARKS",
    "JOINT_RULES",
    "POSE_LANDMARKS",
    "JointRule",
    "LandmarkFrame",
    "PoseMapping",
    "hand_state",
    "joint_rules_table",
    "kinect_channels",
    "kinect_recording",
    "tracking_states",
]
