"""Looking at recordings: a session folder or an exported LeRobot dataset, as text, figures and
a Rerun recording (``bimanual-gym inspect``).

:func:`open_recording` reads either kind into one shape: the session's ``session.json`` (for a
dataset, the copy its export kept in ``meta/bimanual_gym.json``), each episode's metadata and,
on demand, its per-step arrays (:meth:`Recording.episode`). Row t of every array is frame t:
the observation before action t, action t, the operator state and references decoded from it,
reward t, camera frame t (the dataset's frame pairing, ``lerobot_export``), at time t·dt.

:func:`episode_figure` draws one episode as a PNG, panels over a shared time axis: the
operator's channels (EMG envelopes per armband, averaged over its 8 electrodes; the haptic
devices' positions and joints), stiffness (000's s_a and the translational stiffness the
controller was given), gestures, modes and device buttons, contact forces, the task's state and
the reward; the episode's final metrics are printed under it.

:func:`write_rerun` writes an ``.rrd`` file for the Rerun viewer (``rerun FILE.rrd``; what
LeRobot's own dataset viewer is built on): one Rerun recording per episode, every channel
group as a time series, the camera as images, the end effectors' and their references' paths
in 3-D, on one ``time`` timeline (seconds into the episode) and a ``frame`` sequence.
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.demos.recording import episode_paths, load_episode, load_session

ARRAYS = ("action", "observation", "operator_state", "arm_targets", "reward")
# The dataset's feature of each recorded array (lerobot_export's module docstring).
DATASET_KEYS = {
    "action": "action",
    "observation": "observation.state",
    "operator_state": "next.operator_state",
    "arm_targets": "next.arm_targets",
    "reward": "next.reward",
}


@dataclass(frozen=True)
class Recording:
    """A session folder or an exported dataset (module docstring)."""

    path: Path
    kind: str  # "session" or "lerobot"
    session: dict[str, Any]
    episodes_meta: tuple[dict[str, Any], ...]

    def __post_init__(self) -> None:
        if self.kind not in ("session", "lerobot"):
            raise ValueError(f"kind must be 'session' or 'lerobot', not {self.kind!r}")

    @property
    def dt(self) -> float:
        return 1.0 / float(self.session["fps"])

    @property
    def names(self) -> dict[str, tuple[str, ...]]:
        """Channel names of each array in :data:`ARRAYS` (reward: one column)."""
        s = self.session
        return {
            "action": tuple(s["action_names"]),
            "observation": tuple(s["observation_names"]),
            "operator_state": tuple(s["operator_state"]),
            "arm_targets": tuple(s["arm_targets"]),
            "reward": ("reward",),
        }

    @cached_property
    def _dataset(self):
        from bimanual_gym.demos import lerobot_export

        return lerobot_export.read_back(self.path)

    def episode(self, index: int, frames: bool = True) -> dict[str, np.ndarray]:
        """Episode ``index``'s arrays, T rows each (module docstring); ``frames`` (T, H, W, 3)
        uint8 when a camera was recorded and ``frames`` is asked for."""
        if not 0 <= index < len(self.episodes_meta):
            raise ValueError(f"episode {index} not in {self.path} (0..{len(self) - 1})")
        if self.kind == "session":
            episode = load_episode(episode_paths(self.path)[index])
            steps = episode.steps
            out = {k: np.asarray(episode[k][:steps], dtype=float) for k in ARRAYS}
            if frames and "frames" in episode.arrays:
                out["frames"] = episode["frames"][:steps]
        else:
            from bimanual_gym.demos import lerobot_export

            stored = lerobot_export.episode_arrays(self._dataset, index)
            out = {k: np.asarray(stored[DATASET_KEYS[k]], dtype=float) for k in ARRAYS}
            exact = lerobot_export.exact_actions(
                self.path, index
            )  # float64 beside a float32 export
            if exact is not None and np.array_equal(
                exact.astype(stored["action"].dtype), stored["action"]
            ):
                out["action"] = exact
            camera = self.session.get("camera")
            if frames and camera:
                key = lerobot_export.camera_key(camera)
                out["frames"] = lerobot_export.episode_video(self._dataset, index, key)
        out["reward"] = out["reward"].reshape(-1)
        return out

    def __len__(self) -> int:
        return len(self.episodes_meta)


def open_recording(path: str | os.PathLike) -> Recording:
    """A session folder (``session.json``) or a dataset exported by ``lerobot_export``."""
    path = Path(path)
    from bimanual_gym.demos.lerobot_export import METADATA_FILE

    if (path / METADATA_FILE).is_file():
        metadata = json.loads((path / METADATA_FILE).read_text())
        episodes = tuple(
            {**e, "steps": e.get("length", e.get("steps"))} for e in metadata["episodes"]
        )
        return Recording(path, "lerobot", metadata["session"], episodes)
    session = load_session(path)  # names what is missing
    episodes = tuple(load_episode(p).meta for p in episode_paths(path))
    return Recording(path, "session", session, episodes)


def summary(recording: Recording) -> str:
    """What ``bimanual-gym inspect`` prints."""
    s, episodes = recording.session, recording.episodes_meta
    frames = sum(int(e["steps"]) for e in episodes)
    successes = sum(bool(e["success"]) for e in episodes)
    kind = "session" if recording.kind == "session" else "LeRobot dataset"
    lines = [
        f"{kind:<9} {recording.path}",
        f"env       {s['env']['id']}  wrappers: "
        f"{[w['name'] for w in s['env']['wrappers']] or 'none'}",
        f"fps       {s['fps']}  camera: {s['camera'] or 'none'}",
        f"channels  {len(s['action_names'])} action, {len(s['observation_names'])} observation",
        f"episodes  {len(episodes)}, {frames} frames, success rate "
        f"{successes}/{len(episodes) or 1}",
    ]
    for i, e in enumerate(episodes):
        outcome = "success" if e["success"] else e["failure"] or "not completed"
        lines.append(
            f"  episode {i}: seed {e['seed']}, {e['steps']} steps, {outcome}, "
            f"ended by {e['ended_by']}"
        )
    return "\n".join(lines)


# -- channel groups ------------------------------------------------------------------------
def groups(names: Sequence[str]) -> dict[str, list[int]]:
    """Columns by name without its last component (``left/forearm_emg/3`` ->
    ``left/forearm_emg``), in order: the unit a time series or a 3-D point is made of."""
    out: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        out.setdefault(name.rpartition("/")[0] or name, []).append(i)
    return out


@dataclass(frozen=True)
class Line:
    """One curve of a figure panel: ``label``, values (T,), drawn as steps when discrete."""

    label: str
    values: np.ndarray
    steps: bool = False


def _columns(names: Sequence[str], wanted) -> list[int]:
    return [i for i, n in enumerate(names) if wanted(n)]


def panels(recording: Recording, arrays: dict[str, np.ndarray]) -> list[tuple[str, list[Line]]]:
    """The figure's panels (title, curves) that this recording's channels fill."""
    names = recording.names
    act, obs = arrays["action"], arrays["observation"]
    out: list[tuple[str, list[Line]]] = []

    operator = []
    for group, cols in groups(names["action"]).items():
        if "imu" in group or "button" in group:
            continue
        if "emg" in group:  # 8 electrodes per armband: their mean envelope
            operator.append(Line(f"{group} (mean of {len(cols)})", act[:, cols].mean(axis=1)))
        else:
            operator += [Line(names["action"][c], act[:, c]) for c in cols]
    out.append(("operator channels", operator))

    stiffness = [
        Line(names["operator_state"][c], arrays["operator_state"][:, c])
        for c in _columns(names["operator_state"], lambda n: n.endswith("stiffness_index"))
    ]
    for side in ("left", "right"):
        diag = [
            names["arm_targets"].index(f"{side}/K/{k}{k}")
            for k in range(3)
            if f"{side}/K/{k}{k}" in names["arm_targets"]
        ]
        if diag:
            k_t = arrays["arm_targets"][:, diag].mean(axis=1) / 1000.0
            stiffness.append(Line(f"{side} K translational mean [kN/m]", k_t))
    out.append(("stiffness (s_a; K given to the controller)", stiffness))

    def discrete(n: str) -> bool:
        return n.rpartition("/")[2] in ("gesture", "mode", "engaged", "locked_axis")

    discrete_lines = [
        Line(names["operator_state"][c], arrays["operator_state"][:, c], steps=True)
        for c in _columns(names["operator_state"], discrete)
    ] + [
        Line(names["action"][c], act[:, c], steps=True)
        for c in _columns(names["action"], lambda n: "/button/" in n)
    ]
    out.append(("gestures, modes, device buttons", discrete_lines))

    forces = [
        Line(names["observation"][c], obs[:, c])
        for c in _columns(
            names["observation"], lambda n: n.endswith("normal_force") or n == "eraser/force/z"
        )
    ]
    for group, cols in groups(names["observation"]).items():
        if group.endswith("ft_force") and len(cols) == 3:
            forces.append(Line(f"|{group}| [N]", np.linalg.norm(obs[:, cols], axis=1)))
    out.append(("contact forces [N]", forces))

    def task_channel(n: str) -> bool:
        head = n.split("/")[0]
        skip = ("quat", "linvel", "angvel")
        return head not in ("left", "right", "operator", "haptic") and not any(s in n for s in skip)

    task = [
        Line(names["observation"][c], obs[:, c])
        for c in _columns(names["observation"], task_channel)
    ]
    out.append(("the task's state", task))
    cumulative = np.cumsum(arrays["reward"]) / 10.0
    out.append(("reward", [Line("reward", arrays["reward"]), Line("sum / 10", cumulative)]))
    return [(title, lines) for title, lines in out if lines]


def _metrics_text(meta: dict[str, Any]) -> str:
    parts = [f"success {bool(meta['success'])}"]
    if meta.get("failure"):
        parts.append(f"failure {meta['failure']}")
    for key, value in (meta.get("metrics") or {}).items():
        if key == "success":
            continue
        if isinstance(value, bool) or value is None:
            parts.append(f"{key} {value}")
        elif isinstance(value, int | float):
            parts.append(f"{key} {value:.3g}")
    return ",  ".join(parts)


def episode_figure(recording: Recording, index: int, path: str | os.PathLike) -> Path:
    """Write episode ``index`` as a PNG (module docstring); returns its path."""
    require("matplotlib", "viz")
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    arrays = recording.episode(index, frames=False)
    rows = panels(recording, arrays)
    t = np.arange(len(arrays["action"])) * recording.dt
    fig, axes = plt.subplots(
        len(rows), 1, sharex=True, figsize=(11, 2.2 * len(rows) + 1.0), squeeze=False
    )
    for ax, (title, lines) in zip(axes[:, 0], rows, strict=True):
        for line in lines:
            if line.steps:
                ax.step(t, line.values, where="post", label=line.label, lw=1.0)
            else:
                ax.plot(t, line.values, label=line.label, lw=1.0)
        ax.set_title(title, loc="left", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(
            fontsize=6 if len(lines) <= 12 else 5,
            ncol=1 if len(lines) <= 12 else 2,
            loc="upper left",
            bbox_to_anchor=(1.0, 1.0),
        )
    axes[-1, 0].set_xlabel("time [s]")
    meta = recording.episodes_meta[index]
    fig.suptitle(f"{recording.session['env']['id']}  episode {index} (seed {meta['seed']})")
    fig.text(0.01, 0.005, _wrap(_metrics_text(meta), 160), fontsize=7, va="bottom")
    fig.tight_layout(rect=(0, 0.04, 1, 1))
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path


def _wrap(text: str, width: int) -> str:
    import textwrap

    return "\n".join(textwrap.wrap(text, width))


# -- Rerun ------------------------------------------------------------------------------------
def _xyz(names: Sequence[str], prefix: str) -> list[int] | None:
    cols = [f"{prefix}/{a}" for a in "xyz"]
    return [names.index(c) for c in cols] if all(c in names for c in cols) else None


def _log_episode(rr, rec, recording: Recording, index: int) -> None:
    arrays = recording.episode(index)
    steps = len(arrays["action"])
    t = np.arange(steps) * recording.dt
    times = [rr.TimeColumn("time", duration=t), rr.TimeColumn("frame", sequence=np.arange(steps))]
    names = recording.names
    for key in ARRAYS:
        values = arrays[key].reshape(steps, -1)
        for group, cols in groups(names[key]).items():
            entity = f"{key}/{group}" if key != "reward" else "reward"
            labels = [names[key][c].rpartition("/")[2] or names[key][c] for c in cols]
            rec.log(entity, rr.SeriesLines(names=labels), static=True)
            rec.send_columns(
                entity, indexes=times, columns=rr.Scalars.columns(scalars=values[:, cols])
            )
    obs, targets = arrays["observation"], arrays["arm_targets"]
    for side in ("left", "right"):
        for label, values, cols in (
            ("end_effector", obs, _xyz(names["observation"], f"{side}/ee_pos")),
            ("reference", targets, _xyz(names["arm_targets"], f"{side}/pos")),
        ):
            if cols is None:
                continue
            positions = values[:, cols]
            rec.log(f"world/{side}/{label}_path", rr.LineStrips3D([positions]), static=True)
            rec.send_columns(
                f"world/{side}/{label}",
                indexes=times,
                columns=rr.Points3D.columns(positions=positions),
            )
    camera = recording.session.get("camera")
    if "frames" in arrays and camera:
        for k, frame in enumerate(arrays["frames"]):
            rec.set_time("time", duration=float(t[k]))
            rec.set_time("frame", sequence=k)
            rec.log(f"camera/{camera['name']}", rr.Image(frame))


def write_rerun(
    recording: Recording, path: str | os.PathLike, episodes: Iterable[int] | None = None
) -> Path:
    """Write ``episodes`` (default all) as an ``.rrd`` file, one Rerun recording each (module
    docstring); open it with ``rerun FILE.rrd``. Needs ``rerun-sdk`` (the [viz] extra)."""
    rr = require("rerun", "viz")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    indices = range(len(recording)) if episodes is None else list(episodes)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with tmp.open("wb") as f:
        for i in indices:
            rec = rr.RecordingStream("bimanual_gym", recording_id=f"{recording.path.name}/{i}")
            stream = rec.binary_stream()
            _log_episode(rr, rec, recording, i)
            rec.flush()
            f.write(stream.read())
    os.replace(tmp, path)
    return path
