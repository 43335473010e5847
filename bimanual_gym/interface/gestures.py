"""Fist / finger-spread recognition from two forearm sEMG channels, 000 §II-C.

Which gesture is which. The text of 000 §II-C says a fist is detected if a_c > a_e and a finger
spread if a_e > a_c; the comments of its pseudo-code say the opposite (spread in the a_c > a_e
branch). We follow the text, and read the subscripts as their letters suggest: a_c is the
*closing* channel (dominant in a fist) and a_e the *extending* channel (dominant in a finger
spread). The paper names both electrodes after flexors (digitorum superficialis and carpi
radialis), which cannot give an extending channel, so the muscle names are not used: a short
labelled recording (:func:`calibrate_gestures`) picks which armband channels play each role,
as the armband's rotation on the forearm differs every time it is put on.

Electrode contact. 000 compares the raw activities (a_c > a_e). A pod pressed harder on the
skin reads every activity larger, so with uneven contact a finger spread's cross-talk on the
closing pod can outweigh the extending pod and read as a fist. The calibration therefore also
measures ``close_weight`` = L_e / L_c, the ratio of the extending channel's level in a spread to
the closing channel's level in a fist, and the relay decides FIST when close_weight · a_c > a_e:
each channel relative to its own gesture (weight 1, the default, is 000's comparison).

Motions that are none of the gestures (an extension of 000). 000 relies on th_max alone to
ignore wrist movements ("usually with low activity levels"); on real armbands a wrist flexion
crosses th_max and reads as a spread every time (issue 12), and in ``SynergisticSingleArm`` a
left spread switches the control mode. With a few other motions recorded (``other_motions`` of
:func:`calibrate_gestures`: e.g. wrist flexion and extension), the calibration keeps each
class's pattern — the unit direction of its 8-pod envelope above the resting level — and the
relay reports :attr:`Gesture.OTHER` (no command) when an active forearm's pattern is closer, in
cosine, to an other motion's than to the fist's and the spread's. Without other motions the
relay is 000's.

Default channels (no calibration given): an armband has 8 pods evenly around the forearm and the
finger flexors and extensors lie on opposite (palmar and dorsal) sides, so the simulated
operator's closing muscles sit under pod ``DEFAULT_CLOSE_CHANNEL`` = 0 and its extending muscles
under the opposite pod ``DEFAULT_EXTEND_CHANNEL`` = 4.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.emg import MYO_N_CHANNELS

DEFAULT_CLOSE_CHANNEL = 0
DEFAULT_EXTEND_CHANNEL = 4
# Envelope thresholds [full-scale units] of the default (uncalibrated) relay, from the amplitudes
# real Myo armbands give through the front end of interface/emg.py: fists reach 0.10-0.16 of full
# scale and a relaxed forearm's pods rest at 0.01-0.03 (real sessions, issue 12; the int8 raw
# stream uses a small part of its range). th_max at 0.06, 2x the highest resting level and 0.6x
# the weakest fist; th_min half of it, as in the calibration's 0.5 / 0.25 of the span.
DEFAULT_TH_MAX = 0.06
DEFAULT_TH_MIN = 0.03


class Gesture(enum.IntEnum):
    """Hand gesture recognised by :class:`GestureRelay` (000 §II-C)."""

    REST = 0
    FIST = 1
    SPREAD = 2
    OTHER = 3  # forearm active in a pattern of none of the gestures (e.g. wrist flexion)


# The gestures a calibration recording is labelled with, in the label convention of this package
# (REST 0, FIST 1, SPREAD 2; other EMG datasets number them otherwise, e.g. close 0, open 1, rest 2:
# see ``label_convention`` of :func:`calibrate_gestures`).
LABELLED = (Gesture.REST, Gesture.FIST, Gesture.SPREAD)
_CONVENTION = ", ".join(f"{g.name} {int(g)}" for g in LABELLED)


@dataclass(frozen=True)
class GestureCalibration:
    """Channels and hysteresis thresholds of :class:`GestureRelay`.

    ``extend_channel`` / ``close_channel``: forearm armband channels giving a_e / a_c (indices in
    [0, 8)); ``th_max`` / ``th_min``: the relay's resting and holding thresholds th_max, th_min of
    000 §II-C [envelope full-scale units], 0 ≤ th_min < th_max; ``close_weight`` > 0: a gesture
    is a FIST when close_weight · a_c > a_e (module docstring; 1 is 000's a_c > a_e).

    Other motions (module docstring; all empty: 000's relay): ``rest_envelope`` the resting
    level of each of the 8 pods [full-scale units]; ``fist_pattern``, ``spread_pattern`` and
    each of ``other_patterns`` a unit, non-negative 8-vector, the direction of that motion's
    envelope above ``rest_envelope``.
    """

    extend_channel: int = DEFAULT_EXTEND_CHANNEL
    close_channel: int = DEFAULT_CLOSE_CHANNEL
    th_max: float = DEFAULT_TH_MAX
    th_min: float = DEFAULT_TH_MIN
    close_weight: float = 1.0
    rest_envelope: tuple[float, ...] = ()
    fist_pattern: tuple[float, ...] = ()
    spread_pattern: tuple[float, ...] = ()
    other_patterns: tuple[tuple[float, ...], ...] = ()

    def __post_init__(self) -> None:
        for name in ("extend_channel", "close_channel"):
            ch = getattr(self, name)
            if not (isinstance(ch, int | np.integer) and 0 <= ch < MYO_N_CHANNELS):
                raise ValueError(f"{name} must be an int in [0, {MYO_N_CHANNELS}), got {ch!r}")
        if self.extend_channel == self.close_channel:
            raise ValueError(
                f"extend_channel and close_channel must differ, both {self.close_channel}"
            )
        if not (math.isfinite(self.th_min) and math.isfinite(self.th_max)):
            raise ValueError("th_min and th_max must be finite")
        if not (math.isfinite(self.close_weight) and self.close_weight > 0.0):
            raise ValueError(f"close_weight must be finite and > 0, got {self.close_weight!r}")
        if not 0.0 <= self.th_min < self.th_max:
            raise ValueError(
                f"need 0 <= th_min < th_max, got th_min={self.th_min}, th_max={self.th_max}"
            )
        if not self.other_patterns:
            if self.rest_envelope or self.fist_pattern or self.spread_pattern:
                raise ValueError(
                    "rest_envelope, fist_pattern and spread_pattern only serve other_patterns "
                    "(none given): leave them empty, or calibrate with other_motions"
                )
            return
        rest = np.asarray(self.rest_envelope, dtype=float)
        if rest.shape != (MYO_N_CHANNELS,) or not (np.all(np.isfinite(rest)) and rest.min() >= 0):
            raise ValueError(
                f"rest_envelope must be {MYO_N_CHANNELS} finite levels >= 0, got "
                f"{self.rest_envelope!r}"
            )
        named = [("fist_pattern", self.fist_pattern), ("spread_pattern", self.spread_pattern)]
        named += [(f"other_patterns[{k}]", p) for k, p in enumerate(self.other_patterns)]
        for name, pattern in named:
            p = np.asarray(pattern, dtype=float)
            if (
                p.shape != (MYO_N_CHANNELS,)
                or not np.all(np.isfinite(p))
                or p.min() < 0.0
                or abs(float(np.linalg.norm(p)) - 1.0) > 1e-6
            ):
                raise ValueError(
                    f"{name} must be a unit vector of {MYO_N_CHANNELS} non-negative numbers, "
                    f"got {pattern!r}"
                )

    def envelope_for(self, gesture: Gesture) -> np.ndarray:
        """Forearm envelopes (8,) [full-scale units] that a relay with this calibration reads as
        ``gesture`` (REST, FIST or SPREAD): what an input device that holds a gesture (gamepad,
        SpaceMouse) sends. The resting level (``rest_envelope``, else 0) plus, for a gesture,
        its pattern (with other motions calibrated; else its channel alone) scaled so that its
        dominant channel reads 2 th_max."""
        if gesture not in LABELLED:
            raise ValueError(f"no envelope for {gesture!r}; valid: {[g.name for g in LABELLED]}")
        base = np.array(self.rest_envelope) if self.rest_envelope else np.zeros(MYO_N_CHANNELS)
        if gesture == Gesture.REST:
            return base
        channel = self.close_channel if gesture == Gesture.FIST else self.extend_channel
        if self.other_patterns:
            fist = gesture == Gesture.FIST
            pattern = np.array(self.fist_pattern if fist else self.spread_pattern)
        else:
            pattern = np.eye(MYO_N_CHANNELS)[channel]
        level = 2.0 * self.th_max
        return base + max(0.0, level - base[channel]) / max(pattern[channel], 1e-3) * pattern


class GestureRelay:
    """The hysteresis relay of 000 §II-C.

    The threshold th starts at th_max. Each update: if a_e > th or a_c > th, th becomes th_min and
    the gesture is FIST if w a_c > a_e (w = ``close_weight``, 1 uncalibrated), else SPREAD (the
    text of 000 §II-C, see the module docstring); otherwise th becomes th_max and the hand is at
    REST.
    """

    def __init__(self, calibration: GestureCalibration | None = None) -> None:
        self.calibration = calibration if calibration is not None else GestureCalibration()
        c = self.calibration
        self._rest = list(c.rest_envelope)
        # The patterns the active forearm is compared with: fist and spread first.
        self._patterns = (
            [list(c.fist_pattern), list(c.spread_pattern), *map(list, c.other_patterns)]
            if c.other_patterns
            else []
        )
        self.reset()

    def reset(self) -> None:
        """Back to the resting state: th = th_max, gesture REST."""
        self._threshold = self.calibration.th_max
        self._gesture = Gesture.REST

    @property
    def threshold(self) -> float:
        """Current threshold th [full-scale units]: th_max at rest, th_min during a gesture."""
        return self._threshold

    @property
    def gesture(self) -> Gesture:
        """The gesture returned by the last update (REST after reset)."""
        return self._gesture

    def update(self, a_e: float, a_c: float, forearm: list[float] | None = None) -> Gesture:
        """One relay step on the extending (a_e) and closing (a_c) activities [full-scale units].

        ``forearm``: all 8 envelopes of the sample; needed (and only read) when the
        calibration has other motions' patterns, which can turn an active forearm into OTHER.
        """
        if a_e > self._threshold or a_c > self._threshold:
            self._threshold = self.calibration.th_min
            self._gesture = (
                Gesture.FIST if self.calibration.close_weight * a_c > a_e else Gesture.SPREAD
            )
            if self._patterns and self._is_other(forearm):
                self._gesture = Gesture.OTHER
        else:
            self._threshold = self.calibration.th_max
            self._gesture = Gesture.REST
        return self._gesture

    def _is_other(self, forearm: list[float] | None) -> bool:
        """Is the pattern above rest nearer (cosine) an other motion's than both gestures'?"""
        if forearm is None or len(forearm) != MYO_N_CHANNELS:
            raise ValueError(
                f"this calibration has other motions' patterns: update() needs all "
                f"{MYO_N_CHANNELS} forearm envelopes (forearm=...)"
            )
        above = [max(0.0, a - r) for a, r in zip(forearm, self._rest, strict=True)]
        # The norm of `above` divides every similarity alike: compare the dot products.
        scores = [
            sum(p * x for p, x in zip(pattern, above, strict=True)) for pattern in self._patterns
        ]
        return max(scores[2:]) > max(scores[0], scores[1])

    def update_from_envelope(self, forearm_envelope: np.ndarray) -> Gesture:
        """:meth:`update` on the calibrated channels of a forearm envelope, shape (8,)."""
        if len(forearm_envelope) != MYO_N_CHANNELS:
            raise ValueError(
                f"forearm_envelope must have {MYO_N_CHANNELS} channels, got {len(forearm_envelope)}"
            )
        c = self.calibration
        return self.update(
            float(forearm_envelope[c.extend_channel]),
            float(forearm_envelope[c.close_channel]),
            [float(v) for v in forearm_envelope] if self._patterns else None,
        )


SETTLE_SAMPLES = 100  # 0.5 s of 200 Hz envelopes: reaction to a cue + the envelope's rise


def calibrate_gestures(
    envelopes: np.ndarray,
    labels: np.ndarray,
    *,
    settle_samples: int = SETTLE_SAMPLES,
    other_motions: Sequence[np.ndarray] = (),
    label_convention: Mapping[int, Gesture | str] | None = None,
) -> GestureCalibration:
    """Channels and thresholds from a short labelled recording of rest, fist and spread.

    The first ``settle_samples`` samples of each labelled segment (after every label change,
    and at the start) are left out: labels are the cues the user followed, and the hand moves a
    reaction time (0.2-0.3 s) later while the envelope rises or decays over about 1/low-pass
    (0.25 s at 4 Hz), so those samples belong to neither state. The default, 100, is 0.5 s at
    the Myo's 200 Hz; 0 uses every sample (labels that mark exactly what the muscles did).

    - close_channel: argmax over channels of (mean during FIST - mean during SPREAD);
    - extend_channel: argmax of (mean during SPREAD - mean during FIST) over the other channels;
    - rest level: 95th percentile of max(a_e, a_c) during REST;
    - gesture level: 25th percentile of the gesture's dominant channel (a_c in FIST, a_e in
      SPREAD), the lower of the two gestures', so that the weaker gesture still triggers;
    - th_max = rest + 0.5 (gesture - rest), th_min = rest + 0.25 (gesture - rest);
    - close_weight = L_e / L_c, the medians of a_e during SPREAD and of a_c during FIST;
    - with ``other_motions`` (module docstring): rest_envelope = each pod's median during REST,
      and each pattern the unit direction of the mean of max(a - rest_envelope, 0) over the
      motion's samples in which the relay is active (a_e or a_c above th_min; all of them when
      none is). An other motion whose pattern is within 0.1 rad of the fist's or the spread's
      cannot be told apart and is refused.

    Args:
        envelopes: shape (T, 8), forearm envelopes [full-scale units].
        labels: shape (T,), the gesture the user was asked to hold at each sample: REST 0,
            FIST 1, SPREAD 2 (:class:`Gesture`), or the recording's own numbers with
            ``label_convention``.
        settle_samples: samples dropped at the start of each segment (see above), >= 0.
        other_motions: envelopes (T_k, 8) of other hand or wrist motions, one held motion each
            (their first ``settle_samples`` samples dropped), e.g. wrist flexion, extension.
        label_convention: the recording's label numbers → gesture (a :class:`Gesture` or its
            name), e.g. ``{0: "FIST", 1: "SPREAD", 2: "REST"}`` for a dataset numbering close 0,
            open 1, rest 2.
    """
    a = np.asarray(envelopes, dtype=float)
    lab = np.asarray(labels)
    if a.ndim != 2 or a.shape[1] != MYO_N_CHANNELS:
        raise ValueError(f"envelopes must have shape (T, {MYO_N_CHANNELS}), got {a.shape}")
    if lab.shape != (a.shape[0],):
        raise ValueError(f"labels must have shape ({a.shape[0]},), got {lab.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError("envelopes must be finite and non-negative")
    seen = {int(v): int(n) for v, n in zip(*np.unique(lab, return_counts=True), strict=True)}
    seen_text = ", ".join(f"{v}: {n} samples" for v, n in seen.items())
    if label_convention is not None:
        lab = _relabel(lab, label_convention, seen)
    valid = [int(g) for g in LABELLED]
    if not np.all(np.isin(lab, valid)):
        raise ValueError(
            f"labels must be Gesture values {valid} ({_CONVENTION}), got {sorted(seen)}; a "
            "recording numbered otherwise needs label_convention={its number: gesture name}"
        )
    if not (isinstance(settle_samples, int | np.integer) and settle_samples >= 0):
        raise ValueError(f"settle_samples must be an int >= 0, got {settle_samples!r}")
    missing = [g.name for g in LABELLED if not np.any(lab == g)]
    if missing:
        raise ValueError(
            f"calibration recording lacks samples of {', '.join(missing)} (labels seen: "
            f"{seen_text}; expected {_CONVENTION})"
        )
    # Samples since the segment began (a segment: a run of one label).
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    since_start = np.arange(lab.size) - np.repeat(starts, np.diff(np.r_[starts, lab.size]))
    settled = since_start >= settle_samples
    masks = {g: (lab == g) & settled for g in LABELLED}
    short = [g.name for g, m in masks.items() if not m.any()]
    if short:
        raise ValueError(
            f"no {', '.join(short)} sample is held longer than settle_samples={settle_samples}: "
            "hold each gesture longer, or lower settle_samples"
        )

    fist, spread, rest = a[masks[Gesture.FIST]], a[masks[Gesture.SPREAD]], a[masks[Gesture.REST]]
    means = {g: a[m].mean(axis=0) for g, m in masks.items()}
    quietest = min(means, key=lambda g: float(means[g].sum()))
    hint = (
        f" (labels seen: {seen_text}; expected {_CONVENTION}"
        + (
            f"; the samples labelled {quietest.name} ({int(quietest)}) are the quietest, not "
            "those labelled REST: a recording in another label convention (e.g. close 0, open "
            "1, rest 2) needs label_convention"
            if quietest != Gesture.REST
            else ""
        )
        + ")"
    )
    fist_minus_spread = fist.mean(axis=0) - spread.mean(axis=0)
    close = int(np.argmax(fist_minus_spread))
    others = -fist_minus_spread
    others[close] = -np.inf
    extend = int(np.argmax(others))
    if not (fist_minus_spread[close] > 0.0 and others[extend] > 0.0):
        raise ValueError(
            "fist and spread are not separable: no channel is more active in each" + hint
        )

    rest_level = float(np.percentile(np.maximum(rest[:, extend], rest[:, close]), 95.0))
    gesture_level = min(
        float(np.percentile(fist[:, close], 25.0)), float(np.percentile(spread[:, extend], 25.0))
    )
    if not gesture_level > rest_level:
        raise ValueError(
            f"gestures not separable from rest: gesture level {gesture_level:.4g} <= "
            f"rest level {rest_level:.4g} [full-scale units]" + hint
        )
    span = gesture_level - rest_level
    th_min = rest_level + 0.25 * span
    patterns: dict[str, tuple[float, ...]] = {}
    if other_motions:
        rest_envelope = np.median(rest, axis=0)
        motions = []
        for k, motion in enumerate(other_motions):
            m = np.asarray(motion, dtype=float)
            if m.ndim != 2 or m.shape[1] != MYO_N_CHANNELS or m.shape[0] <= settle_samples:
                raise ValueError(
                    f"other_motions[{k}] must have shape (T, {MYO_N_CHANNELS}) with T > "
                    f"settle_samples={settle_samples}, got {m.shape}"
                )
            if not np.all(np.isfinite(m)) or np.any(m < 0.0):
                raise ValueError(f"other_motions[{k}] must be finite and non-negative")
            motions.append(m[settle_samples:])
        units = [
            _pattern(x, rest_envelope, th_min, close, extend) for x in (fist, spread, *motions)
        ]
        for k, u in enumerate(units[2:]):
            for name, g in (("FIST", units[0]), ("SPREAD", units[1])):
                if math.acos(min(1.0, float(u @ g))) < 0.1:
                    raise ValueError(
                        f"other_motions[{k}] has the pattern of a {name} (within 0.1 rad): it "
                        "cannot be told apart; record a motion that is not a gesture"
                    )
        patterns = {
            "rest_envelope": tuple(float(v) for v in rest_envelope),
            "fist_pattern": tuple(float(v) for v in units[0]),
            "spread_pattern": tuple(float(v) for v in units[1]),
            "other_patterns": tuple(tuple(float(v) for v in u) for u in units[2:]),
        }
    return GestureCalibration(
        extend_channel=extend,
        close_channel=close,
        th_max=rest_level + 0.5 * span,
        th_min=th_min,
        close_weight=float(np.median(spread[:, extend]) / np.median(fist[:, close])),
        **patterns,
    )


def _pattern(x: np.ndarray, rest: np.ndarray, th_min: float, close: int, extend: int) -> np.ndarray:
    """Unit direction of the mean envelope above rest over the samples the relay acts on."""
    active = (x[:, close] > th_min) | (x[:, extend] > th_min)
    above = np.maximum(x[active] if active.any() else x, rest) - rest
    mean = above.mean(axis=0)
    norm = float(np.linalg.norm(mean))
    if norm <= 0.0:
        raise ValueError("a motion of the calibration is no more active than rest on any pod")
    return mean / norm


def _relabel(lab: np.ndarray, convention: Mapping[int, Gesture | str], seen: dict) -> np.ndarray:
    """The recording's labels in this package's convention (REST 0, FIST 1, SPREAD 2)."""
    names = {g.name: g for g in LABELLED}
    mapping = {}
    for number, gesture in convention.items():
        g = names.get(gesture.upper()) if isinstance(gesture, str) else gesture
        if g not in LABELLED:
            raise ValueError(
                f"label_convention[{number!r}] = {gesture!r} is not a gesture; valid: "
                f"{', '.join(names)}"
            )
        mapping[int(number)] = int(g)
    unmapped = sorted(set(seen) - set(mapping))
    if unmapped:
        raise ValueError(
            f"labels {unmapped} are not in label_convention {dict(convention)!r} (labels seen: "
            f"{sorted(seen)})"
        )
    out = np.empty(lab.shape, dtype=int)
    for number, g in mapping.items():
        out[lab == number] = g
    return out
