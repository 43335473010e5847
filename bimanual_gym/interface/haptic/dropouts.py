"""The haptic devices' bad-input rule, one function for both devices.

**Bad input** (the channel names are returned as ``faults`` by the devices' ``update``, for
``info["sensor_faults"]``):

* ``falcon/pos/{x,y,z}`` [m]: a dropout when any component is non-finite or outside
  ±``FALCON_POS_LIMIT_M``; the whole position is held (a reading is one sample of the device), the
  arm holds its pose, and the first valid position after the dropout re-anchors the map (a glitch
  never makes the arm jump).
* ``falcon/button/*``, ``omni/button/*`` (0 released, 1 pressed; pressed when ≥ 0.5): a dropout
  when non-finite or outside [0, 1]. A deadman dropout reads as *released* (fail-safe: the arm
  holds); the other buttons keep their last valid value (released before any).
* ``omni/q/{0..5}`` [rad]: a dropout when non-finite or more than ``OMNI_JOINT_MARGIN_RAD``
  outside the joint's range; that joint keeps its last valid angle (before any: the middle of
  its range).
* Wrong action shape: ``ValueError`` naming the expected shape.

The F/T force the Omni's force feedback filters (not an operator channel) has its own rule:
:class:`~bimanual_gym.interface.haptic.filters.ForceFeedback`.
"""

from __future__ import annotations

import numpy as np

from bimanual_gym.channels import ChannelLayout


def hold_dropouts(
    device: str,
    channels: np.ndarray,
    layout: ChannelLayout,
    names: tuple[str, ...],
    held: np.ndarray,
    deadman: int,
    whole: slice | None = None,
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """A non-finite or out-of-range channel keeps its last valid value (``whole``: a group
    dropped together), except the deadman (index ``deadman``), which reads *released*
    (fail-safe). Returns (clean channels, faulty channel names, the new held values)."""
    a = np.array(channels, dtype=np.float64)
    if a.shape != (layout.size,):
        raise ValueError(f"{device} channels must have shape ({layout.size},), got {a.shape}")
    ok = (a >= layout.low) & (a <= layout.high)  # False for NaN (every bound is finite)
    if ok.all():
        return a, (), a
    if whole is not None and not ok[whole].all():
        ok[whole] = False
    bad = ~ok
    a[bad] = held[bad]
    if bad[deadman]:
        a[deadman] = 0.0  # fail-safe: a lost deadman is a released deadman
    return a, tuple(names[i] for i in np.flatnonzero(bad)), a
