"""SharedMemoryVectorEnv (bimanual_gym.vector_env): Gymnasium's VectorEnv contract, the same
results as SyncVectorEnv bit for bit on any split, stable-baselines3 through as_sb3."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.vector_env import SharedMemoryVectorEnv, _Maker, as_sb3, make_shared_memory_vec

ENV = "bimanual_gym/BoxPickPlace-v0"
SHORT = {"max_episode_steps": 3}  # episodes end (truncated) inside the test: autoreset runs


def _rollout(venv, steps: int, seed: int = 11):
    rng = np.random.default_rng(0)
    obs, info = venv.reset(seed=seed)
    out = [obs]
    for _ in range(steps):
        actions = rng.uniform(-1.0, 1.0, venv.action_space.shape) * 0.01 + np.asarray(
            venv.call("home_action") if hasattr(venv, "call") else 0.0
        )
        obs, rew, term, trunc, info = venv.step(actions)
        out += [obs, rew, term, trunc, info["is_success"], info["_is_success"]]
    return out


def test_same_as_sync_vector_env_bit_for_bit_on_any_split():
    fns = [_Maker(ENV, SHORT) for _ in range(3)]
    sync = gym.vector.SyncVectorEnv(fns)
    reference = _rollout(sync, 7)
    sync.close()
    for workers in (1, 2):
        venv = SharedMemoryVectorEnv(fns, workers=workers, info_keys=("is_success", "metrics"))
        assert venv.observation_space == sync.observation_space
        got = _rollout(venv, 7)
        assert len(got) == len(reference)
        assert all(np.array_equal(a, b) for a, b in zip(got, reference, strict=True))
        assert sum(t.sum() for t in got[4::6]) >= 3  # the sub-envs were truncated and reset
        venv.close()


def test_reset_mask_resets_only_those_sub_envs():
    venv = make_shared_memory_vec(ENV, 2, workers=2, **SHORT)
    venv.reset(seed=3)
    home = np.asarray(venv.call("home_action"))
    obs1, *_ = venv.step(home)
    obs2, _ = venv.reset(options={"reset_mask": np.array([True, False])})
    assert not np.array_equal(obs2[0], obs1[0]) and np.array_equal(obs2[1], obs1[1])
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(options={"reset_mask": np.array([False, False])})
    venv.close()


def test_refuses_spaces_it_cannot_share():
    with pytest.raises(TypeError, match="Box spaces"):
        SharedMemoryVectorEnv([lambda: gym.make("CartPole-v1")], workers=1)


def test_stable_baselines3_trains_on_it():
    sb3 = pytest.importorskip("stable_baselines3")
    venv = as_sb3(make_shared_memory_vec(ENV, 2, workers=2, info_keys=("is_success",), **SHORT))
    model = sb3.PPO("MlpPolicy", venv, n_steps=4, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=8)
    obs = venv.reset()
    assert obs.shape == (2, *venv.observation_space.shape)
    venv.close()


class _MonitoredMaker(_Maker):
    """Sub-envs wrapped in stable-baselines3's Monitor, whose "episode" info is only present on
    the step an episode ends."""

    def __call__(self) -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        return Monitor(super().__call__())


def test_sb3_adapter_passes_episode_infos_only_where_an_episode_ended():
    pytest.importorskip("stable_baselines3")
    # Three sub-envs whose episodes end at different steps (2, 3, 4 steps long).
    makers = [_MonitoredMaker(ENV, {"max_episode_steps": n}) for n in (2, 3, 4)]
    venv = as_sb3(SharedMemoryVectorEnv(makers, workers=2))
    venv.seed(0)
    venv.reset()
    act = np.stack(venv.env_method("home_action"))
    ended = []
    for step in range(1, 5):
        venv.step_async(act)
        _, _, done, infos = venv.step_wait()
        for i, info in enumerate(infos):
            assert ("episode" in info) == bool(done[i]), (step, i, info)
            if done[i]:
                assert info["episode"]["l"] == (2, 3, 4)[i] and "terminal_observation" in info
                ended.append((step, i))
    venv.close()
    assert ended == [(2, 0), (3, 1), (4, 0), (4, 2)]
