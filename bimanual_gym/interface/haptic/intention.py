"""Intention prediction for the Falcon's orientation mode (003 §IV-C.1, "a multiple hypothesis
method, as in [40]"): which handle axis the operator means to move along.

003 gives the idea, not the algorithm. Ours: three hypotheses, one per handle axis; each one's
evidence is the handle's net travel along its axis since the map was anchored (or the last lock
ended); the leading hypothesis is accepted once its travel reaches ``min_travel_m`` and is
``dominance`` times the runner-up's. The lock lasts for one motion: until the handle rests
(slower than ``rest_speed_m_s`` for ``rest_unlock_s``: the motion is over, the next may take
another axis), the deadman is released, the mode changes or the handle leaves the lock line by
more than ``unlock_travel_m`` (the operator overpowers the field to choose another axis);
prediction then starts again from where the handle is. The lock shapes what the Falcon renders
(:mod:`~bimanual_gym.interface.haptic.field`); with ``lock_command`` the haptic assistance also
lets the commanded orientation move only about the locked axis — the limit of an operator who
yields to the field. The default (False) is the purely haptic lock of 003: the command is
eq. 12 unchanged and only the force constrains the hand.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.haptic._validate import check_nonneg, check_positive
from bimanual_gym.interface.haptic.falcon import FalconCommand, FalconMode


def predict_axis(displacement_m: np.ndarray, min_travel_m: float, dominance: float) -> int | None:
    """The handle axis (0, 1, 2) the operator means to move along, or None while undecided.

    Three hypotheses, one per axis, each with evidence |Δ_k|, the net travel along it since the
    map was anchored; the leader is accepted when |Δ_k| ≥ ``min_travel_m`` and |Δ_k| ≥
    ``dominance`` × the runner-up (see the module docstring; 003 §IV-C.1 names the method only).
    """
    evidence = [abs(d) for d in np.asarray(displacement_m, dtype=float).ravel().tolist()]
    if len(evidence) != 3:
        raise ValueError(f"displacement_m must have 3 components, got {len(evidence)}")
    order = sorted(range(3), key=evidence.__getitem__)  # stable: ties keep the lower axis first
    best, second = evidence[order[-1]], evidence[order[-2]]
    if best >= min_travel_m and best >= dominance * second:
        return order[-1]
    return None


@dataclass(frozen=True)
class IntentionConfig:
    """Ours (003 names the method only): ``min_travel_m`` = 5 mm (≈ 80× the Falcon's 400 dpi
    resolution, 0.15 rad of rotation at C = 30 rad/m), ``dominance`` = 2, ``unlock_travel_m`` =
    2 cm (where the perpendicular field, K C = 450 N/m on the handle, saturates the Falcon's
    8.9 N); a lock ends when the handle rests: slower than ``rest_speed_m_s`` = 2 cm/s (above
    the ≈ 1 cm/s of physiological tremor, below voluntary motion) for ``rest_unlock_s`` = 0.3 s
    (longer than the pauses inside one motion). ``lock_command``: module docstring."""

    min_travel_m: float = 0.005
    dominance: float = 2.0
    unlock_travel_m: float = 0.02
    rest_speed_m_s: float = 0.02
    rest_unlock_s: float = 0.3
    lock_command: bool = False

    def __post_init__(self) -> None:
        check_positive(self, ("min_travel_m", "unlock_travel_m"))
        check_nonneg(self, ("rest_speed_m_s", "rest_unlock_s"))
        if not (math.isfinite(self.dominance) and self.dominance >= 1.0):
            raise ValueError(f"dominance must be >= 1, got {self.dominance!r}")


class AxisLock:
    """The intention prediction's state over the Falcon's samples (module docstring)."""

    def __init__(self, config: IntentionConfig, sample_period_s: float) -> None:
        if not (math.isfinite(sample_period_s) and sample_period_s > 0.0):
            raise ValueError(f"sample_period_s must be finite and > 0, got {sample_period_s!r}")
        self.config = config
        self.sample_period_s = sample_period_s  # the device's: rest is judged per sample
        self.reset()

    def reset(self) -> None:
        self._origin: np.ndarray | None = None  # where the evidence is measured from
        self._clear()
        self.ended = False  # a lock ended at the last sample (not by disengaging)

    def _clear(self) -> None:
        self._last_handle: np.ndarray | None = None
        self._rest_s = 0.0
        self.axis: int | None = None  # the locked handle axis
        self.lock_handle = np.zeros(3)  # handle position [m] where it locked
        self.rpy_lock = np.zeros(3)  # the commanded Z-Y-X angles [rad] where it locked

    def update(self, command: FalconCommand) -> None:
        """One Falcon sample: predict, lock, or end the lock."""
        c = self.config
        was_locked = self.axis is not None
        self.ended = False
        if not command.engaged or command.mode is not FalconMode.ORIENTATION:
            self._clear()
            self._origin = None
            self.ended = was_locked and command.engaged
            return
        handle = command.handle_m
        if command.anchored or self._origin is None:
            self._clear()
            self._origin = handle.copy()
            self.ended = was_locked
        prev, self._last_handle = self._last_handle, handle.copy()
        step = self.sample_period_s
        if prev is not None and math.hypot(*(handle - prev).tolist()) < c.rest_speed_m_s * step:
            self._rest_s += step
        else:
            self._rest_s = 0.0
        if self.axis is not None:
            off_line = handle - self.lock_handle
            off_line[self.axis] = 0.0
            broke_away = math.hypot(*off_line.tolist()) > c.unlock_travel_m
            if broke_away or self._rest_s >= c.rest_unlock_s:
                # The operator breaks away or the motion is over: predict again from here.
                self._clear()
                self._origin = handle.copy()
                self.ended = True
                return
            return
        axis = predict_axis(handle - self._origin, c.min_travel_m, c.dominance)
        if axis is not None:
            self.axis = axis
            self.lock_handle = handle.copy()
            self.rpy_lock = command.rpy_rad.copy()
