"""The Omni's force feedback: the tool's F/T force low-pass filtered, scaled and saturated
(003 §IV-C.2, the haptic assistance's force on the Omni). The Omni's gimbal is passive, so
torques are not rendered.

Bad input: a non-finite F/T force holds the rendered force and flags the sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.emg import butterworth2
from bimanual_gym.interface.haptic._validate import check_nonneg, check_positive
from bimanual_gym.interface.haptic.channels import OMNI_MAX_FORCE_N
from bimanual_gym.interface.haptic.field import saturate_list


@dataclass(frozen=True)
class OmniFeedbackConfig:
    """003 §IV-C.2: "filtered using a low-pass discrete filter ... only a negligible time delay
    ... After the filtering, the signal is scaled"; no numbers given. Ours: 2nd-order
    Butterworth low-pass (:func:`~bimanual_gym.interface.emg.butterworth2`), ``force_cutoff_hz``
    = 10 Hz at the env's operator rate (50 Hz): the group delay at DC, √2 / (2π f_c) ≈ 23 ms, is
    about one operator step, and the hand's voluntary force modulation lies below ≈ 5 Hz.
    ``force_scale`` = 0.2: the 15 N upper force bound of T2 renders as 3 N, just under the
    Omni's ``max_force_n`` = 3.3 N, where it saturates."""

    force_scale: float = 0.2
    force_cutoff_hz: float = 10.0
    max_force_n: float = OMNI_MAX_FORCE_N

    def __post_init__(self) -> None:
        check_positive(self, ("force_cutoff_hz", "max_force_n"))
        check_nonneg(self, ("force_scale",))


class ForceFeedback:
    """F/T force → force rendered on the Omni: low-pass, scale, saturate (003 §IV-C.2).

    A :func:`butterworth2` low-pass per axis (direct form II transposed, starting from rest),
    then × ``scale`` and saturation of the norm at ``max_force_n``. Input: the contact force on
    the tool [N] (what the operator should feel), in the frame the device renders in (3,).
    """

    def __init__(
        self, cutoff_hz: float, sample_rate_hz: float, scale: float, max_force_n: float
    ) -> None:
        if not cutoff_hz < 0.5 * sample_rate_hz:
            raise ValueError(
                f"force_cutoff_hz {cutoff_hz} must be below Nyquist ({0.5 * sample_rate_hz} Hz)"
            )
        b, a = butterworth2("lowpass", cutoff_hz, sample_rate_hz)
        self._b = tuple(float(v) for v in b)
        self._a = (float(a[1]), float(a[2]))
        self.scale = scale
        self.max_force_n = max_force_n
        self.reset()

    @classmethod
    def from_config(cls, config: OmniFeedbackConfig, sample_period_s: float) -> ForceFeedback:
        """The filter of ``config`` at the device's sample period [s] (the env's ``dt``)."""
        return cls(
            config.force_cutoff_hz, 1.0 / sample_period_s, config.force_scale, config.max_force_n
        )

    def reset(self) -> None:
        self._z1 = [0.0, 0.0, 0.0]
        self._z2 = [0.0, 0.0, 0.0]
        self._rendered = np.zeros(3)

    def update(self, force_n: np.ndarray) -> tuple[np.ndarray, bool]:
        """One sample → (rendered force [N], (3,); True when the input was a dropout)."""
        x = np.asarray(force_n, dtype=float)
        if x.shape != (3,):
            raise ValueError(f"force_n must have shape (3,), got {x.shape}")
        xs = x.tolist()
        if not all(map(math.isfinite, xs)):
            return self._rendered.copy(), True
        # Plain floats per axis (it runs every step on a 3-vector): the same IEEE operations in
        # the same order as the vector form y = b0 x + z1, z1 = b1 x − a1 y + z2,
        # z2 = b2 x − a2 y.
        b0, b1, b2 = self._b
        a1, a2 = self._a
        scale = self.scale
        y = [b0 * xi + z1 for xi, z1 in zip(xs, self._z1, strict=True)]
        self._z1 = [b1 * xi - a1 * yi + z2 for xi, yi, z2 in zip(xs, y, self._z2, strict=True)]
        self._z2 = [b2 * xi - a2 * yi for xi, yi in zip(xs, y, strict=True)]
        self._rendered = np.array(saturate_list([scale * yi for yi in y], self.max_force_n))
        return self._rendered.copy(), False
