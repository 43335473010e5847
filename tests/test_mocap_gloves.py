"""002's interface: triggers (eq. 3-4, Fig. 2), the relative-motion law (eq. 1), body-yaw
compensation (eq. 2), calibration, and bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.control.references import BodyVelocityReference, OffsetReference
from bimanual_gym.interface.mocap_gloves import (
    REST_HAND_POS_M,
    MocapConfig,
    MocapGloves,
    Mode,
    local_hand,
    spine_facing,
)
from bimanual_gym.interface.mocap_triggers import (
    TriggerThresholds,
    calibrate,
    fingers_closed,
    thumb_up,
)
from bimanual_gym.interface.operator_command import ArmCommand

IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])
OPEN = (False, False, False)
BASE_LINEAR = (True, False, True)  # ring + pinky, thumb in, index + middle closed
BASE_YAW = (True, False, False)
ARM = (True, True, True)


class Suit:
    """A perfect operator's channels, hand by hand."""

    def __init__(self, gloves: MocapGloves) -> None:
        self.gloves = gloves
        self.pos = {h: np.array(REST_HAND_POS_M[h]) for h in ("left", "right")}
        self.quat = dict.fromkeys(("left", "right"), IDENTITY)
        self.triggers = dict.fromkeys(("left", "right"), OPEN)
        self.spine = IDENTITY

    def step(self):
        action = self.gloves.channels(
            {h: (self.pos[h], self.quat[h]) for h in self.pos}, self.triggers, self.spine
        )
        states, faults = self.gloves.decode(action)
        return states, faults, self.gloves.default_autonomy()(states, {})

    def move(self, hand, delta, steps=5):
        """Move a hand by ``delta`` [m] over ``steps`` samples (a human speed)."""
        for _ in range(steps):
            self.pos[hand] = self.pos[hand] + np.asarray(delta) / steps
            out = self.step()
            assert out[1] == ()
        return out


def _roll(angle: float) -> np.ndarray:
    return np.array([math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0])


def test_both_hands_open_command_nothing():
    suit = Suit(MocapGloves())
    for dx in np.linspace(0.0, 0.3, 10):  # the hands move freely
        suit.pos["left"] = np.array(REST_HAND_POS_M["left"]) + np.array([dx, dx, 0.0])
        states, faults, refs = suit.step()
        assert faults == ()
        assert all(not s.engaged for s in states.values())
        for base in ("a1", "aliengo"):
            assert np.all(refs[base].velocity == 0.0)
        for arm in ("pincher", "viperx"):
            assert not refs[arm].engaged


def test_closed_left_hand_drives_the_a1_forward_by_eq_1():
    config = MocapConfig()
    suit = Suit(MocapGloves(config))
    suit.triggers["left"] = BASE_LINEAR
    states, _, refs = suit.step()
    assert states["left"].mode is Mode.BASE_LINEAR
    assert np.all(refs["a1"].velocity == 0.0)  # the origin is where the hand closed
    _, _, refs = suit.move("left", [0.1, -0.04, 0.05])
    assert isinstance(refs["a1"], BodyVelocityReference)
    np.testing.assert_allclose(refs["a1"].velocity, [0.15, -0.06, 0.0], atol=1e-12)
    assert np.all(refs["aliengo"].velocity == 0.0)  # the right hand is open
    assert not refs["pincher"].engaged


def test_index_middle_open_switches_to_yaw_and_retakes_the_origin():
    config = MocapConfig()
    suit = Suit(MocapGloves(config))
    suit.triggers["right"] = BASE_LINEAR
    suit.step()
    suit.move("right", [0.1, 0.0, 0.0])
    suit.triggers["right"] = BASE_YAW  # 002 §IV: the reference is generated again
    states, _, refs = suit.step()
    assert states["right"].mode is Mode.BASE_YAW
    assert np.all(refs["aliengo"].velocity == 0.0)
    suit.quat["right"] = _roll(0.2)  # rolling the hand: a yaw rate
    _, _, refs = suit.step()
    np.testing.assert_allclose(refs["aliengo"].velocity, [0.0, 0.0, config.yaw_gain * 0.2])


def test_thumbs_up_drives_the_arm_and_opening_index_middle_toggles_the_gripper():
    config = MocapConfig()
    suit = Suit(MocapGloves(config))
    suit.triggers["left"] = ARM
    states, _, refs = suit.step()
    first = states["left"].anchor
    assert states["left"].mode is Mode.ARM and refs["pincher"].engaged
    suit.quat["left"] = _roll(0.1)
    _, _, refs = suit.move("left", [0.04, 0.02, -0.06])
    assert isinstance(refs["pincher"], OffsetReference)
    np.testing.assert_allclose(
        refs["pincher"].offset, [0.02, 0.01, -0.03, 0.1, 0.0, 0.0], atol=1e-12
    )
    assert np.all(refs["a1"].velocity == 0.0)  # arm mode: the base is not driven
    assert refs["pincher"].gripper_closed is False
    suit.triggers["left"] = (True, True, False)  # index + middle open: toggle
    states, _, refs = suit.step()
    assert refs["pincher"].gripper_closed is True and states["left"].anchor == first + 1
    suit.triggers["left"] = ARM  # closing them again re-takes the origin, no toggle
    states, _, refs = suit.step()
    assert refs["pincher"].gripper_closed is True and states["left"].anchor == first + 2
    np.testing.assert_array_equal(refs["pincher"].offset, np.zeros(6))
    suit.triggers["left"] = (True, True, False)
    _, _, refs = suit.step()
    assert refs["pincher"].gripper_closed is False


def test_an_operator_turned_90_degrees_commands_in_their_own_frame():
    suit = Suit(MocapGloves())
    suit.spine = spine_facing(math.pi / 2)  # facing the world's +y
    suit.pos["left"] = local_hand(np.array([0.25, 0.2, 1.0]), -math.pi / 2)  # hand ahead
    suit.triggers["left"] = BASE_LINEAR
    suit.step()
    _, _, refs = suit.move("left", [0.0, 0.1, 0.0])  # forward for them: world +y
    np.testing.assert_allclose(refs["a1"].velocity, [0.15, 0.0, 0.0], atol=1e-12)


def test_eq_2_rotates_by_the_inverse_of_the_spine_yaw():
    h = np.array([0.3, -0.1, 1.2])
    yaw = 0.7
    R = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(local_hand(h, yaw), np.linalg.inv(R) @ h, atol=1e-15)


def test_hysteresis_keeps_a_hovering_finger_from_flickering():
    t = TriggerThresholds()
    s = t.finger_m[0]
    hover = s + np.array([-0.002, 0.003, -0.001, 0.004, 0.002, -0.003, 0.005] * 3)
    closed = np.zeros(4, dtype=bool)
    states = []
    for r in hover:
        closed = fingers_closed(np.full(4, r), closed, t)
        states.append(bool(closed[0]))
    assert states[0] and all(states)  # closed at the first dip, never reopened
    bare = TriggerThresholds(finger_hysteresis_m=0.0)
    closed = np.zeros(4, dtype=bool)
    flips = 0
    for r in hover:
        new = fingers_closed(np.full(4, r), closed, bare)
        flips += int(new[0] != closed[0])
        closed = new
    assert flips > 5  # without it, eq. 3 alone flickers
    assert fingers_closed(np.full(4, s + 0.02), np.ones(4, dtype=bool), t).sum() == 0


def test_thumb_threshold_and_its_hysteresis():
    t = TriggerThresholds()
    assert not thumb_up([0.0, 0.55, 0.0], False, t)
    assert thumb_up([0.0, 0.65, 0.0], False, t)
    assert thumb_up([0.0, 0.55, 0.0], True, t)  # within the hysteresis: still up
    assert not thumb_up([0.0, 0.45, 0.0], True, t)


def test_calibration_puts_thresholds_between_open_and_fist():
    rng = np.random.default_rng(0)
    open_m = 0.1 + 0.003 * rng.standard_normal((60, 4))
    fist = 0.03 + 0.003 * rng.standard_normal((60, 4))
    fist[5] = np.nan  # a dropout in the recording is left out
    thumb_in = 0.05 * rng.standard_normal((60, 3))
    up = np.array([0.1, 1.2, -0.1]) + 0.05 * rng.standard_normal((60, 3))
    t = calibrate(open_m, fist, thumb_in, up)
    assert all(0.06 < s < 0.07 for s in t.finger_m)
    assert t.thumb_rad[1] == pytest.approx(0.6, abs=0.05) and t.thumb_rad[0] == -math.pi
    with pytest.raises(ValueError, match="index"):
        bad = fist.copy()
        bad[:, 0] = 0.1
        calibrate(open_m, bad, thumb_in, up)


def _engaged_suit():
    suit = Suit(MocapGloves())
    suit.triggers["left"] = BASE_LINEAR
    suit.step()
    _, _, refs = suit.move("left", [0.1, 0.0, 0.0])
    assert refs["a1"].velocity[0] > 0.0
    return suit


@pytest.mark.parametrize("group", ["hand_pos", "hand_quat", "finger_distance", "thumb_euler"])
def test_lost_tracking_releases_the_trigger_and_the_robot_stops(group):
    suit = _engaged_suit()
    gloves = suit.gloves
    action = gloves.channels(
        {h: (suit.pos[h], suit.quat[h]) for h in suit.pos}, suit.triggers, suit.spine
    )
    action[gloves.layout.slice(f"left/{group}")] = np.nan
    states, faults = gloves.decode(action)
    group_channels = gloves.action_names[gloves.layout.slice(f"left/{group}")]
    assert faults == group_channels and not states["left"].engaged
    refs = gloves.default_autonomy()(states, {})
    assert np.all(refs["a1"].velocity == 0.0)
    np.testing.assert_array_equal(states["left"].hand_pos, suit.pos["left"])  # held
    # Tracking back: the origin is re-taken where the hand is, no jump.
    states, faults, refs = suit.step()
    assert faults == () and states["left"].mode is Mode.BASE_LINEAR
    assert np.all(refs["a1"].velocity == 0.0)


def test_a_teleporting_hand_is_a_spike_then_a_new_origin():
    suit = _engaged_suit()
    suit.pos["left"] = suit.pos["left"] + [0.5, 0.0, 0.0]  # 30 m/s at 60 Hz
    states, faults, refs = suit.step()
    assert faults == ("left/hand_pos/x", "left/hand_pos/y", "left/hand_pos/z")
    assert not states["left"].engaged
    assert np.all(refs["a1"].velocity == 0.0)
    states, faults, refs = suit.step()  # it stays there: tracked again, from a new origin
    assert faults == () and states["left"].engaged
    assert np.all(refs["a1"].velocity == 0.0)


def test_a_lost_spine_holds_its_last_yaw():
    suit = Suit(MocapGloves())
    suit.spine = spine_facing(0.5)
    suit.step()
    suit.spine = np.full(4, np.nan)
    _, faults, _ = suit.step()
    assert faults == tuple(f"spine/quat/{a}" for a in "wxyz")
    assert suit.gloves._yaw == pytest.approx(0.5)


def test_a_finger_flickering_across_its_threshold_does_not_toggle_the_gripper():
    gloves = MocapGloves()
    suit = Suit(gloves)
    suit.triggers["left"] = ARM
    suit.step()
    s = gloves.config.thresholds["left"].finger_m[0]
    for k in range(20):  # index and middle hovering ±3 mm around the threshold
        action = gloves.channels(
            {h: (suit.pos[h], suit.quat[h]) for h in suit.pos}, suit.triggers, suit.spine
        )
        i = gloves.layout.slice("left/finger_distance").start
        action[i : i + 2] = s + (0.003 if k % 2 else -0.003)
        states, faults = gloves.decode(action)
        assert faults == () and not states["left"].gripper_closed


def test_operator_command_and_channels_round_trip():
    gloves = MocapGloves()
    commands = {
        "pincher": ArmCommand(
            np.array([0.3, 0.1, 1.1]),
            _roll(0.3),
            {"engage": 1.0, "thumb_up": 1.0, "index_middle": 1.0},
        ),
        "viperx": ArmCommand(
            np.array([0.2, -0.3, 0.9]),
            IDENTITY,
            {"engage": 1.0, "thumb_up": 0.0, "index_middle": 0.0},
        ),
    }
    gloves.decode(gloves.channels_for(None, commands))
    back = gloves.operator_command(None)
    for side, meant in commands.items():
        np.testing.assert_allclose(back[side].pos, meant.pos)
        np.testing.assert_allclose(back[side].quat_wxyz, meant.quat_wxyz)
        assert back[side].controls == meant.controls
    with pytest.raises(ValueError, match="side"):
        gloves.task_controls("left_arm")
