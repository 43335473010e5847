"""004 §VI-B's bin pose on Justin's head camera (policies/bin_vision.py): eq. 6's fit is exact
on noiseless triples, and the whole estimator (rendered depth with 2 mm of noise, triple
hypotheses, eq. 7-9's mean-shift) finds the bin's centre within 2.5 cm and its tilt within 4°
on three seeded placements (at rest, tilted and lifted), and within a median of 1.5 cm and 2°
over twelve more (the worst of which are worse: policies/bin_vision.py)."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.envs.bin_carry import BIN_REST_Z
from bimanual_gym.policies.bin_vision import (
    BinPoseEstimator,
    BinVisionConfig,
    depth_point_cloud,
    rigid_fit,
)
from bimanual_gym.rendering import make_renderer


def test_rigid_fit_recovers_a_rotation_and_translation_exactly():
    rng = np.random.default_rng(0)
    m = rng.normal(size=(8, 3, 3))
    q = rng.normal(size=(8, 4))
    rot = np.zeros((8, 3, 3))
    for i in range(8):
        mat = np.empty(9)
        mujoco.mju_quat2Mat(mat, q[i] / np.linalg.norm(q[i]))
        rot[i] = mat.reshape(3, 3)
    t = rng.normal(size=(8, 3))
    d = np.einsum("nij,nkj->nki", rot, m) + t[:, None]
    r_fit, t_fit = rigid_fit(m, d)
    np.testing.assert_allclose(r_fit, rot, atol=1e-10)
    np.testing.assert_allclose(t_fit, t, atol=1e-10)


@pytest.fixture(scope="module")
def scene():
    env = gym.make("bimanual_gym/BinCarry-v0").unwrapped
    config = BinVisionConfig()
    return env, make_renderer(env.model, config.height, config.width), BinPoseEstimator(config)


@pytest.mark.parametrize(
    ("seed", "tilt_deg", "lift_m"), [(0, 0.0, 0.0), (1, 0.0, 0.0), (2, 12.0, 0.08)]
)
def test_bin_pose_within_tolerance_under_depth_noise(scene, seed, tilt_deg, lift_m):
    env, renderer, estimator = scene
    env.reset(seed=seed)
    data = env.data
    q = data.qpos[env.task._qpos]
    tilt = np.empty(4)
    mujoco.mju_axisAngle2Quat(tilt, np.array([1.0, 0.0, 0.0]), math.radians(tilt_deg))
    turned = np.empty(4)
    mujoco.mju_mulQuat(turned, tilt, q[3:].copy())
    data.qpos[env.task._qpos] = [q[0], q[1], BIN_REST_Z + lift_m, *turned]
    mujoco.mj_forward(env.model, data)
    rng = np.random.default_rng(seed)
    points = depth_point_cloud(renderer, env.model, data, estimator.config.depth_noise_m, rng)
    pose = estimator.estimate(points, rng)
    true_center = data.body("bin").xpos
    true_axis = data.body("bin").xmat.reshape(3, 3)[:, 2]
    error = float(np.linalg.norm(pose.center - true_center))
    tilt_error = math.degrees(math.acos(min(1.0, float(pose.axis @ true_axis))))
    print(
        f"bin pose: centre off by {100 * error:.1f} cm, axis by {tilt_error:.1f} deg, "
        f"support {pose.support}"
    )
    assert error < 0.025
    assert tilt_error < 4.0


def test_bin_pose_over_placements_median(scene):
    env, renderer, estimator = scene
    errors, tilts = [], []
    for seed in range(3, 15):
        env.reset(seed=seed)
        data = env.data
        q = data.qpos[env.task._qpos].copy()
        tilt_deg = 15.0 if seed % 3 == 0 else 0.0
        turn, turned = np.empty(4), np.empty(4)
        axis = np.array([math.cos(seed), math.sin(seed), 0.0])
        mujoco.mju_axisAngle2Quat(turn, axis, math.radians(tilt_deg))
        mujoco.mju_mulQuat(turned, turn, q[3:])
        data.qpos[env.task._qpos] = [
            q[0] + 0.03 * math.sin(seed),
            q[1] + 0.3 * (seed % 2),  # at the start or at the target
            BIN_REST_Z + (0.05 if tilt_deg else 0.0),
            *turned,
        ]
        mujoco.mj_forward(env.model, data)
        rng = np.random.default_rng(seed)
        points = depth_point_cloud(renderer, env.model, data, estimator.config.depth_noise_m, rng)
        pose = estimator.estimate(points, rng)
        errors.append(float(np.linalg.norm(pose.center - data.body("bin").xpos)))
        true_axis = data.body("bin").xmat.reshape(3, 3)[:, 2]
        tilts.append(math.degrees(math.acos(min(1.0, float(pose.axis @ true_axis)))))
    print(
        f"bin pose over 12 placements: centre median {100 * np.median(errors):.1f} cm, worst "
        f"{100 * max(errors):.1f} cm; axis median {np.median(tilts):.2f} deg, worst "
        f"{max(tilts):.1f} deg"
    )
    assert np.median(errors) < 0.015 and np.median(tilts) < 2.0
