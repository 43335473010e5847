"""CapRemoval-v0 (002 §III-IV): success and failure readings on hand-made states, the cap's
pull-off force, the commands-while-open metric, the time limit, bit-exact replay and the
LeRobot export."""

from __future__ import annotations

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.control.references import BodyVelocityReference
from bimanual_gym.demos.recording import SessionRecorder, replay
from bimanual_gym.envs.cap_removal import CapRemovalConfig
from bimanual_gym.interface.mocap_gloves import REST_HAND_POS_M

ENV_ID = "bimanual_gym/CapRemoval-v0"
IDENTITY = np.array([1.0, 0.0, 0.0, 0.0])


def _env(**kwargs):
    env = gym.make(ENV_ID, **kwargs).unwrapped
    env.reset(seed=0)
    return env


def _glove_action(env, left=(False, False, False), right=(False, False, False), dx=0.0):
    poses = {
        h: (np.array(REST_HAND_POS_M[h]) + np.array([dx, 0.0, 0.0]), IDENTITY)
        for h in ("left", "right")
    }
    return env.interface.channels(poses, {"left": left, "right": right}, IDENTITY)


def test_holding_still_is_neither_success_nor_failure_and_commands_nothing():
    env = _env()
    for _ in range(60):
        _, _, terminated, _, info = env.step(env.home_action())
    assert not terminated and info["failure"] is None
    assert info["metrics"]["commands_while_hands_open"] == 0.0
    assert info["metrics"]["left_engagements"] == 0.0


def test_a_mapping_that_moves_a_base_with_both_hands_open_is_counted():
    env = _env()

    class Leaky:  # a broken layer: drives the A1 whatever the hands do
        name = "leaky"

        def reset(self):
            pass

        def __call__(self, operator, targets):
            return {**targets, "a1": BodyVelocityReference(np.array([0.1, 0.0, 0.0]))}

    env.install_autonomy(Leaky())
    for _ in range(5):
        _, _, _, _, info = env.step(env.home_action())
    assert info["metrics"]["commands_while_hands_open"] == 5.0


def test_the_left_hand_drives_the_a1_and_engagements_are_counted():
    env = _env()
    x0 = env.data.joint("a1/x").qpos[0]
    closed = (True, False, True)
    env.step(_glove_action(env, left=closed))
    for k in range(60):
        _, _, _, _, info = env.step(_glove_action(env, left=closed, dx=min(0.1, 0.01 * k)))
    assert env.data.joint("a1/x").qpos[0] - x0 > 0.06  # ~0.15 m/s for 1 s, lagging
    assert abs(env.data.joint("aliengo/x").qvel[0]) < 1e-3
    m = info["metrics"]
    assert m["left_engagements"] == 1.0 and m["right_engagements"] == 0.0
    assert 0.0 < m["a1_velocity_error_rms"] < 0.15  # a first-order lag behind the command


def _hold_can_in_the_air(env):
    """Lift the can 10 cm above the stand (the weld keeps the cap on)."""
    can = env.task
    data = env.data
    qpos = data.qpos[can._can_qpos]
    qpos[2] += 0.1
    data.qpos[can._can_qpos] = qpos
    cap = data.qpos[can._cap_qpos]
    cap[2] += 0.1
    data.qpos[can._cap_qpos] = cap
    mujoco.mj_forward(env.model, data)


def test_a_can_that_falls_to_the_floor_is_dropped():
    env = _env()
    can = env.task
    env.data.qpos[can._can_qpos] = [0.4, 0.4, 0.05, 1.0, 0.0, 0.0, 0.0]
    env.data.qpos[can._cap_qpos] = [0.4, 0.4, 0.12, 1.0, 0.0, 0.0, 0.0]
    mujoco.mj_forward(env.model, env.data)
    terminated = False
    for _ in range(30):
        _, _, terminated, _, info = env.step(env.home_action())
        if terminated:
            break
    assert terminated and info["failure"] == "dropped" and not info["is_success"]


def test_robots_touching_is_a_collision():
    env = _env()
    data = env.data
    data.joint("a1/x").qpos = -0.1
    data.joint("aliengo/x").qpos = 0.3  # the trunks overlap by 5 cm
    data.joint("a1/y").qpos = 0.6
    data.joint("aliengo/y").qpos = 0.6
    mujoco.mj_forward(env.model, data)
    _, _, terminated, _, info = env.step(env.home_action())
    assert terminated and info["failure"] == "robots_collided"


def test_the_cap_comes_off_above_its_pull_off_force_only():
    for force, off in ((3.0, False), (6.0, True)):
        env = _env(task=CapRemovalConfig(cap_pull_off_n=4.0))
        cap = env.model.body("cap").id
        # Hold the can where it stands (on the stand) and pull the cap up.
        for _ in range(30):
            env.data.xfrc_applied[cap, 2] = force + 0.01 * 9.81
            _, _, _, _, info = env.step(env.home_action())
        assert bool(env.data.eq_active[env.task._weld]) is not off, force
        assert (info["metrics"]["cap_off"] == 1.0) is off


def test_success_needs_the_can_held_by_the_pincher():
    env = _env()
    _hold_can_in_the_air(env)
    env.data.eq_active[env.task._weld] = 0
    cap = env.task._cap_qpos
    qpos = env.data.qpos[cap]
    qpos[2] += 0.1
    env.data.qpos[cap] = qpos
    mujoco.mj_forward(env.model, env.data)
    _, _, _, _, info = env.step(env.home_action())
    # The cap is off but nobody holds the can: not a success (it falls).
    assert not info["is_success"]


def test_task_time_limit_truncates():
    env = gym.make(ENV_ID, task=CapRemovalConfig(time_limit_s=0.1))
    u = env.unwrapped
    expected = round(0.1 / u.dt)
    assert u.max_episode_steps == expected
    env.reset(seed=0)
    for k in range(1, expected + 1):
        _, _, terminated, truncated, _ = env.step(u.home_action())
        assert not terminated and truncated == (k == expected)


def _record(directory, steps=40):
    env = SessionRecorder(gym.make(ENV_ID), directory)
    env.reset(seed=3)
    u = env.unwrapped
    for k in range(steps):
        hand = (True, k > 20, True)  # the base, then the arm: anchors and mode switches
        env.step(_glove_action(u, left=hand, right=hand, dx=0.002 * k))
    env.close()
    return env


def test_replay_is_bit_exact(tmp_path):
    _record(tmp_path)
    recorded, replayed = replay(tmp_path, 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])


def test_lerobot_export_reads_back(tmp_path):
    pytest.importorskip("lerobot")
    from bimanual_gym.demos import lerobot_export as lx

    _record(tmp_path / "session", steps=12)
    root = lx.export_session(tmp_path / "session", "local/cap", tmp_path / "ds", progress=False)
    ds = lx.read_back(root)
    assert ds.meta.robot_type == "legged_manipulators_a1_aliengo"
    assert ds.fps == 60 and len(ds) == 12
    assert list(ds.meta.tasks.index) == [lx.TASK_DESCRIPTIONS["CapRemoval"]]
    assert "a1/x" in ds.features["observation.qpos"]["names"]


def test_a_csv_of_the_suits_channels_drives_the_env_through_collect(tmp_path):
    """Real input (002's suit recorded as a CSV of the action's channels) through the command
    line, recorded, and replayed bit for bit; a dropout in the file releases the hand."""
    from bimanual_gym.cli import main
    from bimanual_gym.demos.recording import episode_paths, load_episode
    from bimanual_gym.inputs.recording import ChannelRecording, write_channels

    env = _env()
    rows = []
    for k in range(40):
        rows.append(_glove_action(env, left=(True, False, True), dx=0.002 * k))
    values = np.array(rows)
    # Tracking lost from sample 20 on: the recording holds each channel's newest sample for
    # 0.25 s (RecordingSource's max_age_s), then passes NaN: a dropout.
    values[20:, env.interface.layout.slice("left/hand_pos")] = np.nan
    t = np.arange(len(rows)) * env.dt
    path = write_channels(tmp_path / "suit.csv", ChannelRecording(t, values, env.action_names))
    out = tmp_path / "session"
    command = ["collect", "--env", ENV_ID, "--source", f"csv:{path}", "--out", str(out)]
    assert main([*command, "--episodes", "1"]) == 0
    episode = load_episode(episode_paths(out)[0])
    assert episode.steps == 40
    lost = episode["sensor_faults"].any(axis=1)
    held = round(0.25 / env.dt)
    assert not lost[: 20 + held].any() and lost[20 + held + 1 :].all()
    mode = list(env.observation_names).index("operator/left/mode")
    observed = episode["observation"][1:, mode]
    assert (observed[:20] == 1.0).all() and (observed[lost] == 0.0).all()  # released
    recorded, replayed = replay(out, 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])
