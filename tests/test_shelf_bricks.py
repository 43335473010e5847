"""001's ShelfBricks-v0: start posture and stiffness calibration, success and failure readings,
metrics and traces, the simulated operator's success rate, Test I's unchanged stiffness,
recording with bit-exact replay and the LeRobot export."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.control.biomimetic import block_rotate, joint_stiffness
from bimanual_gym.demos.recording import SessionRecorder, replay
from bimanual_gym.envs.shelf_bricks import (
    BRICK_HALF_M,
    N_BRICKS,
    ROW_START_X_M,
    ROW_Y_M,
    SHELF_TOP_Z_M,
    ShelfBricksConfig,
)
from bimanual_gym.interface.kinect.stiffness import INITIAL_JOINT_STIFFNESS
from bimanual_gym.policies.kinect_operator import KinectOperator, KinectOperatorParams

ENV_ID = "bimanual_gym/ShelfBricks-v0"


def _run(env, seed: int, params: KinectOperatorParams | None = None):
    obs, _ = env.reset(seed=seed)
    operator = KinectOperator(params or KinectOperatorParams(seed=seed))
    operator.reset(env)
    while True:
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
        if terminated or truncated:
            return info


def test_start_posture_holds_the_hand_before_the_row_pointing_down():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    ids = env.arms["left"]
    pos = env.data.site_xpos[ids.site_id]
    np.testing.assert_allclose(
        pos, [ROW_START_X_M - 0.07, ROW_Y_M, SHELF_TOP_Z_M + 0.035], atol=0.005
    )
    z_axis = env.data.site_xmat[ids.site_id].reshape(3, 3)[:, 2]
    assert z_axis @ [0.0, 0.0, -1.0] > math.cos(math.radians(4.0))


def test_the_still_operator_gives_001s_initial_s0_stiffness():
    """κ's calibration (interface/kinect/stiffness.py): at the start posture and P = 1 the
    achieved S0 joint stiffness (eq. 20) is 001's initial 30 N m/rad."""
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    env.step(env.home_action())
    state = env.operator_state["left"]
    assert state.index == 1.0
    np.testing.assert_allclose(state.joint_stiffness, INITIAL_JOINT_STIFFNESS)
    model, data, ids = env.model, env.data, env.arms["left"]
    jac = np.zeros((6, model.nv))
    mujoco.mj_jacSite(model, data, jac[:3], jac[3:], ids.site_id)
    rot = data.site_xmat[ids.site_id].reshape(3, 3)
    k_q = joint_stiffness(jac[:, ids.dof_ids], block_rotate(state.stiffness, rot))
    assert k_q[0, 0] == pytest.approx(INITIAL_JOINT_STIFFNESS[0], rel=0.05)


def _bricks(env):
    return [env.model.jnt_qposadr[env.model.joint(f"brick{i}").id] for i in range(N_BRICKS)]


def test_success_needs_every_brick_moved_by_the_distance():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=1)
    config = env.task.config
    for adr in _bricks(env)[:-1]:
        env.data.qpos[adr] += config.push_distance_m + 0.001
    mujoco.mj_kinematics(env.model, env.data)
    outcome = env.task.evaluate(env.model, env.data, {})
    assert not outcome.success and outcome.failure is None
    env.data.qpos[_bricks(env)[-1]] += config.push_distance_m + 0.001
    mujoco.mj_kinematics(env.model, env.data)
    outcome = env.task.evaluate(env.model, env.data, {})
    assert outcome.success and outcome.reward_terms["push"] == 1.0
    assert env.task.metrics()["displacement_min_m"] == pytest.approx(0.081, abs=1e-9)


@pytest.mark.parametrize("how", ["dropped", "tipped"])
def test_a_fallen_brick_is_a_failure(how):
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=1)
    adr = _bricks(env)[2]
    if how == "dropped":
        env.data.qpos[adr + 2] -= 0.04
    else:
        env.data.qpos[adr + 3 : adr + 7] = [math.cos(0.3), math.sin(0.3), 0.0, 0.0]  # 34°
    for a in _bricks(env):
        env.data.qpos[a] += 0.1
    mujoco.mj_kinematics(env.model, env.data)
    outcome = env.task.evaluate(env.model, env.data, {})
    assert outcome.failure == "brick_fallen" and not outcome.success
    assert env.task.metrics()["bricks_fallen"] == 1.0


def test_the_row_starts_on_the_shelf_jittered_by_the_seed():
    env = gym.make(ENV_ID).unwrapped
    starts = []
    for seed in (0, 1):
        env.reset(seed=seed)
        xs = np.array([env.data.qpos[a] for a in _bricks(env)])
        starts.append(xs)
        assert np.all(np.diff(xs) > 2 * BRICK_HALF_M[0])  # in a row, not overlapping
    assert not np.allclose(starts[0], starts[1])
    assert abs(starts[0][0] - (ROW_START_X_M + BRICK_HALF_M[0])) <= 0.01 + 1e-12


def test_config_is_validated():
    with pytest.raises(ValueError, match="push_distance_m"):
        ShelfBricksConfig(push_distance_m=0.0)
    with pytest.raises(ValueError, match="start_jitter_m"):
        ShelfBricksConfig(start_jitter_m=0.2)


def test_operator_completes_the_task_in_at_least_45_of_50_episodes():
    env = gym.make(ENV_ID)
    results = [_run(env, seed) for seed in range(50)]
    successes = sum(info["is_success"] for info in results)
    print(f"\nShelfBricks-v0, simulated Kinect operator: {successes}/50 episodes succeeded")
    assert successes >= 45
    metrics = results[0]["metrics"]
    assert metrics["fist_events"] >= 1 and metrics["thumb_up_events"] >= 1
    assert metrics["stiffness_index_max"] > 5.0
    traces = env.unwrapped.task.traces()
    assert traces["joint_stiffness_cmd"].shape == (len(traces["time_s"]), 7)
    assert np.all(np.diff(traces["time_s"]) > 0)


def test_without_gestures_the_stiffness_stays_initial():
    """001 Test I: no stiffness transfer by gesture; the index stays 1 and the command at the
    initial joint stiffness throughout, with a lower S0 torque than with the fist."""
    env = gym.make(ENV_ID, task=ShelfBricksConfig(time_limit_s=8.0))
    info = _run(env, 3, KinectOperatorParams(seed=3, gestures=False))
    m = info["metrics"]
    assert m["stiffness_index_max"] == 1.0 and m["fist_events"] == 0.0
    assert m["s0_stiffness_cmd_max"] == INITIAL_JOINT_STIFFNESS[0]
    assert not info["is_success"]  # 8 s: the compliant arm has not pushed them far enough


def test_session_replays_bit_for_bit_and_exports_to_lerobot(tmp_path):
    env = SessionRecorder(gym.make(ENV_ID), tmp_path / "s")
    obs, _ = env.reset(seed=2)
    operator = KinectOperator(KinectOperatorParams(seed=2))
    operator.reset(env)
    for _ in range(90):
        obs, *_ = env.step(operator.act(obs))
    env.close()
    recorded, replayed = replay(tmp_path / "s", 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])
    pytest.importorskip("lerobot")
    from bimanual_gym.demos import lerobot_export as lx

    root = lx.export_session(tmp_path / "s", "local/shelf", tmp_path / "ds", float_dtype="float64")
    ds = lx.read_back(root, "local/shelf")
    names = ds.meta.features["action"]["names"]
    assert names[0] == "kinect/SpineBase/x" and "kinect/hand_state/left" in names
    assert "left/K/00" in ds.meta.features["next.arm_targets"]["names"]
    recorded, replayed = lx.replay_dataset_episode(root, 0)
    np.testing.assert_array_equal(replayed, recorded)
