"""Checks shared by the haptic family's frozen configs (named exceptions, values in the text)."""

from __future__ import annotations

import math

import numpy as np


def check_vec3(name: str, value: tuple[float, ...], positive: bool) -> None:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or (positive and not np.all(v > 0.0)):
        kind = "positive " if positive else ""
        raise ValueError(f"{name} must be 3 finite {kind}numbers, got {value!r}")


def check_nonneg(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def check_positive(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")
