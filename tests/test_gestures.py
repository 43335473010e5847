"""Gesture relay of 000 §II-C by hand, and its calibration from labelled recordings."""

from __future__ import annotations

import numpy as np
import pytest

from bimanual_gym.interface.emg import envelope, synthesize_raw_emg
from bimanual_gym.interface.gestures import (
    DEFAULT_CLOSE_CHANNEL,
    DEFAULT_EXTEND_CHANNEL,
    Gesture,
    GestureCalibration,
    GestureRelay,
    calibrate_gestures,
)

R, F, S = Gesture.REST, Gesture.FIST, Gesture.SPREAD


def test_relay_sequence_with_hysteresis() -> None:
    relay = GestureRelay(GestureCalibration(th_max=0.30, th_min=0.15))
    # (a_e, a_c) -> (gesture, threshold afterwards)
    steps = [
        ((0.05, 0.05), R, 0.30),
        ((0.20, 0.10), R, 0.30),  # between th_min and th_max from rest: still rest
        ((0.10, 0.35), F, 0.15),  # a_c rises above th_max: fist
        ((0.10, 0.20), F, 0.15),  # sits between th_min and th_max: held
        ((0.12, 0.10), R, 0.30),  # both below th_min: rest
        ((0.10, 0.20), R, 0.30),  # between the thresholds again: rest now
        ((0.40, 0.10), S, 0.15),  # a_e above th_max: spread
        ((0.16, 0.05), S, 0.15),
    ]
    for (a_e, a_c), gesture, threshold in steps:
        assert relay.update(a_e, a_c) is gesture
        assert relay.gesture is gesture
        assert relay.threshold == threshold


def test_fist_when_closing_channel_dominates_as_in_the_text() -> None:
    # 000 §II-C text: fist if a_c > a_e, spread if a_e > a_c (its pseudo-code comments swap them).
    assert GestureRelay().update(a_e=0.1, a_c=0.6) is F
    assert GestureRelay().update(a_e=0.6, a_c=0.1) is S


def test_relay_reset() -> None:
    relay = GestureRelay()
    relay.update(0.9, 0.0)
    assert relay.threshold == relay.calibration.th_min
    relay.reset()
    assert relay.threshold == relay.calibration.th_max and relay.gesture is R


def test_update_from_envelope_uses_calibrated_channels() -> None:
    env = np.zeros(8)
    env[DEFAULT_CLOSE_CHANNEL] = 0.5
    assert GestureRelay().update_from_envelope(env) is F
    env = np.zeros(8)
    env[DEFAULT_EXTEND_CHANNEL] = 0.5
    assert GestureRelay().update_from_envelope(env) is S
    env = np.zeros(8)
    env[[1, 2, 3, 5, 6, 7]] = 0.9  # activity elsewhere is ignored
    assert GestureRelay().update_from_envelope(env) is R
    with pytest.raises(ValueError, match="8 channels"):
        GestureRelay().update_from_envelope(np.zeros(6))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"extend_channel": 0, "close_channel": 0},
        {"extend_channel": 8},
        {"close_channel": -1},
        {"th_min": 0.3, "th_max": 0.3},
        {"th_min": -0.1},
        {"th_max": float("nan")},
    ],
)
def test_calibration_validation(kwargs: dict) -> None:
    with pytest.raises(ValueError):
        GestureCalibration(**kwargs)


def _constant_recording(rest: float = 0.02) -> tuple[np.ndarray, np.ndarray]:
    rows, labels = [], []
    for gesture, row in (
        (R, np.full(8, rest)),
        (F, np.where(np.arange(8) == 2, 0.5, 0.05)),
        (S, np.where(np.arange(8) == 6, 0.4, 0.05)),
    ):
        rows.append(np.tile(row, (10, 1)))
        labels += [gesture] * 10
    return np.concatenate(rows), np.array(labels)


def test_calibrate_hand_computed() -> None:
    cal = calibrate_gestures(*_constant_recording(), settle_samples=0)  # no transitions
    assert (cal.close_channel, cal.extend_channel) == (2, 6)
    # rest level 0.02, gesture level min(0.5, 0.4) = 0.4, span 0.38.
    assert cal.th_max == pytest.approx(0.02 + 0.5 * 0.38)
    assert cal.th_min == pytest.approx(0.02 + 0.25 * 0.38)
    assert cal.close_weight == pytest.approx(0.4 / 0.5)  # L_e / L_c


@pytest.mark.parametrize("rotation", [0, 3, 5])
def test_calibrate_recovers_rotated_armband_from_synthesized_emg(rotation: int) -> None:
    rng = np.random.default_rng(rotation)
    # Muscle activations around the forearm: closing muscles under pods 0 (and 1, 7 partly),
    # extending muscles opposite under pod 4 (3, 5 partly); the armband is rotated on the arm.
    fist = np.array([0.45, 0.2, 0.05, 0.03, 0.03, 0.03, 0.05, 0.2])
    spread = np.array([0.03, 0.03, 0.05, 0.2, 0.4, 0.2, 0.05, 0.03])
    rest = np.full(8, 0.02)
    plan = [R, F, R, S, R, F, R, S]
    activation = np.concatenate([np.tile({R: rest, F: fist, S: spread}[g], (300, 1)) for g in plan])
    labels = np.repeat(plan, 300)
    env = envelope(synthesize_raw_emg(np.roll(activation, rotation, axis=1), rng))

    cal = calibrate_gestures(env, labels)
    assert cal.close_channel == rotation % 8
    assert cal.extend_channel == (4 + rotation) % 8

    relay = GestureRelay(cal)
    recognised = np.array([relay.update_from_envelope(row) for row in env])
    settled = np.tile(np.arange(300) >= 60, len(plan))  # 0.3 s after each change
    assert np.mean(recognised[settled] == labels[settled]) > 0.97


def test_uneven_electrode_contact_is_calibrated_out() -> None:
    """The flexor-side pods pressed 1.3x harder, the extensor side 0.7x: a spread's cross-talk
    on the closing pod then outweighs the extending pod, unless each is read against its own
    gesture level (close_weight)."""
    rng = np.random.default_rng(11)
    contact = np.array([1.3, 1.3, 1.0, 0.7, 0.7, 0.7, 1.0, 1.3])
    fist = np.array([0.40, 0.25, 0.08, 0.05, 0.05, 0.05, 0.08, 0.25])
    spread = np.array([0.25, 0.15, 0.06, 0.25, 0.40, 0.25, 0.06, 0.15])  # cross-talk on pod 0
    rest = np.full(8, 0.02)
    plan = [R, F, R, S, R, F, R, S, R]
    activation = np.concatenate([np.tile({R: rest, F: fist, S: spread}[g], (400, 1)) for g in plan])
    labels = np.repeat(plan, 400)
    env = envelope(synthesize_raw_emg(activation * contact, rng))
    cal = calibrate_gestures(env, labels)
    assert (cal.close_channel, cal.extend_channel) == (0, 4)
    settled = np.tile(np.arange(400) >= 100, len(plan))

    def accuracy(calibration, gesture):
        relay = GestureRelay(calibration)
        recognised = np.array([relay.update_from_envelope(row) for row in env])
        mask = settled & (labels == gesture)
        return np.mean(recognised[mask] == labels[mask])

    unweighted = GestureCalibration(**{**cal.__dict__, "close_weight": 1.0})
    assert accuracy(unweighted, S) < 0.9  # 000's raw a_c > a_e misreads spreads as fists
    assert accuracy(cal, S) > 0.97 and accuracy(cal, F) > 0.97


def test_calibrate_errors() -> None:
    def calibrate(envelopes, labels):
        return calibrate_gestures(envelopes, labels, settle_samples=0)

    env, labels = _constant_recording()
    with pytest.raises(ValueError, match="lacks samples of SPREAD"):
        calibrate(env[labels != S], labels[labels != S])
    same = env.copy()
    same[labels == S] = same[labels == F]
    with pytest.raises(ValueError, match="not separable"):
        calibrate(same, labels)
    with pytest.raises(ValueError, match="from rest"):
        calibrate(*_constant_recording(rest=0.6))
    with pytest.raises(ValueError, match="Gesture values"):
        calibrate(env, np.full(len(env), 7))
    with pytest.raises(ValueError, match="labels must have shape"):
        calibrate(env, labels[:-1])
    with pytest.raises(ValueError, match="envelopes must have shape"):
        calibrate(env[:, :6], labels)
    with pytest.raises(ValueError, match="held longer than settle_samples=100"):
        calibrate_gestures(env, labels)  # 10-sample segments: all inside the settling time
    with pytest.raises(ValueError, match="settle_samples must be"):
        calibrate_gestures(env, labels, settle_samples=-1)


def test_calibrating_on_cues_followed_with_a_reaction_time() -> None:
    """Labels are the cues; the hand follows 0.3 s later and the envelope lags behind it."""
    rng = np.random.default_rng(7)
    fist = np.where(np.arange(8) == 1, 0.35, 0.03)
    spread = np.where(np.arange(8) == 5, 0.3, 0.03)
    rest = np.full(8, 0.02)
    plan = [R, F, R, S, R, F, R, S, R]
    cues = np.repeat(plan, 400)  # 2 s per cue at 200 Hz
    done = np.r_[np.full(60, R), cues[:-60]]  # what the hand did: 0.3 s late
    activation = np.array([{R: rest, F: fist, S: spread}[g] for g in done])
    env = envelope(synthesize_raw_emg(activation, rng))
    with pytest.raises(ValueError, match="from rest"):
        calibrate_gestures(env, cues, settle_samples=0)  # the late onsets look like rest
    cal = calibrate_gestures(env, cues)
    assert (cal.close_channel, cal.extend_channel) == (1, 5)
    relay = GestureRelay(cal)
    recognised = np.array([relay.update_from_envelope(row) for row in env])
    settled = np.tile(np.arange(400) >= 160, len(plan))
    assert np.mean(recognised[settled] == cues[settled]) > 0.95
