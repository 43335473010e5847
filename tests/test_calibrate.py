"""Guided calibration (issue 16: per-user thresholds "and a calibration from a short cued
recording"): a cued session of a subject whose hands differ from the defaults, through
``bimanual-gym calibrate``, gives an env whose triggers switch at the subject's thresholds; a
pose that was not held is refused and nothing is written."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.cli import build_parser, main
from bimanual_gym.demos.serialize import load_env_kwargs
from bimanual_gym.inputs.calibration import CueSchedule, SuitCalibration, run_calibration
from bimanual_gym.inputs.recording import (
    ChannelRecording,
    RecordingSource,
    read_channels,
    write_channels,
)
from bimanual_gym.interface.mocap_gloves import HANDS, REST_HAND_POS_M, Mode
from bimanual_gym.interface.mocap_triggers import FINGERS, calibrate_with_margins

ENV_ID = "bimanual_gym/CapRemoval-v0"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
SCHEDULE = ("--countdown", "1", "--hold", "2", "--settle", "0.5")
# A subject with long fingers on the left (a fist leaves the tips 7 cm from the palm: the
# defaults, 6 cm, would never read it closed) and a left thumbs-up that turns the thumb about
# its yaw axis instead of pitching it.
SUBJECT = {
    "left": {
        "open": (0.120, 0.125, 0.115, 0.110),
        "fist": (0.070, 0.072, 0.068, 0.066),
        "thumb_in": (0.0, 0.0, 0.0),
        "thumbs_up": (0.0, 0.1, 0.9),
    },
    "right": {
        "open": (0.095, 0.10, 0.09, 0.085),
        "fist": (0.040, 0.042, 0.038, 0.036),
        "thumb_in": (0.0, 0.0, 0.0),
        "thumbs_up": (0.0, 1.3, 0.0),
    },
}


def _env(**kwargs):
    env = gym.make(ENV_ID, **kwargs).unwrapped
    env.reset(seed=0)
    return env


def _frame(env, pose: dict[str, tuple[tuple, tuple]]) -> np.ndarray:
    """The suit's channels with each hand's finger distances and thumb angles given."""
    rest = {h: (np.array(REST_HAND_POS_M[h]), IDENTITY) for h in HANDS}
    frame = env.interface.channels(rest, dict.fromkeys(HANDS, (False, False, False)), IDENTITY)
    layout = env.interface.layout
    for hand, (fingers, thumb) in pose.items():
        frame[layout.slice(f"{hand}/finger_distance")] = fingers
        frame[layout.slice(f"{hand}/thumb_euler")] = thumb
    return frame


def _subject_pose(cue: str) -> dict[str, tuple[tuple, tuple]]:
    thumb = {"open": "thumb_in", "fist": "thumb_in", "thumbs_up": "thumbs_up"}[cue]
    fingers = "open" if cue == "open" else "fist"
    return {h: (SUBJECT[h][fingers], SUBJECT[h][thumb]) for h in HANDS}


def _cued_session(env, seed=0, held=1.0, never_close=()) -> ChannelRecording:
    """The subject's cued session at 60 Hz on the 1 s countdown, 2 s hold schedule: during a
    countdown the hand still shows the previous pose (the fit must leave it out), in the first
    0.3 s of a hold it is moving; noise 2 mm and 0.03 rad. ``held``: the fraction of the fist's
    hold after which the hand opens again; ``never_close``: fingers that stay open in the fist
    and the thumbs-up (index 0-3)."""
    rng = np.random.default_rng(seed)
    dt = env.dt
    countdown, hold = round(1.0 / dt), round(2.0 / dt)
    rows = []
    previous = _subject_pose("open")
    for cue in SuitCalibration.cues:
        pose = _subject_pose(cue.name)
        for k in range(countdown + hold):
            shown = previous if k < countdown + round(0.3 / dt) else pose
            if cue.name == "fist" and k >= countdown + held * hold:
                shown = _subject_pose("open")
            frame = _frame(env, shown).copy()
            for hand in HANDS:
                f = env.interface.layout.slice(f"{hand}/finger_distance")
                for i in never_close:
                    frame[f.start + i] = SUBJECT[hand]["open"][i]
                frame[f] += 0.002 * rng.standard_normal(4)
                frame[env.interface.layout.slice(f"{hand}/thumb_euler")] += (
                    0.03 * rng.standard_normal(3)
                )
            rows.append(frame)
        previous = pose
    values = np.array(rows)
    values[200, env.interface.layout.slice("left/hand_pos")] = np.nan  # a dropout: no matter
    return ChannelRecording(np.arange(len(rows)) * dt, values, env.action_names)


def _calibrate(tmp_path, recording, *extra):
    path = write_channels(tmp_path / "cued.csv", recording)
    out = tmp_path / "subject.json"
    argv = ["calibrate", "--env", ENV_ID, "--source", f"csv:{path}", "--out", str(out)]
    return main([*argv, *SCHEDULE, *extra]), out


def _mode(env, hand, fingers, thumb):
    """The hand's mode after a few samples of ``fingers`` (index, middle, ring, pinky) and
    ``thumb``; the other hand open."""
    other = "right" if hand == "left" else "left"
    pose = {hand: (fingers, thumb), other: (SUBJECT[other]["open"], (0.0, 0.0, 0.0))}
    for _ in range(3):
        env.step(_frame(env, pose))
    return env.interface.laws[hand].state.mode


def test_a_cued_session_gives_the_subjects_thresholds_through_gym_make(tmp_path, capsys):
    env = _env()
    rc, out = _calibrate(tmp_path, _cued_session(env), "--record", str(tmp_path / "seen.csv"))
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    # The cues and their countdown on stderr, the thresholds and margins on stdout.
    assert "cue 1/3: both hands open" in captured.err and "  1 ..." in captured.err
    assert "cue 3/3: both hands in a fist with the thumb up" in captured.err
    assert "left   ring" in captured.out and "margin" in captured.out
    kwargs = load_env_kwargs(out)
    thresholds = kwargs["operator"].thresholds
    for hand in HANDS:
        mid = (np.array(SUBJECT[hand]["open"]) + SUBJECT[hand]["fist"]) / 2
        np.testing.assert_allclose(thresholds[hand].finger_m, mid, atol=0.002)
    assert thresholds["left"].thumb_rad[2] == pytest.approx(0.45, abs=0.03)  # yaw, not pitch
    assert thresholds["left"].thumb_rad[:2] == (-math.pi, -math.pi)
    assert thresholds["right"].thumb_rad[1] == pytest.approx(0.65, abs=0.03)
    # The printed table is the written calibration's.
    ring = f"{1e3 * thresholds['left'].finger_m[2]:.1f} mm"
    assert ring in next(line for line in captured.out.splitlines() if "left   ring" in line)

    calibrated, default = _env(**kwargs), _env()
    assert calibrated.interface.laws["left"].thresholds == thresholds["left"]
    s, h = thresholds["left"].finger_m, thresholds["left"].finger_hysteresis_m
    fist = SUBJECT["left"]["fist"]
    # The subject's fist (7 cm) engages the calibrated env, not the default one.
    assert _mode(calibrated, "left", fist, (0.0, 0.0, 0.0)) is Mode.BASE_LINEAR
    assert _mode(default, "left", fist, (0.0, 0.0, 0.0)) is Mode.OFF
    # Ring and pinky just below their thresholds engage (index, middle open: yaw); just above
    # threshold + hysteresis they release.
    below = (0.12, 0.12, s[2] - 0.001, s[3] - 0.001)
    above = (0.12, 0.12, s[2] + h + 0.001, s[3] + h + 0.001)
    env = _env(**kwargs)
    assert _mode(env, "left", above, (0.0, 0.0, 0.0)) is Mode.OFF
    assert _mode(env, "left", below, (0.0, 0.0, 0.0)) is Mode.BASE_YAW
    assert _mode(env, "left", above, (0.0, 0.0, 0.0)) is Mode.OFF
    # The thumb on the axis calibrated: yaw just above its threshold is the arm, pitch is not.
    up = thresholds["left"].thumb_rad[2]
    assert _mode(env, "left", fist, (0.0, 0.0, up + 0.01)) is Mode.ARM
    assert _mode(env, "left", fist, (0.0, 1.1, 0.0)) is Mode.BASE_LINEAR  # the default's up

    # The frames the command read replay to the same calibration, bit for bit.
    again = tmp_path / "again"
    again.mkdir()
    seen = tmp_path / "seen.csv"
    argv = ["calibrate", "--env", ENV_ID, "--source", f"csv:{seen}", "--out", str(again / "s.json")]
    assert main([*argv, *SCHEDULE, "--max-age", "0"]) == 0
    assert (again / "s.json").read_text() == out.read_text()


def test_a_fist_that_never_closes_the_index_is_refused_and_nothing_is_written(tmp_path, capsys):
    env = _env()
    session = _cued_session(env, never_close=(0,))
    seen = tmp_path / "seen.csv"
    rc, out = _calibrate(tmp_path, session, "--record", str(seen))
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists()
    assert "left hand: the fist does not close ['index'] by 5 mm" in err
    # --record keeps what was read, the refused session too: every frame of the schedule.
    recorded = read_channels(seen, env.action_names)
    assert len(recorded.time) == len(session.time) == round(3 * 3.0 / env.dt)  # 3 cues of 1 + 2 s
    np.testing.assert_array_equal(recorded.values[:5], session.values[:5])


def test_calibrate_takes_the_sources_options_and_refuses_the_simulated_operator(tmp_path, capsys):
    out = tmp_path / "subject.json"
    assert main(["calibrate", "--source", "scripted", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "calibrate reads a person, from a recorded or live source" in err
    assert "unknown source" not in err and not out.exists()
    # collect's source options, with the same help (one definition).
    parser = build_parser()
    argv = ["--source", "bvh:take.bvh", "--bvh-unit", "0.001", "--max-age", "0"]
    args = parser.parse_args(["calibrate", *argv, "--out", str(out)])
    assert args.bvh_unit == 0.001 and args.max_age == 0.0 and not args.raw_emg
    helps = {}
    for command in ("collect", "calibrate"):
        sub = parser._subparsers._group_actions[0].choices[command]
        helps[command] = {
            a.dest: a.help for a in sub._actions if a.dest in ("bvh_unit", "max_age", "raw_emg")
        }
    assert helps["collect"] == helps["calibrate"] and "bvh" in helps["calibrate"]["max_age"]


def test_a_source_that_fails_to_open_closes_the_env(tmp_path, capsys, monkeypatch):
    closed = []

    def make(env_id, **kwargs):
        env = gym_make(env_id, **kwargs)
        close = env.close
        env.close = lambda: (closed.append(env_id), close())
        return env

    gym_make = gym.make
    monkeypatch.setattr(gym, "make", make)
    argv = ["calibrate", "--source", f"csv:{tmp_path / 'none.csv'}", "--out", str(tmp_path / "o")]
    assert main(argv) == 1 and "none.csv does not exist" in capsys.readouterr().err
    assert closed == [ENV_ID]


def test_a_fist_let_go_during_its_cue_is_refused(tmp_path, capsys):
    env = _env()
    # Opened after 65 % of the hold: the median is still a fist, but a third of the settled
    # samples read open.
    rc, out = _calibrate(tmp_path, _cued_session(env, held=0.65))
    err = capsys.readouterr().err
    assert rc == 1 and not out.exists()
    assert "left hand: the fist pose was held in only" in err


def test_a_recording_shorter_than_the_schedule_and_an_env_without_a_plan_are_refused(
    tmp_path, capsys
):
    env = _env()
    session = _cued_session(env)
    short = ChannelRecording(session.time[:300], session.values[:300], session.names)
    rc, out = _calibrate(tmp_path, short)
    assert rc == 1 and "the cued session takes 9.00 s" in capsys.readouterr().err
    argv = ["calibrate", "--env", "bimanual_gym/ShelfBricks-v0", "--source", "csv:x.csv"]
    assert main([*argv, "--out", str(out)]) == 1
    assert "KinectSkeleton has no guided calibration" in capsys.readouterr().err


def test_the_python_function_takes_any_source_and_leaves_countdowns_out():
    env = gym.make(ENV_ID)
    lines: list[str] = []
    schedule = CueSchedule(countdown_s=1.0, hold_s=2.0, settle_s=0.5)
    result, frames = run_calibration(
        env, RecordingSource(_cued_session(env.unwrapped)), schedule, say=lines.append
    )
    assert lines[0].startswith("cue 1/3") and lines[-1] == "done"
    # At 60 Hz: cue i's hold is [i·3 s + 1 s, (i + 1)·3 s), its first 0.5 s left out.
    assert schedule.holds(3, 1 / 60) == [slice(90, 180), slice(270, 360), slice(450, 540)]
    assert frames.values.shape == (540, len(env.unwrapped.action_names))
    # The countdown frames show the previous pose: fitting them as the cue would fail.
    u = env.unwrapped
    cols = [u.action_names.index(f"left/finger_distance/{f}") for f in FINGERS]
    thumb = [u.action_names.index(f"left/thumb_euler/{a}") for a in "xyz"]
    countdown_of_fist = frames.values[180:240]
    with pytest.raises(ValueError, match="does not close"):
        calibrate_with_margins(
            frames.values[30:120, cols],
            countdown_of_fist[:, cols],
            countdown_of_fist[:, thumb],
            frames.values[450:540, thumb],
        )
    left = result.env_kwargs["operator"].thresholds["left"]
    assert 0.09 < left.finger_m[2] < 0.095


# -- 000's armbands ---------------------------------------------------------------------------
ARMBAND_ENV = "bimanual_gym/BoxPickPlace-v0"


def _armband_session(env, mounting, stiffen=1.0):
    """The simulated subject's cued armband session (the cues of ArmbandCalibration) on the
    1 s countdown, 2 s hold schedule at 50 Hz: the IMUs read through ``mounting`` (askew), the
    envelopes the subject's patterns with 10 % noise; during a countdown the previous pose.
    ``stiffen``: the co-contraction's effort (0: never stiffened)."""
    from bimanual_gym.inputs.calibration import DOWN, FORWARD, ArmbandCalibration
    from bimanual_gym.interface.gestures import Gesture
    from bimanual_gym.interface.myo_armbands import SEGMENTS
    from bimanual_gym.policies import OperatorParams

    subject, rng = OperatorParams(), np.random.default_rng(3)
    rest_emg = np.full(8, subject.emg_rest)
    pods = np.arange(8)

    def held_motion(center_pod):  # a forearm motion centred on one pod (docs/inputs.md)
        ring = np.minimum((pods - center_pod) % 8, (center_pod - pods) % 8)
        return subject.emg_rest + 0.6 * subject.gesture_envelope * np.exp(-0.5 * ring**2 / 0.8)

    poses = {  # cue: (segment orientations, upper-arm envelope, forearm envelope)
        "forward": (FORWARD, rest_emg, subject.forearm_pattern(Gesture.REST)),
        "down": (DOWN, rest_emg, subject.forearm_pattern(Gesture.REST)),
        "stiffen": (FORWARD, rest_emg + stiffen * subject.upper_arm_gains(), rest_emg),
        "rest": (FORWARD, rest_emg, subject.forearm_pattern(Gesture.REST)),
        "fist": (FORWARD, rest_emg, subject.forearm_pattern(Gesture.FIST)),
        "spread": (FORWARD, rest_emg, subject.forearm_pattern(Gesture.SPREAD)),
        "wrist_flexion": (FORWARD, rest_emg, held_motion(2)),
        "wrist_extension": (FORWARD, rest_emg, held_motion(6)),
    }
    names = env.action_names
    index = {n: i for i, n in enumerate(names)}
    countdown, hold = round(1.0 / env.dt), round(2.0 / env.dt)
    rows, previous = [], "forward"
    for cue in ArmbandCalibration.cues:
        for k in range(countdown + hold):
            segments, upper, fore = poses[previous if k < countdown else cue.name]
            row = np.empty(len(names))
            for side in ("left", "right"):
                for seg in SEGMENTS:
                    q = mounting.sensor_quat(np.array(segments[seg], dtype=float), seg)
                    for a, v in zip("wxyz", q, strict=True):
                        row[index[f"{side}/{seg}_imu/{a}"]] = v
                for part, level in (("upper_arm", upper), ("forearm", fore)):
                    noisy = level * (1.0 + 0.1 * rng.standard_normal(8))
                    for i in range(8):
                        row[index[f"{side}/{part}_emg/{i}"]] = max(noisy[i], 0.0)
            rows.append(row)
        previous = cue.name
    return ChannelRecording(np.arange(len(rows)) * env.dt, np.array(rows), names)


def _askew():
    from bimanual_gym.geometry import axis_angle_to_quat
    from bimanual_gym.interface.arm_kinematics import ImuMounting

    return ImuMounting(
        upper_arm_mount_quat_wxyz=tuple(axis_angle_to_quat([0, 0, 1], 0.4)),
        forearm_mount_quat_wxyz=tuple(axis_angle_to_quat([1, 0, 0], -0.3)),
        upper_arm_heading_rad=0.8,
        forearm_heading_rad=-1.2,
        hand_heading_rad=2.0,
    )


def test_the_armbands_guided_calibration_measures_the_mounting_and_the_emg(tmp_path, capsys):
    from bimanual_gym.interface.gestures import Gesture

    env = gym.make(ARMBAND_ENV).unwrapped
    mounting = _askew()
    path = write_channels(tmp_path / "cued.csv", _armband_session(env, mounting))
    out = tmp_path / "subject.json"
    argv = ["calibrate", "--env", ARMBAND_ENV, "--source", f"csv:{path}", "--out", str(out)]
    assert main([*argv, *SCHEDULE]) == 0, capsys.readouterr().err
    assert "cue 3/8: both arms stiffened" in capsys.readouterr().err
    operator = load_env_kwargs(out)["operator"]
    for side in ("left", "right"):
        fitted = operator.arm(side).mounting
        for seg, q in (("upper_arm", (1.0, 0, 0, 0)), ("forearm", (0.0, 1, 0, 0))):
            reading = mounting.sensor_quat(np.array(q), seg)
            assert abs(fitted.segment_quat(reading, seg) @ np.array(q)) > 0.999
    # The calibrated env decodes the subject: relaxed s_a 0, a full co-contraction s_a ~1, the
    # subject's fist a fist.
    calibrated = gym.make(ARMBAND_ENV, operator=operator).unwrapped
    calibrated.reset(seed=0)
    session = _armband_session(calibrated, mounting)
    steps = {"down": 290, "stiffen": 440, "fist": 740}  # late in each cue's hold (150 a cue)
    for cue, k in steps.items():
        for j in range(k - 40, k):
            calibrated.step(session.values[j])
        state = calibrated.operator_state["left"]
        if cue == "down":
            assert state.stiffness_index < 0.1
        elif cue == "stiffen":
            assert state.stiffness_index > 0.8
        else:
            assert state.gesture is Gesture.FIST


def test_an_armband_session_without_the_co_contraction_is_refused(tmp_path, capsys):
    env = gym.make(ARMBAND_ENV).unwrapped
    path = write_channels(tmp_path / "cued.csv", _armband_session(env, _askew(), stiffen=0.0))
    out = tmp_path / "subject.json"
    argv = ["calibrate", "--env", ARMBAND_ENV, "--source", f"csv:{path}", "--out", str(out)]
    assert main([*argv, *SCHEDULE]) == 1 and not out.exists()
    assert "left arm: need 0 <= a_rest < a_max" in capsys.readouterr().err


def test_a_live_cued_session_over_lsl_and_its_record_replay_to_the_same_calibration(
    pylsl, tmp_path, monkeypatch, capsys
):
    """``--source lsl`` (the suit's streams, on the loopback: each read first pushes the
    session's frame of that instant), paced by the wall clock; the frames it read, written by
    ``--record``, give the same JSON bit for bit."""
    from bimanual_gym import inputs
    from bimanual_gym.inputs.mocap import mocap_streams

    env = _env()
    session = _cued_session(env)
    streams = mocap_streams()
    outlets = {
        s.name: pylsl.StreamOutlet(
            pylsl.StreamInfo(s.name, s.type, len(s.channels), 60.0, pylsl.cf_double64, s.name)
        )
        for s in streams
    }
    index = {n: i for i, n in enumerate(env.action_names)}

    def push(t: float) -> None:
        frame = session.values[min(round(t / env.dt), len(session.time) - 1)]
        for s in streams:
            outlets[s.name].push_sample(frame[[index[c] for c in s.channels]].tolist())

    read = inputs.LslSource.read
    monkeypatch.setattr(inputs.LslSource, "read", lambda self, t=0.0: (push(t), read(self, t))[1])
    live, seen = tmp_path / "live.json", tmp_path / "seen.csv"
    argv = ["calibrate", "--env", ENV_ID, "--source", "lsl", "--out", str(live)]
    assert main([*argv, *SCHEDULE, "--record", str(seen)]) == 0, capsys.readouterr().err
    thresholds = load_env_kwargs(live)["operator"].thresholds
    for hand in HANDS:
        mid = (np.array(SUBJECT[hand]["open"]) + SUBJECT[hand]["fist"]) / 2
        np.testing.assert_allclose(thresholds[hand].finger_m, mid, atol=0.002)
    again = tmp_path / "again.json"
    argv = ["calibrate", "--env", ENV_ID, "--source", f"csv:{seen}", "--out", str(again)]
    assert main([*argv, *SCHEDULE, "--max-age", "0"]) == 0  # its dropouts passed on as read
    assert again.read_text() == live.read_text()
