"""BoxRotate and BoxTilt (000 §IV-B.2-3): success and failure on hand-made states, metrics, the
shared box reading, and the dual-arm scripted operator completing both tasks."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym
from bimanual_gym.demos import run_scripted
from bimanual_gym.envs import box_workcell
from bimanual_gym.envs.box_rotate import BoxRotateConfig
from bimanual_gym.geometry import axis_angle_to_quat, quat_mul, quat_to_mat
from bimanual_gym.interface.arm_kinematics import arm_segments_from_hand, hand_pose
from bimanual_gym.policies import OperatorParams
from bimanual_gym.policies.plans import PLANNERS

ROTATE, TILT = "bimanual_gym/BoxRotate-v0", "bimanual_gym/BoxTilt-v0"
Y_AXIS = np.array([0.0, 1.0, 0.0])
ON_TABLE_Z = box_workcell.BOX_REST_Z - 1e-4  # a tenth of a millimetre into the table: in contact


def test_both_tasks_are_registered():
    ids = bimanual_gym.env_ids()
    assert ROTATE in ids and TILT in ids


def test_rotation_about_y_recovers_the_angle_of_a_world_y_turn():
    rng = np.random.default_rng(0)
    for angle in np.linspace(-3.1, 3.1, 25):
        start = rng.normal(size=4)
        start /= np.linalg.norm(start)
        turned = quat_mul(axis_angle_to_quat(Y_AXIS, angle), start)
        assert box_workcell.rotation_about_y_rad(turned, start) == pytest.approx(angle, abs=1e-12)
        # q and -q are the same orientation.
        assert box_workcell.rotation_about_y_rad(-turned, start) == pytest.approx(angle, abs=1e-12)


def test_positive_rotation_about_y_turns_the_far_face_down():
    turned = axis_angle_to_quat(Y_AXIS, 0.3)
    assert box_workcell.rotation_about_y_rad(turned, np.array([1.0, 0.0, 0.0, 0.0])) > 0.0
    assert quat_to_mat(turned)[2, 0] < 0.0  # the box's +x axis points below the horizon


def test_rotation_about_y_ignores_turns_about_other_axes():
    start = np.array([1.0, 0.0, 0.0, 0.0])
    yaw = axis_angle_to_quat(np.array([0.0, 0.0, 1.0]), 0.4)
    assert box_workcell.rotation_about_y_rad(yaw, start) == pytest.approx(0.0, abs=1e-12)


# -- hand-made states ------------------------------------------------------------------------
def _env(env_id: str):
    env = gym.make(env_id).unwrapped
    env.reset(seed=0)
    return env


def _put_box(env, angle_rad: float, z: float, dx: float = 0.0, gripped: bool = False):
    """Pose the box (turned ``angle_rad`` about world y from its start), evaluate once."""
    task, data = env.task, env.data
    qpos = data.qpos[task.box.qpos]
    qpos[:3] = [task.start_pos[0] + dx, task.start_pos[1], z]
    qpos[3:] = quat_mul(axis_angle_to_quat(Y_AXIS, angle_rad), task._start_quat)
    data.qvel[task.box.qvel] = 0.0
    mujoco.mj_forward(env.model, data)
    if gripped:  # what the pad touch sensors read while both pads squeeze the box
        for side in env.sides:
            data.sensor(f"{side}/pad_touch").data[:] = 12.0
    return task.evaluate(env.model, data)


LIFTED_Z = box_workcell.BOX_REST_Z + 0.15


def _lowest_edge_on_table_z(angle_rad: float) -> float:
    """Centre height of the cube turned about y with its lowest edge just touching the table."""
    half = box_workcell.BOX_SIDE_M / 2
    a = abs(angle_rad) % (math.pi / 2)
    return box_workcell.TABLE_TOP_Z + half * (math.cos(a) + math.sin(a)) - 1e-4


@pytest.mark.parametrize("angle_deg", [90.0, -90.0, 85.0])
def test_rotate_succeeds_when_set_down_turned_after_a_lift(angle_deg):
    env = _env(ROTATE)
    lifted = _put_box(env, 0.0, LIFTED_Z, gripped=True)
    assert not lifted.success and lifted.failure is None
    turned = _put_box(env, math.radians(angle_deg), LIFTED_Z, gripped=True)
    assert turned.failure is None
    assert turned.reward_terms["rotation"] == pytest.approx(1.0 - abs(abs(angle_deg) - 90) / 90)
    angle = math.radians(angle_deg)
    outcome = _put_box(env, angle, _lowest_edge_on_table_z(angle))
    assert outcome.success and outcome.failure is None
    m = env.task.metrics()
    assert m["success"] == 1.0 and m["table_touch"] == 0.0 and m["dropped"] == 0.0
    assert m["rotation_deg"] == pytest.approx(angle_deg, abs=1e-9)
    assert m["max_rotation_deg"] == pytest.approx(abs(angle_deg), abs=1e-9)


def test_rotate_needs_a_lift():
    env = _env(ROTATE)
    outcome = _put_box(env, math.radians(90.0), ON_TABLE_Z)
    assert not outcome.success and outcome.failure is None


@pytest.mark.parametrize("angle_deg", [0.0, 40.0, 70.0, 110.0])
def test_rotate_table_contact_outside_the_band_while_held_is_table_touch(angle_deg):
    env = _env(ROTATE)
    _put_box(env, 0.0, LIFTED_Z, gripped=True)
    angle = math.radians(angle_deg)
    outcome = _put_box(env, angle, _lowest_edge_on_table_z(angle), gripped=True)
    assert outcome.failure == "table_touch" and not outcome.success
    assert outcome.reward_terms["failure"] == -10.0
    assert env.task.metrics()["table_touch"] == 1.0


def test_rotate_box_falling_out_of_the_pads_is_dropped():
    env = _env(ROTATE)
    _put_box(env, 0.0, LIFTED_Z, gripped=True)
    angle = math.radians(40.0)
    outcome = _put_box(env, angle, _lowest_edge_on_table_z(angle), gripped=False)
    assert outcome.failure == "dropped"


def test_rotate_box_on_the_floor_is_dropped():
    env = _env(ROTATE)
    floor_z = env.model.geom("floor").pos[2] + box_workcell.BOX_SIDE_M / 2 - 1e-4
    outcome = _put_box(env, 0.0, floor_z, dx=0.8)
    assert outcome.failure == "dropped"


def test_rotate_metrics_carry_the_grip_forces_while_held():
    env = _env(ROTATE)
    _put_box(env, 0.0, LIFTED_Z, gripped=True)
    m = env.task.metrics()
    for side in env.sides:
        assert m[f"{side}/normal_force_mean"] == 12.0 and m[f"{side}/normal_force_var"] == 0.0


def _tilt_through(env, angles_deg):
    outcomes = [_put_box(env, math.radians(a), LIFTED_Z, gripped=True) for a in angles_deg]
    assert all(o.failure is None and not o.success for o in outcomes)


def test_tilt_succeeds_after_both_tilts_and_placing_back():
    env = _env(TILT)
    _tilt_through(env, [0.0, 30.0, 50.0, 0.0, -50.0, 0.0])
    terms = _put_box(env, 0.0, LIFTED_Z, gripped=True).reward_terms
    assert terms["tilt"] == pytest.approx(1.0)
    outcome = _put_box(env, 0.0, ON_TABLE_Z)
    assert outcome.success and outcome.failure is None
    m = env.task.metrics()
    assert m["max_tilt_ccw_deg"] == pytest.approx(50.0)
    assert m["max_tilt_cw_deg"] == pytest.approx(50.0)


def test_tilt_one_direction_only_is_not_a_success():
    env = _env(TILT)
    _tilt_through(env, [0.0, 50.0, -30.0, 0.0])
    outcome = _put_box(env, 0.0, ON_TABLE_Z)
    assert not outcome.success and outcome.failure == "dropped"  # set down too early
    assert env.task.metrics()["max_tilt_cw_deg"] == pytest.approx(30.0)


def test_tilt_placed_outside_the_start_area_is_dropped():
    env = _env(TILT)
    _tilt_through(env, [0.0, 50.0, -50.0, 0.0])
    outcome = _put_box(env, 0.0, ON_TABLE_Z, dx=box_workcell.AREA_SIDE_M / 2 + 0.02)
    assert outcome.failure == "dropped" and not outcome.success


def test_tilt_tipping_over_on_the_table_is_dropped():
    env = _env(TILT)
    _tilt_through(env, [0.0, 50.0, -50.0, 0.0])
    angle = math.radians(30.0)  # on an edge, 30° off the nearest face, not held
    outcome = _put_box(env, angle, _lowest_edge_on_table_z(angle))
    assert outcome.failure is None  # still settling: 30° off a face is not yet over
    angle = math.radians(-50.0)
    assert _put_box(env, angle, _lowest_edge_on_table_z(angle)).failure == "dropped"


def test_tilt_tipping_the_box_over_on_the_table_is_a_fall_not_a_tilt():
    env = _env(TILT)
    angle = math.radians(50.0)
    # Pivoting on an edge raises the centre 4.5 cm: a lift, then table contact before both tilts.
    outcome = _put_box(env, angle, _lowest_edge_on_table_z(angle))
    assert outcome.failure == "dropped"


def test_observation_holds_the_tasks_angles():
    env = _env(TILT)
    _put_box(env, math.radians(50.0), LIFTED_Z, gripped=True)
    named = env.observation_layout.split(env._observe())
    assert named["box/tilt_y"][0] == pytest.approx(math.radians(50.0))
    assert named["task/max_tilt_ccw"][0] == pytest.approx(math.radians(50.0))
    assert named["task/lifted"][0] == 1.0
    np.testing.assert_array_equal(named["goal/pos"], env.task.start_pos)


def test_config_validation():
    with pytest.raises(ValueError, match="rotation_tolerance_rad"):
        BoxRotateConfig(rotation_tolerance_rad=1.0)
    with pytest.raises(ValueError, match="box_start_noise_m"):
        BoxRotateConfig(box_start_noise_m=0.05)


# -- shared pieces ----------------------------------------------------------------------------
def _reading(gripped: bool, forces: tuple[float, float], **kw) -> box_workcell.BoxReading:
    base = dict(
        x=0.0,
        y=0.0,
        z=box_workcell.BOX_REST_Z,
        height_m=0.0,
        tilt_rad=0.0,
        upright_tilt_rad=0.0,
        speed_m_s=0.0,
        on_table=True,
        on_floor=False,
        pad_forces_n=forces,
        gripped=gripped,
        pad_distance_m=0.0,
    )
    return box_workcell.BoxReading(**{**base, **kw})


def test_grip_record_counts_only_while_both_pads_hold():
    record = box_workcell.GripRecord(("left", "right"))
    record.update(0.02, _reading(False, (0.0, 3.0)))
    record.update(0.04, _reading(True, (10.0, 12.0)))
    record.update(0.06, _reading(True, (14.0, 12.0)))
    m = record.metrics()
    assert m["duration_s"] == 0.06 and m["contact_time_s"] == pytest.approx(0.04)
    assert m["left/normal_force_mean"] == pytest.approx(12.0)
    assert m["left/normal_force_var"] == pytest.approx(4.0)  # population variance
    assert m["right/normal_force_mean"] == 12.0 and m["right/normal_force_var"] == 0.0


def test_resting_test():
    assert _reading(False, (0.0, 0.0)).resting
    assert not _reading(False, (0.0, 0.0), height_m=0.011).resting
    assert not _reading(False, (0.0, 0.0), tilt_rad=math.radians(11.0)).resting
    assert not _reading(False, (0.0, 0.0), speed_m_s=0.06).resting


# -- the dual-arm scripted operator -----------------------------------------------------------
@pytest.mark.parametrize("task", ["BoxRotate", "BoxTilt"])
def test_dual_arm_plan_keeps_the_hands_within_human_reach(task):
    """Every planned hand pose is one the human-arm IK reaches (nothing clipped)."""
    params = OperatorParams()
    env = _env(f"bimanual_gym/{task}-v0")
    plan = PLANNERS[task](env, params)
    a = params.anthropometry
    for t in np.arange(0.0, plan.duration_s, 0.1):
        hands, _ = plan.at(t)
        for side, key in hands.items():
            shoulder = a.shoulder_pos(side)
            segments = arm_segments_from_hand(key.pos, key.quat_wxyz, shoulder, a, side)
            pos, _ = hand_pose(shoulder, *segments, a)
            np.testing.assert_allclose(pos, key.pos, atol=1e-9)


@pytest.mark.parametrize("env_id", [ROTATE, TILT])
def test_default_operator_completes_the_task(env_id):
    results = run_scripted(env_id, range(3))
    assert all(r.success for r in results), [(r.seed, r.failure, r.metrics) for r in results]


def test_pick_place_box_tipped_onto_a_side_is_dropped():
    """Tipped by 90° onto another face it rests flat (nearest-face tilt 0°), yet it fell over."""
    import mujoco

    from bimanual_gym.envs import make_box_pick_place
    from bimanual_gym.geometry import axis_angle_to_quat

    env = make_box_pick_place()
    env.reset(seed=0)
    task, data = env.task, env.data
    qpos = data.qpos[task.box.qpos]
    qpos[3:] = axis_angle_to_quat(np.array([1.0, 0.0, 0.0]), np.pi / 2)
    mujoco.mj_forward(env.model, data)
    outcome = task.evaluate(env.model, data)
    assert outcome.failure == "dropped" and not outcome.success
    assert outcome.reward_terms["failure"] == -10.0
