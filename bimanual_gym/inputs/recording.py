"""Channel recordings on disk (CSV, NPZ): read, check, resample to the operator rate, write.

Formats (``time`` in seconds, strictly increasing; one column or array per channel name):

* **CSV**: a header row ``time,<name>,<name>,...`` then one row per sample. An empty cell or
  ``nan`` is a missing value (NaN). Written with 17 significant digits, so a written recording
  reads back bit for bit.
* **NPZ**, either form:
  ``time`` (T,), ``action`` (T, n) and ``names`` (n,) strings (what :func:`write_channels`
  writes), or ``time`` (T,) plus one (T,) array per channel name (keys are the names).

Resampling to the operator rate is a zero-order hold per sample group, so streams recorded at
different rates can share one table (each row holds what arrived at its time, the other cells
empty / NaN): the value of a channel at operator step k, instant ``time[0] + k·dt`` (tolerance:
1 ns, or a few ulps of the timestamps for Unix-epoch times), is its newest sample at or before
that instant, if that sample is at most ``max_age_s`` old (default 0.25 s, as
:class:`~bimanual_gym.inputs.lsl.LslSource`); older, or before a channel's first sample, it is
NaN — a dropout the env holds over and reports (``info["sensor_faults"]``), as a live sensor's
would be. A recording faster than the operator rate is decimated, a slower one held. A sample
group is one channel, except channels named ``<prefix>/w``, ``/x``, ``/y``, ``/z`` (a
quaternion, a 3-vector), which are one group: a row has a sample of the group only when all its
channels have values. A NaN cell is a missing sample either way; ``max_age_s=0`` passes every
missing sample on as NaN, which replays an exported session (:func:`episode_channels`) exactly.

Quaternion channels are w, x, y, z as their names say: a device that writes x, y, z, w must be
reordered (renaming the columns is enough), since a unit quaternion in the wrong order is still
a unit quaternion and nothing downstream can tell.

Raw EMG (``raw_emg=True``): the EMG channels (named ``<armband>_emg/<i>``) hold raw Myo samples
(int8 range, 200 Hz) instead of envelopes; each armband's samples go through its own
:class:`~bimanual_gym.interface.emg.EmgFrontEnd`, in time order, restarted after a gap longer
than 0.25 s, before the resampling (a NaN channel within a sample is the front end's dropout).
EMG channels that mostly lie outside [0, 1] without ``raw_emg`` are an error, since raw counts
read as envelopes would be dropouts or saturate the stiffness index; so are integer-valued EMG
channels with values outside [0, 1] (raw counts at rest). Raw EMG sampled at another rate than
the front end's (200 Hz by default, within 10 %) is refused too.
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from bimanual_gym.inputs.source import DEFAULT_MAX_AGE_S, check_channel_names
from bimanual_gym.interface.emg import EmgFrontEnd, EmgFrontEndConfig

TIME_COLUMN = "time"
_HOLD_TOL_S = 1e-9  # a sample stamped 1 ns after the operator instant still counts as on time
_FORMATS = (".csv", ".npz")
EMG_RESTART_GAP_S = DEFAULT_MAX_AGE_S  # raw EMG resuming later restarts its front end (as LSL)
_VECTOR_AXES = ("w", "x", "y", "z")


@dataclass(frozen=True)
class ChannelRecording:
    """Samples of named channels: ``time`` [s] (T,), ``values`` (T, n), ``names`` (n,)."""

    time: np.ndarray
    values: np.ndarray
    names: tuple[str, ...]

    def __post_init__(self) -> None:
        t = np.asarray(self.time, dtype=np.float64)
        v = np.asarray(self.values, dtype=np.float64)
        names = tuple(str(n) for n in self.names)
        if t.ndim != 1 or t.size == 0:
            raise ValueError(f"time must have shape (T,) with T > 0, got {t.shape}")
        if v.shape != (t.size, len(names)):
            raise ValueError(
                f"values must have shape (T, n) = ({t.size}, {len(names)}), got {v.shape}"
            )
        if not np.all(np.isfinite(t)):
            raise ValueError(
                f"time has non-finite entries at rows {np.flatnonzero(~np.isfinite(t))}"
            )
        step = np.diff(t)
        if np.any(step <= 0.0):
            row = int(np.flatnonzero(step <= 0.0)[0]) + 1
            raise ValueError(
                f"time must be strictly increasing: row {row} has {t[row]!r} after {t[row - 1]!r}"
            )
        if len(set(names)) != len(names):
            dup = sorted({n for n in names if names.count(n) > 1})
            raise ValueError(f"duplicated channel names: {', '.join(dup)}")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "values", v)
        object.__setattr__(self, "names", names)

    @property
    def duration_s(self) -> float:
        return float(self.time[-1] - self.time[0])

    def select(self, names: Sequence[str], ignore_unknown: bool = False) -> ChannelRecording:
        """The recording with its channels in the order of ``names`` (checked, see
        :func:`read_channels`); ``ignore_unknown`` drops channels ``names`` does not have (a
        log's other columns) instead of refusing them."""
        own = self.names
        if ignore_unknown:
            wanted = set(names)
            own = tuple(n for n in own if n in wanted)
        check_channel_names(own, names, "recording")
        index = {n: i for i, n in enumerate(self.names)}
        return ChannelRecording(self.time, self.values[:, [index[n] for n in names]], tuple(names))


def _suffix(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix not in _FORMATS:
        raise ValueError(f"unknown recording format {path.suffix!r} of {path}; valid: {_FORMATS}")
    return suffix


def read_channels(
    path: str | os.PathLike,
    action_names: Sequence[str] | None = None,
    *,
    time_column: str = TIME_COLUMN,
    ignore_unknown: bool = False,
) -> ChannelRecording:
    """Load a CSV or NPZ recording (module docstring).

    With ``action_names`` (e.g. ``env.unwrapped.action_names``) the channels are checked against
    them, missing, unknown and duplicated names listed in the error, and returned in that order;
    ``ignore_unknown`` drops the columns that are not action channels instead.
    """
    path = Path(path)
    if _suffix(path) == ".csv":
        recording = _read_csv(path, time_column)
    else:
        recording = _read_npz(path, time_column)
    if action_names is None:
        return recording
    return recording.select(tuple(action_names), ignore_unknown)


def _read_csv(path: Path, time_column: str) -> ChannelRecording:
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        raise ValueError(f"{path} is empty (no header row)")
    header = [h.strip() for h in rows[0]]
    if time_column not in header:
        raise ValueError(f"{path}: no {time_column!r} column; columns: {', '.join(header)}")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise ValueError(f"{path}:{r}: {len(row)} cells, the header has {len(header)}")
        try:
            data[r - 2] = [float(cell) if cell.strip() else math.nan for cell in row]
        except ValueError as exc:
            raise ValueError(f"{path}:{r}: {exc}") from None
    t = header.index(time_column)
    names = tuple(h for i, h in enumerate(header) if i != t)
    return ChannelRecording(data[:, t], np.delete(data, t, axis=1), names)


def _read_npz(path: Path, time_column: str) -> ChannelRecording:
    with np.load(path, allow_pickle=False) as data:
        keys = list(data.files)
        if time_column not in keys:
            hint = (
                " (a SessionRecorder episode? use bimanual_gym.inputs.episode_channels)"
                if "action" in keys
                else ""
            )
            raise ValueError(f"{path}: no {time_column!r} array{hint}; arrays: {', '.join(keys)}")
        t = data[time_column]
        if "action" in keys:
            if "names" not in keys:
                raise ValueError(f"{path}: an 'action' matrix needs a 'names' array beside it")
            names = tuple(str(n) for n in data["names"])
            return ChannelRecording(t, data["action"], names)
        names = tuple(k for k in keys if k != time_column)
        return ChannelRecording(t, np.stack([data[n] for n in names], axis=1), names)


def write_channels(
    path: str | os.PathLike, recording: ChannelRecording, *, time_column: str = TIME_COLUMN
) -> Path:
    """Write ``recording`` as CSV or NPZ (by the suffix of ``path``); returns the path."""
    path = Path(path)
    if time_column in recording.names:
        raise ValueError(f"a channel is named {time_column!r}, the time column's name")
    if _suffix(path) == ".csv":
        with path.open("w", newline="") as f:
            writer = csv.writer(f, lineterminator="\n")
            writer.writerow([time_column, *recording.names])
            for t, row in zip(recording.time, recording.values, strict=True):
                writer.writerow([f"{t:.17g}", *(f"{v:.17g}" for v in row)])
    else:
        np.savez(
            path,
            **{time_column: recording.time},
            action=recording.values,
            names=np.array(recording.names),
        )
    return path


def sample_groups(names: Sequence[str]) -> list[np.ndarray]:
    """Column indices that are sampled together (module docstring): ``<prefix>/w|x|y|z``
    channels form one group per prefix, every other channel is its own."""
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(names):
        prefix, _, axis = name.rpartition("/")
        groups.setdefault(prefix if prefix and axis in _VECTOR_AXES else f"#{i}", []).append(i)
    return [np.array(g) for g in groups.values()]


def _time_tolerance(time: np.ndarray) -> float:
    """1 ns, or 4 ulps of the largest timestamp (Unix-epoch times have ulps of ~0.2 µs)."""
    return max(_HOLD_TOL_S, 4.0 * float(np.spacing(np.abs(time).max())))


def resample_hold(
    recording: ChannelRecording,
    period_s: float,
    n_steps: int,
    max_age_s: float = math.inf,
) -> np.ndarray:
    """Per-group zero-order hold of ``recording`` at ``time[0] + k·period_s``, k < n_steps,
    samples older than ``max_age_s`` dropped (NaN): (n_steps, n). See the module docstring."""
    t, values = recording.time, recording.values
    tol = _time_tolerance(t)
    instants = t[0] + np.arange(n_steps) * period_s
    out = np.full((n_steps, values.shape[1]), np.nan)
    for group in sample_groups(recording.names):
        rows = np.flatnonzero(~np.isnan(values[:, group]).any(axis=1))
        if not rows.size:
            continue
        newest = np.searchsorted(t[rows], instants + tol, side="right") - 1
        fresh = newest >= 0
        fresh[fresh] = instants[fresh] - t[rows[newest[fresh]]] <= max_age_s + tol
        out[np.ix_(fresh, group)] = values[rows[newest[fresh]]][:, group]
    return out


def raw_emg_to_envelopes(
    recording: ChannelRecording, config: EmgFrontEndConfig | None = None
) -> ChannelRecording:
    """The recording with each armband's raw EMG channels (``<armband>_emg/<i>``) replaced by
    the envelopes of an :class:`EmgFrontEnd` run over that armband's samples in time order
    (restarted after gaps longer than :data:`EMG_RESTART_GAP_S`); other channels unchanged."""
    armbands: dict[str, list[int]] = {}
    for i, name in enumerate(recording.names):
        prefix, _, channel = name.rpartition("/")
        if prefix.endswith("_emg") and channel.isdigit():
            armbands.setdefault(prefix, []).append(i)
    if not armbands:
        raise ValueError("raw_emg: the recording has no EMG channels (<armband>_emg/<i>)")
    values = recording.values.copy()
    for prefix, columns in armbands.items():
        cfg = config or EmgFrontEndConfig(n_channels=len(columns))
        if cfg.n_channels != len(columns):
            raise ValueError(
                f"{prefix}: {len(columns)} EMG channels, the front end expects {cfg.n_channels}"
            )
        rows = np.flatnonzero(~np.isnan(values[:, columns]).all(axis=1))
        if not rows.size:
            continue
        if rows.size > 1:
            rate = 1.0 / float(np.median(np.diff(recording.time[rows])))
            if abs(rate / cfg.sample_rate_hz - 1.0) > 0.1:
                raise ValueError(
                    f"{prefix}: raw EMG sampled at {rate:.4g} Hz, the front end filters at "
                    f"{cfg.sample_rate_hz:g} Hz: pass raw_emg=EmgFrontEndConfig("
                    f"sample_rate_hz={rate:.4g})"
                )
        # Contiguous runs of samples: a gap longer than EMG_RESTART_GAP_S starts a new run.
        breaks = np.flatnonzero(np.diff(recording.time[rows]) > EMG_RESTART_GAP_S) + 1
        front_end = EmgFrontEnd(cfg)
        for run in np.split(rows, breaks):
            front_end.reset()
            values[np.ix_(run, columns)] = front_end.process(values[np.ix_(run, columns)])
    return ChannelRecording(recording.time, values, recording.names)


def _check_envelopes(recording: ChannelRecording) -> None:
    """Refuse raw EMG counts read as envelopes: integers with some outside [0, 1] (counts at
    rest are -1, 0, 1, ...), or values mostly outside [0, 1]."""
    emg = [i for i, n in enumerate(recording.names) if n.rpartition("/")[0].endswith("_emg")]
    if not emg:
        return
    v = recording.values[:, emg]
    v = v[np.isfinite(v)]
    if not v.size:
        return
    outside = (v < 0.0) | (v > 1.0)
    if outside.mean() > 0.5 or (outside.any() and np.all(v == np.round(v))):
        raise ValueError(
            f"the EMG columns look like raw Myo samples ({100 * outside.mean():.0f} % outside the "
            "envelope range [0, 1]"
            + (", all integers" if np.all(v == np.round(v)) else "")
            + "): read them with raw_emg=True (command line: --raw-emg), which runs the EMG "
            "front end first"
        )


def episode_channels(session: str | os.PathLike, episode: int = 0) -> ChannelRecording:
    """The operator channels of a recorded session's episode, stamped k / fps [s].

    ``write_channels(path, episode_channels(session, i))`` exports them for other tools.
    """
    from bimanual_gym.demos.recording import episode_paths, load_episode, load_session

    info = load_session(session)
    paths = episode_paths(session)
    if not 0 <= episode < len(paths):
        raise IndexError(f"episode {episode} not in {session}: it has {len(paths)} episodes")
    action = load_episode(paths[episode])["action"]
    return ChannelRecording(
        np.arange(len(action)) / float(info["fps"]), action, tuple(info["action_names"])
    )


class RecordingSource:
    """Replays a :class:`ChannelRecording` at the env's operator rate (per-group zero-order
    hold, samples older than ``max_age_s`` missing; module docstring).

    ``n_steps`` covers the recording: ⌊duration / dt⌋ + 1 operator periods. Iterating yields the
    resampled actions in the env's channel order; :meth:`read` beyond the end holds the last
    step. ``raw_emg``: the EMG channels are raw Myo samples, turned into envelopes first
    (``True`` for the Myo front end, or its :class:`EmgFrontEndConfig`). ``ignore_unknown``:
    columns that are not the env's action channels are dropped at :meth:`reset` rather than
    refused.
    """

    live = False

    def __init__(
        self,
        recording: ChannelRecording | str | os.PathLike,
        period_s: float = 0.02,
        *,
        max_age_s: float = DEFAULT_MAX_AGE_S,
        raw_emg: bool | EmgFrontEndConfig = False,
        ignore_unknown: bool = False,
    ) -> None:
        if not isinstance(recording, ChannelRecording):
            recording = read_channels(recording)
        if not max_age_s >= 0.0:
            raise ValueError(f"max_age_s must be >= 0, got {max_age_s!r}")
        if raw_emg:
            config = raw_emg if isinstance(raw_emg, EmgFrontEndConfig) else None
            recording = raw_emg_to_envelopes(recording, config)
        else:
            _check_envelopes(recording)
        self.recording = recording
        self.action_names = recording.names
        self.max_age_s = float(max_age_s)
        self.ignore_unknown = ignore_unknown
        self._set_period(period_s)

    def _set_period(self, period_s: float) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be positive and finite, got {period_s!r}")
        self.period_s = float(period_s)
        tol = _time_tolerance(self.recording.time)
        self.n_steps = math.floor((self.recording.duration_s + tol) / self.period_s) + 1
        self._actions = resample_hold(self.recording, self.period_s, self.n_steps, self.max_age_s)

    def reset(self, env: gym.Env | None = None) -> None:
        """Take the env's operator period and channel order (names checked against it)."""
        if env is None:
            return
        u = env.unwrapped
        self.recording = self.recording.select(u.action_names, self.ignore_unknown)
        self.action_names = self.recording.names
        self._set_period(u.dt)

    def read(self, t: float) -> np.ndarray:
        k = math.floor(t / self.period_s + 1e-6)
        return self._actions[min(max(k, 0), self.n_steps - 1)].copy()

    def __len__(self) -> int:
        return self.n_steps

    def __iter__(self) -> Iterator[np.ndarray]:
        for row in self._actions:
            yield row.copy()

    def close(self) -> None:
        pass
