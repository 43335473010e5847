"""The 000 Myo armband interface (bimanual_gym.interface.myo_armbands), used directly, no env.

Hand-computed cases from 000: eq. 1 (hand position from the segment orientations), eq. 2 (the
stiffness index), §II-C (the fist / spread relay with hysteresis), plus the per-channel bad-input
handling of the module docstring at the interface level.
"""

from __future__ import annotations

import numpy as np
import pytest

from bimanual_gym.channels import SIDES
from bimanual_gym.envs.box_pick_place import BoxPickPlace
from bimanual_gym.geometry import axis_angle_to_quat, mat_to_quat, quat_angle, quat_mul, rot_y
from bimanual_gym.interface.arm_kinematics import Anthropometry
from bimanual_gym.interface.gestures import Gesture, GestureCalibration, GestureRelay
from bimanual_gym.interface.myo_armbands import (
    NOMINAL_A_MAX,
    ArmCalibration,
    MyoArmbands,
    MyoConfig,
    myo_layout,
)

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
SEGMENTS = ("upper_arm", "forearm", "hand")

# Distinct segment lengths (and an off-centre torso), so a swapped segment or a hard-coded
# default shows in the hand-computed positions.
ANTHRO = Anthropometry(
    upper_arm_m=0.31,
    forearm_m=0.23,
    hand_m=0.07,
    shoulder_width_m=0.40,
    shoulder_center_world=(0.05, 0.0, 0.50),
)
# quat_angle resolves only ~1e-8 rad near zero (arccos near 1).
ANGLE_TOL_RAD = 1e-7
SHOULDER = {"left": np.array([0.05, 0.20, 0.50]), "right": np.array([0.05, -0.20, 0.50])}


def interface(**kwargs) -> MyoArmbands:
    """Eq. 1 and the EMG decoding sample by sample: no engage blend (tested on its own)."""
    return MyoArmbands(MyoConfig(anthropometry=ANTHRO, engage=False, **kwargs))


def identity_action(myo: MyoArmbands) -> np.ndarray:
    """All segments at identity orientation (arm straight forward), EMG 0."""
    action = np.zeros(56)
    for side in SIDES:
        for seg in SEGMENTS:
            action[myo.layout.slice(f"{side}/{seg}_imu")] = IDENTITY
    return action


def set_emg(myo, action, side, segment, values) -> np.ndarray:
    action = action.copy()
    action[myo.layout.slice(f"{side}/{segment}_emg")] = values
    return action


def forearm(close: float = 0.0, extend: float = 0.0, close_ch: int = 0, extend_ch: int = 4):
    env = np.zeros(8)
    env[close_ch] = close
    env[extend_ch] = extend
    return env


# -- layout ------------------------------------------------------------------------------------


def test_layout_has_56_channels_in_the_documented_order():
    expected = []
    for side in SIDES:
        for seg in SEGMENTS:
            expected += [f"{side}/{seg}_imu/{axis}" for axis in "wxyz"]
        for seg in ("upper_arm", "forearm"):
            expected += [f"{side}/{seg}_emg/{i}" for i in range(8)]
    layout = myo_layout()
    assert layout.size == 56
    assert layout.names == tuple(expected)
    assert MyoArmbands().action_names == tuple(expected)
    assert layout.slice("right/upper_arm_imu") == slice(28, 32)
    assert layout.slice("left/forearm_emg") == slice(20, 28)


def test_layout_bounds():
    space = myo_layout().space()
    names = myo_layout().names
    for i, name in enumerate(names):
        if "_imu/" in name:
            assert (space.low[i], space.high[i]) == (-1.0, 1.0), name
        else:
            assert (space.low[i], space.high[i]) == (0.0, 1.0), name
    np.testing.assert_array_equal(myo_layout().indices("quat"), [*range(0, 12), *range(28, 40)])


def test_layout_marks_emg_channels_as_emg():
    np.testing.assert_array_equal(myo_layout().indices("emg"), [*range(12, 28), *range(40, 56)])


# -- eq. 1: hand pose ----------------------------------------------------------------------------


def test_identity_segments_put_each_hand_straight_forward():
    myo = interface()
    states, faults = myo.decode(identity_action(myo))
    assert faults == ()
    reach = 0.31 + 0.23 + 0.07  # l_u + l_f + l_h
    for side in SIDES:
        np.testing.assert_allclose(
            states[side].hand_pos, SHOULDER[side] + [reach, 0.0, 0.0], atol=1e-15
        )
        np.testing.assert_allclose(states[side].hand_quat_wxyz, IDENTITY, atol=1e-15)


def test_default_shoulders_hand_computed():
    """Default anthropometry: shoulders at (0, ±0.38/2, 0.35), reach 0.30 + 0.27 + 0.09."""
    myo = MyoArmbands()
    states, _ = myo.decode(identity_action(myo))
    np.testing.assert_allclose(states["left"].hand_pos, [0.66, 0.19, 0.35], atol=1e-15)
    np.testing.assert_allclose(states["right"].hand_pos, [0.66, -0.19, 0.35], atol=1e-15)


def test_each_segment_orientation_moves_its_own_link():
    """Upper arm hanging down (90° about y: x -> -z), forearm forward, hand turned 90° to the
    left (about z: x -> y): l_h = l_s + [0, 0, -l_u] + [l_f, 0, 0] + [0, l_h, 0] (eq. 1)."""
    myo = interface()
    action = identity_action(myo)
    upper_down = mat_to_quat(rot_y(np.pi / 2))
    hand_left = axis_angle_to_quat([0.0, 0.0, 1.0], np.pi / 2)
    action[myo.layout.slice("right/upper_arm_imu")] = upper_down
    action[myo.layout.slice("right/hand_imu")] = hand_left
    states, _ = myo.decode(action)
    np.testing.assert_allclose(
        states["right"].hand_pos, SHOULDER["right"] + [0.23, 0.07, -0.31], atol=1e-12
    )
    assert quat_angle(states["right"].hand_quat_wxyz, hand_left) < ANGLE_TOL_RAD
    # The left arm did not move.
    np.testing.assert_allclose(
        states["left"].hand_pos, SHOULDER["left"] + [0.61, 0.0, 0.0], atol=1e-15
    )


def test_action_for_then_decode_round_trips_the_box_pick_place_home_poses():
    poses = BoxPickPlace().home_hand_poses
    myo = MyoArmbands(MyoConfig(engage=False))
    action = myo.action_for(poses)
    assert action.shape == (56,)
    assert myo_layout().space().contains(action)
    states, faults = myo.decode(action)
    assert faults == ()
    for side in SIDES:
        pos, quat_wxyz = poses[side]
        np.testing.assert_allclose(states[side].hand_pos, pos, atol=1e-9)
        assert quat_angle(states[side].hand_quat_wxyz, quat_wxyz) < ANGLE_TOL_RAD
        assert states[side].stiffness_index == 0.0  # relaxed operator
        assert states[side].gesture == Gesture.REST


def test_action_for_then_decode_round_trips_reachable_poses():
    rng = np.random.default_rng(0)
    home = BoxPickPlace().home_hand_poses
    myo = MyoArmbands(MyoConfig(engage=False))
    for _ in range(20):
        poses = {}
        for side in SIDES:
            pos, quat_wxyz = home[side]
            axis = rng.normal(size=3)
            turn = axis_angle_to_quat(axis / np.linalg.norm(axis), rng.uniform(0.0, 0.4))
            poses[side] = (pos + rng.uniform(-0.08, 0.08, size=3), quat_mul(turn, quat_wxyz))
        states, _ = myo.decode(myo.action_for(poses))
        for side in SIDES:
            np.testing.assert_allclose(states[side].hand_pos, poses[side][0], atol=1e-9)
            assert quat_angle(states[side].hand_quat_wxyz, poses[side][1]) < ANGLE_TOL_RAD


# -- eq. 2: stiffness index ---------------------------------------------------------------------


def test_stiffness_index_is_sum_over_a_max_nominal():
    myo = interface()
    upper = [0.01, 0.02, 0.03, 0.04, 0.0, 0.0, 0.0, 0.05]  # sum 0.15
    action = set_emg(myo, identity_action(myo), "left", "upper_arm", upper)
    states, _ = myo.decode(action)
    assert NOMINAL_A_MAX == 0.5  # 8 channels x 0.0625 of full scale (real Myo armbands)
    assert states["left"].stiffness_index == pytest.approx(0.15 / 0.5)
    assert states["right"].stiffness_index == 0.0  # arms are independent


def test_stiffness_index_uses_the_arm_calibration_and_only_the_upper_arm():
    myo = interface(left=ArmCalibration(a_max=2.5), right=ArmCalibration(a_max=0.8))
    action = identity_action(myo)
    action = set_emg(myo, action, "left", "upper_arm", [0.1, 0.2, 0.3, 0.4, 0.0, 0.0, 0.0, 0.5])
    action = set_emg(myo, action, "right", "upper_arm", np.full(8, 0.05))
    action = set_emg(myo, action, "left", "forearm", np.full(8, 0.9))  # must not count
    states, _ = myo.decode(action)
    assert states["left"].stiffness_index == pytest.approx(1.5 / 2.5)
    assert states["right"].stiffness_index == pytest.approx(0.4 / 0.8)


def test_stiffness_index_saturates_at_one():
    myo = interface()
    action = set_emg(myo, identity_action(myo), "right", "upper_arm", np.full(8, 0.9))  # 7.2/0.5
    states, _ = myo.decode(action)
    assert states["right"].stiffness_index == 1.0
    action = set_emg(myo, action, "right", "upper_arm", np.full(8, 0.0625))  # exactly a_max
    states, _ = myo.decode(action)
    assert states["right"].stiffness_index == pytest.approx(1.0)


# -- §II-C: gestures ----------------------------------------------------------------------------


def decode_gesture(myo, side, envelope) -> Gesture:
    states, _ = myo.decode(set_emg(myo, identity_action(myo), side, "forearm", envelope))
    return states[side].gesture


@pytest.mark.parametrize("side", SIDES)
def test_gesture_fist_spread_and_hysteresis_through_decode(side):
    myo = interface()
    other = "right" if side == "left" else "left"
    assert decode_gesture(myo, side, forearm()) == Gesture.REST
    assert decode_gesture(myo, side, forearm(close=0.10)) == Gesture.FIST
    # Between th_min = 0.03 and th_max = 0.06 (the defaults): held while the gesture is on ...
    assert decode_gesture(myo, side, forearm(close=0.04)) == Gesture.FIST
    assert decode_gesture(myo, side, forearm(close=0.02)) == Gesture.REST
    # ... but not enough to start one from rest.
    assert decode_gesture(myo, side, forearm(close=0.04)) == Gesture.REST
    assert decode_gesture(myo, side, forearm(extend=0.10)) == Gesture.SPREAD
    assert decode_gesture(myo, side, forearm(extend=0.04)) == Gesture.SPREAD
    assert decode_gesture(myo, side, forearm()) == Gesture.REST
    assert decode_gesture(myo, side, forearm(extend=0.04)) == Gesture.REST
    # The dominant channel decides (000 §II-C text): a_c > a_e -> fist, else spread.
    assert decode_gesture(myo, side, forearm(close=0.10, extend=0.08)) == Gesture.FIST
    assert decode_gesture(myo, side, forearm(close=0.08, extend=0.10)) == Gesture.SPREAD
    # The other arm's relay never moved.
    states, _ = myo.decode(identity_action(myo))
    assert states[other].gesture == Gesture.REST


def test_gesture_ignores_the_other_channels_and_reset_clears_the_relay():
    myo = interface()
    envelope = np.full(8, 0.9)
    envelope[[0, 4]] = 0.0
    assert decode_gesture(myo, "left", envelope) == Gesture.REST
    assert decode_gesture(myo, "left", forearm(close=0.10)) == Gesture.FIST
    myo.reset()
    assert decode_gesture(myo, "left", forearm(close=0.04)) == Gesture.REST  # th back at th_max


def rotated_armband_recording(roll: int, seed: int = 0):
    """A labelled forearm recording (000 §II-C) of a user whose closing muscles sit under pod 0
    and extending muscles under pod 4 of a correctly worn armband, with the armband rotated by
    ``roll`` pods; plus a stiffening trial of the upper arm (000 §IV-A)."""
    rng = np.random.default_rng(seed)
    labels = np.repeat([Gesture.REST, Gesture.FIST, Gesture.SPREAD, Gesture.REST], 50)
    forearm_emg = rng.uniform(0.0, 0.05, size=(labels.size, 8))
    fist, spread = labels == Gesture.FIST, labels == Gesture.SPREAD
    forearm_emg[fist, 0] = rng.uniform(0.55, 0.65, size=fist.sum())
    forearm_emg[fist, 1] = 0.2  # some cross-talk on the neighbouring pod
    forearm_emg[spread, 4] = rng.uniform(0.55, 0.65, size=spread.sum())
    forearm_emg[spread, 5] = 0.2
    stiffening = rng.uniform(0.0, 0.3, size=(100, 8))
    stiffening[17] = 0.7  # one maximal co-contraction sample
    return stiffening, np.roll(forearm_emg, roll, axis=1), labels


def test_calibration_from_recordings_follows_a_rotated_armband():
    stiffening, gesture_emg, labels = rotated_armband_recording(roll=3)
    calibration = ArmCalibration.from_recordings(stiffening, gesture_emg, labels, settle_samples=0)
    assert calibration.gestures.close_channel == 3
    assert calibration.gestures.extend_channel == 7
    assert calibration.a_max == pytest.approx(8 * 0.7)  # eq. 2: Σ_i max_t a_i(t)
    assert 0.05 < calibration.gestures.th_min < calibration.gestures.th_max < 0.55

    myo = interface(left=calibration)
    assert decode_gesture(myo, "left", forearm(close=0.6, close_ch=3, extend_ch=7)) == Gesture.FIST
    assert decode_gesture(myo, "left", forearm(close_ch=3, extend_ch=7)) == Gesture.REST
    spread = forearm(extend=0.6, close_ch=3, extend_ch=7)
    assert decode_gesture(myo, "left", spread) == Gesture.SPREAD
    assert decode_gesture(myo, "left", forearm(close_ch=3, extend_ch=7)) == Gesture.REST
    # The default pods now see nothing of the user's gestures.
    assert decode_gesture(myo, "left", forearm(close=0.6)) == Gesture.REST
    assert decode_gesture(myo, "left", forearm(extend=0.6)) == Gesture.REST
    # The uncalibrated right arm still uses the defaults.
    assert decode_gesture(myo, "right", forearm(close=0.6)) == Gesture.FIST
    # And the calibrated a_max is the one in the stiffness index: 8 x 0.35 / 5.6 = 0.5.
    states, _ = myo.decode(
        set_emg(myo, identity_action(myo), "left", "upper_arm", np.full(8, 0.35))
    )
    assert states["left"].stiffness_index == pytest.approx(0.5)


# -- validation ---------------------------------------------------------------------------------


@pytest.mark.parametrize("a_max", [0.0, -1.0, np.nan, np.inf])
def test_arm_calibration_rejects_bad_a_max(a_max):
    with pytest.raises(ValueError, match="a_max"):
        ArmCalibration(a_max=a_max)


def test_unknown_side_rejected():
    with pytest.raises(ValueError, match="unknown side 'middle'") as excinfo:
        MyoConfig().arm("middle")
    assert "left" in str(excinfo.value) and "right" in str(excinfo.value)


def test_gesture_calibration_channels_validated():
    with pytest.raises(ValueError):
        ArmCalibration(gestures=GestureCalibration(close_channel=8))
    with pytest.raises(ValueError):
        ArmCalibration(gestures=GestureCalibration(close_channel=2, extend_channel=2))


# -- bad input at the interface level (module docstring) -----------------------------------------


def test_sanitize_normalises_slightly_non_unit_quaternions_without_a_fault():
    myo = interface()
    action = identity_action(myo)
    q = np.array([0.6, 0.8, 0.0, 0.0]) * 1.05  # norm 1.05 (fixed-point sensor)
    action[myo.layout.slice("left/forearm_imu")] = q
    clean, faults = myo.sanitize(action)
    assert faults == ()
    np.testing.assert_allclose(clean[myo.layout.slice("left/forearm_imu")], [0.6, 0.8, 0, 0])
    # The caller's array is not modified.
    np.testing.assert_array_equal(action[myo.layout.slice("left/forearm_imu")], q)


@pytest.mark.parametrize("norm", [0.5, 1.5])
def test_quaternion_norm_at_the_documented_bounds_is_accepted(norm):
    """A dropout only when the norm is *outside* [0.5, 1.5] (module docstring)."""
    myo = interface()
    action = identity_action(myo)
    action[myo.layout.slice("left/hand_imu")] = [norm, 0.0, 0.0, 0.0]
    clean, faults = myo.sanitize(action)
    assert faults == ()
    np.testing.assert_array_equal(clean[myo.layout.slice("left/hand_imu")], IDENTITY)


@pytest.mark.parametrize("norm", [0.4999, 1.5001])
def test_quaternion_norm_just_outside_the_bounds_is_a_dropout(norm):
    myo = interface()
    action = identity_action(myo)
    action[myo.layout.slice("left/hand_imu")] = [0.0, norm, 0.0, 0.0]
    clean, faults = myo.sanitize(action)
    assert faults == tuple(f"left/hand_imu/{a}" for a in "wxyz")
    np.testing.assert_array_equal(clean[myo.layout.slice("left/hand_imu")], IDENTITY)  # held


def test_emg_at_the_bounds_is_accepted():
    myo = interface()
    action = set_emg(myo, identity_action(myo), "left", "upper_arm", [0, 1, 0, 1, 0, 1, 0, 1])
    _, faults = myo.sanitize(action)
    assert faults == ()


def test_before_the_first_valid_sample_segments_hold_the_home_posture():
    home = BoxPickPlace().home_hand_poses
    myo = MyoArmbands()
    myo.reset(home)
    states, faults = myo.decode(np.full(56, np.nan))
    assert set(faults) == set(myo.action_names)
    for side in SIDES:
        np.testing.assert_allclose(states[side].hand_pos, home[side][0], atol=1e-9)
        assert quat_angle(states[side].hand_quat_wxyz, home[side][1]) < ANGLE_TOL_RAD
        assert states[side].stiffness_index == 0.0  # EMG holds 0 before the first sample
        assert states[side].gesture == Gesture.REST


def test_a_held_segment_combines_with_live_segments():
    """Forearm dead: eq. 1 with the forearm's last valid orientation and the other segments'
    new ones. Upper arm turned down in the bad sample, forearm last seen pointing down too:
    l_h = l_s + [0, 0, -l_u] + [0, 0, -l_f] + [l_h, 0, 0]."""
    myo = interface()
    down = mat_to_quat(rot_y(np.pi / 2))
    action = identity_action(myo)
    action[myo.layout.slice("left/forearm_imu")] = down
    myo.decode(action)
    action[myo.layout.slice("left/upper_arm_imu")] = down
    action[myo.layout.slice("left/forearm_imu")] = [0.0, 0.0, 0.0, 0.0]  # dead sensor
    states, faults = myo.decode(action)
    assert faults == tuple(f"left/forearm_imu/{a}" for a in "wxyz")
    np.testing.assert_allclose(
        states["left"].hand_pos, SHOULDER["left"] + [0.07, 0.0, -0.54], atol=1e-12
    )


def test_a_held_emg_channel_keeps_its_own_last_value():
    """Channel 3 spikes to 7.0 while the others rise from 0.02 to 0.03: the index uses 0.02 for
    channel 3 and the new 0.03 elsewhere, (7 x 0.03 + 0.02) / 0.5 = 0.46."""
    myo = interface()
    action = set_emg(myo, identity_action(myo), "left", "upper_arm", np.full(8, 0.02))
    states, _ = myo.decode(action)
    assert states["left"].stiffness_index == pytest.approx(0.32)
    spiked = np.full(8, 0.03)
    spiked[3] = 7.0
    states, faults = myo.decode(set_emg(myo, action, "left", "upper_arm", spiked))
    assert faults == ("left/upper_arm_emg/3",)
    assert states["left"].stiffness_index == pytest.approx(0.46)


def test_state_vector_is_the_operator_state_row_of_each_arm():
    """The row cached at decode and the one built from a given state agree, in layout order."""
    from bimanual_gym.interface.myo_state import myo_state_row

    myo = MyoArmbands()
    action = myo.action_for({s: (SHOULDER[s] + [0.4, 0.0, -0.2], IDENTITY) for s in SIDES})
    action[myo.layout.slice("left/upper_arm_emg")] = 0.3
    action[myo.layout.slice("right/forearm_emg")] = 0.9
    states, _ = myo.decode(action)
    expected = [v for s in SIDES for v in myo_state_row(states[s])]
    assert myo.state_vector(states).tolist() == expected
    assert myo.state_vector(dict(states)).tolist() == expected  # not the decoded object
    assert len(expected) == myo.state_layout.size


# -- a calibrated subject's IMU mounting (issue 12, point 1) -------------------------------------


def real_mounting(seed: int):
    """A mounting as a real subject's two-pose calibration gives it: every armband turned on
    its segment and every IMU frame with its own heading."""
    from bimanual_gym.geometry import rotvec_to_quat
    from bimanual_gym.interface.arm_kinematics import ImuMounting

    rng = np.random.default_rng(seed)
    return ImuMounting(
        **{
            f"{seg}_mount_quat_wxyz": tuple(rotvec_to_quat(rng.uniform(-1.5, 1.5, 3)))
            for seg in SEGMENTS
        },
        **{f"{seg}_heading_rad": float(rng.uniform(-np.pi, np.pi)) for seg in SEGMENTS},
    )


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_action_for_goes_through_a_calibrated_mounting(seed):
    """home_action of a calibrated subject decodes to the home pose (it decoded up to 34 cm
    away when action_for ignored the mounting)."""
    poses = BoxPickPlace().home_hand_poses
    myo = MyoArmbands(
        MyoConfig(
            left=ArmCalibration(mounting=real_mounting(seed)),
            right=ArmCalibration(mounting=real_mounting(seed + 10)),
            engage=False,
        )
    )
    action = myo.action_for(poses)
    assert not np.allclose(action, MyoArmbands().action_for(poses))  # the readings differ
    states, faults = myo.decode(action)
    assert faults == ()
    for side in SIDES:
        np.testing.assert_allclose(states[side].hand_pos, poses[side][0], atol=1e-9)
        assert quat_angle(states[side].hand_quat_wxyz, poses[side][1]) < ANGLE_TOL_RAD


def test_a_sensor_dead_from_the_start_holds_the_home_posture_of_a_calibrated_subject():
    poses = BoxPickPlace().home_hand_poses
    myo = MyoArmbands(MyoConfig(left=ArmCalibration(mounting=real_mounting(3))))
    myo.reset(poses)
    action = myo.action_for(poses)
    action[myo.layout.slice("left/forearm_imu")] = 0.0  # dead from the first step
    states, faults = myo.decode(action)
    assert faults == tuple(f"left/forearm_imu/{a}" for a in "wxyz")
    np.testing.assert_allclose(states["left"].hand_pos, poses["left"][0], atol=1e-9)
    # reset() without poses: the dead sensors hold segments at the identity orientation
    myo.reset()
    states, _ = myo.decode(np.full(56, np.nan))
    np.testing.assert_allclose(
        states["left"].hand_pos, myo._shoulders["left"] + [0.66, 0.0, 0.0], atol=1e-9
    )


# -- engage (issue 12, point 5) -------------------------------------------------------------------


def _engage_interface():
    from bimanual_gym.interface.myo_armbands import ENGAGE_SPEED_M_S

    home = BoxPickPlace().home_hand_poses
    myo = MyoArmbands()
    myo.reset(home)
    return myo, home, ENGAGE_SPEED_M_S


def _poses_moved(home, offset):
    return {side: (pos + offset, quat) for side, (pos, quat) in home.items()}


def test_first_valid_sample_away_from_home_engages_bumplessly():
    """A recording that starts 20 cm from home: the decoded hand moves from home to the
    operator's hand over T = 1.875 x 0.20 / 0.25 = 1.5 s, never faster than 0.25 m/s."""
    myo, home, speed = _engage_interface()
    offset = np.array([0.0, 0.0, 0.20])
    operator = myo.action_for(_poses_moved(home, offset))
    previous = home["left"][0]
    positions = []
    for _ in range(int(1.5 / 0.02)):
        pos = myo.decode(operator)[0]["left"].hand_pos
        step = np.linalg.norm(pos - previous)
        assert step <= speed * 0.02 * (1 + 1e-9)
        positions.append(pos[2] - home["left"][0][2])
        previous = pos
    assert positions[0] > 0.0 and np.all(np.diff(positions) >= 0.0)  # monotone, started moving
    states, _ = myo.decode(operator)  # the blend is over: the operator's pose itself
    np.testing.assert_allclose(states["left"].hand_pos, home["left"][0] + offset, atol=1e-9)
    assert not any(myo.engaging.values())


def test_engage_only_after_a_long_dropout():
    myo, home, _ = _engage_interface()
    here = myo.action_for(home)
    there = myo.action_for(_poses_moved(home, np.array([0.15, 0.0, 0.0])))
    dead = here.copy()
    dead[myo.layout.slice("left/forearm_imu")] = np.nan
    myo.decode(here)
    # A short dropout (0.1 s < ENGAGE_AFTER_DROPOUT_S): the live pose comes back at once.
    for _ in range(5):
        myo.decode(dead)
    states, _ = myo.decode(there)
    np.testing.assert_allclose(states["left"].hand_pos, home["left"][0] + [0.15, 0, 0], atol=1e-9)
    # A long one (0.5 s): the hand held where it was, then engages from there.
    held = states["left"].hand_pos.copy()
    dead = there.copy()
    dead[myo.layout.slice("left/forearm_imu")] = np.nan
    for _ in range(25):
        states, _ = myo.decode(dead)
    np.testing.assert_allclose(states["left"].hand_pos, held, atol=1e-12)
    states, _ = myo.decode(here)  # the operator is back 15 cm away
    assert myo.engaging == {"left": True, "right": False}
    gap = np.linalg.norm(states["left"].hand_pos - held)
    assert 0.0 < gap < 0.25 * 0.02
    np.testing.assert_allclose(states["right"].hand_pos, home["right"][0], atol=1e-9)


def test_engage_off_and_a_start_at_home_take_the_pose_at_once():
    myo, home, _ = _engage_interface()
    states, _ = myo.decode(myo.action_for(home))
    assert not any(myo.engaging.values())
    np.testing.assert_allclose(states["left"].hand_pos, home["left"][0], atol=1e-9)
    off = MyoArmbands(MyoConfig(engage=False))
    off.reset(home)
    far = off.action_for(_poses_moved(home, np.array([0.0, 0.0, 0.2])))
    states, _ = off.decode(far)
    np.testing.assert_allclose(states["left"].hand_pos, home["left"][0] + [0, 0, 0.2], atol=1e-9)


# -- uncalibrated on real EMG (issue 12, point 6) -------------------------------------------------


def _real_looking_actions(myo, n=5):
    from real_myo import RealSubject, motion_recording, rest_recording

    subject = RealSubject(7)
    upper, forearm = rest_recording(subject, 0.5), motion_recording(subject, "rest", 0.5)
    for k in range(n):
        action = identity_action(myo)
        for side in SIDES:
            action[myo.layout.slice(f"{side}/upper_arm_emg")] = upper[4 * k]
            action[myo.layout.slice(f"{side}/forearm_emg")] = forearm[4 * k]
        yield action


def test_uncalibrated_arm_on_real_looking_emg_warns_once():
    import warnings

    myo = interface()
    with pytest.warns(UserWarning, match="nominal EMG calibration") as record:
        for action in _real_looking_actions(myo):
            myo.decode(action)
    assert len([w for w in record if "nominal EMG" in str(w.message)]) == 1
    calibrated = interface(
        left=ArmCalibration(a_max=0.6, a_rest=0.1), right=ArmCalibration(a_max=0.7)
    )
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        for action in _real_looking_actions(calibrated):
            calibrated.decode(action)
        # Channels as a gamepad makes them (equal upper-arm envelopes, held): no warning.
        teleop = interface()
        action = identity_action(teleop)
        for level in (0.1, 0.2, 0.3):
            action[teleop.layout.slice("left/upper_arm_emg")] = level
            action[teleop.layout.slice("left/forearm_emg")] = [0.03 + level] + [0.03] * 7
            teleop.decode(action)


def test_nominal_defaults_fit_a_real_myo():
    """The uncalibrated relay and a_max on real-looking EMG (fists 0.10-0.16 of full scale, rest
    0.010-0.025): rest, fist and spread are read as such (th_max 0.30 read every fist as rest)."""
    from real_myo import RealSubject, motion_recording

    for seed in range(3):
        subject = RealSubject(seed)
        relay = GestureRelay(GestureCalibration())
        for motion, gesture in (
            ("rest", Gesture.REST),
            ("fist", Gesture.FIST),
            ("spread", Gesture.SPREAD),
        ):
            live = [relay.update_from_envelope(row) for row in motion_recording(subject, motion)]
            assert np.mean(np.array(live) == gesture) >= 0.95, (seed, motion)
    assert 0.4 <= NOMINAL_A_MAX <= 0.67
