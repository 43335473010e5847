"""003's haptic assistance (§IV-C) as an autonomy layer + wrapper: on when wrapped.

The interface (:class:`~bimanual_gym.interface.haptic_teleop.HapticDevices`) models only the
devices: channels to commands, and nothing rendered (003's "assistance OFF"). This layer adds
what the assistance adds, for the devices named (``falcon``, ``omni``), and computes it only
here:

* **Falcon** (003 §IV-C.1): the intention prediction of orientation mode
  (:class:`~bimanual_gym.interface.haptic.intention.AxisLock`) and the attractive field of
  eq. 13 (:class:`~bimanual_gym.interface.haptic.field.FalconField`: K = 10 N/m towards the
  arm's measured position in position mode; in orientation mode, once an axis is locked, the
  two perpendicular springs, K = 15 N/rad; D = 0). Observed: ``assistance/falcon/locked_axis``
  (−1 none, 0 x, 1 y, 2 z).
* **Omni** (003 §IV-C.2): the F/T contact force, low-pass filtered, scaled and saturated
  (:class:`~bimanual_gym.interface.haptic.filters.ForceFeedback`).

What is rendered goes to the env's ``haptic/{falcon,omni}/force`` channels (zero for a device
no layer assists). Wrapping twice with one device each is the same as once with both (the
layers stack). The references pass through unchanged: 003's assistance acts on the operator's
hand, not on the command (a simulated operator feels it through the ``haptic/...`` observation
channels) — except with ``IntentionConfig(lock_command=True)``, where the commanded orientation
moves only about the locked axis (an operator who yields to the field;
:mod:`~bimanual_gym.interface.haptic.intention`).

The device sample period (the env's ``dt``) sets the rest detection of the intention
prediction, ė of eq. 13 and the Omni filter's sample rate; the layer is handed it and the
interface explicitly by the wrapper.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar
from bimanual_gym.geometry import rpy_to_quat_wxyz
from bimanual_gym.interface.haptic.falcon import FalconCommand, FalconMode
from bimanual_gym.interface.haptic.field import FalconField, FalconFieldConfig
from bimanual_gym.interface.haptic.filters import ForceFeedback, OmniFeedbackConfig
from bimanual_gym.interface.haptic.intention import AxisLock, IntentionConfig
from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper

DEVICES = ("falcon", "omni")


def _check_devices(devices: tuple[str, ...]) -> tuple[str, ...]:
    devices = tuple(devices)
    if not devices or set(devices) - set(DEVICES):
        raise ValueError(f"devices must be a non-empty subset of {DEVICES}, got {devices!r}")
    return tuple(d for d in DEVICES if d in devices)


class HapticAssistanceLayer:
    """Computes and renders the named devices' assistance (module docstring).

    Args:
        interface: the env's haptic interface (``measured_left_pos``, ``tool_force()`` and a
            ``feedback_layout`` with ``haptic/<device>/force``).
        devices: which devices are assisted.
        sample_period_s: the devices' sample period [s] (the env's ``dt``).
        field, intention, omni: the parameters (defaults: 003 §V and our readings).
    """

    def __init__(
        self,
        interface: Any,
        devices: tuple[str, ...],
        sample_period_s: float,
        field: FalconFieldConfig | None = None,
        intention: IntentionConfig | None = None,
        omni: OmniFeedbackConfig | None = None,
    ) -> None:
        self.devices = _check_devices(devices)
        self.name = "haptic_assistance_" + "_".join(self.devices)
        self.interface = interface
        layout = interface.feedback_layout
        self._slices = {d: layout.slice(f"haptic/{d}/force") for d in self.devices}
        self.falcon = "falcon" in self.devices
        self.omni = "omni" in self.devices
        self.lock = AxisLock(intention or IntentionConfig(), sample_period_s)
        self.field = FalconField(field or FalconFieldConfig(), sample_period_s)
        self.force_feedback = ForceFeedback.from_config(
            omni or OmniFeedbackConfig(), sample_period_s
        )
        groups = [scalar(f"assistance/{d}", 0.0, 1.0, unit="1 rendered") for d in self.devices]
        if self.falcon:
            groups.append(
                scalar("assistance/falcon/locked_axis", -1.0, 2.0, unit="-1 none, 0 x, 1 y, 2 z")
            )
        self.observation_layout = ChannelLayout(groups)
        self.reset()

    def reset(self) -> None:
        self.lock.reset()
        self.field.reset()
        self.force_feedback.reset()
        self._command: FalconCommand | None = None
        self._offset = np.zeros(3)  # lock_command: commanded minus eq. 12's angles [rad]
        self._last_rpy = np.zeros(3)

    def __call__(self, operator: dict[str, Any], targets: dict[str, Any]) -> dict[str, Any]:
        if not self.falcon:
            return dict(targets)
        command = operator["left"]
        self._command = command
        self.lock.update(command)
        if not self.lock.config.lock_command:
            return dict(targets)
        return {**targets, "left": self._locked_reference(command, targets["left"])}

    def _locked_reference(self, command: FalconCommand, reference: Any) -> Any:
        """The left reference with the orientation moving only about the locked axis, and
        continuous when a lock ends (the commanded angles keep their offset from eq. 12's until
        the map is anchored again at the measured pose)."""
        if not command.engaged or (command.anchored and command.mode is FalconMode.ORIENTATION):
            self._offset = np.zeros(3)
        elif self.lock.ended:
            self._offset = self._last_rpy - command.rpy_rad
        rpy = command.rpy_rad + self._offset
        if self.lock.axis is not None:
            axis = self.lock.axis
            rpy = self.lock.rpy_lock + self._offset
            rpy[axis] = command.rpy_rad[axis] + self._offset[axis]
        self._last_rpy = rpy
        if not self._offset.any() and self.lock.axis is None:
            return reference
        return dataclasses.replace(reference, quat_wxyz=rpy_to_quat_wxyz(rpy))

    def render_feedback(self, raw: np.ndarray, rendered: np.ndarray) -> np.ndarray:
        out = rendered.copy()
        if self.falcon:
            out[self._slices["falcon"]] = self.field.force(
                self._command, self.interface.measured_left_pos, self.lock.axis, self.lock.rpy_lock
            )
        if self.omni:
            out[self._slices["omni"]] = self.force_feedback.update(self.interface.tool_force())[0]
        return out

    def observation(self) -> np.ndarray:
        flags = [1.0] * len(self.devices)
        if self.falcon:
            flags.append(-1.0 if self.lock.axis is None else float(self.lock.axis))
        return np.array(flags)

    def info(self) -> dict[str, Any]:
        return {"devices": self.devices}


class HapticAssistance(AutonomyWrapper):
    """003 §IV-C haptic assistance: the devices named render their assistance."""

    def __init__(
        self,
        env: gym.Env,
        devices: tuple[str, ...] = DEVICES,
        field: FalconFieldConfig | None = None,
        intention: IntentionConfig | None = None,
        omni: OmniFeedbackConfig | None = None,
    ) -> None:
        devices = _check_devices(devices)
        u = env.unwrapped
        layout = getattr(u.interface, "feedback_layout", ChannelLayout([]))
        names = {g.name for g in layout.groups}
        missing = [d for d in devices if f"haptic/{d}/force" not in names]
        if missing:
            raise ValueError(
                f"{u.spec.id if u.spec else env}: no haptic device "
                f"{missing} to assist (its interface renders {sorted(names) or 'nothing'})"
            )
        layer = HapticAssistanceLayer(u.interface, devices, u.dt, field, intention, omni)
        kwargs = {"field": field, "intention": intention, "omni": omni}
        recorded = {k: v for k, v in kwargs.items() if v is not None}
        super().__init__(env, layer, devices=devices, **recorded)
