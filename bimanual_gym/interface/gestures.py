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

Default channels (no calibration given): an armband has 8 pods evenly around the forearm and the
finger flexors and extensors lie on opposite (palmar and dorsal) sides, so the simulated
operator's closing muscles sit under pod ``DEFAULT_CLOSE_CHANNEL`` = 0 and its extending muscles
under the opposite pod ``DEFAULT_EXTEND_CHANNEL`` = 4.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.emg import MYO_N_CHANNELS

DEFAULT_CLOSE_CHANNEL = 0
DEFAULT_EXTEND_CHANNEL = 4
# Envelope thresholds [full-scale units] of the default calibration: th_max well above the resting
# envelope of a relaxed forearm, th_min low enough that a held gesture does not tire the user.
DEFAULT_TH_MAX = 0.30
DEFAULT_TH_MIN = 0.15


class Gesture(enum.IntEnum):
    """Hand gesture recognised by :class:`GestureRelay` (000 §II-C)."""

    REST = 0
    FIST = 1
    SPREAD = 2


@dataclass(frozen=True)
class GestureCalibration:
    """Channels and hysteresis thresholds of :class:`GestureRelay`.

    ``extend_channel`` / ``close_channel``: forearm armband channels giving a_e / a_c (indices in
    [0, 8)); ``th_max`` / ``th_min``: the relay's resting and holding thresholds th_max, th_min of
    000 §II-C [envelope full-scale units], 0 ≤ th_min < th_max; ``close_weight`` > 0: a gesture
    is a FIST when close_weight · a_c > a_e (module docstring; 1 is 000's a_c > a_e).
    """

    extend_channel: int = DEFAULT_EXTEND_CHANNEL
    close_channel: int = DEFAULT_CLOSE_CHANNEL
    th_max: float = DEFAULT_TH_MAX
    th_min: float = DEFAULT_TH_MIN
    close_weight: float = 1.0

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


class GestureRelay:
    """The hysteresis relay of 000 §II-C.

    The threshold th starts at th_max. Each update: if a_e > th or a_c > th, th becomes th_min and
    the gesture is FIST if w a_c > a_e (w = ``close_weight``, 1 uncalibrated), else SPREAD (the
    text of 000 §II-C, see the module docstring); otherwise th becomes th_max and the hand is at
    REST.
    """

    def __init__(self, calibration: GestureCalibration | None = None) -> None:
        self.calibration = calibration if calibration is not None else GestureCalibration()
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

    def update(self, a_e: float, a_c: float) -> Gesture:
        """One relay step on the extending (a_e) and closing (a_c) activities [full-scale units]."""
        if a_e > self._threshold or a_c > self._threshold:
            self._threshold = self.calibration.th_min
            self._gesture = (
                Gesture.FIST if self.calibration.close_weight * a_c > a_e else Gesture.SPREAD
            )
        else:
            self._threshold = self.calibration.th_max
            self._gesture = Gesture.REST
        return self._gesture

    def update_from_envelope(self, forearm_envelope: np.ndarray) -> Gesture:
        """:meth:`update` on the calibrated channels of a forearm envelope, shape (8,)."""
        if len(forearm_envelope) != MYO_N_CHANNELS:
            raise ValueError(
                f"forearm_envelope must have {MYO_N_CHANNELS} channels, got {len(forearm_envelope)}"
            )
        c = self.calibration
        return self.update(
            float(forearm_envelope[c.extend_channel]), float(forearm_envelope[c.close_channel])
        )


SETTLE_SAMPLES = 100  # 0.5 s of 200 Hz envelopes: reaction to a cue + the envelope's rise


def calibrate_gestures(
    envelopes: np.ndarray, labels: np.ndarray, *, settle_samples: int = SETTLE_SAMPLES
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
    - close_weight = L_e / L_c, the medians of a_e during SPREAD and of a_c during FIST.

    Args:
        envelopes: shape (T, 8), forearm envelopes [full-scale units].
        labels: shape (T,), the :class:`Gesture` value the user was asked to hold at each sample.
        settle_samples: samples dropped at the start of each segment (see above), >= 0.
    """
    a = np.asarray(envelopes, dtype=float)
    lab = np.asarray(labels)
    if a.ndim != 2 or a.shape[1] != MYO_N_CHANNELS:
        raise ValueError(f"envelopes must have shape (T, {MYO_N_CHANNELS}), got {a.shape}")
    if lab.shape != (a.shape[0],):
        raise ValueError(f"labels must have shape ({a.shape[0]},), got {lab.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError("envelopes must be finite and non-negative")
    valid = [int(g) for g in Gesture]
    if not np.all(np.isin(lab, valid)):
        raise ValueError(f"labels must be Gesture values {valid}, got {np.unique(lab).tolist()}")
    if not (isinstance(settle_samples, int | np.integer) and settle_samples >= 0):
        raise ValueError(f"settle_samples must be an int >= 0, got {settle_samples!r}")
    missing = [g.name for g in Gesture if not np.any(lab == g)]
    if missing:
        raise ValueError(f"calibration recording lacks samples of {', '.join(missing)}")
    # Samples since the segment began (a segment: a run of one label).
    starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
    since_start = np.arange(lab.size) - np.repeat(starts, np.diff(np.r_[starts, lab.size]))
    settled = since_start >= settle_samples
    masks = {g: (lab == g) & settled for g in Gesture}
    short = [g.name for g, m in masks.items() if not m.any()]
    if short:
        raise ValueError(
            f"no {', '.join(short)} sample is held longer than settle_samples={settle_samples}: "
            "hold each gesture longer, or lower settle_samples"
        )

    fist, spread, rest = a[masks[Gesture.FIST]], a[masks[Gesture.SPREAD]], a[masks[Gesture.REST]]
    fist_minus_spread = fist.mean(axis=0) - spread.mean(axis=0)
    close = int(np.argmax(fist_minus_spread))
    others = -fist_minus_spread
    others[close] = -np.inf
    extend = int(np.argmax(others))
    if not (fist_minus_spread[close] > 0.0 and others[extend] > 0.0):
        raise ValueError("fist and spread are not separable: no channel is more active in each")

    rest_level = float(np.percentile(np.maximum(rest[:, extend], rest[:, close]), 95.0))
    gesture_level = min(
        float(np.percentile(fist[:, close], 25.0)), float(np.percentile(spread[:, extend], 25.0))
    )
    if not gesture_level > rest_level:
        raise ValueError(
            f"gestures not separable from rest: gesture level {gesture_level:.4g} <= "
            f"rest level {rest_level:.4g} [full-scale units]"
        )
    span = gesture_level - rest_level
    return GestureCalibration(
        extend_channel=extend,
        close_channel=close,
        th_max=rest_level + 0.5 * span,
        th_min=rest_level + 0.25 * span,
        close_weight=float(np.median(spread[:, extend]) / np.median(fist[:, close])),
    )
