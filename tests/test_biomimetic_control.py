"""001's biomimetic controller (eq. 16-20) against an independent numpy evaluation of the law:
applied torques, minimum-jerk reference, D_b ∝ K_b, gravity compensation, eq. 20's joint
stiffness."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.control.biomimetic import (
    BiomimeticConfig,
    joint_stiffness,
    minimum_jerk,
    quintic_step,
)
from bimanual_gym.control.references import JointReference
from bimanual_gym.envs.shelf_bricks import LEFT_Q_START


def _env():
    env = gym.make("bimanual_gym/ShelfBricks-v0").unwrapped
    env.reset(seed=0)
    return env


def _spd_blocks(rng: np.random.Generator, k_lin: float, k_rot: float) -> np.ndarray:
    k = np.zeros((6, 6))
    for block, scale in ((slice(0, 3), k_lin), (slice(3, 6), k_rot)):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        k[block, block] = q @ np.diag(rng.uniform(0.1, 1.0, 3) * scale) @ q.T
    return k


def _rotvec(r: np.ndarray) -> np.ndarray:
    """The rotation vector of rotation matrix ``r`` (independent of MuJoCo's routines)."""
    angle = math.acos(max(-1.0, min(1.0, (np.trace(r) - 1.0) / 2.0)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])
    return axis * angle / (2.0 * math.sin(angle))


def _eq_18_19(env, k_ee: np.ndarray) -> np.ndarray:
    """τ = J^T (K_b Δx + D_b Δẋ) + posture term, evaluated in numpy from the state, the target
    frame and ẋ_d the controller wrote (module docstring of control/biomimetic.py)."""
    model, data, ctrl = env.model, env.data, env.controller
    ids = env.arms["left"]
    c = ctrl.config
    p, r = data.site_xpos[ids.site_id], data.site_xmat[ids.site_id].reshape(3, 3)
    p_d = data.mocap_pos[ids.mocap_id]
    r_d = np.zeros(9)
    mujoco.mju_quat2Mat(r_d, data.mocap_quat[ids.mocap_id])
    r_d = r_d.reshape(3, 3)
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], ids.site_id)
    jac = jac[:, ids.dof_ids]
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = r_d
    k_world = r6 @ k_ee @ r6.T
    # Δx: the position error, and the rotation from the end effector's frame to the target's.
    dx = np.concatenate([p_d - p, -(r_d @ _rotvec(r_d.T @ r))])
    dxdot = ctrl.reference_velocity["left"] - jac @ data.qvel[ids.dof_ids]
    f_b = k_world @ dx + c.damping_ratio_s * k_world @ dxdot  # D_b = c K_b
    q = data.qpos[ids.qpos_ids]
    posture = c.posture_stiffness * (ctrl.q_ref["left"] - q) + c.posture_damping * (
        ctrl.qd_ref["left"] - data.qvel[ids.dof_ids]
    )
    return jac.T @ f_b + posture


def test_applied_torques_are_eq_18_19_on_random_states():
    env = _env()
    model, data, ctrl = env.model, env.data, env.controller
    ids = env.arms["left"]
    rng = np.random.default_rng(0)
    for _ in range(40):
        q = np.array(LEFT_Q_START) + rng.uniform(-0.3, 0.3, 7)
        data.qpos[ids.qpos_ids] = q
        data.qvel[ids.dof_ids] = rng.uniform(-0.3, 0.3, 7)
        mujoco.mj_forward(model, data)
        ctrl.reset(data)
        k_ee = _spd_blocks(rng, 600.0, 8.0)
        # Two commands, so the reference moves (ẋ_d non-zero) and differs from the state.
        for _ in range(2):
            goal = q + rng.uniform(-0.05, 0.05, 7)
            ctrl.command(data, {"left": JointReference(goal, stiffness=k_ee)})
        mujoco.mj_forward(model, data)
        expected = _eq_18_19(env, k_ee)
        applied = data.qfrc_actuator[ids.dof_ids]
        limits = model.jnt_actfrcrange[[model.joint(j).id for j in env.robot_parts[0].joints]]
        assert np.all(np.abs(expected) < limits[:, 1])  # no torque limit in play
        err = np.linalg.norm(applied - expected) / np.linalg.norm(expected)
        assert err <= 1e-6, err


def test_zero_error_at_rest_applies_only_gravity_compensation():
    env = _env()
    model, data, ctrl = env.model, env.data, env.controller
    ids = env.arms["left"]
    q = data.qpos[ids.qpos_ids].copy()
    ctrl.reset(data)
    ctrl.command(data, {"left": JointReference(q, stiffness=np.eye(6) * 500.0)})
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.qfrc_actuator[ids.dof_ids], 0.0, atol=1e-9)
    # F_g: Baxter's gravcomp cancels gravity on the arm (qfrc_bias at rest is gravity alone).
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(
        data.qfrc_gravcomp[ids.dof_ids], data.qfrc_bias[ids.dof_ids], rtol=1e-9, atol=1e-12
    )


def test_damping_is_proportional_to_stiffness_and_torque_linear_in_k():
    env = _env()
    model, data, ctrl = env.model, env.data, env.controller
    ids = env.arms["left"]
    rng = np.random.default_rng(1)
    k = _spd_blocks(rng, 400.0, 5.0)
    goal = data.qpos[ids.qpos_ids] + 0.05
    torques = []
    for scale in (1.0, 2.0):
        ctrl.reset(data)
        ctrl.command(data, {"left": JointReference(goal, stiffness=scale * k)})
        act = [model.actuator(f"left/biomimetic{i}").id for i in range(6)]
        gains, damping = -model.actuator_biasprm[act, 1], -model.actuator_biasprm[act, 2]
        np.testing.assert_allclose(damping, ctrl.config.damping_ratio_s * gains, rtol=1e-12)
        mujoco.mj_forward(model, data)
        posture = ctrl.config.posture_stiffness * (ctrl.q_ref["left"] - data.qpos[ids.qpos_ids])
        torques.append(data.qfrc_actuator[ids.dof_ids] - posture)
    np.testing.assert_allclose(torques[1], 2.0 * torques[0], rtol=1e-9, atol=1e-12)


def test_joint_stiffness_is_the_linearised_torque_eq_20():
    """At the reference, −∂τ/∂q = J^T K_b J (eq. 20) plus the posture springs."""
    env = _env()
    model, data, ctrl = env.model, env.data, env.controller
    ids = env.arms["left"]
    rng = np.random.default_rng(2)
    k_ee = _spd_blocks(rng, 800.0, 6.0)
    ctrl.reset(data)
    q0 = data.qpos[ids.qpos_ids].copy()
    for _ in range(10):  # settle the minimum-jerk reference at q0
        ctrl.command(data, {"left": JointReference(q0, stiffness=k_ee)})
    data.qvel[:] = 0.0
    eps = 1e-6
    columns = []
    for i in range(7):
        data.qpos[ids.qpos_ids] = q0
        data.qpos[ids.qpos_ids[i]] += eps
        mujoco.mj_forward(model, data)
        columns.append(-data.qfrc_actuator[ids.dof_ids] / eps)
    measured = np.array(columns).T
    data.qpos[ids.qpos_ids] = q0
    mujoco.mj_forward(model, data)
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], ids.site_id)
    expected = joint_stiffness(jac[:, ids.dof_ids], ctrl.stiffness_world["left"])
    expected += ctrl.config.posture_stiffness * np.eye(7)
    np.testing.assert_allclose(measured, expected, rtol=2e-3, atol=2e-2)


def test_minimum_jerk_reference_is_eq_16_for_a_rest_to_rest_move():
    config = BiomimeticConfig(horizon_s=0.2)
    dt = 1.0 / 30.0
    q0, goal = np.zeros(7), np.linspace(0.1, 0.7, 7)
    q, v, a = q0, np.zeros(7), np.zeros(7)
    remaining = config.horizon_s
    for k in range(1, 7):
        q, v, a = quintic_step(q, v, a, goal, remaining, dt)
        remaining -= dt
        np.testing.assert_allclose(q, minimum_jerk(q0, goal - q0, k * dt / 0.2), atol=1e-12)
    np.testing.assert_allclose(q, goal, atol=1e-12)
    assert minimum_jerk(0.0, 1.0, 0.5) == pytest.approx(0.5)


def test_controller_reference_follows_eq_16_between_constant_commands():
    env = _env()
    data, ctrl = env.data, env.controller
    ids = env.arms["left"]
    ctrl.reset(data)
    q0 = data.qpos[ids.qpos_ids].copy()
    goal = q0 + 0.1
    for k in range(1, 6):
        ctrl.command(data, {"left": JointReference(goal, stiffness=np.eye(6) * 100.0)})
        expected = minimum_jerk(q0, goal - q0, k * ctrl.period_s / ctrl.config.horizon_s)
        np.testing.assert_allclose(ctrl.q_ref["left"], expected, atol=1e-9)


def test_reference_rows_round_trip_and_bad_references_fail():
    env = _env()
    ctrl = env.controller
    k = np.diag([100.0, 200, 300, 1, 2, 3])
    ref = JointReference(np.arange(7.0) * 0.1, stiffness=k)
    row = ctrl.reference_row("left", ref)
    assert len(row) == len(ctrl.reference_names("left"))
    back = ctrl.reference_from_row("left", np.array(row))
    np.testing.assert_array_equal(back.q_rad, ref.q_rad)
    np.testing.assert_array_equal(back.stiffness, k)
    with pytest.raises(ValueError, match="K_b"):
        ctrl.command(env.data, {"left": JointReference(np.zeros(7))})
    with pytest.raises(TypeError, match="JointReference"):
        ctrl.command(env.data, {"left": object()})
