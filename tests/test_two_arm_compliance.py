"""004 §V on Justin (control/two_arm_compliance.py): the applied torques are the gradient of the
springs' potential V = V_dr + V_dl + V_rl (an independent numpy evaluation, central
differences, relative error <= 1e-6, random states, full symmetric K_t), the controlled robot
is passive (zero input, damping: 004 §V-A's stored energy, with V at the chain the springs act
on, never increases at any 1 ms physics step; rigid and flexible joints; controllers made
non-passive fail the same check, and V at the link hands is shown to be no storage of flexible
joints), and the coupling spring alone pulls the hands with equal and opposite forces.

Measured (the passivity scenario, 1.2 s, flexible joints): the largest change of the stored
energy in one physics step / S_0 (negative: every step loses), and the energy gained over
all steps that gain / S_0:

    integrator    step      V at the springs' chain    V at the link hands
    implicitfast  1 ms      -2.2e-5, gain 0            +1.5e-3, gain 8.6e-3
    implicitfast  0.5 ms    -1.1e-5, gain 0            +1.0e-3, gain 1.0e-2
    implicitfast  0.125 ms  -2.8e-6, gain 0            +2.5e-4, gain 9.1e-3
    implicit      (the same as implicitfast to 3 digits)
    RK4           1, 0.5 ms diverge
    RK4           0.25 ms   +3.3e-4, gain 4.7e-3       +1.2e-3, gain 3.3e-2
    RK4           0.125 ms  -2.8e-6, gain 0            +2.6e-4, gain 9.0e-3
    Euler         1, 0.5 ms diverge; 0.25 ms +2.5e-2, gain 0.15 (both); 0.125 ms as RK4

Rigid joints: every step loses (at least 1.7e-6 S_0 at 1 ms, implicitfast; RK4 diverges at
1 ms there too: it and Euler take the springs' damping explicitly, the implicit integrators
implicitly). With the springs' chain, only the explicit integrators near their stability
limit (0.25 ms) gain: their discretisation error, gone at 0.125 ms. The link-hand column's
gain does not shrink with the step: no discretisation error, no storage function either
(control/two_arm_compliance.py, "Passivity")."""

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
    PHYSICS_DT_S,
    JustinRobots,
    SpatialSpring,
    TwoArmCompliance,
)
from bimanual_gym.robots.justin import (
    LWR_JOINT_STIFFNESS,
    LWR_JOINTS,
    LWR_POSTURE_RAD,
    TORSO_JOINT_STIFFNESS,
    TORSO_JOINTS,
    JustinConfig,
)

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


def _controlled(rng, config: ImpedanceConfig):
    """The scene (rigid, no gravity) at a random state, its controller reset there."""
    robots, model, data = _scene()
    _random_state(model, data, rng)
    ctrl = robots.controller(model, config, 0.02)
    ctrl.reset(data)
    return model, data, ctrl


def _random_psd(rng, scale: float) -> np.ndarray:
    a = rng.normal(size=(3, 3))
    return scale * (a @ a.T / 3.0 + 0.2 * np.eye(3))


def _hand(model, data, side, prefix=""):
    """The pose of ``side``'s hand site: the link chain's (``prefix`` "") or the motor chain's
    ("motor/", flexible joints: where the controller's springs act)."""
    site = model.site(f"{prefix}{side}/ee").id
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, data.site_xmat[site])
    return data.site_xpos[site].copy(), quat, data.site_xmat[site].reshape(3, 3).copy()


def _turned(quat: np.ndarray, axis: np.ndarray, angle: float) -> np.ndarray:
    """``quat`` (wxyz) turned by ``angle`` [rad] about the unit ``axis`` of its own frame."""
    turn = np.empty(4)
    mujoco.mju_axisAngle2Quat(turn, axis, angle)
    turned = np.empty(4)
    mujoco.mju_mulQuat(turned, quat, turn)
    return turned


def _rotvec(rel: np.ndarray) -> np.ndarray:
    """Rotation vector of a rotation matrix (numpy, independent of MuJoCo's)."""
    angle = np.arccos(np.clip((np.trace(rel) - 1.0) / 2.0, -1.0, 1.0))
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    if angle < 1e-12:
        return 0.5 * axis
    return angle / (2.0 * np.sin(angle)) * axis


def _potential(model, data, refs, prefix="") -> float:
    """V of 004 §V-C as executed (module docstring of two_arm_compliance): the arm springs'
    ½ Δp_tᵀ K Δp_t + ½ rᵀ K_r r in the target frame, the coupling spring's ½ (Δp - Δp_d)ᵀ K_t
    (Δp - Δp_d) in the world, Δp from the level frame on the left hand to the right hand;
    the hands those of the chain ``prefix`` names (:func:`_hand`)."""
    v = 0.0
    for side in SIDES:
        p, _, rot = _hand(model, data, side, prefix)
        ref = refs[side]
        rot_d = np.empty(9)
        mujoco.mju_quat2Mat(rot_d, ref.quat_wxyz)
        rot_d = rot_d.reshape(3, 3)
        x = np.concatenate([rot_d.T @ (p - ref.pos), _rotvec(rot_d.T @ rot)])
        v += 0.5 * x @ ref.stiffness @ x
    spring = refs[COUPLING_KEY]
    p_r, _, _ = _hand(model, data, COUPLING[0], prefix)
    x = p_r - data.site_xpos[model.site(LEVEL_FRAME).id] - spring.offset[:3]
    k = np.asarray(spring.stiffness)
    v += 0.5 * x @ (k if k.ndim == 2 else np.diag(k))[:3, :3] @ x
    return v


@pytest.mark.parametrize("seed", range(4))
def test_torques_are_the_gradient_of_the_potential(seed):
    rng = np.random.default_rng(seed)
    model, data, ctrl = _controlled(rng, ImpedanceConfig(null_stiffness=0.0, null_damping=0.0))
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        axis = rng.normal(size=3)
        q_d = _turned(q, axis / np.linalg.norm(axis), rng.uniform(0.05, 0.5))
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
    model, data, ctrl = _controlled(rng, ImpedanceConfig(null_stiffness=0.0, null_damping=0.0))
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        desired[side] = (p, _turned(q, np.array([0.3, -0.5, 0.8]) / np.sqrt(0.98), 0.01))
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


def _joint_spring_energy(model, data) -> float:
    """½ (θ - q)ᵀ K (θ - q), eq. 1-2's joint springs, K from robots/justin.py's tables (not
    MuJoCo's ``mj_energyPos``, whose sum also holds gravity's potential)."""
    chains = [(TORSO_JOINTS, TORSO_JOINT_STIFFNESS)] + [
        (tuple(f"{side}/{j}" for j in LWR_JOINTS), LWR_JOINT_STIFFNESS) for side in SIDES
    ]
    energy = 0.0
    for joints, stiffness in chains:
        for joint, k in zip(joints, stiffness, strict=True):
            theta = data.qpos[model.joint(f"motor/{joint}").qposadr[0]]
            energy += 0.5 * k * (theta - data.qpos[model.joint(joint).qposadr[0]]) ** 2
    return energy


def _stored_energy(model, data, probe, refs, flexible, prefix) -> float:
    """004 §V-A's storage function of the controlled robot at ``data``'s state (its qpos and
    qvel copied to ``probe``, whose kinematics and mass matrix are brought to them: after
    ``mj_step`` the data's poses and M are of the state before the step, its qpos and qvel of
    the state after, and an energy mixing the two is of no instant at all):

        S = ½ q̇ᵀ M(q) q̇ + ½ θ̇ᵀ B_τ θ̇ + ½ (θ - q)ᵀ K (θ - q) + V(H(θ))

    the links' and the motors' kinetic energy (MuJoCo's M holds both: the motors' inertia is
    the motor joints' armature B_τ = (1 + K_τ)^-1 B, the inertia eq. 3's torque loop leaves,
    004 footnote 3), the joint springs of eq. 1-2 (:func:`_joint_spring_energy`) and the
    springs' potential V (:func:`_potential`) at the hands of the chain ``prefix`` names.
    Where the springs act, that is: the motor chain's hands H(θ) with flexible joints
    (control/two_arm_compliance.py evaluates eq. 5's compliance at q̄(θ) ≈ θ), the links'
    with rigid ones. No gravity term: every moving body carries ``gravcomp=1``, so gravity
    and its compensation cancel on each and do no work (checked in the run)."""
    probe.qpos[:], probe.qvel[:] = data.qpos, data.qvel
    mujoco.mj_fwdPosition(model, probe)
    momentum = np.zeros(model.nv)
    mujoco.mj_mulM(model, probe, momentum, probe.qvel)
    energy = 0.5 * probe.qvel @ momentum + _potential(model, probe, refs, prefix)
    return energy + (_joint_spring_energy(model, probe) if flexible else 0.0)


def _passivity_run(
    flexible: bool,
    prefix: str | None = None,
    timestep: float = PHYSICS_DT_S,
    seconds: float = 1.2,
    stiffness_scale: float = 1.0,
    damping_scale: float = 1.0,
) -> np.ndarray:
    """The stored energy (:func:`_stored_energy`) at the start and after every physics step of
    ``seconds`` with zero input: desired frames held still 0.1 m and 0.3 rad away from the
    hands, gravity on and compensated, the springs' damping and the joints' friction on; the
    controller commanded at the 50 Hz operator rate as the env does (poses brought to the
    state first). ``prefix``: whose hands V is taken at (default: where the springs act);
    ``stiffness_scale``, ``damping_scale``: the arm springs' applied stiffness and damping
    scaled after every command, V left as it is (deliberately non-passive controllers: a force
    that is not V's gradient, a negative damping)."""
    rng = np.random.default_rng(3)
    robots, model, data = _scene(flexible, gravity=True)
    model.opt.timestep = timestep
    moving = model.body_weldid != 0
    assert np.all(model.body_gravcomp[moving & (model.body_mass > 0)] == 1.0)
    probe = mujoco.MjData(model)
    _random_state(model, data, rng)
    ctrl = robots.controller(model, ImpedanceConfig(null_stiffness=0.0), 0.02)
    ctrl.reset(data)
    desired = {}
    for side in SIDES:
        p, q, _ = _hand(model, data, side)
        q_d = _turned(q, np.array([0.0, 0.6, 0.8]), 0.3)
        desired[side] = (p + np.array([0.06, 0.03, -0.08]), q_d)
    refs = TwoArmCompliance(arm_horizontal=300.0).references(desired)
    if prefix is None:
        prefix = "motor/" if flexible else ""
    arm_springs = [model.actuator(f"{s}/impedance{i}").id for s in SIDES for i in range(6)]
    substeps = round(0.02 / timestep)
    energies = [_stored_energy(model, data, probe, refs, flexible, prefix)]
    for _ in range(round(seconds / 0.02)):
        mujoco.mj_kinematics(model, data)
        ctrl.command(data, refs)
        model.actuator_biasprm[arm_springs, 1] *= stiffness_scale
        model.actuator_biasprm[arm_springs, 2] *= damping_scale
        for _ in range(substeps):
            mujoco.mj_step(model, data)
            energies.append(_stored_energy(model, data, probe, refs, flexible, prefix))
    return np.array(energies)


def _gains_energy(energies: np.ndarray) -> bool:
    """Whether some physics step ends with more stored energy than it started with, beyond
    rounding (1e-10 of the energy at the start), or with none that is finite (diverged)."""
    return not np.diff(energies).max() <= 1e-10 * energies[0]


@pytest.mark.parametrize("flexible", [False, True])
def test_zero_input_with_damping_never_gains_energy(flexible):
    """004 §V-A: passivity. With zero input the stored energy (:func:`_stored_energy`) never
    increases, at any 1 ms physics step of MuJoCo's implicitfast integrator (the env's), to
    rounding (:func:`_gains_energy`), and decays.

    The check used to pass with rigid joints only; flexible steps were allowed to gain 0.2 %
    of S_0, because its storage took V at the *link* hands H(q), no storage of this controller,
    whose springs act at the motors (``test_link_side_potential_is_no_storage_...`` below),
    and mixed instants (after ``mj_step``: M and poses of the state before the step,
    velocities of the one after). With the storage of the springs' chain not a step gains: the
    integrator's discretisation error is below every step's dissipation here (implicit, and
    RK4 and Euler at the 0.125 ms they need to be stable, agree: module docstring), so the
    property is checked at the env's own step."""
    energies = _passivity_run(flexible)
    assert energies[0] > 1.0 and energies[-1] < 0.05 * energies[0]
    assert not _gains_energy(energies), np.diff(energies).max() / energies[0]


@pytest.mark.parametrize("flexible", [False, True])
@pytest.mark.parametrize(
    "applied",
    [{"stiffness_scale": 2.0}, {"damping_scale": -1.0}],
    ids=["force-not-the-gradient", "negative-damping"],
)
def test_passivity_check_catches_a_non_passive_controller(flexible, applied):
    """The check can fail: arm springs that push twice as hard as V's gradient, or whose
    damping is negated, gain energy (measured, largest one-step gain / S_0: 2.8e-3 rigid,
    8.9e-3 flexible; negated damping: 5.8 rigid, and with flexible joints the simulation
    diverges: the motor chain's small inertia makes the implicit step's M - h D indefinite)."""
    assert _gains_energy(_passivity_run(flexible, seconds=0.2, **applied))


def test_link_side_potential_is_no_storage_of_flexible_joints():
    """A storage taken with V at the link hands H(q) (the bookkeeping this module used before)
    gains energy with flexible joints, and not as a discretisation error would: the energy it
    gains in 0.2 s does not shrink when the step is halved (measured: 0.86 % of the start's at
    1 ms, 1.01 % at 0.5 ms; a first-order integrator's error would halve, at least). It is the
    continuous dynamics: that storage's rate is the true one's (minus the dissipation) plus
    d/dt [V(q) - V(θ)], and V(q) - V(θ) ≈ -∇V(θ)ᵀ(θ - q) follows the joints' deflection, which
    oscillates with the joints' own modes and is no dissipation."""
    gains = []
    for timestep in (PHYSICS_DT_S, PHYSICS_DT_S / 2):
        energies = _passivity_run(True, prefix="", timestep=timestep, seconds=0.2)
        gains.append(np.clip(np.diff(energies), 0.0, None).sum() / energies[0])
    assert gains[0] > 1e-3 and gains[1] > 0.8 * gains[0], gains


def test_coupling_spring_alone_pulls_the_hands_equal_and_opposite():
    """Arm springs off, coupling spring on: the right hand gets f = -K_t (Δp - Δp_d) (horizontal)
    at its site, the level frame on the left hand -f, which the frame (1 g) hands on to the left
    hand through its constraint: the left arm's joints get J_lᵀ (-f)."""
    rng = np.random.default_rng(4)
    model, data, ctrl = _controlled(rng, ImpedanceConfig(null_stiffness=0.0))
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
