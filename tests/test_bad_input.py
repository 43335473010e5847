"""Bad operator input at the env level (docs/architecture.md, "What every env keeps").

Bad input never crashes and never blows up the simulation: non-finite, out-of-range or
degenerate channels (NaN, zero quaternion, EMG spikes) are treated as a sensor dropout (hold the
last valid value, flag it; README "Bad input"). The per-channel rules are in the docstring of
bimanual_gym.interface.myo_armbands: an IMU quaternion is one reading, so a bad component makes
all 4 channels of that quaternion a dropout; each EMG channel is judged on its own.
"""

from __future__ import annotations

import numpy as np
import pytest

from bimanual_gym.channels import SIDES
from bimanual_gym.envs import make_box_pick_place
from bimanual_gym.geometry import axis_angle_to_quat, quat_angle, quat_mul
from bimanual_gym.interface.gestures import Gesture

MAX_EE_RADIUS_M = 1.5
MAX_JOINT_SPEED_RAD_S = 50.0
N_VALID = 20  # valid samples before the bad ones (the engage from home, 0.27 s, is over)
N_BAD = 20


def quat_names(group: str) -> tuple[str, ...]:
    return tuple(f"{group}/{axis}" for axis in "wxyz")


def fresh_env():
    env = make_box_pick_place()
    env.reset(seed=0)
    return env


def valid_action(env) -> np.ndarray:
    """A valid sample that differs from the home action in every decoded quantity: hands 3 cm
    up, 2 cm inward and turned 0.1 rad about z; left s_a = 8 x 0.025 / 0.5 = 0.4 with a fist
    (close channel 0 at 0.1), right s_a = 8 x 0.0125 / 0.5 = 0.2 with a finger spread (extend
    channel 4)."""
    u = env.unwrapped
    poses = {}
    for side, dy in (("left", -0.02), ("right", 0.02)):
        pos, quat_wxyz = u.task.home_hand_poses[side]
        turn = axis_angle_to_quat(np.array([0.0, 0.0, 1.0]), 0.1)
        poses[side] = (pos + np.array([0.0, dy, 0.03]), quat_mul(turn, quat_wxyz))
    action = u.interface.action_for(poses)
    layout = u.interface.layout
    action[layout.slice("left/upper_arm_emg")] = 0.025
    action[layout.slice("right/upper_arm_emg")] = 0.0125
    action[layout.slice("left/forearm_emg")][0] = 0.1
    action[layout.slice("right/forearm_emg")][4] = 0.1
    return action


def snapshot(env) -> dict:
    return {
        side: (
            state.hand_pos.copy(),
            state.hand_quat_wxyz.copy(),
            state.stiffness_index,
            state.gesture,
        )
        for side, state in env.unwrapped.operator_state.items()
    }


def assert_state_equal(env, expected: dict, sides=SIDES) -> None:
    for side in sides:
        state = env.unwrapped.operator_state[side]
        pos, quat_wxyz, s_a, gesture = expected[side]
        np.testing.assert_allclose(state.hand_pos, pos, atol=1e-12, err_msg=side)
        np.testing.assert_allclose(state.hand_quat_wxyz, quat_wxyz, atol=1e-12, err_msg=side)
        assert state.stiffness_index == pytest.approx(s_a, abs=1e-12), side
        assert state.gesture == gesture, side


def assert_safe(env, obs, terminated, info) -> None:
    """Finite observation and raw state, no divergence, arms in the workcell, no episode end."""
    u = env.unwrapped
    assert np.isfinite(obs).all()
    # The observation is nan_to_num'ed after a divergence: check MuJoCo's own state too.
    for array in (u.data.qpos, u.data.qvel, u.data.qacc, u.data.ctrl):
        assert np.isfinite(array).all()
    for side, ctrl in u.arms.items():
        assert np.linalg.norm(u.data.site_xpos[ctrl.site_id]) < MAX_EE_RADIUS_M, side
        assert np.max(np.abs(u.data.qvel[ctrl.dof_ids])) < MAX_JOINT_SPEED_RAD_S, side
        ee_obs = obs[u.observation_layout.slice(f"{side}/ee_pos")]
        np.testing.assert_allclose(ee_obs, u.data.site_xpos[ctrl.site_id])
    assert info["diverged"] is False
    assert not terminated, info["failure"]


def set_channel(name: str, value: float):
    def corrupt(env, action):
        action[env.unwrapped.action_names.index(name)] = value
        return action

    return corrupt


def scale_quat(group: str, factor: float):
    def corrupt(env, action):
        action[env.unwrapped.interface.layout.slice(group)] *= factor
        return action

    return corrupt


def all_nan(env, action):
    return np.full_like(action, np.nan)


# (id, corrupt(env, valid action) -> bad action, expected fault names; None: every channel)
BAD_INPUTS = [
    (
        "nan_imu_component",
        set_channel("left/forearm_imu/x", np.nan),
        quat_names("left/forearm_imu"),
    ),
    ("posinf_imu", set_channel("right/hand_imu/w", np.inf), quat_names("right/hand_imu")),
    ("neginf_imu", set_channel("left/upper_arm_imu/z", -np.inf), quat_names("left/upper_arm_imu")),
    ("zero_quat", scale_quat("right/forearm_imu", 0.0), quat_names("right/forearm_imu")),
    ("quat_norm_3", scale_quat("left/hand_imu", 3.0), quat_names("left/hand_imu")),
    ("emg_spike_7", set_channel("left/upper_arm_emg/3", 7.0), ("left/upper_arm_emg/3",)),
    ("emg_negative", set_channel("right/upper_arm_emg/5", -0.3), ("right/upper_arm_emg/5",)),
    ("emg_nan_close_channel", set_channel("left/forearm_emg/0", np.nan), ("left/forearm_emg/0",)),
    (
        "emg_inf_extend_channel",
        set_channel("right/forearm_emg/4", np.inf),
        ("right/forearm_emg/4",),
    ),
    ("whole_action_nan", all_nan, None),
]


@pytest.mark.parametrize(
    ("corrupt", "expected"), [c[1:] for c in BAD_INPUTS], ids=[c[0] for c in BAD_INPUTS]
)
def test_bad_channel_is_flagged_held_and_harmless(corrupt, expected):
    env = fresh_env()
    names = env.unwrapped.action_names
    expected = set(names if expected is None else expected)
    good = valid_action(env)
    for _ in range(N_VALID):
        obs, _, terminated, _, info = env.step(good)
        assert info["sensor_faults"] == ()
    last_valid = snapshot(env)

    bad = corrupt(env, good.copy())
    for _ in range(N_BAD):
        obs, _, terminated, _, info = env.step(bad)
        faults = info["sensor_faults"]
        assert set(faults) == expected and len(faults) == len(expected)
        assert_state_equal(env, last_valid)  # every dropout holds its last valid value
        assert_safe(env, obs, terminated, info)

    obs, _, terminated, _, info = env.step(good)  # the sensor comes back
    assert info["sensor_faults"] == ()
    assert_state_equal(env, last_valid)
    assert_safe(env, obs, terminated, info)
    env.close()


def test_slightly_non_unit_quaternion_is_accepted_and_normalised():
    env = fresh_env()
    good = valid_action(env)
    for _ in range(N_VALID):
        env.step(good)
    reference = snapshot(env)
    slightly_off = scale_quat("left/hand_imu", 1.05)(env, good.copy())
    slightly_off = scale_quat("right/upper_arm_imu", 1 / 1.05)(env, slightly_off)
    for _ in range(N_BAD):
        obs, _, terminated, _, info = env.step(slightly_off)
        assert info["sensor_faults"] == ()
        assert_state_equal(env, reference)
        for side in SIDES:
            norm = np.linalg.norm(env.unwrapped.operator_state[side].hand_quat_wxyz)
            assert norm == pytest.approx(1.0, abs=1e-12)
        assert_safe(env, obs, terminated, info)
    env.close()


def test_the_held_value_is_the_last_valid_one_not_the_first():
    """Two different valid samples, then a dead left hand IMU: the second sample's hand pose."""
    env = fresh_env()
    u = env.unwrapped
    env.step(u.home_action())
    env.step(valid_action(env))
    last_valid = snapshot(env)
    bad = set_channel("left/hand_imu/w", np.nan)(env, valid_action(env))
    env.step(bad)
    assert_state_equal(env, last_valid)
    home_pos = u.task.home_hand_poses["left"][0]
    assert np.linalg.norm(u.operator_state["left"].hand_pos - home_pos) > 0.03


def test_whole_arm_dead_for_50_steps():
    env = fresh_env()
    u = env.unwrapped
    names = u.action_names
    left_names = {n for n in names if n.startswith("left/")}
    left = np.array([n.startswith("left/") for n in names])
    assert left.sum() == 28
    good = valid_action(env)
    for _ in range(N_VALID):
        env.step(good)
    last_valid = snapshot(env)

    right_pos, right_quat = u.task.home_hand_poses["right"]
    for k in range(50):
        # The right arm stays alive and sweeps 4 cm along x meanwhile.
        target = right_pos + np.array([0.04 * k / 49, 0.0, 0.0])
        action = u.interface.action_for(
            {"left": u.task.home_hand_poses["left"], "right": (target, right_quat)}
        )
        action[left] = np.nan
        obs, _, terminated, _, info = env.step(action)
        assert set(info["sensor_faults"]) == left_names
        assert len(info["sensor_faults"]) == 28
        assert_state_equal(env, last_valid, sides=("left",))
        right = u.operator_state["right"]
        np.testing.assert_allclose(right.hand_pos, target, atol=1e-9)
        assert right.stiffness_index == 0.0 and right.gesture == Gesture.REST
        np.testing.assert_allclose(u.arm_targets["left"].pos, last_valid["left"][0], atol=1e-12)
        assert_safe(env, obs, terminated, info)
    env.close()


def test_bad_input_before_the_first_valid_sample_holds_the_home_pose():
    env = fresh_env()
    u = env.unwrapped
    for _ in range(N_BAD):
        obs, _, terminated, _, info = env.step(np.full(56, np.nan))
        assert set(info["sensor_faults"]) == set(u.action_names)
        for side in SIDES:
            pos, quat_wxyz = u.task.home_hand_poses[side]
            state = u.operator_state[side]
            np.testing.assert_allclose(state.hand_pos, pos, atol=1e-9)
            assert quat_angle(state.hand_quat_wxyz, quat_wxyz) < 1e-7
            assert state.stiffness_index == 0.0
            assert state.gesture == Gesture.REST
        assert_safe(env, obs, terminated, info)
    env.close()


def test_reset_forgets_held_values():
    env = fresh_env()
    env.step(valid_action(env))
    env.reset(seed=1)
    env.step(np.full(56, np.nan))
    u = env.unwrapped
    for side in SIDES:
        np.testing.assert_allclose(
            u.operator_state[side].hand_pos, u.task.home_hand_poses[side][0], atol=1e-9
        )
        assert u.operator_state[side].stiffness_index == 0.0
        assert u.operator_state[side].gesture == Gesture.REST


def test_random_garbage_stream():
    env = fresh_env()
    u = env.unwrapped
    rng = np.random.default_rng(0)
    for _ in range(50):
        action = rng.uniform(-1e6, 1e6, size=56)
        action[rng.random(56) < 0.1] = np.nan
        obs, _, terminated, _, info = env.step(action)
        assert len(info["sensor_faults"]) > 0
        assert set(info["sensor_faults"]) <= set(u.action_names)
        # Every quaternion has norm >> 1.5: the hands hold the home pose throughout.
        for side in SIDES:
            np.testing.assert_allclose(
                u.operator_state[side].hand_pos, u.task.home_hand_poses[side][0], atol=1e-9
            )
            assert 0.0 <= u.operator_state[side].stiffness_index <= 1.0
        assert_safe(env, obs, terminated, info)
    env.close()


def test_random_in_bounds_stream_does_not_blow_up():
    """action_space samples: random (often accepted) orientations and EMG every 20 ms."""
    env = fresh_env()
    env.action_space.seed(0)
    for _ in range(50):
        obs, _, terminated, _, info = env.step(env.action_space.sample())
        assert np.isfinite(obs).all()
        assert info["diverged"] is False
        u = env.unwrapped
        assert np.isfinite(u.data.qvel).all()
        for ctrl in u.arms.values():
            assert np.linalg.norm(u.data.site_xpos[ctrl.site_id]) < MAX_EE_RADIUS_M
            assert np.max(np.abs(u.data.qvel[ctrl.dof_ids])) < MAX_JOINT_SPEED_RAD_S
        if terminated:  # a task failure (the box knocked over) is allowed here
            break
    env.close()


# -- wrong shape -------------------------------------------------------------------------------


@pytest.mark.parametrize("shape", [(55,), (57,), (2, 56), ()], ids=str)
def test_action_of_wrong_size_raises_value_error_and_leaves_the_env_usable(shape):
    env = fresh_env()
    with pytest.raises(ValueError):
        env.step(np.zeros(shape))
    obs, _, terminated, _, info = env.step(list(env.unwrapped.home_action()))  # a list is fine
    assert info["sensor_faults"] == ()
    u = env.unwrapped
    for side in SIDES:
        np.testing.assert_allclose(
            u.operator_state[side].hand_pos, u.task.home_hand_poses[side][0], atol=1e-9
        )
    assert_safe(env, obs, terminated, info)
    env.close()


def test_action_of_wrong_shape_but_right_size_is_rejected():
    """56 numbers as (7, 8) are not read channel by channel."""
    env = fresh_env()
    with pytest.raises(ValueError, match=r"\(56,\)"):
        env.step(env.unwrapped.home_action().reshape(7, 8))


def test_wrong_size_error_names_the_action_and_its_expected_shape():
    env = fresh_env()
    with pytest.raises(ValueError, match="action") as excinfo:
        env.step(np.zeros(55))
    assert "(56,)" in str(excinfo.value) and "(55,)" in str(excinfo.value)


@pytest.mark.parametrize("engage", [True, False])
def test_a_recording_that_starts_away_from_home_engages_without_a_jump(engage):
    """The operator's first sample has both hands 25 cm above and 10 cm behind home (issue 12:
    without an engage the arms jumped there and knocked the box over within 6-8 steps)."""
    from bimanual_gym.envs import make_box_pick_place
    from bimanual_gym.interface.myo_armbands import NOMINAL_A_MAX, MyoConfig

    env = make_box_pick_place(operator=MyoConfig(engage=engage))
    env.reset(seed=0)
    u = env.unwrapped
    offset = np.array([-0.10, 0.0, 0.25])
    start = {s: (p + offset, q) for s, (p, q) in u.task.home_hand_poses.items()}
    action = u.interface.action_for(start)
    for side in SIDES:  # stiffness index 0.5
        action[u.interface.layout.slice(f"{side}/upper_arm_emg")] = 0.5 * NOMINAL_A_MAX / 8
    peak, previous = 0.0, {s: u.data.site_xpos[u.arms[s].site_id].copy() for s in SIDES}
    for _ in range(50):
        env.step(action)
        for side in SIDES:
            ee = u.data.site_xpos[u.arms[side].site_id].copy()
            peak = max(peak, float(np.linalg.norm(ee - previous[side])) / u.dt)
            previous[side] = ee
    print(f"engage={engage}: peak end-effector speed {peak:.2f} m/s")
    to_go = np.linalg.norm(u.arm_targets["left"].pos - start["left"][0])
    if engage:  # the reference is halfway after 1 s of T = 1.875 x 0.27 / 0.25 = 2.0 s
        assert peak < 0.3, peak  # measured 0.27 m/s
        assert 0.1 < to_go < 0.2
    else:  # the reference jumped
        assert peak > 0.5, peak  # measured 0.60 m/s
        assert to_go < 1e-9
    env.close()
