"""policies/perception.py: the noise model's statistics, the ground-plane estimate, the delay
and fixation rate of the tracker, and the scene read by name."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.policies.perception import (
    Vision,
    VisionParams,
    VisualTracker,
    glance,
    own_hand_poses,
    scene_truth,
)


def _errors(vision: Vision, point: np.ndarray, n: int = 4000, gaze=None) -> np.ndarray:
    return np.array([vision.see(point, gaze) - point for _ in range(n)])


def test_depth_and_direction_errors_have_the_stated_stds():
    params = VisionParams(eye_pos=(0.0, 0.0, 0.0))
    vision = Vision(params, np.random.default_rng(0))
    point = np.array([1.0, 0.0, 0.0])  # 1 m straight ahead: x is depth, y and z across
    err = _errors(vision, point)
    assert err[:, 0].std() == pytest.approx(0.02, rel=0.06)  # 2 % of 1 m
    across = math.tan(params.direction_floor_rad)
    assert err[:, 1].std() == pytest.approx(across, rel=0.06)
    assert err[:, 2].std() == pytest.approx(across, rel=0.06)
    assert abs(err.mean(axis=0)).max() < 3 * 0.02 / math.sqrt(len(err))  # unbiased


def test_errors_grow_with_distance_and_eccentricity():
    vision = Vision(VisionParams(eye_pos=(0.0, 0.0, 0.0)), np.random.default_rng(1))
    near, far = np.array([0.5, 0.0, 0.0]), np.array([1.5, 0.0, 0.0])
    assert vision.std(far)[0] == pytest.approx(3 * vision.std(near)[0])
    fixated = vision.std(near)[1]
    peripheral = vision.std(near, gaze=np.array([0.5, 0.5, 0.0]))[1]  # 45° off the gaze
    assert peripheral == pytest.approx(fixated + 0.02 * math.pi / 4)
    assert _errors(vision, far)[:, 0].std() > 2.5 * _errors(vision, near)[:, 0].std()


def test_a_point_on_a_known_plane_is_seen_on_it():
    vision = Vision(VisionParams(), np.random.default_rng(2))
    point = np.array([0.4, 0.2, 0.11])
    seen = np.array([vision.see_on_plane(point, 0.11) for _ in range(500)])
    np.testing.assert_allclose(seen[:, 2], 0.11, atol=1e-12)
    # Angular declination: far more precise than the 2 % depth estimate (2.5 cm at 1.2 m).
    assert np.linalg.norm(seen - point, axis=1).std() < 0.01
    assert np.linalg.norm(_errors(vision, point, 500), axis=1).std() > 0.01


def test_tracker_lags_by_the_delay_and_refreshes_once_per_fixation():
    exact = VisionParams(depth_fraction=0.0, direction_floor_rad=0.0, eccentricity_fraction=0.0)
    tracker = VisualTracker(Vision(exact, np.random.default_rng(0)))
    dt, seen = 0.02, []
    for k in range(100):
        t = k * dt
        seen.append(tracker.update(t, np.array([t, 0.0, 0.0]))[0])
    seen = np.array(seen)
    changes = np.flatnonzero(np.diff(seen)) + 1
    np.testing.assert_allclose(np.diff(changes) * dt, exact.fixation_s, atol=dt)
    for k in changes:  # each new estimate is the world delay_s earlier
        assert seen[k] == pytest.approx(max(0.0, k * dt - exact.delay_s), abs=1e-9)


def test_scene_by_name_and_the_hands_where_they_start():
    env = gym.make("bimanual_gym/BoxPickPlace-v0").unwrapped
    env.reset(seed=0)
    truth = scene_truth(env, ["box/pos", "goal/pos"])
    np.testing.assert_allclose(truth["box/pos"], env.data.xpos[env.task.box.body])
    with pytest.raises(KeyError, match=r"shows: .*box/pos"):
        scene_truth(env, ["whiteboard/pos"])
    seen = glance(env, Vision(VisionParams(), np.random.default_rng(0)), ["box/pos"])
    assert 0.0 < np.linalg.norm(seen["box/pos"] - truth["box/pos"]) < 0.1
    assert own_hand_poses(env) is env.task.home_hand_poses


def test_params_validation():
    with pytest.raises(ValueError, match="fixation_s"):
        VisionParams(fixation_s=0.0)
    with pytest.raises(ValueError, match="depth_fraction"):
        VisionParams(depth_fraction=-0.1)
    with pytest.raises(ValueError, match="eye_pos"):
        VisionParams(eye_pos=(0.0, math.nan, 1.0))
