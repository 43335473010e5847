"""003's operator station as one interface: the Falcon drives the left arm, the Omni the right.

Action (15 channels): the Falcon's 7 (``falcon/pos/{x,y,z}`` [m], ``falcon/button/{deadman,
position_mode, orientation_mode, gripper}``), then the Omni's 8 (``omni/q/{0..5}`` [rad],
``omni/button/{deadman, gripper}``); bad input as documented in
:mod:`~bimanual_gym.interface.haptic.dropouts`.

Decoded state (observation ``operator/...``): the Falcon's pose command (position, Z-Y-X Euler
angles), mode (0 position, 1 orientation), deadman; the Omni's joint command q_d (eq. 15) and
deadman.

Feedback (observation ``haptic/...``, after the physics step): the force each device renders
[N] — the Falcon in its handle axes, the Omni in CS0 axes (003: "the user feel[s] the force as
if the haptic device was the robotic arm itself"). The devices render nothing by themselves
(003's assistance OFF: zero); what they render, and everything it takes to compute it (eq. 13's
field, the intention prediction, the filtered F/T force), is the assistance layer's
(:class:`~bimanual_gym.wrappers.haptic_assistance.HapticAssistance`). The interface only keeps
what the layer may render from, after each physics step: the left arm's measured end-effector
position (:attr:`HapticDevices.measured_left_pos`) and, through the ``tool_force`` it is handed
at construction, the contact force on the right arm's tool (:meth:`HapticDevices.tool_force`).

While the Falcon's deadman is released the map holds the arm's *measured* pose (it "stopped
immediately and kept still"), so pressing it again continues from where the arm stands.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar, values, vec3
from bimanual_gym.interface.haptic.channels import (
    BAXTER_HELD_JOINT,
    BAXTER_JOINTS,
    OMNI_CENTRE_RAD,
    falcon_layout,
    omni_layout,
)
from bimanual_gym.interface.haptic.falcon import (
    FalconCommand,
    FalconConfig,
    FalconInterface,
    FalconMode,
)
from bimanual_gym.interface.haptic.omni import OmniCommand, OmniConfig, OmniInterface
from bimanual_gym.interface.haptic_mapping import DirectDeviceMapping
from bimanual_gym.interface.operator_command import ArmCommand, Control, check_controls
from bimanual_gym.robots.ik import solve_ik

HAPTIC_SAMPLE_PERIOD_S = 0.02  # the env step: 003's PID references at 50 Hz (our choice)
# What an agent commands per arm besides the pose (Interface.task_controls).
FALCON_CONTROLS = (
    Control("deadman", levels=2, unit="1 held"),
    Control("mode", levels=2, unit="0 position, 1 orientation (003 §IV-C.1)"),
    Control("gripper", levels=2, unit="1 pressed"),
)
OMNI_CONTROLS = (
    Control("deadman", levels=2, unit="1 held"),
    Control("gripper", levels=2, unit="1 pressed"),
)
# Damped least-squares iterations per step of the Omni's task-space command, warm-started from
# the current joint command (a step's displacement is small: a few iterations converge).
IK_ITERATIONS = 50


def haptic_state_layout() -> ChannelLayout:
    return ChannelLayout(
        [
            vec3("operator/left/pos_cmd", unit="m (CS0)"),
            vec3("operator/left/rpy_cmd", unit="rad, Z-Y-X roll pitch yaw"),
            scalar("operator/left/mode", 0.0, 1.0, unit="0 position, 1 orientation"),
            scalar("operator/left/engaged", 0.0, 1.0, unit="1 deadman held"),
            values("operator/right/q_cmd", len(BAXTER_JOINTS), unit="rad (s0..w2)"),
            scalar("operator/right/engaged", 0.0, 1.0, unit="1 deadman held"),
        ]
    )


def haptic_feedback_layout() -> ChannelLayout:
    return ChannelLayout(
        [
            vec3("haptic/falcon/force", unit="N rendered, handle axes"),
            vec3("haptic/omni/force", unit="N rendered, CS0 axes"),
        ]
    )


class HapticDevices:
    """Falcon (left arm, task space) + Omni (right arm, joint space): 003 §IV-C."""

    sides = ("left", "right")

    def __init__(
        self,
        falcon: FalconConfig | None = None,
        omni: OmniConfig | None = None,
        tool_force: Callable[[mujoco.MjData], np.ndarray] | None = None,
        sample_period_s: float = HAPTIC_SAMPLE_PERIOD_S,
    ) -> None:
        """``tool_force(data)``: the environment's force on the right arm's tool [N], CS0 axes
        (the task's F/T reading after gravity compensation), what the Omni's force feedback
        reflects; None: the tool senses no force. ``sample_period_s``: the period both devices
        are read at, the env's operator period (the one place the haptic family's rate is set;
        the assistance layer reads it back as the env's ``dt``)."""
        if not (math.isfinite(sample_period_s) and sample_period_s > 0.0):
            raise ValueError(f"sample_period_s must be finite and > 0, got {sample_period_s!r}")
        self.falcon = FalconInterface(falcon)
        self.omni = OmniInterface(omni)
        self.sample_period_s = sample_period_s
        self.layout = falcon_layout() + omni_layout()
        self.action_names = self.layout.names
        self.state_layout = haptic_state_layout()
        self.feedback_layout = haptic_feedback_layout()
        self._n_falcon = self.falcon.layout.size
        self._scratch: tuple[mujoco.MjModel, mujoco.MjData] | None = None
        self._tool_force = tool_force
        self._data: mujoco.MjData | None = None
        self._left_pos = np.zeros(3)
        self._left_quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.reset()

    def reset(self, home_hand_poses: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None):
        """Hold the left arm's home pose and the Omni map's centre; everything released."""
        if home_hand_poses is not None and "left" in home_hand_poses:
            pos, quat_wxyz = home_hand_poses["left"]
            self.falcon.reset(pos, quat_wxyz)
        else:
            self.falcon.reset(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))
        self.omni.reset()
        self._last: dict[str, Any] | None = None

    def action_for(self, hand_poses: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """The devices at rest: handle centred, Omni at its joints' centre, nothing pressed
        (hand poses are not what these devices command; the arms hold still)."""
        action = np.zeros(self.layout.size)
        action[self._n_falcon : self._n_falcon + len(OMNI_CENTRE_RAD)] = OMNI_CENTRE_RAD
        return action

    def task_controls(self, side: str) -> tuple[Control, ...]:
        """Per arm besides the end-effector pose: the Falcon's deadman, mode and gripper
        buttons (left), the Omni's deadman and gripper (right). Neither family has a stiffness
        channel: 003's Baxter runs a kinematic PID, not tele-impedance."""
        if side not in self.sides:
            raise ValueError(f"unknown side {side!r}; valid sides: {self.sides}")
        return FALCON_CONTROLS if side == "left" else OMNI_CONTROLS

    def operator_command(self, env: Any) -> dict[str, ArmCommand]:
        """The devices' commands after the last update, as poses: the Falcon's pose command;
        the end-effector pose of the Omni's joint command (forward kinematics on ``env``)."""
        left, right = self.falcon.command(), self.omni.command()
        pos, quat = self._right_pose(env, right.q_rad)
        return {
            "left": ArmCommand(
                left.pos_m,
                left.quat_wxyz,
                {
                    "deadman": float(left.engaged),
                    "mode": float(left.mode),
                    "gripper": float(left.gripper),
                },
            ),
            "right": ArmCommand(
                pos, quat, {"deadman": float(right.engaged), "gripper": float(right.gripper)}
            ),
        }

    def channels_for(self, env: Any, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The channels (15,) of a perfect operator meaning ``commands``: the Falcon's by
        :meth:`FalconInterface.channels_for`; the Omni's from the right arm's joint targets that
        put the end effector at the meant pose (damped least-squares IK from the current joint
        command, e0 held, 003 §IV-C.2) by :meth:`OmniInterface.channels_for`."""
        left = check_controls("left", commands["left"], FALCON_CONTROLS)
        right = check_controls("right", commands["right"], OMNI_CONTROLS)
        falcon = self.falcon.channels_for(
            commands["left"].pos,
            commands["left"].quat_wxyz,
            left["deadman"] >= 1.0,
            FalconMode(int(left["mode"])),
            left["gripper"] >= 1.0,
        )
        q = self._right_ik(env, commands["right"])
        omni = self.omni.channels_for(q, right["deadman"] >= 1.0, right["gripper"] >= 1.0)
        return np.concatenate([falcon, omni])

    def _kinematics(self, env: Any) -> tuple[mujoco.MjData, Any]:
        """A scratch MjData of the env's model (its own, never the env's) and the right arm."""
        if self._scratch is None or self._scratch[0] is not env.model:
            self._scratch = (env.model, mujoco.MjData(env.model))
        return self._scratch[1], env.arms["right"]

    def _right_pose(self, env: Any, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        data, ids = self._kinematics(env)
        data.qpos[ids.qpos_ids] = q_rad
        mujoco.mj_kinematics(env.model, data)
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, data.site_xmat[ids.site_id])
        return data.site_xpos[ids.site_id].copy(), quat

    def _right_ik(self, env: Any, command: ArmCommand) -> np.ndarray:
        data, ids = self._kinematics(env)
        q = self.omni.command().q_rad
        data.qpos[ids.qpos_ids] = q
        keep = [i for i in range(len(BAXTER_JOINTS)) if i != BAXTER_HELD_JOINT]
        q_keep, _ = solve_ik(
            env.model,
            data,
            ids.site_id,
            ids.qpos_ids[keep],
            ids.dof_ids[keep],
            np.asarray(command.pos, dtype=float),
            np.asarray(command.quat_wxyz, dtype=float),
            q[keep],
            iterations=IK_ITERATIONS,
            tol=1e-8,
        )
        q[keep] = q_keep
        return q

    def decode(self, action: np.ndarray) -> tuple[dict[str, Any], tuple[str, ...]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.layout.size,):
            raise ValueError(f"action must have shape ({self.layout.size},), got {a.shape}")
        left, falcon_faults = self.falcon.update(a[: self._n_falcon])
        right, omni_faults = self.omni.update(a[self._n_falcon :])
        return {"left": left, "right": right}, falcon_faults + omni_faults

    def default_autonomy(self) -> DirectDeviceMapping:
        return DirectDeviceMapping()

    def state_vector(self, state: Mapping[str, Any] | None) -> np.ndarray:
        if state is None:
            left = self.falcon.command()
            right = self.omni.command()
        else:
            left, right = state["left"], state["right"]
        return np.array(_falcon_row(left) + _omni_row(right))

    def feedback(self, env: Any) -> np.ndarray:
        """After the physics step: hold the Falcon map at the measured pose while its deadman
        is released, keep what an assistance layer renders from; render nothing (zeros of
        ``feedback_layout``: the devices add no force of their own)."""
        data = env.data
        left = env.arms["left"].site_id
        self._data = data
        self._left_pos = data.site_xpos[left].copy()
        mujoco.mju_mat2Quat(self._left_quat, data.site_xmat[left])
        self.falcon.hold(self._left_pos, self._left_quat)
        return np.zeros(self.feedback_layout.size)

    @property
    def measured_left_pos(self) -> np.ndarray:
        """The left end effector's position [m] (CS0) after the last physics step: p^L of
        003 eq. 13."""
        return self._left_pos

    def tool_force(self) -> np.ndarray:
        """The environment's force on the right arm's tool [N], CS0 axes, after the last
        physics step (zeros without a ``tool_force`` source or before the first reset)."""
        if self._tool_force is None or self._data is None:
            return np.zeros(3)
        return np.asarray(self._tool_force(self._data), dtype=float)


def _falcon_row(cmd: FalconCommand) -> list[float]:
    return [
        *cmd.pos_m.tolist(),
        *cmd.rpy_rad.tolist(),
        float(cmd.mode),
        float(cmd.engaged),
    ]


def _omni_row(cmd: OmniCommand) -> list[float]:
    return [*cmd.q_rad.tolist(), float(cmd.engaged)]
