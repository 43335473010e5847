"""Rotations and poses (bimanual_gym.geometry): random-rotation properties, hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.geometry import (
    IDENTITY_QUAT_WXYZ,
    adjoint,
    axis_angle_to_quat,
    mat_to_quat,
    quat_angle,
    quat_conj,
    quat_dot_angle,
    quat_mul,
    quat_to_mat,
    quat_to_rotvec,
    quat_wxyz_to_rpy,
    quat_z_axis,
    rot_x,
    rot_y,
    rot_z,
    rotvec_between,
    rotvec_to_quat,
    rpy_to_quat_wxyz,
    skew,
    wrap_to_pi,
)

N_RANDOM = 50
ORIGIN = np.zeros(3)


def random_quats(seed: int, n: int = N_RANDOM) -> np.ndarray:
    """Uniform random unit quaternions (normalised Gaussian 4-vectors), both signs of w."""
    q = np.random.default_rng(seed).normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def random_poses(seed: int, n: int = N_RANDOM):
    rng = np.random.default_rng(seed)
    return [(quat_to_mat(q), rng.uniform(-2.0, 2.0, size=3)) for q in random_quats(seed + 1, n)]


def same_rotation(a: np.ndarray, b: np.ndarray, atol: float = 1e-12) -> bool:
    """q and -q are the same rotation."""
    return np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol)


# -- quaternion <-> matrix ---------------------------------------------------------------------


def test_quat_to_mat_is_a_rotation():
    for q in random_quats(0):
        R = quat_to_mat(q)
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0, abs=1e-12)


def test_quat_to_mat_hand_computed():
    # 90° about z (w = cos 45°, z = sin 45°): x -> y, y -> -x.
    h = np.sqrt(0.5)
    R = quat_to_mat([h, 0.0, 0.0, h])
    np.testing.assert_allclose(R @ [1, 0, 0], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(R @ [0, 1, 0], [-1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(quat_to_mat(IDENTITY_QUAT_WXYZ), np.eye(3))
    # 180° about x: (0, 1, 0, 0) -> diag(1, -1, -1).
    np.testing.assert_allclose(quat_to_mat([0.0, 1.0, 0.0, 0.0]), np.diag([1.0, -1.0, -1.0]))


@pytest.mark.parametrize(
    ("axis", "elementary"), [([1, 0, 0], rot_x), ([0, 1, 0], rot_y), ([0, 0, 1], rot_z)]
)
def test_axis_angle_matches_elementary_rotations(axis, elementary):
    for angle in np.linspace(-3.0, 3.0, 13):
        np.testing.assert_allclose(
            quat_to_mat(axis_angle_to_quat(axis, angle)), elementary(angle), atol=1e-12
        )


def test_axis_angle_to_quat_accepts_a_non_unit_axis():
    q = axis_angle_to_quat([0.0, 0.0, 2.0], np.pi / 2)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-12)
    np.testing.assert_allclose(quat_to_mat(q), rot_z(np.pi / 2), atol=1e-12)


def test_mat_to_quat_round_trip_up_to_sign():
    for q in random_quats(1):
        back = mat_to_quat(quat_to_mat(q))
        assert back[0] >= 0.0
        assert np.linalg.norm(back) == pytest.approx(1.0, abs=1e-12)
        assert same_rotation(back, q, atol=1e-10)


def test_mat_to_quat_near_180_degrees():
    # w ~ 0: the branch of the conversion that divides by the largest diagonal term.
    for axis in np.eye(3):
        q = axis_angle_to_quat(axis, np.pi - 1e-9)
        assert same_rotation(mat_to_quat(quat_to_mat(q)), q, atol=1e-8)


# -- products ----------------------------------------------------------------------------------


def test_quat_mul_matches_matrix_product():
    qs = random_quats(2)
    for a, b in zip(qs[::2], qs[1::2], strict=True):
        np.testing.assert_allclose(
            quat_to_mat(quat_mul(a, b)), quat_to_mat(a) @ quat_to_mat(b), atol=1e-12
        )


def test_quat_mul_hand_computed_order():
    # "rotate by b, then by a": b = 90° about z, a = 90° about x; x -> y -> z.
    a = axis_angle_to_quat([1, 0, 0], np.pi / 2)
    b = axis_angle_to_quat([0, 0, 1], np.pi / 2)
    np.testing.assert_allclose(quat_to_mat(quat_mul(a, b)) @ [1, 0, 0], [0, 0, 1], atol=1e-15)
    # The other order sends x -> y (a leaves x alone, then b).
    np.testing.assert_allclose(quat_to_mat(quat_mul(b, a)) @ [1, 0, 0], [0, 1, 0], atol=1e-15)


def test_conjugate_is_the_inverse():
    for q in random_quats(3):
        assert same_rotation(quat_mul(q, quat_conj(q)), IDENTITY_QUAT_WXYZ)
        np.testing.assert_allclose(quat_to_mat(quat_conj(q)), quat_to_mat(q).T, atol=1e-12)


# -- rotation vectors, angles ------------------------------------------------------------------


def test_rotvec_round_trip():
    rng = np.random.default_rng(4)
    for _ in range(N_RANDOM):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        rotvec = axis * rng.uniform(1e-6, np.pi - 1e-6)
        np.testing.assert_allclose(quat_to_rotvec(rotvec_to_quat(rotvec)), rotvec, atol=1e-10)


def test_rotvec_takes_the_short_way_for_negative_w():
    for q in random_quats(5):
        r_pos, r_neg = quat_to_rotvec(q), quat_to_rotvec(-q)
        np.testing.assert_allclose(r_pos, r_neg, atol=1e-10)
        assert np.linalg.norm(r_pos) <= np.pi + 1e-12
        assert same_rotation(rotvec_to_quat(r_pos), q, atol=1e-10)


def test_rotvec_hand_computed():
    np.testing.assert_array_equal(rotvec_to_quat(np.zeros(3)), IDENTITY_QUAT_WXYZ)
    np.testing.assert_allclose(
        quat_to_mat(rotvec_to_quat([0.0, 0.0, np.pi / 2])), rot_z(np.pi / 2), atol=1e-15
    )
    h = np.sqrt(0.5)
    np.testing.assert_allclose(quat_to_rotvec([h, h, 0.0, 0.0]), [np.pi / 2, 0, 0], atol=1e-12)


def test_quat_angle_of_a_known_relative_rotation():
    rng = np.random.default_rng(6)
    for q in random_quats(7):
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        angle = rng.uniform(0.0, np.pi)
        p = quat_mul(q, axis_angle_to_quat(axis, angle))
        assert quat_angle(q, p) == pytest.approx(angle, abs=1e-6)
        assert quat_angle(p, q) == pytest.approx(angle, abs=1e-6)
        assert quat_angle(q, -p) == pytest.approx(angle, abs=1e-6)  # sign-blind
        # Independent: the angle of R_q^T R_p from its trace.
        R = quat_to_mat(q).T @ quat_to_mat(p)
        from_trace = np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))
        assert quat_angle(q, p) == pytest.approx(from_trace, abs=1e-6)


def test_quat_angle_zero_for_equal_quats():
    for q in random_quats(8, 5):
        assert quat_angle(q, q) == pytest.approx(0.0, abs=1e-7)


# -- skew, adjoint -----------------------------------------------------------------------------


def test_skew_is_the_cross_product():
    rng = np.random.default_rng(9)
    for _ in range(N_RANDOM):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), atol=1e-14)
        np.testing.assert_array_equal(skew(a).T, -skew(a))


def test_adjoint_hand_computed_pure_rotation_about_an_offset_axis():
    # Frame b sits 1 m above a's origin (R = I, p = [0, 0, 1]) and the body spins at 1 rad/s
    # about b's x axis. The body point at a's origin is 1 m below that axis:
    # v = w x r = [1, 0, 0] x [0, 0, -1] = [0, 1, 0].
    twist_a = adjoint(np.eye(3), np.array([0.0, 0.0, 1.0])) @ [0, 0, 0, 1, 0, 0]
    np.testing.assert_allclose(twist_a, [0, 1, 0, 1, 0, 0], atol=1e-15)


def test_adjoint_hand_computed_pure_translation_in_a_rotated_frame():
    # b turned 90° about z: b's x axis is a's y axis; a pure translation along b's x
    # is a translation along a's y, wherever b is.
    twist_a = adjoint(rot_z(np.pi / 2), np.array([1.0, 2.0, 3.0])) @ [1, 0, 0, 0, 0, 0]
    np.testing.assert_allclose(twist_a, [0, 1, 0, 0, 0, 0], atol=1e-15)


def test_adjoint_matches_finite_difference_of_a_rigid_motion():
    """Move a body with twist [v_b; w_b] (in b at pose (R, p) in a) for ±dt and
    differentiate the body point that sits at a's origin: its velocity is v_a."""
    rng = np.random.default_rng(10)
    dt = 1e-5
    for R, p in random_poses(11, 20):
        v_b, w_b = rng.normal(size=3), rng.normal(size=3)
        w_a = R @ w_b
        origin_velocity = R @ v_b  # velocity of b's origin, expressed in a

        def point_at(t, x0=ORIGIN, p=p, w_a=w_a, c=origin_velocity):
            # Rigid motion: b's origin moves at c, the body turns at w_a about it (constant).
            turn = quat_to_mat(rotvec_to_quat(w_a * t))
            return p + c * t + turn @ (x0 - p)

        v_fd = (point_at(dt) - point_at(-dt)) / (2 * dt)
        twist_a = adjoint(R, p) @ np.concatenate([v_b, w_b])
        np.testing.assert_allclose(twist_a[:3], v_fd, atol=1e-7)
        np.testing.assert_allclose(twist_a[3:], w_a, atol=1e-12)


def compose(T1, T2):
    (R1, p1), (R2, p2) = T1, T2
    return R1 @ R2, R1 @ p2 + p1


def test_adjoint_of_a_composition_is_the_product():
    poses = random_poses(12)
    for T1, T2 in zip(poses[::2], poses[1::2], strict=True):
        np.testing.assert_allclose(
            adjoint(*compose(T1, T2)), adjoint(*T1) @ adjoint(*T2), atol=1e-12
        )


def test_adjoint_inverse_is_the_adjoint_of_the_inverse_pose():
    for R, p in random_poses(13):
        inverse_pose = (R.T, -R.T @ p)
        np.testing.assert_allclose(np.linalg.inv(adjoint(R, p)), adjoint(*inverse_pose), atol=1e-10)
        np.testing.assert_allclose(adjoint(R, p) @ adjoint(*inverse_pose), np.eye(6), atol=1e-12)


def test_adjoint_of_identity_pose_is_identity():
    np.testing.assert_array_equal(adjoint(np.eye(3), np.zeros(3)), np.eye(6))


def test_rotvec_between_is_the_short_world_frame_turn() -> None:
    start = axis_angle_to_quat([1.0, 0.0, 0.0], 0.4)
    turn = axis_angle_to_quat([0.0, 0.0, 1.0], 0.3)
    end = quat_mul(turn, start)  # turned 0.3 rad about world z
    np.testing.assert_allclose(rotvec_between(end, start), [0.0, 0.0, 0.3], atol=1e-12)
    np.testing.assert_allclose(rotvec_between(end, start, dt=0.02), [0.0, 0.0, 15.0], atol=1e-9)
    # -q is the same rotation: still the short way, not 2π - 0.3 the other way round.
    np.testing.assert_allclose(rotvec_between(-end, start), [0.0, 0.0, 0.3], atol=1e-12)
    out = np.zeros(6)
    assert rotvec_between(start, end, out=out[3:]) is not None
    np.testing.assert_allclose(out, [0.0, 0.0, 0.0, 0.0, 0.0, -0.3], atol=1e-12)


def test_rpy_conversion_hand_computed_and_round_trip() -> None:
    # Yaw of π/2 alone: a rotation of π/2 about z.
    np.testing.assert_allclose(
        rpy_to_quat_wxyz(np.array([0.0, 0.0, math.pi / 2])),
        [math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)],
        atol=1e-15,
    )
    # Z-Y-X order: R = Rz(yaw) Ry(pitch) Rx(roll), i.e. q = q_z ⊗ q_y ⊗ q_x.
    roll, pitch, yaw = 0.3, -0.4, 1.2
    expected = quat_mul(
        axis_angle_to_quat([0, 0, 1], yaw),
        quat_mul(axis_angle_to_quat([0, 1, 0], pitch), axis_angle_to_quat([1, 0, 0], roll)),
    )
    assert quat_angle(rpy_to_quat_wxyz(np.array([roll, pitch, yaw])), expected) < 1e-7
    rng = np.random.default_rng(0)
    for _ in range(50):
        rpy = rng.uniform([-math.pi, -1.5, -math.pi], [math.pi, 1.5, math.pi])
        np.testing.assert_allclose(quat_wxyz_to_rpy(rpy_to_quat_wxyz(rpy)), rpy, atol=1e-12)
    # The written-out product against the matrices of the definition, w >= 0 as mat_to_quat.
    for _ in range(50):
        roll, pitch, yaw = rng.uniform(-2 * math.pi, 2 * math.pi, 3)
        q = rpy_to_quat_wxyz(np.array([roll, pitch, yaw]))
        assert q[0] >= 0.0
        np.testing.assert_allclose(
            q, mat_to_quat(rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)), atol=1e-12
        )
    # Gimbal lock: the rotation is kept, roll set to 0.
    q = rpy_to_quat_wxyz(np.array([0.4, math.pi / 2, 0.1]))
    rpy = quat_wxyz_to_rpy(q)
    assert rpy[0] == 0.0
    assert quat_angle(rpy_to_quat_wxyz(rpy), q) < 1e-6


def test_quat_dot_angle_is_the_rotation_angle() -> None:
    rng = np.random.default_rng(3)
    a = rng.normal(size=(20, 4))
    a /= np.linalg.norm(a, axis=1, keepdims=True)
    b = rng.normal(size=4)
    b /= np.linalg.norm(b)
    batch = quat_dot_angle(a, b)
    for k in range(20):
        assert quat_dot_angle(a[k], b) == pytest.approx(float(batch[k]), abs=1e-12)
        assert quat_dot_angle(a[k], b) == pytest.approx(quat_angle(a[k], b), abs=1e-6)
        assert quat_dot_angle(-a[k], b) == pytest.approx(quat_dot_angle(a[k], b), abs=1e-12)


def test_quat_z_axis_is_the_matrix_third_column() -> None:
    rng = np.random.default_rng(4)
    for _ in range(20):
        q = rng.normal(size=4)
        np.testing.assert_allclose(
            quat_z_axis(q), quat_to_mat(q / np.linalg.norm(q))[:, 2], atol=1e-12
        )


def test_wrap_to_pi() -> None:
    angles = np.array([0.0, math.pi, -math.pi, 3.0 * math.pi / 2, -7.0, 7.0])
    wrapped = wrap_to_pi(angles)
    assert np.all(wrapped >= -math.pi) and np.all(wrapped < math.pi)
    np.testing.assert_allclose(np.cos(wrapped), np.cos(angles), atol=1e-12)
    np.testing.assert_allclose(np.sin(wrapped), np.sin(angles), atol=1e-12)
    assert wrap_to_pi(np.array([0.25]))[0] == 0.25
