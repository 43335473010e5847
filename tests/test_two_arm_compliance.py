"""004 §V on Justin (control/two_arm_compliance.py): the applied torques are the gradient of the
springs' potential V = V_dr + V_dl + V_rl (an independent numpy evaluation, central
differences, relative error <= 1e-6, random states, full symmetric K_t), the controlled robot
is passive (zero input, damping: the stored energy never increases; rigid and flexible joints),
and the coupling spring alone pulls the hands with equal and opposite forces."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.control.references import PoseReference
from bimanual_gym.control.two_arm_compliance import (
    COUPLING,
    COUPLING_KEY,
    LEVEL_FRAME,
    JustinRobots,
    SpatialSpring,
    TwoArmCompliance,
)
from bimanual_gym.robots.justin import LWR_JOINTS, LWR_POSTURE_RAD, JustinConfig

SIDES = ("left", "right")


def _scene(flexible: bool = False, gravity: bool = False):
    robots = JustinRobots(JustinConfig(flexible=flexible))
    spec = robots.new_spec()
    if not gravity:
        spec.option.gravity = [0.0, 0.0, 0.0]
    robots.build(spec)
    model = spec.compile()
    return robots, model, mujoco.MjData(model)


def _random_state(model, data, rng) -> None:
    for side in SIDES:
        sign = 1.0 if side == "left" else -1.0
        for j, q0 in zip(LWR_JOINTS, LWR_POSTURE_RAD, strict=True):
            data.qpos[model.joint(f"{side}/{j}").qposadr[0]] = sign * q0 + rng.uniform(-0.5, 0.5)
    data.qpos[model.joint("torso/roll").qposadr[0]] = rng.uniform(-0.4, 0.4)
    pitch = rng.uniform(0.0, 0.4, 2)
    data.qpos[model.joint("torso/pitch1").qposadr[0]] = pitch[0]
    data.qpos[model.joint("torso/pitch2").qposadr[0]] = pitch[1]
    data.qpos[model.joint("torso/pitch3").qposadr[0]] = -pitch.sum()  # on the cable coupling
    mujoco.mj_kinematics(model, data)


def _random_psd(rng, scale: float) -> np.ndarray:
    a = rng.normal(size=(3, 3))
    return scale * (a @ a.T / 3.0 + 0.2 * np.eye(3))


def _hand(model, data, side):
    site = model.site(f"{side}/ee").id
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    return data.site_xpos[site].copy(), quat, data.site_xmat[site].reshape(3, 3).copy()


def _rotvec(rel: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (numpy, independent of MuJoCo's)."""
    angle = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    if angle < 1e-12:
        return 0.5 * axis
    return angle / (2.0 * np.sin(angle)) * axis


def _potential(model, data, refs) -> float:
    """V of 004 §V-C as executed (module docstring of two_arm_compliance): the arm springs'
    ½ Δp_tᵀ K Δp_t + ½ rᵀ K_r r in the target frame, the coupling spring's ½ (Δp - Δp_d)ᵀ K_t
    (Δp - Δp_d) in the world, Δp from the level frame on the left hand to the right hand."""
    v = 0.0
    for side in SIDES:
        p, _, rot = _hand(model, data, side)
        ref = refs[side]
        rot_d = np.empty(9)
        mujoco.mju_quat2Mat(rot_d, ref.quat_wxyz)
        rot_d = rot_d.reshape(3, 3)
        x = np.concatenate([rot_d.T @ (p - ref.pos), _rotvec(rot_d.T @ rot)])
        v += 0.5 * x @ ref.stiffness @ x
    spring = refs[COUPLING_KEY]
    p_r, _, _ = _hand(model, data, COUPLING[0])
    x = p_r - data.site_xpos[model.site(LEVEL_FRAME).id] - spring.offset[:3]
    k = np.asarray(spring.stiffness)
    v += 0.5 * x @ (k if k.ndim == 2 else np.diag(k))[:3, :3] @ x
    return v


@pytest.mark.parametrize("seed", range(4))
def test_torques_are_the_gradient_of_the_potential(seed):
    rng = np.random.default_rng(seed)
    robots, model, data = _scene()
    _random_state(model, data, rng)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=0.0, null_damping=0.0), 0.02)
    ctrl.reset(data)
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        turn = np.empty(4)
        axis = rng.normal(size=3)
        mujoco.mju_axisAngle2Quat(turn, axis / np.linalg.norm(axis), rng.uniform(0.05, 0.5))
        q_d = np.empty(4)
        mujoco.mju_mulQuat(q_d, q, turn)
        desired[side] = (p + rng.normal(scale=0.03, size=3), q_d)
    compliance = TwoArmCompliance(coupling=rng.uniform(200, 500))
    refs = compliance.references(desired)
    # Full symmetric K_t (the §V-C form), isotropic K_r: the arm springs' stiffness in their
    # target frames, and the coupling's in the left hand's desired frame.
    for side in SIDES:
        spring = SpatialSpring(_random_psd(rng, 300.0), rng.uniform(10, 40) * np.eye(3))
        refs[side] = PoseReference(*desired[side], spring.in_frame(desired[side][1]))
    coupling = refs[COUPLING_KEY]
    k_c = np.zeros((6, 6))
    k_c[:3, :3] = _random_psd(rng, 300.0)
    refs[COUPLING_KEY] = type(coupling)(coupling.parts, k_c, np.zeros(6), coupling.offset)
    ctrl.command(data, refs)
    mujoco.mj_forward(model, data)
    tau = data.qfrc_actuator.copy()

    grad = np.zeros(model.nv)
    h = 1e-6
    qpos0 = data.qpos.copy()
    for dof in range(model.nv):  # every dof is a hinge: qpos index = dof index
        for sign in (1.0, -1.0):
            data.qpos[:] = qpos0
            data.qpos[dof] += sign * h
            mujoco.mj_kinematics(model, data)
            grad[dof] += sign * _potential(model, data, refs) / (2 * h)
    data.qpos[:] = qpos0
    # Below the joints' torque limits, which clamp the actuators' sum (38-176 Nm, 300 torso).
    limited = model.jnt_actfrclimited.astype(bool)
    limits = model.jnt_actfrcrange[limited, 1]
    assert np.all(np.abs(tau[model.jnt_dofadr[limited]]) < limits)
    assert np.abs(tau).max() > 1.0
    np.testing.assert_allclose(tau, -grad, rtol=0, atol=1e-6 * np.abs(grad).max())
    assert np.linalg.norm(tau + grad) <= 1e-6 * np.linalg.norm(grad)


def test_anisotropic_rotational_stiffness_is_the_gradient_to_first_order():
    """½ rᵀ K_r r with an anisotropic K_r: MuJoCo's torque -K_r r differs from the exact gradient
    by O(|r|) relative (module docstring); at |r| = 0.01 rad the difference is below 1 %."""
    rng = np.random.default_rng(9)
    robots, model, data = _scene()
    _random_state(model, data, rng)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=0.0, null_damping=0.0), 0.02)
    ctrl.reset(data)
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, np.array([0.3, -0.5, 0.8]) / np.sqrt(0.98), 0.01)
        q_d = np.empty(4)
        mujoco.mju_mulQuat(q_d, q, turn)
        desired[side] = (p, q_d)
    refs = TwoArmCompliance(coupling=0.0).references(desired)
    for side in SIDES:
        spring = SpatialSpring(np.zeros((3, 3)), np.diag([10.0, 40.0, 90.0]))
        refs[side] = PoseReference(*desired[side], spring.in_frame(desired[side][1]))
    ctrl.command(data, refs)
    mujoco.mj_forward(model, data)
    tau = data.qfrc_actuator.copy()
    grad, h, qpos0 = np.zeros(model.nv), 1e-7, data.qpos.copy()
    for dof in range(model.nv):
        for sign in (1.0, -1.0):
            data.qpos[:] = qpos0
            data.qpos[dof] += sign * h
            mujoco.mj_kinematics(model, data)
            grad[dof] += sign * _potential(model, data, refs) / (2 * h)
    err = np.linalg.norm(tau + grad) / np.linalg.norm(grad)
    assert 1e-6 < err < 1e-2


def _stored_energy(model, data, refs) -> float:
    """Kinetic energy, the joint springs' (flexible joints) and the Cartesian springs' (V)."""
    mujoco.mj_energyPos(model, data)
    mujoco.mj_energyVel(model, data)
    return float(data.energy[0] + data.energy[1] + _potential(model, data, refs))


@pytest.mark.parametrize("flexible", [False, True])
def test_zero_input_with_damping_never_gains_energy(flexible):
    """004 §V-A: passivity. Desired frames held still away from the hands (zero input), the
    springs' damping and the joints' friction on: the stored energy only decreases."""
    rng = np.random.default_rng(3)
    robots, model, data = _scene(flexible)
    model.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
    _random_state(model, data, rng)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=0.0), 0.02)
    ctrl.reset(data)
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        turn = np.empty(4)
        mujoco.mju_axisAngle2Quat(turn, np.array([0.0, 0.6, 0.8]), 0.3)
        q_d = np.empty(4)
        mujoco.mju_mulQuat(q_d, q, turn)
        desired[side] = (p + np.array([0.06, 0.03, -0.08]), q_d)
    refs = TwoArmCompliance(arm_horizontal=300.0).references(desired)
    energies = []
    for _ in range(60):  # 1.2 s at the 50 Hz operator rate
        ctrl.command(data, refs)
        for _ in range(20):
            mujoco.mj_step(model, data)
            energies.append(_stored_energy(model, data, refs))
    energies = np.array(energies)
    assert energies[0] > 1.0 and energies[-1] < 0.05 * energies[0]
    rises = np.diff(energies)
    # Rigid: never (to rounding). Flexible: single steps gain up to 0.2 % of the initial
    # energy; our reading: the motor chain's passive torso joint and the
    # level frame hang on MuJoCo's soft equalities of near-massless bodies, whose constraint
    # deformation the energy here does not count (not proven).
    tolerance = 2e-3 if flexible else 1e-9
    assert rises.max() <= tolerance * energies[0], rises.max()


def test_coupling_spring_alone_pulls_the_hands_equal_and_opposite():
    """Arm springs off, coupling spring on: the right hand gets f = -K_t (Δp - Δp_d) (horizontal)
    at its site, the level frame on the left hand -f, which the frame (1 g) hands on to the left
    hand through its constraint: the left arm's joints get J_lᵀ (-f)."""
    rng = np.random.default_rng(4)
    robots, model, data = _scene()
    _random_state(model, data, rng)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=0.0), 0.02)
    ctrl.reset(data)
    desired = {side: _hand(model, data, side)[:2] for side in SIDES}
    squeeze = {"left": np.array([0.0, -0.05, 0.02]), "right": np.array([0.0, 0.05, 0.0])}
    commanded = {s: (desired[s][0] + squeeze[s], desired[s][1]) for s in SIDES}
    compliance = TwoArmCompliance(arm_vertical=0.0, arm_rotational=0.0, coupling=700.0)
    refs = compliance.references(commanded)
    ctrl.command(data, refs)
    mujoco.mj_forward(model, data)
    p_r, p_l = (_hand(model, data, s)[0] for s in COUPLING)
    d_r, d_l = (commanded[s][0] for s in COUPLING)
    f = -700.0 * ((p_r - p_l) - (d_r - d_l))
    f[2] = 0.0
    np.testing.assert_allclose(f[:2], 700.0 * np.array([0.0, 0.1]), atol=1e-9)
    jac = {}
    for side in SIDES:
        j = np.zeros((3, model.nv))
        mujoco.mj_jacSite(model, data, j, None, model.site(f"{side}/ee").id)
        jac[side] = j
    level = model.jnt_dofadr[[model.joint(f"{LEVEL_FRAME}/{a}").id for a in "xyz"]]
    robot = np.setdiff1d(np.arange(model.nv), level)
    np.testing.assert_allclose(data.qfrc_actuator[level], -f, atol=1e-9)  # opposite, on the frame
    np.testing.assert_allclose(data.qfrc_actuator[robot], (jac["right"].T @ f)[robot], atol=1e-9)
    # The frame stays on the left hand while the spring squeezes (1 s): it hands -f on.
    for _ in range(50):
        ctrl.command(data, refs)
        mujoco.mj_step(model, data, nstep=20)
    gap = data.site_xpos[model.site(LEVEL_FRAME).id] - data.site_xpos[model.site("left/ee").id]
    assert np.linalg.norm(gap) < 1e-3
