"""Guided calibration: cue the operator through an interface's calibration poses, record the
source's frames per cue, fit the interface's per-user parameters, write them as gym.make
keyword arguments (``bimanual-gym calibrate``; docs/inputs.md, "Guided calibration").

**The session** (:class:`CueSchedule`): the cues one after the other, each a countdown
(``countdown_s``, the pose announced, a count printed every second) and then the hold
(``hold_s``); of each hold the first ``settle_s`` is left out (the operator's reaction and the
fingers still moving: they belong to neither pose). Cue i's hold runs from
i·(countdown_s + hold_s) + countdown_s to (i + 1)·(countdown_s + hold_s) [s] after the start,
on the source's clock (operator step k at ``k·dt``): those are the **cue times** a recording of
a cued session is cut at. A recording made under the same schedule — the frames this module
saw, written by ``--record`` and read back with ``max_age_s=0``, or any CSV / NPZ channel
recording laid out so — replays to the same calibration bit for bit. A live source is read once
per operator period by the wall clock, as :func:`~bimanual_gym.inputs.source.drive` reads it; a
recorded one as fast as it goes. Frames are whatever the source gives: a NaN sample (a dropout)
is left out by the fit, and a cue with fewer than 5 valid samples fails.

**Which interfaces**: those with a plan here (:data:`PLANS`, keyed by the interface's class):

* :class:`~bimanual_gym.interface.mocap_gloves.MocapGloves` (002's suit, CapRemoval):
  :class:`SuitCalibration`, three cues with both hands at once — open (fingers straight, thumbs
  in), fist (thumbs folded in), thumbs-up (fists, thumbs up) — through
  :func:`~bimanual_gym.interface.mocap_triggers.calibrate_with_margins` per hand; it writes
  ``operator=MocapConfig(thresholds={"left": ..., "right": ...})`` (the other settings the
  interface's defaults).
* :class:`~bimanual_gym.interface.myo_armbands.MyoArmbands` (000's armbands: BoxPickPlace,
  BoxRotate, BoxTilt): :class:`ArmbandCalibration`, docs/inputs.md's "A real subject, step by
  step" as held poses, both arms at once — arms stretched forward, palms down (IMU reference
  pose 1); arms hanging down, relaxed (IMU reference pose 2, and the upper arms' rest floor);
  a maximal co-contraction (a_max, 000 §IV-A); hands at rest, fist, fingers spread (000 §II-C's
  gesture trial, labelled by the cue); wrist flexed, wrist extended (the "other motions" a real
  forearm needs) — through ``ArmCalibration.from_recordings`` and ``calibrate_mounting``, on
  the env's envelope channels at the operator rate (the settling is the schedule's, so
  ``settle_samples=0``; a_max is the level each channel held for 0.2 s); it writes
  ``operator=MyoConfig(left=..., right=...)``.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import SIDES
from bimanual_gym.geometry import axis_angle_to_quat, quat_mul
from bimanual_gym.inputs.recording import ChannelRecording
from bimanual_gym.inputs.source import ChannelSource, check_channel_names
from bimanual_gym.interface.arm_kinematics import calibrate_mounting
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.mocap_gloves import HANDS, MocapConfig, MocapGloves
from bimanual_gym.interface.mocap_triggers import (
    FINGERS,
    MIN_HELD_FRACTION,
    TriggerCalibration,
    calibrate_with_margins,
    valid_samples,
)
from bimanual_gym.interface.myo_armbands import (
    SEGMENTS,
    ArmCalibration,
    MyoArmbands,
    MyoConfig,
)


@dataclass(frozen=True)
class Cue:
    """One pose to hold: its name (the key of its frames) and what the operator is told."""

    name: str
    instruction: str


@dataclass(frozen=True)
class CueSchedule:
    """How long each cue is announced, held, and how much of the hold is left out [s]."""

    countdown_s: float = 3.0
    hold_s: float = 3.0
    settle_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("countdown_s", "settle_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        if not (math.isfinite(self.hold_s) and self.hold_s > self.settle_s):
            raise ValueError(f"hold_s must be finite and > settle_s, got {self.hold_s!r}")

    def steps(self, dt: float) -> tuple[int, int, int]:
        """Countdown, hold and settle in operator steps of ``dt``."""
        return (round(self.countdown_s / dt), round(self.hold_s / dt), round(self.settle_s / dt))

    def holds(self, n_cues: int, dt: float) -> list[slice]:
        """Each cue's hold after its settle, in operator steps of ``dt`` from the session's
        start (module docstring): the frames the fit gets."""
        countdown, hold, settle = self.steps(dt)
        period = countdown + hold
        return [slice(i * period + countdown + settle, (i + 1) * period) for i in range(n_cues)]


@dataclass(frozen=True)
class CalibrationResult:
    """A plan's fit: the gym.make keyword arguments to write and the report's lines."""

    env_kwargs: dict[str, Any]
    report: tuple[str, ...]


class CuedCalibration(Protocol):
    """An interface's calibration from held poses: the cues, and the fit of their frames."""

    cues: tuple[Cue, ...]

    def fit(self, frames: Mapping[str, np.ndarray], names: Sequence[str]) -> CalibrationResult:
        """``frames[cue.name]``: (samples, channels) of the cue's hold after the settling, the
        channels named ``names``; raises ValueError when a pose was not held."""
        ...


class SuitCalibration:
    """002's finger triggers, per hand (module docstring)."""

    cues = (
        Cue("open", "both hands open: fingers straight, thumbs in"),
        Cue("fist", "both hands in a fist, thumbs folded in"),
        Cue("thumbs_up", "both hands in a fist with the thumb up (thumbs-up)"),
    )

    def fit(self, frames: Mapping[str, np.ndarray], names: Sequence[str]) -> CalibrationResult:
        index = {n: i for i, n in enumerate(names)}
        found: dict[str, TriggerCalibration] = {}
        for hand in HANDS:
            fingers = [index[f"{hand}/finger_distance/{f}"] for f in FINGERS]
            thumb = [index[f"{hand}/thumb_euler/{a}"] for a in "xyz"]
            try:
                found[hand] = calibrate_with_margins(
                    frames["open"][:, fingers],
                    frames["fist"][:, fingers],
                    frames["fist"][:, thumb],  # the thumb folded in: the fist's
                    frames["thumbs_up"][:, thumb],
                )
            except ValueError as exc:
                raise ValueError(f"{hand} hand: {exc}") from None
        config = MocapConfig(thresholds={hand: found[hand].thresholds for hand in HANDS})
        return CalibrationResult({"operator": config}, _suit_report(found))


def _suit_report(found: Mapping[str, TriggerCalibration]) -> tuple[str, ...]:
    """The thresholds and margins per hand, as a table (fingers in mm, the thumb in rad)."""

    def row(hand: str, channel: str, values: Sequence[str], held: str) -> str:
        line = f"{hand:<6} {channel:<8}" + "".join(f"{v:>11}" for v in values)
        return f"{line}   {held}".rstrip()

    lines = [row("hand", "channel", ("open/up", "fist/in", "threshold", "margin", "hyst."), "held")]
    for hand, c in found.items():
        t = c.thresholds
        for k, finger in enumerate(FINGERS):
            mm = (c.open_m[k], c.fist_m[k], t.finger_m[k], c.finger_margin_m[k])
            values = [f"{1e3 * v:.1f} mm" for v in (*mm, t.finger_hysteresis_m)]
            held = f"open {c.held['open']:.0%}, fist {c.held['fist']:.0%}" if k == 0 else ""
            lines.append(row(hand, finger, values, held))
        rad = (c.thumb_up_rad, c.thumb_in_rad, t.thumb_rad[c.thumb_axis], c.thumb_margin_rad)
        values = [f"{v:.3f} rad" for v in (*rad, t.thumb_hysteresis_rad)]
        held = f"in {c.held['thumb_in']:.0%}, up {c.held['thumbs_up']:.0%}"
        lines.append(row(hand, f"thumb {'xyz'[c.thumb_axis]}", values, held))
    lines.append(
        "open/up, fist/in: the poses' medians (thumb: thumbs-up, folded in; on the axis that "
        "separates them most, the other axes' thresholds are -pi); margin: from the threshold "
        "to either median; hyst.: the hysteresis; held: the cue's samples that read as its "
        f"pose (>= {MIN_HELD_FRACTION:.0%} needed)"
    )
    return tuple(lines)


# The segments' world orientations in the two IMU reference poses (docs/inputs.md, "A real
# subject, step by step"): arms stretched forward, palms down; hanging down (90° about y).
FORWARD = {"upper_arm": (1.0, 0.0, 0.0, 0.0), "forearm": (1.0, 0.0, 0.0, 0.0), "hand": (0, 1, 0, 0)}
DOWN = {s: quat_mul(axis_angle_to_quat([0, 1, 0], math.pi / 2), q) for s, q in FORWARD.items()}
GESTURE_CUES = {"rest": Gesture.REST, "fist": Gesture.FIST, "spread": Gesture.SPREAD}
A_MAX_HOLD_S = 0.2  # a_max: the level each channel held this long (docs/inputs.md)


class ArmbandCalibration:
    """000's armbands, per arm (module docstring)."""

    cues = (
        Cue("forward", "both arms stretched forward, palms down"),
        Cue("down", "both arms hanging down, relaxed"),
        Cue("stiffen", "both arms stiffened as hard as you can (co-contract, do not move)"),
        Cue("rest", "forearms relaxed, hands at rest"),
        Cue("fist", "both hands in a fist"),
        Cue("spread", "both hands' fingers spread"),
        Cue("wrist_flexion", "both wrists flexed (palms towards the forearms)"),
        Cue("wrist_extension", "both wrists extended (backs of the hands up)"),
    )

    def __init__(self, sample_period_s: float) -> None:
        self.sample_period_s = sample_period_s

    def fit(self, frames: Mapping[str, np.ndarray], names: Sequence[str]) -> CalibrationResult:
        index = {n: i for i, n in enumerate(names)}
        found = {}
        for side in SIDES:

            def cols(prefix: str, axes: Sequence[str]) -> list[int]:
                return [index[f"{prefix}/{a}"] for a in axes]

            upper = cols(f"{side}/upper_arm_emg", [str(i) for i in range(8)])
            fore = cols(f"{side}/forearm_emg", [str(i) for i in range(8)])
            imu = {seg: cols(f"{side}/{seg}_imu", "wxyz") for seg in SEGMENTS}
            try:
                readings = {
                    pose: {seg: _mean_quat(pose, frames[pose][:, imu[seg]]) for seg in SEGMENTS}
                    for pose in ("forward", "down")
                }
                mounting = calibrate_mounting(
                    readings["forward"], FORWARD, (readings["down"], DOWN)
                )
                gestures = [_finite(cue, frames[cue][:, fore]) for cue in GESTURE_CUES]
                labels = np.concatenate(
                    [
                        np.full(len(g), int(label))
                        for g, label in zip(gestures, GESTURE_CUES.values(), strict=True)
                    ]
                )
                found[side] = ArmCalibration.from_recordings(
                    _finite("stiffen", frames["stiffen"][:, upper]),
                    np.vstack(gestures),
                    labels,
                    mounting,
                    settle_samples=0,
                    a_max_hold_samples=max(1, round(A_MAX_HOLD_S / self.sample_period_s)),
                    rest_upper_arm_emg=_finite("down", frames["down"][:, upper]),
                    other_motions=[
                        _finite(cue, frames[cue][:, fore])
                        for cue in ("wrist_flexion", "wrist_extension")
                    ],
                )
            except ValueError as exc:
                raise ValueError(f"{side} arm: {exc}") from None
        config = MyoConfig(left=found["left"], right=found["right"])
        return CalibrationResult({"operator": config}, _armband_report(found))


def _finite(cue: str, x: np.ndarray) -> np.ndarray:
    """The cue's (T, n) samples without a non-finite row (mocap_triggers.valid_samples)."""
    return valid_samples(f"{cue} cue", x, x.shape[1])


def _mean_quat(cue: str, q: np.ndarray) -> np.ndarray:
    """The mean orientation of a held pose's quaternion samples (signs aligned to the first)."""
    q = _finite(cue, q)
    q = q * np.where(q @ q[0] < 0.0, -1.0, 1.0)[:, None]
    mean = q.mean(axis=0)
    return mean / np.linalg.norm(mean)


def _armband_report(found: Mapping[str, ArmCalibration]) -> tuple[str, ...]:
    lines = []
    for side, c in found.items():
        g, m = c.gestures, c.mounting
        lines.append(
            f"{side}: upper arm a_rest {c.a_rest:.4g}, a_max {c.a_max:.4g} (margin "
            f"{c.a_max - c.a_rest:.4g}); forearm close channel {g.close_channel}, extend "
            f"channel {g.extend_channel}, th_min {g.th_min:.4g}, th_max {g.th_max:.4g}, "
            f"{len(g.other_patterns)} other motions"
        )
        lines.append(
            f"{side}: IMU headings "
            + ", ".join(
                f"{seg} {math.degrees(getattr(m, f'{seg}_heading_rad')):.1f}°" for seg in SEGMENTS
            )
        )
    lines.append("(full-scale envelope units; docs/inputs.md, 'A real subject, step by step')")
    return tuple(lines)


PLANS: dict[type, Callable[[gym.Env], CuedCalibration]] = {
    MocapGloves: lambda env: SuitCalibration(),
    MyoArmbands: lambda env: ArmbandCalibration(float(env.unwrapped.dt)),
}


def plan_for(env: gym.Env) -> CuedCalibration:
    """The cued calibration of ``env``'s interface; a ValueError when it has none here."""
    interface = env.unwrapped.interface
    plan = PLANS.get(type(interface))
    if plan is None:
        have = ", ".join(c.__name__ for c in PLANS)
        raise ValueError(
            f"{type(interface).__name__} has no guided calibration (interfaces with one: {have})"
        )
    return plan(env)


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def run_calibration(
    env: gym.Env,
    source: ChannelSource,
    schedule: CueSchedule | None = None,
    *,
    say: Callable[[str], None] = _stderr,
    realtime: bool | None = None,
) -> tuple[CalibrationResult, ChannelRecording]:
    """Cue the operator through ``env``'s interface's poses (module docstring), reading
    ``source`` (reset here, bound to ``env``); returns the fit and every frame read (stamped
    k·dt, the env's channel order: what ``--record`` writes). ``say`` gets the cues and the
    countdown; ``realtime`` (default ``source.live``) paces the reads to the wall clock.
    :func:`read_cued_session` and the plan's ``fit`` are its two halves (the command line
    writes the frames between them, so a refused fit keeps what was read)."""
    holds, recording = read_cued_session(env, source, schedule, say=say, realtime=realtime)
    return plan_for(env).fit(holds, env.unwrapped.action_names), recording


def read_cued_session(
    env: gym.Env,
    source: ChannelSource,
    schedule: CueSchedule | None = None,
    *,
    say: Callable[[str], None] = _stderr,
    realtime: bool | None = None,
) -> tuple[dict[str, np.ndarray], ChannelRecording]:
    """The cued session of :func:`run_calibration` without the fit: per cue, its hold's
    frames after the settle (what the plan fits), and every frame read."""
    schedule = schedule if schedule is not None else CueSchedule()
    plan = plan_for(env)
    u = env.unwrapped
    dt = float(u.dt)
    source.reset(env)
    check_channel_names(source.action_names, u.action_names, type(source).__name__)
    index = {name: i for i, name in enumerate(source.action_names)}
    order = np.array([index[name] for name in u.action_names])
    countdown, hold, _ = schedule.steps(dt)
    total = len(plan.cues) * (countdown + hold)
    if source.n_steps is not None and source.n_steps < total:
        raise ValueError(
            f"the recording covers {source.n_steps * dt:.2f} s, the cued session takes "
            f"{total * dt:.2f} s ({len(plan.cues)} cues of {schedule.countdown_s:g} s countdown "
            f"+ {schedule.hold_s:g} s hold): record the whole session, or pass its schedule"
        )
    paced = source.live if realtime is None else realtime
    rows = np.empty((total, len(u.action_names)))
    per_second = round(1.0 / dt)
    start = time.perf_counter()
    for k in range(total):
        i, j = divmod(k, countdown + hold)
        cue = plan.cues[i]
        if j == 0:
            say(f"cue {i + 1}/{len(plan.cues)}: {cue.instruction} (hold {schedule.hold_s:g} s)")
        if j < countdown and (countdown - j) % per_second == 0:
            say(f"  {(countdown - j) // per_second} ...")
        if j == countdown:
            say(f"  hold: {cue.instruction}")
        if paced:
            due = start + k * dt
            now = time.perf_counter()
            if now < due:
                time.sleep(due - now)
        rows[k] = np.asarray(source.read(k * dt), dtype=np.float64)[order]
    say("done")
    windows = schedule.holds(len(plan.cues), dt)
    holds = {cue.name: rows[held] for cue, held in zip(plan.cues, windows, strict=True)}
    return holds, ChannelRecording(np.arange(total) * dt, rows, tuple(u.action_names))
