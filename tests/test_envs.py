"""Contracts every registered env keeps (docs/architecture.md, "What every env keeps")."""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bimanual_gym

ENV_IDS = bimanual_gym.env_ids()


def test_every_task_is_registered():
    assert "bimanual_gym/BoxPickPlace-v0" in ENV_IDS


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3_check_env(env_id):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = gym.make(env_id)
    with warnings.catch_warnings():
        # SB3 advises a normalised [-1, 1] action space; ours is the operator's channel ranges
        # by design (docs/architecture.md: learning-friendly forms are wrappers).
        warnings.filterwarnings("ignore", message=".*symmetric and normalized.*")
        warnings.filterwarnings("ignore", message=".*action space.*")
        sb3_env_checker.check_env(env.unwrapped, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_names_match_spaces(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    assert len(u.action_names) == env.action_space.shape[0]
    assert len(u.observation_names) == env.observation_space.shape[0]
    assert len(set(u.action_names)) == len(u.action_names)
    assert len(set(u.observation_names)) == len(u.observation_names)
    assert env.metadata["render_fps"] == round(1.0 / u.dt)
    assert u.model is not None and u.data is not None


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_seeded_episodes_identical_bit_for_bit(env_id):
    runs = []
    for _ in range(2):
        env = gym.make(env_id)
        obs, _ = env.reset(seed=123)
        env.action_space.seed(7)
        trace = [obs]
        for _ in range(30):
            obs, *_ = env.step(env.action_space.sample())
            trace.append(obs)
        runs.append(np.array(trace))
        env.close()
    assert np.array_equal(runs[0], runs[1])


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reward_is_sum_of_terms_and_info_keys(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    _, reward, _, _, info = env.step(env.action_space.sample())
    assert reward == pytest.approx(sum(info["reward_terms"].values()))
    for key in ("is_success", "metrics", "reward_terms", "sensor_faults", "diverged"):
        assert key in info
    assert isinstance(info["is_success"], bool)
    env.close()


def test_rgb_array_render_is_small_image():
    env = gym.make("bimanual_gym/BoxPickPlace-v0", render_mode="rgb_array", width=64, height=48)
    env.reset(seed=0)
    try:
        frame = env.render()
    except Exception as exc:  # no OpenGL on this machine: nothing to check
        pytest.skip(f"off-screen rendering unavailable: {exc}")
    assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
    assert frame.std() > 0  # not a blank image
    env.close()


def test_unknown_render_mode_is_rejected():
    with pytest.raises(ValueError, match="render_mode"):
        gym.make("bimanual_gym/BoxPickPlace-v0", render_mode="video")


def test_observation_channels_hold_what_their_names_say():
    env = gym.make("bimanual_gym/BoxPickPlace-v0")
    env.reset(seed=0)
    u = env.unwrapped
    obs, *_ = env.step(u.home_action())
    named = u.observation_layout.split(obs)
    data = u.data
    for side, ctrl in u.arms.items():
        np.testing.assert_array_equal(named[f"{side}/q"], data.qpos[ctrl.qpos_ids])
        np.testing.assert_array_equal(named[f"{side}/qd"], data.qvel[ctrl.dof_ids])
        np.testing.assert_array_equal(named[f"{side}/ee_pos"], data.site_xpos[ctrl.site_id])
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[ctrl.site_id])
        assert abs(np.dot(named[f"{side}/ee_quat"], quat)) == pytest.approx(1.0, abs=1e-12)
        for channel, sensor in (
            ("ft_force", "ft_force"),
            ("ft_torque", "ft_torque"),
            ("pad_normal_force", "pad_touch"),
        ):
            np.testing.assert_array_equal(
                named[f"{side}/{channel}"], data.sensor(f"{side}/{sensor}").data
            )
        state = u.operator_state[side]
        np.testing.assert_array_equal(named[f"operator/{side}/hand_pos"], state.hand_pos)
        assert named[f"operator/{side}/stiffness_index"][0] == state.stiffness_index
    np.testing.assert_array_equal(named["box/pos"], data.body("box").xpos)
    np.testing.assert_array_equal(named["obstacle/pos"], data.body("obstacle").xpos)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_forgets_the_previous_episode(env_id):
    env = gym.make(env_id).unwrapped
    env.action_space.seed(0)
    action = env.action_space.sample()
    first = [env.reset(seed=5)[0], env.step(action)[0]]
    for _ in range(10):
        env.step(env.action_space.sample())
    second = [env.reset(seed=5)[0], env.step(action)[0]]
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
