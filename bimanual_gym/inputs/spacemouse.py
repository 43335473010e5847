"""A 3Dconnexion SpaceMouse driving the hands in 6 DoF (pyspacemouse, extra ``spacemouse``).

pyspacemouse reads the device over raw HID through easyhid, which loads the system's hidapi
library at run time: besides the extra, install it (Debian/Ubuntu ``apt-get install
libhidapi-hidraw0``, macOS ``brew install hidapi``) and, on Linux, let the user read
``/dev/hidraw*`` (a udev rule). No 3Dconnexion driver is needed.

Axes are read in pyspacemouse's ``HID_Z_UP`` convention: translation x to the operator's right,
y away from the operator, z up, each in [-1, 1]; roll, pitch, yaw are right-handed rotations
about those x, y, z axes. :func:`spacemouse_mapping` (the default, tabled in docs/inputs.md)
turns them into the world frame Ψ0 (x away from the operator, y to the left, z up): push the cap
away and the *active* hands move away, twist it and they turn. With both hands active they move
and turn as one rigid pair about their midpoint, which is what carrying, rotating (BoxRotate)
or tilting (BoxTilt) a held box asks for. Button 0 held stiffens the active arms; button 1 cycles
the active hands both → left → right → both; buttons 2 and 3 (on larger models) close the
active hands (fist) and bring the hands home.
"""

from __future__ import annotations

import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.inputs.teleop import (
    AxisBinding,
    ButtonBinding,
    DeviceMapping,
    DeviceNotFoundError,
    DeviceSource,
    TeleopLimits,
)

SPACEMOUSE_AXES = ("x", "y", "z", "roll", "pitch", "yaw")
SPACEMOUSE_BUTTONS = ("button_0", "button_1", "button_2", "button_3")
# HID reports per poll: the device sends translation and rotation in separate reports at up to
# ~120 Hz each; a 50 Hz poll drains them with a few non-blocking reads.
_READS_PER_POLL = 8


def spacemouse_mapping(
    speed_m_s: float = 0.20,
    rate_rad_s: float = 1.0,
    deadzone: float = 0.05,
    relaxed_level: float = DeviceMapping.relaxed_level,
    stiff_level: float = DeviceMapping.stiff_level,
) -> DeviceMapping:
    """The default SpaceMouse bindings (module docstring); speeds at full deflection."""
    return DeviceMapping(
        axis_names=SPACEMOUSE_AXES,
        button_names=SPACEMOUSE_BUTTONS,
        axes=(
            # Device (right, away, up) → world (away, left, up): x_w = y_d, y_w = -x_d, z_w = z_d;
            # a proper rotation, so rotations map the same way.
            AxisBinding("y", "active", "x", speed_m_s),
            AxisBinding("x", "active", "y", -speed_m_s),
            AxisBinding("z", "active", "z", speed_m_s),
            AxisBinding("pitch", "active", "rx", rate_rad_s),
            AxisBinding("roll", "active", "ry", -rate_rad_s),
            AxisBinding("yaw", "active", "rz", rate_rad_s),
        ),
        buttons=(
            ButtonBinding("button_0", "active", "stiffen"),
            ButtonBinding("button_1", "active", "cycle"),
            ButtonBinding("button_2", "active", "fist"),
            ButtonBinding("button_3", "both", "home"),
        ),
        deadzone=deadzone,
        relaxed_level=relaxed_level,
        stiff_level=stiff_level,
    )


class PySpaceMouse:
    """Reads a SpaceMouse through pyspacemouse. Needs ``pip install 'bimanual_gym[spacemouse]'``."""

    axis_names = SPACEMOUSE_AXES
    button_names = SPACEMOUSE_BUTTONS

    def __init__(self, device: str | None = None, device_index: int = 0) -> None:
        self.device = device
        self.device_index = device_index
        self._mouse = None

    def open(self) -> None:
        pyspacemouse = require("pyspacemouse", "spacemouse")
        try:
            self._mouse = pyspacemouse.open(
                device=self.device,
                device_index=self.device_index,
                axis_convention=pyspacemouse.AxisConvention.HID_Z_UP,
            )
        except RuntimeError as exc:
            if "HID API" in str(exc):
                raise DeviceNotFoundError(
                    "the system hidapi library is missing (pyspacemouse needs it): "
                    "apt-get install libhidapi-hidraw0 (Debian/Ubuntu) or brew install hidapi"
                ) from exc
            raise DeviceNotFoundError(
                f"no SpaceMouse found ({exc}); connect one and, on Linux, let this user read "
                "/dev/hidraw* (udev rule)"
            ) from exc

    def poll(self) -> tuple[np.ndarray, np.ndarray]:
        """(axes (6,), buttons (4,)) now; buttons a model lacks read as released."""
        if self._mouse is None:
            raise RuntimeError("call open() first")
        for _ in range(_READS_PER_POLL):
            state = self._mouse.read()
        axes = np.array([getattr(state, a) for a in SPACEMOUSE_AXES], dtype=float)
        buttons = np.zeros(len(SPACEMOUSE_BUTTONS), dtype=bool)
        n = min(len(buttons), len(state.buttons))
        buttons[:n] = np.asarray(state.buttons[:n], dtype=bool)
        return np.clip(axes, -1.0, 1.0), buttons

    def close(self) -> None:
        if self._mouse is not None:
            self._mouse.close()
            self._mouse = None


def spacemouse_source(
    device: str | None = None,
    mapping: DeviceMapping | None = None,
    limits: TeleopLimits | None = None,
) -> DeviceSource:
    """The first (or the named) SpaceMouse as a channel source (opened at the first reset)."""
    return DeviceSource(PySpaceMouse(device), mapping or spacemouse_mapping(), limits)
