"""003's haptic assistance (§IV-C) as an autonomy layer + wrapper: on when wrapped.

The interface computes, every step, the force each device would render
(:class:`~bimanual_gym.interface.haptic_teleop.HapticDevices`): the Falcon's attractive field of
eq. 13 (K = 10 in position mode, 15 with axis locking by intention prediction in orientation
mode, D = 0) and the Omni's low-pass filtered, scaled F/T force. Without this wrapper the
devices render nothing — 003's "assistance OFF". With it they render what the interface
computed, for the devices named (``falcon``, ``omni``); wrapping twice with one device each is
the same as once with both (the layers stack).

The references pass through unchanged: 003's assistance acts on the operator's hand, not on the
command (a simulated operator feels it through the ``haptic/...`` observation channels).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar
from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper

DEVICES = ("falcon", "omni")


class HapticAssistanceLayer:
    """Renders the named devices' feedback (module docstring)."""

    def __init__(self, feedback_layout: ChannelLayout, devices: tuple[str, ...]) -> None:
        unknown = set(devices) - set(DEVICES)
        if unknown or not devices:
            raise ValueError(f"devices must be a non-empty subset of {DEVICES}, got {devices!r}")
        self.devices = tuple(d for d in DEVICES if d in devices)
        self.name = "haptic_assistance_" + "_".join(self.devices)
        self._slices = [feedback_layout.slice(f"haptic/{d}/force") for d in self.devices]
        self.observation_layout = ChannelLayout(
            [scalar(f"assistance/{d}", 0.0, 1.0, unit="1 rendered") for d in self.devices]
        )

    def reset(self) -> None:
        pass

    def __call__(self, operator: dict[str, Any], targets: dict[str, Any]) -> dict[str, Any]:
        return dict(targets)

    def render_feedback(self, raw: np.ndarray, rendered: np.ndarray) -> np.ndarray:
        out = rendered.copy()
        for sl in self._slices:
            out[sl] = raw[sl]
        return out

    def observation(self) -> np.ndarray:
        return np.ones(len(self.devices))

    def info(self) -> dict[str, Any]:
        return {"devices": self.devices}


class HapticAssistance(AutonomyWrapper):
    """003 §IV-C haptic assistance: the devices named render their feedback."""

    def __init__(self, env: gym.Env, devices: tuple[str, ...] = DEVICES) -> None:
        devices = tuple(devices)
        if not devices or set(devices) - set(DEVICES):
            raise ValueError(f"devices must be a non-empty subset of {DEVICES}, got {devices!r}")
        layout = getattr(env.unwrapped.interface, "feedback_layout", ChannelLayout([]))
        names = {g.name for g in layout.groups}
        missing = [d for d in devices if f"haptic/{d}/force" not in names]
        if missing:
            raise ValueError(
                f"{env.unwrapped.spec.id if env.unwrapped.spec else env}: no haptic device "
                f"{missing} to assist (its interface renders {sorted(names) or 'nothing'})"
            )
        super().__init__(env, HapticAssistanceLayer(layout, devices), devices=devices)
