"""The posture (nullspace) term of arms that share joints (004: two 7-DoF arms on a 3-DoF
torso): one posture group, the stacked two-hand Jacobian (12 x 17, kernel 5), no force at either
hand; arms that share nothing keep one group each."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from test_robot_parts import K, _add_chain, _scene

from bimanual_gym.control.impedance import (
    CartesianImpedance,
    ImpedanceConfig,
    add_cartesian_impedance,
    group_joints,
    null_dimension,
    posture_groups,
)
from bimanual_gym.control.references import PoseReference
from bimanual_gym.robots.parts import PartKind, RobotPart


def _hold(ctrl, data, model) -> dict[str, PoseReference]:
    refs = {}
    for side, h in ctrl.arms.items():
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[h.site_id])
        refs[side] = PoseReference(data.site_xpos[h.site_id].copy(), quat, K)
    return refs


def _stacked_jacobian(model, data, ctrl, dofs) -> np.ndarray:
    rows = []
    for h in ctrl.arms.values():
        jac = np.zeros((6, model.nv))
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], h.site_id)
        rows.append(jac[:, dofs])
    return np.vstack(rows)


def test_two_arms_on_one_torso_are_one_group_with_kernel_five():
    _, _, parts, _ = _scene((7, 7), torso_dofs=3)
    groups = posture_groups(parts)
    assert [[p.name for p in g] for g in groups] == [["arm0", "arm1"]]
    assert len(group_joints(parts, groups[0])) == 17
    assert null_dimension(parts, parts[1]) == null_dimension(parts, parts[2]) == 5
    # Arms that share nothing: a group each, kernel 1 (000's two Pandas).
    _, _, free, _ = _scene((7, 7))
    assert [[p.name for p in g] for g in posture_groups(free)] == [["arm0"], ["arm1"]]
    assert null_dimension(free, free[0]) == 1


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_shared_torso_posture_term_moves_neither_hand(seed):
    """tau = (I - J^+ J)(k_n (q0 - q)) with J the stacked 12 x 17 Jacobian (independent SVD
    projector), and J tau = 0 for both hands; one arm's chain alone would not give that."""
    model, data, parts, _ = _scene((7, 7), torso_dofs=3)
    rng = np.random.default_rng(seed)
    data.qpos[:] = rng.uniform(-0.8, 0.8, model.nq)
    mujoco.mj_forward(model, data)
    config = ImpedanceConfig(null_stiffness=7.0, null_damping=1.0)
    ctrl = CartesianImpedance(model, parts, config)
    ctrl.reset(data)  # targets at the hands: the impedance term is zero
    offset = rng.normal(scale=0.3, size=17)
    ctrl.posture[0] = ctrl.posture[0] + offset
    refs = _hold(ctrl, data, model)
    for _ in range(2):  # the second call starts from the first's basis (continuity path)
        ctrl.command(data, refs)
    mujoco.mj_forward(model, data)

    dofs = model.jnt_dofadr[[model.joint(j).id for j in group_joints(parts, parts[1:])]]
    jac = _stacked_jacobian(model, data, ctrl, dofs)
    assert jac.shape == (12, 17)
    basis = ctrl.null[0]
    assert basis.shape == (5, 17)
    np.testing.assert_allclose(basis @ basis.T, np.eye(5), atol=1e-12)
    np.testing.assert_allclose(jac @ basis.T, 0.0, atol=1e-10)
    tau = data.qfrc_actuator[dofs]
    expected = (np.eye(17) - np.linalg.pinv(jac) @ jac) @ (config.null_stiffness * offset)
    np.testing.assert_allclose(tau, expected, atol=1e-8)
    np.testing.assert_allclose(jac @ tau, 0.0, atol=1e-8)  # no force at either hand
    assert np.abs(tau[:3]).max() > 1e-3  # and the torso does get a posture torque
    # One arm's own 10-joint kernel would push the other hand: the reason for the stacking.
    own = jac[:6, :10]
    single = (np.eye(10) - np.linalg.pinv(own) @ own) @ (config.null_stiffness * offset[:10])
    single_full = np.concatenate([single, np.zeros(7)])
    assert np.abs(jac[6:] @ single_full).max() > 1e-3


def test_a_joint_tied_by_a_tendon_equality_enters_the_jacobian():
    """A passive joint after the torso, coupled by a fixed-tendon equality (004 §II-B's fourth
    torso joint keeps q2 + q3 + q4 = 0): the posture term uses J_eff = J_chain + J_dep S, so it
    moves neither hand once the constraint is solved (tested through MuJoCo's own dynamics)."""
    spec = mujoco.MjSpec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    torso_last, torso = _add_chain(spec.worldbody, "torso", 3, first=0)
    chest = torso_last.add_body(name="torso/chest", pos=[0.0, 0.0, 0.15])
    chest.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.05], mass=1.0)
    chest.add_joint(name="torso/passive", axis=[0, 1, 0])
    tendon = spec.add_tendon(name="torso/coupling")
    for j in ("torso/j1", "torso/j2", "torso/passive"):
        tendon.wrap_joint(j, 1.0)
    spec.add_equality(type=mujoco.mjtEq.mjEQ_TENDON, name1="torso/coupling")
    parts = [RobotPart("torso", PartKind.TORSO, torso)]
    for a in range(2):
        mount = chest.add_body(name=f"arm{a}/mount", pos=[0.0, 0.3 * (a - 0.5), 0.1])
        last, joints = _add_chain(mount, f"arm{a}", 7, first=1)
        last.add_site(name=f"arm{a}/ee", pos=[0.0, 0.0, 0.1])
        parts.append(
            RobotPart(f"arm{a}", PartKind.ARM, joints, ee_site=f"arm{a}/ee", carried_by="torso")
        )
    add_cartesian_impedance(spec, parts)
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(5)
    data.qpos[:] = rng.uniform(-0.6, 0.6, model.nq)
    passive = model.jnt_qposadr[model.joint("torso/passive").id]
    data.qpos[passive] = -(data.qpos[1] + data.qpos[2])  # on the constraint
    mujoco.mj_forward(model, data)
    parts = tuple(parts)
    assert null_dimension(parts, parts[1]) == 5
    ctrl = CartesianImpedance(model, parts, ImpedanceConfig(null_stiffness=7.0))
    ctrl.reset(data)
    ctrl.posture[0] = ctrl.posture[0] + rng.normal(scale=0.3, size=17)
    zero_k = {
        s: PoseReference(r.pos, r.quat_wxyz, np.zeros(6))
        for s, r in _hold(ctrl, data, model).items()
    }
    ctrl.command(data, zero_k)
    mujoco.mj_forward(model, data)
    # Effective Jacobian: hand velocity per independent joint velocity, the passive joint
    # following the constraint; the posture torque (on the chain joints) is in its kernel.
    dofs = model.jnt_dofadr[[model.joint(j).id for j in group_joints(parts, parts[1:])]]
    dep = model.jnt_dofadr[model.joint("torso/passive").id]
    jac_full = np.vstack([_full_jacobian(model, data, h.site_id) for h in ctrl.arms.values()])
    jac = jac_full[:, dofs].copy()
    jac[:, 1] -= jac_full[:, dep]
    jac[:, 2] -= jac_full[:, dep]
    tau = data.qfrc_actuator[dofs]
    assert data.qfrc_actuator[dep] == 0.0
    assert np.abs(tau).max() > 1e-3
    np.testing.assert_allclose(jac @ tau, 0.0, atol=1e-8)


def _full_jacobian(model, data, site_id) -> np.ndarray:
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
    return jac


def test_justins_posture_term_moves_neither_hand():
    """On Justin itself (robots/justin.py): 3 torso joints + 2 x 7 and the cable-coupled
    fourth torso joint; the posture torque (kernel 5) is in the kernel of the hands' stacked
    effective Jacobian, the passive joint's column folded into the pitch joints' (q4 = -q2 - q3),
    and the torso does get some of it."""
    from bimanual_gym.control.two_arm_compliance import JustinRobots

    robots = JustinRobots()
    spec = robots.new_spec()
    spec.option.gravity = [0.0, 0.0, 0.0]
    robots.build(spec)
    model = spec.compile()
    data = mujoco.MjData(model)
    rng = np.random.default_rng(11)
    joints = [j for p in robots.parts for j in p.joints]
    for j in joints:
        data.qpos[model.joint(j).qposadr[0]] = rng.uniform(-0.5, 0.5)
    pitch = [model.joint(f"torso/pitch{i}").qposadr[0] for i in (1, 2, 3)]
    data.qpos[pitch[0]], data.qpos[pitch[1]] = 0.3, 0.2
    data.qpos[pitch[2]] = -0.5
    mujoco.mj_forward(model, data)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=7.0), 0.02)
    ctrl.reset(data)
    ctrl.posture[0] = ctrl.posture[0] + rng.normal(scale=0.3, size=17)
    refs = {
        s: PoseReference(r.pos, r.quat_wxyz, np.zeros(6))
        for s, r in _hold(ctrl.inner, data, model).items()
    }
    ctrl.command(data, refs)
    mujoco.mj_forward(model, data)
    assert ctrl.inner.null[0].shape == (5, 17)
    dofs = model.jnt_dofadr[[model.joint(j).id for j in joints]]
    dep = model.joint("torso/pitch3").dofadr[0]
    full = np.vstack([_full_jacobian(model, data, h.site_id) for h in ctrl.arms.values()])
    jac = full[:, dofs].copy()
    jac[:, 1] -= full[:, dep]
    jac[:, 2] -= full[:, dep]
    tau = data.qfrc_actuator[dofs]
    assert data.qfrc_actuator[dep] == 0.0
    assert np.abs(tau[:3]).max() > 1e-3
    np.testing.assert_allclose(jac @ tau, 0.0, atol=1e-8)
