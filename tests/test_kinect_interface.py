"""001's Kinect interface: the geometry vector method against hand-computed poses and its own
inverse, the D-H Jacobian against finite differences, postural and gesture stiffness, the joint
mapping, and bad input (NaN, not tracked, a second person, degenerate planes)."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bimanual_gym.interface.kinect import (
    JOINTS,
    Anthropometry,
    Gesture,
    GestureRule,
    HandState,
    KinectConfig,
    KinectSkeleton,
    StiffnessConfig,
    TrackingState,
    skeleton_points,
)
from bimanual_gym.interface.kinect.geometry import arm_angles, base_frame
from bimanual_gym.interface.kinect.human_arm import (
    SegmentLengths,
    forward_kinematics,
    jacobian_tool,
)
from bimanual_gym.interface.kinect.interface import position_channels
from bimanual_gym.interface.kinect.mapping import MAPPING_B_RAD, human_to_robot, robot_to_human
from bimanual_gym.interface.kinect.skeleton import JOINT_INDEX, kinect_layout
from bimanual_gym.interface.kinect.stiffness import (
    INITIAL_JOINT_STIFFNESS,
    postural_stiffness,
    recognise_gesture,
    step_index,
)
from bimanual_gym.robots.baxter import BAXTER, BAXTER_JOINT_RANGES_RAD

BODY = Anthropometry()
ARM = ("ShoulderLeft", "ElbowLeft", "WristLeft", "HandLeft", "ThumbLeft")
# A posture inside every angle's range: arm forward-left and down, elbow bent, wrist straight.
PHI = np.array([2.0, 1.2, 2.5, 1.4, 0.6, math.pi, 0.1])


def _angles(points: np.ndarray):
    frame = base_frame(*(points[JOINT_INDEX[j]] for j in ("HipRight", "HipLeft", "ShoulderLeft")))
    return arm_angles(frame, *(points[JOINT_INDEX[j]] for j in ARM))


def _hand(points: np.ndarray):
    return (points[JOINT_INDEX[j]] for j in ("WristLeft", "HandLeft", "HandTipLeft", "ThumbLeft"))


def test_layout_names_every_kinect_joint_and_hand_state():
    layout = kinect_layout()
    assert len(JOINTS) == 25 and layout.size == 25 * 3 + 25 + 2
    assert "kinect/HandTipLeft/z" in layout.names and "kinect/tracking/ThumbLeft" in layout.names
    assert layout.names[-2:] == ("kinect/hand_state/left", "kinect/hand_state/right")


def test_geometry_vector_method_inverts_the_skeleton_model():
    rng = np.random.default_rng(0)
    for _ in range(200):
        phi = np.array(
            [
                rng.uniform(0.9, 3.0),
                rng.uniform(0.4, 2.6),
                rng.uniform(0.3, 5.9),
                rng.uniform(0.4, 2.9),
                rng.uniform(-1.5, 3.0),
                rng.uniform(math.pi - 0.25, math.pi + 0.25),
                rng.uniform(0.2, 1.0),
            ]
        )
        body = Anthropometry(height_m=rng.uniform(1.5, 2.0), distance_m=rng.uniform(1.5, 3.5))
        angles = _angles(skeleton_points(phi, body))
        assert angles.valid.all()
        np.testing.assert_allclose(angles.phi, phi, atol=1e-9)


def test_fig5_straight_horizontal_arm_maps_to_baxter_zero_pitch_and_elbow():
    """001 Fig. 5: upper and lower arm in a line and horizontal (here: to the operator's left)."""
    points = skeleton_points(
        np.array([math.pi, math.pi / 2, 1.0, math.pi, 0.5, math.pi, 0.0]), BODY
    )
    angles = _angles(points)
    assert angles.phi[0] == pytest.approx(math.pi, abs=1e-9)  # pointing left: yaw's supplement π
    assert angles.phi[1] == pytest.approx(math.pi / 2, abs=1e-9)
    assert angles.phi[3] == pytest.approx(math.pi, abs=1e-6)
    # Shoulder-elbow-wrist collinear: plane CDE does not exist (001 §2), φ3 and φ5 undefined.
    assert not angles.valid[2] and not angles.valid[4]
    q = human_to_robot(angles.phi)
    assert q[0] == pytest.approx(math.pi - 2.46) and q[1] == pytest.approx(0.0, abs=1e-9)
    assert q[3] == pytest.approx(0.0, abs=1e-6)


def test_arm_pointing_forward_and_hanging_down():
    forward = _angles(
        skeleton_points(np.array([math.pi / 2, math.pi / 2, 1, 1.5, 0.5, 3.1, 0]), BODY)
    )
    assert forward.phi[0] == pytest.approx(math.pi / 2, abs=1e-9)
    # φ2 from DC: hanging down is 0 and maps to Baxter's s1 = π/2, its arm down (clipped).
    down = _angles(skeleton_points(np.array([2.0, 0.02, 1.0, 1.5, 0.5, 3.1, 0.0]), BODY))
    assert down.phi[1] == pytest.approx(0.02, abs=1e-9)
    assert not down.valid[0]  # the upper arm vertical: planes COD and xOy undefined
    assert human_to_robot(down.phi)[1] == BAXTER_JOINT_RANGES_RAD[1][1]


def test_mapping_is_eq_15_within_baxter_limits():
    phi = np.array([2.0, 1.0, 2.5, 1.5, 0.5, 3.0, 0.2])
    expected = [2.0 - 2.46, -1.0 + math.pi / 2, 2.5 - math.pi, -1.5 + math.pi, 0.5 - 0.89, 0.0, 0.2]
    expected[5] = 3.0 - math.pi
    np.testing.assert_allclose(human_to_robot(phi), expected, atol=1e-12)
    np.testing.assert_allclose(robot_to_human(human_to_robot(phi)), phi, atol=1e-12)
    assert MAPPING_B_RAD[0] == -2.46 and MAPPING_B_RAD[4] == -0.89
    wild = human_to_robot(np.full(7, 10.0))
    assert all(lo <= v <= hi for v, (lo, hi) in zip(wild, BAXTER_JOINT_RANGES_RAD, strict=True))


def test_baxter_joint_ranges_are_the_mjcf_ones():
    model = mujoco.MjModel.from_xml_path(str(BAXTER.xml_path))
    for j, (lo, hi) in zip(BAXTER.joints, BAXTER_JOINT_RANGES_RAD, strict=True):
        np.testing.assert_allclose(model.joint(f"left/{j}").range, (lo, hi))


def test_dh_jacobian_is_the_tool_frame_derivative_of_forward_kinematics():
    lengths = SegmentLengths(0.31, 0.26, 0.08)
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(-math.pi, math.pi, 7)
        jac = jacobian_tool(q, lengths)
        t0 = forward_kinematics(q, lengths)
        r0 = t0[:3, :3]
        eps = 1e-7
        for i in range(7):
            dq = np.zeros(7)
            dq[i] = eps
            t1 = forward_kinematics(q + dq, lengths)
            v = r0.T @ (t1[:3, 3] - t0[:3, 3]) / eps  # linear velocity, tool frame
            skew = r0.T @ (t1[:3, :3] - r0) / eps  # r0^T dR = [w]x, tool frame
            w = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
            np.testing.assert_allclose(jac[:3, i], v, atol=1e-5)
            np.testing.assert_allclose(jac[3:, i], w, atol=1e-5)


def test_dh_model_lengths_enter_forward_kinematics():
    """Table 1 at zero angles: the hand sits d3 + d5 + l7 from the shoulder (a straight chain)."""
    lengths = SegmentLengths(0.3, 0.25, 0.08)
    q = np.array([0.0, math.pi / 2, -math.pi / 2, math.pi, math.pi / 2, -math.pi / 2, math.pi])
    reach = np.linalg.norm(forward_kinematics(q, lengths)[:3, 3])
    assert reach <= 0.3 + 0.25 + 0.08 + 1e-12


def test_postural_stiffness_is_symmetric_positive_scaled_by_the_index_and_clipped():
    lengths = SegmentLengths(0.31, 0.26, 0.08)
    config = StiffnessConfig()
    jac = jacobian_tool(PHI, lengths)
    k1, k3 = postural_stiffness(jac, 1.0, config), postural_stiffness(jac, 3.0, config)
    for k in (k1, k3):
        np.testing.assert_allclose(k, k.T, atol=1e-9)
        assert np.all(k[:3, 3:] == 0.0)
        w = np.linalg.eigvalsh(k[:3, :3])
        assert np.all(w >= config.translation_range[0] - 1e-9)
        assert np.all(w <= config.translation_range[1] + 1e-9)
    # Eigenvalues inside the range scale with P (eq. 2: λ = P ε).
    unclipped = StiffnessConfig(translation_range=(1e-9, 1e12), rotation_range=(1e-9, 1e12))
    a = postural_stiffness(jac, 1.0, unclipped)
    b = postural_stiffness(jac, 3.0, unclipped)
    np.testing.assert_allclose(b, 3.0 * a, rtol=1e-9)
    # Against eq. 2 written out (the damping μ = 1e-3 of the pseudo-inverse: within 0.2 %).
    pinv = np.linalg.pinv(jac)
    expected = unclipped.robot_scale * pinv.T @ np.diag(INITIAL_JOINT_STIFFNESS) @ pinv
    np.testing.assert_allclose(a[:3, :3], expected[:3, :3], rtol=2e-3)


@pytest.mark.parametrize("gesture", list(Gesture))
def test_each_gesture_is_recognised_from_its_hand(gesture):
    reported = HandState.CLOSED if gesture in (Gesture.FIST, Gesture.THUMB_UP) else HandState.OPEN
    rng = np.random.default_rng(2)
    for _ in range(20):
        phi = PHI + rng.uniform(-0.2, 0.2, 7)
        body = Anthropometry(height_m=rng.uniform(1.5, 2.0))
        points = skeleton_points(phi, body, gesture)
        for state in (reported, HandState.UNKNOWN, HandState.NOT_TRACKED):
            assert recognise_gesture(*_hand(points), state, GestureRule()) is gesture


def test_reported_hand_state_vetoes_a_contradicting_geometry():
    rule = GestureRule()
    fist = skeleton_points(PHI, BODY, Gesture.FIST)
    spread = skeleton_points(PHI, BODY, Gesture.SPREAD)
    assert recognise_gesture(*_hand(fist), HandState.OPEN, rule) is Gesture.NONE
    assert recognise_gesture(*_hand(spread), HandState.CLOSED, rule) is Gesture.NONE
    assert recognise_gesture(*_hand(spread), HandState.LASSO, rule) is Gesture.SPREAD


def test_index_rises_with_the_time_a_fist_is_held_holds_and_falls():
    c = StiffnessConfig()
    dt = 1.0 / 30.0
    p = 1.0
    for _ in range(30):  # one second of fist
        p = step_index(p, Gesture.FIST, dt, c)
    assert p == pytest.approx(1.0 + c.raise_rate_per_s)
    for g in (Gesture.THUMB_UP, Gesture.NONE):
        assert step_index(p, g, dt, c) == p
    for _ in range(300):
        p = step_index(p, Gesture.FIST, dt, c)
    assert p == c.max_index  # the threshold
    for _ in range(300):
        p = step_index(p, Gesture.SPREAD, dt, c)
    assert p == 1.0


def _frame(interface, phi, gesture=Gesture.NONE, body=BODY, shift=(0.0, 0.0, 0.0)):
    points = skeleton_points(phi, body, gesture) + np.asarray(shift)
    return interface.skeleton_action(points, gesture)


def test_decode_gives_the_mapped_joints_and_the_gesture_stiffness():
    kinect = KinectSkeleton(KinectConfig(smoothing_s=0.0))
    faults = ()
    for _ in range(60):  # 2 s of fist: P from 1 to 1 + 4 * (2 s - 2 frames to confirm)
        state, faults = kinect.decode(_frame(kinect, PHI, Gesture.FIST))
    left = state["left"]
    assert faults == ()
    np.testing.assert_allclose(left.phi, PHI, atol=1e-9)
    np.testing.assert_allclose(left.q_rad, human_to_robot(PHI), atol=1e-9)
    assert left.gesture is Gesture.FIST
    assert left.index == pytest.approx(1.0 + 4.0 * 58 / 30)
    np.testing.assert_allclose(left.joint_stiffness, left.index * np.array(INITIAL_JOINT_STIFFNESS))
    np.testing.assert_allclose(left.segments, BODY.segments.as_array(), rtol=1e-9)
    vector = kinect.state_vector(state)
    assert vector.shape == (kinect.state_layout.size,) and np.all(np.isfinite(vector))


def test_one_flickering_frame_is_no_gesture():
    kinect = KinectSkeleton()
    for gesture in (Gesture.NONE, Gesture.FIST, Gesture.NONE, Gesture.NONE):
        state, _ = kinect.decode(_frame(kinect, PHI, gesture))
    assert state["left"].index == 1.0 and state["left"].gesture is Gesture.NONE


def test_nan_and_untracked_joints_hold_and_are_flagged():
    kinect = KinectSkeleton(KinectConfig(smoothing_s=0.0))
    good, _ = kinect.decode(_frame(kinect, PHI))
    bad = _frame(kinect, PHI + 0.3)
    bad[kinect.layout.slice("kinect/ElbowLeft")] = np.nan
    state, faults = kinect.decode(bad)
    assert faults == (*(f"kinect/ElbowLeft/{a}" for a in "xyz"), "kinect/tracking/ElbowLeft")
    assert not state["left"].tracked
    np.testing.assert_array_equal(state["left"].q_rad, good["left"].q_rad)
    lost = _frame(kinect, PHI + 0.3)
    lost[kinect.layout.slice("kinect/tracking")] = float(TrackingState.NOT_TRACKED)
    state, faults = kinect.decode(lost)
    assert len(faults) == 7 * 4 and "kinect/tracking/HipLeft" in faults
    np.testing.assert_array_equal(state["left"].q_rad, good["left"].q_rad)
    # Inferred joints are used.
    inferred = _frame(kinect, PHI + 0.1)
    inferred[kinect.layout.slice("kinect/tracking")] = float(TrackingState.INFERRED)
    state, faults = kinect.decode(inferred)
    assert faults == () and state["left"].tracked


JUMP = position_channels(("HipRight", "HipLeft", "ShoulderLeft"))


def test_a_second_person_is_held_until_steady_then_relocked():
    config = KinectConfig(smoothing_s=0.0)
    kinect = KinectSkeleton(config)
    for _ in range(5):
        good, _ = kinect.decode(_frame(kinect, PHI))
    other = Anthropometry(height_m=1.2)  # a child, 1 m to the side: arms 31 % shorter
    for _ in range(40):
        state, faults = kinect.decode(_frame(kinect, PHI + 0.4, body=other, shift=(1.0, 0, 0)))
        assert faults == JUMP
        np.testing.assert_array_equal(state["left"].q_rad, good["left"].q_rad)
    # The operator again, but 40 cm away (they stepped aside): held, then accepted once steady.
    results = [kinect.decode(_frame(kinect, PHI + 0.2, shift=(0.4, 0, 0)))[1] for _ in range(20)]
    assert results[0] == JUMP
    assert results[-1] == ()
    assert sum(r == JUMP for r in results) == config.relock_frames


def test_degenerate_planes_hold_their_angles():
    kinect = KinectSkeleton(KinectConfig(smoothing_s=0.0))
    state, _ = kinect.decode(_frame(kinect, PHI))
    straight = PHI.copy()
    straight[3] = math.pi  # the elbow straight: plane CDE does not exist
    state2, faults = kinect.decode(_frame(kinect, straight))
    assert {f"kinect/{j}/x" for j in ("ShoulderLeft", "ElbowLeft", "WristLeft")} <= set(faults)
    assert "kinect/ThumbLeft/x" in faults  # φ5's plane DEH is measured from plane CDE
    assert state2["left"].phi[2] == state["left"].phi[2]
    assert state2["left"].phi[4] == state["left"].phi[4]
    assert state2["left"].phi[3] == pytest.approx(math.pi, abs=1e-6)


def test_thumb_up_holds_the_wrist_angles():
    kinect = KinectSkeleton(KinectConfig(smoothing_s=0.0))
    before, _ = kinect.decode(_frame(kinect, PHI))
    moved = PHI.copy()
    moved[4] += 0.3
    state, _ = kinect.decode(_frame(kinect, moved, Gesture.THUMB_UP))
    np.testing.assert_array_equal(state["left"].phi[4:], before["left"].phi[4:])


def test_any_garbage_decodes_finite_without_raising():
    kinect = KinectSkeleton()
    rng = np.random.default_rng(3)
    space = kinect.layout.space()
    space.seed(4)
    for k in range(300):
        a = space.sample() if k % 3 else rng.normal(0.0, 1e6, kinect.layout.size)
        if k % 7 == 0:
            a[rng.integers(0, a.size, 10)] = np.nan
        if k % 11 == 0:
            a[:] = 0.0  # every joint at the camera's origin
        state, faults = kinect.decode(a)
        assert np.all(np.isfinite(kinect.state_vector(state)))
        assert set(faults) <= set(kinect.layout.names)  # faults are channel names
    with pytest.raises(ValueError, match="shape"):
        kinect.decode(np.zeros(3))


def test_task_space_commands_round_trip_through_the_skeleton():
    """channels_for (IK → eq. 14-15 inverted → skeleton) then decoding gives the commanded
    pose back, where the joints lie inside the geometry vector method's ranges."""
    import gymnasium as gym

    from bimanual_gym.envs.shelf_bricks import LEFT_Q_START
    from bimanual_gym.interface.operator_command import ArmCommand

    config = KinectConfig(smoothing_s=0.0, rest_q=LEFT_Q_START)
    env = gym.make("bimanual_gym/ShelfBricks-v0", kinect=config).unwrapped
    env.reset(seed=0)
    env.step(env.home_action())
    home = env.interface.operator_command(env)["left"]
    meant = ArmCommand(home.pos + np.array([0.03, -0.02, 0.02]), home.quat_wxyz, {"gesture": 1.0})
    for _ in range(3):  # a gesture counts after three frames
        env.step(env.interface.channels_for(env, {"left": meant}))
    got = env.interface.operator_command(env)["left"]
    np.testing.assert_allclose(got.pos, meant.pos, atol=1e-6)
    assert (
        min(
            np.linalg.norm(got.quat_wxyz - meant.quat_wxyz),
            np.linalg.norm(got.quat_wxyz + meant.quat_wxyz),
        )
        < 1e-6
    )
    assert got.controls["gesture"] == 1.0
