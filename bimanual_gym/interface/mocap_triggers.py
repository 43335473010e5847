"""002 §II-B's finger triggers: fingers closed by distance (eq. 3), the thumbs-up by angle (eq. 4).

* A finger is **closed** when the distance r from its tip to the hand's centre link is below
  its threshold s (002 §II-B: "once each distance is below a tuned threshold, the finger is
  considered closed"; eq. 3 prints ``r ≥ s``, which is the open state: we follow the text).
* The **thumbs-up** holds when each Euler angle w of the thumb's end link relative to its base
  link is at or above its threshold s_thumb (eq. 4; an axis that does not matter has the
  threshold −π).
* **Hysteresis** (our extension, not in 002): a closed finger opens again only once r exceeds
  s + h, a thumbs-up ends only once an angle drops below s_thumb − h_thumb, so a finger
  hovering at its threshold does not flicker the trigger (``tests/test_mocap_gloves.py``).
* **Calibration** (002: "a tuned threshold", per user): :func:`calibrate` takes a short cued
  recording — the hand open, then a fist, then a thumbs-up — and puts each finger's threshold
  halfway between its open and closed medians, the hysteresis at a quarter of that gap; the
  thumb's likewise on the axis that separates thumbs-up from thumb-in the most. The margin of
  each threshold is the distance from it to either median (half the gap). A pose that was not
  held is refused (ValueError naming the hand's pose and finger): a fist that does not close a
  finger by 5 mm, a thumbs-up within 0.1 rad of the thumb folded in, or a cue whose valid
  samples read as its pose under the new thresholds less than :data:`MIN_HELD_FRACTION` of the
  time (the hand opened half-way through the fist, say). :func:`calibrate_with_margins` returns
  the medians and margins beside the thresholds; ``bimanual-gym calibrate``
  (:mod:`bimanual_gym.inputs.calibration`) cues a person through the poses and runs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

FINGERS = ("index", "middle", "ring", "pinky")


@dataclass(frozen=True)
class TriggerThresholds:
    """One user's trigger thresholds (module docstring).

    ``finger_m``: s per finger (index, middle, ring, pinky) [m]; ``finger_hysteresis_m``: h
    [m]; ``thumb_rad``: s_thumb per Euler axis (roll, pitch, yaw of the end link relative to
    the base link) [rad]; ``thumb_hysteresis_rad``. Defaults: our reading of an adult hand
    (finger tips 8–10 cm from the palm's centre open, 3–4 cm in a fist; the thumb's end link
    pitched up by about 1 rad in a thumbs-up), to be replaced by :func:`calibrate`.
    """

    finger_m: tuple[float, float, float, float] = (0.06, 0.06, 0.055, 0.05)
    finger_hysteresis_m: float = 0.008
    thumb_rad: tuple[float, float, float] = (-math.pi, 0.6, -math.pi)
    thumb_hysteresis_rad: float = 0.1

    def __post_init__(self) -> None:
        if len(self.finger_m) != 4 or not all(0.0 < s < 0.25 for s in self.finger_m):
            raise ValueError(f"finger_m: 4 thresholds in (0, 0.25) m, got {self.finger_m}")
        if len(self.thumb_rad) != 3 or not all(-math.pi <= s <= math.pi for s in self.thumb_rad):
            raise ValueError(f"thumb_rad: 3 angles in [-π, π], got {self.thumb_rad}")
        for name in ("finger_hysteresis_m", "thumb_hysteresis_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def fingers_closed(
    distance_m: np.ndarray, was_closed: np.ndarray, thresholds: TriggerThresholds
) -> np.ndarray:
    """eq. 3 with hysteresis: per finger, closed below s, open above s + h, else unchanged."""
    h = thresholds.finger_hysteresis_m
    return np.array(
        [
            r < s or (r <= s + h and bool(c))
            for r, s, c in zip(
                np.asarray(distance_m, dtype=float).tolist(),
                thresholds.finger_m,
                np.asarray(was_closed).tolist(),
                strict=True,
            )
        ]
    )


def thumb_up(euler_rad: np.ndarray, was_up: bool, thresholds: TriggerThresholds) -> bool:
    """eq. 4 with hysteresis: up when every angle is at or above its threshold; once up, down
    only when an angle falls below its threshold less the hysteresis."""
    margin = thresholds.thumb_hysteresis_rad if was_up else 0.0
    w = np.asarray(euler_rad, dtype=float).tolist()
    return all(wi >= si - margin for wi, si in zip(w, thresholds.thumb_rad, strict=True))


# A cue's valid samples must read as its pose (under the calibrated thresholds, without the
# hysteresis) at least this often: our choice, 4 in 5, so a blink of tracking noise passes and a
# hand that let go for a fifth of the cue does not.
MIN_HELD_FRACTION = 0.8


@dataclass(frozen=True)
class TriggerCalibration:
    """What :func:`calibrate_with_margins` found for one hand: the thresholds and the medians
    they lie between (per finger: ``open_m``, ``fist_m`` [m]; the thumb on its axis
    ``thumb_axis``: ``thumb_in_rad``, ``thumb_up_rad``), and per cue the fraction of its valid
    samples that read as its pose (``held``: open, fist, thumb_in, thumbs_up)."""

    thresholds: TriggerThresholds
    open_m: tuple[float, float, float, float]
    fist_m: tuple[float, float, float, float]
    thumb_axis: int
    thumb_in_rad: float
    thumb_up_rad: float
    held: dict[str, float]

    @property
    def finger_margin_m(self) -> tuple[float, ...]:
        """Per finger, how far each median lies from its threshold [m] (half the gap)."""
        return tuple(o - s for o, s in zip(self.open_m, self.thresholds.finger_m, strict=True))

    @property
    def thumb_margin_rad(self) -> float:
        """How far the thumbs-up's median lies above the thumb's threshold [rad]."""
        return self.thumb_up_rad - self.thresholds.thumb_rad[self.thumb_axis]


def calibrate(
    open_distances_m: np.ndarray,
    fist_distances_m: np.ndarray,
    thumb_in_rad: np.ndarray,
    thumb_up_rad: np.ndarray,
) -> TriggerThresholds:
    """One user's thresholds from a cued recording (module docstring): ``open_distances_m``
    and ``fist_distances_m`` are (samples, 4) finger distances with the hand open and in a
    fist; ``thumb_in_rad`` and ``thumb_up_rad`` (samples, 3) the thumb's angles folded in and
    in a thumbs-up. Non-finite samples (dropouts) are left out; a pose that was not held
    fails, naming it (module docstring)."""
    return calibrate_with_margins(
        open_distances_m, fist_distances_m, thumb_in_rad, thumb_up_rad
    ).thresholds


def calibrate_with_margins(
    open_distances_m: np.ndarray,
    fist_distances_m: np.ndarray,
    thumb_in_rad: np.ndarray,
    thumb_up_rad: np.ndarray,
) -> TriggerCalibration:
    """:func:`calibrate`, with the medians, margins and held fractions behind the thresholds."""
    open_x = valid_samples("open hand", open_distances_m, 4)
    fist_x = valid_samples("fist", fist_distances_m, 4)
    open_m, fist_m = np.median(open_x, axis=0), np.median(fist_x, axis=0)
    gap = open_m - fist_m
    bad = [FINGERS[i] for i in np.flatnonzero(gap <= 0.005)]
    if bad:
        raise ValueError(f"the fist does not close {bad} by 5 mm or more: recalibrate")
    in_x = valid_samples("thumb in", thumb_in_rad, 3)
    up_x = valid_samples("thumbs-up", thumb_up_rad, 3)
    thumb_in, up = np.median(in_x, axis=0), np.median(up_x, axis=0)
    axis = int(np.argmax(up - thumb_in))
    span = float(up[axis] - thumb_in[axis])
    if span <= 0.1:
        raise ValueError("the thumbs-up differs from the thumb folded in by < 0.1 rad: recalibrate")
    finger = fist_m + 0.5 * gap
    thumb = [-math.pi] * 3
    thumb[axis] = float(thumb_in[axis] + 0.5 * span)
    held = {
        "open": float(np.mean(np.all(open_x >= finger, axis=1))),
        "fist": float(np.mean(np.all(fist_x < finger, axis=1))),
        "thumb_in": float(np.mean(in_x[:, axis] < thumb[axis])),
        "thumbs_up": float(np.mean(up_x[:, axis] >= thumb[axis])),
    }
    for cue, fraction in held.items():
        if fraction < MIN_HELD_FRACTION:
            raise ValueError(
                f"the {cue.replace('_', ' ')} pose was held in only {100 * fraction:.0f} % of "
                f"its samples (at least {100 * MIN_HELD_FRACTION:.0f} % needed): hold it for the "
                "whole cue and recalibrate"
            )
    return TriggerCalibration(
        thresholds=TriggerThresholds(
            finger_m=tuple(float(v) for v in finger),  # type: ignore[arg-type]
            finger_hysteresis_m=float(0.25 * gap.min()),
            thumb_rad=tuple(thumb),  # type: ignore[arg-type]
            thumb_hysteresis_rad=0.25 * span,
        ),
        open_m=tuple(float(v) for v in open_m),  # type: ignore[arg-type]
        fist_m=tuple(float(v) for v in fist_m),  # type: ignore[arg-type]
        thumb_axis=axis,
        thumb_in_rad=float(thumb_in[axis]),
        thumb_up_rad=float(up[axis]),
        held=held,
    )


# A held pose's calibration needs at least this many valid (all-finite) samples.
MIN_VALID_SAMPLES = 5


def valid_samples(what: str, samples: np.ndarray, width: int) -> np.ndarray:
    """The finite rows of (samples, width) (a dropout's rows left out); a ValueError naming
    ``what`` when fewer than :data:`MIN_VALID_SAMPLES` remain. The one rule of every cued
    calibration (the suit's here, the armbands' in inputs/calibration.py)."""
    x = np.asarray(samples, dtype=float).reshape(-1, width)
    x = x[np.all(np.isfinite(x), axis=1)]
    if len(x) < MIN_VALID_SAMPLES:
        raise ValueError(
            f"calibration needs at least {MIN_VALID_SAMPLES} valid samples of the {what}, "
            f"got {len(x)}"
        )
    return x
