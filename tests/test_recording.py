"""Session recording, resume, crash safety, bit-exact replay and the command line."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from bimanual_gym.cli import main
from bimanual_gym.demos.recording import (
    SessionRecorder,
    episode_paths,
    load_episode,
    load_session,
    replay,
)
from bimanual_gym.policies import ScriptedOperator
from bimanual_gym.wrappers import SynergisticSingleArm

ENV_ID = "bimanual_gym/BoxPickPlace-v0"
REPO = Path(__file__).parents[1]


def _record(directory, episodes=2, steps=40, wrap=lambda env: env, seed0=0):
    operator = ScriptedOperator(seed=0)
    env = SessionRecorder(wrap(gym.make(ENV_ID, operator=operator.myo_config())), directory)
    for k in range(episodes):
        obs, _ = env.reset(seed=seed0 + k)
        operator = ScriptedOperator(seed=seed0 + k)
        operator.reset(env.unwrapped)
        for _ in range(steps):
            obs, *_ = env.step(operator.act(obs))
    env.close()
    return env


def test_every_step_is_recorded_with_names(tmp_path):
    _record(tmp_path, episodes=2, steps=30)
    session = load_session(tmp_path)
    paths = episode_paths(tmp_path)
    assert [p.name for p in paths] == ["episode_000000.npz", "episode_000001.npz"]
    ep = load_episode(paths[1])
    assert ep.steps == 30 and ep.meta["seed"] == 1 and ep.meta["ended_by"] in ("reset", "closed")
    assert ep["action"].shape == (30, len(session["action_names"]))
    assert ep["observation"].shape == (31, len(session["observation_names"]))
    assert ep["operator_state"].shape == (30, len(session["operator_state"]))
    assert ep["arm_targets"].shape == (30, len(session["arm_targets"]))
    assert ep["qpos"].shape[0] == ep["qvel"].shape[0] == 31
    assert ep["sensor_faults"].dtype == bool and not ep["sensor_faults"].any()
    assert set(ep.meta["metrics"]) >= {"success", "duration_s"}
    assert session["fps"] == 50


def test_replay_is_bit_exact(tmp_path):
    _record(tmp_path, episodes=1, steps=60)
    recorded, replayed = replay(tmp_path, 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])


def test_an_unseeded_reset_is_recorded_with_a_seed_and_replays_bit_exact(tmp_path):
    env = SessionRecorder(gym.make(ENV_ID), tmp_path)
    for seed in (0, None, None):  # the box's start pose is random (seeded generator)
        env.reset(seed=seed)
        for _ in range(5):
            env.step(env.unwrapped.home_action())
    env.close()
    seeds = [load_episode(p).meta["seed"] for p in episode_paths(tmp_path)]
    assert seeds[0] == 0 and all(isinstance(s, int) for s in seeds) and len(set(seeds)) == 3
    for k in (1, 2):
        recorded, replayed = replay(tmp_path, k)
        for key in ("qpos", "qvel", "observation"):
            np.testing.assert_array_equal(recorded[key], replayed[key])


def test_replay_rebuilds_the_wrapper_stack(tmp_path):
    _record(tmp_path, episodes=1, steps=40, wrap=SynergisticSingleArm)
    session = load_session(tmp_path)
    assert [w["name"] for w in session["env"]["wrappers"]] == ["SynergisticSingleArm"]
    recorded, replayed = replay(tmp_path, 0)
    np.testing.assert_array_equal(recorded["observation"], replayed["observation"])
    assert recorded["observation"].shape[1] == len(session["observation_names"])


def test_a_later_recorder_appends(tmp_path):
    _record(tmp_path, episodes=1, steps=10)
    env = _record(tmp_path, episodes=2, steps=10, seed0=5)
    assert env.next_index == 3
    assert [load_episode(p).meta["seed"] for p in episode_paths(tmp_path)] == [0, 5, 6]


def test_a_session_refuses_another_env(tmp_path):
    _record(tmp_path, episodes=1, steps=5)
    with pytest.raises(ValueError, match="different env"):
        _record(tmp_path, episodes=1, steps=5, wrap=SynergisticSingleArm)


def test_leftover_temporary_file_is_ignored(tmp_path):
    _record(tmp_path, episodes=1, steps=5)
    (tmp_path / "episode_000001.tmp").write_bytes(b"half a file")  # a crash mid-write
    assert len(episode_paths(tmp_path)) == 1
    env = _record(tmp_path, episodes=1, steps=5)
    assert env.next_index == 2
    load_episode(episode_paths(tmp_path)[1])


def test_sigint_loses_at_most_the_episode_in_progress(tmp_path):
    """Ctrl-C keeps every finished shard (here: one episode each); the same command resumes
    the collect and records only the rest."""
    session = tmp_path / "s"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    args = ["collect", "--episodes", "4", "--shard-episodes", "1", "--out", str(session)]
    cmd = [sys.executable, "-m", "bimanual_gym.cli", *args]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 120
    while not (session / "episode_000000.npz").exists():
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.2)
    time.sleep(0.5)  # well inside the second episode
    proc.send_signal(signal.SIGINT)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 130, stderr
    assert b"interrupted" in stderr and b"resume" in stderr
    saved = episode_paths(session)
    assert 1 <= len(saved) < 4
    for path in saved:
        assert load_episode(path).steps > 0
    assert main(["collect", "--episodes", "1", "--out", str(session)]) == 1  # another plan
    assert main(args) == 0  # resumed
    assert [load_episode(p).meta["seed"] for p in episode_paths(session)] == [0, 1, 2, 3]
    assert main(["collect", "--episodes", "1", "--out", str(session)]) == 0  # appends again
    assert len(episode_paths(session)) == 5


def test_cli_inspect_and_replay(tmp_path, capsys):
    _record(tmp_path, episodes=1, steps=20)
    assert main(["inspect", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "episodes  1, 20 frames" in out
    assert main(["replay", str(tmp_path)]) == 0
    assert "bit-exact" in capsys.readouterr().out


def test_cli_errors_are_one_line(tmp_path, capsys):
    assert main(["collect", "--env", "bimanual_gym/Nope-v0", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("bimanual-gym: error: unknown env") and "\n" not in err
    assert main(["inspect", str(tmp_path / "missing")]) == 1
    assert "does not exist; expected a session folder" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["collect", "--episodes", "0", "--out", str(tmp_path)])


def test_cli_collect_from_a_channel_recording(tmp_path, capsys):
    from bimanual_gym.inputs import episode_channels, write_channels

    scripted = tmp_path / "scripted"
    _record(scripted, episodes=1, steps=30)
    csv = tmp_path / "take.csv"
    write_channels(csv, episode_channels(scripted, 0))
    live = tmp_path / "from_csv"
    assert main(["collect", "--source", f"csv:{csv}", "--episodes", "1", "--out", str(live)]) == 0
    assert "recorded from csv:" in capsys.readouterr().out
    recorded = load_episode(episode_paths(live)[0])
    original = load_episode(episode_paths(scripted)[0])
    np.testing.assert_array_equal(recorded["action"][:30], original["action"])
    assert main(["collect", "--source", "telepathy", "--out", str(tmp_path / "x")]) == 1
    assert "unknown source" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()  # nothing created for a bad argument


def test_cli_collect_takes_the_subject_calibration_and_cleans_up_a_failed_run(tmp_path, capsys):
    from bimanual_gym.demos.serialize import save_env_kwargs
    from bimanual_gym.inputs import episode_channels, write_channels
    from bimanual_gym.interface.myo_armbands import ArmCalibration, MyoConfig

    scripted = tmp_path / "scripted"
    _record(scripted, episodes=1, steps=10)
    csv = tmp_path / "take.csv"
    write_channels(csv, episode_channels(scripted, 0))
    subject = MyoConfig(left=ArmCalibration(a_max=1.25), right=ArmCalibration(a_max=2.5))
    kwargs = save_env_kwargs(tmp_path / "subject.json", operator=subject)
    out = tmp_path / "subject_session"
    argv = ["collect", "--source", f"csv:{csv}", "--env-kwargs", str(kwargs), "--out", str(out)]
    assert main([*argv, "--episodes", "1"]) == 0
    operator = load_session(out)["env"]["kwargs"]["operator"]
    assert operator["left"]["a_max"] == 1.25 and operator["right"]["a_max"] == 2.5
    recorded, replayed = replay(out, 0)  # the calibrated env is rebuilt from the session
    np.testing.assert_array_equal(recorded["observation"], replayed["observation"])
    capsys.readouterr()
    typo = save_env_kwargs(tmp_path / "typo.json", operater=subject)
    argv = ["collect", "--source", f"csv:{csv}", "--env-kwargs", str(typo), "--out", str(out)]
    assert main(argv) == 1
    assert "takes no operater; it takes task, operator" in capsys.readouterr().err
    # A source that cannot be opened: one line, and no half-made session folder left behind.
    failed = tmp_path / "no_pad"
    assert main(["collect", "--source", "gamepad:7", "--out", str(failed)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("bimanual-gym: error:") and "\n" not in err
    assert not failed.exists()
