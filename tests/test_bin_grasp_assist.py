"""The vision-based grasp alignment (wrappers/bin_grasp_assist.py): its shift on hand-made
references (none far from the bin, all of it when the hands bracket the bin, held at the grip
and fading linearly), argument validation, and the wrapper on the real env (observation names,
info, an estimate near the truth)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.control.references import PoseReference
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_state import MyoArmState
from bimanual_gym.wrappers.bin_grasp_assist import BinGraspAlignment, BinGraspAssist

Q = np.array([1.0, 0.0, 0.0, 0.0])


@pytest.fixture(scope="module")
def env():
    return gym.make("bimanual_gym/BinCarry-v0")


def _refs(mid, half=0.2):
    mid, across = np.asarray(mid, float), np.array([0.0, half, 0.0])
    k = np.ones(6)
    return {
        "left": PoseReference(mid + across, Q, k),
        "right": PoseReference(mid - across, Q, k),
        "torso": object(),
    }


def _operator(s):
    return {side: MyoArmState(np.zeros(3), Q, s, Gesture.REST) for side in ("left", "right")}


def test_shift_far_full_and_fading(env):
    layer = BinGraspAlignment(env.unwrapped, capture_m=0.15, grip_index=0.35, fade_s=1.0)
    layer.center = np.array([0.45, -0.15, 0.52])
    far = layer(_operator(0.1), _refs([0.45, 0.2, 0.6]))
    np.testing.assert_array_equal(far["left"].pos, [0.45, 0.4, 0.6])
    assert layer.weight == 0.0
    near = layer(_operator(0.1), _refs([0.47, -0.13, 0.6]))  # bracketing, 2.8 cm off
    shift = near["left"].pos - np.array([0.47, 0.07, 0.6])
    x = 1 - np.hypot(0.02, 0.02) / 0.15
    w = x * x * (3 - 2 * x)
    np.testing.assert_allclose(shift, [w * -0.02, w * -0.02, 0.0], atol=1e-12)
    np.testing.assert_allclose(near["left"].pos - near["right"].pos, [0, 0.4, 0], atol=1e-12)
    assert near["torso"] is not None
    # The grip: the shift of that moment, fading linearly over fade_s (dt per step).
    steps = round(1.0 / env.unwrapped.dt)
    held = layer(_operator(0.8), _refs([0.47, -0.13, 0.6]))["left"].pos - [0.47, 0.07, 0.6]
    np.testing.assert_allclose(held, shift * (1 - env.unwrapped.dt), atol=1e-12)
    for _ in range(steps):
        out = layer(_operator(0.8), _refs([0.6, 0.1, 0.7]))
    np.testing.assert_allclose(out["left"].pos, [0.6, 0.3, 0.7], atol=1e-12)


def test_arguments_are_validated(env):
    with pytest.raises(ValueError, match="capture_m"):
        BinGraspAlignment(env.unwrapped, capture_m=0.0)
    with pytest.raises(ValueError, match="grip_index"):
        BinGraspAlignment(env.unwrapped, grip_index=1.5)


def test_wrapper_on_the_env():
    wrapped = BinGraspAssist(gym.make("bimanual_gym/BinCarry-v0"))
    obs, info = wrapped.reset(seed=0)
    names = wrapped.get_wrapper_attr("observation_names")
    assert names[-4:] == (
        "bin_grasp_alignment/bin_center/x",
        "bin_grasp_alignment/bin_center/y",
        "bin_grasp_alignment/bin_center/z",
        "bin_grasp_alignment/weight",
    )
    assert obs.shape == wrapped.observation_space.shape
    estimate = info["autonomy"]["bin_grasp_alignment"]["bin_center"]
    truth = wrapped.unwrapped.data.body("bin").xpos
    assert np.linalg.norm(estimate - truth) < 0.03
    obs, *_, info = wrapped.step(wrapped.unwrapped.home_action())
    assert "bin_grasp_alignment" in info["autonomy"]
