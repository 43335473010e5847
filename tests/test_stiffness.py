"""Tele-impedance stiffness, 000 eq. 2-3 and 6-7, against hand-computed cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.interface.stiffness import StiffnessRange, calibrate_a_max, stiffness_index


def test_calibrate_a_max_sums_per_channel_maxima() -> None:
    envelopes = np.array([[0.1, 0.5, 0.2], [0.4, 0.3, 0.2], [0.2, 0.1, 0.6]])
    assert calibrate_a_max(envelopes) == pytest.approx(0.4 + 0.5 + 0.6)


def test_calibrate_a_max_can_ignore_a_brief_artefact() -> None:
    # 2 s at 200 Hz of a held contraction (0.3 on each of 8 channels) and a 50 ms cable tug.
    envelopes = np.full((400, 8), 0.3)
    envelopes[200:210, 2] = 0.9
    assert calibrate_a_max(envelopes) == pytest.approx(7 * 0.3 + 0.9)  # eq. 2: the tug counts
    assert calibrate_a_max(envelopes, hold_samples=40) == pytest.approx(8 * 0.3)
    # Held for longer than the window, a level is the subject's own.
    envelopes[200:260, 2] = 0.9
    assert calibrate_a_max(envelopes, hold_samples=40) == pytest.approx(7 * 0.3 + 0.9)
    with pytest.raises(ValueError, match="hold_samples"):
        calibrate_a_max(envelopes, hold_samples=0)
    with pytest.raises(ValueError, match="hold_samples"):
        calibrate_a_max(envelopes, hold_samples=401)


@pytest.mark.parametrize(
    "bad",
    [np.zeros((0, 8)), np.zeros((10, 8)), np.array([[0.1, np.nan]]), np.ones(8), -np.ones((3, 2))],
)
def test_calibrate_a_max_rejects_bad_recordings(bad: np.ndarray) -> None:
    with pytest.raises(ValueError):
        calibrate_a_max(bad)


def test_eq2_hand_computed() -> None:
    # a = [1, 2, 3, 4], a_max = 20: s_a = 10 / 20.
    assert stiffness_index(np.array([1.0, 2.0, 3.0, 4.0]), 20.0) == pytest.approx(0.5)


def test_eq2_on_the_calibration_recording_stays_within_eq3() -> None:
    rng = np.random.default_rng(0)
    recording = rng.uniform(0.0, 0.8, (500, 8))
    a_max = calibrate_a_max(recording)
    s = [stiffness_index(row, a_max) for row in recording]
    assert 0.0 <= min(s) and max(s) <= 1.0


def test_eq2_clips_live_data_beyond_the_calibration() -> None:
    assert stiffness_index(np.full(8, 0.5), 2.0) == 1.0
    assert stiffness_index(np.zeros(8), 2.0) == 0.0


@pytest.mark.parametrize("a_max", [0.0, -1.0, math.inf, math.nan])
def test_eq2_rejects_bad_a_max(a_max: float) -> None:
    with pytest.raises(ValueError, match="a_max"):
        stiffness_index(np.ones(8), a_max)


def test_eq2_rejects_non_finite_activity() -> None:
    with pytest.raises(ValueError, match="non-finite"):
        stiffness_index(np.array([0.1, np.nan]), 1.0)


@pytest.mark.parametrize(
    ("s_a", "expected"), [(0.0, (100.0, 10.0)), (1.0, (600.0, 60.0)), (0.5, (350.0, 35.0))]
)
def test_eq6_hand_computed(s_a: float, expected: tuple[float, float]) -> None:
    assert StiffnessRange().gains(s_a) == pytest.approx(expected)


def test_eq7_diagonal_translation_first() -> None:
    np.testing.assert_allclose(StiffnessRange().diagonal(0.5), [350, 350, 350, 35, 35, 35])


def test_gains_linear_in_s_a() -> None:
    rng_ = StiffnessRange(k_lin_min=50.0, k_lin_max=450.0, k_rot_min=5.0, k_rot_max=25.0)
    k0, k1, kh = rng_.diagonal(0.0), rng_.diagonal(1.0), rng_.diagonal(0.25)
    np.testing.assert_allclose(kh, 0.75 * k0 + 0.25 * k1)


@pytest.mark.parametrize("s_a", [-0.01, 1.01, math.nan])
def test_gains_reject_s_a_outside_eq3(s_a: float) -> None:
    with pytest.raises(ValueError, match=r"eq\. 3"):
        StiffnessRange().gains(s_a)


@pytest.mark.parametrize(
    "kwargs",
    [{"k_lin_min": 0.0}, {"k_rot_min": 70.0}, {"k_lin_max": math.inf}, {"k_rot_min": -1.0}],
)
def test_stiffness_range_validation(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        StiffnessRange(**kwargs)


# -- the rest floor (issue 12, point 3; an extension of 000 eq. 2) -------------------------------


def test_eq2_with_a_rest_floor_hand_computed() -> None:
    # a = [1, 2, 3, 4], a_max = 20, a_rest = 4: s_a = (10 - 4) / (20 - 4).
    assert stiffness_index(np.array([1.0, 2.0, 3.0, 4.0]), 20.0, 4.0) == pytest.approx(6 / 16)
    assert stiffness_index(np.full(4, 0.5), 20.0, 4.0) == 0.0  # below the floor: k_min
    with pytest.raises(ValueError, match="a_rest"):
        stiffness_index(np.zeros(4), 2.0, 2.0)


@pytest.mark.parametrize("seed", range(4))
def test_a_calibrated_real_subject_at_rest_commands_k_min(seed: int) -> None:
    """Real-looking upper-arm EMG (per-pod noise floor 0.010-0.025, co-contraction 0.05-0.08 of
    full scale per pod): without the floor a relaxed arm reads s_a 0.1-0.3 (150-250 N/m); with
    it, k_min = 100 N/m."""
    from real_myo import RealSubject, rest_recording, stiffening_trial

    from bimanual_gym.interface.stiffness import calibrate_rest_floor

    subject = RealSubject(seed)
    a_max = calibrate_a_max(stiffening_trial(subject))
    a_rest = calibrate_rest_floor(rest_recording(subject))
    live_rest = rest_recording(subject, trial=1)  # another rest period of the session
    k = StiffnessRange()
    without = np.median([k.gains(stiffness_index(row, a_max))[0] for row in live_rest])
    assert without > 140.0  # 000 eq. 2 alone, as issue 12 measured (155-236 N/m)
    with_floor = [k.gains(stiffness_index(row, a_max, a_rest))[0] for row in live_rest]
    assert np.median(with_floor) == 100.0
    assert np.percentile(with_floor, 95) < 110.0
    # eq. 3 still holds over the stiffening trial, and its peak still reads stiff.
    peak = max(stiffness_index(row, a_max, a_rest) for row in stiffening_trial(subject))
    assert 0.6 < peak <= 1.0
