"""The whiteboard tasks of 003 on Baxter: workcell, kinematic control, devices in the loop,
assistance, board detachment, wiping and the simulated operator."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.control.kinematic import LEFT_TASK_GAINS, RIGHT_JOINT_GAINS, JointReference
from bimanual_gym.envs import surface_metrics as sm
from bimanual_gym.envs import whiteboard as wb
from bimanual_gym.geometry import mat_to_quat, quat_to_mat, quat_wxyz_to_rpy
from bimanual_gym.interface.haptic.channels import OMNI_CENTRE_RAD
from bimanual_gym.policies.haptic_operator import HapticOperator, HapticOperatorParams
from bimanual_gym.robots.baxter import BAXTER_VELOCITY_LIMITS_RAD_S
from bimanual_gym.wrappers import HapticAssistance

POSE, WIPE, CLEAN = (f"bimanual_gym/Whiteboard{t}-v0" for t in ("Pose", "Wipe", "Clean"))


def falcon(pos=(0.0, 0.0, 0.0), deadman=0.0, pos_mode=0.0, ori_mode=0.0):
    return [*pos, deadman, pos_mode, ori_mode, 0.0]


def omni(q=OMNI_CENTRE_RAD, deadman=0.0):
    return [*q, deadman, 0.0]


def action(f=None, o=None):
    return np.array((f or falcon()) + (o or omni()), dtype=float)


def named(env, obs, name):
    """The observation channels of group ``name`` (wrappers' channels included)."""
    names = env.get_wrapper_attr("observation_names")
    idx = [i for i, n in enumerate(names) if n == name or n.startswith(f"{name}/")]
    assert idx, name
    return obs[idx]


def arm_q(env, side):
    u = env.unwrapped
    return u.data.qpos[u.arms[side].qpos_ids].copy()


# --- the workcell --------------------------------------------------------------------------


def test_start_poses_are_003s():
    """T1 starts at 003's e_p(0) = 0.66 m, e_o(0) = 2.34 rad; T2 with the board at the target
    and the eraser facing it from its stand-off."""
    for env_id in (POSE, CLEAN):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=0)
        assert named(env, obs, "board/position_error")[0] == pytest.approx(sm.EP0_M, rel=0.01)
        assert named(env, obs, "board/orientation_error")[0] == pytest.approx(sm.EO0_RAD, rel=0.01)
    for env_id in (POSE, CLEAN):  # the right arm parked, clear of the board's sweep
        env = gym.make(env_id)
        env.reset(seed=0)
        u = env.unwrapped
        eraser = u.data.site_xpos[u.arms["right"].site_id]
        assert np.linalg.norm(eraser - u.task.target_pos) > 0.5
    env = gym.make(WIPE)
    obs, _ = env.reset(seed=0)
    assert named(env, obs, "board/position_error")[0] < 1e-5
    assert named(env, obs, "board/orientation_error")[0] < 1e-4
    assert named(env, obs, "eraser/alignment")[0] == pytest.approx(-1.0, abs=1e-6)
    u = env.unwrapped
    board = named(env, obs, "board/pos")
    gap = u.data.site_xpos[u.arms["right"].site_id] - board
    assert np.linalg.norm(gap) == pytest.approx(wb.ERASER_STANDOFF_M, abs=1e-5)


def test_start_jitter_varies_the_eraser_arms_start_by_seed_only_when_asked():
    """003's start is fixed (every seed the same state); ``start_jitter_rad`` offsets the
    right arm's start joints uniformly, reproducibly per seed, the board still on the plate."""
    fixed = gym.make(WIPE)
    fixed.reset(seed=0)
    nominal = arm_q(fixed, "right")
    fixed.reset(seed=1)
    assert np.array_equal(arm_q(fixed, "right"), nominal)
    config = wb.WhiteboardConfig(subtasks=("wipe",), start_jitter_rad=0.03)
    env = gym.make(WIPE, task=config)
    starts = []
    for seed in (0, 1, 0):
        obs, _ = env.reset(seed=seed)
        starts.append(arm_q(env, "right"))
        assert named(env, obs, "board/position_error")[0] < 1e-5
        assert arm_q(env, "left") == pytest.approx(arm_q(fixed, "left"))
    assert np.array_equal(starts[0], starts[2]) and not np.allclose(starts[0], starts[1])
    for q in starts:
        offset = np.abs(q - nominal)
        assert offset.max() <= 0.03 and offset.max() > 0.005
    with pytest.raises(ValueError, match="start_jitter_rad"):
        wb.WhiteboardConfig(start_jitter_rad=-0.1)


def test_ink_pattern_is_on_the_board():
    xy, mask = wb.ink_pattern()
    assert len(xy) == mask.sum() > 50
    assert np.all(np.abs(xy[:, 0]) < wb.BOARD_HALF_M[0]) and np.all(
        np.abs(xy[:, 1]) < wb.BOARD_HALF_M[1]
    )


def test_ft_force_is_gravity_compensated_and_zero_without_contact():
    env = gym.make(WIPE)
    obs, _ = env.reset(seed=0)
    for _ in range(25):
        obs, *_ = env.step(action())
    assert np.linalg.norm(named(env, obs, "eraser/force")) < 0.05
    assert np.linalg.norm(named(env, obs, "eraser/torque")) < 0.01
    assert named(env, obs, "eraser/contact")[0] == 0.0


def press(env, depth_m, steps, deadman=1.0, xy=(0.0, 0.0)):
    """Drive the right arm (through the Omni channels) to put the eraser face ``depth_m`` past
    the board surface at board-frame ``xy``; returns the last step."""
    u = env.unwrapped
    op = HapticOperator(HapticOperatorParams(omni_joint_noise_rad=0.0))
    op.reset(env)
    hand = op.omni
    hand.state = "hold"
    hand.xy = np.array(xy, dtype=float)
    obs = u._observe()
    out = None
    for _ in range(steps):
        hand.depth = depth_m
        hand._solve(obs)
        q_p = hand.E.T @ (hand.q - hand.f)
        out = env.step(action(o=omni(q_p, deadman)))
        obs = out[0]
    return out


def test_pressing_gives_compression_and_a_still_press_wipes_nothing():
    env = gym.make(WIPE)
    env.reset(seed=0)
    obs, *_ = press(env, -0.002, 120)  # just off the board
    assert named(env, obs, "ink/wiped")[0] == 0.0
    env.reset(seed=0)
    depths = np.linspace(-0.002, 0.02, 12)
    best = None
    for d in depths:  # find a depth with the axial force inside [5, 15] N
        obs, _, terminated, _, info = press(env, d, 40)
        fz = named(env, obs, "eraser/force")[2]
        assert not terminated
        if -15.0 <= fz <= -5.0:
            best = fz
            break
    assert best is not None, "no depth gave a force within the bounds"
    assert named(env, obs, "eraser/contact")[0] == 1.0
    # Within 003's bounds but not sliding: the felt lifts no ink (envs/whiteboard_cell/ink.py).
    assert named(env, obs, "ink/wiped")[0] == 0.0
    assert info["metrics"]["wiped_surface_pct"] == pytest.approx(named(env, obs, "ink/wiped")[0])


def test_nearest_ink_points_from_the_eraser_to_the_ink_still_showing():
    env = gym.make(WIPE)
    obs, _ = env.reset(seed=0)
    task = env.unwrapped.task
    r = task.read(env.unwrapped.data)
    R = quat_to_mat(r.board_quat)
    eraser_xy = ((r.eraser_pos - r.board_pos) @ R)[:2]
    offsets = task.pattern_xy - eraser_xy
    d = np.linalg.norm(offsets, axis=1)
    np.testing.assert_allclose(named(env, obs, "ink/nearest"), offsets[np.argmin(d)], atol=1e-12)
    # Every cell wiped but the farthest: the channel points there; none left: (0, 0).
    layout = task.observation_layout.slice("ink/nearest")
    task._ink.wiped[:] = True
    task._ink.wiped[np.argmax(d)] = False
    np.testing.assert_allclose(task.observe(env.unwrapped.data)[layout], offsets[np.argmax(d)])
    assert np.linalg.norm(offsets[np.argmax(d)]) > 0.1
    task._ink.wiped[:] = True
    np.testing.assert_array_equal(task.observe(env.unwrapped.data)[layout], [0.0, 0.0])


def test_board_detaches_above_the_magnet_limit_and_falls():
    env = gym.make(WIPE)
    env.reset(seed=0)
    u = env.unwrapped
    board = u.model.body("board").id
    model_before = (u.model.eq_active0.copy(), u.model.body_gravcomp.copy())
    np.testing.assert_allclose(  # held: the board's weight carried, for Baxter's controller
        u.data.xfrc_applied[board, :3], -u.model.body_subtreemass[board] * u.model.opt.gravity
    )
    terminated, info = False, {}
    for d in np.linspace(0.0, 0.08, 40):
        _, _, terminated, _, info = press(env, d, 10)
        if terminated:
            break
    assert terminated and info["failure"] == "board_dropped"
    assert info["metrics"]["board_dropped"] == 1.0 and not info["is_success"]
    z0 = u.data.body("board").xpos[2]
    for _ in range(25):
        u.step(action())
    assert u.data.body("board").xpos[2] < z0 - 0.05  # no magnets, no gravity compensation
    # The detachment is MuJoCo state only (data.eq_active, data.xfrc_applied), never the model;
    # the next reset attaches the board again.
    np.testing.assert_array_equal(u.model.eq_active0, model_before[0])
    np.testing.assert_array_equal(u.model.body_gravcomp, model_before[1])
    assert not u.data.eq_active[u.model.equality("magnets").id]
    np.testing.assert_array_equal(u.data.xfrc_applied[board], 0.0)
    env.reset(seed=0)
    assert u.data.eq_active[u.model.equality("magnets").id]
    assert u.data.xfrc_applied[board, 2] > 0.0


# --- kinematic control -----------------------------------------------------------------------


def test_joint_pid_is_003_eq5_with_section_v_gains():
    env = gym.make(WIPE)
    env.reset(seed=0)
    u = env.unwrapped
    q = arm_q(env, "right")
    q_d = q + np.array([0.05, -0.04, 0.0, 0.03, 0.02, -0.05, 0.04])
    u.controller.reset_memory()
    u.controller.command(
        u.data,
        {"left": u.arm_targets.get("left") or _hold_left(u), "right": JointReference(q_d, True)},
    )
    servo = [u.model.actuator(f"right/{j}_servo").id for j in u.task.robots.arm.joints]
    np.testing.assert_allclose(u.data.ctrl[servo], np.array(RIGHT_JOINT_GAINS.kp) * (q_d - q))
    # One period later the derivative term adds K_d de/dt.
    q_d2 = q_d + 0.01
    u.controller.command(u.data, {"left": _hold_left(u), "right": JointReference(q_d2, True)})
    expected = (
        np.array(RIGHT_JOINT_GAINS.kp) * (q_d2 - q) + np.array(RIGHT_JOINT_GAINS.kd) * 0.01 / u.dt
    )
    np.testing.assert_allclose(u.data.ctrl[servo], expected)
    # Velocity limits scale the whole vector.
    u.controller.command(u.data, {"left": _hold_left(u), "right": JointReference(q + 3.0, True)})
    qd = u.data.ctrl[servo]
    assert np.max(np.abs(qd) / BAXTER_VELOCITY_LIMITS_RAD_S) == pytest.approx(1.0)
    assert LEFT_TASK_GAINS.kp == (2.0, 2.0, 2.0, 0.5, 0.5, 0.5)


def _hold_left(u):
    from bimanual_gym.control.kinematic import PoseReference

    site = u.arms["left"].site_id
    return PoseReference(
        u.data.site_xpos[site].copy(), mat_to_quat(u.data.site_xmat[site].reshape(3, 3)), False
    )


def test_falcon_position_mode_moves_the_board_along_the_handle():
    env = gym.make(POSE)
    obs, _ = env.reset(seed=0)
    start = named(env, obs, "board/pos").copy()
    env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
    for _ in range(150):
        obs, *_ = env.step(action(falcon((0.0, -0.02, 0.0), 1.0)))
    moved = named(env, obs, "board/pos") - start
    # p_d = A p_f + b with A = 10: 2 cm of handle is 20 cm of board, along -y.
    np.testing.assert_allclose(moved, [0.0, -0.2, 0.0], atol=0.01)


# --- deadman and mode switching --------------------------------------------------------------


def test_released_deadmen_hold_both_arms_whatever_the_devices_do():
    env = gym.make(CLEAN)
    env.reset(seed=0)
    q0 = {s: arm_q(env, s) for s in ("left", "right")}
    rng = np.random.default_rng(0)
    for _ in range(50):
        f = falcon(rng.uniform(-0.05, 0.05, 3), 0.0, *rng.integers(0, 2, 2))
        o = omni(np.array(OMNI_CENTRE_RAD) + rng.uniform(-0.5, 0.5, 6), 0.0)
        env.step(action(f, o))
    for side in ("left", "right"):
        np.testing.assert_allclose(arm_q(env, side), q0[side], atol=1e-3)


def test_releasing_the_falcon_deadman_stops_the_arm_and_pressing_again_does_not_jump():
    env = gym.make(POSE)
    obs, _ = env.reset(seed=0)
    u = env.unwrapped
    env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
    for _ in range(10):  # a fast 4 cm handle move: 40 cm commanded, the arm still far behind
        obs, *_ = env.step(action(falcon((0.0, 0.0, 0.04), 1.0)))
    lag = np.linalg.norm(named(env, obs, "operator/left/pos_cmd") - named(env, obs, "left/ee_pos"))
    assert lag > 0.1
    for _ in range(15):
        obs, *_ = env.step(action(falcon((0.0, 0.0, 0.04), 0.0)))  # released
    stopped = named(env, obs, "left/ee_pos").copy()
    assert np.linalg.norm(named(env, obs, "left/qd")) < 0.05  # "stopped immediately"
    # (Within a few mm: the servos settle the last of the braking.)
    for _ in range(10):
        obs, *_ = env.step(action(falcon((0.0, 0.0, -0.03), 0.0)))  # handle repositioned
    np.testing.assert_allclose(named(env, obs, "left/ee_pos"), stopped, atol=4e-3)
    for _ in range(10):  # pressed again, handle still: the arm stays where it stopped
        obs, *_ = env.step(action(falcon((0.0, 0.0, -0.03), 1.0)))
    np.testing.assert_allclose(named(env, obs, "left/ee_pos"), stopped, atol=4e-3)
    assert np.allclose(u.feedback, 0.0)  # no assistance: nothing rendered


def test_switching_modes_does_not_move_the_arm():
    env = gym.make(POSE)
    env.reset(seed=0)
    u = env.unwrapped
    env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
    for _ in range(250):
        env.step(action(falcon((-0.01, 0.0, 0.0), 1.0)))  # settle after a move
    handle = (-0.01, 0.0, 0.0)
    for mode in ((0.0, 1.0), (1.0, 0.0), (0.0, 1.0)):
        before = u.data.site_xpos[u.arms["left"].site_id].copy()
        q_before = arm_q(env, "left")
        site = u.arms["left"].site_id
        measured = (before, quat_wxyz_to_rpy(mat_to_quat(u.data.site_xmat[site].reshape(3, 3))))
        env.step(action(falcon(handle, 1.0, *mode)))
        # The newly active half of the command starts from the measured pose: zero error.
        cmd = u.interface.falcon.command()
        if mode == (1.0, 0.0):
            np.testing.assert_allclose(cmd.pos_m, measured[0], atol=1e-12)
        else:
            np.testing.assert_allclose(cmd.rpy_rad, measured[1], atol=1e-12)
        for _ in range(10):
            env.step(action(falcon(handle, 1.0, *mode)))
        assert np.linalg.norm(u.data.site_xpos[u.arms["left"].site_id] - before) < 2e-3
        assert np.max(np.abs(arm_q(env, "left") - q_before)) < 5e-3


# --- haptic feedback and assistance -----------------------------------------------------------


def test_assistance_renders_eq13_field_towards_the_arm_only_when_on():
    for assisted in (False, True):
        env = gym.make(POSE)
        if assisted:
            env = HapticAssistance(env)
        env.reset(seed=0)
        env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
        obs, *_ = env.step(action(falcon((0.0, 0.02, 0.0), 1.0)))  # command jumps 20 cm in +y
        force = named(env, obs, "haptic/falcon/force")
        if not assisted:
            np.testing.assert_array_equal(force, 0.0)
            continue
        cmd = named(env, obs, "operator/left/pos_cmd")
        arm = named(env, obs, "left/ee_pos")
        expected = 10.0 * (arm - cmd)  # K = 10 N/m, D = 0 (003 §V): from p_d towards p^L
        np.testing.assert_allclose(force, expected, rtol=1e-9, atol=1e-12)
        assert force[1] < -1.0  # pulls the handle back against the +y motion
        assert named(env, obs, "assistance/falcon")[0] == 1.0


def test_orientation_assistance_locks_to_one_axis():
    env = HapticAssistance(gym.make(POSE))
    env.reset(seed=0)
    env.step(action(falcon((0, 0, 0), 1.0, 0.0, 1.0)))  # orientation mode
    obs = None
    for k in range(1, 11):  # along z (yaw), drifting 2 mm in x
        obs, *_ = env.step(action(falcon((0.0002 * k, 0.0, 0.001 * k), 1.0)))
    assert named(env, obs, "assistance/falcon/locked_axis")[0] == 2.0
    force = named(env, obs, "haptic/falcon/force")
    assert force[2] == 0.0 and force[0] < 0.0  # pulled back onto the z line, free along z


def test_without_assistance_no_intention_is_predicted_or_observed(monkeypatch):
    """The intention prediction is the assistance's: off, nothing of it runs or is observed,
    and the Falcon's command is eq. 12 unchanged."""
    from bimanual_gym.interface.haptic import AxisLock, FalconField, ForceFeedback

    def never(*args, **kwargs):
        raise AssertionError("assistance computed without the assistance layer")

    for cls, name in ((AxisLock, "update"), (FalconField, "force"), (ForceFeedback, "update")):
        monkeypatch.setattr(cls, name, never)
    env = gym.make(POSE)
    env.reset(seed=0)
    names = env.unwrapped.observation_names
    assert not [n for n in names if "locked_axis" in n or n.startswith("assistance/")]
    env.step(action(falcon((0, 0, 0), 1.0, 0.0, 1.0)))
    start = env.unwrapped.interface.falcon.command().rpy_rad
    for k in range(1, 11):  # the same motion that locks z when assisted
        obs, *_ = env.step(action(falcon((0.0002 * k, 0.0, 0.001 * k), 1.0)))
    np.testing.assert_array_equal(named(env, obs, "haptic/falcon/force"), 0.0)
    rpy = named(env, obs, "operator/left/rpy_cmd")
    np.testing.assert_allclose(rpy, start + 30.0 * np.array([0.002, 0.0, 0.010]), atol=1e-12)


def test_omni_renders_the_filtered_scaled_contact_force_away_from_the_board():
    env = HapticAssistance(gym.make(WIPE), devices=("omni",))
    env.reset(seed=0)
    for d in np.linspace(-0.002, 0.012, 8):
        obs, *_ = press(env, d, 30)
        if named(env, obs, "eraser/force")[2] < -5.0:
            break
    u = env.unwrapped
    rendered = named(env, obs, "haptic/omni/force")
    normal = u.data.body("board").xmat.reshape(3, 3)[:, 2]
    assert rendered @ normal > 0.5 * np.linalg.norm(rendered) > 0.0  # pushes the eraser off
    world = u.interface.tool_force()
    np.testing.assert_array_equal(world, u.task.tool_force_world(u.data))
    # 0.2 x the (settled, low-passed) force, below the Omni's 3.3 N.
    assert np.linalg.norm(rendered) == pytest.approx(0.2 * np.linalg.norm(world), rel=0.15)
    assert np.linalg.norm(rendered) <= 3.3 + 1e-9
    np.testing.assert_array_equal(named(env, obs, "haptic/falcon/force"), 0.0)  # not assisted


def test_assistance_wrappers_stack_and_reject_other_envs():
    env = HapticAssistance(HapticAssistance(gym.make(POSE), devices=("falcon",)), devices=("omni",))
    obs, _ = env.reset(seed=0)
    names = env.get_wrapper_attr("observation_names")
    assert "assistance/falcon" in names and "assistance/omni" in names
    assert len(names) == obs.shape[0]
    assert [w.name for w in env.spec.additional_wrappers] == [
        "HapticAssistance",
        "HapticAssistance",
    ]
    with pytest.raises(ValueError, match="no haptic device"):
        HapticAssistance(gym.make("bimanual_gym/BoxPickPlace-v0"))
    with pytest.raises(ValueError, match="devices"):
        HapticAssistance(gym.make(POSE), devices=("glove",))


# --- bad device input --------------------------------------------------------------------------


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 5.0, -5.0])
def test_bad_device_input_is_flagged_and_held(bad):
    env = gym.make(CLEAN)
    env.reset(seed=0)
    u = env.unwrapped
    good = action(falcon((0.0, 0.0, 0.0), 1.0, 1.0), omni(deadman=1.0))
    for _ in range(5):
        env.step(good)
    for i, name in enumerate(u.action_names):
        a = good.copy()
        a[i] = bad
        obs, _, _, _, info = env.step(a)
        assert name in info["sensor_faults"], name
        assert np.isfinite(obs).all() and not info["diverged"]
    assert u.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number == 0


def test_lost_deadman_reads_released():
    env = gym.make(POSE)
    env.reset(seed=0)
    env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
    _, _, _, _, info = env.step(action(falcon((0.0, 0.02, 0.0), np.nan)))
    assert "falcon/button/deadman" in info["sensor_faults"]
    assert not env.unwrapped.operator_state["left"].engaged


# --- metrics and the simulated operator --------------------------------------------------------


def test_metrics_start_at_the_first_deadman_press():
    env = gym.make(POSE)
    env.reset(seed=0)
    for _ in range(20):
        _, _, _, _, info = env.step(action())
    assert info["metrics"]["duration_s"] == 0.0
    assert set(sm.T1_METRIC_KEYS) <= set(info["metrics"])
    u = env.unwrapped  # the Omni map centres on the parked right arm: released, it holds there
    np.testing.assert_allclose(
        u.operator_state["right"].q_rad, u.task.home_joint_positions["right"]
    )
    for _ in range(11):
        _, _, _, _, info = env.step(action(falcon((0, 0, 0), 1.0, 1.0)))
    assert info["metrics"]["duration_s"] == pytest.approx(0.2)
    clean = gym.make(CLEAN)
    clean.reset(seed=0)
    _, _, _, _, info = clean.step(action())
    assert "pose/duration_s" in info["metrics"] and "wipe/bounded_force_pct" in info["metrics"]


@pytest.mark.parametrize("env_id", [POSE, WIPE])
def test_simulated_operator_completes_the_task_with_assistance(env_id):
    env = HapticAssistance(gym.make(env_id))
    obs, _ = env.reset(seed=0)
    op = HapticOperator(HapticOperatorParams(seed=1))
    op.reset(env)
    terminated = truncated = False
    info = {}
    while not (terminated or truncated or op.done):
        obs, _, terminated, truncated, info = env.step(op.act(obs))
    m = info["metrics"]
    print(env_id, {k: round(v, 3) for k, v in m.items()})
    assert info["is_success"], m
    if env_id == POSE:
        assert m["final_position_error_m"] < 0.03 and m["final_orientation_error_rad"] < 0.1
    else:
        assert m["wiped_surface_pct"] >= 95.0 and m["board_dropped"] == 0.0
        assert m["bounded_force_pct"] > 40.0


# --- recording and the GUI ---------------------------------------------------------------------


def test_whiteboard_session_replays_bit_exactly(tmp_path):
    from bimanual_gym.demos.recording import SessionRecorder, replay

    env = SessionRecorder(HapticAssistance(gym.make(WIPE)), tmp_path)
    obs, _ = env.reset(seed=3)
    op = HapticOperator(HapticOperatorParams(seed=3))
    op.reset(env)
    for _ in range(80):
        obs, *_ = env.step(op.act(obs))
    env.close()
    recorded, replayed = replay(tmp_path, 0)
    for key in ("observation", "qpos", "qvel"):
        np.testing.assert_array_equal(replayed[key], recorded[key])


def test_assisted_session_with_configs_rebuilds_and_replays(tmp_path):
    """The assistance's parameters are recorded with the wrapper and rebuilt on replay."""
    from bimanual_gym.demos.recording import SessionRecorder, load_session, replay
    from bimanual_gym.interface.haptic import FalconFieldConfig, IntentionConfig

    assisted = HapticAssistance(
        gym.make(POSE),
        field=FalconFieldConfig(k_position=12.0),
        intention=IntentionConfig(lock_command=True),
    )
    env = SessionRecorder(assisted, tmp_path)
    obs, _ = env.reset(seed=1)
    env.step(action(falcon((0, 0, 0), 1.0, 0.0, 1.0)))
    for k in range(1, 30):
        obs, *_ = env.step(action(falcon((0.0002 * k, 0.0, 0.001 * k), 1.0)))
    assert named(env, obs, "assistance/falcon/locked_axis")[0] == 2.0
    env.close()
    layer = assisted.layer
    assert layer.field.config.k_position == 12.0 and layer.lock.config.lock_command
    (wrapper,) = load_session(tmp_path)["env"]["wrappers"]
    assert set(wrapper["kwargs"]) == {"devices", "field", "intention"}
    recorded, replayed = replay(tmp_path, 0)
    for key in ("observation", "qpos", "qvel"):
        np.testing.assert_array_equal(replayed[key], recorded[key])


def test_force_graph_gui_draws_the_bounds_and_the_trace():
    from bimanual_gym.wrappers import ForceGraphGui
    from bimanual_gym.wrappers.force_gui import BLUE, CYAN, RED

    env = ForceGraphGui(gym.make(WIPE), width=160, height=120)
    env.reset(seed=0)
    for d in np.linspace(-0.002, 0.01, 6):
        press(env, d, 10)
    img = env.graph()
    assert img.shape == (120, 160, 3) and img.dtype == np.uint8
    lo, hi = env.force_range_n
    for bound, color in ((5.0, CYAN), (15.0, BLUE)):
        row = round((hi + bound) / (hi - lo) * 119)
        assert (img[row] == color).all(axis=1).sum() > 100  # the bound's line (under the trace)
    assert (img == RED).all(axis=2).sum() > 15  # 1.2 s of trace in a 10 s window
    with pytest.raises(ValueError, match="eraser"):
        ForceGraphGui(gym.make("bimanual_gym/BoxPickPlace-v0"))
    with pytest.raises(ValueError, match="camera"):
        ForceGraphGui(gym.make(WIPE), camera="nope")


def test_simulated_subjects_are_reproducible_and_validated():
    from bimanual_gym.policies.haptic_operator import sample_haptic_population

    subjects = sample_haptic_population(3, np.random.default_rng(1))
    assert subjects == sample_haptic_population(3, np.random.default_rng(1))
    assert len({s.seed for s in subjects}) == 3
    runs = []
    for _ in range(2):
        env = gym.make(CLEAN)
        obs, _ = env.reset(seed=0)
        op = HapticOperator(subjects[0])
        op.reset(env)
        actions = []
        for _ in range(60):
            a = op.act(obs)
            actions.append(a)
            obs, *_ = env.step(a)
        runs.append(np.array(actions))
    np.testing.assert_array_equal(runs[0], runs[1])
    with pytest.raises(ValueError, match="dwell_s"):
        HapticOperatorParams(dwell_s=-1.0)


def test_simulated_operator_places_then_wipes_in_clean():
    """Both devices in one episode: the board placed first (Falcon), then wiped (Omni)."""
    env = HapticAssistance(gym.make(CLEAN))
    obs, _ = env.reset(seed=0)
    op = HapticOperator(HapticOperatorParams(seed=1))
    op.reset(env)
    terminated = truncated = False
    info = {}
    placed_at = None
    while not (terminated or truncated or op.done):
        obs, _, terminated, truncated, info = env.step(op.act(obs))
        if placed_at is None and op.phase == "wipe":
            placed_at = env.unwrapped.data.time
            assert named(env, obs, "board/position_error")[0] < 0.03
            assert named(env, obs, "ink/wiped")[0] == 0.0  # nothing wiped before T2
    m = info["metrics"]
    print({k: round(v, 3) for k, v in m.items()})
    assert placed_at is not None and m["board_dropped"] == 0.0
    assert info["is_success"] and m["wipe/wiped_surface_pct"] >= 95.0
    # The peak stays under the magnets' 32 N (a 2 min wipe since issue 14's wear model and
    # perceiving operator: 25 N with seed 1; 003's assisted F_max: 16.9 ± 9.1 N).
    assert m["wipe/max_force_n"] < 30.0 and m["wipe/bounded_force_pct"] > 50.0
