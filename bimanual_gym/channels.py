"""Flat, named channel layouts: the one place where action and observation vectors are defined.

A layout is a sequence of named groups (``left/forearm_emg`` with 8 channels, ...). It gives the
flat channel names (``left/forearm_emg/3``), the Gymnasium ``Box`` and each group's slice, so
docs, tests, recordings and LeRobot feature names all come from the same definition.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

# The operator's two sides: every per-arm channel name, operator state and robot part of a
# two-handed setup is prefixed with one of these (the one definition; import it from here).
SIDES = ("left", "right")
QUAT_AXES = ("w", "x", "y", "z")
VEC3_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class ChannelGroup:
    """A named group of channels with common bounds; ``kind`` tells how bad input is handled."""

    name: str
    labels: tuple[str, ...]
    low: float
    high: float
    kind: str = "value"  # "quat" (4 channels, wxyz), "emg" (envelopes) or "value"
    unit: str = ""

    def __post_init__(self) -> None:
        if self.kind not in ("quat", "emg", "value"):
            raise ValueError(f"unknown channel kind {self.kind!r}; valid: quat, emg, value")
        if self.kind == "quat" and self.labels != QUAT_AXES:
            raise ValueError(f"quat group {self.name!r} must have labels {QUAT_AXES}")
        if not self.low < self.high:
            raise ValueError(f"group {self.name!r}: low must be < high")

    @property
    def size(self) -> int:
        return len(self.labels)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"{self.name}/{label}" for label in self.labels)


def quat(name: str) -> ChannelGroup:
    """A unit quaternion, wxyz."""
    return ChannelGroup(name, QUAT_AXES, -1.0, 1.0, "quat")


def vec3(name: str, low: float = -np.inf, high: float = np.inf, *, unit: str = "") -> ChannelGroup:
    return ChannelGroup(name, VEC3_AXES, low, high, unit=unit)


def values(
    name: str,
    n: int,
    low: float = -np.inf,
    high: float = np.inf,
    kind: str = "value",
    *,
    unit: str = "",
) -> ChannelGroup:
    return ChannelGroup(name, tuple(str(i) for i in range(n)), low, high, kind, unit)


def scalar(
    name: str, low: float = -np.inf, high: float = np.inf, *, unit: str = ""
) -> ChannelGroup:
    """A single channel; its flat name is the group name itself."""
    return ChannelGroup(name, ("",), low, high, unit=unit)


class ChannelLayout:
    """An ordered set of channel groups laid out in one flat float64 vector."""

    def __init__(self, groups: Iterable[ChannelGroup]) -> None:
        self.groups: tuple[ChannelGroup, ...] = tuple(groups)
        self._slices: dict[str, slice] = {}
        start = 0
        for group in self.groups:
            if group.name in self._slices:
                raise ValueError(f"duplicate channel group {group.name!r}")
            self._slices[group.name] = slice(start, start + group.size)
            start += group.size
        self.size = start
        self.names: tuple[str, ...] = tuple(
            name.rstrip("/") for group in self.groups for name in group.names
        )
        self.low = np.concatenate([np.full(g.size, g.low) for g in self.groups] or [np.zeros(0)])
        self.high = np.concatenate([np.full(g.size, g.high) for g in self.groups] or [np.zeros(0)])

    def __add__(self, other: ChannelLayout) -> ChannelLayout:
        return ChannelLayout(self.groups + other.groups)

    def slice(self, group: str) -> slice:
        """The flat slice of a group; unknown names fail with the list of what exists."""
        try:
            return self._slices[group]
        except KeyError:
            raise KeyError(f"no channel group {group!r}; groups: {list(self._slices)}") from None

    def indices(self, kind: str) -> np.ndarray:
        """Flat indices of every channel in groups of ``kind``."""
        spans = [
            range(self._slices[g.name].start, self._slices[g.name].stop)
            for g in self.groups
            if g.kind == kind
        ]
        return np.array([i for span in spans for i in span], dtype=int)

    def space(self) -> gym.spaces.Box:
        return gym.spaces.Box(self.low, self.high, dtype=np.float64)

    def split(self, vector: np.ndarray) -> dict[str, np.ndarray]:
        """Views of ``vector`` per group name."""
        return {name: vector[s] for name, s in self._slices.items()}

    def markdown_table(self) -> str:
        """The layout as a Markdown table (generated for the docs, never typed by hand)."""
        rows = ["| index | channel | unit | low | high |", "|---|---|---|---|---|"]
        for group in self.groups:
            s = self.slice(group.name)
            first, last = s.start, s.stop - 1
            span = f"{first}" if first == last else f"{first}–{last}"
            if group.labels == ("",):
                label = group.name
            elif group.size == 1:
                label = group.names[0]
            else:
                label = f"{group.name}/{{{','.join(group.labels)}}}"
            unit = group.unit or ("unit quaternion (wxyz)" if group.kind == "quat" else "")
            rows.append(f"| {span} | `{label}` | {unit} | {group.low:g} | {group.high:g} |")
        return "\n".join(rows)
