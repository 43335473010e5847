"""002's robots: the trunks' first-order velocity response and speed limits, the arms' offset
references (002 eq. 1 on the robot's side), holding on release, and the gripper."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from bimanual_gym.control.references import BodyVelocityReference, OffsetReference
from bimanual_gym.robots.legged import A1_PINCHER, PINCHER, UNITREE_A1, VIPERX_300
from bimanual_gym.robots.legged_control import LeggedManipulators

PERIOD_S = 1.0 / 60.0


def _scene():
    robots = LeggedManipulators()
    spec = robots.new_spec()
    spec.option.timestep = 0.001
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1])
    robots.build(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.joint("a1/x").qpos = -1.5
    data.joint("aliengo/x").qpos = 1.5
    data.joint("aliengo/yaw").qpos = math.pi
    for robot in robots.robots:
        _, arm = robot.parts()
        for joint, q in zip(arm.joints, arm.posture, strict=True):
            data.joint(joint).qpos = q
    mujoco.mj_forward(model, data)
    controller = robots.controller(model, None, PERIOD_S)
    controller.reset(data)
    return model, data, controller


def _run(model, data, controller, references, steps):
    for _ in range(steps):
        controller.command(data, references)
        mujoco.mj_step(model, data, nstep=17)
        mujoco.mj_kinematics(model, data)


def test_scene_starts_without_contacts_or_warnings():
    model, data, controller = _scene()
    assert data.ncon == 0
    _run(model, data, controller, {}, 60)
    assert all(w.number == 0 for w in data.warning)
    assert set(controller.accepts()) == {"a1", "pincher", "aliengo", "viperx"}


def test_joint_ranges_are_the_published_ones_in_radians():
    model, _, _ = _scene()
    assert model.joint("pincher/waist").range == pytest.approx(np.radians([-150.0, 150.0]))
    assert model.joint("viperx/shoulder").range[1] == pytest.approx(math.radians(106.0))
    assert model.actuator("viperx/shoulder_servo").forcerange[1] == pytest.approx(21.2)
    assert len(PINCHER.joints) == 4 and len(VIPERX_300.joints) == 5


def test_trunk_velocity_is_a_first_order_lag_of_the_command():
    model, data, controller = _scene()
    tau = UNITREE_A1.response_time_s
    command = {"a1": BodyVelocityReference(np.array([0.4, 0.0, 0.0]))}
    steps = round(tau / (17 * model.opt.timestep))
    _run(model, data, controller, command, steps)
    t = steps * 17 * model.opt.timestep
    expected = 0.4 * (1.0 - math.exp(-t / tau))
    assert data.joint("a1/x").qvel[0] == pytest.approx(expected, rel=0.08)
    _run(model, data, controller, command, 8 * steps)
    assert data.joint("a1/x").qvel[0] == pytest.approx(0.4, rel=0.02)
    # No reference: the trunk stops.
    _run(model, data, controller, {}, 8 * steps)
    assert abs(data.joint("a1/x").qvel[0]) < 0.01


def test_body_frame_command_moves_along_the_trunk_heading():
    model, data, controller = _scene()
    # The Aliengo faces -x: forward is the world's -x, its left the world's -y.
    _run(model, data, controller, {"aliengo": BodyVelocityReference(np.array([0.3, 0.2, 0.0]))}, 90)
    v = data.joint("aliengo/x").qvel[0], data.joint("aliengo/y").qvel[0]
    assert v == pytest.approx((-0.3, -0.2), abs=0.01)


def test_commands_beyond_the_speed_limits_are_clipped():
    model, data, controller = _scene()
    _run(model, data, controller, {"a1": BodyVelocityReference(np.array([0.0, 5.0, 9.0]))}, 120)
    limits = A1_PINCHER.quadruped.max_velocity
    assert controller.base_command["a1"] == pytest.approx([0.0, limits[1], limits[2]])
    assert abs(data.joint("a1/yaw").qvel[0]) <= limits[2] * 1.02


@pytest.mark.parametrize("arm", ["pincher", "viperx"])
def test_arm_reaches_its_anchor_plus_the_offset_and_holds_on_release(arm):
    model, data, controller = _scene()
    start = controller.commanded_task(data, arm)
    offset = np.array([0.03, 0.04, -0.03, 0.2, 0.15, 0.0])
    _run(model, data, controller, {arm: OffsetReference(offset, anchor=1)}, 120)
    # The commanded posture reaches x_sd^0 + offset (the pitch, and the ViperX's roll too).
    commanded = controller.commanded_task(data, arm)
    np.testing.assert_allclose(commanded[:3], start[:3] + offset[:3], atol=1e-4)
    assert commanded[4] == pytest.approx(start[4] + offset[4], abs=1e-4)
    if arm == "viperx":  # only the ViperX has a wrist roll
        assert commanded[3] == pytest.approx(start[3] + offset[3], abs=1e-4)
    # The arm itself within its servos' sag under gravity (the Pincher's AX-12As are soft).
    sag = 0.015 if arm == "pincher" else 0.01
    np.testing.assert_allclose(controller.task_state(data, arm)[:3], commanded[:3], atol=sag)
    # Released: the offset changes but the arm holds.
    _run(model, data, controller, {arm: OffsetReference(-offset, 1, engaged=False)}, 60)
    np.testing.assert_allclose(controller.commanded_task(data, arm), commanded, atol=1e-12)
    # A new anchor: the offset counts from where the arm is told to be now (002 §IV).
    _run(model, data, controller, {arm: OffsetReference(np.zeros(6), anchor=2)}, 60)
    np.testing.assert_allclose(controller.commanded_task(data, arm)[:3], commanded[:3], atol=1e-6)


def test_gripper_closes_and_opens_on_command():
    model, data, controller = _scene()
    fingers = [data.joint(f"pincher/finger_{s}") for s in ("left", "right")]
    assert all(f.qpos[0] == 0.0 for f in fingers)  # the model starts closed
    _run(model, data, controller, {}, 30)  # reset opened the gripper
    assert all(f.qpos[0] > 0.9 * PINCHER.finger_travel_m for f in fingers)
    hold = OffsetReference(np.zeros(6), 1, gripper_closed=True)
    _run(model, data, controller, {"pincher": hold}, 30)
    assert all(f.qpos[0] < 0.002 for f in fingers)


def test_reference_rows_round_trip():
    _, _, controller = _scene()
    ref = OffsetReference(np.arange(6.0), 3, True, None)
    back = controller.reference_from_row("viperx", controller.reference_row("viperx", ref))
    np.testing.assert_array_equal(back.offset, ref.offset)
    assert (back.anchor, back.engaged, back.gripper_closed) == (3, True, None)
    base = BodyVelocityReference(np.array([0.1, -0.2, 0.3]))
    again = controller.reference_from_row("a1", controller.reference_row("a1", base))
    np.testing.assert_array_equal(again.velocity, base.velocity)
