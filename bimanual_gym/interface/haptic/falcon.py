"""The Novint Falcon's map to the left end effector (003 §IV-C.1, eq. 9-12): the device only.

In position mode the handle position p_f maps to the desired end-effector position
p_d = A p_f + b (003 eq. 9-10); in orientation mode it maps to the desired Z-Y-X Euler angles
o_d = C o_f + d (003 eq. 11-12). The *deadman* must be held for the arm to move ("when released,
the robotic arm stopped immediately and kept still holding the tool's position and
orientation"); the *position-mode* and *orientation-mode* buttons select the control mode m; the
*gripper* button (unused in 003) is passed through. The offsets b and d are re-anchored whenever
the map is (re)engaged — deadman pressed, mode switched, handle position back after a dropout —
so that A p_f + b (or C o_f + d) equals the pose held at that instant: a switch never moves the
arm. This is the simulated counterpart of 003 §IV-C.1's handle servoing ("when switching between
modes ... the Falcon's handle moves ... to the last saved configuration ... to avoid undesired
shaking movements"): an operator model cannot be pushed to a configuration, so the map moves to
the handle instead. While one mode is active the other half of the pose is held (003 §V: "in pos
control mode e_o = 0").

What the Falcon renders (the attractive field of eq. 13, the intention-predicted axis lock) is
the haptic assistance's, not the device's: :mod:`bimanual_gym.wrappers.haptic_assistance`. Bad
input: :mod:`~bimanual_gym.interface.haptic.dropouts`.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from bimanual_gym.geometry import quat_wxyz_to_rpy, rpy_to_quat_wxyz, wrap_to_pi
from bimanual_gym.interface.haptic._validate import check_vec3
from bimanual_gym.interface.haptic.channels import (
    BUTTON_PRESSED_AT,
    FALCON_WORKSPACE_M,
    falcon_layout,
)
from bimanual_gym.interface.haptic.dropouts import hold_dropouts


def affine_map(handle_pos_m: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """diag(scale) p_f + offset: 003 eq. 10 (p_d = A p_f + b) and eq. 12 (o_d = C o_f + d).

    Args:
        handle_pos_m: p_f, shape (3,), the Falcon handle position [m].
        scale: the diagonal of A [-] or C [rad/m] ("a scale in our case", 003 §IV-C.1), (3,).
        offset: b [m] or d [rad], (3,).
    """
    return np.asarray(scale, dtype=float) * np.asarray(handle_pos_m, dtype=float) + offset


def anchored_offset(handle_pos_m: np.ndarray, scale: np.ndarray, held: np.ndarray) -> np.ndarray:
    """The offset b (or d) for which :func:`affine_map` of ``handle_pos_m`` gives ``held``."""
    return np.asarray(held, dtype=float) - np.asarray(scale, dtype=float) * handle_pos_m


class FalconMode(enum.IntEnum):
    """Control mode m of 003 §IV-C.1."""

    POSITION = 0
    ORIENTATION = 1


@dataclass(frozen=True)
class FalconConfig:
    """Parameters of the Falcon map (003 gives the form of eq. 10 and 12 but not A, b, C, d; b
    and d are re-anchored, see the module docstring). Ours:

    * ``position_scale`` (diagonal of A) = 10 [-]: the Falcon's 0.1 m workspace spans 1 m, about
      the width of Baxter's reachable workspace in front of it (003: the remote workspace "was
      bigger than the local one", so motions were magnified); the deadman clutches for more.
    * ``orientation_scale`` (diagonal of C) = 30 [rad/m]: one 0.1 m stroke spans 3 rad, more than
      the initial orientation error e_o(0) = 2.34 rad of 003 eq. 19. Handle x, y, z move roll,
      pitch and yaw.

    The field and the intention prediction are the assistance's:
    :class:`~bimanual_gym.interface.haptic.field.FalconFieldConfig`,
    :class:`~bimanual_gym.interface.haptic.intention.IntentionConfig`.
    """

    position_scale: tuple[float, float, float] = (10.0, 10.0, 10.0)
    orientation_scale: tuple[float, float, float] = (30.0, 30.0, 30.0)

    def __post_init__(self) -> None:
        # 003 §IV-C.1: "we define det(A) > 0"; positive scales also keep each handle axis on its
        # own remote axis, so forces are rendered along the same axes.
        check_vec3("position_scale", self.position_scale, positive=True)
        check_vec3("orientation_scale", self.orientation_scale, positive=True)


@dataclass(frozen=True)
class FalconCommand:
    """What the Falcon commands for the left end effector at one sample.

    ``pos_m`` [m] and ``rpy_rad`` [rad] (roll, pitch, yaw; see
    :func:`~bimanual_gym.geometry.rpy_to_quat_wxyz`) in the robot base frame CS0, ``quat_wxyz``
    the same orientation; ``engaged``: deadman held and the map valid (False: hold, no motion
    command); ``handle_m``: the handle position this sample [m] (dropouts held);
    ``anchored``: the map was (re)anchored at this sample (it commands no motion).
    """

    pos_m: np.ndarray
    rpy_rad: np.ndarray
    quat_wxyz: np.ndarray
    mode: FalconMode
    engaged: bool
    gripper: bool
    handle_m: np.ndarray
    anchored: bool


class FalconInterface:
    """Falcon channels → left end-effector pose command (003 §IV-C.1, eq. 9-12)."""

    def __init__(self, config: FalconConfig | None = None) -> None:
        self.config = config if config is not None else FalconConfig()
        self.layout = falcon_layout()
        self.action_names = self.layout.names
        self._pos_slice = self.layout.slice("falcon/pos")
        self._button_slice = self.layout.slice("falcon/button")
        self._A = np.array(self.config.position_scale)
        self._C = np.array(self.config.orientation_scale)
        self.reset(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))

    def reset(self, ee_pos_m: np.ndarray, ee_quat_wxyz: np.ndarray) -> None:
        """Hold the arm's current pose; position mode, disengaged, nothing held from the device."""
        self._pos_cmd = np.array(ee_pos_m, dtype=float)
        self._rpy_cmd = quat_wxyz_to_rpy(ee_quat_wxyz)
        self._mode = FalconMode.POSITION
        self._engaged = False
        self._needs_anchor = True
        self._anchored = False
        self._b = np.zeros(3)
        self._d = np.zeros(3)
        self._handle = np.zeros(3)
        self._held = np.zeros(self.layout.size)
        self._gripper = False
        self._measured: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def mode(self) -> FalconMode:
        return self._mode

    def sanitize(self, channels: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Replace dropouts (:mod:`~bimanual_gym.interface.haptic.dropouts`); returns (clean
        channels, names of the faulty)."""
        # The handle position is held as a whole: a partly valid position is no position.
        clean, faults, self._held = hold_dropouts(
            "falcon",
            channels,
            self.layout,
            self.action_names,
            self._held,
            self._button_slice.start,
            whole=self._pos_slice,
        )
        return clean, faults

    def update(self, channels: np.ndarray) -> tuple[FalconCommand, tuple[str, ...]]:
        """One device sample → (pose command, names of the channels that were dropouts)."""
        clean, faults = self.sanitize(channels)
        handle = clean[self._pos_slice]
        buttons = (clean[self._button_slice] >= BUTTON_PRESSED_AT).tolist()
        deadman, pos_button, ori_button, gripper = buttons
        self._gripper = bool(gripper)
        if pos_button and not ori_button:
            self._set_mode(FalconMode.POSITION)
        elif ori_button and not pos_button:
            self._set_mode(FalconMode.ORIENTATION)
        self._anchored = False
        pos_dropout = any(name.startswith("falcon/pos/") for name in faults)
        if not deadman or pos_dropout:
            self._engaged = False
            self._needs_anchor = True
        else:
            if self._needs_anchor:
                self._anchor(handle)
            self._engaged = True
            if self._mode is FalconMode.POSITION:
                self._pos_cmd = affine_map(handle, self._A, self._b)
            else:
                self._rpy_cmd = affine_map(handle, self._C, self._d)
        self._handle = handle
        return self.command(), faults

    def _set_mode(self, mode: FalconMode) -> None:
        if mode is not self._mode:
            self._mode = mode
            self._needs_anchor = True

    def _anchor(self, handle: np.ndarray) -> None:
        """Re-anchor the active map so that the current handle position gives the held pose
        (the active half taken from the measured pose when the env has told it)."""
        if self._measured is not None:
            if self._mode is FalconMode.POSITION:
                self._pos_cmd = self._measured[0].copy()
            else:
                self._rpy_cmd = self._measured[1].copy()
        self._b = anchored_offset(handle, self._A, self._pos_cmd)
        self._d = anchored_offset(handle, self._C, self._rpy_cmd)
        self._needs_anchor = False
        self._anchored = True

    def channels_for(
        self,
        pos_m: np.ndarray,
        quat_wxyz: np.ndarray,
        deadman: bool,
        mode: FalconMode,
        gripper: bool,
    ) -> np.ndarray:
        """The Falcon channels (7,) of a perfect operator who means the left end effector at
        (``pos_m``, ``quat_wxyz``) in CS0, given this map's state after its last update.

        With the deadman held in an unchanged, anchored mode, the handle goes where eq. 10
        (position mode: p_f = A⁻¹ (p_d − b)) or eq. 12 (orientation mode: o_f = C⁻¹ (o_d − d),
        o_d the Z-Y-X angles of ``quat_wxyz`` taken nearest to the current command) gives the
        meant pose; the other half of the pose is held by the map whatever is meant (the Falcon
        commands one half at a time). A step that (re)anchors the map — deadman pressed again,
        mode switched — commands no motion (the map re-anchors at the arm's measured pose), so
        the handle is put at the workspace centre there. When the meant pose needs the handle
        beyond the Falcon's workspace the operator clutches: this step releases the deadman with
        the handle at the centre, the next one presses it again (two steps without motion).
        """
        mode = FalconMode(mode)
        buttons = [
            float(deadman),
            float(mode is FalconMode.POSITION),
            float(mode is FalconMode.ORIENTATION),
            float(gripper),
        ]
        handle = np.zeros(3)
        if deadman and self._engaged and not self._needs_anchor and mode is self._mode:
            if mode is FalconMode.POSITION:
                handle = (np.asarray(pos_m, dtype=float) - self._b) / self._A
            else:
                rpy = quat_wxyz_to_rpy(quat_wxyz)
                rpy = self._rpy_cmd + wrap_to_pi(rpy - self._rpy_cmd)  # nearest the command
                handle = (rpy - self._d) / self._C
            if np.max(np.abs(handle)) > FALCON_WORKSPACE_M:  # clutch
                handle = np.zeros(3)
                buttons[0] = 0.0
        return np.array([*handle, *buttons])

    def hold(self, ee_pos_m: np.ndarray, ee_quat_wxyz: np.ndarray) -> None:
        """Tell the map the arm's measured pose (after each physics step). While disengaged the
        command holds it (where the arm stopped when the deadman was released); when a mode is
        (re)engaged its half of the pose starts from it. Either way the arm does not jump."""
        self._measured = (np.array(ee_pos_m, dtype=float), quat_wxyz_to_rpy(ee_quat_wxyz))
        if not self._engaged:
            self._pos_cmd, self._rpy_cmd = self._measured[0].copy(), self._measured[1].copy()

    def command(self) -> FalconCommand:
        """The pose command after the last update."""
        return FalconCommand(
            pos_m=self._pos_cmd.copy(),
            rpy_rad=self._rpy_cmd.copy(),
            quat_wxyz=rpy_to_quat_wxyz(self._rpy_cmd),
            mode=self._mode,
            engaged=self._engaged,
            gripper=self._gripper,
            handle_m=self._handle.copy(),
            anchored=self._anchored,
        )
