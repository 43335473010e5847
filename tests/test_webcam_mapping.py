"""MediaPipe landmarks → 001's Kinect channels (bimanual_gym.inputs.mediapipe_pose), on
recorded landmarks: a hand-written pose checks the axes, units and visibility thresholds; the
landmarks a simulated operator's skeleton would give (Pose's 33 and both hands' 21, built here
from ``skeleton_points``) map back onto that skeleton and decode, frame for frame, into the same
arm, gesture and stiffness; low visibility and a lost person are the interface's dropouts; a
landmark recording drives ShelfBricks-v0."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.inputs.mediapipe_pose import (
    HAND_INDEX,
    JOINT_RULES,
    POSE_INDEX,
    WORLD_TO_KINECT,
    LandmarkFrame,
    PoseMapping,
    hand_state,
    kinect_channels,
    kinect_recording,
)
from bimanual_gym.inputs.recording import RecordingSource, read_channels, write_channels
from bimanual_gym.inputs.source import drive
from bimanual_gym.interface.kinect import (
    Anthropometry,
    Gesture,
    HandState,
    KinectSkeleton,
    TrackingState,
    skeleton_points,
)
from bimanual_gym.interface.kinect.interface import GEOMETRY_JOINTS
from bimanual_gym.interface.kinect.mapping import robot_to_human
from bimanual_gym.interface.kinect.skeleton import JOINT_INDEX, JOINTS, kinect_layout
from bimanual_gym.robots.baxter import BAXTER_NEUTRAL_Q_RAD

BODY = Anthropometry()
LAYOUT = kinect_layout()
PHI = np.array([2.0, 1.2, 2.5, 1.4, 0.6, math.pi, 0.1])  # as tests/test_kinect_interface.py
PIXEL_M = 0.002  # the synthetic camera: 2 mm of hand per pixel at the hand's depth
KNUCKLE_HALF_WIDTH_M = 0.035


def _unit(v):
    return v / np.linalg.norm(v)


def _hand_landmarks(wrist, hand, tip, thumb, curled=(False,) * 4):
    """21 hand landmarks (Kinect frame, m) of a hand whose Kinect joints are ``wrist``, ``hand``
    (the index and pinky knuckles' midpoint), ``tip`` (the middle finger's tip) and ``thumb``;
    ``curled`` per finger (index, middle, ring, pinky): straight fingers run from their
    knuckle parallel to hand → tip (8.5 cm along the hand where the middle finger is curled),
    curled ones bend towards the palm to a tip as far from their knuckle as ``tip`` is from
    ``hand`` (2.5 cm where the middle finger is straight)."""
    along = _unit(hand - wrist)
    side = _unit((thumb - wrist) - ((thumb - wrist) @ along) * along)  # towards the thumb
    palm = np.cross(along, side)
    out = np.zeros((21, 3))
    out[HAND_INDEX["wrist"]] = wrist
    for k, name in enumerate(("thumb_cmc", "thumb_mcp", "thumb_ip", "thumb_tip")):
        out[HAND_INDEX[name]] = wrist + (k + 1) / 4 * (thumb - wrist)
    # The middle finger's knuckle at ``hand``, so its tip is ``tip`` when it is straight.
    offsets = np.array([1.0, 0.0, -0.5, -1.0]) * KNUCKLE_HALF_WIDTH_M
    straight = tip - hand if not curled[1] else 0.085 * along
    curl = tip - hand if curled[1] else 0.025 * _unit(0.5 * along - 0.85 * palm)
    for finger, offset, bent in zip(
        ("index_finger", "middle_finger", "ring_finger", "pinky"), offsets, curled, strict=True
    ):
        mcp = hand + offset * side
        if bent:
            pip = mcp + 0.04 * _unit(0.3 * along - palm)
            dip = pip + 0.025 * _unit(-0.4 * along - palm)
            end = mcp + curl
        else:
            pip, dip, end = mcp + 0.45 * straight, mcp + 0.75 * straight, mcp + straight
        for joint, p in zip(("mcp", "pip", "dip", "tip"), (mcp, pip, dip, end), strict=True):
            out[HAND_INDEX[f"{finger}_{joint}"]] = p
    return out


def _to_world(p, hips):
    """Kinect camera frame → MediaPipe's world frame (hips' centre at ``hips``)."""
    return (np.asarray(p) - hips) @ WORLD_TO_KINECT  # diag(−1, −1, 1) is its own inverse


def landmarks_for(points, gesture=Gesture.NONE, hands=("left", "right")):
    """What MediaPipe would give for the skeleton ``points`` (25, 3): Pose's world landmarks
    (all visible) and, for the sides in ``hands``, the hand landmarks in pixels (a camera with
    :data:`PIXEL_M` metres per pixel, image origin arbitrary). Returns (frame, mapping), the
    mapping placing the hips where the skeleton has them."""
    j = {name: points[JOINT_INDEX[name]] for name in JOINTS}
    hips = 0.5 * (j["HipLeft"] + j["HipRight"])
    pose = np.zeros((33, 3))

    def put(landmark, p):
        pose[POSE_INDEX[landmark]] = _to_world(p, hips)

    head, lateral = j["Head"], np.array([0.07, 0.0, 0.0])
    eyes = tuple(f"{s}_eye{x}" for s in ("left", "right") for x in ("_inner", "", "_outer"))
    for name in ("nose", "mouth_left", "mouth_right", *eyes):
        put(name, head + np.array([0.0, 0.0, -0.1]))
    put("left_ear", head - lateral)  # the person's left is the sensor's −x
    put("right_ear", head + lateral)
    hand_points = {}
    for side in ("left", "right"):
        kin = side.capitalize()
        for landmark, joint in (
            ("shoulder", "Shoulder"),
            ("elbow", "Elbow"),
            ("wrist", "Wrist"),
            ("hip", "Hip"),
            ("knee", "Knee"),
            ("ankle", "Ankle"),
            ("heel", "Ankle"),
            ("foot_index", "Foot"),
        ):
            put(f"{side}_{landmark}", j[f"{joint}{kin}"])
        fist = side == "left" and gesture in (Gesture.FIST, Gesture.THUMB_UP)
        curled = (fist,) * 4
        hand = _hand_landmarks(
            j[f"Wrist{kin}"], j[f"Hand{kin}"], j[f"HandTip{kin}"], j[f"Thumb{kin}"], curled
        )
        put(f"{side}_index", hand[HAND_INDEX["index_finger_mcp"]])
        put(f"{side}_pinky", hand[HAND_INDEX["pinky_mcp"]])
        if side in hands:
            put(f"{side}_thumb", hand[HAND_INDEX["thumb_mcp"]])
            world = _to_world(hand, hips)
            hand_points[side] = (world - world[0]) / PIXEL_M + np.array([320.0, 240.0, 0.0])
        else:  # Pose alone: its thumb landmark where the skeleton's thumb is
            put(f"{side}_thumb", j[f"Thumb{kin}"])
    frame = LandmarkFrame(pose, np.full(33, 0.95), hand_points)
    return frame, PoseMapping(hips_m=tuple(hips))


def _joint(channels, name):
    s = LAYOUT.slice(f"kinect/{name}")
    return channels[s]


def _tracking(channels, name):
    return channels[LAYOUT.slice("kinect/tracking")][JOINT_INDEX[name]]


def test_every_kinect_joint_has_a_rule_of_real_landmarks():
    assert sorted(JOINT_RULES) == sorted(JOINTS)
    for joint, rule in JOINT_RULES.items():
        assert all(name in POSE_INDEX for name in rule.landmarks), joint
        assert rule.hand is None or rule.hand in HAND_INDEX, joint
        assert rule.between is None or list(JOINT_RULES).index(joint) > max(
            list(JOINT_RULES).index(j) for j in rule.between
        ), joint  # built after the joints it is built on


def test_axes_units_and_visibility_thresholds_by_hand():
    pose = np.full((33, 3), np.nan)
    vis = np.zeros(33)
    # MediaPipe's world frame: x to the image's right (the person's left, facing the camera),
    # y down, z away from the camera; metres from the hips' centre.
    pose[POSE_INDEX["left_shoulder"]], vis[POSE_INDEX["left_shoulder"]] = (0.18, -0.45, 0.05), 0.95
    pose[POSE_INDEX["right_shoulder"]], vis[POSE_INDEX["right_shoulder"]] = (-0.18, -0.45, 0.0), 0.9
    pose[POSE_INDEX["left_elbow"]], vis[POSE_INDEX["left_elbow"]] = (0.2, -0.2, -0.1), 0.6
    pose[POSE_INDEX["left_wrist"]], vis[POSE_INDEX["left_wrist"]] = (0.2, 0.0, -0.3), 0.3
    pose[POSE_INDEX["right_wrist"]], vis[POSE_INDEX["right_wrist"]] = (-0.2, 0.1, 0.0), 0.85
    out = kinect_channels(LandmarkFrame(pose, vis), PoseMapping(hips_m=(0.1, -0.05, 2.0)))
    # Kinect: x to the sensor's left (the person's left is −x), y up, z towards the person.
    np.testing.assert_allclose(_joint(out, "ShoulderLeft"), [-0.08, 0.40, 2.05], atol=1e-12)
    np.testing.assert_allclose(_joint(out, "ElbowLeft"), [-0.1, 0.15, 1.9], atol=1e-12)
    assert _tracking(out, "ShoulderLeft") == TrackingState.TRACKED  # 0.95 >= 0.8
    assert _tracking(out, "ElbowLeft") == TrackingState.INFERRED  # 0.5 <= 0.6 < 0.8
    assert _tracking(out, "WristLeft") == TrackingState.NOT_TRACKED  # 0.3 < 0.5
    assert np.isnan(_joint(out, "WristLeft")).all()
    # SpineShoulder: the shoulders' midpoint, a joint of our rule: at most inferred.
    np.testing.assert_allclose(_joint(out, "SpineShoulder"), [0.1, 0.40, 2.025], atol=1e-12)
    assert _tracking(out, "SpineShoulder") == TrackingState.INFERRED
    for name in ("HandTipLeft", "HandTipRight", "HipLeft", "SpineBase", "Neck"):
        assert _tracking(out, name) == TrackingState.NOT_TRACKED
        assert np.isnan(_joint(out, name)).all()
    # No hand landmarks: the left wrist is not seen (hand NOT_TRACKED), the right one is.
    assert out[LAYOUT.slice("kinect/hand_state/left")][0] == HandState.NOT_TRACKED
    assert out[LAYOUT.slice("kinect/hand_state/right")][0] == HandState.UNKNOWN


@pytest.mark.parametrize("gesture", list(Gesture))
def test_a_simulated_operators_landmarks_map_back_onto_its_skeleton(gesture):
    points = skeleton_points(PHI, BODY, gesture)
    frame, mapping = landmarks_for(points, gesture)
    out = kinect_channels(frame, mapping)
    for name in (*GEOMETRY_JOINTS, "HandTipLeft", "KneeRight", "FootLeft", "HandTipRight"):
        np.testing.assert_allclose(_joint(out, name), points[JOINT_INDEX[name]], atol=1e-9)
    for name in ("SpineBase", "SpineMid", "SpineShoulder", "Neck", "Head"):  # our rules
        assert np.linalg.norm(_joint(out, name) - points[JOINT_INDEX[name]]) < 0.05
        assert _tracking(out, name) == TrackingState.INFERRED
    assert _tracking(out, "ElbowLeft") == TrackingState.TRACKED
    assert _tracking(out, "HandLeft") == TrackingState.INFERRED
    assert _tracking(out, "HandTipLeft") == TrackingState.TRACKED
    closed = gesture in (Gesture.FIST, Gesture.THUMB_UP)
    left = out[LAYOUT.slice("kinect/hand_state/left")][0]
    assert left == (HandState.CLOSED if closed else HandState.OPEN)
    assert out[LAYOUT.slice("kinect/hand_state/right")][0] == HandState.OPEN


def _script():
    """(φ, gesture) per frame: relaxed, a fist held 1 s, a thumb-up, a spread, the arm moving."""
    rest = robot_to_human(np.asarray(BAXTER_NEUTRAL_Q_RAD))
    plan = [Gesture.NONE] * 10 + [Gesture.FIST] * 30 + [Gesture.THUMB_UP] * 10
    plan += [Gesture.SPREAD] * 20 + [Gesture.NONE] * 5
    s = np.linspace(0.0, 1.0, len(plan))[:, None]
    return [(rest + (PHI - rest) * si, g) for si, g in zip(s, plan, strict=True)]


def test_mapped_landmarks_decode_into_the_skeletons_arm_gesture_and_stiffness():
    from_landmarks, from_skeleton = KinectSkeleton(), KinectSkeleton()
    rose = False
    for phi, gesture in _script():
        points = skeleton_points(phi, BODY, gesture)
        frame, mapping = landmarks_for(points, gesture)
        a, fa = from_landmarks.decode(kinect_channels(frame, mapping))
        b, fb = from_skeleton.decode(from_skeleton.skeleton_action(points, gesture))
        a, b = a["left"], b["left"]
        assert fa == fb and a.tracked and b.tracked
        assert a.gesture is b.gesture and a.index == b.index
        np.testing.assert_allclose(a.phi, b.phi, atol=1e-9)
        np.testing.assert_allclose(a.stiffness, b.stiffness, rtol=1e-9, atol=1e-9)
        rose |= a.index > 2.0
    assert rose  # the fist raised the stiffness (001 Fig. 12), and spread brought it back
    assert from_landmarks.decode(kinect_channels(frame, mapping))[0]["left"].index == 1.0


def test_pose_without_hands_moves_the_arm_but_makes_no_gesture():
    points = skeleton_points(PHI, BODY, Gesture.FIST)
    frame, mapping = landmarks_for(points, Gesture.FIST, hands=())
    out = kinect_channels(frame, mapping)
    assert _tracking(out, "HandTipLeft") == TrackingState.NOT_TRACKED
    assert _tracking(out, "ThumbLeft") == TrackingState.INFERRED  # the pose's thumb knuckle
    assert out[LAYOUT.slice("kinect/hand_state/left")][0] == HandState.UNKNOWN
    kinect, reference = KinectSkeleton(), KinectSkeleton()
    for _ in range(10):
        state, faults = kinect.decode(out)
        ref, _ = reference.decode(reference.skeleton_action(points, Gesture.FIST))
    left = state["left"]
    assert left.tracked and left.gesture is Gesture.NONE and left.index == 1.0  # P held
    assert ref["left"].gesture is Gesture.FIST and ref["left"].index > 1.0
    np.testing.assert_allclose(left.phi, ref["left"].phi, atol=1e-9)
    assert "kinect/HandTipLeft/x" in faults  # reported, as a Kinect's lost hand tip would be


def test_low_visibility_is_not_tracked_and_the_interface_holds_it():
    points = skeleton_points(PHI, BODY)
    frame, mapping = landmarks_for(points)
    kinect = KinectSkeleton()
    for _ in range(5):
        held = kinect.decode(kinect_channels(frame, mapping))[0]["left"]
    vis = frame.visibility.copy()
    vis[POSE_INDEX["left_elbow"]] = 0.2  # occluded
    moved = skeleton_points(PHI + 0.3, BODY)
    occluded, _ = landmarks_for(moved)
    out = kinect_channels(LandmarkFrame(occluded.pose_m, vis, occluded.hands), mapping)
    assert _tracking(out, "ElbowLeft") == TrackingState.NOT_TRACKED
    state, faults = kinect.decode(out)
    assert not state["left"].tracked
    assert {"kinect/ElbowLeft/x", "kinect/tracking/ElbowLeft"} <= set(faults)
    np.testing.assert_array_equal(state["left"].phi, held.phi)  # held, not moved


def test_no_person_is_a_lost_body_and_a_dropout():
    out = kinect_channels(LandmarkFrame(None))
    assert (out[LAYOUT.slice("kinect/tracking")] == TrackingState.NOT_TRACKED).all()
    assert np.isnan(out[: 3 * len(JOINTS)]).all()
    assert out[LAYOUT.slice("kinect/hand_state/left")][0] == HandState.NOT_TRACKED
    state, faults = KinectSkeleton().decode(out)
    assert not state["left"].tracked and "kinect/tracking/ShoulderLeft" in faults
    assert np.isfinite(state["left"].q_rad).all()


def _hand_in_pixels(curled):
    wrist, hand = np.zeros(3), np.array([0.0, -0.08, 0.0])
    tip, thumb = hand + np.array([0.0, -0.09, 0.0]), np.array([0.07, -0.06, 0.0])
    if curled[1]:
        tip = hand + np.array([0.0, -0.01, -0.02])
    return _hand_landmarks(wrist, hand, tip, thumb, curled) / PIXEL_M


@pytest.mark.parametrize(
    ("curled", "expected"),
    [
        ((False, False, False, False), HandState.OPEN),
        ((True, True, True, True), HandState.CLOSED),
        ((False, False, True, True), HandState.LASSO),
        ((True, False, False, False), HandState.UNKNOWN),
        ((False, False, False, True), HandState.UNKNOWN),
    ],
)
def test_hand_state_from_the_fingers_straightness(curled, expected):
    hand = _hand_in_pixels(curled)
    mapping = PoseMapping()
    assert hand_state(hand, mapping) is expected
    # Independent of the image's scale and where the hand is in it.
    assert hand_state(0.37 * hand + np.array([100.0, -40.0, 7.0]), mapping) is expected


def test_bad_landmark_arrays_and_parameters_are_refused():
    with pytest.raises(ValueError, match=r"\(33, 3\)"):
        LandmarkFrame(np.zeros((32, 3)), np.ones(32))
    with pytest.raises(ValueError, match="visibility"):
        LandmarkFrame(np.zeros((33, 3)))
    with pytest.raises(KeyError, match="sides"):
        LandmarkFrame(None, hands={"middle": None})
    with pytest.raises(ValueError, match=r"\(21, 3\)"):
        LandmarkFrame(None, hands={"left": np.zeros((20, 3))})
    with pytest.raises(ValueError, match="visibility"):
        PoseMapping(tracked_visibility=0.4, inferred_visibility=0.5)
    with pytest.raises(ValueError, match="curled_ratio"):
        PoseMapping(curled_ratio=0.9)


def test_non_finite_landmarks_are_not_tracked():
    points = skeleton_points(PHI, BODY)
    frame, mapping = landmarks_for(points)
    pose = frame.pose_m.copy()
    pose[POSE_INDEX["left_wrist"], 1] = np.nan
    hands = dict(frame.hands, right=np.full((21, 3), np.inf))
    out = kinect_channels(LandmarkFrame(pose, frame.visibility, hands), mapping)
    assert _tracking(out, "WristLeft") == TrackingState.NOT_TRACKED
    assert _tracking(out, "HandTipLeft") == TrackingState.NOT_TRACKED  # placed at the wrist
    assert _tracking(out, "HandTipRight") == TrackingState.NOT_TRACKED
    assert out[LAYOUT.slice("kinect/hand_state/right")][0] == HandState.UNKNOWN
    assert np.isfinite(out[LAYOUT.slice("kinect/tracking")]).all()


def test_a_hand_collapsed_to_one_point_counts_as_not_found():
    # A degenerate tracker result: every hand landmark on one pixel (no size to scale by), and
    # a hand mirrored through its wrist (no positive scale fits the pose's knuckles).
    points = skeleton_points(PHI, BODY)
    frame, mapping = landmarks_for(points)
    without = LandmarkFrame(frame.pose_m, frame.visibility, dict(frame.hands, left=None))
    expected = kinect_channels(without, mapping)
    wrist = frame.hands["left"][HAND_INDEX["wrist"]]
    for hand in (np.tile(frame.hands["left"][0], (21, 1)), 2.0 * wrist - frame.hands["left"]):
        out = kinect_channels(
            LandmarkFrame(frame.pose_m, frame.visibility, dict(frame.hands, left=hand)), mapping
        )
        assert _tracking(out, "HandTipLeft") == TrackingState.NOT_TRACKED
        assert out[LAYOUT.slice("kinect/hand_state/left")][0] == HandState.UNKNOWN
        np.testing.assert_array_equal(out, expected)  # as if the left hand were not found


def test_a_landmark_recording_drives_shelf_bricks(tmp_path):
    frames, times = [], []
    for k, (phi, gesture) in enumerate(_script()):
        frame, mapping = landmarks_for(skeleton_points(phi, BODY, gesture), gesture)
        frames.append(frame)
        times.append(k / 30.0)
    csv = write_channels(tmp_path / "webcam.csv", kinect_recording(times, frames, mapping))
    env = gym.make("bimanual_gym/ShelfBricks-v0")
    recording = read_channels(csv, env.unwrapped.action_names)
    result = drive(env, RecordingSource(recording, period_s=env.unwrapped.dt), seed=0)
    # (This sweep happens to push the bricks the 8 cm: the episode may end before the script.)
    assert result.steps > 30 and not result.info["diverged"]
    assert not any(name.startswith("kinect/tracking/") for name in result.sensor_faults)
    # The env decoded what the skeleton itself decodes to, frame for frame.
    reference = KinectSkeleton(env.unwrapped.interface.config)
    for phi, gesture in _script()[: result.steps]:
        points = skeleton_points(phi, BODY, gesture)
        expected = reference.decode(reference.skeleton_action(points, gesture))[0]["left"]
    decoded = env.unwrapped.operator_state["left"]
    np.testing.assert_allclose(decoded.phi, expected.phi, atol=1e-9)
    assert decoded.index == expected.index and decoded.gesture is expected.gesture
    env.close()


def test_garbled_visibilities_count_as_not_seen():
    from bimanual_gym.inputs.mediapipe_pose import tracking_states

    visibility = np.array([np.nan, np.inf, -np.inf, 0.49, 0.5, 0.79, 0.8])
    states = tracking_states(visibility, PoseMapping())
    assert states.tolist() == [0, 0, 0, 0, 1, 1, 2]
