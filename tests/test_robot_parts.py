"""Robots as named parts: chains of any DoF under the Cartesian impedance (the nullspace term for
kernels of dimension 0, 1 and 4), a spring between two parts, a mobile base's velocity servos,
typed references dispatched by type, and the observation layout the parts give."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bimanual_gym.control.impedance import (
    CartesianImpedance,
    ImpedanceConfig,
    add_cartesian_impedance,
    null_dimension,
)
from bimanual_gym.control.references import (
    BaseVelocityReference,
    JointReference,
    PoseReference,
    SpringReference,
    spring_key,
)
from bimanual_gym.robots.parts import PartKind, RobotPart, chain_joints

AXES = ([0, 0, 1], [0, 1, 0], [1, 0, 0])  # cycled along a chain: a generic, full-rank J
K = np.array([400.0, 400.0, 400.0, 20.0, 20.0, 20.0])


def _add_chain(parent, name: str, n: int, first: int = 0) -> tuple[object, tuple[str, ...]]:
    """``n`` hinge links of 0.15 m under ``parent``; returns the last body and the joints."""
    joints, body = [], parent
    for i in range(n):
        body = body.add_body(name=f"{name}/link{i}", pos=[0.0, 0.0, 0.15 if i else 0.05])
        body.add_geom(
            type=mujoco.mjtGeom.mjGEOM_CAPSULE,
            size=[0.03, 0.06],
            mass=1.0,
            contype=0,
            conaffinity=0,
        )
        joint = f"{name}/j{i}"
        body.add_joint(name=joint, axis=AXES[(first + i) % 3], range=[-3.0, 3.0])
        joints.append(joint)
    return body, tuple(joints)


def _scene(arm_dofs: tuple[int, ...], torso_dofs: int = 0, base: bool = False):
    """Arms of ``arm_dofs`` joints (on a torso of ``torso_dofs`` joints and/or a planar base),
    with the impedance actuators; no gravity (the test checks the control law alone)."""
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.gravity = [0.0, 0.0, 0.0]
    spec.option.timestep = 0.001
    parts: list[RobotPart] = []
    root = spec.worldbody
    carrier = None
    if base:
        root = root.add_body(name="base")
        root.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.2, 0.2, 0.05],
            mass=50.0,
            contype=0,
            conaffinity=0,
        )
        joints = ("base/x", "base/y", "base/yaw")
        root.add_joint(name=joints[0], type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0])
        root.add_joint(name=joints[1], type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 1, 0])
        root.add_joint(name=joints[2], axis=[0, 0, 1])
        parts.append(RobotPart("base", PartKind.BASE, joints))
        carrier = "base"
    if torso_dofs:
        root, joints = _add_chain(root, "torso", torso_dofs, first=0)
        parts.append(RobotPart("torso", PartKind.TORSO, joints, carried_by=carrier))
        carrier = "torso"
    for a, n in enumerate(arm_dofs):
        name = f"arm{a}"
        mount = root.add_body(name=f"{name}/mount", pos=[0.0, 0.3 * (a - 0.5), 0.1])
        last, joints = _add_chain(mount, name, n, first=1)
        last.add_site(name=f"{name}/ee", pos=[0.0, 0.0, 0.1])
        parts.append(
            RobotPart(name, PartKind.ARM, joints, ee_site=f"{name}/ee", carried_by=carrier)
        )
    springs = (("arm0", "arm1"),) if len(arm_dofs) == 2 else ()
    add_cartesian_impedance(spec, parts, springs)
    model = spec.compile()
    return model, mujoco.MjData(model), tuple(parts), springs


def _chain_jacobian(model, data, part, parts) -> tuple[np.ndarray, np.ndarray]:
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], model.site(part.ee_site).id)
    dofs = model.jnt_dofadr[[model.joint(j).id for j in chain_joints(parts, part)]]
    return jac[:, dofs], dofs


@pytest.mark.parametrize(("arm", "torso", "kernel"), [(4, 0, 0), (7, 0, 1), (7, 3, 4), (5, 0, 0)])
def test_nullspace_term_is_the_projected_posture_spring(arm, torso, kernel):
    """tau = (I - J^+ J)(-k_n (q - q0)) on the chain, evaluated independently (SVD projector),
    for kernels of dimension 0 (4- and 5-DoF), 1 (7) and 4 (torso 3 + arm 7 = 10)."""
    model, data, parts, _ = _scene((arm,), torso)
    part = parts[-1]
    assert null_dimension(parts, part) == kernel
    rng = np.random.default_rng(arm + torso)
    data.qpos[:] = rng.uniform(-0.8, 0.8, model.nq)
    mujoco.mj_forward(model, data)
    config = ImpedanceConfig(null_stiffness=7.0, null_damping=1.0)
    ctrl = CartesianImpedance(model, parts, config)
    ctrl.reset(data)  # targets at the end effector: the impedance term is zero
    offset = rng.normal(scale=0.2, size=len(ctrl.posture[0]))
    ctrl.posture[0] = ctrl.posture[0] + offset
    pose = PoseReference(data.site_xpos[ctrl.arms[part.name].site_id].copy(), np.zeros(4), K)
    mujoco.mju_mat2Quat(pose.quat_wxyz, data.site_xmat[ctrl.arms[part.name].site_id])
    for _ in range(2):  # the second call starts from the first's basis (continuity path)
        ctrl.command(data, {part.name: pose})
    mujoco.mj_forward(model, data)

    jac, dofs = _chain_jacobian(model, data, part, parts)
    basis = ctrl.null[0]
    assert basis.shape == (kernel, len(dofs))
    np.testing.assert_allclose(basis @ basis.T, np.eye(kernel), atol=1e-12)
    np.testing.assert_allclose(jac @ basis.T, 0.0, atol=1e-10)
    projector = np.eye(len(dofs)) - np.linalg.pinv(jac) @ jac
    expected = projector @ (config.null_stiffness * offset)
    np.testing.assert_allclose(data.qfrc_actuator[dofs], expected, atol=1e-8)
    # No force at the end effector: J tau = 0 (the static projection).
    np.testing.assert_allclose(jac @ data.qfrc_actuator[dofs], 0.0, atol=1e-8)


def test_impedance_drives_a_four_dof_arm():
    """No kernel, no posture actuators, the same law: the end effector moves to the target
    position along the directions the arm can reach."""
    model, data, parts, _ = _scene((4,))
    assert not any(model.actuator(i).name.endswith("posture") for i in range(model.nu))
    data.qpos[:] = [0.3, 0.5, -0.4, 0.6]
    mujoco.mj_forward(model, data)
    ctrl = CartesianImpedance(model, parts)
    ctrl.reset(data)
    site = ctrl.arms["arm0"].site_id
    start = data.site_xpos[site].copy()
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    goal = start + np.array([0.0, 0.0, -0.05])
    k_position = np.r_[K[:3], 0.0, 0.0, 0.0]  # 4 joints: position only is reachable exactly
    for _ in range(100):
        ctrl.command(data, {"arm0": PoseReference(goal, quat, k_position)})
        mujoco.mj_step(model, data, nstep=20)
    assert np.linalg.norm(data.site_xpos[site] - goal) < 0.02 * np.linalg.norm(start - goal)
    assert not data.warning.number.any()


def test_spring_between_two_parts_pulls_both_hands_equal_and_opposite():
    model, data, parts, springs = _scene((7, 7))
    data.qpos[:] = np.random.default_rng(1).uniform(-0.5, 0.5, model.nq)
    mujoco.mj_forward(model, data)
    ctrl = CartesianImpedance(model, parts, ImpedanceConfig(null_stiffness=0.0), springs)
    assert ctrl.accepts()[spring_key("arm0", "arm1")] == (SpringReference,)
    ctrl.reset(data)
    refs = {}
    for p in ctrl.sides:  # each hand held where it is with zero stiffness: only the spring acts
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[ctrl.arms[p].site_id])
        refs[p] = PoseReference(data.site_xpos[ctrl.arms[p].site_id].copy(), quat, np.zeros(6))
    k = np.array([300.0, 200.0, 100.0, 5.0, 4.0, 3.0])
    offset = np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0])
    spring = SpringReference(("arm0", "arm1"), k, np.zeros(6), offset)
    ctrl.command(data, {**refs, spring.key: spring})
    mujoco.mj_forward(model, data)
    a, b = (model.site(f"arm{i}/ee").id for i in range(2))
    ids = [model.actuator(f"{spring.key}/spring{i}").id for i in range(6)]
    # The length: the first hand's displacement from the second, in the second's frame.
    displacement = data.site_xmat[b].reshape(3, 3).T @ (data.site_xpos[a] - data.site_xpos[b])
    np.testing.assert_allclose(data.actuator_length[ids[:3]], displacement, atol=1e-12)
    np.testing.assert_allclose(
        data.actuator_force[ids], -k * (data.actuator_length[ids] - offset), atol=1e-9
    )
    # Without rotational stiffness the joint torques are J_a^T f - J_b^T f, f the spring's
    # force in the world: equal and opposite on the two hands.
    jac_a, jac_b = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jac_a, None, a)
    mujoco.mj_jacSite(model, data, jac_b, None, b)
    k_lin = SpringReference(("arm0", "arm1"), np.r_[k[:3], 0, 0, 0], np.zeros(6), offset)
    ctrl.command(data, {**refs, k_lin.key: k_lin})
    mujoco.mj_forward(model, data)
    force_world = data.site_xmat[b].reshape(3, 3) @ data.actuator_force[ids[:3]]
    np.testing.assert_allclose(
        data.qfrc_actuator, (jac_a - jac_b).T @ force_world, atol=1e-6 * np.abs(force_world).max()
    )
    # Left out, the spring is off.
    ctrl.command(data, refs)
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.actuator_force[ids], 0.0, atol=1e-12)


def test_base_follows_its_velocity_reference_and_observes_its_planar_state():
    model, data, parts, _ = _scene((5,), base=True)
    ctrl = CartesianImpedance(model, parts)
    assert ctrl.accepts()["base"] == (BaseVelocityReference,)
    mujoco.mj_forward(model, data)
    ctrl.reset(data)
    site = ctrl.arms["arm0"].site_id
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    hold = PoseReference(data.site_xpos[site].copy(), quat, np.zeros(6))
    v = np.array([0.2, -0.1, 0.3])
    for _ in range(50):
        ctrl.command(data, {"arm0": hold, "base": BaseVelocityReference(v)})
        mujoco.mj_step(model, data, nstep=20)
    base_dofs = model.jnt_dofadr[[model.joint(j).id for j in parts[0].joints]]
    np.testing.assert_allclose(data.qvel[base_dofs], v, rtol=0.02)
    assert parts[0].observation_layout().names == (
        "base/pose/x",
        "base/pose/y",
        "base/pose/yaw",
        "base/velocity/x",
        "base/velocity/y",
        "base/velocity/yaw",
    )
    ctrl.command(data, {"arm0": hold})  # left out: the base stops
    assert not data.ctrl[ctrl._bases["base"]].any()


def test_references_are_dispatched_by_type_and_misaddressed_ones_fail():
    model, data, parts, _ = _scene((7,))
    mujoco.mj_forward(model, data)
    ctrl = CartesianImpedance(model, parts)
    with pytest.raises(TypeError, match=r"JointReference.*takes: PoseReference"):
        ctrl.command(data, {"arm0": JointReference(np.zeros(7))})
    with pytest.raises(ValueError, match="stiffness"):
        ctrl.command(data, {"arm0": PoseReference(np.zeros(3), np.array([1.0, 0, 0, 0]))})
    with pytest.raises(KeyError, match="arm9"):
        ctrl.command(data, {"arm0": PoseReference(np.zeros(3), np.r_[1.0, 0, 0, 0], K), "arm9": 1})
    row = ctrl.reference_row("arm0", PoseReference(np.zeros(3), np.r_[1.0, 0, 0, 0], K))
    assert len(row) == len(ctrl.reference_names("arm0")) == 43


def test_part_validation_names_what_is_wrong():
    with pytest.raises(ValueError, match="end-effector"):
        RobotPart("arm", PartKind.ARM, ("j",))
    with pytest.raises(ValueError, match="x, y, yaw"):
        RobotPart("base", PartKind.BASE, ("x", "y"))
    with pytest.raises(ValueError, match="'/'"):
        RobotPart("left/arm", PartKind.TORSO, ("j",))
    parts = (RobotPart("arm", PartKind.ARM, ("j",), ee_site="ee", carried_by="torso"),)
    with pytest.raises(KeyError, match="parts: \\('arm',\\)"):
        chain_joints(parts, parts[0])


def test_one_baxter_arm_alone_is_an_ordinary_case():
    """001 leads one Baxter arm: the robots are that arm's part only; its controller takes a
    joint or a pose reference for it and nothing for the other arm."""
    from bimanual_gym.control.kinematic import RIGHT_JOINT_GAINS, KinematicConfig
    from bimanual_gym.envs.scene import build_scene
    from bimanual_gym.envs.teleop_env import robot_observation_layout
    from bimanual_gym.envs.whiteboard import BaxterArms

    robots = BaxterArms(sides=("right",))
    model = build_scene(robots, lambda spec: None, "one_arm")
    assert not any(model.actuator(i).name.startswith("left/") for i in range(model.nu))
    ctrl = robots.controller(model, KinematicConfig(), 1.0 / 30.0)
    assert ctrl.accepts() == {"right": (PoseReference, JointReference)}
    names = robot_observation_layout(robots.parts).names
    assert names[0] == "right/q/0" and not any(n.startswith("left/") for n in names)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    ctrl.reset(data)
    q = data.qpos[ctrl.arms["right"].qpos_ids].copy()
    ctrl.command(data, {"right": JointReference(q + 0.01)})
    servo = [model.actuator(f"{j}_servo").id for j in robots.parts[0].joints]
    np.testing.assert_allclose(data.ctrl[servo], np.array(RIGHT_JOINT_GAINS.kp) * 0.01)
    with pytest.raises(KeyError, match="left"):
        ctrl.command(data, {"right": JointReference(q), "left": JointReference(q)})


def test_direct_mappings_follow_a_declared_correspondence():
    from bimanual_gym.autonomy import IndependentDualArm
    from bimanual_gym.interface.gestures import Gesture
    from bimanual_gym.interface.haptic_devices import FalconCommand, FalconMode, OmniCommand
    from bimanual_gym.interface.haptic_mapping import DirectDeviceMapping
    from bimanual_gym.interface.myo_state import MyoArmState

    unit = np.array([1.0, 0.0, 0.0, 0.0])
    hands = {
        side: MyoArmState(np.full(3, i), unit, 0.5 * i, Gesture.REST)
        for i, side in enumerate(("left", "right"))
    }
    same = IndependentDualArm()(hands, {})
    crossed = IndependentDualArm(correspondence={"left": "arm_b", "right": "arm_a"})(hands, {})
    assert set(crossed) == {"arm_a", "arm_b"}
    np.testing.assert_array_equal(crossed["arm_a"].pos, same["right"].pos)
    np.testing.assert_array_equal(crossed["arm_b"].stiffness, same["left"].stiffness)
    with pytest.raises(KeyError, match="right"):
        IndependentDualArm(correspondence={"left": "arm_a"})(hands, {})

    falcon = FalconCommand(
        np.zeros(3), np.zeros(3), unit, FalconMode.POSITION, True, False, np.zeros(3), False
    )
    omni = OmniCommand(np.zeros(7), True, False)
    # The reference type follows the command's type, whichever part the device is mapped to.
    refs = DirectDeviceMapping(correspondence={"left": "right", "right": "left"})(
        {"left": falcon, "right": omni}, {}
    )
    assert type(refs["right"]) is PoseReference and type(refs["left"]) is JointReference
    with pytest.raises(TypeError, match="FalconCommand, OmniCommand"):
        DirectDeviceMapping()({"left": hands["left"]}, {})
