"""A task-space action for learning agents, turned into the operator's own channels.

Per arm (looped over the env's sides), all in [−1, 1], float32:

* ``<side>/ee_displacement/{x,y,z}``: the meant pose's translation this step, × ``max_step_m``
  [m], world axes;
* ``<side>/ee_rotation/{x,y,z}``: its rotation this step as a world-frame rotation vector,
  × ``max_step_rad`` [rad] (the norm clipped to ``max_step_rad``), applied on the left;
* ``<side>/<control>``: the controls the interface family has besides the pose
  (``Interface.task_controls``): the armbands' stiffness index s_a (000 eq. 2, u = −1 → 0,
  1 → 1) and gesture (three bins in order: rest, fist, spread, 000 §II-C); the Falcon's
  deadman, mode (0 position, 1 orientation) and gripper buttons, the Omni's deadman and gripper
  (u ≥ 0 pressed; 003 §IV-C).

The displacement moves the pose the operator's command holds now (``Interface.operator_command``:
the decoded hand pose for the armbands, the Falcon's pose command, the end-effector pose of the
Omni's joint command), and ``Interface.channels_for`` turns the meant poses and controls into
the channels a perfect operator would produce (the armbands' IMU quaternions and EMG envelopes;
the Falcon's handle and buttons; the Omni's joints and buttons). The env then runs its whole
human-interface pipeline on them — decoding, dropouts, the autonomy chain, the controller — so
an agent acts as a perfect operator of that family would, and what the family cannot do (the
Falcon moves one half of the pose at a time; a released deadman holds the arm) binds the agent
too.

Bad input: a non-finite entry raises ``ValueError`` naming it; entries outside [−1, 1] are
clipped (learning libraries sample past the bounds).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, scalar, vec3
from bimanual_gym.geometry import quat_mul, rotvec_between, rotvec_to_quat
from bimanual_gym.interface.operator_command import ArmCommand, Control

MAX_STEP_M = 0.01  # 0.5 m/s at the 50 Hz operator rate: a brisk hand motion
MAX_STEP_RAD = 0.05  # 2.5 rad/s


class TaskSpaceAction(gym.ActionWrapper, gym.utils.RecordConstructorArgs):
    """Per arm a normalised end-effector displacement and rotation plus the family's controls
    (module docstring), as the env's own operator channels."""

    def __init__(
        self, env: gym.Env, max_step_m: float = MAX_STEP_M, max_step_rad: float = MAX_STEP_RAD
    ) -> None:
        for name, value in (("max_step_m", max_step_m), ("max_step_rad", max_step_rad)):
            if not (np.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        gym.utils.RecordConstructorArgs.__init__(
            self, max_step_m=max_step_m, max_step_rad=max_step_rad
        )
        gym.ActionWrapper.__init__(self, env)
        self.max_step_m = float(max_step_m)
        self.max_step_rad = float(max_step_rad)
        self._env = env.unwrapped
        self._interface = self._env.interface
        self.controls = {side: self._interface.task_controls(side) for side in self._env.sides}
        groups: list[ChannelGroup] = []
        self._slices: dict[str, tuple[slice, slice, slice]] = {}
        for side, controls in self.controls.items():
            start = sum(g.size for g in groups)
            groups += [
                vec3(f"{side}/ee_displacement", -1.0, 1.0, unit=f"× {max_step_m:g} m, world"),
                vec3(f"{side}/ee_rotation", -1.0, 1.0, unit=f"× {max_step_rad:g} rad, world"),
                *(scalar(f"{side}/{c.name}", -1.0, 1.0, unit=_control_unit(c)) for c in controls),
            ]
            stop = sum(g.size for g in groups)
            self._slices[side] = (
                slice(start, start + 3),
                slice(start + 3, start + 6),
                slice(start + 6, stop),
            )
        self.layout = ChannelLayout(groups)
        self.action_names: tuple[str, ...] = self.layout.names
        self.action_space = gym.spaces.Box(-1.0, 1.0, (self.layout.size,), dtype=np.float32)

    def commands(self, action: np.ndarray) -> dict[str, ArmCommand]:
        """The meant pose and controls per arm for a normalised action (module docstring)."""
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {a.shape}")
        bad = ~np.isfinite(a)
        if bad.any():
            raise ValueError(
                f"non-finite action entries: {[self.action_names[i] for i in np.flatnonzero(bad)]}"
            )
        a = np.clip(a, -1.0, 1.0)
        now = self._interface.operator_command(self._env)
        commands = {}
        for side, (move, turn, ctrl) in self._slices.items():
            rotvec = a[turn] * self.max_step_rad
            norm = float(np.linalg.norm(rotvec))
            if norm > self.max_step_rad:
                rotvec *= self.max_step_rad / norm
            quat = quat_mul(rotvec_to_quat(rotvec), now[side].quat_wxyz)
            commands[side] = ArmCommand(
                now[side].pos + a[move] * self.max_step_m,
                quat / np.linalg.norm(quat),
                {c.name: c.from_unit(u) for c, u in zip(self.controls[side], a[ctrl], strict=True)},
            )
        return commands

    def action(self, action: np.ndarray) -> np.ndarray:
        return self._interface.channels_for(self._env, self.commands(action))

    def unit_action(self, commands: dict[str, ArmCommand]) -> np.ndarray:
        """The normalised action that moves each arm's command to ``commands`` in one step
        (displacements clipped to one step's reach): for scripted or demonstrated commands."""
        now = self._interface.operator_command(self._env)
        out = np.zeros(self.action_space.shape, dtype=np.float32)
        for side, (move, turn, ctrl) in self._slices.items():
            cmd = commands[side]
            out[move] = np.clip((cmd.pos - now[side].pos) / self.max_step_m, -1.0, 1.0)
            out[turn] = np.clip(
                rotvec_between(cmd.quat_wxyz, now[side].quat_wxyz) / self.max_step_rad, -1, 1
            )
            out[ctrl] = [c.to_unit(cmd.controls[c.name]) for c in self.controls[side]]
        return out


def _control_unit(control: Control) -> str:
    if control.levels:
        return f"{control.levels} bins in order: {control.unit}"
    return f"→ [{control.low:g}, {control.high:g}]: {control.unit}"
