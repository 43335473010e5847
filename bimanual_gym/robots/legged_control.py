"""002's two legged manipulators as the ``Robots`` of a task, and their own controllers.

What 002 commands are high-level references (002 Fig. 3): velocities for the quadrupeds'
locomotion controllers, end-effector poses for the arms' controllers. Ours:

* **Trunk** (:class:`~bimanual_gym.control.references.BodyVelocityReference`): the command is
  clipped to the robot's speed limits (``QuadrupedModel.max_velocity``), turned into world axes
  by the trunk's yaw at the command, through a first-order filter (the model's response time
  τ: the actuators' activation) and tracked by stiff velocity servos ``k_v (act − v)`` on x, y,
  yaw (``k_v = M_ii / 10 ms``, M the joint-space inertia at the start posture): the trunk's
  velocity responds to the command as a first-order lag whatever its arm does to it. No
  reference (trigger released): v_ref = 0.
* **Arm** (:class:`~bimanual_gym.control.references.OffsetReference`, 002 eq. 1): at every new
  anchor (and every engagement) the controller takes x_sd^0, the end effector's position in the
  trunk's frame and the tool's pitch (and roll, for the ViperX's wrist rotate); the target is
  x_sd^0 + offset (x_sd^0 from the commanded posture, not the sagging measured one). The
  arm's yaw is not a free coordinate of a 4- or 5-DoF arm (the waist turns
  to reach the position: 002 Fig. 9, "the right hand is moved in the y-axis to send a yaw
  position to the robot arm"), so the offset's yaw is not used. Each operator step damped
  least-squares steps on the task [position; pitch; (roll)] of the joint targets' own
  kinematics (inverse kinematics of the commanded posture) move the servos' joint targets,
  within the servos' speed limits and the joint ranges; the servos (position control at
  1 kHz, torque within the stall torque) track them, sagging under load as a position-
  controlled Dynamixel does (the operator closes that loop by sight, as in 002). Released:
  the targets hold.
* **Gripper**: ``gripper_closed`` drives both fingers to closed (squeezing with the fingers'
  force limit) or open; None keeps the last command.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.control.references import (
    BodyVelocityReference,
    Dispatch,
    OffsetReference,
    check_keys,
)
from bimanual_gym.robots.legged import (
    A1_PINCHER,
    ALIENGO_VIPERX,
    BASE_SERVO_TIME_S,
    LeggedManipulator,
    add_legged_manipulator,
)
from bimanual_gym.robots.parts import ArmHandles, RobotPart, arm_handles

OFFSET_NAMES = ("x", "y", "z", "roll", "pitch", "yaw")
IK_ITERATIONS = 2  # damped least-squares steps per operator step (ours)


@dataclass(frozen=True)
class LeggedServoConfig:
    """The arms' inverse kinematics: the fraction of the remaining task error each
    least-squares iteration on the commanded posture closes (``gain``; ``IK_ITERATIONS`` per
    operator step, within the servos' speed limits) and the solve's damping λ (ours)."""

    gain: float = 0.7
    damping: float = 0.02

    def __post_init__(self) -> None:
        if not 0.0 < self.gain <= 1.0:
            raise ValueError(f"gain must be in (0, 1], got {self.gain!r}")
        if not (math.isfinite(self.damping) and self.damping > 0.0):
            raise ValueError(f"damping must be > 0, got {self.damping!r}")


@dataclass(frozen=True)
class LeggedManipulators:
    """002's robots (the A1 + Pincher and the Aliengo + ViperX by default) and where each
    starts: the ``Robots`` of a task (:class:`~bimanual_gym.envs.teleop_env.Robots`)."""

    robots: tuple[LeggedManipulator, ...] = (A1_PINCHER, ALIENGO_VIPERX)
    floor_z: float = 0.0  # the robots stand on the floor at the world's z = 0

    @property
    def parts(self) -> tuple[RobotPart, ...]:
        return tuple(p for robot in self.robots for p in robot.parts())

    def robot(self, part: str) -> LeggedManipulator:
        """The robot one of whose parts is ``part``."""
        for robot in self.robots:
            if part in (robot.base, robot.arm):
                return robot
        raise KeyError(f"no robot has a part {part!r}; parts: {[p.name for p in self.parts]}")

    def new_spec(self) -> mujoco.MjSpec:
        return mujoco.MjSpec()

    def build(self, spec: mujoco.MjSpec) -> None:
        for robot in self.robots:
            add_legged_manipulator(spec, robot)

    def controller(
        self, model: mujoco.MjModel, config: LeggedServoConfig | None, period_s: float
    ) -> LeggedServos:
        return LeggedServos(model, self.robots, config, period_s)


class LeggedServos:
    """The controller of 002's robots (module docstring); names resolved once, here."""

    def __init__(
        self,
        model: mujoco.MjModel,
        robots: Sequence[LeggedManipulator],
        config: LeggedServoConfig | None,
        period_s: float,
    ) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.config = config if config is not None else LeggedServoConfig()
        self.period_s = float(period_s)
        self.robots = tuple(robots)
        self._model = model
        self.arms: dict[str, ArmHandles] = {}
        self._arm_act: dict[str, np.ndarray] = {}
        self._finger_act: dict[str, np.ndarray] = {}
        self._finger_open: dict[str, float] = {}
        self._range: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._vmax: dict[str, np.ndarray] = {}
        self._trunk: dict[str, int] = {}  # arm → its trunk body
        self._pitch: dict[str, np.ndarray] = {}  # task rows of pitch and roll, per arm
        self._roll: dict[str, np.ndarray | None] = {}
        self._base_act: dict[str, np.ndarray] = {}
        self._base_qpos: dict[str, np.ndarray] = {}
        self._limits: dict[str, np.ndarray] = {}
        scratch = mujoco.MjData(model)
        mujoco.mj_forward(model, scratch)
        inertia = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, scratch, inertia)
        for robot in self.robots:
            base, arm = robot.parts()
            kin = robot.kinematics
            self.arms[arm.name] = arm_handles(model, arm)
            self._arm_act[arm.name] = np.array(
                [model.actuator(f"{j}_servo").id for j in arm.joints]
            )
            self._finger_act[arm.name] = np.array(
                [model.actuator(f"{f}_servo").id for f in robot.fingers]
            )
            self._finger_open[arm.name] = kin.finger_travel_m
            jids = [model.joint(j).id for j in arm.joints]
            self._range[arm.name] = (model.jnt_range[jids, 0], model.jnt_range[jids, 1])
            self._vmax[arm.name] = kin.speed_limits
            self._trunk[arm.name] = model.body(robot.trunk_body).id
            pitch = np.array([float(j.axis == (0.0, 1.0, 0.0)) for j in kin.joints])
            self._pitch[arm.name] = pitch
            self._roll[arm.name] = (
                np.array([float(j.axis == (1.0, 0.0, 0.0)) for j in kin.joints])
                if kin.has_wrist_roll
                else None
            )
            act = np.array(
                [model.actuator(f"{base.name}/{j}_velocity").id for j in ("x", "y", "yaw")]
            )
            self._base_act[base.name] = act
            dofs = model.jnt_dofadr[[model.joint(j).id for j in base.joints]]
            self._base_qpos[base.name] = model.jnt_qposadr[[model.joint(j).id for j in base.joints]]
            for a, dof in zip(act, dofs, strict=True):
                kv = inertia[dof, dof] / BASE_SERVO_TIME_S  # the servo behind the filter
                model.actuator_gainprm[a, 0] = kv
                model.actuator_biasprm[a, 2] = -kv
            self._limits[base.name] = np.array(robot.quadruped.max_velocity)
        self._jac = np.zeros((6, model.nv))
        self._scratch = mujoco.MjData(model)
        self._arm_law = Dispatch({OffsetReference: self._arm})
        self._base_law = Dispatch({BodyVelocityReference: self._base})
        self.reset(None)

    # -- protocol ------------------------------------------------------------------------
    def accepts(self) -> dict[str, tuple[type, ...]]:
        out: dict[str, tuple[type, ...]] = {}
        for robot in self.robots:
            out[robot.base] = self._base_law.types
            out[robot.arm] = self._arm_law.types
        return out

    def reset(self, data: mujoco.MjData | None) -> None:
        """Joint targets at the current joint positions, grippers open, bases at rest, no
        anchor taken."""
        self.joint_targets = {
            arm: np.zeros(len(ids.qpos_ids)) if data is None else data.qpos[ids.qpos_ids].copy()
            for arm, ids in self.arms.items()
        }
        self.gripper_closed = dict.fromkeys(self.arms, False)
        self._anchor: dict[str, int | None] = dict.fromkeys(self.arms)
        self._engaged = dict.fromkeys(self.arms, False)
        self.anchor_task: dict[str, np.ndarray] = {a: np.zeros(6) for a in self.arms}
        # What the arms and bases are commanded now (metrics, plots: 002 Fig. 5-10).
        self.task_target: dict[str, np.ndarray | None] = dict.fromkeys(self.arms)
        self.base_command = {b: np.zeros(3) for b in self._base_act}
        if data is None:
            return
        for arm in self.arms:
            data.ctrl[self._arm_act[arm]] = self.joint_targets[arm]
            data.ctrl[self._finger_act[arm]] = self._finger_open[arm]
        for act in self._base_act.values():
            data.ctrl[act] = 0.0
            data.act[self._model.actuator_actadr[act]] = 0.0

    def command(self, data: mujoco.MjData, references: Mapping[str, object]) -> None:
        """One operator step: every base's velocity (none given: stop), every arm's joint
        targets and gripper (none given: hold)."""
        check_keys(self.accepts(), references)
        for base, act in self._base_act.items():
            ref = references.get(base)
            v = np.zeros(3) if ref is None else self._base_law(base, ref)
            self.base_command[base] = v
            yaw = data.qpos[self._base_qpos[base][2]]
            c, s = math.cos(yaw), math.sin(yaw)
            data.ctrl[act] = (c * v[0] - s * v[1], s * v[0] + c * v[1], v[2])
        for arm in self.arms:
            ref = references.get(arm)
            if ref is None:
                self._engaged[arm] = False
            else:
                self._arm_law(arm, ref, data)
            data.ctrl[self._arm_act[arm]] = self.joint_targets[arm]
            closed = self.gripper_closed[arm]
            data.ctrl[self._finger_act[arm]] = 0.0 if closed else self._finger_open[arm]

    def _base(self, key: str, ref: BodyVelocityReference) -> np.ndarray:
        v = np.asarray(ref.velocity, dtype=float)
        if v.shape != (3,) or not np.all(np.isfinite(v)):
            raise ValueError(f"{key}: a body velocity is 3 finite numbers, got {ref.velocity!r}")
        limit = self._limits[key]
        return np.clip(v, -limit, limit)

    def task_state(self, data: mujoco.MjData, arm: str) -> np.ndarray:
        """The arm's task coordinates now: end-effector position in its trunk's frame [m], then
        (roll, pitch, yaw) [rad]: roll the wrist rotate (0 without one), pitch the tool's
        (the sum of the pitch joints), yaw the waist's."""
        ids = self.arms[arm]
        trunk = self._trunk[arm]
        rel = data.site_xpos[ids.site_id] - data.xpos[trunk]
        R = data.xmat[trunk].reshape(3, 3)
        q = data.qpos[ids.qpos_ids]
        roll = 0.0 if self._roll[arm] is None else float(self._roll[arm] @ q)
        return np.array([*(R.T @ rel), roll, float(self._pitch[arm] @ q), float(q[0])])

    def _arm(self, key: str, ref: OffsetReference, data: mujoco.MjData) -> None:
        if ref.gripper_closed is not None:
            self.gripper_closed[key] = bool(ref.gripper_closed)
        if not ref.engaged:
            self._engaged[key] = False
            return
        offset = np.asarray(ref.offset, dtype=float)
        if offset.shape != (6,) or not np.all(np.isfinite(offset)):
            raise ValueError(f"{key}: an offset is 6 finite numbers, got {ref.offset!r}")
        if not self._engaged[key] or ref.anchor != self._anchor[key]:
            # x_sd^0 (002 eq. 1): the commanded pose, so a re-anchored reference continues
            # from where the arm is told to be (the measured pose sags under load).
            self.anchor_task[key] = self.commanded_task(data, key)
            self._anchor[key], self._engaged[key] = ref.anchor, True
        target = self.anchor_task[key] + offset
        self.task_target[key] = target
        self._step_towards(key, target, data)

    def _targets_kinematics(self, arm: str, data: mujoco.MjData) -> mujoco.MjData:
        """A scratch copy of the scene with ``arm``'s joints at their targets (the commanded
        posture), kinematics and Jacobians up to date."""
        scratch = self._scratch
        scratch.qpos[:] = data.qpos
        scratch.qpos[self.arms[arm].qpos_ids] = self.joint_targets[arm]
        mujoco.mj_kinematics(self._model, scratch)
        mujoco.mj_comPos(self._model, scratch)
        return scratch

    def commanded_task(self, data: mujoco.MjData, arm: str) -> np.ndarray:
        """The task coordinates of the arm's joint targets (where the servos are told to go)."""
        return self.task_state(self._targets_kinematics(arm, data), arm)

    def _step_towards(self, arm: str, target: np.ndarray, data: mujoco.MjData) -> None:
        """Move the joint targets towards the task target: damped least-squares steps on the
        targets' own kinematics (inverse kinematics of the commanded posture, so the servos'
        lag and sag under load do not enter the loop), within the servos' speed limits per
        operator step and the joint ranges."""
        ids = self.arms[arm]
        lo, hi = self._range[arm]
        budget = self._vmax[arm] * self.period_s
        for _ in range(IK_ITERATIONS):
            scratch = self._targets_kinematics(arm, data)
            now = self.task_state(scratch, arm)
            R = scratch.xmat[self._trunk[arm]].reshape(3, 3)
            mujoco.mj_jacSite(self._model, scratch, self._jac[:3], None, ids.site_id)
            rows = [R.T @ self._jac[:3, ids.dof_ids], self._pitch[arm][None, :]]
            error = [target[:3] - now[:3], [target[4] - now[4]]]
            if self._roll[arm] is not None:
                rows.append(self._roll[arm][None, :])
                error.append([target[3] - now[3]])
            J = np.vstack(rows)
            e = self.config.gain * np.concatenate(error)
            lam = self.config.damping
            dq = J.T @ np.linalg.solve(J @ J.T + lam**2 * np.eye(J.shape[0]), e)
            dq = dq / max(1.0, float(np.max(np.abs(dq) / budget)))
            budget = budget - np.abs(dq)
            self.joint_targets[arm] = np.clip(self.joint_targets[arm] + dq, lo, hi)
            if not np.all(budget > 1e-9):
                break

    # -- recording -------------------------------------------------------------------------
    def reference_names(self, key: str) -> tuple[str, ...]:
        if key in self._base_act:
            return tuple(f"{key}/velocity/{a}" for a in ("forward", "sideways", "yaw"))
        if key in self.arms:
            return (
                *(f"{key}/offset/{a}" for a in OFFSET_NAMES),
                f"{key}/anchor",
                f"{key}/engaged",
                f"{key}/gripper_closed",
            )
        raise KeyError(f"no part {key!r}; parts: {tuple(self.accepts())}")

    def reference_row(self, key: str, reference: object) -> list[float]:
        if key in self._base_act:
            return [float(v) for v in reference.velocity]  # type: ignore[attr-defined]
        ref: OffsetReference = reference  # type: ignore[assignment]
        grip = -1.0 if ref.gripper_closed is None else float(ref.gripper_closed)
        return [*map(float, ref.offset), float(ref.anchor), float(ref.engaged), grip]

    def reference_from_row(self, key: str, row: np.ndarray) -> object:
        row = np.asarray(row, dtype=float)
        size = len(self.reference_names(key))
        if row.shape != (size,) or not np.all(np.isfinite(row)):
            raise ValueError(f"{key}: a reference row is {size} finite numbers, got {row.shape}")
        if key in self._base_act:
            return BodyVelocityReference(row.copy())
        grip = None if row[8] < -0.5 else bool(row[8] >= 0.5)
        return OffsetReference(row[:6].copy(), round(float(row[6])), bool(row[7] >= 0.5), grip)
