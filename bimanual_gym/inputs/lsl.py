"""Live operator channels from Lab Streaming Layer streams (pylsl, extra ``lsl``).

LSL is how biosignal labs move EMG and IMU data between programs: each device publishes an
outlet, consumers resolve it by name, type or source id and open an inlet. :class:`LslSource`
resolves a set of :class:`LslStream` (each says which action channels its channels feed, in the
stream's channel order), pulls whatever arrived since the last call and assembles the env's
action once per operator period (20 ms).

Stream kinds:

* IMU quaternions: a 4-channel stream per segment, or one multi-channel stream (the order is the
  ``channels`` tuple: :func:`myo_streams` documents the default, wxyz per segment; a device that
  sends xyzw is taken as is by listing its channels in that order).
* EMG envelopes (``raw_emg=False``): already-filtered [0, 1] values, passed through.
* Raw EMG (``raw_emg=True``): a Myo armband's 8 channels at 200 Hz, int8 range (-128…127);
  every raw sample goes through an :class:`EmgFrontEnd` per stream (rate: the stream's nominal
  rate, 200 Hz if it declares none) and the newest envelope is the action's value.

Late and missing data. Every call takes each stream's newest value. A stream with no new sample
this period (late) holds its last value. A stream from which no sample has been received for
more than ``max_age_s`` (receive time, on this machine's clock, so a device's own timestamps
cannot confuse it), that has sent nothing since :meth:`LslSource.reset`, or that LSL reports lost,
gives NaN on its channels: the env treats NaN as a dropout, holds the last valid value and flags
the channels in ``info["sensor_faults"]``. When a raw-EMG stream's samples resume after a gap
longer than ``max_age_s`` (by the samples' own timestamps, not by when they were read) its front
end restarts (re-primed, see :class:`EmgFrontEnd`) rather than bridge the gap. Non-finite or
out-of-range values inside samples are passed on for the env (or, for raw EMG, the front end) to
handle as documented there.

Network. liblsl resolves streams by UDP multicast/broadcast on every interface unless told
otherwise by its configuration file (``LSLAPICFG`` names one). :func:`write_loopback_config`
writes one that keeps all traffic on this machine's loopback (127.0.0.1, IPv4, machine scope).
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.channels import SIDES, ChannelLayout
from bimanual_gym.inputs.source import DEFAULT_MAX_AGE_S, check_channel_names
from bimanual_gym.interface.emg import MYO_SAMPLE_RATE_HZ, EmgFrontEnd, EmgFrontEndConfig
from bimanual_gym.interface.myo_armbands import SEGMENTS, myo_layout

IMU_STREAM_TYPE = "MoCap"  # XDF content type for motion-capture data
EMG_STREAM_TYPE = "EMG"  # XDF content type
EMG_MODES = ("raw", "envelope")
IMU_MODES = ("per_segment", "combined")
_POLL_S = 0.02  # resolver poll interval while waiting for streams


class LslStreamNotFound(TimeoutError):
    """Some streams were not found in time (the message lists them and what was visible)."""


@dataclass(frozen=True)
class LslStream:
    """One LSL stream and the action channels it feeds.

    ``channels``: the action channel name fed by each of the stream's channels, in the stream's
    order (its channel count must be ``len(channels)``). ``name``, ``type``, ``source_id``: what
    the stream must match (at least one; the first stream found that matches all given is
    taken). ``raw_emg``: the stream carries raw EMG samples for :class:`EmgFrontEnd`.
    """

    channels: tuple[str, ...]
    name: str | None = None
    type: str | None = None
    source_id: str | None = None
    raw_emg: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "channels", tuple(self.channels))
        if not self.channels:
            raise ValueError("a stream must feed at least one channel")
        if len(set(self.channels)) != len(self.channels):
            raise ValueError(f"stream {self.describe()} lists a channel twice")
        if self.name is None and self.type is None and self.source_id is None:
            raise ValueError("give at least one of name, type, source_id to find the stream")

    def describe(self) -> str:
        keys = (("name", self.name), ("type", self.type), ("source_id", self.source_id))
        return " ".join(f"{k}={v!r}" for k, v in keys if v is not None)

    def matches(self, info) -> bool:
        """Whether a ``pylsl.StreamInfo`` is this stream."""
        return (
            (self.name is None or info.name() == self.name)
            and (self.type is None or info.type() == self.type)
            and (self.source_id is None or info.source_id() == self.source_id)
        )


def myo_streams(
    emg: str = "raw", imu: str = "per_segment", prefix: str = ""
) -> tuple[LslStream, ...]:
    """The default streams of the Myo-armband envs (tabled in docs/inputs.md).

    ``imu="per_segment"``: one 4-channel stream (w, x, y, z) per arm segment, named after its
    channel group (``left/upper_arm_imu``), type ``MoCap``. ``imu="combined"``: one stream
    ``imu`` of 24 channels: per side (left, right), per segment (upper arm, forearm, hand),
    w, x, y, z, i.e. the action's IMU channels in action order. EMG: one 8-channel stream per
    armband (``left/upper_arm_emg``, type ``EMG``), raw 200 Hz samples (``emg="raw"``) or
    envelopes (``emg="envelope"``). ``prefix`` is put before every stream name.
    """
    if emg not in EMG_MODES:
        raise ValueError(f"unknown emg mode {emg!r}; valid: {EMG_MODES}")
    if imu not in IMU_MODES:
        raise ValueError(f"unknown imu mode {imu!r}; valid: {IMU_MODES}")
    layout = myo_layout()
    groups = {g.name: g for g in layout.groups}
    imu_groups = [f"{side}/{seg}_imu" for side in SIDES for seg in SEGMENTS]
    streams = []
    if imu == "per_segment":
        streams += [
            LslStream(groups[g].names, name=prefix + g, type=IMU_STREAM_TYPE) for g in imu_groups
        ]
    else:
        channels = tuple(n for g in imu_groups for n in groups[g].names)
        streams.append(LslStream(channels, name=prefix + "imu", type=IMU_STREAM_TYPE))
    for side in SIDES:
        for seg in ("upper_arm", "forearm"):
            g = f"{side}/{seg}_emg"
            streams.append(
                LslStream(
                    groups[g].names, name=prefix + g, type=EMG_STREAM_TYPE, raw_emg=emg == "raw"
                )
            )
    return tuple(streams)


def write_loopback_config(
    path: str | os.PathLike, session_id: str = "bimanual_gym", log_level: int = -2
) -> Path:
    """Write an ``lsl_api.cfg`` that keeps LSL on the loopback (point ``LSLAPICFG`` at it).

    IPv4 only; resolve queries go to 127.0.0.1 only (machine scope, TTL 0, the loopback as the
    multicast interface); ``session_id`` keeps other LSL sessions on the machine apart.
    ``log_level``: liblsl's loguru verbosity (-2 errors, -3 fatal only). liblsl reads its
    configuration once per process, at its first use.
    """
    path = Path(path)
    path.write_text(
        "[ports]\nIPv6 = disable\n"
        "[multicast]\nResolveScope = machine\nListenAddress = 127.0.0.1\n"
        "AddressesOverride = {127.0.0.1}\nInterfaces = {127.0.0.1}\nTTLOverride = 0\n"
        f"[lab]\nSessionID = {session_id}\n"
        f"[log]\nlevel = {int(log_level)}\n"
    )
    return path


@dataclass
class _Inlet:
    spec: LslStream
    inlet: object
    index: np.ndarray  # action indices fed by the stream's channels
    buffer: np.ndarray  # (max_samples, n) in the stream's dtype, liblsl writes into it
    front_end: EmgFrontEnd | None
    last: np.ndarray  # newest value per channel (envelope for raw EMG)
    last_rx: float = -math.inf  # local receive time [s] of the newest sample
    last_stamp: float = -math.inf  # the newest sample's own LSL timestamp [s]
    received: int = 0
    lost: bool = False


class LslSource:
    """Assembles the env's action from LSL streams (module docstring).

    ``streams`` default to :func:`myo_streams` (raw EMG, per-segment IMU); ``layout`` is the
    action layout the channels belong to (default: the Myo armbands'). ``resolve_timeout_s`` [s]:
    how long :meth:`open` waits for all streams; ``max_age_s`` [s]: after this long without a
    sample a stream's channels are NaN. ``allow_unmapped``: let channels no stream feeds stay NaN
    (else their names are an error). ``emg_config``: the front end of raw-EMG streams
    (``n_channels`` and ``sample_rate_hz`` come from each stream).
    """

    live = True
    n_steps = None

    def __init__(
        self,
        streams: Sequence[LslStream] | None = None,
        layout: ChannelLayout | None = None,
        *,
        resolve_timeout_s: float = 5.0,
        max_age_s: float = DEFAULT_MAX_AGE_S,
        allow_unmapped: bool = False,
        emg_config: EmgFrontEndConfig | None = None,
        buffer_s: float = 5.0,
    ) -> None:
        self.streams = tuple(streams) if streams is not None else myo_streams()
        self.layout = layout or myo_layout()
        self.action_names = tuple(self.layout.names)
        for name, value in (
            ("resolve_timeout_s", resolve_timeout_s),
            ("max_age_s", max_age_s),
            ("buffer_s", buffer_s),
        ):
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        self.resolve_timeout_s = float(resolve_timeout_s)
        self.max_age_s = float(max_age_s)
        self.buffer_s = float(buffer_s)
        self.emg_config = emg_config or EmgFrontEndConfig()
        index = {n: i for i, n in enumerate(self.action_names)}
        emg = set(self.layout.indices("emg").tolist())
        fed: dict[str, str] = {}
        for spec in self.streams:
            unknown = [c for c in spec.channels if c not in index]
            if unknown:
                raise ValueError(
                    f"stream {spec.describe()} feeds unknown channels {unknown}; "
                    f"action channels: {', '.join(self.action_names)}"
                )
            twice = [c for c in spec.channels if c in fed]
            if twice:
                raise ValueError(
                    f"channels {twice} are fed by both {fed[twice[0]]} and {spec.describe()}"
                )
            fed |= dict.fromkeys(spec.channels, spec.describe())
            if spec.raw_emg and not all(index[c] in emg for c in spec.channels):
                raise ValueError(f"raw-EMG stream {spec.describe()} must feed EMG channels only")
        unmapped = [n for n in self.action_names if n not in fed]
        if unmapped and not allow_unmapped:
            raise ValueError(
                f"no stream feeds {len(unmapped)} channels: {', '.join(unmapped)} "
                "(pass allow_unmapped=True to leave them NaN, i.e. dropouts)"
            )
        self.unmapped = tuple(unmapped)
        self._index = index
        self._inlets: list[_Inlet] = []
        self._pylsl = None

    # -- connection ------------------------------------------------------------------------------
    def open(self) -> None:
        """Resolve every stream (one deadline for all) and open its inlet."""
        if self._inlets:
            return
        pylsl = require("pylsl", "lsl")
        self._pylsl = pylsl
        resolver = pylsl.ContinuousResolver(forget_after=max(5.0, self.resolve_timeout_s))
        deadline = time.monotonic() + self.resolve_timeout_s
        found: dict[int, object] = {}
        visible: list = []
        while True:
            visible = resolver.results()
            for i, spec in enumerate(self.streams):
                if i not in found:
                    match = next((info for info in visible if spec.matches(info)), None)
                    if match is not None:
                        found[i] = match
            if len(found) == len(self.streams) or time.monotonic() >= deadline:
                break
            time.sleep(_POLL_S)
        missing = [s.describe() for i, s in enumerate(self.streams) if i not in found]
        if missing:
            seen = [
                f"name={v.name()!r} type={v.type()!r} ({v.channel_count()} ch)" for v in visible
            ]
            raise LslStreamNotFound(
                f"no LSL stream found within {self.resolve_timeout_s:g} s for: "
                f"{'; '.join(missing)}. Visible streams: {'; '.join(seen) or 'none'}"
            )
        inlets = []
        for i, spec in enumerate(self.streams):
            inlets.append(self._open_inlet(spec, found[i]))
        self._inlets = inlets

    def _open_inlet(self, spec: LslStream, info) -> _Inlet:
        pylsl = self._pylsl
        n = info.channel_count()
        if n != len(spec.channels):
            raise ValueError(
                f"stream {spec.describe()} has {n} channels, the mapping expects "
                f"{len(spec.channels)}: {', '.join(spec.channels)}"
            )
        dtypes = {
            pylsl.cf_float32: np.float32,
            pylsl.cf_double64: np.float64,
            pylsl.cf_int8: np.int8,
            pylsl.cf_int16: np.int16,
            pylsl.cf_int32: np.int32,
            pylsl.cf_int64: np.int64,
        }
        fmt = info.channel_format()
        if fmt not in dtypes:
            raise ValueError(f"stream {spec.describe()} is not numeric (channel format {fmt})")
        rate = info.nominal_srate()
        front_end = None
        if spec.raw_emg:
            front_end = EmgFrontEnd(
                dataclasses.replace(
                    self.emg_config,
                    n_channels=n,
                    sample_rate_hz=rate if rate > 0.0 else MYO_SAMPLE_RATE_HZ,
                )
            )
        # Room for one operator period's worth many times over; read() loops until drained.
        max_samples = max(64, math.ceil(rate * 0.5)) if rate > 0.0 else 256
        inlet = pylsl.StreamInlet(info, max_buflen=max(1, math.ceil(self.buffer_s)))
        inlet.open_stream(timeout=max(1.0, self.resolve_timeout_s))
        return _Inlet(
            spec=spec,
            inlet=inlet,
            index=np.array([self._index[c] for c in spec.channels]),
            buffer=np.zeros((max_samples, n), dtype=dtypes[fmt]),
            front_end=front_end,
            last=np.full(n, np.nan),
        )

    def reset(self, env: gym.Env | None = None) -> None:
        """Check the env's names, open the streams if needed, drop what arrived before now."""
        if env is not None:
            check_channel_names(self.action_names, env.unwrapped.action_names, "LSL source")
        self.open()
        for s in self._inlets:
            s.inlet.flush()
            if s.front_end is not None:
                s.front_end.reset()
            s.last[:] = np.nan
            s.last_rx = s.last_stamp = -math.inf
            s.received = 0

    # -- reading ---------------------------------------------------------------------------------
    def read(self, t: float = 0.0) -> np.ndarray:
        """The action now (``t`` is not used: a live source reads the present)."""
        if not self._inlets:
            raise RuntimeError("call reset() (or open()) first")
        pylsl = self._pylsl
        lost_error = getattr(pylsl, "LostError", None) or pylsl.util.LostError
        action = np.full(len(self.action_names), np.nan)
        for s in self._inlets:
            if not s.lost:
                try:
                    self._pull(s)
                except lost_error:
                    s.lost = True
            fresh = not s.lost and pylsl.local_clock() - s.last_rx <= self.max_age_s
            if fresh:
                action[s.index] = s.last
        return action

    def _pull(self, s: _Inlet) -> None:
        max_samples = s.buffer.shape[0]
        while True:
            _, stamps = s.inlet.pull_chunk(timeout=0.0, max_samples=max_samples, dest_obj=s.buffer)
            k = len(stamps)
            if k == 0:
                return
            now = self._pylsl.local_clock()
            chunk = s.buffer[:k].astype(np.float64)
            if s.front_end is not None:
                # A gap in the samples themselves (their timestamps, not when this loop got to
                # read them): restart the filters rather than bridge it.
                if stamps[0] - s.last_stamp > self.max_age_s:
                    s.front_end.reset()
                s.last = s.front_end.process(chunk)[-1]
            else:
                s.last = chunk[-1]
            s.last_rx = now
            s.last_stamp = stamps[-1]
            s.received += k
            if k < max_samples:
                return

    def status(self) -> dict[str, dict[str, float | int | bool]]:
        """Per stream: samples received since reset, age of the newest [s], lost."""
        now = self._pylsl.local_clock() if self._pylsl is not None else math.inf
        return {
            s.spec.describe(): {
                "received": s.received,
                "age_s": now - s.last_rx,
                "lost": s.lost,
            }
            for s in self._inlets
        }

    def close(self) -> None:
        for s in self._inlets:
            s.inlet.close_stream()
        self._inlets = []
