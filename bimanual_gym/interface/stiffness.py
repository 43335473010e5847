"""Tele-impedance: arm stiffness index from upper-arm sEMG and the robot stiffness it commands
(000 eq. 2-3, 6-7)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def calibrate_a_max(envelopes: np.ndarray, hold_samples: int = 1) -> float:
    """a_max = Σ_i max_t a_i(t) of 000 eq. 2, from a calibration recording.

    Args:
        envelopes: shape (T, n), the upper-arm envelopes a_i(t) [full-scale units] while the user
            stiffens the arm as much as possible (000 §IV-A).
        hold_samples: each channel's maximum is of the level it held for this many consecutive
            samples (the maximum of its running minimum over that window). 1 is eq. 2's plain
            maximum; a few tenths of a second (e.g. 40 samples at 200 Hz) keep a brief artefact
            — a cable tug, an electrode lifting — from inflating a_max, which would shrink every
            later stiffness index.

    Returns:
        a_max [full-scale units], > 0.
    """
    a = np.asarray(envelopes, dtype=float)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"envelopes must have shape (T, n) with T, n > 0, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError("envelopes contain non-finite values")
    if np.any(a < 0.0):
        raise ValueError("envelopes must be non-negative (rectified activity)")
    if not (isinstance(hold_samples, int | np.integer) and 1 <= hold_samples <= a.shape[0]):
        raise ValueError(
            f"hold_samples must be an int in [1, {a.shape[0]}] (the recording's length), "
            f"got {hold_samples!r}"
        )
    if hold_samples > 1:
        windows = np.lib.stride_tricks.sliding_window_view(a, hold_samples, axis=0)
        a = windows.min(axis=-1)  # (T - hold + 1, n): the level held over each window
    a_max = float(np.sum(np.max(a, axis=0)))
    if a_max <= 0.0:
        raise ValueError("calibration recording is all zero: no muscle activity recorded")
    return a_max


# The rest floor a_rest of a resting recording: this percentile of its summed activity, so a
# relaxed arm reads s_a = 0 (k_min) for all but its 5 % highest samples.
REST_FLOOR_PERCENTILE = 95.0


def calibrate_rest_floor(envelopes: np.ndarray) -> float:
    """a_rest: the summed activity Σ_i a_i(t) of a relaxed arm (extension of 000 eq. 2).

    Real sEMG never reads zero at rest (electrode noise, postural tone): on real Myo armbands
    the resting sum is 0.11-0.27 of a per-session a_max (issue 12), so eq. 2 alone commands
    155-236 N/m instead of k_min = 100 N/m to a relaxed arm. The floor is the
    ``REST_FLOOR_PERCENTILE`` (95th) percentile of the sum over a recording of the relaxed arm
    and is subtracted before the normalisation (:func:`stiffness_index`).

    Args:
        envelopes: shape (T, n), the upper-arm envelopes [full-scale units] of the relaxed arm.

    Returns:
        a_rest [full-scale units], >= 0.
    """
    a = np.asarray(envelopes, dtype=float)
    if a.ndim != 2 or a.size == 0:
        raise ValueError(f"envelopes must have shape (T, n) with T, n > 0, got {a.shape}")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0):
        raise ValueError("envelopes must be finite and non-negative (rectified activity)")
    return float(np.percentile(a.sum(axis=1), REST_FLOOR_PERCENTILE))


def stiffness_index(activations: np.ndarray, a_max: float, a_rest: float = 0.0) -> float:
    """Arm stiffness index s_a = (Σ_i a_i - a_rest) / (a_max - a_rest), clipped to [0, 1].

    000 eq. 2 is ``a_rest = 0`` (the default); a rest floor (:func:`calibrate_rest_floor`,
    an extension of 000) maps a relaxed arm to s_a = 0 and a maximal co-contraction still to 1.

    Eq. 3 (0 ≤ s_a ≤ 1) holds by construction only over the calibration recording; live activity
    can exceed it (a harder contraction, a shifted armband), so the index is clipped to keep eq. 3
    and with it eq. 6 within [k_min, k_max].

    Args:
        activations: shape (n,), the current envelopes a_i(t) [full-scale units].
        a_max: from :func:`calibrate_a_max` [full-scale units], > 0.
        a_rest: the rest floor [full-scale units], 0 <= a_rest < a_max.
    """
    if not 0.0 < a_max < math.inf:
        raise ValueError(f"a_max must be positive and finite, got {a_max!r}")
    if not 0.0 <= a_rest < a_max:
        raise ValueError(f"need 0 <= a_rest < a_max, got a_rest={a_rest!r}, a_max={a_max!r}")
    total = (
        float(sum(activations))
        if isinstance(activations, list)
        else float(np.asarray(activations).sum())
    )
    if not math.isfinite(total):
        raise ValueError("activations contain non-finite values")
    return min(1.0, max(0.0, (total - a_rest) / (a_max - a_rest)))


@dataclass(frozen=True)
class StiffnessRange:
    """Linear [N/m] and rotational [Nm/rad] stiffness bounds of 000 eq. 6.

    Defaults are the values of 000 §IV-A ("defined experimentally and taking in consideration the
    robots capabilities").
    """

    k_lin_min: float = 100.0
    k_lin_max: float = 600.0
    k_rot_min: float = 10.0
    k_rot_max: float = 60.0

    def __post_init__(self) -> None:
        for kind in ("lin", "rot"):
            lo, hi = getattr(self, f"k_{kind}_min"), getattr(self, f"k_{kind}_max")
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
                raise ValueError(f"need 0 < k_{kind}_min <= k_{kind}_max, got {lo!r}, {hi!r}")

    def gains(self, s_a: float) -> tuple[float, float]:
        """(k_l [N/m], k_ω [Nm/rad]) = k_min + (k_max - k_min) s_a, 000 eq. 6, for s_a in [0, 1]."""
        if not 0.0 <= s_a <= 1.0:
            raise ValueError(f"stiffness index s_a must lie in [0, 1] (000 eq. 3), got {s_a!r}")
        k_lin = self.k_lin_min + (self.k_lin_max - self.k_lin_min) * s_a
        k_rot = self.k_rot_min + (self.k_rot_max - self.k_rot_min) * s_a
        return k_lin, k_rot

    def diagonal(self, s_a: float) -> np.ndarray:
        """Diagonal of K_ee, 000 eq. 7: [k_l, k_l, k_l, k_ω, k_ω, k_ω], translation first, (6,)."""
        k_lin, k_rot = self.gains(s_a)
        return np.array([k_lin, k_lin, k_lin, k_rot, k_rot, k_rot])
