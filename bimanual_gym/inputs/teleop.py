"""Hand poses, stiffness and gestures held by an input device → the Myo channels a person makes.

Gamepads and SpaceMice do not measure an arm; they move *desired hands*. :class:`HandTeleop`
keeps, per arm, a hand pose (world frame Ψ0, wxyz), a stiffness level and a gesture, and turns
them into the env's channels the way a relaxed operator holding that pose and tensing that much
would produce them:

all through :meth:`MyoArmbands.channels_for` (the one place that turns commands into channels,
which the task-space wrapper uses too):

* IMU quaternions: human-arm inverse kinematics of the env's own anthropometry, through the
  subject's IMU mounting, so the env decodes exactly the held hand pose, for reachable poses;
* upper-arm EMG: all 8 envelopes at ``(a_rest + level · (a_max - a_rest)) / 8`` with the arm's
  calibrated a_max and rest floor (``ArmCalibration.upper_arm_total``), so the decoded stiffness
  index s_a of 000 eq. 2 equals the level (envelopes are clipped to 1, which only a calibration
  with a_max > 8 reaches);
* forearm EMG: ``GestureCalibration.envelope_for(gesture)`` of the arm's calibration, which its
  gesture relay (000 §II-C) reads as that gesture (calibrated channels and patterns included).

Each hand's position is kept inside a box around its home position (``reach_m`` half-extents),
so a held stick cannot walk the hand out of the workspace.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import gymnasium as gym
import numpy as np

from bimanual_gym.geometry import quat_mul, quat_to_mat, rotvec_to_quat
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.operator_command import ArmCommand

TARGETS = ("left", "right", "both")


@dataclass(frozen=True)
class TeleopLimits:
    """Workspace of the held hands: ``reach_m`` [m] half-extents (x, y, z) around home."""

    reach_m: tuple[float, float, float] = (0.30, 0.30, 0.30)

    def __post_init__(self) -> None:
        if len(self.reach_m) != 3 or not all(np.isfinite(r) and r > 0 for r in self.reach_m):
            raise ValueError(f"reach_m must be 3 positive lengths [m], got {self.reach_m!r}")


def sides_of(target: str) -> tuple[str, ...]:
    """The arms a binding target names: ``left``, ``right`` or ``both``."""
    if target not in TARGETS:
        raise ValueError(f"unknown target {target!r}; valid targets: {TARGETS}")
    return ("left", "right") if target == "both" else (target,)


class HandTeleop:
    """The held state of both hands and its channels (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        limits: TeleopLimits | None = None,
    ) -> None:
        u = env.unwrapped
        interface = u.interface
        needed = [f"{side}/{seg}_emg" for side in u.sides for seg in ("upper_arm", "forearm")]
        groups = [g.name for g in interface.layout.groups]
        if not (hasattr(interface, "channels_for") and hasattr(interface, "config")) or any(
            g not in groups for g in needed
        ):
            raise TypeError(
                f"hand-pose devices drive the Myo-armband envs (channel groups {needed}); "
                f"this env's {type(interface).__name__} has groups {groups}"
            )
        self.interface = interface
        self.sides = tuple(u.sides)
        self.action_names = tuple(u.action_names)
        self.limits = limits or TeleopLimits()
        self._home = {
            s: (np.array(p, dtype=float), np.array(q, dtype=float))
            for s, (p, q) in u.task.home_hand_poses.items()
        }
        self.reset()

    def reset(self) -> None:
        """Hands back at the task's home pose, relaxed (level 0), at rest."""
        self.pos = {s: self._home[s][0].copy() for s in self.sides}
        self.quat_wxyz = {s: self._home[s][1].copy() for s in self.sides}
        self.stiffness = dict.fromkeys(self.sides, 0.0)
        self.gesture = dict.fromkeys(self.sides, Gesture.REST)

    def home(self, target: str = "both") -> None:
        """Put the ``target`` hands back at their home pose."""
        for side in sides_of(target):
            self.pos[side] = self._home[side][0].copy()
            self.quat_wxyz[side] = self._home[side][1].copy()

    def translate(self, target: str, delta_m: np.ndarray) -> None:
        """Move the ``target`` hands by ``delta_m`` [m] (world frame), within the workspace."""
        for side in sides_of(target):
            self.pos[side] = self._clamp(side, self.pos[side] + np.asarray(delta_m, dtype=float))

    def rotate(self, target: str, rotvec_rad: np.ndarray) -> None:
        """Rotate the ``target`` hands by the world rotation vector ``rotvec_rad`` [rad].

        One hand turns about its own position; ``both`` turns the pair rigidly about the midpoint
        between the hands (as two hands turning a held box do).
        """
        rotvec = np.asarray(rotvec_rad, dtype=float)
        if not rotvec.any():
            return
        q = rotvec_to_quat(rotvec)
        sides = sides_of(target)
        center = np.mean([self.pos[s] for s in sides], axis=0)
        R = quat_to_mat(q)
        for side in sides:
            self.pos[side] = self._clamp(side, center + R @ (self.pos[side] - center))
            rotated = quat_mul(q, self.quat_wxyz[side])
            self.quat_wxyz[side] = rotated / np.linalg.norm(rotated)

    def set_stiffness(self, target: str, level: float) -> None:
        """Stiffness level in [0, 1]: the stiffness index s_a the env will decode."""
        for side in sides_of(target):
            self.stiffness[side] = float(np.clip(level, 0.0, 1.0))

    def set_gesture(self, target: str, gesture: Gesture) -> None:
        for side in sides_of(target):
            self.gesture[side] = Gesture(gesture)

    def action(self) -> np.ndarray:
        """The env's channels for the held state (module docstring)."""
        return self.interface.channels_for(
            None,
            {
                s: ArmCommand(
                    self.pos[s],
                    self.quat_wxyz[s],
                    {"stiffness": self.stiffness[s], "gesture": float(self.gesture[s])},
                )
                for s in self.sides
            },
        )

    def _clamp(self, side: str, pos: np.ndarray) -> np.ndarray:
        home = self._home[side][0]
        reach = np.asarray(self.limits.reach_m)
        return np.clip(pos, home - reach, home + reach)


def deadzone(value: np.ndarray, width: float) -> np.ndarray:
    """Zero inside ±``width``, rescaled so full deflection still gives ±1 outside."""
    v = np.clip(np.asarray(value, dtype=float), -1.0, 1.0)
    return np.sign(v) * np.clip((np.abs(v) - width) / (1.0 - width), 0.0, 1.0)


# -- device bindings: axes and buttons → hand-pose increments, stiffness, gestures --------------
MOTIONS = ("x", "y", "z", "rx", "ry", "rz")  # translation along / rotation about world axes
EFFECTS = ("stiffen", "fist", "spread", "home", "cycle")
BINDING_TARGETS = (*TARGETS, "active")
_CYCLE = ("both", "left", "right")
_EFFECT_DOC = {
    "stiffen": "held: stiffness level `stiff_level` (else `relaxed_level`)",
    "fist": "held: fist gesture",
    "spread": "held: finger-spread gesture",
    "home": "press: hands back to the home pose",
    "cycle": "press: the active hands cycle both → left → right → both",
}


@dataclass(frozen=True)
class AxisBinding:
    """Device axis ``axis`` (deflection in [-1, 1], triggers [0, 1]) moves the ``target`` hands.

    ``motion`` is a world-frame translation (``x``, ``y``, ``z``) or rotation (``rx``, ``ry``,
    ``rz``); ``gain`` is the speed at full deflection [m/s or rad/s], its sign the direction.
    """

    axis: str
    target: str
    motion: str
    gain: float

    def __post_init__(self) -> None:
        if self.target not in BINDING_TARGETS:
            raise ValueError(f"unknown target {self.target!r}; valid: {BINDING_TARGETS}")
        if self.motion not in MOTIONS:
            raise ValueError(f"unknown motion {self.motion!r}; valid: {MOTIONS}")
        if not np.isfinite(self.gain):
            raise ValueError(f"gain must be finite, got {self.gain!r}")


@dataclass(frozen=True)
class ButtonBinding:
    """Device button ``button`` has ``effect`` on the ``target`` hands (see ``EFFECTS``)."""

    button: str
    target: str
    effect: str

    def __post_init__(self) -> None:
        if self.target not in BINDING_TARGETS:
            raise ValueError(f"unknown target {self.target!r}; valid: {BINDING_TARGETS}")
        if self.effect not in EFFECTS:
            raise ValueError(f"unknown effect {self.effect!r}; valid: {EFFECTS}")


@dataclass(frozen=True)
class DeviceMapping:
    """How one device's axes and buttons drive :class:`HandTeleop`.

    ``axis_names`` / ``button_names``: the device's inputs in the order its reader reports them.
    ``deadzone``: the fraction of each axis' travel that does nothing. ``relaxed_level`` /
    ``stiff_level``: the stiffness level (the decoded s_a) without / with a ``stiffen`` button.
    ``active``: the hands ``active``-target bindings move at the start.
    """

    axis_names: tuple[str, ...]
    button_names: tuple[str, ...]
    axes: tuple[AxisBinding, ...]
    buttons: tuple[ButtonBinding, ...]
    deadzone: float = 0.1
    relaxed_level: float = 0.1
    stiff_level: float = 0.8
    active: str = "both"

    def __post_init__(self) -> None:
        for b in self.axes:
            if b.axis not in self.axis_names:
                raise ValueError(f"unknown axis {b.axis!r}; the device has: {self.axis_names}")
        for b in self.buttons:
            if b.button not in self.button_names:
                raise ValueError(
                    f"unknown button {b.button!r}; the device has: {self.button_names}"
                )
        if not 0.0 <= self.deadzone < 1.0:
            raise ValueError(f"deadzone must lie in [0, 1), got {self.deadzone!r}")
        for name in ("relaxed_level", "stiff_level"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)!r}")
        if self.active not in TARGETS:
            raise ValueError(f"active must be one of {TARGETS}, got {self.active!r}")

    def markdown_table(self) -> str:
        """The bindings as a Markdown table (for docs/inputs.md, never typed by hand)."""
        rows = ["| input | hands | effect |", "|---|---|---|"]
        for b in self.axes:
            sign = "+" if b.gain > 0 else "-"
            if b.motion in ("x", "y", "z"):
                effect = f"moves along world {sign}{b.motion}, {abs(b.gain):g} m/s"
            else:
                effect = f"turns about world {sign}{b.motion[1]}, {abs(b.gain):g} rad/s"
            rows.append(f"| axis `{b.axis}` | {b.target} | + deflection {effect} at full |")
        for b in self.buttons:
            rows.append(f"| button `{b.button}` | {b.target} | {_EFFECT_DOC[b.effect]} |")
        return "\n".join(rows)


class MappedTeleop:
    """:class:`HandTeleop` driven by a :class:`DeviceMapping`: one :meth:`update` per period."""

    def __init__(self, teleop: HandTeleop, mapping: DeviceMapping) -> None:
        self.teleop = teleop
        self.mapping = mapping
        self._axis = {n: i for i, n in enumerate(mapping.axis_names)}
        self._button = {n: i for i, n in enumerate(mapping.button_names)}
        self.reset()

    def reset(self) -> None:
        self.teleop.reset()
        self.active = self.mapping.active
        self._previous = np.zeros(len(self.mapping.button_names), dtype=bool)
        self.teleop.set_stiffness("both", self.mapping.relaxed_level)

    def _target(self, target: str) -> str:
        return self.active if target == "active" else target

    def update(self, axes: np.ndarray, buttons: np.ndarray, dt: float) -> np.ndarray:
        """Apply one period ``dt`` [s] of device input; returns the env's channels.

        ``axes``: shape (len(axis_names),); a non-finite axis counts as centred (a glitching
        device moves nothing). ``buttons``: shape (len(button_names),), truthy = pressed.
        """
        m, teleop = self.mapping, self.teleop
        axes = np.asarray(axes, dtype=float)
        pressed = np.asarray(buttons).astype(bool)
        if axes.shape != (len(m.axis_names),) or pressed.shape != (len(m.button_names),):
            raise ValueError(
                f"need axes of shape ({len(m.axis_names)},) and buttons of shape "
                f"({len(m.button_names)},), got {axes.shape} and {pressed.shape}"
            )
        axes = deadzone(np.where(np.isfinite(axes), axes, 0.0), m.deadzone)
        edges = pressed & ~self._previous
        self._previous = pressed

        held: dict[str, set[str]] = {"stiffen": set(), "fist": set(), "spread": set()}
        for b in m.buttons:
            i = self._button[b.button]
            sides = sides_of(self._target(b.target))
            if b.effect == "cycle":
                if edges[i]:
                    self.active = _CYCLE[(_CYCLE.index(self.active) + 1) % len(_CYCLE)]
            elif b.effect == "home":
                if edges[i]:
                    teleop.home(self._target(b.target))
            elif pressed[i]:
                held[b.effect].update(sides)

        moves: dict[str, np.ndarray] = {}
        for b in m.axes:
            v = axes[self._axis[b.axis]] * b.gain * dt
            if v:
                target = self._target(b.target)
                move = moves.setdefault(target, np.zeros(6))
                move[MOTIONS.index(b.motion)] += v
        for target, move in moves.items():
            teleop.rotate(target, move[3:])
            teleop.translate(target, move[:3])

        for side in teleop.sides:
            stiff = side in held["stiffen"]
            teleop.set_stiffness(side, m.stiff_level if stiff else m.relaxed_level)
            if side in held["fist"]:  # a fist wins over a spread held at the same time
                teleop.set_gesture(side, Gesture.FIST)
            else:
                teleop.set_gesture(side, Gesture.SPREAD if side in held["spread"] else Gesture.REST)
        return teleop.action()


class DeviceNotFoundError(RuntimeError):
    """The input device could not be opened (the message says what to check)."""


class DeviceReader(Protocol):
    """What a device reader provides (see gamepad.py and spacemouse.py)."""

    axis_names: tuple[str, ...]
    button_names: tuple[str, ...]

    def open(self) -> None: ...

    def poll(self) -> tuple[np.ndarray, np.ndarray]:
        """The device's current (axes, buttons)."""
        ...

    def close(self) -> None: ...


class DeviceSource:
    """A hand-pose device as a channel source: ``reader`` polled once per operator period.

    Live (``drive`` paces it to the wall clock); endless. The device is opened at the first
    :meth:`reset`, so a missing device fails there with :class:`DeviceNotFoundError`.
    Without a reader, :meth:`update` takes axes and buttons directly (tests, other front ends).
    """

    live = True
    n_steps = None

    def __init__(
        self,
        reader: DeviceReader | None,
        mapping: DeviceMapping,
        limits: TeleopLimits | None = None,
    ) -> None:
        if reader is not None and (
            tuple(reader.axis_names) != mapping.axis_names
            or tuple(reader.button_names) != mapping.button_names
        ):
            raise ValueError("the mapping's axis/button names differ from the reader's")
        self.reader = reader
        self.mapping = mapping
        self.limits = limits
        self.action_names: tuple[str, ...] = ()
        self._teleop: MappedTeleop | None = None
        self._opened = False
        self.dt = 0.02

    def reset(self, env: gym.Env) -> None:
        if self.reader is not None and not self._opened:
            self.reader.open()
            self._opened = True
        self._teleop = MappedTeleop(HandTeleop(env, self.limits), self.mapping)
        self.action_names = self._teleop.teleop.action_names
        self.dt = float(env.unwrapped.dt)

    @property
    def teleop(self) -> MappedTeleop:
        if self._teleop is None:
            raise RuntimeError("call reset(env) first")
        return self._teleop

    def update(self, axes: np.ndarray, buttons: np.ndarray) -> np.ndarray:
        """One operator period of input → the env's channels."""
        return self.teleop.update(axes, buttons, self.dt)

    def read(self, t: float) -> np.ndarray:
        if self.reader is None:
            raise RuntimeError("this source has no reader: feed it with update(axes, buttons)")
        axes, buttons = self.reader.poll()
        return self.update(axes, buttons)

    def close(self) -> None:
        if self.reader is not None and self._opened:
            self.reader.close()
            self._opened = False
