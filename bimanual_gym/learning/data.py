"""Demonstrations for behaviour cloning, read from a dataset ``bimanual-gym export`` wrote.

The frames are read once through lerobot's ``LeRobotDataset`` (``video_backend="pyav"``) and a
torch ``DataLoader``, then held in memory: on this 2-core machine a ``LeRobotDataset`` item
costs more than an optimisation step of the small models here, so the training loops sample
from the loaded tensors (the history windows of our MLP and ACT's action chunks are cut from
them exactly as lerobot's ``delta_timestamps`` would: within an episode, the chunk padded past
its end with ``*_is_pad``).

Two targets (:data:`TARGETS`):

* ``autonomy``: the robot references at the autonomy hook, ``next.arm_targets`` (per arm pose
  and the full 6x6 K): a learned robot policy, run by
  :class:`~bimanual_gym.wrappers.RobotPolicy`;
* ``operator``: the operator channels, ``action``: a learned operator, run as the env's action.

For a robot policy the operator's reaction at an episode's start is dropped
(:func:`idle_start_rows`): until the operator first commands — 003's subjects press the deadman
0.74 s in (37 frames, the references held) — every frame pairs the start observation with
"hold", and a robot policy that learns to hold there sees the start observation again: ACT
trained with those frames held the start posture in all 100 test episodes of WhiteboardWipe
(``docs/results/bc/README.md``). A robot policy has no reaction time to imitate. A learned
operator keeps them (the pause is the operator's).

Columns that are constant over the demonstrations (the off-diagonal K of the dual-arm
mapping, ...) are not learned: they are filled in with their value. ``fixed_stiffness`` also
takes the stiffness out of what is learned: K is the demonstrations' mean, a policy at fixed
impedance imitating only the pose (the variable-vs-fixed comparison).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym._extras import require

EXTRA = "lerobot"
TARGETS = {"autonomy": "next.arm_targets", "operator": "action"}
STD_FLOOR = 1e-3  # normalisation: a channel that barely moves is not blown up to unit scale


@dataclass(frozen=True)
class Demonstrations:
    """The frames of a dataset's chosen episodes, per frame (N rows)."""

    root: Path
    target: str
    observation: np.ndarray  # (N, n_obs) observation.state, float32
    label: np.ndarray  # (N, n_target) the target feature, float32
    episode: np.ndarray  # (N,) index of the episode in the dataset
    episode_start: np.ndarray  # (N,) row of the episode's first frame
    episode_end: np.ndarray  # (N,) row after the episode's last frame
    observation_names: tuple[str, ...]
    label_names: tuple[str, ...]
    metadata: dict[str, Any]  # meta/bimanual_gym.json

    def __post_init__(self) -> None:
        if self.target not in TARGETS:
            raise ValueError(f"unknown target {self.target!r}; targets: {', '.join(TARGETS)}")
        n = len(self.observation)
        for name in ("label", "episode", "episode_start", "episode_end"):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f"Demonstrations.{name} has {len(getattr(self, name))} rows, not {n}"
                )

    @property
    def episodes(self) -> int:
        return len(np.unique(self.episode))

    @property
    def env_spec(self) -> dict[str, Any]:
        return self.metadata["session"]["env"]

    def history_rows(self, rows: np.ndarray, history: int) -> np.ndarray:
        """(len(rows), history) frame rows ending at each row, oldest first; the episode's
        first frame repeats before it starts (what the policy sees at an episode's start)."""
        offsets = np.arange(1 - history, 1)
        return np.maximum(rows[:, None] + offsets, self.episode_start[rows, None])

    def chunk_rows(self, rows: np.ndarray, chunk: int) -> tuple[np.ndarray, np.ndarray]:
        """(len(rows), chunk) rows of the labels from each row on, and which are padding
        (past the episode's end: the last frame repeated, flagged True)."""
        ahead = rows[:, None] + np.arange(chunk)
        last = self.episode_end[rows, None] - 1
        return np.minimum(ahead, last), ahead > last


def columns_in(meta: dict, key: str, observation_names: Sequence[str] | None) -> np.ndarray:
    """``meta[key]`` (columns of the observation a checkpoint was trained on, named in
    ``meta["observation_names"]``) as columns of an env whose observation is
    ``observation_names``, matched by name: an env whose observation gained, lost or reordered
    channels since the dataset was recorded (the code moved on) still feeds a policy the
    channels it learned from. ``None``: the training layout as it is. A channel the env no
    longer has is an error naming it: a policy fed another channel in its place acts blind."""
    trained = meta["observation_names"]
    cols = [int(i) for i in meta[key]]
    if observation_names is None:
        return np.asarray(cols, dtype=int)
    where = {n: i for i, n in enumerate(observation_names)}
    missing = [trained[i] for i in cols if trained[i] not in where]
    if missing:
        raise ValueError(
            f"the policy reads {len(missing)} channel(s) this env does not observe: "
            f"{', '.join(missing[:8])}{' ...' if len(missing) > 8 else ''}; it was trained on "
            f"{meta.get('dataset', 'another dataset')}"
        )
    return np.asarray([where[trained[i]] for i in cols], dtype=int)


VELOCITY_CHANNELS = ("/qd/", "/linvel/", "/angvel/")  # joint and body velocities


def input_columns(demos: Demonstrations, velocities: bool = False) -> np.ndarray:
    """The observation channels a policy sees.

    A learned robot policy does not see the interface's decoded operator state
    (``operator/...``): it is decoded from the previous step's channels, so it nearly is the
    label (the references of 000 eq. 4-7 are the decoded hand poses), and at the hook the
    operator is not the one acting (in our rollouts they rest) — a policy that read it would
    copy an operator who is not there. A learned operator sees it (its own last state).

    Neither sees velocities unless ``velocities``: with them and a 4-frame history our MLP
    fitted the demonstrations to millimetres open loop and failed every closed-loop rollout
    on BoxPickPlace, moving on in whatever direction it had started to move (the "copycat"
    problem of BC with history, Wen et al. 2020): 0/10 validation successes after 5000 steps.
    One frame with velocities: 4/6 after 3000 steps (two obstacle hits); one frame without:
    6/6 (docs/results/bc/README.md).
    """
    names = demos.observation_names
    operator = (
        set()
        if demos.target == "operator"
        else {f"operator/{n}" for n in demos.metadata["session"]["operator_state"]}
    )
    return np.array(
        [
            i
            for i, n in enumerate(names)
            if n not in operator and (velocities or not any(v in n for v in VELOCITY_CHANNELS))
        ],
        dtype=int,
    )


def stiffness_columns(label_names: tuple[str, ...]) -> np.ndarray:
    """Indices of the stiffness entries (``<side>/K/ij``) among the reference names."""
    return np.array([i for i, n in enumerate(label_names) if "/K/" in n], dtype=int)


@dataclass(frozen=True)
class LabelSpace:
    """Which label columns are learned, and the value of the others (module docstring)."""

    names: tuple[str, ...]
    learned: np.ndarray  # indices of the learned columns
    fill: np.ndarray  # (n,) the full label row with the constant columns' values
    fixed_stiffness: bool

    @classmethod
    def of(cls, demos: Demonstrations, fixed_stiffness: bool = False) -> LabelSpace:
        label = demos.label.astype(np.float64)
        fill = label.mean(axis=0)
        moving = label.std(axis=0) > 1e-9 * np.maximum(1.0, np.abs(fill))
        if fixed_stiffness:
            k = stiffness_columns(demos.label_names)
            if demos.target != "autonomy" or not len(k):
                raise ValueError(
                    "fixed stiffness needs the autonomy target of an impedance-controlled task "
                    "(the references' K)"
                )
            moving[k] = False
        return cls(demos.label_names, np.flatnonzero(moving), fill, fixed_stiffness)

    def full(self, learned: np.ndarray) -> np.ndarray:
        """A full label row from the learned columns' values."""
        row = self.fill.copy()
        row[self.learned] = learned
        return row

    def to_dict(self) -> dict[str, Any]:
        return {
            "names": list(self.names),
            "learned": self.learned.tolist(),
            "fill": self.fill.tolist(),
            "fixed_stiffness": self.fixed_stiffness,
        }

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> LabelSpace:
        return cls(
            tuple(d["names"]),
            np.asarray(d["learned"], dtype=int),
            np.asarray(d["fill"], dtype=float),
            bool(d["fixed_stiffness"]),
        )


def idle_start_rows(label: np.ndarray, episode: np.ndarray) -> np.ndarray:
    """Which rows (episodes contiguous, in time order) come before the operator's first
    command: the leading frames whose label equals the next frame's, but for the last of
    them — its label is still "hold", its successor's the first command, so the policy still
    sees one hold at the start. An episode whose label never changes is kept whole; one that
    changes from its second frame on (BoxPickPlace's: the armbands' tremor moves the references
    from the first step) loses nothing."""
    idle = np.zeros(len(label), dtype=bool)
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    for start, end in zip(starts, np.r_[starts[1:], len(label)], strict=True):
        changed = np.flatnonzero(np.any(label[start + 1 : end] != label[start : end - 1], axis=1))
        if len(changed):
            idle[start : start + changed[0]] = True
    return idle


def mean_std(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-column mean and std (floored at :data:`STD_FLOOR`), float64."""
    x = np.asarray(x, dtype=np.float64)
    return x.mean(axis=0), np.maximum(x.std(axis=0), STD_FLOOR)


def load_demonstrations(
    root: str | os.PathLike,
    target: str = "autonomy",
    successful_only: bool = True,
    max_episodes: int | None = None,
    batch_size: int = 2048,
    drop_idle_start: bool | None = None,
) -> Demonstrations:
    """The frames of a dataset's episodes (the successful ones unless told otherwise; the first
    ``max_episodes`` of them), through ``LeRobotDataset`` and a ``DataLoader``.

    ``drop_idle_start`` (default: for the autonomy target) leaves out each episode's frames
    before the operator first commands (:func:`idle_start_rows`, module docstring)."""
    from bimanual_gym.demos import lerobot_export

    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; targets: {', '.join(TARGETS)}")
    torch = require("torch", EXTRA)
    metadata = lerobot_export.export_metadata(root)
    chosen = [
        e["episode_index"]
        for e in metadata["episodes"]
        if e.get("success", False) or not successful_only
    ][:max_episodes]
    if not chosen:
        raise ValueError(f"{root}: no {'successful ' if successful_only else ''}episodes")
    key = TARGETS[target]
    # All episodes opened, the chosen ones' frames sampled: lerobot's ``episodes=`` filter
    # costs minutes on a dataset of 10^5 frames.
    dataset = lerobot_export.read_back(root)
    frames = [range(*lerobot_export.episode_frame_range(dataset, i)) for i in chosen]
    loader = torch.utils.data.DataLoader(
        dataset, batch_size=batch_size, sampler=[i for r in frames for i in r]
    )
    obs, label, episode = [], [], []
    for batch in loader:
        obs.append(batch["observation.state"].numpy())
        label.append(batch[key].numpy())
        episode.append(batch["episode_index"].numpy())
    obs, label, episode = (np.concatenate(a) for a in (obs, label, episode))
    order = np.lexsort((np.arange(len(episode)), episode))  # episodes contiguous, in time order
    obs, label, episode = obs[order], label[order], episode[order]
    if drop_idle_start is None:
        drop_idle_start = target == "autonomy"
    if drop_idle_start:
        keep = ~idle_start_rows(label, episode)
        obs, label, episode = obs[keep], label[keep], episode[keep]
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    ends = np.r_[starts[1:], len(episode)]
    run = np.repeat(np.arange(len(starts)), ends - starts)
    features = dataset.meta.features
    return Demonstrations(
        root=Path(root),
        target=target,
        observation=obs.astype(np.float32),
        label=label.astype(np.float32),
        episode=episode,
        episode_start=starts[run],
        episode_end=ends[run],
        observation_names=tuple(features["observation.state"]["names"]),
        label_names=tuple(features[key]["names"]),
        metadata=metadata,
    )
