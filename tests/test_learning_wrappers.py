"""The normalised form and the pixel observation: bounds, names, both checkers without any
warning on every registered env, with and without the task-space action."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import bimanual_gym
from bimanual_gym.wrappers import NormalizeChannels, PixelObservation, TaskSpaceAction

ENV_IDS = bimanual_gym.env_ids()
FORMS = {
    "normalised": lambda env: NormalizeChannels(env),
    "task_space": lambda env: NormalizeChannels(TaskSpaceAction(env)),
}


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_both_checkers_pass_without_any_warning(env_id, form):
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = FORMS[form](gym.make(env_id).unwrapped)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The one exception: Gymnasium's checker says that it is checking a wrapper (any
        # wrapper gets this; learning-friendly forms are wrappers by design). It is about the
        # object checked, not about the env: every other warning is an error here.
        warnings.filterwarnings("ignore", message=".*is different from the unwrapped version.*")
        check_env(env, skip_render_check=True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_checker.check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize(
    "env_id", ["bimanual_gym/BoxPickPlace-v0", "bimanual_gym/WhiteboardWipe-v0"]
)
def test_normalised_spaces_names_and_bounds(env_id):
    inner = gym.make(env_id)
    env = NormalizeChannels(inner)
    u = env.unwrapped
    assert env.action_names == u.action_names
    assert env.observation_names == u.observation_names
    assert env.action_space.dtype == env.observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, -1.0)
    np.testing.assert_array_equal(env.action_space.high, 1.0)
    # -1 / +1 are the channel bounds; 0 is the middle.
    raw = inner.action_space
    np.testing.assert_allclose(env.channels(-np.ones(raw.shape)), raw.low)
    np.testing.assert_allclose(env.channels(np.ones(raw.shape)), raw.high)
    np.testing.assert_allclose(env.channels(np.zeros(raw.shape)), 0.5 * (raw.low + raw.high))
    assert np.all(np.isfinite(env.observation_space.low))
    assert np.all(np.isfinite(env.observation_space.high))
    obs, _ = env.reset(seed=0)
    raw_obs = u._observe()
    assert obs.dtype == np.float32 and obs in env.observation_space
    lo, hi = inner.observation_space.low, inner.observation_space.high
    bounded = np.isfinite(lo) & np.isfinite(hi)
    assert bounded.any() and not bounded.all()
    np.testing.assert_allclose(
        obs[bounded], 2 * (raw_obs[bounded] - lo[bounded]) / (hi - lo)[bounded] - 1, atol=1e-6
    )
    np.testing.assert_allclose(obs[~bounded], raw_obs[~bounded], rtol=1e-6, atol=1e-6)
    for _ in range(5):
        obs, *_ = env.step(env.action_space.sample())
        assert obs in env.observation_space


def test_normalise_refuses_unbounded_actions_and_bad_limits():
    class Unbounded(gym.Env):
        action_space = gym.spaces.Box(-np.inf, np.inf, (2,))
        observation_space = gym.spaces.Box(-1.0, 1.0, (1,))
        action_names = ("a", "b")
        observation_names = ("o",)

    with pytest.raises(ValueError, match=r"\['a', 'b'\]"):
        NormalizeChannels(Unbounded())
    with pytest.raises(ValueError, match="unbounded_limit"):
        NormalizeChannels(gym.make("bimanual_gym/BoxPickPlace-v0"), unbounded_limit=np.inf)


def test_pixel_observation_renders_lerobot_keys():
    env = PixelObservation(
        NormalizeChannels(gym.make("bimanual_gym/WhiteboardWipe-v0")),
        cameras=("overview", "right/hand_camera"),
    )
    obs, _ = env.reset(seed=0)
    assert set(obs) == {"pixels", "agent_pos"}
    assert set(obs["pixels"]) == {"overview", "right/hand_camera"}
    for frame in obs["pixels"].values():
        assert frame.shape == (96, 96, 3) and frame.dtype == np.uint8
        assert frame.std() > 5.0  # a scene, not a blank buffer
    assert obs in env.observation_space
    assert len(env.observation_names) == obs["agent_pos"].shape[0]
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    assert obs in env.observation_space
    env.close()
    with pytest.raises(ValueError, match="overview"):
        PixelObservation(gym.make("bimanual_gym/BoxPickPlace-v0"), cameras=("top",))
    with pytest.raises(ValueError, match="width"):
        PixelObservation(gym.make("bimanual_gym/BoxPickPlace-v0"), width=2)


def test_pixel_observation_is_what_lerobot_preprocesses():
    """LeRobot's own env-observation preprocessing reads our keys (image and state)."""
    utils = pytest.importorskip("lerobot.envs.utils")
    env = PixelObservation(NormalizeChannels(gym.make("bimanual_gym/BoxPickPlace-v0")))
    obs, _ = env.reset(seed=0)
    batched = {
        "pixels": {k: v[None] for k, v in obs["pixels"].items()},
        "agent_pos": obs["agent_pos"][None],
    }
    out = utils.preprocess_observation(batched)
    assert set(out) == {"observation.images.overview", "observation.state"}
    assert tuple(out["observation.images.overview"].shape) == (1, 3, 96, 96)
    assert tuple(out["observation.state"].shape) == (1, len(env.observation_names))
    env.close()
