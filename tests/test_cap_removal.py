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


# -- 002 §IV's final moves (CapRemovalConfig.final_moves) -----------------------------------
FINAL = CapRemovalConfig(final_moves=True)


def test_the_final_moves_are_off_by_default_and_add_their_phases_only_when_on():
    assert not CapRemovalConfig().final_moves
    default = _env().task.metrics()
    assert "duration_sidestep_s" not in default and "duration_pass_s" not in default
    final = _env(task=FINAL).task.metrics()
    assert set(final) - set(default) == {"duration_sidestep_s", "duration_pass_s"}


def _bases(env, a1, aliengo, a1_yaw=0.0):
    for base, (x, y) in (("a1", a1), ("aliengo", aliengo)):
        env.data.joint(f"{base}/x").qpos = x
        env.data.joint(f"{base}/y").qpos = y
    env.data.joint("a1/yaw").qpos = a1_yaw
    env.data.joint("aliengo/yaw").qpos = np.pi


def test_after_the_cap_the_aliengo_must_clear_the_a1s_path_and_the_a1_pass_it_with_the_can():
    from bimanual_gym.envs.cap_removal import PASS_M, PATH_CLEARANCE_M

    env = _env(task=FINAL)
    task = env.task
    # Face to face, 0.86 m apart (where the cap came off): nothing yet, and nothing at all
    # before the cap is off.
    _bases(env, (0.0, -0.6), (0.86, -0.6 + PATH_CLEARANCE_M + 0.01))
    task._final_moves(env.data, 1.0, carried=True)
    assert task._episode.phase_end == {}
    task._episode.phase_end["pull"] = 1.0
    _bases(env, (0.0, -0.6), (0.86, -0.6))
    task._final_moves(env.data, 2.0, carried=True)
    assert "sidestep" not in task._episode.phase_end
    _bases(env, (0.0, -0.6), (0.86, -0.6 + PATH_CLEARANCE_M + 0.01))  # stepped aside
    task._final_moves(env.data, 3.0, carried=True)
    assert task._episode.phase_end["sidestep"] == 3.0
    _bases(env, (0.86 + PASS_M - 0.05, -0.6), (0.86, -0.6 + PATH_CLEARANCE_M + 0.01))
    task._final_moves(env.data, 4.0, carried=True)
    assert "pass" not in task._episode.phase_end  # beside it, not past it
    _bases(env, (0.86 + PASS_M + 0.05, -0.6), (0.86, -0.6 + PATH_CLEARANCE_M + 0.01))
    task._final_moves(env.data, 5.0, carried=False)
    assert "pass" not in task._episode.phase_end  # past it without the can
    task._final_moves(env.data, 6.0, carried=True)
    assert task._episode.phase_end["pass"] == 6.0
    m = task.metrics()
    assert m["duration_sidestep_s"] == 2.0 and m["duration_pass_s"] == 3.0
    # "Ahead" and "beside" are the A1's own: facing +y, an Aliengo at +x is beside it.
    env = _env(task=FINAL)
    env.task._episode.phase_end["pull"] = 1.0
    _bases(env, (0.0, 0.0), (PATH_CLEARANCE_M + 0.01, 0.0), a1_yaw=np.pi / 2)
    env.task._final_moves(env.data, 2.0, carried=True)
    assert "sidestep" in env.task._episode.phase_end


def test_with_the_final_moves_the_simulated_operator_concludes_002s_experiment():
    """A fast count: scripts/cap_removal_final_moves.py runs the 50 seeded episodes (40 of 50
    on 2026-12-18, every failure the can slipping out of the Pincher after the cap came off;
    seeds 0-5 here: 5 of 6, seed 5 dropped)."""
    from bimanual_gym.demos.scripted import run_episode
    from bimanual_gym.policies.mocap_operator import MocapOperator, MocapOperatorParams

    env = gym.make(ENV_ID, task=FINAL)
    results = [
        run_episode(env, MocapOperator(MocapOperatorParams(seed=s)), seed=s) for s in range(6)
    ]
    successes = sum(r.success for r in results)
    failures = {r.seed: r.failure or "time" for r in results if not r.success}
    assert successes >= 4, failures  # the 50 episodes' rate, 0.8, allows 4.8 of 6
    for r in results:
        assert r.metrics["commands_while_hands_open"] == 0.0
    m = results[0].metrics
    assert results[0].success and m["cap_off"] == 1.0
    assert all(m[f"duration_{p}_s"] > 0 for p in ("pull", "sidestep", "pass"))
    # One engagement more per hand than the cap alone takes: the Aliengo's sidestep (right),
    # the A1's walk past it (left).
    assert m["right_engagements"] == 4.0 and m["left_engagements"] == 5.0
    # The next episode starts from nothing.
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.unwrapped.home_action())
    assert info["metrics"]["duration_pass_s"] == 0.0 and info["metrics"]["success"] == 0.0


def test_the_generic_env_contracts_hold_with_the_final_moves():
    from gymnasium.utils.env_checker import check_env

    check_env(gym.make(ENV_ID, task=FINAL).unwrapped, skip_render_check=True)
    runs = []
    for _ in range(2):
        env = gym.make(ENV_ID, task=FINAL)
        obs, _ = env.reset(seed=123)
        env.action_space.seed(7)
        trace = [obs]
        for _ in range(30):
            obs, reward, _, _, info = env.step(env.action_space.sample())
            assert reward == pytest.approx(sum(info["reward_terms"].values()))
            trace.append(obs)
        runs.append(np.array(trace))
    assert np.array_equal(runs[0], runs[1])
    for key in ("is_success", "metrics", "reward_terms", "sensor_faults", "diverged"):
        assert key in info
    u = gym.make(ENV_ID, task=FINAL).unwrapped
    u.action_space.seed(0)
    action = u.action_space.sample()
    first = [u.reset(seed=5)[0], u.step(action)[0]]
    for _ in range(10):
        u.step(u.action_space.sample())
    second = [u.reset(seed=5)[0], u.step(action)[0]]
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a, b)
