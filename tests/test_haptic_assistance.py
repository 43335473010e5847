"""003 §IV-C's haptic assistance by hand: eq. 13's field, the intention prediction and axis
lock, the Omni's force feedback, and the layer that computes them (only when it is installed)."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from bimanual_gym.control.kinematic import PoseReference
from bimanual_gym.geometry import quat_wxyz_to_rpy
from bimanual_gym.interface.haptic import (
    FALCON_MAX_FORCE_N,
    OMNI_MAX_FORCE_N,
    FalconFieldConfig,
    FalconInterface,
    ForceFeedback,
    IntentionConfig,
    OmniFeedbackConfig,
    attractive_force,
    predict_axis,
    saturate,
)
from bimanual_gym.interface.haptic_teleop import haptic_feedback_layout
from bimanual_gym.wrappers.haptic_assistance import HapticAssistanceLayer

EE_POS = np.array([0.6, 0.1, 0.2])
EE_QUAT = np.array([1.0, 0.0, 0.0, 0.0])
DT = 0.02


def falcon_ch(
    pos=(0.0, 0.0, 0.0), deadman=1.0, pos_mode=0.0, ori_mode=0.0, gripper=0.0
) -> np.ndarray:
    return np.array([*pos, deadman, pos_mode, ori_mode, gripper], dtype=float)


class Station:
    """The Falcon and the assistance layer, without an env: the layer sees the interface's
    measured arm position and tool force through a stub."""

    def __init__(self, field: FalconFieldConfig | None = None, **intention) -> None:
        self.falcon = FalconInterface()
        self.falcon.reset(EE_POS, EE_QUAT)
        self.devices = SimpleNamespace(
            feedback_layout=haptic_feedback_layout(),
            measured_left_pos=EE_POS.copy(),
            tool_force=lambda: np.zeros(3),
        )
        self.layer = HapticAssistanceLayer(
            self.devices, ("falcon",), DT, field, IntentionConfig(**intention)
        )
        self.force(EE_POS)  # the env renders once at reset

    def update(self, channels: np.ndarray):
        cmd, _ = self.falcon.update(channels)
        ref = PoseReference(pos=cmd.pos_m, quat_wxyz=cmd.quat_wxyz, engaged=cmd.engaged)
        out = self.layer({"left": cmd}, {"left": ref})["left"]
        return cmd, out

    def force(self, ee_pos=EE_POS) -> np.ndarray:
        self.devices.measured_left_pos = np.asarray(ee_pos, dtype=float)
        return self.layer.render_feedback(np.zeros(6), np.zeros(6))[:3]

    @property
    def axis(self) -> int | None:
        return self.layer.lock.axis


# --- pure functions ------------------------------------------------------------------------------


@pytest.mark.parametrize("attractor", [(0.3, 0.0, 0.0), (0.1, -0.2, 0.05), (-0.03, 0.04, 0.0)])
def test_attractive_force_points_to_attractor_with_magnitude_k_distance(attractor) -> None:
    point = np.array([0.1, 0.2, -0.1])
    attractor = point + np.array(attractor)
    force = attractive_force(point, attractor, stiffness=10.0)
    distance = np.linalg.norm(attractor - point)
    assert np.linalg.norm(force) == pytest.approx(10.0 * distance)
    np.testing.assert_allclose(force / np.linalg.norm(force), (attractor - point) / distance)
    np.testing.assert_array_equal(attractive_force(point, point, 15.0), np.zeros(3))


def test_attractive_force_damping_term() -> None:
    f = attractive_force(np.zeros(3), np.array([0.1, 0, 0]), 10.0, 2.0, np.array([0, 0.5, 0]))
    np.testing.assert_allclose(f, [1.0, 1.0, 0.0])
    with pytest.raises(ValueError, match="error_rate"):
        attractive_force(np.zeros(3), np.ones(3), 10.0, 2.0)


def test_saturate_keeps_direction() -> None:
    np.testing.assert_allclose(saturate(np.array([6.0, 8.0, 0.0]), 5.0), [3.0, 4.0, 0.0])
    np.testing.assert_array_equal(saturate(np.array([0.3, 0.4, 0.0]), 5.0), [0.3, 0.4, 0.0])


@pytest.mark.parametrize(
    ("displacement", "axis"),
    [
        ((0.0, 0.0, 0.004), None),  # below the 5 mm minimum travel
        ((0.001, 0.0, 0.006), 2),
        ((0.0, -0.008, 0.003), 1),  # sign does not matter
        ((0.006, 0.004, 0.0), None),  # not twice the runner-up: ambiguous
        ((0.010, 0.005, 0.0), 0),  # exactly twice: accepted
    ],
)
def test_predict_axis(displacement, axis) -> None:
    assert predict_axis(np.array(displacement), 0.005, 2.0) == axis


# --- intention prediction and axis locking -------------------------------------------------------


def test_orientation_locks_to_dominant_axis_and_renders_perpendicular_field() -> None:
    station = Station(lock_command=True)
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    cmd, ref = station.update(falcon_ch((0.001, 0.0, 0.006)))  # mostly along z: yaw
    assert station.axis == 2
    np.testing.assert_allclose(quat_wxyz_to_rpy(ref.quat_wxyz), [0.03, 0.0, 0.18], atol=1e-12)
    np.testing.assert_array_equal(station.force(), np.zeros(3))  # on the lock line
    # Drift 4 mm along x and 2 mm along y while moving on along z: roll and pitch stay locked.
    cmd, ref = station.update(falcon_ch((0.005, 0.002, 0.010)))
    assert station.axis == 2
    np.testing.assert_allclose(quat_wxyz_to_rpy(ref.quat_wxyz), [0.03, 0.0, 0.30], atol=1e-12)
    np.testing.assert_allclose(cmd.rpy_rad, [0.15, 0.06, 0.30], atol=1e-15)  # eq. 12, the device
    # Perpendicular springs, K = 15 N/rad on C × off-line travel; none along z.
    np.testing.assert_allclose(station.force(), [-15.0 * 30.0 * 0.004, -15.0 * 30.0 * 0.002, 0.0])


def test_haptic_only_lock_leaves_the_command_free() -> None:
    station = Station()  # the default: 003's purely haptic lock
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    station.update(falcon_ch((0.0, 0.0, 0.006)))
    cmd, ref = station.update(falcon_ch((0.004, 0.0, 0.010)))
    assert station.axis == 2
    assert ref.quat_wxyz is cmd.quat_wxyz  # the reference is the device's, untouched
    np.testing.assert_allclose(cmd.rpy_rad, [0.12, 0.0, 0.30], atol=1e-15)  # eq. 12 unchanged
    np.testing.assert_allclose(station.force(), [-15.0 * 0.12, 0.0, 0.0])


def test_breaking_away_from_the_lock_line_unlocks_and_predicts_again() -> None:
    station = Station()
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    locked, _ = station.update(falcon_ch((0.0, 0.0, 0.006)))
    assert station.axis == 2
    cmd, _ = station.update(falcon_ch((0.025, 0.0, 0.006)))  # 25 mm off the line > 20 mm
    assert station.axis is None
    np.testing.assert_array_equal(station.force(), np.zeros(3))
    # The device's command is eq. 12 throughout: the lock never re-anchors the map.
    np.testing.assert_allclose(cmd.rpy_rad, locked.rpy_rad + np.array([30.0 * 0.025, 0.0, 0.0]))
    station.update(falcon_ch((0.032, 0.0, 0.006)))  # predicts again from the break-away: roll
    assert station.axis == 0


def test_lock_command_stays_continuous_when_the_lock_ends() -> None:
    station = Station(lock_command=True)
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    station.update(falcon_ch((0.0, 0.0, 0.006)))
    _, last = station.update(falcon_ch((0.004, 0.0, 0.010)))  # locked: roll held at 0
    rpy_last = quat_wxyz_to_rpy(last.quat_wxyz)
    np.testing.assert_allclose(rpy_last, [0.0, 0.0, 0.30], atol=1e-12)
    _, ref = station.update(falcon_ch((0.026, 0.0, 0.010)))  # breaks away: held, no jump
    assert station.axis is None
    np.testing.assert_allclose(quat_wxyz_to_rpy(ref.quat_wxyz), rpy_last, atol=1e-12)
    _, ref = station.update(falcon_ch((0.027, 0.0, 0.010)))  # and moves on from there
    np.testing.assert_allclose(
        quat_wxyz_to_rpy(ref.quat_wxyz), rpy_last + np.array([0.03, 0.0, 0.0]), atol=1e-12
    )
    _, ref = station.update(falcon_ch((0.027, 0.0, 0.010), deadman=0.0))  # released: the device's
    np.testing.assert_array_equal(ref.quat_wxyz, station.falcon.command().quat_wxyz)


def test_rest_ends_the_lock() -> None:
    station = Station()
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    station.update(falcon_ch((0.0, 0.0, 0.006)))
    assert station.axis == 2
    rest_steps = math.ceil(0.3 / DT)  # 0.3 s slower than 2 cm/s (0.4 mm per 20 ms sample)
    for k in range(rest_steps - 1):
        station.update(falcon_ch((0.0, 0.0, 0.006 + 0.0001 * (k + 1))))
        assert station.axis == 2
    station.update(falcon_ch((0.0, 0.0, 0.006 + 0.0001 * rest_steps)))
    assert station.axis is None


def test_deadman_release_and_mode_change_clear_the_lock() -> None:
    station = Station()
    station.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    station.update(falcon_ch((0.0, 0.008, 0.0)))
    assert station.axis == 1
    station.update(falcon_ch((0.0, 0.008, 0.0), deadman=0.0))
    assert station.axis is None
    station.update(falcon_ch((0.0, 0.008, 0.0)))
    assert station.axis is None  # re-anchored: no travel yet
    station.update(falcon_ch((0.0, 0.016, 0.0)))
    assert station.axis == 1
    station.update(falcon_ch((0.0, 0.016, 0.0), pos_mode=1.0))
    assert station.axis is None


# --- eq. 13 in position mode ---------------------------------------------------------------------


def test_position_assistance_pulls_towards_the_arm_with_k_10() -> None:
    station = Station()
    station.update(falcon_ch((0.0, 0.0, 0.0)))
    station.update(falcon_ch((0.003, -0.004, 0.0)))  # p_d = EE_POS + (0.03, -0.04, 0)
    force = station.force(EE_POS)  # the arm has not moved yet: e_p = (0.03, -0.04, 0)
    np.testing.assert_allclose(force, [-0.3, 0.4, 0.0])
    assert np.linalg.norm(force) == pytest.approx(10.0 * 0.05)
    # Arm caught up: no force; arm beyond the command: the force points towards the arm.
    np.testing.assert_allclose(
        station.force(EE_POS + np.array([0.03, -0.04, 0.0])), 0.0, atol=1e-15
    )
    np.testing.assert_allclose(station.force(EE_POS + np.array([0.03, 0.0, 0.0])), [0.0, 0.4, 0.0])


def test_no_force_while_disengaged() -> None:
    station = Station()
    station.update(falcon_ch((0.0, 0.0, 0.0)))
    station.update(falcon_ch((0.01, 0.0, 0.0)))
    for x in (0.02, 0.04, -0.03):  # handle moves while the deadman is released
        station.update(falcon_ch((x, 0.01, 0.0), deadman=0.0))
        np.testing.assert_array_equal(station.force(EE_POS), np.zeros(3))


def test_position_assistance_saturates_at_the_falcon_peak_force() -> None:
    station = Station()
    station.update(falcon_ch((-0.05, 0.0, 0.0)))
    station.update(falcon_ch((0.05, 0.0, 0.0)))  # p_d 1 m ahead of the arm: K e = 10 N
    np.testing.assert_allclose(station.force(EE_POS), [-FALCON_MAX_FORCE_N, 0.0, 0.0])


def test_position_assistance_damping_uses_the_error_rate() -> None:
    station = Station(field=FalconFieldConfig(d_position=2.0))
    station.update(falcon_ch((0.0, 0.0, 0.0)))
    station.force(EE_POS)  # e = 0
    station.update(falcon_ch((0.001, 0.0, 0.0)))  # e_p = 0.01 m in 20 ms: ė_p = 0.5 m/s
    np.testing.assert_allclose(station.force(EE_POS), [-10.0 * 0.01 - 2.0 * 0.5, 0, 0])


def test_assistance_config_validation() -> None:
    for kwargs in ({"k_position": -1.0}, {"d_orientation": math.nan}, {"max_force_n": 0.0}):
        with pytest.raises(ValueError):
            FalconFieldConfig(**kwargs)
    for kwargs in ({"dominance": 0.5}, {"min_travel_m": 0.0}, {"rest_unlock_s": -1.0}):
        with pytest.raises(ValueError):
            IntentionConfig(**kwargs)
    for kwargs in ({"force_scale": -0.1}, {"force_cutoff_hz": 0.0}):
        with pytest.raises(ValueError):
            OmniFeedbackConfig(**kwargs)
    with pytest.raises(ValueError, match="Nyquist"):  # 30 Hz at 50 Hz
        ForceFeedback.from_config(OmniFeedbackConfig(force_cutoff_hz=30.0), DT)
    with pytest.raises(ValueError, match="devices"):
        HapticAssistanceLayer(Station().devices, ("joystick",), DT)


# --- the Omni's F/T force feedback ---------------------------------------------------------------


def test_force_feedback_dc_gain_is_the_scale() -> None:
    fb = ForceFeedback(cutoff_hz=10.0, sample_rate_hz=50.0, scale=0.2, max_force_n=3.3)
    for _ in range(200):
        out, dropped = fb.update(np.array([0.0, 2.0, -10.0]))
    assert not dropped
    np.testing.assert_allclose(out, [0.0, 0.4, -2.0], atol=1e-12)


def test_force_feedback_is_a_low_pass_with_the_documented_cutoff() -> None:
    fs, fc = 50.0, 10.0
    fb = ForceFeedback(cutoff_hz=fc, sample_rate_hz=fs, scale=1.0, max_force_n=1e9)
    t = np.arange(2000) / fs
    out = np.array([fb.update(np.array([math.sin(2 * math.pi * fc * ti), 0, 0]))[0][0] for ti in t])
    amplitude = np.max(np.abs(out[1000:]))
    assert amplitude == pytest.approx(1.0 / math.sqrt(2.0), rel=0.02)  # -3 dB at the cutoff
    # A step is not passed at once: the first output is b0 of the biquad, well below 1.
    fb.reset()
    first, _ = fb.update(np.array([1.0, 0.0, 0.0]))
    assert 0.0 < first[0] < 0.3


def test_force_feedback_saturates_and_holds_on_bad_input() -> None:
    fb = ForceFeedback.from_config(OmniFeedbackConfig(), DT)
    for _ in range(200):
        out, _ = fb.update(np.array([0.0, 0.0, -30.0]))  # 0.2 × 30 N = 6 N > 3.3 N
    np.testing.assert_allclose(out, [0.0, 0.0, -OMNI_MAX_FORCE_N])
    held, dropped = fb.update(np.array([math.nan, 0.0, 0.0]))
    assert dropped
    np.testing.assert_array_equal(held, out)
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        fb.update(np.zeros(2))


def test_omni_layer_renders_the_interface_tool_force_filtered() -> None:
    devices = SimpleNamespace(
        feedback_layout=haptic_feedback_layout(),
        measured_left_pos=np.zeros(3),
        tool_force=lambda: np.array([0.0, 0.0, 10.0]),
    )
    layer = HapticAssistanceLayer(devices, ("omni",), DT)
    assert layer.observation_layout.names == ("assistance/omni",)
    rendered = np.zeros(6)
    for _ in range(200):
        rendered = layer.render_feedback(np.zeros(6), np.zeros(6))
    np.testing.assert_allclose(rendered, [0.0, 0.0, 0.0, 0.0, 0.0, 2.0], atol=1e-12)
