"""LeRobot export: a recorded session written with lerobot's LeRobotDataset and read back offline.

Skipped where the ``lerobot`` extra is not installed.
"""

from __future__ import annotations

import json
import sys

import pytest

pytest.importorskip("lerobot")

import gymnasium as gym
import numpy as np

import bimanual_gym  # noqa: F401
from bimanual_gym.demos import lerobot_export as lx
from bimanual_gym.demos.recording import (
    SessionRecorder,
    episode_paths,
    load_episode,
    load_session,
)
from bimanual_gym.policies import ScriptedOperator

ENV_ID = "bimanual_gym/BoxPickPlace-v0"
CAMERA = "overview"
WIDTH, HEIGHT = 64, 48
VIDEO_KEY = f"observation.images.{CAMERA}"


def _record(directory, episodes, camera=None, max_episode_steps=None):
    """Record episodes of ``(seed, steps)`` with the scripted operator; the last one is closed."""
    op = ScriptedOperator(seed=0)
    env = gym.make(ENV_ID, operator=op.myo_config(), max_episode_steps=max_episode_steps)
    env = SessionRecorder(env, directory, camera=camera, width=WIDTH, height=HEIGHT)
    for seed, steps in episodes:
        obs, _ = env.reset(seed=seed)
        op.reset(env.unwrapped)
        for _ in range(steps):
            obs, _, terminated, truncated, _ = env.step(op.act(obs))
            if terminated or truncated:
                break
    env.close()
    return directory


@pytest.fixture(scope="module")
def camera_session(tmp_path_factory):
    # Rendering costs ~0.4 s a frame on a CPU (the scene's 4096 shadow map): keep it short.
    return _record(tmp_path_factory.mktemp("cam") / "session", [(0, 8), (1, 6)], camera=CAMERA)


@pytest.fixture(scope="module")
def plain_session(tmp_path_factory):
    # The first episode is cut by the time limit: next.truncated / next.done on its last frame.
    return _record(tmp_path_factory.mktemp("plain") / "session", [(2, 50), (3, 7)], None, 12)


@pytest.fixture(scope="module")
def camera_export(camera_session, tmp_path_factory):
    root = tmp_path_factory.mktemp("out") / "cam_dataset"
    return lx.export_session(camera_session, "local/cam", root, progress=False)


@pytest.fixture(scope="module")
def plain_export(plain_session, tmp_path_factory):
    root = tmp_path_factory.mktemp("out") / "plain_dataset"
    return lx.export_session(plain_session, "local/plain", root, float_dtype="float64")


def _expected(episode):
    """What frame t of the export holds, per feature (the pairing of the module docstring)."""
    t = episode.steps
    done = episode["terminated"] | episode["truncated"]
    return {
        "action": episode["action"],
        "observation.state": episode["observation"][:t],
        "observation.qpos": episode["qpos"][:t],
        "observation.qvel": episode["qvel"][:t],
        "sensor_faults": episode["sensor_faults"],
        "next.operator_state": episode["operator_state"],
        "next.arm_targets": episode["arm_targets"],
        "next.reward": episode["reward"].reshape(t, 1),
        "next.terminated": episode["terminated"].reshape(t, 1),
        "next.truncated": episode["truncated"].reshape(t, 1),
        "next.done": done.reshape(t, 1),
    }


def _cast(value, dtype):
    return value.astype(dtype) if value.dtype.kind == "f" else value


def _check_dataset(root, session_dir, repo_id, float_dtype):
    session = load_session(session_dir)
    episodes = [load_episode(p) for p in episode_paths(session_dir)]
    ds = lx.read_back(root)
    assert ds.repo_id == repo_id
    assert ds.fps == session["fps"] == 50
    assert ds.meta.robot_type == "bimanual_panda"
    assert ds.meta.info["codebase_version"] == "v3.0"
    assert ds.num_episodes == len(episodes)
    assert len(ds) == ds.meta.total_frames == sum(e.steps for e in episodes)
    assert list(ds.meta.tasks.index) == [lx.TASK_DESCRIPTIONS["BoxPickPlace"]]

    names = {k: ft["names"] for k, ft in ds.features.items()}
    assert names["action"] == names["sensor_faults"] == session["action_names"]
    assert names["observation.state"] == session["observation_names"]
    assert names["next.operator_state"] == session["operator_state"]
    assert names["next.arm_targets"] == session["arm_targets"]
    assert len(names["observation.qpos"]) == episodes[0]["qpos"].shape[1]
    assert names["observation.qpos"][:2] == ["left/joint1", "left/joint2"]
    assert "box/qw" in names["observation.qpos"] and "box/wz" in names["observation.qvel"]
    assert ds.features["action"]["dtype"] == float_dtype
    assert ds.features["sensor_faults"]["dtype"] == "bool"

    metadata = lx.export_metadata(root)
    assert metadata["session"] == session
    index = 0
    for i, episode in enumerate(episodes):
        expected = _expected(episode)
        start, stop = lx.episode_frame_range(ds, i)
        assert (start, stop) == (index, index + episode.steps)

        # exactly as stored (float64 losslessly), through the Arrow table
        stored = lx.episode_arrays(ds, i)
        for key, value in expected.items():
            np.testing.assert_array_equal(stored[key], _cast(value, float_dtype), err_msg=key)
            assert stored[key].dtype == _cast(value, float_dtype).dtype, key
        np.testing.assert_array_equal(stored["frame_index"], np.arange(episode.steps))
        np.testing.assert_allclose(stored["timestamp"], np.arange(episode.steps) / ds.fps)

        # frame by frame through LeRobotDataset.__getitem__ (float32 whatever is stored)
        for t in range(episode.steps):
            item = ds[index + t]
            assert item["episode_index"].item() == i and item["frame_index"].item() == t
            assert item["task"] == lx.TASK_DESCRIPTIONS["BoxPickPlace"]
            for key, value in expected.items():
                got = item[key].numpy().reshape(value[t].shape)
                np.testing.assert_array_equal(got, _cast(value[t], np.float32), err_msg=key)
        index += episode.steps

        meta = metadata["episodes"][i]
        assert meta["episode_index"] == i and meta["source"] == episode.path.name
        assert meta["length"] == episode.steps
        for key in ("seed", "success", "failure", "metrics", "ended_by", "reward_terms"):
            assert meta[key] == episode.meta[key], key
        for key in ("observation", "qpos", "qvel"):
            np.testing.assert_array_equal(meta[f"final_{key}"], episode[key][-1])
    assert not (root / "images").exists()
    assert not [p for p in root.parent.iterdir() if ".export-" in p.name]
    return ds, episodes


def test_export_with_camera(camera_session, camera_export):
    ds, episodes = _check_dataset(camera_export, camera_session, "local/cam", "float32")
    assert ds.meta.video_keys == [VIDEO_KEY]
    assert ds.features[VIDEO_KEY]["shape"] == (HEIGHT, WIDTH, 3)
    assert ds[0][VIDEO_KEY].shape == (3, HEIGHT, WIDTH)
    assert [e.meta["seed"] for e in episodes] == [0, 1]

    # float32 parquet, the exact float64 actions beside it: the dataset replays bit for bit
    for i, episode in enumerate(episodes):
        np.testing.assert_array_equal(lx.exact_actions(camera_export, i), episode["action"])
        recorded, replayed = lx.replay_dataset_episode(camera_export, i)
        np.testing.assert_array_equal(replayed, recorded)

    for i, episode in enumerate(episodes):
        video = lx.episode_video(ds, i, VIDEO_KEY)
        assert video.shape == (episode.steps, HEIGHT, WIDTH, 3) and video.dtype == np.uint8
        error = np.abs(video.astype(float) - episode["frames"][: episode.steps])
        assert error.mean() < 8.0, error.mean()  # lossy AV1, but the same pictures

    import av

    path = camera_export / ds.meta.get_video_file_path(0, VIDEO_KEY)
    with av.open(str(path)) as container:
        decoded = sum(1 for _ in container.decode(video=0))
    assert decoded == sum(e.steps for e in episodes)  # one video frame per LeRobot frame

    # image statistics: from all exported frames, with no uint8 overflow in the std
    frames = np.concatenate([e["frames"][: e.steps] for e in episodes]).astype(np.float64)
    stats = ds.meta.stats[VIDEO_KEY]
    per_channel = frames.reshape(-1, 3) / 255.0
    np.testing.assert_allclose(stats["mean"].ravel(), per_channel.mean(0), rtol=1e-9)
    np.testing.assert_allclose(stats["std"].ravel(), per_channel.std(0), rtol=1e-9)
    assert (stats["std"] > 0.05).all()
    assert stats["count"].item() == len(frames)

    import pyarrow.parquet as pq

    table = pq.read_table(next((camera_export / "meta" / "episodes").glob("*/*.parquet")))
    for i, episode in enumerate(episodes):
        own = episode["frames"][: episode.steps].reshape(-1, 3) / 255.0
        std = np.asarray(table.column(f"stats/{VIDEO_KEY}/std")[i].as_py()).ravel()
        np.testing.assert_allclose(std, own.std(0), rtol=1e-9)


def test_export_without_camera_float64(plain_session, plain_export):
    ds, episodes = _check_dataset(plain_export, plain_session, "local/plain", "float64")
    assert ds.meta.video_keys == []
    assert [e.meta["ended_by"] for e in episodes] == ["truncated", "closed"]
    stored = lx.episode_arrays(ds, 0)
    assert stored["next.truncated"][-1, 0] and stored["next.done"][-1, 0]
    assert not stored["next.done"][:-1].any()

    # float64 is lossless: the dataset alone (actions, seed, env spec) replays bit-exactly
    for i in range(len(lx.export_metadata(plain_export)["episodes"])):
        recorded, replayed = lx.replay_dataset_episode(plain_export, i)
        np.testing.assert_array_equal(replayed, recorded)


def test_camera_names_become_feature_keys_lerobot_accepts():
    # MuJoCo names cameras of attached bodies with "/", LeRobot refuses "/" in feature names.
    assert lx.camera_key({"name": "right/hand_camera"}) == "observation.images.right_hand_camera"
    assert lx.camera_key({"name": CAMERA}) == VIDEO_KEY


def test_task_and_robot_fallbacks():
    assert lx.task_description("BoxPickPlace").startswith("BoxPickPlace: pick the box up")
    assert lx.task_description("SomethingNew") == "SomethingNew"
    assert set(lx.ROBOT_TYPES.values()) >= {
        "bimanual_panda",
        "bimanual_baxter",
        "dlr_justin",
        "legged_manipulators_a1_aliengo",
    }
    assert lx.ROBOT_TYPES["BinCarry"] == "dlr_justin"
    assert lx.ROBOT_TYPES["WhiteboardWipe"] == "bimanual_baxter"


def test_existing_output_refused_then_replaced(plain_session, plain_export, tmp_path):
    with pytest.raises(FileExistsError, match="overwrite=True"):
        lx.export_session(plain_session, "local/plain", plain_export)
    root = tmp_path / "again"
    lx.export_session(plain_session, "local/first", root, progress=False)
    lx.export_session(plain_session, "local/second", root, overwrite=True, progress=False)
    assert lx.export_metadata(root)["repo_id"] == "local/second"
    assert lx.read_back(root).repo_id == "local/second"

    other = tmp_path / "not_a_dataset"
    other.mkdir()
    (other / "notes.txt").write_text("keep me")
    with pytest.raises(FileExistsError, match="not a LeRobot dataset"):
        lx.export_session(plain_session, "local/x", other, overwrite=True)
    assert (other / "notes.txt").read_text() == "keep me"


def test_failed_export_leaves_nothing(plain_session, tmp_path, monkeypatch):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    root = tmp_path / "dataset"
    lx.export_session(plain_session, "local/old", root, progress=False)
    saved = LeRobotDataset.save_episode
    calls = []

    def failing(self, *args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise RuntimeError("disk full")
        return saved(self, *args, **kwargs)

    monkeypatch.setattr(LeRobotDataset, "save_episode", failing)
    with pytest.raises(RuntimeError, match="disk full"):
        lx.export_session(plain_session, "local/new", root, overwrite=True, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dataset"]  # no staging left
    assert lx.export_metadata(root)["repo_id"] == "local/old"  # the old dataset is intact


def test_empty_session_refused(tmp_path):
    directory = _record(tmp_path / "empty", [])
    with pytest.raises(ValueError, match="no finished episode"):
        lx.export_session(directory, "local/empty", tmp_path / "out")
    assert not (tmp_path / "out").exists()
    with pytest.raises(FileNotFoundError, match="not a recorded session"):
        lx.export_session(tmp_path / "nowhere", "local/none", tmp_path / "out")


def test_read_back_needs_a_complete_local_dataset(tmp_path):
    with pytest.raises(FileNotFoundError, match="not a complete LeRobot dataset"):
        lx.read_back(tmp_path, "local/none")


def test_missing_extra_names_it(plain_session, tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "lerobot.datasets.lerobot_dataset", None)
    with pytest.raises(ImportError, match=r"install bimanual_gym\[lerobot\]"):
        lx.export_session(plain_session, "local/x", tmp_path / "out")
    with pytest.raises(ImportError, match=r"install bimanual_gym\[lerobot\]"):
        lx.read_back(tmp_path)


def test_metadata_file_is_json(plain_export):
    data = json.loads((plain_export / lx.METADATA_FILE).read_text())
    assert data["frame_pairing"] == lx.FRAME_PAIRING
    assert data["float_dtype"] == "float64"


def test_whiteboard_session_exports_and_replays(tmp_path):
    """The haptic-device tasks go through the same export: device channels, decoded device
    commands and PID references as named features, bit-exact replay from the dataset."""
    from bimanual_gym.policies.haptic_operator import HapticOperator, HapticOperatorParams
    from bimanual_gym.wrappers import HapticAssistance

    env = SessionRecorder(
        HapticAssistance(gym.make("bimanual_gym/WhiteboardWipe-v0")), tmp_path / "s"
    )
    obs, _ = env.reset(seed=4)
    op = HapticOperator(HapticOperatorParams(seed=4))
    op.reset(env)
    for _ in range(60):
        obs, *_ = env.step(op.act(obs))
    env.close()
    root = lx.export_session(tmp_path / "s", "local/wipe", tmp_path / "ds", float_dtype="float64")
    ds = lx.read_back(root, "local/wipe")
    names = ds.meta.features["action"]["names"]
    assert names[0] == "falcon/pos/x" and "omni/button/deadman" in names
    assert "right/q/s0" in ds.meta.features["next.arm_targets"]["names"]
    assert "left/pos_cmd/x" in ds.meta.features["next.operator_state"]["names"]
    recorded, replayed = lx.replay_dataset_episode(root, 0)
    np.testing.assert_array_equal(replayed, recorded)
