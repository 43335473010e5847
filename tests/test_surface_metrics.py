"""Metrics of 003 §V-A (eq. 16-29) on hand-made trajectories with hand-computed values, and the
streaming accumulator against the batch functions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.envs.surface_metrics import (
    METRIC_KEYS,
    T1_TARGET_POS_M,
    SurfaceMetrics,
    SurfaceMetricsConfig,
    alignment,
    bounded_alignment_pct,
    bounded_force_pct,
    contact_from_force,
    duration,
    max_force,
    mean_norm_in_contact,
    mean_normalized_error,
    orientation_error,
    position_error,
    time_within,
    trajectory_metrics,
    wiped_surface_pct,
)
from bimanual_gym.geometry import IDENTITY_QUAT_WXYZ, axis_angle_to_quat, quat_angle, quat_mul
from bimanual_gym.interface.haptic_devices import rpy_to_quat_wxyz

TARGET_POS = np.array(T1_TARGET_POS_M)
TARGET_QUAT = np.array(SurfaceMetricsConfig().target_quat_wxyz)


def still(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.zeros((n, 3)), np.tile(IDENTITY_QUAT_WXYZ, (n, 1))


def rotations(axis, angles) -> np.ndarray:
    return np.array([axis_angle_to_quat(axis, a) for a in angles])


def test_t1_target_from_003() -> None:
    np.testing.assert_allclose(TARGET_POS, [0.613, -0.022, 0.201])
    assert quat_angle(TARGET_QUAT, rpy_to_quat_wxyz(np.array([2.5, -0.5, -0.7]))) < 1e-7


# --- eq. 16-19 ---------------------------------------------------------------------------------


def test_duration_capped_at_150_s() -> None:
    assert duration(np.array([10.0, 50.0, 100.5])) == 90.5
    assert duration(np.array([3.0, 100.0, 200.0])) == 150.0
    assert duration(np.array([0.0, 20.0]), t_max_s=10.0) == 10.0


def test_position_and_orientation_errors_hand_computed() -> None:
    pos = TARGET_POS + np.array([[0.03, 0.04, 0.0], [0.0, 0.0, -0.2]])
    np.testing.assert_allclose(position_error(pos, TARGET_POS), [0.05, 0.2])
    quats = np.array([quat_mul(TARGET_QUAT, axis_angle_to_quat([1, 2, 3], a)) for a in (0.7, 3.0)])
    quats = np.vstack([quats, -quats[0]])  # q and -q are the same orientation
    np.testing.assert_allclose(orientation_error(quats, TARGET_QUAT), [0.7, 3.0, 0.7], atol=1e-7)


def _decaying_trajectory(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Errors decaying linearly from 003's e_p(0) = 0.66 m, e_o(0) = 2.34 rad to 0."""
    t = np.linspace(0.0, 60.0, n)
    remaining = 1.0 - t / t[-1]
    direction = np.array([2.0, -1.0, 2.0]) / 3.0
    pos = TARGET_POS + 0.66 * remaining[:, None] * direction
    quat = np.array(
        [quat_mul(TARGET_QUAT, axis_angle_to_quat([0, 1, 1], 2.34 * r)) for r in remaining]
    )
    return t, pos, quat


def test_mean_normalized_error_of_linear_decay_is_one_half() -> None:
    t, pos, quat = _decaying_trajectory(301)
    e_p, e_o = position_error(pos, TARGET_POS), orientation_error(quat, TARGET_QUAT)
    np.testing.assert_allclose(e_p[[0, -1]], [0.66, 0.0], atol=1e-12)
    np.testing.assert_allclose(e_o[[0, -1]], [2.34, 0.0], atol=1e-6)
    # mean over samples of (1 - k/(N-1)) = 1/2, for both halves of eq. 19.
    assert mean_normalized_error(e_p, e_o) == pytest.approx(0.5, abs=1e-6)
    metrics = trajectory_metrics(t, pos, quat)
    assert metrics["mean_normalized_error"] == pytest.approx(0.5, abs=1e-6)
    assert metrics["final_position_error_m"] == pytest.approx(0.0, abs=1e-12)
    assert metrics["final_orientation_error_rad"] == pytest.approx(0.0, abs=1e-6)
    # Position decays, orientation stays at e_o(0): 0.5 × 1/2 + 0.5 × 1 = 3/4.
    assert mean_normalized_error(e_p, np.full_like(e_p, 2.34)) == pytest.approx(0.75)
    assert mean_normalized_error(np.array([]), np.array([])) == 0.0


# --- eq. 20-23 ---------------------------------------------------------------------------------


def test_constant_velocity_line_gives_its_speed_and_zero_jerk() -> None:
    rng = np.random.default_rng(0)
    t = np.cumsum(rng.uniform(0.01, 0.03, 200))  # non-uniform sampling
    pos = np.array([0.1, 0.2, 0.3]) + t[:, None] * np.array([0.3, -0.4, 0.0])
    _, quat = still(len(t))
    m = trajectory_metrics(t, pos, quat)
    assert m["max_linear_velocity_m_s"] == pytest.approx(0.5, rel=1e-9)
    assert m["max_linear_jerk_m_s3"] == pytest.approx(0.0, abs=1e-6)
    assert m["max_angular_velocity_rad_s"] == 0.0 and m["max_angular_jerk_rad_s3"] == 0.0


def test_cubic_position_gives_its_jerk() -> None:
    h, c = 0.1, 0.5
    t = np.arange(21) * h  # [0, 2] s
    pos = np.zeros((len(t), 3))
    pos[:, 0] = c * t**3  # jerk 6c = 3 m/s³
    m = trajectory_metrics(t, pos, still(len(t))[1])
    assert m["max_linear_jerk_m_s3"] == pytest.approx(6.0 * c, rel=1e-9)
    # Chord velocity of the last interval: c (2.0³ - 1.9³) / 0.1 = 5.705 m/s.
    assert m["max_linear_velocity_m_s"] == pytest.approx(c * (2.0**3 - 1.9**3) / h)


def test_constant_angular_velocity_and_cubic_angle() -> None:
    t = np.arange(251) * 0.02
    axis = np.array([1.0, 2.0, 2.0]) / 3.0
    quat = rotations(axis, 0.8 * t + 0.1)
    m = trajectory_metrics(t, np.zeros((len(t), 3)), quat)
    assert m["max_angular_velocity_rad_s"] == pytest.approx(0.8, rel=1e-9)
    assert m["max_angular_jerk_rad_s3"] == pytest.approx(0.0, abs=1e-6)
    assert m["max_linear_velocity_m_s"] == 0.0
    t = np.arange(21) * 0.1
    m = trajectory_metrics(t, np.zeros((len(t), 3)), rotations([0, 0, 1], 0.25 * t**3))
    assert m["max_angular_jerk_rad_s3"] == pytest.approx(6.0 * 0.25, rel=1e-6)


def test_short_trajectories_have_zero_derivatives() -> None:
    for n in (1, 2, 3):
        t = np.arange(n, dtype=float)
        pos = np.arange(3 * n, dtype=float).reshape(n, 3)
        m = trajectory_metrics(t, pos, still(n)[1])
        assert m["max_linear_jerk_m_s3"] == 0.0
        assert (m["max_linear_velocity_m_s"] > 0.0) == (n > 1)


# --- Wiped surface, eq. 24-26 ------------------------------------------------------------------


def test_wiped_surface_pct() -> None:
    wiped = np.array([[True, False], [True, True]])
    assert wiped_surface_pct(wiped) == 75.0
    pattern = np.array([[False, True], [True, True]])
    assert wiped_surface_pct(wiped, pattern) == pytest.approx(200.0 / 3.0)
    assert wiped_surface_pct(wiped, np.zeros_like(wiped)) == 0.0
    with pytest.raises(ValueError, match="shape"):
        wiped_surface_pct(wiped, np.ones(4, dtype=bool))


def test_wiped_history_counts_cells_once_wiped_within_the_trial() -> None:
    t = np.array([0.0, 50.0, 100.0, 149.0, 151.0])
    history = np.zeros((5, 4), dtype=bool)
    history[1, 0] = True  # wiped at 50 s ...
    history[2, 1] = True  # ... at 100 s (cell 0 reads unwiped again: still counts)
    history[4, 2] = True  # after t_max: does not count
    pos, quat = still(5)
    m = trajectory_metrics(t, pos, quat, wiped=history)
    assert m["wiped_surface_pct"] == 50.0
    pattern = np.array([True, True, True, False])
    assert trajectory_metrics(t, pos, quat, wiped=history, pattern=pattern)[
        "wiped_surface_pct"
    ] == pytest.approx(200.0 / 3.0)


def test_force_and_torque_means_and_max_only_in_contact() -> None:
    force = np.array([[3.0, 4.0, -12.0], [0.0, 0.0, 2.0], [0.0, 6.0, -8.0], [0.0, 0.0, 0.0]])
    torque = np.array([[0.0, 0.3, 0.4], [9.0, 9.0, 9.0], [0.1, 0.0, 0.0], [0.0, 0.0, 0.0]])
    contact = contact_from_force(force)
    np.testing.assert_array_equal(contact, [True, False, True, False])  # F_z < 0
    assert mean_norm_in_contact(force, contact) == pytest.approx((13.0 + 10.0) / 2.0)
    assert mean_norm_in_contact(torque, contact) == pytest.approx((0.5 + 0.1) / 2.0)
    assert max_force(force, contact) == 12.0  # |F_z|, not ‖F‖ = 13
    t = np.arange(4.0)
    pos, quat = still(4)
    m = trajectory_metrics(t, pos, quat, force_n=force, torque_nm=torque)
    assert (m["mean_force_n"], m["max_force_n"]) == (pytest.approx(11.5), 12.0)
    assert m["mean_torque_nm"] == pytest.approx(0.3)
    # An explicit contact mask (the env's MuJoCo contact) overrides the F_z < 0 rule.
    given = np.array([False, True, False, False])
    m = trajectory_metrics(t, pos, quat, force_n=force, torque_nm=torque, contact=given)
    assert (m["mean_force_n"], m["max_force_n"], m["mean_torque_nm"]) == (
        2.0,
        2.0,
        pytest.approx(math.sqrt(243.0)),
    )
    no_contact = np.zeros(4, dtype=bool)
    assert mean_norm_in_contact(force, no_contact) == 0.0 and max_force(force, no_contact) == 0.0


# --- eq. 27-29 ---------------------------------------------------------------------------------


def test_force_ramp_through_the_bounds() -> None:
    # F_z = -t N for t in [0, 20] s: |F_z| in [5, 15] N for 10 s of 20 s.
    t = np.arange(41) * 0.5
    force = np.zeros((41, 3))
    force[:, 2] = -t
    assert bounded_force_pct(t, force) == pytest.approx(50.0)
    # Sampling that does not hit the bounds: crossings are interpolated.
    t = np.arange(67) * 0.3  # [0, 19.8] s
    force = np.zeros((67, 3))
    force[:, 2] = -t
    assert bounded_force_pct(t, force) == pytest.approx(100.0 * 10.0 / 19.8)
    # Pulling (F_z > 0) of the same size is not bounded force.
    force[:, 2] = t
    assert bounded_force_pct(t, force) == 0.0


def test_time_within_cases() -> None:
    t = np.array([0.0, 1.0, 2.0, 3.0])
    assert time_within(t, np.array([0.0, 2.0, 2.0, 0.0]), 1.0, 3.0) == pytest.approx(2.0)
    assert time_within(t, np.array([4.0, -4.0, 4.0, 4.0]), -1.0, 1.0) == pytest.approx(0.5)
    # Cut at 0.5 s: x goes 4 → 0 over [0, 0.5] and lies in [-1, 1] for its last 1/8 s.
    assert time_within(t, np.array([4.0, -4.0, 4.0, 4.0]), -1.0, 1.0, t_max_s=0.5) == 0.125
    assert time_within(t[:1], np.array([0.0]), -1.0, 1.0) == 0.0


def test_bounded_force_window_cut_at_t_max() -> None:
    # F_z = -t/10 over [0, 200] s: in bounds for t in [50, 150], 100 s of Δt = 150 s.
    t = np.arange(0.0, 201.0, 7.0)  # samples straddle 150 s (147, 154)
    force = np.zeros((len(t), 3))
    force[:, 2] = -t / 10.0
    assert bounded_force_pct(t, force) == pytest.approx(100.0 * 100.0 / 150.0)


def test_bounded_alignment_hand_computed() -> None:
    # Board z up; the eraser faces it (rotated by π about x) with a tilt θ sweeping -0.3 → 0.3
    # rad in 10 s: a = -cos θ < -0.99 while |θ| < arccos(0.99), i.e. for 2 arccos(0.99)/0.06 s.
    t = np.linspace(0.0, 10.0, 2001)
    theta = -0.3 + 0.06 * t
    eraser = rotations([1, 0, 0], math.pi + theta)
    board = np.tile(IDENTITY_QUAT_WXYZ, (len(t), 1))
    np.testing.assert_allclose(alignment(board, eraser), -np.cos(theta), atol=1e-12)
    expected = 100.0 * (2.0 * math.acos(0.99) / 0.06) / 10.0
    assert bounded_alignment_pct(t, board, eraser) == pytest.approx(expected, rel=1e-6)
    m = trajectory_metrics(t, np.zeros((len(t), 3)), eraser, board_quat_wxyz=board)
    assert m["bounded_alignment_pct"] == pytest.approx(expected, rel=1e-6)
    # Perpendicular surfaces: a = 0, never aligned.
    side = rotations([1, 0, 0], np.full(len(t), math.pi / 2))
    assert bounded_alignment_pct(t, board, side) == 0.0


def test_alignment_of_two_rotated_frames_is_the_dot_of_their_z_axes() -> None:
    from bimanual_gym.geometry import quat_to_mat

    rng = np.random.default_rng(3)
    board, tool = rng.normal(size=(2, 20, 4))
    board /= np.linalg.norm(board, axis=1, keepdims=True)
    tool /= np.linalg.norm(tool, axis=1, keepdims=True)
    expected = [
        quat_to_mat(b)[:, 2] @ quat_to_mat(e)[:, 2] for b, e in zip(board, tool, strict=True)
    ]
    np.testing.assert_allclose(alignment(board, tool), expected, atol=1e-12)


# --- Trial window, keys, validation ------------------------------------------------------------


def test_samples_after_t_max_are_ignored() -> None:
    t = np.arange(0.0, 161.0, 1.0)
    pos = np.tile(TARGET_POS, (len(t), 1))
    pos[t > 150.0] += [0.0, 0.0, 0.5]  # a late excursion, after the trial ended
    pos[t > 150.0] += np.arange(10)[:, None] * [0.0, 0.0, 0.5]
    m = trajectory_metrics(t, pos, np.tile(TARGET_QUAT, (len(t), 1)))
    assert m["duration_s"] == 150.0
    assert m["final_position_error_m"] == 0.0
    assert m["max_linear_velocity_m_s"] == 0.0


def test_metric_keys_and_zero_when_inputs_absent() -> None:
    pos, quat = still(3)
    m = trajectory_metrics(np.arange(3.0), pos, quat)
    assert tuple(m) == METRIC_KEYS
    for key in ("wiped_surface_pct", "mean_force_n", "max_force_n", "bounded_force_pct"):
        assert m[key] == 0.0
    assert SurfaceMetrics().metrics() == dict.fromkeys(METRIC_KEYS, 0.0)


def test_validation() -> None:
    pos, quat = still(3)
    with pytest.raises(ValueError, match="increasing"):
        trajectory_metrics(np.array([0.0, 1.0, 1.0]), pos, quat)
    with pytest.raises(ValueError, match="force_n"):
        trajectory_metrics(np.arange(3.0), pos, quat, force_n=np.zeros((2, 3)))
    acc = SurfaceMetrics()
    acc.update(1.0, pos[0], quat[0])
    with pytest.raises(ValueError, match="increase"):
        acc.update(1.0, pos[0], quat[0])
    for kwargs in (
        {"t_max_s": 0.0},
        {"force_bounds_n": (15.0, 5.0)},
        {"alignment_threshold": -1.5},
        {"target_quat_wxyz": (1.0, 1.0, 0.0, 0.0)},
        {"target_pos_m": (0.0, math.nan, 0.0)},
    ):
        with pytest.raises(ValueError):
            SurfaceMetricsConfig(**kwargs)


# --- Streaming = batch -------------------------------------------------------------------------


def _random_trial(rng: np.random.Generator, n: int, t_end: float) -> dict:
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, n - 1))]) * t_end / n  # jittered
    pos = np.cumsum(rng.normal(0.0, 0.01, (n, 3)), axis=0) + TARGET_POS
    # The eraser faces the board (π about x) with a slow tilt and a small random wobble.
    wobble = rotations([0.3, -0.5, 0.8], 0.05 * np.sin(t / 2.0) + rng.normal(0.0, 0.005, n))
    tilt = rotations([1, 0, 0], math.pi + 0.12 * np.sin(t / 5.0))
    quat = np.array([quat_mul(a, b) for a, b in zip(tilt, wobble, strict=True)])
    force = np.column_stack(
        [rng.normal(0, 1, n), rng.normal(0, 1, n), -10.0 * np.sin(t / 7.0) + rng.normal(0, 2, n)]
    )
    torque = rng.normal(0.0, 0.2, (n, 3))
    board = rotations([1, 0, 0], 0.1 * np.sin(t / 3.0))
    wiped = rng.random((n, 12)) < 5e-4
    return {
        "t": t,
        "pos_m": pos,
        "quat_wxyz": quat,
        "force_n": force,
        "torque_nm": torque,
        "board_quat_wxyz": board,
        "wiped": wiped,
    }


@pytest.mark.parametrize(("t_end", "with_contact"), [(80.0, False), (190.0, False), (190.0, True)])
def test_streaming_accumulator_matches_batch(t_end: float, with_contact: bool) -> None:
    rng = np.random.default_rng(int(t_end) + with_contact)
    trial = _random_trial(rng, 1000, t_end)
    n = len(trial["t"])
    contact = rng.random(n) < 0.7 if with_contact else None
    pattern = rng.random(12) < 0.8
    batch = trajectory_metrics(**trial, contact=contact, pattern=pattern)
    acc = SurfaceMetrics(pattern=pattern)
    for k in range(n):
        acc.update(
            trial["t"][k],
            trial["pos_m"][k],
            trial["quat_wxyz"][k],
            force_n=trial["force_n"][k],
            torque_nm=trial["torque_nm"][k],
            contact=None if contact is None else bool(contact[k]),
            board_quat_wxyz=trial["board_quat_wxyz"][k],
            wiped=trial["wiped"][k],
        )
    streamed = acc.metrics()
    assert tuple(streamed) == METRIC_KEYS
    for key in METRIC_KEYS:
        assert streamed[key] == pytest.approx(batch[key], rel=1e-10, abs=1e-12), key
    for key in METRIC_KEYS:  # the comparison is not between zeros or saturated values
        assert batch[key] > 0.0, key
    for key in ("wiped_surface_pct", "bounded_force_pct", "bounded_alignment_pct"):
        assert batch[key] < 100.0, key
    acc.reset()
    assert acc.metrics() == dict.fromkeys(METRIC_KEYS, 0.0)


def test_streaming_bounded_time_survives_a_flat_signal():
    """Regression: a force constant between two samples (dx = 0 in Python floats) must not
    raise, and counts fully inside the bounds or not at all."""
    m = SurfaceMetrics()
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    for k, fz in enumerate([0.0, 0.0, -10.0, -10.0, -10.0]):
        m.update(0.02 * k, np.zeros(3), quat, force_n=np.array([0.0, 0.0, fz]), contact=fz < 0)
    out = m.metrics()
    # 0→-10 crosses -5 halfway through its interval: 0.01 s, then two flat in-bounds intervals.
    assert out["bounded_force_pct"] == pytest.approx(100.0 * 0.05 / 0.08)


def test_scalar_and_vectorised_interval_times_agree():
    from bimanual_gym.envs.surface_metrics import (
        _interval_time_within,
        _interval_time_within_scalar,
    )

    rng = np.random.default_rng(0)
    t0 = rng.uniform(0.0, 10.0, 500)
    t1 = t0 + rng.uniform(0.001, 0.1, 500)
    x0 = rng.uniform(-20.0, 5.0, 500)
    x1 = np.where(rng.random(500) < 0.2, x0, rng.uniform(-20.0, 5.0, 500))  # some flat
    t_end = rng.uniform(0.0, 10.0, 500)
    vec = _interval_time_within(t0, t1, x0, x1, -15.0, -5.0, t_end)
    for k in range(500):
        args = (t0[k], t1[k], x0[k], x1[k], -15.0, -5.0, t_end[k])
        assert _interval_time_within_scalar(*map(float, args)) == pytest.approx(vec[k], abs=1e-12)
