"""Each env truncates at its task config's ``time_limit_s`` (not a registration default)."""

import gymnasium as gym
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.envs import BoxPickPlaceConfig, BoxRotateConfig, BoxTiltConfig, WhiteboardConfig

CASES = [
    ("BoxPickPlace", BoxPickPlaceConfig(time_limit_s=0.1)),
    ("BoxRotate", BoxRotateConfig(time_limit_s=0.1)),
    ("BoxTilt", BoxTiltConfig(time_limit_s=0.1)),
    ("WhiteboardPose", WhiteboardConfig(subtasks=("pose",), time_limit_s=0.1)),
    ("WhiteboardWipe", WhiteboardConfig(subtasks=("wipe",), time_limit_s=0.1)),
    ("WhiteboardClean", WhiteboardConfig(subtasks=("pose", "wipe"), time_limit_s=0.1)),
]


@pytest.mark.parametrize(("name", "config"), CASES, ids=[c[0] for c in CASES])
def test_task_time_limit_truncates(name, config):
    env = gym.make(f"bimanual_gym/{name}-v0", task=config)
    u = env.unwrapped
    expected = round(0.1 / u.dt)
    assert u.max_episode_steps == expected
    env.reset(seed=0)
    action = u.home_action()
    for k in range(1, expected + 1):
        _, _, terminated, truncated, _ = env.step(action)
        assert not terminated
        assert truncated == (k == expected)
    env.close()


def test_default_limit_is_the_task_default_and_make_can_shorten_it():
    env = gym.make("bimanual_gym/BoxPickPlace-v0")
    u = env.unwrapped
    assert u.max_episode_steps == round(BoxPickPlaceConfig().time_limit_s / u.dt)
    env.close()
    env = gym.make("bimanual_gym/BoxPickPlace-v0", max_episode_steps=3)
    env.reset(seed=0)
    truncated = [env.step(env.unwrapped.home_action())[3] for _ in range(3)]
    assert truncated == [False, False, True]
    env.close()
