"""What an operator *means* one arm to do, in task space: the inverse direction of decoding.

An interface decodes channels into an operator state (e.g. :mod:`myo_state`); a perfect
operator goes the other way: it means a pose for each arm (the hand for the armbands, the end
effector for the haptic devices), plus the few commands its family has besides the pose — a
stiffness level and a gesture for the armbands (000 eq. 2, §II-C), the buttons of the Falcon and
the Omni (003 §IV-C). ``Interface.channels_for`` turns an :class:`ArmCommand` per arm into the
family's channels and ``Interface.operator_command`` reads the decoded state back as commands,
so a round trip commanded → channels → decoded is a test of each family
(``tests/test_task_space.py``); :class:`~bimanual_gym.wrappers.TaskSpaceAction` is the agent's
side of it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Control:
    """One per-arm command besides the pose: continuous in [low, high] (``levels`` 0) or one of
    ``levels`` integers 0 … levels − 1 (a gesture, a button: 0 released, 1 pressed).

    A learning agent gives every control as one number u in [−1, 1]: continuous controls map
    affinely (u = −1 → low, 1 → high), discrete ones by equal bins in the order of their
    levels (a button: u ≥ 0 pressed).
    """

    name: str
    levels: int = 0
    low: float = 0.0
    high: float = 1.0
    unit: str = ""

    def __post_init__(self) -> None:
        if not self.name or "/" in self.name:
            raise ValueError(f"control name must be non-empty without '/', got {self.name!r}")
        if self.levels == 1 or self.levels < 0:
            raise ValueError(f"levels must be 0 (continuous) or >= 2, got {self.levels}")
        if self.levels:
            object.__setattr__(self, "low", 0.0)  # set once, from levels, never mutated after
            object.__setattr__(self, "high", float(self.levels - 1))
        if not (math.isfinite(self.low) and math.isfinite(self.high) and self.low < self.high):
            raise ValueError(f"control {self.name!r}: need finite low < high")

    def from_unit(self, u: float) -> float:
        """The control's value for an agent's u in [−1, 1] (clipped)."""
        u = min(1.0, max(-1.0, float(u)))
        if not self.levels:
            return self.low + 0.5 * (u + 1.0) * (self.high - self.low)
        return float(min(self.levels - 1, math.floor(0.5 * (u + 1.0) * self.levels)))

    def to_unit(self, value: float) -> float:
        """The u in [−1, 1] that :meth:`from_unit` maps to ``value`` (a bin's centre)."""
        if not self.levels:
            return 2.0 * (float(value) - self.low) / (self.high - self.low) - 1.0
        return (2.0 * round(float(value)) + 1.0) / self.levels - 1.0


@dataclass(frozen=True)
class ArmCommand:
    """A pose one arm is meant to take, in the world frame [m, wxyz], and the family's controls
    by name (their specs: ``Interface.task_controls(side)``)."""

    pos: np.ndarray
    quat_wxyz: np.ndarray
    controls: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pos = np.asarray(self.pos, dtype=float)
        quat = np.asarray(self.quat_wxyz, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"pos must be 3 finite numbers [m], got {self.pos!r}")
        norm = float(np.linalg.norm(quat)) if quat.shape == (4,) else 0.0
        if not (math.isfinite(norm) and norm > 0.5):
            raise ValueError(f"quat_wxyz must be a unit quaternion (wxyz), got {self.quat_wxyz!r}")


def check_controls(side: str, command: ArmCommand, specs: tuple[Control, ...]) -> dict[str, float]:
    """``command.controls`` checked against ``specs``: every control given, none unknown;
    values clipped to the spec's range (discrete ones rounded)."""
    names = [c.name for c in specs]
    unknown = sorted(set(command.controls) - set(names))
    missing = [n for n in names if n not in command.controls]
    if unknown or missing:
        raise ValueError(
            f"{side} command: unknown controls {unknown}, missing {missing}; this family's: {names}"
        )
    out = {}
    for spec in specs:
        value = min(spec.high, max(spec.low, float(command.controls[spec.name])))
        out[spec.name] = float(round(value)) if spec.levels else value
    return out
