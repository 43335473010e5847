"""Falcon and Omni device models of 003 §IV-C by hand: eq. 10/12/15, deadman, mode switches and
bad device input (the assistance: tests/test_haptic_assistance.py)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bimanual_gym.geometry import axis_angle_to_quat, quat_angle
from bimanual_gym.interface.haptic import (
    BAXTER_NEUTRAL_Q_RAD,
    OMNI_CENTRE_RAD,
    FalconConfig,
    FalconInterface,
    FalconMode,
    OmniConfig,
    OmniInterface,
    affine_map,
    anchored_offset,
    falcon_layout,
    omni_joint_map,
    omni_layout,
    omni_map_matrix,
)

EE_POS = np.array([0.6, 0.1, 0.2])
EE_QUAT = np.array([1.0, 0.0, 0.0, 0.0])


def falcon_ch(
    pos=(0.0, 0.0, 0.0), deadman=1.0, pos_mode=0.0, ori_mode=0.0, gripper=0.0
) -> np.ndarray:
    return np.array([*pos, deadman, pos_mode, ori_mode, gripper], dtype=float)


def omni_ch(q=OMNI_CENTRE_RAD, deadman=1.0, gripper=0.0) -> np.ndarray:
    return np.array([*q, deadman, gripper], dtype=float)


def make_falcon(**kwargs) -> FalconInterface:
    falcon = FalconInterface(FalconConfig(**kwargs))
    falcon.reset(EE_POS, EE_QUAT)
    return falcon


# --- Channel layouts ---------------------------------------------------------------------------


def test_channel_layouts() -> None:
    falcon, omni = falcon_layout(), omni_layout()
    assert falcon.names == (
        "falcon/pos/x",
        "falcon/pos/y",
        "falcon/pos/z",
        "falcon/button/deadman",
        "falcon/button/position_mode",
        "falcon/button/orientation_mode",
        "falcon/button/gripper",
    )
    assert omni.names == (
        *(f"omni/q/{i}" for i in range(6)),
        "omni/button/deadman",
        "omni/button/gripper",
    )
    both = falcon + omni
    assert both.space().shape == (15,) and len(both.names) == 15
    np.testing.assert_array_equal(falcon.low[:3], -0.06)
    np.testing.assert_array_equal(falcon.high[3:], 1.0)
    # Omni joint bounds: the URDF ranges widened by 0.1 rad (shoulder range [0, 1.75]).
    assert omni.low[1] == pytest.approx(-0.1) and omni.high[1] == pytest.approx(1.85)
    assert "| `omni/q/0` | rad |" in omni.markdown_table()


# --- Pure functions ----------------------------------------------------------------------------


def test_affine_map_and_anchor_hand_computed() -> None:
    # eq. 10: p_d = A p_f + b with A = diag(10), b = (0.5, 0, 0.2).
    p = affine_map(np.array([0.01, -0.02, 0.03]), np.full(3, 10.0), np.array([0.5, 0.0, 0.2]))
    np.testing.assert_allclose(p, [0.6, -0.2, 0.5])
    b = anchored_offset(np.array([0.01, -0.02, 0.03]), np.full(3, 10.0), np.array([0.6, 0.0, 0.0]))
    np.testing.assert_allclose(b, [0.5, 0.2, -0.3])
    np.testing.assert_allclose(affine_map(np.array([0.01, -0.02, 0.03]), 10.0, b), [0.6, 0, 0])


# --- Falcon: position mode, deadman, switching -------------------------------------------------


def test_position_mode_hand_computed() -> None:
    falcon = make_falcon()
    start = np.array([0.01, -0.02, 0.0])
    cmd, faults = falcon.update(falcon_ch(start))
    assert faults == () and cmd.engaged and cmd.mode is FalconMode.POSITION
    np.testing.assert_allclose(cmd.pos_m, EE_POS)  # anchored: pressing the deadman moves nothing
    cmd, _ = falcon.update(falcon_ch(start + np.array([0.003, 0.0, -0.002])))
    np.testing.assert_allclose(cmd.pos_m, EE_POS + 10.0 * np.array([0.003, 0.0, -0.002]))
    np.testing.assert_allclose(cmd.quat_wxyz, EE_QUAT, atol=1e-15)  # orientation held


def test_deadman_released_holds_and_repress_does_not_jump() -> None:
    falcon = make_falcon()
    falcon.update(falcon_ch((0.0, 0.0, 0.0)))
    held = falcon.update(falcon_ch((0.01, 0.0, 0.0)))[0].pos_m  # EE_POS + 0.1 x
    for x in (0.02, 0.04, -0.03):  # handle moves while the deadman is released
        cmd, _ = falcon.update(falcon_ch((x, 0.01, 0.0), deadman=0.0))
        assert not cmd.engaged
        np.testing.assert_array_equal(cmd.pos_m, held)
    cmd, _ = falcon.update(falcon_ch((-0.03, 0.01, 0.0)))  # pressed again elsewhere
    np.testing.assert_allclose(cmd.pos_m, held)
    cmd, _ = falcon.update(falcon_ch((-0.02, 0.01, 0.0)))
    np.testing.assert_allclose(cmd.pos_m, held + np.array([0.1, 0.0, 0.0]))


def test_mode_switches_keep_the_commanded_pose_continuous() -> None:
    falcon = make_falcon()
    rng = np.random.default_rng(1)
    handle = np.zeros(3)
    # (samples, buttons) per phase: pos, switch to ori, ori, back to pos, pos.
    phases = [(20, {}), (1, {"ori_mode": 1.0}), (20, {}), (1, {"pos_mode": 1.0}), (20, {})]
    prev = falcon.update(falcon_ch(handle))[0]
    for samples, buttons in phases:
        for _ in range(samples):
            step = rng.uniform(-0.002, 0.002, 3)
            handle = np.clip(handle + step, -0.05, 0.05)
            cmd = falcon.update(falcon_ch(handle, **buttons))[0]
            if buttons:  # the switch sample itself does not move the arm
                np.testing.assert_allclose(cmd.pos_m, prev.pos_m, atol=1e-15)
                assert quat_angle(cmd.quat_wxyz, prev.quat_wxyz) < 1e-7
            # A 2 mm handle step moves at most A·|step| (position) or C·|step| (orientation).
            assert np.linalg.norm(cmd.pos_m - prev.pos_m) <= 10.0 * np.linalg.norm(step) + 1e-12
            assert np.linalg.norm(cmd.rpy_rad - prev.rpy_rad) <= 30.0 * np.linalg.norm(step) + 1e-9
            prev = cmd
    assert prev.mode is FalconMode.POSITION


def test_orientation_mode_hand_computed_and_position_held() -> None:
    falcon = make_falcon()
    falcon.update(falcon_ch((0.0, 0.0, 0.0), ori_mode=1.0))
    cmd, _ = falcon.update(falcon_ch((0.0, 0.004, 0.0), ori_mode=1.0))  # not yet locked
    assert cmd.mode is FalconMode.ORIENTATION and not cmd.anchored
    # eq. 12: o_d = C o_f + d, anchored at the identity (rpy 0): pitch = 30 rad/m × 4 mm.
    np.testing.assert_allclose(cmd.rpy_rad, [0.0, 0.12, 0.0], atol=1e-15)
    assert quat_angle(cmd.quat_wxyz, axis_angle_to_quat([0, 1, 0], 0.12)) < 1e-7
    np.testing.assert_array_equal(cmd.pos_m, EE_POS)


# --- Falcon: bad input -------------------------------------------------------------------------


def test_falcon_position_dropout_holds_and_reanchors() -> None:
    falcon = make_falcon()
    falcon.update(falcon_ch((0.0, 0.0, 0.0)))
    held = falcon.update(falcon_ch((0.002, 0.0, 0.0)))[0].pos_m
    for bad in ((math.nan, 0.0, 0.0), (0.0, math.inf, 0.0), (0.0, 0.0, 0.3)):
        cmd, faults = falcon.update(falcon_ch(bad))
        assert faults == ("falcon/pos/x", "falcon/pos/y", "falcon/pos/z")
        assert not cmd.engaged
        np.testing.assert_array_equal(cmd.pos_m, held)
    cmd, faults = falcon.update(falcon_ch((0.03, 0.0, 0.0)))  # back, elsewhere: no jump
    assert faults == () and cmd.engaged
    np.testing.assert_allclose(cmd.pos_m, held)


def test_falcon_button_dropouts() -> None:
    falcon = make_falcon()
    falcon.update(falcon_ch(ori_mode=1.0))
    # A lost deadman reads as released: the arm holds.
    cmd, faults = falcon.update(falcon_ch((0.01, 0.0, 0.0), deadman=math.nan))
    assert faults == ("falcon/button/deadman",) and not cmd.engaged
    # A glitching mode button keeps its last valid value (released): still orientation mode.
    cmd, faults = falcon.update(falcon_ch(pos_mode=7.0))
    assert faults == ("falcon/button/position_mode",)
    assert cmd.mode is FalconMode.ORIENTATION and cmd.engaged


def test_falcon_wrong_shape_and_config_validation() -> None:
    with pytest.raises(ValueError, match=r"shape \(7,\)"):
        make_falcon().update(np.zeros(6))
    for kwargs in (
        {"position_scale": (10.0, -10.0, 10.0)},
        {"orientation_scale": (30.0, 30.0)},
        {"position_scale": (10.0, math.nan, 10.0)},
    ):
        with pytest.raises(ValueError):
            FalconConfig(**kwargs)


# --- Omni ----------------------------------------------------------------------------------------


def test_omni_map_matrix_structure() -> None:
    signs = (1, -1, 1, -1, 1, 1)
    E = omni_map_matrix(signs)
    assert E.shape == (7, 6)
    np.testing.assert_array_equal(E[2], np.zeros(6))  # Baxter's q3 (e0) is not driven
    np.testing.assert_array_equal(np.abs(E).sum(axis=0), np.ones(6))  # one ±1 per Omni joint
    assert [int(np.flatnonzero(E[:, j])[0]) for j in range(6)] == [0, 1, 3, 4, 5, 6]
    assert [E[i, j] for j, i in enumerate((0, 1, 3, 4, 5, 6))] == list(signs)


def test_omni_joint_map_hand_computed() -> None:
    E = omni_map_matrix((1, -1, 1, 1, -1, 1))
    f = np.array([0.1, -0.5, 0.25, 0.7, 0.0, 1.0, -0.2])
    q = omni_joint_map(np.array([0.2, 0.5, -0.3, 1.0, 0.4, -1.5]), E, f)
    np.testing.assert_allclose(q, [0.3, -1.0, 0.25, 0.4, 1.0, 0.6, -1.7])


def test_omni_centre_maps_to_baxter_neutral_and_q3_is_held() -> None:
    omni = OmniInterface()
    cmd, faults = omni.update(omni_ch())
    assert faults == () and cmd.engaged
    np.testing.assert_allclose(cmd.q_rad, BAXTER_NEUTRAL_Q_RAD, atol=1e-15)
    rng = np.random.default_rng(2)
    for _ in range(10):
        q = np.array(OMNI_CENTRE_RAD) + rng.uniform(-0.4, 0.4, 6)
        cmd, _ = omni.update(omni_ch(q))
        assert cmd.q_rad[2] == 0.0
        np.testing.assert_allclose(cmd.q_rad[[0, 1, 3, 4, 5, 6]] - q, omni.f[[0, 1, 3, 4, 5, 6]])
    config = OmniConfig.centred((-1, 1, 1, 1, 1, -1), held_e0_rad=0.3)
    cmd, _ = OmniInterface(config).update(omni_ch())
    np.testing.assert_allclose(cmd.q_rad, [0.0, -0.55, 0.3, 0.75, 0.0, 1.26, 0.0], atol=1e-15)


def test_omni_deadman_holds() -> None:
    omni = OmniInterface()
    start = np.array([0.1, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0])
    omni.reset(start)
    cmd, _ = omni.update(omni_ch(deadman=0.0))
    assert not cmd.engaged
    np.testing.assert_array_equal(cmd.q_rad, start)
    moved = np.array(OMNI_CENTRE_RAD) + 0.2
    held = omni.update(omni_ch(moved))[0].q_rad
    cmd, _ = omni.update(omni_ch(moved + 0.3, deadman=0.0))
    np.testing.assert_array_equal(cmd.q_rad, held)


def test_omni_bad_input() -> None:
    omni = OmniInterface()
    good = np.array(OMNI_CENTRE_RAD) + 0.1
    held = omni.update(omni_ch(good, gripper=1.0))[0]
    bad = good.copy()
    bad[1], bad[4] = math.nan, 3.0  # NaN, and the pitch gimbal beyond its range + margin
    cmd, faults = omni.update(omni_ch(bad, gripper=math.inf))
    assert faults == ("omni/q/1", "omni/q/4", "omni/button/gripper")
    np.testing.assert_array_equal(cmd.q_rad, held.q_rad)  # the bad joints hold, the rest equal
    assert cmd.gripper  # the gripper button holds its last valid (pressed) value
    cmd, faults = omni.update(omni_ch(good, deadman=-1.0))
    assert faults == ("omni/button/deadman",) and not cmd.engaged  # fail-safe
    with pytest.raises(ValueError, match=r"shape \(8,\)"):
        omni.update(np.zeros(7))


def test_omni_config_validation() -> None:
    for kwargs in (
        {"signs": (1, 1, 1, 1, 1)},
        {"signs": (1, 1, 2, 1, 1, 1)},
        {"offset_rad": (0.0,) * 6},
    ):
        with pytest.raises(ValueError):
            OmniConfig(**kwargs)


def test_falcon_sdk_frame_maps_to_cs0_axes_by_a_rotation():
    from bimanual_gym.interface.haptic_devices import falcon_sdk_to_cs0  # the kept import path

    np.testing.assert_array_equal(falcon_sdk_to_cs0([0.0, 0.0, -0.01]), [0.01, 0.0, 0.0])
    np.testing.assert_array_equal(falcon_sdk_to_cs0([-0.01, 0.0, 0.0]), [0.0, 0.01, 0.0])
    np.testing.assert_array_equal(falcon_sdk_to_cs0([0.0, 0.01, 0.0]), [0.0, 0.0, 0.01])
    M = np.column_stack([falcon_sdk_to_cs0(e) for e in np.eye(3)])
    assert np.linalg.det(M) == pytest.approx(1.0)


def test_device_channel_bounds_are_finite() -> None:
    """The dropout rule reads ±inf as out of range only because every bound is finite."""
    for layout in (falcon_layout(), omni_layout()):
        assert np.isfinite(layout.low).all() and np.isfinite(layout.high).all()
