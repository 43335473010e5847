"""Export a recorded session to a LeRobot v3.0 dataset, through lerobot's own ``LeRobotDataset``.

Needs the ``lerobot`` extra (lerobot 0.4.4, the release for Python 3.11; it brings torch):
``pip install bimanual_gym[lerobot]``. Everything is local: a dataset folder ``root``, no hub.

One LeRobot frame per env step. A session episode has T steps; its per-state arrays
(``observation``, ``qpos``, ``qvel``, ``frames``) have T+1 rows (row 0 = after ``reset``), its
per-step arrays (``action``, ``reward``, ...) T rows. LeRobot pairs the observation a policy saw
with the action it took, so frame t (t = 0 .. T-1) holds

    observation.state          observation[t]       what the env returned before action t
    observation.qpos / .qvel   qpos[t] / qvel[t]    the full MuJoCo state at that moment
    observation.images.<cam>   frames[t]            the camera at that moment (video)
    action                     action[t]            the operator channels, raw, as they arrived
    sensor_faults              sensor_faults[t]     True where a channel of action[t] was a dropout
    next.operator_state        operator_state[t]    decoded from action[t] (per arm: hand pose, s_a,
                                                    gesture)
    next.arm_targets           arm_targets[t]       robot targets after every autonomy layer for
                                                    action[t] (pos, quat wxyz, K row-major)
    next.reward                reward[t]
    next.terminated / .truncated / .done            gymnasium's flags of step t (done = either)

The decoded operator state and the arm targets are results of action t, not something seen
before it: they carry the ``next.`` prefix (LeRobot's convention for step results) so that a
policy that takes every ``observation.*`` feature as input does not read its own label. The
last state row (index T, after the final step) has no action to pair with; it is kept, with
everything LeRobot has no place for, in ``meta/bimanual_gym.json`` (see below).

Floating-point features are float32 by default (LeRobot's convention, and what
``LeRobotDataset.__getitem__`` returns whatever is stored: it rebuilds tensors with
``torch.tensor``). ``float_dtype="float64"`` stores the session's float64 values losslessly in
the parquet files; read them back exactly with :func:`episode_arrays`. A float32 export keeps
the exact float64 operator channels beside LeRobot's files, in ``meta/bimanual_gym_actions.npz``
(one array per episode, ``episode_000000``, ...), so that a replay from the dataset alone
(:func:`replay_dataset_episode`) is bit for bit either way; LeRobot's tools ignore the file.

Camera names become feature keys with ``/`` replaced by ``_`` (LeRobot refuses ``/`` in
feature names): MuJoCo's ``right/hand_camera`` is ``observation.images.right_hand_camera``.

``meta/bimanual_gym.json`` (lerobot 0.4.4 has no public way to add fields to its episode
metadata) holds the source session's ``session.json``, the frame pairing, and per episode: the
seed, success, failure, metrics, reward terms, how it ended, and the final state row
(``final_observation``, ``final_qpos``, ``final_qvel``). :func:`export_metadata` reads it.

Quirks of lerobot 0.4.4 this module works around:

* ``finalize()`` must be called or the parquet files have no footer: it is, also on failure.
* ``clear_episode_buffer()`` removes only image features' staged PNGs, not video ones: the
  export is built in a temporary folder next to ``root`` and moved into place only when
  complete, so a failure leaves nothing behind (and ``overwrite=True`` replaces the old
  dataset only then).
* ``batch_encoding_size > 1`` loses videos: every episode is encoded when saved (size 1).
* Image statistics are computed on uint8 pixels, whose squares overflow: the videos' std comes
  out as 0. The exporter recomputes the image statistics from all frames of each episode
  (float64) and writes them into ``meta/stats.json`` and the per-episode statistics.
* torchcodec, lerobot's default video decoder, needs system FFmpeg libraries: reading here
  uses ``video_backend="pyav"``.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import warnings
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym._extras import progress_bar
from bimanual_gym.demos.recording import (
    Episode,
    episode_paths,
    load_episode,
    load_session,
    make_from_spec_dict,
)
from bimanual_gym.envs.registry import ROBOT_TYPES, TASK_DESCRIPTIONS

EXTRA = "lerobot"
METADATA_FILE = "meta/bimanual_gym.json"
ACTIONS_FILE = "meta/bimanual_gym_actions.npz"  # exact float64 actions of a float32 export
VIDEO_BACKEND = "pyav"

# One sentence per task (LeRobot's task strings: language-conditioned policies read them) and
# LeRobot's robot_type per task: each task family declares both (bimanual_gym.envs.registry).
DEFAULT_ROBOT_TYPE = "bimanual_panda"

FRAME_PAIRING = (
    "frame t pairs observation/qpos/qvel/frames row t (row 0 = after reset) with action row t; "
    "next.* are the results of step t; the final state row T is in episodes[i].final_*"
)

__all__ = [
    "METADATA_FILE",
    "ROBOT_TYPES",
    "TASK_DESCRIPTIONS",
    "DatasetExistsError",
    "camera_key",
    "dataset_features",
    "episode_arrays",
    "episode_frame_range",
    "episode_video",
    "export_metadata",
    "export_session",
    "read_back",
    "task_description",
]


def _lerobot_dataset_class():
    """lerobot's ``LeRobotDataset``, or an ImportError naming the extra to install."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as error:
        raise ImportError(
            f"LeRobot export needs lerobot 0.4.4: install bimanual_gym[{EXTRA}] ({error})"
        ) from error
    return LeRobotDataset


def task_description(task_name: str) -> str:
    """The LeRobot task string of a task: its sentence, or the bare name for an unknown task."""
    return TASK_DESCRIPTIONS.get(task_name, task_name)


def _joint_state_names(env) -> tuple[list[str], list[str]]:
    """Names of qpos and qvel entries from the MuJoCo model's joints (free/ball per component)."""
    import mujoco

    model = env.unwrapped.model
    qpos = [f"qpos/{i}" for i in range(model.nq)]
    qvel = [f"qvel/{i}" for i in range(model.nv)]
    parts = {
        int(mujoco.mjtJoint.mjJNT_FREE): (
            ("x", "y", "z", "qw", "qx", "qy", "qz"),
            ("vx", "vy", "vz", "wx", "wy", "wz"),
        ),
        int(mujoco.mjtJoint.mjJNT_BALL): (("qw", "qx", "qy", "qz"), ("wx", "wy", "wz")),
    }
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        pos_parts, vel_parts = parts.get(int(model.jnt_type[j]), ((None,), (None,)))
        for names, parts_, start in (
            (qpos, pos_parts, model.jnt_qposadr[j]),
            (qvel, vel_parts, model.jnt_dofadr[j]),
        ):
            for k, part in enumerate(parts_):
                names[start + k] = name if part is None else f"{name}/{part}"
    return qpos, qvel


def _state_names(session: dict[str, Any], nq: int, nv: int) -> tuple[list[str], list[str]]:
    """qpos/qvel names of the recorded env, or plain indices where it can't be rebuilt."""
    fallback = [f"qpos/{i}" for i in range(nq)], [f"qvel/{i}" for i in range(nv)]
    try:
        env = make_from_spec_dict(session["env"])
    except Exception:  # an env that changed since recording: the indices still hold
        return fallback
    try:
        names = _joint_state_names(env)
    finally:
        env.close()
    return names if (len(names[0]), len(names[1])) == (nq, nv) else fallback


def dataset_features(
    session: dict[str, Any],
    qpos_names: list[str],
    qvel_names: list[str],
    float_dtype: str = "float32",
) -> dict[str, dict[str, Any]]:
    """LeRobot feature specs (dtype, shape, names) of a session's export (module docstring)."""

    def vector(names: Iterable[str], dtype: str = float_dtype) -> dict[str, Any]:
        names = list(names)
        return {"dtype": dtype, "shape": (len(names),), "names": names}

    features = {
        "action": vector(session["action_names"]),
        "observation.state": vector(session["observation_names"]),
        "observation.qpos": vector(qpos_names),
        "observation.qvel": vector(qvel_names),
        "sensor_faults": vector(session["action_names"], "bool"),
        "next.operator_state": vector(session["operator_state"]),
        "next.arm_targets": vector(session["arm_targets"]),
        "next.reward": {"dtype": float_dtype, "shape": (1,), "names": None},
        "next.terminated": {"dtype": "bool", "shape": (1,), "names": None},
        "next.truncated": {"dtype": "bool", "shape": (1,), "names": None},
        "next.done": {"dtype": "bool", "shape": (1,), "names": None},
    }
    camera = session.get("camera")
    if camera is not None:
        features[camera_key(camera)] = {
            "dtype": "video",
            "shape": (camera["height"], camera["width"], 3),
            "names": ["height", "width", "channels"],
        }
    return features


def camera_key(camera: dict[str, Any]) -> str:
    """The feature key of a recorded camera (LeRobot refuses "/" in feature names)."""
    return f"observation.images.{camera['name'].replace('/', '_')}"


def _frames_of(episode: Episode, features: dict[str, dict[str, Any]]) -> dict[str, np.ndarray]:
    """The episode's arrays per LeRobot feature, one row per frame (module docstring)."""
    t = episode.steps
    terminated = episode["terminated"].astype(bool)
    truncated = episode["truncated"].astype(bool)
    source = {
        "action": episode["action"],
        "observation.state": episode["observation"][:t],
        "observation.qpos": episode["qpos"][:t],
        "observation.qvel": episode["qvel"][:t],
        "sensor_faults": episode["sensor_faults"],
        "next.operator_state": episode["operator_state"],
        "next.arm_targets": episode["arm_targets"],
        "next.reward": episode["reward"].reshape(t, 1),
        "next.terminated": terminated.reshape(t, 1),
        "next.truncated": truncated.reshape(t, 1),
        "next.done": (terminated | truncated).reshape(t, 1),
    }
    out = {}
    for key, spec in features.items():
        if spec["dtype"] == "video":
            out[key] = episode["frames"][:t]
            continue
        value = np.ascontiguousarray(source[key], dtype=spec["dtype"])
        if value.shape != (t, *spec["shape"]):
            raise ValueError(
                f"{episode.path.name}: {key} has shape {value.shape}, "
                f"the session says {(t, *spec['shape'])}"
            )
        out[key] = value
    return out


def _image_stats(frames: np.ndarray) -> dict[str, np.ndarray]:
    """Per-channel statistics of (T, H, W, 3) uint8 frames, in LeRobot's layout: (3, 1, 1), 0..1."""
    from lerobot.datasets.compute_stats import get_feature_stats

    chw = frames.transpose(0, 3, 1, 2).astype(np.float64)  # float: no uint8 overflow in x**2
    stats = get_feature_stats(chw, axis=(0, 2, 3), keepdims=True)
    return {k: v if k == "count" else np.squeeze(v / 255.0, axis=0) for k, v in stats.items()}


def _fix_image_stats(root: Path, per_episode: dict[str, list[dict[str, np.ndarray]]]) -> None:
    """Replace lerobot's overflowed image statistics, per episode and in ``meta/stats.json``."""
    import pyarrow as pa
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.utils import load_stats, write_stats

    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        table = pq.read_table(path)
        rows = table.column("episode_index").to_pylist()
        for key, episodes in per_episode.items():
            for stat in episodes[0]:
                name = f"stats/{key}/{stat}"
                column = table.schema.field(name)
                values = pa.array([episodes[i][stat].tolist() for i in rows], type=column.type)
                table = table.set_column(table.schema.get_field_index(name), column, values)
        pq.write_table(table, path, compression="snappy")

    stats = load_stats(root)
    for key, episodes in per_episode.items():
        stats[key] = aggregate_stats([{key: s} for s in episodes])[key]
    write_stats(stats, root)


class DatasetExistsError(FileExistsError):
    """The export's ``root`` exists and ``overwrite`` was not given (the CLI names its flag)."""

    def __init__(self, root: Path) -> None:
        super().__init__(f"{root} already exists: pass overwrite=True to replace it")
        self.root = root


def _refuse_existing(root: Path, overwrite: bool) -> None:
    if not root.exists():
        return
    if not overwrite:
        raise DatasetExistsError(root)
    empty_folder = root.is_dir() and not any(root.iterdir())
    if not (empty_folder or (root / "meta" / "info.json").is_file()):
        raise FileExistsError(f"{root} exists and is not a LeRobot dataset: not replacing it")


def export_session(
    session_dir: str | os.PathLike,
    repo_id: str,
    root: str | os.PathLike,
    overwrite: bool = False,
    progress: bool = True,
    *,
    float_dtype: str = "float32",
    robot_type: str | None = None,
    task: str | None = None,
    vcodec: str = "libsvtav1",
) -> Path:
    """Write the session's finished episodes as the LeRobot dataset ``repo_id`` in ``root``.

    ``root`` is the dataset folder itself (LeRobot's ``root``). It must not exist unless
    ``overwrite`` (then an existing LeRobot dataset there is replaced once the new one is
    complete). fps is the operator rate of the session; ``task`` and ``robot_type`` default to
    :data:`TASK_DESCRIPTIONS` and :data:`ROBOT_TYPES` of the session's task. ``vcodec`` is
    lerobot's video codec (``"libsvtav1"``, ``"h264"``, ...). Returns ``root``.
    """
    dataset_class = _lerobot_dataset_class()
    if float_dtype not in ("float32", "float64"):
        raise ValueError(f"float_dtype must be 'float32' or 'float64', not {float_dtype!r}")
    session_dir, root = Path(session_dir), Path(root)
    session = load_session(session_dir)
    paths = episode_paths(session_dir)
    if not paths:
        raise ValueError(f"{session_dir} holds no finished episode: nothing to export")
    _refuse_existing(root, overwrite)

    first = load_episode(paths[0])
    qpos_names, qvel_names = _state_names(session, first["qpos"].shape[1], first["qvel"].shape[1])
    features = dataset_features(session, qpos_names, qvel_names, float_dtype)
    video_keys = [k for k, v in features.items() if v["dtype"] == "video"]
    task_string = task or task_description(session["task"])

    root.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{root.name}.export-", dir=root.parent))
    build = staging / root.name
    bar = _progress_bar(sum(_steps(p) for p in paths), progress, f"export {root.name}")
    try:
        dataset = dataset_class.create(
            repo_id,
            fps=int(session["fps"]),
            features=features,
            root=build,
            robot_type=robot_type or ROBOT_TYPES.get(session["task"], DEFAULT_ROBOT_TYPE),
            use_videos=bool(video_keys),
            video_backend=VIDEO_BACKEND,
            batch_encoding_size=1,
            vcodec=vcodec,
        )
        episodes_meta, image_stats = [], {key: [] for key in video_keys}
        try:
            for index, path in enumerate(paths):
                episode = first if index == 0 else load_episode(path)
                frames = _frames_of(episode, features)
                for t in range(episode.steps):
                    dataset.add_frame({k: v[t] for k, v in frames.items()} | {"task": task_string})
                    bar.update(1)
                with _quiet_lerobot():
                    dataset.save_episode()
                for key in video_keys:
                    image_stats[key].append(_image_stats(frames[key]))
                episodes_meta.append(_episode_metadata(index, episode))
        finally:
            dataset.finalize()
        if video_keys:
            _fix_image_stats(build, image_stats)
        shutil.rmtree(build / "images", ignore_errors=True)  # staged PNGs (all encoded by now)
        metadata = {
            "exporter": __name__,
            "repo_id": repo_id,
            "source_session": str(session_dir.resolve()),
            "frame_pairing": FRAME_PAIRING,
            "float_dtype": float_dtype,
            "session": session,
            "episodes": episodes_meta,
        }
        (build / METADATA_FILE).write_text(json.dumps(metadata, indent=1))
        if float_dtype != "float64":
            np.savez_compressed(
                build / ACTIONS_FILE,
                **{_episode_key(i): load_episode(path)["action"] for i, path in enumerate(paths)},
            )
        if root.exists():
            os.replace(root, staging / "replaced")
        os.replace(build, root)
    finally:
        bar.close()
        shutil.rmtree(staging, ignore_errors=True)
    return root


@contextlib.contextmanager
def _quiet_lerobot():
    """Silence what lerobot's saving prints per episode: ``datasets``' bars, SVT-AV1's banner."""
    import datasets

    bars = datasets.is_progress_bar_enabled()
    svt_log = os.environ.get("SVT_LOG")
    datasets.disable_progress_bars()
    if svt_log is None:
        os.environ["SVT_LOG"] = "1"  # SVT-AV1: errors only (it prints ~25 info lines per video)
    try:
        with warnings.catch_warnings():
            # lerobot's quantile histograms of the bool features
            warnings.filterwarnings("ignore", "Converting input from bool", RuntimeWarning)
            # datasets' float() of each (1,) value of a shape-(1,) feature (lerobot's layout)
            warnings.filterwarnings(
                "ignore", "Conversion of an array with ndim", DeprecationWarning
            )
            yield
    finally:
        if bars:
            datasets.enable_progress_bars()
        if svt_log is None:
            os.environ.pop("SVT_LOG", None)


def _steps(path: Path) -> int:
    with np.load(path, allow_pickle=False) as data:
        return len(data["action"])


def _episode_metadata(index: int, episode: Episode) -> dict[str, Any]:
    return {
        "episode_index": index,
        "source": episode.path.name,
        "length": episode.steps,
        **{k: v for k, v in episode.meta.items() if k != "steps"},
        "final_observation": episode["observation"][-1].tolist(),
        "final_qpos": episode["qpos"][-1].tolist(),
        "final_qvel": episode["qvel"][-1].tolist(),
    }


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, enabled: bool, description: str):
    return progress_bar(total, description, "frame", enabled) or _NoBar()


def _episode_key(index: int) -> str:
    return f"episode_{index:06d}"


def exact_actions(root: str | os.PathLike, episode_index: int) -> np.ndarray | None:
    """The float64 operator channels of an episode of a float32 export (``ACTIONS_FILE``);
    None when the dataset has no such file (a float64 export, or one edited by other tools)."""
    path = Path(root) / ACTIONS_FILE
    if not path.exists():
        return None
    with np.load(path) as actions:
        key = _episode_key(episode_index)
        return actions[key] if key in actions.files else None


def export_metadata(root: str | os.PathLike) -> dict[str, Any]:
    """What the export keeps beside LeRobot's files: ``meta/bimanual_gym.json`` (module doc)."""
    path = Path(root) / METADATA_FILE
    if not path.exists():
        raise FileNotFoundError(f"{root} is not a bimanual_gym LeRobot export (no {METADATA_FILE})")
    return json.loads(path.read_text())


def read_back(root: str | os.PathLike, repo_id: str | None = None, **kwargs: Any):
    """Open an exported dataset offline with lerobot (``LeRobotDataset``, pyav video decoding).

    ``repo_id`` defaults to the one it was exported as; ``kwargs`` go to ``LeRobotDataset``.
    """
    dataset_class = _lerobot_dataset_class()
    root = Path(root)
    # lerobot falls back to downloading from the hub whatever it cannot load from root
    for pattern in ("meta/info.json", "meta/episodes/*/*.parquet", "data/*/*.parquet"):
        if not any(root.glob(pattern)):
            raise FileNotFoundError(f"{root} is not a complete LeRobot dataset (no {pattern})")
    if repo_id is None:
        repo_id = export_metadata(root)["repo_id"]
    kwargs.setdefault("video_backend", VIDEO_BACKEND)
    return dataset_class(repo_id, root=root, **kwargs)


def episode_frame_range(dataset, episode_index: int) -> tuple[int, int]:
    """The dataset indices [from, to) of an episode's frames (lerobot's episode metadata)."""
    episode = dataset.meta.episodes[episode_index]
    return int(episode["dataset_from_index"]), int(episode["dataset_to_index"])


def episode_arrays(dataset, episode_index: int) -> dict[str, np.ndarray]:
    """The non-video features of one episode of a read-back dataset, exactly as stored.

    Read from the Arrow table: ``datasets``' numpy and torch formats (and so
    ``LeRobotDataset.__getitem__``) turn float64 into float32. Vectors come as (T, n), lerobot's
    own columns (``timestamp``, ``index``, ...) as (T,).
    """
    import pyarrow as pa
    from lerobot.datasets.utils import DEFAULT_FEATURES

    start, stop = episode_frame_range(dataset, episode_index)
    table = dataset.hf_dataset.with_format("arrow")
    rows = np.flatnonzero(table["index"].to_numpy() == start)  # relative row: episodes= subsets
    if len(rows) != 1:
        raise ValueError(f"episode {episode_index} is not in the loaded part of the dataset")
    data = table[int(rows[0]) : int(rows[0]) + stop - start]
    out = {}
    for key in data.column_names:
        column = data.column(key).combine_chunks()
        if pa.types.is_fixed_size_list(column.type):
            flat = column.flatten().to_numpy(zero_copy_only=False)
            out[key] = flat.reshape(len(column), column.type.list_size)
        else:
            value = column.to_numpy(zero_copy_only=False)
            out[key] = value if key in DEFAULT_FEATURES else value.reshape(-1, 1)
    return out


def episode_video(dataset, episode_index: int, key: str) -> np.ndarray:
    """Decode one episode of a video feature: (T, H, W, 3) uint8, with pyav."""
    from lerobot.datasets.video_utils import decode_video_frames

    start, stop = episode_frame_range(dataset, episode_index)
    episode = dataset.meta.episodes[episode_index]
    offset = float(episode[f"videos/{key}/from_timestamp"])
    timestamps = [offset + i / dataset.fps for i in range(stop - start)]
    path = dataset.root / dataset.meta.get_video_file_path(episode_index, key)
    with warnings.catch_warnings():  # torchvision's notice that its pyav reader is deprecated
        warnings.filterwarnings("ignore", "The video decoding and encoding", UserWarning)
        frames = decode_video_frames(path, timestamps, dataset.tolerance_s, VIDEO_BACKEND)
    return (frames.numpy() * 255.0).round().astype(np.uint8).transpose(0, 2, 3, 1)


def replay_dataset_episode(
    root: str | os.PathLike, episode_index: int
) -> tuple[np.ndarray, np.ndarray]:
    """Re-run one exported episode from the dataset alone (its actions, seed and env spec).

    Returns (stored qpos, replayed qpos), both (T + 1, nq): the rows before every action (the
    replayed ones rounded to the dataset's float precision, as the stored ones were) and the
    state after the last. Equal bit for bit: the actions are the float64 ones (the parquet's of
    a float64 export, :data:`ACTIONS_FILE` of a float32 one, used only where it rounds to the
    parquet's); without them (a float32 dataset edited by other tools) the float32 channels are
    rounded and the replay only stays close.
    """
    from bimanual_gym.demos.recording import make_from_spec_dict

    metadata = export_metadata(root)
    meta = metadata["episodes"][episode_index]
    dataset = read_back(root)
    stored = episode_arrays(dataset, episode_index)
    env = make_from_spec_dict(metadata["session"]["env"])
    env.reset(seed=meta["seed"])
    replayed = [env.unwrapped.data.qpos.copy()]
    actions = exact_actions(root, episode_index)
    rounded = stored["action"]
    if actions is None or not np.array_equal(actions.astype(rounded.dtype), rounded):
        # No exact actions, or ones that are not this dataset's (edited by other tools).
        actions = rounded.astype(np.float64)
    for action in actions:
        env.step(action)
        replayed.append(env.unwrapped.data.qpos.copy())
    env.close()
    qpos = stored["observation.qpos"]
    recorded = np.vstack([qpos, np.asarray(meta["final_qpos"])[None]])
    replayed = np.asarray(replayed)
    # The stored rows at the dataset's precision (float32 rounds them), the final one in full.
    replayed[:-1] = replayed[:-1].astype(qpos.dtype)
    return recorded, replayed
