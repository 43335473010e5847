"""One parameter of a simulated subject scaled, for the studies' sensitivity tables: a float
field of a frozen dataclass, or of a nested one named ``outer.inner`` (``vision.depth_fraction``
scales the subject's :class:`~bimanual_gym.policies.perception.VisionParams`)."""

from __future__ import annotations

from dataclasses import replace
from typing import TypeVar

P = TypeVar("P")


def scale_parameter(params: P, name: str, factor: float, limit: float | None = None) -> P:
    """``params`` (a frozen dataclass) with the field ``name`` multiplied by ``factor`` and
    capped at ``limit`` (where the parameter has a range its dataclass enforces)."""
    outer, _, inner = name.partition(".")
    if inner:
        nested = scale_parameter(getattr(params, outer), inner, factor, limit)
        return replace(params, **{outer: nested})
    value = getattr(params, name) * factor
    return replace(params, **{name: value if limit is None else min(value, limit)})
