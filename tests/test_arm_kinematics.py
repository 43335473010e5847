"""Human arm kinematics: 000 eq. 1 by hand, the inverse kinematics and the IMU mounting."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.geometry import (
    IDENTITY_QUAT_WXYZ,
    axis_angle_to_quat,
    mat_to_quat,
    quat_angle,
    quat_conj,
    quat_mul,
    quat_to_mat,
    rot_y,
)
from bimanual_gym.interface.arm_kinematics import (
    SEGMENTS,
    Anthropometry,
    ImuMounting,
    arm_segments_from_hand,
    calibrate_mounting,
    hand_pose,
)

ANTHRO = Anthropometry()
I4 = IDENTITY_QUAT_WXYZ


def _random_quat(rng: np.random.Generator) -> np.ndarray:
    q = rng.standard_normal(4)
    return q / np.linalg.norm(q)


def _same_rotation(a_wxyz: np.ndarray, b_wxyz: np.ndarray, atol: float) -> bool:
    # Matrices, not quat_angle: arccos near 1 resolves angles only to ~3e-8 rad.
    return np.allclose(quat_to_mat(a_wxyz), quat_to_mat(b_wxyz), rtol=0.0, atol=atol)


def _elbow(shoulder: np.ndarray, upper_quat: np.ndarray) -> np.ndarray:
    return shoulder + ANTHRO.upper_arm_m * quat_to_mat(upper_quat)[:, 0]


def _reachable_targets(rng: np.random.Generator, side: str, n: int):
    """Hand poses whose wrist lies in front of the shoulder, within reach."""
    shoulder = ANTHRO.shoulder_pos(side)
    lu, lf = ANTHRO.upper_arm_m, ANTHRO.forearm_m
    for _ in range(n):
        direction = rng.standard_normal(3)
        direction[0] = abs(direction[0]) + 0.3
        direction /= np.linalg.norm(direction)
        dist = rng.uniform(abs(lu - lf) + 0.05, 0.99 * (lu + lf))
        wrist = shoulder + dist * direction
        hand_quat = _random_quat(rng)
        hand_pos = wrist + ANTHRO.hand_m * quat_to_mat(hand_quat)[:, 0]
        yield hand_pos, hand_quat, shoulder


# --- Anthropometry -------------------------------------------------------------------------


def test_shoulders_symmetric_about_xz_plane() -> None:
    left, right = ANTHRO.shoulder_pos("left"), ANTHRO.shoulder_pos("right")
    np.testing.assert_allclose(left, [0.0, 0.19, 0.35])
    np.testing.assert_allclose(right, [0.0, -0.19, 0.35])
    assert ANTHRO.reach_m == pytest.approx(0.30 + 0.27 + 0.09)


def test_unknown_side_lists_valid_names() -> None:
    with pytest.raises(ValueError, match="left, right"):
        ANTHRO.shoulder_pos("middle")


@pytest.mark.parametrize("field", ["upper_arm_m", "forearm_m", "hand_m", "shoulder_width_m"])
@pytest.mark.parametrize("value", [0.0, -0.1, math.nan])
def test_anthropometry_rejects_bad_lengths(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        Anthropometry(**{field: value})


# --- 000 eq. 1 -----------------------------------------------------------------------------


def test_eq1_all_identity_points_forward() -> None:
    shoulder = ANTHRO.shoulder_pos("right")
    pos, quat = hand_pose(shoulder, I4, I4, I4, ANTHRO)
    np.testing.assert_allclose(pos, shoulder + np.array([0.66, 0.0, 0.0]), atol=1e-15)
    np.testing.assert_allclose(quat, I4)


def test_eq1_arm_hanging_down() -> None:
    # R_y(+90°) maps x to (cos 90°, 0, -sin 90°) = -z.
    down = mat_to_quat(rot_y(math.pi / 2))
    shoulder = ANTHRO.shoulder_pos("left")
    pos, _ = hand_pose(shoulder, down, down, down, ANTHRO)
    np.testing.assert_allclose(pos, shoulder - [0.0, 0.0, ANTHRO.reach_m], atol=1e-12)


def test_eq1_elbow_at_right_angle() -> None:
    # Upper arm hanging, forearm and hand forward: hand at [l_f + l_h, 0, -l_u] from the shoulder.
    down = mat_to_quat(rot_y(math.pi / 2))
    shoulder = ANTHRO.shoulder_pos("left")
    pos, _ = hand_pose(shoulder, down, I4, I4, ANTHRO)
    np.testing.assert_allclose(pos, shoulder + np.array([0.27 + 0.09, 0.0, -0.30]), atol=1e-12)


def test_eq1_matches_rotation_matrices_for_random_and_unnormalised_quats() -> None:
    rng = np.random.default_rng(0)
    shoulder = ANTHRO.shoulder_pos("right")
    for _ in range(50):
        qu, qf, qh = (_random_quat(rng) for _ in range(3))
        expected = shoulder + sum(
            quat_to_mat(q)[:, 0] * length
            for q, length in ((qu, ANTHRO.upper_arm_m), (qf, ANTHRO.forearm_m), (qh, ANTHRO.hand_m))
        )
        pos, quat = hand_pose(shoulder, 1.3 * qu, 0.7 * qf, 2.0 * qh, ANTHRO)
        np.testing.assert_allclose(pos, expected, atol=1e-12)
        np.testing.assert_allclose(quat, qh, atol=1e-12)


# --- inverse kinematics --------------------------------------------------------------------


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_round_trip_reachable(side: str) -> None:
    rng = np.random.default_rng(1)
    for hand_pos, hand_quat, shoulder in _reachable_targets(rng, side, 200):
        swivel = rng.uniform(-0.5, 0.5)
        segs = arm_segments_from_hand(hand_pos, hand_quat, shoulder, ANTHRO, side, swivel)
        pos, quat = hand_pose(shoulder, *segs, ANTHRO)
        np.testing.assert_allclose(pos, hand_pos, atol=1e-9)
        assert _same_rotation(quat, hand_quat, 1e-9)


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_frames_are_rotations_sharing_the_elbow_axis(side: str) -> None:
    rng = np.random.default_rng(2)
    for hand_pos, hand_quat, shoulder in _reachable_targets(rng, side, 100):
        qu, qf, _ = arm_segments_from_hand(hand_pos, hand_quat, shoulder, ANTHRO, side)
        R_u, R_f = quat_to_mat(qu), quat_to_mat(qf)
        for R in (R_u, R_f):
            np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
            assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R_u[:, 1], R_f[:, 1], atol=1e-12)
        # Positive rotation about the shared y axis flexes the elbow.
        assert np.dot(np.cross(R_u[:, 0], R_f[:, 0]), R_u[:, 1]) > 0.0


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_default_elbow_is_down_and_outward(side: str) -> None:
    sign = 1.0 if side == "left" else -1.0
    shoulder = ANTHRO.shoulder_pos(side)
    wrist = shoulder + np.array([0.35, 0.0, -0.15])
    hand_pos = wrist + np.array([ANTHRO.hand_m, 0.0, 0.0])
    qu, _, _ = arm_segments_from_hand(hand_pos, I4, shoulder, ANTHRO, side)
    offset = _elbow(shoulder, qu) - 0.5 * (shoulder + wrist)
    assert offset[2] < 0.0
    assert sign * offset[1] > 0.0


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_positive_swivel_lifts_elbow_outward(side: str) -> None:
    sign = 1.0 if side == "left" else -1.0
    shoulder = ANTHRO.shoulder_pos(side)
    hand_pos = shoulder + np.array([0.45, 0.0, -0.1])
    q0, _, _ = arm_segments_from_hand(hand_pos, I4, shoulder, ANTHRO, side, 0.0)
    q1, _, _ = arm_segments_from_hand(hand_pos, I4, shoulder, ANTHRO, side, 0.4)
    move = _elbow(shoulder, q1) - _elbow(shoulder, q0)
    assert sign * move[1] > 0.0 and move[2] > 0.0


def test_ik_mirror_symmetric() -> None:
    rng = np.random.default_rng(3)
    mirror = np.diag([1.0, -1.0, 1.0])
    for hand_pos, _, shoulder in _reachable_targets(rng, "left", 20):
        qu_l, _, _ = arm_segments_from_hand(hand_pos, I4, shoulder, ANTHRO, "left", 0.3)
        qu_r, _, _ = arm_segments_from_hand(
            mirror @ hand_pos, I4, mirror @ shoulder, ANTHRO, "right", 0.3
        )
        np.testing.assert_allclose(
            mirror @ _elbow(shoulder, qu_l), _elbow(mirror @ shoulder, qu_r), atol=1e-12
        )


@pytest.mark.parametrize("side", ["left", "right"])
def test_ik_frames_continuous_across_the_front(side: str) -> None:
    shoulder = ANTHRO.shoulder_pos(side)
    hand_quat = mat_to_quat(rot_y(math.pi / 4))
    for z in (0.05, 0.25, 0.5):
        prev = None
        # 2 mm steps over ±0.3 m about the shoulder: within reach (the elbow angle changes fast
        # only near full extension), from across the midline to outside the shoulder.
        for y in shoulder[1] + np.linspace(-0.3, 0.3, 301):
            segs = arm_segments_from_hand(np.array([0.4, y, z]), hand_quat, shoulder, ANTHRO, side)
            if prev is not None:
                for a, b in zip(segs[:2], prev[:2], strict=True):
                    assert quat_angle(a, b) < 0.03  # a flip would be ~π
            prev = segs


def test_ik_out_of_reach_clips_along_shoulder_wrist_direction() -> None:
    shoulder = ANTHRO.shoulder_pos("right")
    direction = np.array([1.0, -0.3, -0.2]) / np.linalg.norm([1.0, -0.3, -0.2])
    wrist_target = shoulder + 2.0 * direction
    hand_quat = mat_to_quat(rot_y(0.3))
    hand_offset = ANTHRO.hand_m * quat_to_mat(hand_quat)[:, 0]
    segs = arm_segments_from_hand(wrist_target + hand_offset, hand_quat, shoulder, ANTHRO, "right")
    pos, quat = hand_pose(shoulder, *segs, ANTHRO)
    expected_wrist = shoulder + 0.999 * (ANTHRO.upper_arm_m + ANTHRO.forearm_m) * direction
    np.testing.assert_allclose(pos, expected_wrist + hand_offset, atol=1e-9)
    assert _same_rotation(quat, hand_quat, 1e-9)


def test_ik_target_at_the_shoulder_stays_finite() -> None:
    shoulder = ANTHRO.shoulder_pos("left")
    hand_pos = shoulder + np.array([ANTHRO.hand_m, 0.0, 0.0])
    segs = arm_segments_from_hand(hand_pos, I4, shoulder, ANTHRO, "left")
    assert all(np.all(np.isfinite(q)) for q in segs)


def test_ik_unknown_side() -> None:
    with pytest.raises(ValueError, match="valid sides"):
        arm_segments_from_hand(np.zeros(3), I4, np.zeros(3), ANTHRO, "up")


# --- IMU mounting --------------------------------------------------------------------------


def test_calibrate_mounting_recovers_random_offsets() -> None:
    rng = np.random.default_rng(4)
    mounts = {s: _random_quat(rng) for s in SEGMENTS}
    # R_sensor = R_segment · R_mount, the inverse of ImuMounting.segment_quat.
    reference = {s: _random_quat(rng) for s in SEGMENTS}
    readings = {s: quat_mul(reference[s], mounts[s]) for s in SEGMENTS}
    mounting = calibrate_mounting(readings, reference)
    for s in SEGMENTS:
        assert _same_rotation(mounting.mount_quat_wxyz(s), mounts[s], 1e-9)
        # Any later pose is recovered from its reading.
        segment = _random_quat(rng)
        got = mounting.segment_quat(quat_mul(segment, mounts[s]), s)
        assert _same_rotation(got, segment, 1e-9)


def test_two_reference_poses_recover_each_imu_heading_and_mount() -> None:
    """Every armband's gravity-aligned frame has its own heading ψ (a Myo's): one pose cannot
    tell ψ from the mount, two poses a horizontal turn apart can."""
    rng = np.random.default_rng(8)
    headings = {s: rng.uniform(-math.pi, math.pi) for s in SEGMENTS}
    mounts = {s: _random_quat(rng) for s in SEGMENTS}

    def heading(psi):
        return axis_angle_to_quat([0.0, 0.0, 1.0], psi)

    def reading(segment_quat, s):  # the inverse of ImuMounting.segment_quat
        return quat_mul(quat_conj(heading(headings[s])), quat_mul(segment_quat, mounts[s]))

    forward = {s: I4 for s in SEGMENTS}  # arms stretched forward: every x axis along +x
    down = {s: axis_angle_to_quat([0.0, 1.0, 0.0], math.pi / 2) for s in SEGMENTS}  # hanging
    sensors_forward = {s: reading(forward[s], s) for s in SEGMENTS}
    sensors_down = {s: reading(down[s], s) for s in SEGMENTS}
    mounting = calibrate_mounting(sensors_forward, forward, (sensors_down, down))
    one_pose = calibrate_mounting(sensors_forward, forward)
    for s in SEGMENTS:
        psi = getattr(mounting, f"{s}_heading_rad")
        assert abs(math.remainder(psi - headings[s], 2 * math.pi)) < 1e-9
        assert _same_rotation(mounting.mount_quat_wxyz(s), mounts[s], 1e-9)
        segment = _random_quat(rng)
        assert _same_rotation(mounting.segment_quat(reading(segment, s), s), segment, 1e-9)
        # One pose fits it exactly but puts other poses wrong by up to the heading.
        assert _same_rotation(one_pose.segment_quat(sensors_forward[s], s), I4, 1e-9)
    assert (
        max(quat_angle(one_pose.segment_quat(reading(down[s], s), s), down[s]) for s in SEGMENTS)
        > 0.3
    )

    # A turn about the vertical between the poses leaves ψ unobservable.
    side = {s: axis_angle_to_quat([0.0, 0.0, 1.0], math.pi / 2) for s in SEGMENTS}
    with pytest.raises(ValueError, match="heading is not observable"):
        calibrate_mounting(
            sensors_forward, forward, ({s: reading(side[s], s) for s in SEGMENTS}, side)
        )
    # Near a half turn (arms overhead, then hanging down) ψ and ψ + π fit alike: refused.
    overhead = {s: axis_angle_to_quat([0.0, 1.0, 0.0], -math.pi / 2 + 0.1) for s in SEGMENTS}
    sensors_overhead = {s: reading(overhead[s], s) for s in SEGMENTS}
    with pytest.raises(ValueError, match="half turn"):
        calibrate_mounting(sensors_overhead, overhead, (sensors_down, down))
    # Readings of another pose than the stated one are refused.
    with pytest.raises(ValueError, match="not the stated poses"):
        calibrate_mounting(sensors_forward, forward, (sensors_forward, down))


def test_segment_quat_formula_with_world_alignment() -> None:
    rng = np.random.default_rng(5)
    align, mount, sensor = (_random_quat(rng) for _ in range(3))
    mounting = ImuMounting(forearm_mount_quat_wxyz=tuple(mount), world_align_quat_wxyz=tuple(align))
    expected = quat_to_mat(align) @ quat_to_mat(sensor) @ quat_to_mat(mount).T
    np.testing.assert_allclose(
        quat_to_mat(mounting.segment_quat(sensor, "forearm")), expected, atol=1e-12
    )
    # Identity mounting passes the reading through.
    assert _same_rotation(ImuMounting().segment_quat(sensor, "hand"), sensor, 1e-12)


def test_mounting_bad_inputs() -> None:
    with pytest.raises(ValueError, match="upper_arm, forearm, hand"):
        ImuMounting().segment_quat(I4, "finger")
    with pytest.raises(ValueError, match="unit quaternion"):
        ImuMounting(hand_mount_quat_wxyz=(2.0, 0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match="lack segment 'hand'"):
        calibrate_mounting({"upper_arm": I4, "forearm": I4}, {s: I4 for s in SEGMENTS})


@pytest.mark.parametrize("seed", range(5))
def test_readings_in_xyzw_order_are_named_in_the_two_pose_calibration(seed: int) -> None:
    """A stream in xyzw order read as wxyz put the hands 82-98 cm off (issue 12); the two poses'
    turn gives it away (in 200 of 200 random subjects in a trial), and the error says so."""
    rng = np.random.default_rng(seed)
    headings = {s: rng.uniform(-math.pi, math.pi) for s in SEGMENTS}
    mounts = {s: _random_quat(rng) for s in SEGMENTS}

    def reading(segment_quat, s):
        heading = axis_angle_to_quat([0.0, 0.0, 1.0], headings[s])
        return quat_mul(quat_conj(heading), quat_mul(segment_quat, mounts[s]))

    forward = {s: I4 for s in SEGMENTS}
    down = {s: axis_angle_to_quat([0.0, 1.0, 0.0], math.pi / 2) for s in SEGMENTS}
    as_xyzw = {  # what an xyzw stream's columns hold
        name: {s: reading(pose[s], s)[[1, 2, 3, 0]] for s in SEGMENTS}
        for name, pose in (("forward", forward), ("down", down))
    }
    with pytest.raises(ValueError, match=r"read as xyzw .*q_wxyz = q_xyzw\[\[3, 0, 1, 2\]\]"):
        calibrate_mounting(as_xyzw["forward"], forward, (as_xyzw["down"], down))
    reordered = {k: {s: q[[3, 0, 1, 2]] for s, q in v.items()} for k, v in as_xyzw.items()}
    mounting = calibrate_mounting(reordered["forward"], forward, (reordered["down"], down))
    for s in SEGMENTS:
        assert _same_rotation(mounting.mount_quat_wxyz(s), mounts[s], 1e-9)
