"""The native Cartesian impedance against an independent numpy evaluation of 000 eq. 8."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.control.references import PoseReference
from bimanual_gym.envs import make_box_pick_place


@pytest.fixture(scope="module")
def env():
    env = make_box_pick_place()
    env.reset(seed=0)
    return env


def _quat_conj(q):
    return np.array([q[0], -q[1], -q[2], -q[3]])


def _quat_mul(a, b):
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ]
    )


def _rotvec(q):
    q = q if q[0] >= 0 else -q
    v = q[1:]
    s = np.linalg.norm(v)
    return np.zeros(3) if s < 1e-15 else 2.0 * np.arctan2(s, q[0]) * v / s


def _quat_to_mat(q):
    w, x, y, z = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def _random_spd(rng, diag_scale):
    a = rng.normal(size=(6, 6))
    k = a @ a.T + np.eye(6)
    scale = np.sqrt(diag_scale)
    return (scale[:, None] * k * scale[None, :]) / np.mean(np.diag(k))


def _random_state(env, rng):
    model, data = env.model, env.data
    mujoco.mj_resetData(model, data)
    for side, ctrl in env.arms.items():
        q = env._home_q[side] + rng.uniform(-0.2, 0.2, ctrl.qpos_ids.size)
        lo = model.jnt_range[model.dof_jntid[ctrl.dof_ids], 0]
        hi = model.jnt_range[model.dof_jntid[ctrl.dof_ids], 1]
        data.qpos[ctrl.qpos_ids] = np.clip(q, lo + 0.05, hi - 0.05)
        data.qvel[ctrl.dof_ids] = rng.uniform(-0.3, 0.3, ctrl.dof_ids.size)
    mujoco.mj_forward(model, data)


def _targets_near_ee(env, side, rng, stiffness):
    ctrl = env.arms[side]
    pos = env.data.site_xpos[ctrl.site_id] + rng.uniform(-0.03, 0.03, 3)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, env.data.site_xmat[ctrl.site_id])
    small = rng.uniform(-0.08, 0.08, 3)
    dq = np.concatenate([[1.0], 0.5 * small])
    quat = _quat_mul(quat, dq / np.linalg.norm(dq))
    return PoseReference(pos=pos, quat_wxyz=quat, stiffness=stiffness)


def _command(env, targets):
    """Command the given arms; the others keep holding their current end-effector pose."""
    full = dict(targets)
    for side in env.sides:
        if side not in full:
            full[side] = _targets_near_ee(env, side, np.random.default_rng(0), np.zeros(6))
    env.controller.command(env.data, full)


def _expected_torque(env, side, x_d_dot=None):
    """J^T (K x~ + D x~') + tau_null, with K, D, n as the controller set them: numpy only.

    ``x_d_dot``: the references' velocity in the target frame (6,), x~' = x_d' - x'."""
    model, data = env.model, env.data
    ctrl = env.arms[side]
    i = env.controller.side_index(side)
    gears, gains, damping = (
        env.controller.gears[i],
        env.controller.gains[i],
        env.controller.damping[i],
    )
    R_t = _quat_to_mat(data.mocap_quat[ctrl.mocap_id])
    p_t = data.mocap_pos[ctrl.mocap_id]
    q_ee = np.empty(4)
    mujoco.mju_mat2Quat(q_ee, data.site_xmat[ctrl.site_id])
    x_tilde = -np.concatenate(
        [
            R_t.T @ (data.site_xpos[ctrl.site_id] - p_t),
            _rotvec(_quat_mul(_quat_conj(data.mocap_quat[ctrl.mocap_id]), q_ee)),
        ]
    )
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, ctrl.site_id)
    jac = np.vstack([R_t.T @ jp, R_t.T @ jr])[:, ctrl.dof_ids]
    qd = data.qvel[ctrl.dof_ids]
    x_tilde_dot = -jac @ qd
    if x_d_dot is not None:
        x_tilde_dot = x_tilde_dot + x_d_dot
    K = gears.T @ np.diag(gains) @ gears
    D = gears.T @ np.diag(damping) @ gears
    tau = jac.T @ (K @ x_tilde + D @ x_tilde_dot)
    tendon = model.tendon(f"{side}/posture").id
    adr = model.tendon_adr[tendon]
    n = model.wrap_prm[adr : adr + model.tendon_num[tendon]]
    q = data.qpos[ctrl.qpos_ids]
    cfg = env.controller.config
    posture = env.controller.posture[i]
    tau_null = n * (-cfg.null_stiffness * n @ (q - posture) - cfg.null_damping * n @ qd)
    return tau + tau_null


@pytest.mark.parametrize("full", [False, True], ids=["diagonal-K", "full-K"])
def test_torques_match_eq8(env, full):
    rng = np.random.default_rng(1 if full else 0)
    worst = 0.0
    for _ in range(20):
        _random_state(env, rng)
        targets = {}
        for side in env.sides:
            diag = np.array([rng.uniform(100, 600)] * 3 + [rng.uniform(10, 60)] * 3)
            stiffness = _random_spd(rng, diag) if full else diag
            targets[side] = _targets_near_ee(env, side, rng, stiffness)
        _command(env, targets)
        mujoco.mj_forward(env.model, env.data)
        for side, ctrl in env.arms.items():
            # The joints' torque limits (Franka datasheet, actuatorfrcrange) clip the sum.
            limits = env.model.jnt_actfrcrange[env.model.dof_jntid[ctrl.dof_ids]]
            expected = np.clip(_expected_torque(env, side), limits[:, 0], limits[:, 1])
            applied = env.data.qfrc_actuator[ctrl.dof_ids]
            worst = max(worst, np.linalg.norm(applied - expected) / np.linalg.norm(expected))
    assert worst <= 1e-6, worst


@pytest.mark.parametrize("full", [False, True], ids=["diagonal-K", "full-K"])
def test_torques_match_eq8_with_the_reference_velocity(env, full):
    """Two commands one operator period apart: D acts on x~' = x_d' - x', with x_d' the
    references' backward difference over the period in the target frame (evaluated here from
    the two references, independently of the controller)."""
    rng = np.random.default_rng(11 if full else 10)
    period = 0.02
    worst, fed = 0.0, 0.0
    for _ in range(10):
        _random_state(env, rng)
        first, second = {}, {}
        for side in env.sides:
            diag = np.array([rng.uniform(100, 600)] * 3 + [rng.uniform(10, 60)] * 3)
            stiffness = _random_spd(rng, diag) if full else diag
            first[side] = _targets_near_ee(env, side, rng, stiffness)
            turn = rng.uniform(-0.01, 0.01, 3)  # 0.5 rad/s at most
            dq = np.concatenate([[1.0], 0.5 * turn])
            second[side] = PoseReference(
                first[side].pos + rng.uniform(-0.01, 0.01, 3),  # 0.5 m/s at most per axis
                _quat_mul(first[side].quat_wxyz, dq / np.linalg.norm(dq)),
                stiffness,
            )
        env.controller.command(env.data, first)
        env.data.time += period
        env.controller.command(env.data, second)
        mujoco.mj_forward(env.model, env.data)
        for side, ctrl in env.arms.items():
            a, b = first[side], second[side]
            R_t = _quat_to_mat(b.quat_wxyz)
            x_d_dot = np.concatenate(
                [
                    R_t.T @ (b.pos - a.pos) / period,
                    _rotvec(_quat_mul(_quat_conj(a.quat_wxyz), b.quat_wxyz)) / period,
                ]
            )
            fed = max(fed, np.linalg.norm(x_d_dot))
            limits = env.model.jnt_actfrcrange[env.model.dof_jntid[ctrl.dof_ids]]
            expected = np.clip(_expected_torque(env, side, x_d_dot), limits[:, 0], limits[:, 1])
            applied = env.data.qfrc_actuator[ctrl.dof_ids]
            worst = max(worst, np.linalg.norm(applied - expected) / np.linalg.norm(expected))
    assert fed > 0.1  # the references did move
    assert worst <= 1e-6, worst


def test_reference_velocity_is_capped_and_can_be_switched_off(env):
    rng = np.random.default_rng(12)
    _random_state(env, rng)
    k = np.array([300.0] * 3 + [30.0] * 3)
    a = _targets_near_ee(env, "left", rng, k)
    jump = PoseReference(
        a.pos + np.array([0.3, 0.0, 0.0]), a.quat_wxyz, k
    )  # 15 m/s over one period
    c, i = env.controller, env.controller.side_index("left")
    _command(env, {"left": a})
    env.data.time += 0.02
    _command(env, {"left": jump})
    np.testing.assert_allclose(np.linalg.norm(c.reference_velocity[i, :3]), 1.7, rtol=1e-12)
    saved = c.config
    c.config = ImpedanceConfig(reference_velocity_feedforward=False)
    env.data.time += 0.02
    _command(env, {"left": a})
    c.config = saved
    assert not c.reference_velocity.any()
    assert not env.model.actuator_biasprm[: 6 * len(env.sides), 0].any()
    # q and -q are the same orientation: a sign flip of the reference is no rotation.
    flipped = PoseReference(a.pos, -a.quat_wxyz, k)
    env.data.time += 0.02
    _command(env, {"left": flipped})
    assert np.abs(c.reference_velocity[i, 3:]).max() < 1e-9


def test_full_stiffness_applied_as_given(env):
    rng = np.random.default_rng(3)
    _random_state(env, rng)
    K = _random_spd(rng, np.array([300.0] * 3 + [30.0] * 3))
    _command(env, {"left": _targets_near_ee(env, "left", rng, K)})
    c, i = env.controller, env.controller.side_index("left")
    np.testing.assert_allclose(c.gears[i].T @ np.diag(c.gains[i]) @ c.gears[i], K, atol=1e-9)
    gear = env.model.actuator_gear[[env.model.actuator(f"left/impedance{k}").id for k in range(6)]]
    np.testing.assert_allclose(gear, c.gears[i])


def test_gravity_compensation_equals_gravity_torque(env):
    rng = np.random.default_rng(4)
    _random_state(env, rng)
    model, data = env.model, env.data
    still = mujoco.MjData(model)
    still.qpos[:] = data.qpos
    mujoco.mj_forward(model, still)  # qvel = 0: qfrc_bias is the gravity torque alone
    for ctrl in env.arms.values():
        np.testing.assert_allclose(
            data.qfrc_gravcomp[ctrl.dof_ids], still.qfrc_bias[ctrl.dof_ids], rtol=1e-9, atol=1e-9
        )


def test_zero_error_gives_only_gravity_compensation(env):
    rng = np.random.default_rng(5)
    _random_state(env, rng)
    model, data = env.model, env.data
    for ctrl in env.arms.values():
        data.qvel[ctrl.dof_ids] = 0.0
    mujoco.mj_forward(model, data)
    saved = env.controller.posture.copy()
    targets = {}
    for i, (side, ctrl) in enumerate(env.arms.items()):
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[ctrl.site_id])
        pos = data.site_xpos[ctrl.site_id].copy()
        env.controller.posture[i] = data.qpos[ctrl.qpos_ids]  # posture error zero too
        targets[side] = PoseReference(pos, quat, np.array([600.0] * 3 + [60.0] * 3))
    env.controller.command(data, targets)
    mujoco.mj_forward(model, data)
    env.controller.posture[:] = saved
    for ctrl in env.arms.values():
        assert np.max(np.abs(data.qfrc_actuator[ctrl.dof_ids])) < 1e-9


def test_torque_linear_in_stiffness(env):
    rng = np.random.default_rng(6)
    _random_state(env, rng)
    model, data = env.model, env.data
    for ctrl in env.arms.values():
        data.qvel[ctrl.dof_ids] = 0.0  # no damping term, no posture damping
    ctrl = env.arms["right"]
    target = _targets_near_ee(env, "right", rng, np.array([200.0] * 3 + [20.0] * 3))
    saved = env.controller.config
    env.controller.config = ImpedanceConfig(null_stiffness=0.0, null_damping=0.0)
    torques = []
    for scale in (1.0, 2.0):
        stiffness = scale * target.stiffness
        _command(env, {"right": PoseReference(target.pos, target.quat_wxyz, stiffness)})
        mujoco.mj_forward(model, data)
        torques.append(data.qfrc_actuator[ctrl.dof_ids].copy())
    env.controller.config = saved
    np.testing.assert_allclose(torques[1], 2.0 * torques[0], rtol=1e-9)


def test_posture_term_applies_no_end_effector_force(env):
    rng = np.random.default_rng(7)
    _random_state(env, rng)
    model, data = env.model, env.data
    ctrl = env.arms["left"]
    _command(env, {"left": _targets_near_ee(env, "left", rng, np.zeros(6))})  # K = 0: posture
    mujoco.mj_forward(model, data)
    tau = data.qfrc_actuator[ctrl.dof_ids]
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, ctrl.site_id)
    jac = np.vstack([jp, jr])[:, ctrl.dof_ids]
    wrench = np.linalg.solve(jac @ jac.T, jac @ tau)  # the static end-effector wrench J^+T tau
    assert np.linalg.norm(tau) > 1e-3  # the posture term does act
    assert np.linalg.norm(wrench) < 1e-9 * max(1.0, np.linalg.norm(tau))


def test_damping_is_critical_along_principal_directions(env):
    """d_i = 2 xi sqrt(k_i m_i), m_i the effective mass along e_i (here the target axes)."""
    rng = np.random.default_rng(8)
    _random_state(env, rng)
    model, data = env.model, env.data
    ctrl = env.arms["left"]
    k = np.array([400.0] * 3 + [40.0] * 3)
    _command(env, {"left": _targets_near_ee(env, "left", rng, k)})
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jp, jr, ctrl.site_id)
    R_t = _quat_to_mat(data.mocap_quat[ctrl.mocap_id])
    jac = np.vstack([R_t.T @ jp, R_t.T @ jr])
    M = np.zeros((model.nv, model.nv))
    mujoco.mj_fullM(model, data, M)
    effective_mass = 1.0 / np.diag(jac @ np.linalg.solve(M, jac.T))  # Khatib's m_u
    cfg = env.controller.config
    cap = np.array([cfg.max_lin_inertia] * 3 + [cfg.max_rot_inertia] * 3)
    expected = 2.0 * 1.0 * np.sqrt(k * np.minimum(effective_mass, cap))
    damping = env.controller.damping[env.controller.side_index("left")]
    np.testing.assert_allclose(damping, expected, rtol=1e-6)


def test_config_validation():
    with pytest.raises(ValueError, match="damping_ratio"):
        ImpedanceConfig(damping_ratio=0.0)
    with pytest.raises(ValueError, match="null_stiffness"):
        ImpedanceConfig(null_stiffness=-1.0)


def _tracking(feedforward: bool) -> tuple[float, float]:
    """(lag [s], rms error [m]) of the left end effector behind an operator hand moving
    sinusoidally (4 cm, 0.5 Hz, sideways) at stiffness index 0.5, through the whole env."""
    env = make_box_pick_place(impedance=ImpedanceConfig(reference_velocity_feedforward=feedforward))
    env.reset(seed=0)
    myo, home = env.interface, env.task.home_hand_poses
    ref, ee = [], []
    for k in range(150):
        offset = np.array([0.0, 0.04 * np.sin(2.0 * np.pi * 0.5 * (k + 1) * env.dt), 0.0])
        poses = {side: (pos + offset, quat) for side, (pos, quat) in home.items()}
        action = myo.action_for(poses)
        for side in env.sides:
            action[myo.layout.slice(f"{side}/upper_arm_emg")] = 0.5 * myo.config.arm(side).a_max / 8
        env.step(action)
        ref.append(poses["left"][0][1])
        ee.append(env.data.site_xpos[env.arms["left"].site_id][1])
    ref, ee = np.array(ref[50:]), np.array(ee[50:])  # after the start-up transient
    errors = [np.mean((ee[lag:] - ref[: ref.size - lag]) ** 2) for lag in range(25)]
    return int(np.argmin(errors)) * env.dt, float(np.sqrt(np.mean((ee - ref) ** 2)))


def test_feeding_the_reference_velocity_forward_cuts_the_tracking_lag():
    """000 eq. 8's D x~' with x~' = x_d' - x': measured 0.26 s lag and 2.0 cm rms error
    without the references' velocity, 0.06 s and 0.7 cm with it."""
    lag_without, rms_without = _tracking(False)
    lag_with, rms_with = _tracking(True)
    assert lag_without >= 0.2
    assert lag_with <= 0.1
    assert rms_with < 0.4 * rms_without


def test_reference_velocity_low_pass_keeps_sensor_noise_out(env):
    """References jittering by 1.5 mm per sample (white, no motion): the raw backward
    difference would feed ~0.1 m/s forward; the 5 Hz low-pass feeds a fraction of it."""
    rng = np.random.default_rng(13)
    _random_state(env, rng)
    k = np.array([300.0] * 3 + [30.0] * 3)
    base = _targets_near_ee(env, "left", rng, k)
    c, i = env.controller, env.controller.side_index("left")
    fed, raw = [], []
    previous = base.pos
    for _ in range(200):
        pos = base.pos + rng.normal(0.0, 0.0015, 3)
        _command(env, {"left": PoseReference(pos, base.quat_wxyz, k)})
        env.data.time += 0.02
        fed.append(c.reference_velocity[i, :3].copy())
        raw.append((pos - previous) / 0.02)
        previous = pos
    fed_rms = np.sqrt(np.mean(np.square(fed[20:])))
    raw_rms = np.sqrt(np.mean(np.square(raw[20:])))
    assert fed_rms < 0.35 * raw_rms, (fed_rms, raw_rms)
