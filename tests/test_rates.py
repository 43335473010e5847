"""Rates from one place: the operator period is the interface's, the env's physics substeps follow
(whole, or varying 33/34/33 for a period that is not a whole number of steps), and each family
keeps its contracts at a second rate (Gymnasium's checker, determinism, bit-exact replay)."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bimanual_gym.demos.recording import SessionRecorder, replay
from bimanual_gym.demos.scripted import default_strategy, make_env, scripted_operator
from bimanual_gym.envs.teleop_env import substep_counts
from bimanual_gym.policies import ScriptedOperator

KINECT_PERIOD_S = 1.0 / 30.0  # 001's Kinect: 33.3 ms, not a whole number of 1 ms steps


def test_substep_rule():
    assert substep_counts(0.02, 0.001) == (20,)
    assert substep_counts(KINECT_PERIOD_S, 0.001) == (33, 34, 33)
    assert substep_counts(0.0125, 0.001) == (13, 12)  # round half up: 12.5 -> 13, 25 -> 12
    assert substep_counts(0.001, 0.001) == (1,)
    for period in (KINECT_PERIOD_S, 0.0125, 0.0171):
        cycle = substep_counts(period, 0.001)
        # After every step k the physics time is within half a step of k T.
        t = np.cumsum(np.tile(cycle, 50)) * 0.001
        k = np.arange(1, t.size + 1)
        assert np.abs(t - k * period).max() <= 0.0005 + 1e-12
    with pytest.raises(ValueError, match="at least one physics step"):
        substep_counts(0.0005, 0.001)


def _second_rate_env(env_id: str) -> gym.Env:
    """``env_id`` at 30 Hz, its interface told so (the one place the period comes from)."""
    if default_strategy(env_id) == "assisted":
        from bimanual_gym.envs import whiteboard_omni_config

        subtasks = {"WhiteboardPose": ("pose",)}.get(env_id.split("/")[-1][:-3], ("wipe",))
        return make_env(
            env_id,
            None,
            "assisted",
            omni=whiteboard_omni_config(subtasks),
            sample_period_s=KINECT_PERIOD_S,
        )
    config = dataclasses.replace(
        ScriptedOperator(seed=0).myo_config(), sample_period_s=KINECT_PERIOD_S
    )
    return make_env(env_id, None, "dual-arm", operator=config)


@pytest.mark.parametrize(
    "env_id", ["bimanual_gym/BoxPickPlace-v0", "bimanual_gym/WhiteboardPose-v0"]
)
def test_each_family_at_a_second_rate_keeps_its_contracts(env_id, tmp_path):
    env = _second_rate_env(env_id)
    u = env.unwrapped
    assert u.dt == pytest.approx(KINECT_PERIOD_S) and u.metadata["render_fps"] == 30
    check_env(u, skip_render_check=True)

    def run(recorder_dir=None) -> list[np.ndarray]:
        e = _second_rate_env(env_id)
        if recorder_dir is not None:
            e = SessionRecorder(e, recorder_dir)
        operator = scripted_operator(e, default_strategy(env_id), seed=3)
        obs, _ = e.reset(seed=3)
        operator.reset(e.unwrapped)
        out, substeps = [obs], []
        for _ in range(45):
            obs, *_ = e.step(operator.act(obs))
            out.append(obs)
            substeps.append(e.unwrapped.substeps)
        assert substeps[:6] == [33, 34, 33, 33, 34, 33]
        # 45 steps of 33.3 ms: exactly 1.5 s of physics (the cycle of 100 ms closes).
        assert e.unwrapped.data.time == pytest.approx(1.5, abs=1e-9)
        e.close()
        return out

    first = run(tmp_path)
    second = run()
    np.testing.assert_array_equal(np.array(first), np.array(second))  # deterministic
    recorded, replayed = replay(tmp_path, 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])
