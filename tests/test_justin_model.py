"""Justin's MJCF (robots/justin.py): it compiles and holds still in both joint models, its masses
are 004's, the torso reproduces Fig. 5's workspace, the passive fourth joint keeps the chest's
tilt (004 §II-B), and the flexible joints are eq. 1-2 (τ = K(θ - q), motor inertia (1+K_τ)^-1 B)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bimanual_gym.robots.justin import (
    HAND_MASS_KG,
    LWR_JOINT_STIFFNESS,
    LWR_JOINTS,
    LWR_MOTOR_INERTIA,
    TORSO_JOINTS,
    TORSO_PASSIVE,
    TORSO_RANGES_RAD,
    JustinConfig,
    justin_parts,
    justin_spec,
)


def _model(flexible: bool = False, gravity: bool = True) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec = justin_spec(JustinConfig(flexible=flexible))
    if not gravity:
        spec.option.gravity = [0.0, 0.0, 0.0]
    model = spec.compile()
    return model, mujoco.MjData(model)


@pytest.mark.parametrize("flexible", [False, True])
def test_compiles_and_holds_still_without_warnings(flexible):
    model, data = _model(flexible)
    for _ in range(500):
        mujoco.mj_step(model, data)
    assert data.warning.number.sum() == 0
    assert np.abs(data.qvel).max() < 1e-9  # gravity compensated, no self-contact
    for part in justin_parts():
        for joint in part.joints:
            model.joint(joint)  # every part's joint exists


def test_masses_are_004s():
    model, _ = _model()
    arm = [model.body(f"left/{j}").id for j in LWR_JOINTS]
    assert sum(model.body_mass[arm]) == pytest.approx(14.0)  # 004 §III-A
    assert model.body_mass[model.body("left/hand").id] == HAND_MASS_KG
    assert model.body_mass.sum() == pytest.approx(45.5, abs=1.0)  # 004 §II: about 45 kg


def test_torso_workspace_is_fig5():
    """The chest joint's reach from the first pitch axis, over the ranges of 004 §III-B: 0.30 m
    behind to 0.60 m ahead and 0.60 m above as Fig. 5; 0.30 m below where 004 says 0.21 m (no
    two link lengths give all four extents with these ranges: robots/justin.py)."""
    model, data = _model()
    q2 = np.linspace(*TORSO_RANGES_RAD[1], 61)
    points = []
    for a in q2:
        for b in np.linspace(max(0.0, -a), TORSO_RANGES_RAD[2][1], 46):
            data.qpos[model.joint(TORSO_JOINTS[1]).qposadr[0]] = a
            data.qpos[model.joint(TORSO_JOINTS[2]).qposadr[0]] = b
            mujoco.mj_kinematics(model, data)
            chest = data.xpos[model.body(TORSO_PASSIVE).id]
            pitch = data.xpos[model.body(TORSO_JOINTS[1]).id]
            points.append(chest - pitch)
    points = np.array(points)
    assert points[:, 0].min() == pytest.approx(-0.30, abs=1e-6)
    assert points[:, 0].max() == pytest.approx(0.60, abs=1e-6)
    assert points[:, 2].min() == pytest.approx(-0.30, abs=1e-6)
    assert points[:, 2].max() == pytest.approx(0.60, abs=1e-6)


def test_passive_joint_keeps_the_chest_tilt():
    """Driving the two pitch joints, the cable coupling (an equality on q2 + q3 + q4) keeps the
    chest upright: q4 = -(q2 + q3)."""
    model, data = _model()
    ids = [model.joint(j).dofadr[0] for j in (*TORSO_JOINTS[1:], TORSO_PASSIVE)]
    for step in range(1500):
        data.qfrc_applied[ids[0]] = 60.0 * np.sin(step * 0.004)
        data.qfrc_applied[ids[1]] = 40.0
        mujoco.mj_step(model, data)
    q = data.qpos[[model.joint(j).qposadr[0] for j in (*TORSO_JOINTS[1:], TORSO_PASSIVE)]]
    assert abs(q[0]) + abs(q[1]) > 0.2  # it did move
    assert abs(q.sum()) < 2e-3
    chest_z = data.xmat[model.body(TORSO_PASSIVE).id].reshape(3, 3)[:, 2]
    assert chest_z[2] > np.cos(2e-3)


def test_flexible_joints_are_eq_1_2():
    """τ = K(θ - q) on the link and -τ on the motor (eq. 1-2), motor inertia (1+K_τ)^-1 B (004
    footnote 3), the links carry no armature of their own."""
    config = JustinConfig(flexible=True)
    model, data = _model(flexible=True, gravity=False)
    rng = np.random.default_rng(0)
    for i, joint in enumerate(LWR_JOINTS):
        link, motor = model.joint(f"right/{joint}"), model.joint(f"motor/right/{joint}")
        assert model.dof_armature[motor.dofadr[0]] == pytest.approx(
            LWR_MOTOR_INERTIA[i] / (1.0 + config.torque_gain)
        )
        assert model.dof_armature[link.dofadr[0]] == 0.0
    deflection = rng.normal(scale=0.01, size=len(LWR_JOINTS))
    for i, joint in enumerate(LWR_JOINTS):
        data.qpos[model.joint(f"motor/right/{joint}").qposadr[0]] += deflection[i]
    mujoco.mj_forward(model, data)
    for i, joint in enumerate(LWR_JOINTS):
        link, motor = (
            model.joint(f"right/{joint}").dofadr[0],
            model.joint(f"motor/right/{joint}").dofadr[0],
        )
        tau = LWR_JOINT_STIFFNESS[i] * deflection[i]
        # The link also gets its bearing damping; at rest only the spring acts.
        np.testing.assert_allclose(data.qfrc_passive[link], tau, rtol=1e-9)
        np.testing.assert_allclose(data.qfrc_passive[motor], -tau, rtol=1e-9)
