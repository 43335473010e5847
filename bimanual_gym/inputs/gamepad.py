"""A gamepad driving both hands (pygame / SDL2, extra ``gamepad``).

Inputs are read in SDL's standard game-controller layout (an Xbox-style pad: two sticks, two
analog triggers, A/B/X/Y, shoulders, D-pad), whatever the pad's make: :data:`GAMEPAD_AXES` (sticks
in [-1, 1], SDL's sign: +x right, +y *down*; triggers in [0, 1]) and :data:`GAMEPAD_BUTTONS`. A pad
that SDL's controller database does not know is read by raw axis/button index in the same order
(SDL joystick API; its raw triggers, [-1, 1] at rest -1, are rescaled to [0, 1]); check such a
pad's order with :meth:`PygameGamepad.poll` and remap with your own :class:`DeviceMapping`.

:func:`gamepad_mapping` (the default, tabled in docs/inputs.md): the left stick moves the left
hand and the right stick the right hand in the horizontal plane (stick up = away from the
operator, +x), the right / left trigger lift / lower both hands (a box held between them goes
with them), a shoulder button held stiffens its arm, X / B held close the left / right hand
(fist), Y held spreads both, START brings the hands home. The hands keep their home orientation.

The mapping is pure (:class:`bimanual_gym.inputs.teleop.MappedTeleop`); only
:class:`PygameGamepad` touches the device. Headless (no display), set ``SDL_VIDEODRIVER=dummy``.
"""

from __future__ import annotations

import os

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

# SDL_GameControllerAxis / SDL_GameControllerButton order (SDL 2), so indices are SDL's own.
GAMEPAD_AXES = ("left_x", "left_y", "right_x", "right_y", "trigger_left", "trigger_right")
GAMEPAD_BUTTONS = (
    "a",
    "b",
    "x",
    "y",
    "back",
    "guide",
    "start",
    "left_stick",
    "right_stick",
    "left_shoulder",
    "right_shoulder",
    "dpad_up",
    "dpad_down",
    "dpad_left",
    "dpad_right",
)
_TRIGGERS = (4, 5)
_SDL_AXIS_MAX = 32767.0


def gamepad_mapping(
    speed_m_s: float = 0.20,
    lift_speed_m_s: float = 0.15,
    deadzone: float = 0.12,
    relaxed_level: float = DeviceMapping.relaxed_level,
    stiff_level: float = DeviceMapping.stiff_level,
) -> DeviceMapping:
    """The default gamepad bindings (module docstring); speeds at full deflection."""
    return DeviceMapping(
        axis_names=GAMEPAD_AXES,
        button_names=GAMEPAD_BUTTONS,
        axes=(
            AxisBinding("left_y", "left", "x", -speed_m_s),  # stick up (SDL -y) → away, +x
            AxisBinding("left_x", "left", "y", -speed_m_s),  # stick right → operator's right, -y
            AxisBinding("right_y", "right", "x", -speed_m_s),
            AxisBinding("right_x", "right", "y", -speed_m_s),
            AxisBinding("trigger_right", "both", "z", lift_speed_m_s),
            AxisBinding("trigger_left", "both", "z", -lift_speed_m_s),
        ),
        buttons=(
            ButtonBinding("left_shoulder", "left", "stiffen"),
            ButtonBinding("right_shoulder", "right", "stiffen"),
            ButtonBinding("x", "left", "fist"),
            ButtonBinding("b", "right", "fist"),
            ButtonBinding("y", "both", "spread"),
            ButtonBinding("start", "both", "home"),
        ),
        deadzone=deadzone,
        relaxed_level=relaxed_level,
        stiff_level=stiff_level,
    )


class PygameGamepad:
    """Reads one gamepad through pygame (SDL2). Needs ``pip install 'bimanual_gym[gamepad]'``."""

    axis_names = GAMEPAD_AXES
    button_names = GAMEPAD_BUTTONS

    def __init__(self, index: int = 0) -> None:
        if not (isinstance(index, int) and index >= 0):
            raise ValueError(f"index must be an int >= 0, got {index!r}")
        self.index = index
        self._pygame = None
        self._controller = None  # SDL game controller (standard layout)
        self._joystick = None  # raw SDL joystick (pads SDL does not know)

    def open(self) -> None:
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # no banner on import
        pygame = require("pygame", "gamepad")
        try:
            # SDL delivers joystick state through its event pump, which needs the video system.
            pygame.display.init()
        except pygame.error as exc:
            raise DeviceNotFoundError(
                f"SDL could not start its event system ({exc}); on a machine without a display "
                "set SDL_VIDEODRIVER=dummy"
            ) from exc
        pygame.joystick.init()
        count = pygame.joystick.get_count()
        if self.index >= count:
            pygame.quit()
            raise DeviceNotFoundError(
                f"no gamepad at index {self.index}: SDL sees {count} joystick(s). Connect one "
                "and check that this user may read /dev/input/event* (Linux: the input group)"
            )
        self._pygame = pygame
        try:
            from pygame._sdl2 import controller
        except ImportError:  # pygame builds without the SDL2 controller module
            controller = None
        if controller is not None:
            controller.init()
            if controller.is_controller(self.index):
                self._controller = controller.Controller(self.index)
                return
        self._joystick = pygame.joystick.Joystick(self.index)
        self._joystick.init()

    def poll(self) -> tuple[np.ndarray, np.ndarray]:
        """(axes (6,), buttons (15,)) now, ordered as GAMEPAD_AXES and GAMEPAD_BUTTONS."""
        if self._pygame is None:
            raise RuntimeError("call open() first")
        self._pygame.event.pump()
        axes = np.zeros(len(GAMEPAD_AXES))
        buttons = np.zeros(len(GAMEPAD_BUTTONS), dtype=bool)
        if self._controller is not None:
            for i in range(len(GAMEPAD_AXES)):
                axes[i] = self._controller.get_axis(i) / _SDL_AXIS_MAX
            for i in range(len(GAMEPAD_BUTTONS)):
                buttons[i] = bool(self._controller.get_button(i))
        else:
            joystick = self._joystick
            for i in range(min(len(GAMEPAD_AXES), joystick.get_numaxes())):
                axes[i] = joystick.get_axis(i)
            for i in _TRIGGERS:
                if i < joystick.get_numaxes():
                    axes[i] = 0.5 * (axes[i] + 1.0)
            for i in range(min(len(GAMEPAD_BUTTONS), joystick.get_numbuttons())):
                buttons[i] = bool(joystick.get_button(i))
        return np.clip(axes, -1.0, 1.0), buttons

    def close(self) -> None:
        if self._pygame is not None:
            self._pygame.quit()
        self._pygame = self._controller = self._joystick = None


def gamepad_source(
    index: int = 0,
    mapping: DeviceMapping | None = None,
    limits: TeleopLimits | None = None,
) -> DeviceSource:
    """The gamepad at SDL index ``index`` as a channel source (opened at the first reset)."""
    return DeviceSource(PygameGamepad(index), mapping or gamepad_mapping(), limits)
