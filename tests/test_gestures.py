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


# -- real-looking recordings (issue 12): other motions, label conventions ------------------------


def _recognised(cal: GestureCalibration, envelopes: np.ndarray) -> np.ndarray:
    relay = GestureRelay(cal)
    return np.array([relay.update_from_envelope(row) for row in envelopes])


@pytest.mark.parametrize(("seed", "rotation"), [(0, 0), (1, 3), (2, 6)])
def test_wrist_motions_read_as_other_once_calibrated_with_them(seed: int, rotation: int) -> None:
    """Real-looking forearm EMG (raw int8 at 200 Hz through the front end, rest offsets,
    antagonist co-activation, armband rotated): 000's relay reads a wrist flexion as a gesture;
    calibrated with wrist flexion and extension it reads OTHER (no command), and rest / fist /
    spread are still recognised >= 0.99 of the time."""
    from real_myo import RealSubject, gesture_session, motion_recording

    subject = RealSubject(seed, rotation)
    envelopes, labels = gesture_session(subject)
    others = [motion_recording(subject, m) for m in ("wrist_flexion", "wrist_extension")]
    plain = calibrate_gestures(envelopes, labels)
    cal = calibrate_gestures(envelopes, labels, other_motions=others)
    assert (cal.close_channel, cal.extend_channel) == (plain.close_channel, plain.extend_channel)
    flexion = motion_recording(subject, "wrist_flexion", trial=1)  # a later repetition
    assert np.mean(np.isin(_recognised(plain, flexion), [F, S])) > 0.9  # today: a gesture
    for motion in ("wrist_flexion", "wrist_extension"):
        live = _recognised(cal, motion_recording(subject, motion, trial=1))
        assert np.mean(np.isin(live, [R, Gesture.OTHER])) >= 0.99, motion
    for motion, gesture in (("rest", R), ("fist", F), ("spread", S)):
        live = _recognised(cal, motion_recording(subject, motion, trial=2))
        assert np.mean(live == gesture) >= 0.99, motion


def test_without_other_motions_the_relay_is_000s() -> None:
    from real_myo import RealSubject, gesture_session, motion_recording

    subject = RealSubject(4, 2)
    envelopes, labels = gesture_session(subject)
    cal = calibrate_gestures(envelopes, labels)
    assert cal.other_patterns == () and cal.rest_envelope == ()
    live = motion_recording(subject, "wrist_flexion", trial=3)
    relay = GestureRelay(cal)
    two_channel = GestureRelay(cal)
    for row in live:  # the 8-channel call and 000's two-channel update agree sample by sample
        assert relay.update_from_envelope(row) == two_channel.update(
            float(row[cal.extend_channel]), float(row[cal.close_channel])
        )


def test_pattern_calibration_validated() -> None:
    unit = tuple(np.eye(8)[0])
    with pytest.raises(ValueError, match="only serve other_patterns"):
        GestureCalibration(fist_pattern=unit)
    with pytest.raises(ValueError, match="rest_envelope"):
        GestureCalibration(fist_pattern=unit, spread_pattern=unit, other_patterns=(unit,))
    with pytest.raises(ValueError, match="unit vector"):
        GestureCalibration(
            rest_envelope=(0.0,) * 8,
            fist_pattern=(0.5,) * 8,
            spread_pattern=unit,
            other_patterns=(unit,),
        )
    relay = GestureRelay(
        GestureCalibration(
            rest_envelope=(0.0,) * 8,
            fist_pattern=unit,
            spread_pattern=tuple(np.eye(8)[4]),
            other_patterns=(tuple(np.eye(8)[2]),),
        )
    )
    with pytest.raises(ValueError, match="forearm"):
        relay.update(0.5, 0.0)  # active, and the pattern cannot be checked without 8 channels


def test_an_other_motion_that_is_a_gesture_is_refused() -> None:
    from real_myo import RealSubject, gesture_session, motion_recording

    subject = RealSubject(5)
    envelopes, labels = gesture_session(subject)
    with pytest.raises(ValueError, match="pattern of a FIST"):
        calibrate_gestures(envelopes, labels, other_motions=[motion_recording(subject, "fist")])


def test_labels_in_another_convention_are_named_in_the_error_and_can_be_mapped() -> None:
    """A dataset labelled close 0, open 1, rest 2 (not REST 0, FIST 1, SPREAD 2)."""
    from real_myo import RealSubject, gesture_session

    subject = RealSubject(6)
    envelopes, labels = gesture_session(subject)
    theirs = np.select([labels == F, labels == S, labels == R], [0, 1, 2])
    with pytest.raises(
        ValueError, match=r"labels seen: 0: .*expected REST 0, FIST 1, SPREAD 2"
    ) as e:
        calibrate_gestures(envelopes, theirs)
    assert "label_convention" in str(e.value)
    mapped = calibrate_gestures(
        envelopes, theirs, label_convention={0: "FIST", 1: "SPREAD", 2: Gesture.REST}
    )
    assert mapped == calibrate_gestures(envelopes, labels)
    with pytest.raises(ValueError, match="not in label_convention"):
        calibrate_gestures(envelopes, theirs, label_convention={0: "FIST", 1: "SPREAD"})
    with pytest.raises(ValueError, match="not a gesture"):
        calibrate_gestures(envelopes, theirs, label_convention={0: "CLOSE", 1: "OPEN", 2: "REST"})


def test_envelope_for_is_read_as_its_gesture() -> None:
    """What a gamepad sends for a held gesture decodes to it, for the default calibration and a
    calibrated subject (rotated armband, other motions' patterns)."""
    from real_myo import RealSubject, gesture_session, motion_recording

    subject = RealSubject(8, rotation=5)
    envelopes, labels = gesture_session(subject)
    others = [motion_recording(subject, m) for m in ("wrist_flexion", "wrist_extension")]
    for cal in (GestureCalibration(), calibrate_gestures(envelopes, labels, other_motions=others)):
        relay = GestureRelay(cal)
        for gesture in (R, F, S, R, S, F):
            assert relay.update_from_envelope(cal.envelope_for(gesture)) == gesture
    with pytest.raises(ValueError, match="no envelope"):
        GestureCalibration().envelope_for(Gesture.OTHER)
