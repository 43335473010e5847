"""Kinematic PID control of Baxter's arms (003 §III-A eq. 5, gains of §V), over joint servos.

003 assumes the manufacturer's low-level joint controllers track a reference "with negligible
errors" and closes only a kinematic loop around them:

    u(t) = K_p e(t) + K_i ∫ e dt + K_d de/dt                                     (003 eq. 5)

Which law an arm runs follows from the type of its reference (:mod:`~bimanual_gym.control.
references`, dispatched through a table): a :class:`PoseReference` runs the task-space loop
with ``KinematicConfig.task_gains``, a :class:`JointReference` the joint-space loop with
``joint_gains`` — in 003 the left arm gets the first (the Falcon), the right the second (the
Omni), but any arm part may get either.

* **Task space (003's left arm: whiteboard, Falcon)**: e = [e_p; e_o], the task-space pose
  error of the end effector, and u = ẋ_d, the desired end-effector twist; K_p = diag(2, 2, 2,
  0.5, 0.5, 0.5), K_i = 0, K_d = diag(0.2, 0.2, 0.2, 0.05, 0.05, 0.05). "In pos control mode
  e_o = 0, whereas in ori control mode e_p = 0" (the second printed as e_o in 003; read as e_p). The
  twist becomes joint velocities through the damped least-squares inverse of the Jacobian,
  q̇_d = J^T (J J^T + λ² I)^-1 u, plus a slow pull of the redundant joint towards the start
  posture inside J's null space (003 gives no redundancy resolution; ours keeps the elbow from
  drifting over a 150 s trial).
* **Joint space (003's right arm: eraser, Omni)**: e = q_d − q in joint space, u = q̇_d,
  K_p = 2 and K_d = 0.1 for every joint (003 lists six; Baxter's held joint e0 gets the same,
  its reference is constant).

Our readings: e_o is the rotation vector of q_d q^-1 (world frame); de/dt is the backward
difference of e over the operator period T (the interface's sample period, handed over by the
env: the spacing of the references; where T is not a whole number of physics steps the physics
time between two commands varies by a step, T does not), on the error, as eq. 5 is written; its
memory is cleared when an arm is engaged or its mode changes, so a re-anchored reference gives no
derivative kick); q̇_d is scaled down as a whole where a joint would exceed Baxter's velocity
limits (URDF), so the end effector keeps its direction of motion.

**Deadman**: a reference with ``engaged`` False makes u = 0, and at the release the servo
references are set to the joints' positions of that instant, so the arm "stopped immediately
and kept still" (003 §IV-C.1) instead of catching up with where its references had got to.

**Low-level servos** (the "accurate, robust and fast" controllers 003 assumes, made native): per
joint one MuJoCo ``general`` actuator with an integrator activation: act = ∫ q̇_d dt is the
joint reference (clamped to the joint range), and the actuator applies k_p (act − q) − k_v q̇,
within the joint torque limits, at every 1 kHz physics step. Gravity compensation is the
bodies' ``gravcomp`` (Baxter's own). Gains: :class:`ServoConfig`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.control.references import Dispatch, JointReference, PoseReference, check_keys
from bimanual_gym.geometry import rotvec_between
from bimanual_gym.robots.baxter import BAXTER_VELOCITY_LIMITS_RAD_S
from bimanual_gym.robots.parts import ArmHandles, RobotPart, arm_handles, arm_parts

__all__ = [
    "LEFT_TASK_GAINS",
    "RIGHT_JOINT_GAINS",
    "JointReference",
    "KinematicConfig",
    "KinematicPid",
    "PidGains",
    "PoseReference",
    "ServoConfig",
    "add_joint_servos",
]


@dataclass(frozen=True)
class ServoConfig:
    """Joint servo gains, per joint s0..w2: stiffness ``kp`` [Nm/rad], damping ``kv`` [Nm s/rad],
    and the velocity limits the servos' references are clamped to [rad/s].

    Not published (Baxter's series-elastic actuators run Rethink's own loop). Ours: stiff
    enough that the arm follows the 50 Hz PID references within a few mm, soft enough that
    pressing the eraser into the board builds force over millimetres, as on a compliant
    series-elastic arm (the stiffness the eraser meets is measured in
    ``tests/test_kinematic_control.py``); ``kv`` damps each joint near critically. Velocity
    limits: Baxter's URDF.
    """

    kp: tuple[float, ...] = (600.0, 600.0, 400.0, 400.0, 120.0, 120.0, 60.0)
    kv: tuple[float, ...] = (80.0, 80.0, 40.0, 40.0, 6.0, 6.0, 2.0)
    max_velocity: tuple[float, ...] = BAXTER_VELOCITY_LIMITS_RAD_S

    def __post_init__(self) -> None:
        for name in ("kp", "kv", "max_velocity"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (len(self.kp),) or not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ValueError(
                    f"ServoConfig.{name} must be {len(self.kp)} finite values >= 0 (one a joint)"
                )
        if not all(v > 0 for v in self.max_velocity):
            raise ValueError("ServoConfig.max_velocity must be > 0")


@dataclass(frozen=True)
class PidGains:
    """Diagonal K_p, K_d of 003 eq. 5 (K_i = 0 in 003 §V; the integral term is not modelled)."""

    kp: tuple[float, ...]
    kd: tuple[float, ...]


# 003 §V: the task-space gains of the left arm, the joint-space gains of the right.
LEFT_TASK_GAINS = PidGains(kp=(2.0, 2.0, 2.0, 0.5, 0.5, 0.5), kd=(0.2, 0.2, 0.2, 0.05, 0.05, 0.05))
RIGHT_JOINT_GAINS = PidGains(kp=(2.0,) * 7, kd=(0.1,) * 7)


@dataclass(frozen=True)
class KinematicConfig:
    """The kinematic loop: the gains of each law (task space: 6 values; joint space: one a
    joint of the arm it drives), the servos, the DLS damping λ [m] and the null-space pull
    [1/s]."""

    task_gains: PidGains = LEFT_TASK_GAINS
    joint_gains: PidGains = RIGHT_JOINT_GAINS
    servo: ServoConfig = ServoConfig()
    dls_damping: float = 0.01
    null_gain: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dls_damping) and self.dls_damping > 0.0):
            raise ValueError(f"dls_damping must be > 0, got {self.dls_damping!r}")
        if not (math.isfinite(self.null_gain) and self.null_gain >= 0.0):
            raise ValueError(f"null_gain must be >= 0, got {self.null_gain!r}")
        if len(self.task_gains.kp) != 6 or len(self.task_gains.kd) != 6:
            raise ValueError("task_gains: 6 values each of kp and kd (a twist)")


def add_joint_servos(scene: mujoco.MjSpec, parts: Sequence[RobotPart], servo: ServoConfig) -> None:
    """Add the integrating joint servo of every joint of every arm part (module docstring)."""
    for part in arm_parts(tuple(parts)):
        if part.n_joints != len(servo.kp):
            raise ValueError(f"{part.name}: {part.n_joints} joints, {len(servo.kp)} servo gains")
        for j, name in enumerate(part.joints):
            vmax = servo.max_velocity[j]
            lo, hi = scene.joint(name).range
            kp, kv = servo.kp[j], servo.kv[j]
            scene.add_actuator(
                name=f"{name}_servo",
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                target=name,
                dyntype=mujoco.mjtDyn.mjDYN_INTEGRATOR,
                gaintype=mujoco.mjtGain.mjGAIN_FIXED,
                gainprm=[kp] + [0.0] * 9,
                biastype=mujoco.mjtBias.mjBIAS_AFFINE,
                biasprm=[0.0, -kp, -kv] + [0.0] * 7,
                ctrllimited=1,
                ctrlrange=[-vmax, vmax],
                actlimited=1,
                actrange=[lo, hi],
            )


class KinematicPid:
    """003's kinematic PID loop for every arm part; each arm's law follows from its reference's
    type: :class:`PoseReference` (task space) or :class:`JointReference` (joint space).

    :meth:`command` runs once per operator step (every ``period_s``, the interface's sample
    period) and writes q̇_d to the servos' controls.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        parts: Sequence[RobotPart],
        config: KinematicConfig | None,
        period_s: float,
    ) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.config = config if config is not None else KinematicConfig()
        self.parts = arm_parts(tuple(parts))
        self.sides = tuple(p.name for p in self.parts)
        self._model = model
        self.period_s = float(period_s)
        self.arms: dict[str, ArmHandles] = {p.name: arm_handles(model, p) for p in self.parts}
        self._act: dict[str, np.ndarray] = {}
        self._act_adr: dict[str, np.ndarray] = {}
        self._dofs: dict[str, slice] = {}
        self._n: dict[str, int] = {}
        for part in self.parts:
            side, ids = part.name, self.arms[part.name]
            act = np.array([model.actuator(f"{j}_servo").id for j in part.joints])
            self._act[side] = act
            self._act_adr[side] = model.actuator_actadr[act]
            start = int(ids.dof_ids[0])
            if not np.array_equal(ids.dof_ids, start + np.arange(len(ids.dof_ids))):
                raise ValueError(f"{side} arm dofs must be consecutive in the model")
            self._dofs[side] = slice(start, start + len(ids.dof_ids))
            self._n[side] = part.n_joints
        self._vmax = np.array(self.config.servo.max_velocity, dtype=float)
        self._jac = np.zeros((6, model.nv))
        c = self.config
        self._task_kp = np.asarray(c.task_gains.kp, dtype=float)
        self._task_kd = np.asarray(c.task_gains.kd, dtype=float)
        self._joint_kp = np.asarray(c.joint_gains.kp, dtype=float)
        self._joint_kd = np.asarray(c.joint_gains.kd, dtype=float)
        self._arm_jac = {s: np.empty((6, n)) for s, n in self._n.items()}
        self._jjt = np.empty((6, 6))
        self._jjt_exact = np.empty((6, 6))
        # Diagonal views, made once (a flat iterator per step costs more than the addition).
        self._jjt_diag = self._jjt.reshape(36)[::7]
        self._jjt_exact_diag = self._jjt_exact.reshape(36)[::7]
        self._y = np.empty(6)
        self._quat = np.empty(4)
        self.posture = {side: np.zeros(n) for side, n in self._n.items()}
        self._law = Dispatch({PoseReference: self._task_space, JointReference: self._joint_space})
        self._row = Dispatch({PoseReference: self._pose_row, JointReference: self._joint_row})
        self.reset_memory()

    def accepts(self) -> dict[str, tuple[type, ...]]:
        return dict.fromkeys(self.sides, self._law.types)

    def reset_memory(self) -> None:
        """Forget the derivative memory and the last engagement of every arm."""
        self._prev_error: dict[str, np.ndarray | None] = dict.fromkeys(self.sides)
        self._prev_key: dict[str, tuple | None] = dict.fromkeys(self.sides)
        self.velocity = {side: np.zeros(n) for side, n in self._n.items()}
        self._engaged = dict.fromkeys(self.sides, False)

    def reset(self, data: mujoco.MjData) -> None:
        """Servo references at the current joint positions, zero velocity, no memory; the
        current posture becomes the one the null-space term keeps."""
        for side, ids in self.arms.items():
            q = data.qpos[ids.qpos_ids]
            data.act[self._act_adr[side]] = q
            data.ctrl[self._act[side]] = 0.0
            self.posture[side] = q.copy()
        self.reset_memory()

    def command(self, data: mujoco.MjData, references: Mapping[str, object]) -> None:
        """One operator step: u of eq. 5 per arm → q̇_d on the servos."""
        if len(references) != len(self.sides):
            check_keys(self.accepts(), references)
        for side in self.sides:
            qd = self._law(side, references[side], data)
            # Velocity limits: the whole vector scaled down, so the motion keeps its direction.
            if self._engaged[side]:
                qd = qd / max(1.0, float((np.abs(qd) / self._vmax).max()))
            data.ctrl[self._act[side]] = qd
            self.velocity[side] = qd

    def _derivative(self, side: str, error: np.ndarray, key: tuple) -> np.ndarray:
        prev = self._prev_error[side]
        if prev is None or self._prev_key[side] != key:
            rate = np.zeros_like(error)
        else:
            rate = (error - prev) / self.period_s
        self._prev_error[side], self._prev_key[side] = error, key
        return rate

    def _idle(self, data: mujoco.MjData, side: str) -> np.ndarray:
        if self._engaged[side]:  # just released: the servos hold where the joints are now
            data.act[self._act_adr[side]] = data.qpos[self.arms[side].qpos_ids]
            self._engaged[side] = False
        self._prev_error[side] = self._prev_key[side] = None
        return np.zeros(self._n[side])

    def _task_space(self, side: str, ref: PoseReference, data: mujoco.MjData) -> np.ndarray:
        if not ref.engaged:
            return self._idle(data, side)
        self._engaged[side] = True
        ids = self.arms[side]
        site = ids.site_id
        error = np.zeros(6)
        if ref.track_position:
            error[:3] = ref.pos - data.site_xpos[site]
        if ref.track_orientation:
            quat = self._quat
            mujoco.mju_mat2Quat(quat, data.site_xmat[site])
            rotvec_between(ref.quat_wxyz, quat, out=error[3:])
        key = (ref.track_position, ref.track_orientation)
        twist = self._task_kp * error + self._task_kd * self._derivative(side, error, key)
        jac, j, jjt, y = self._jac, self._arm_jac[side], self._jjt, self._y
        mujoco.mj_jacSite(self._model, data, jac[:3], jac[3:], site)
        j[:] = jac[:, self._dofs[side]]
        # q̇ = Jᵀ (J Jᵀ + λ² I)⁻¹ u (damped least squares), by MuJoCo's Cholesky routines.
        mujoco.mju_mulMatMatT(jjt, j, j)
        jjt_exact = self._jjt_exact
        jjt_exact[:] = jjt
        self._jjt_diag += self.config.dls_damping**2
        mujoco.mju_cholFactor(jjt, 0.0)
        mujoco.mju_cholSolve(y, jjt, twist)
        qd = j.T @ y
        # Null-space pull towards the start posture: (I - J^+ J) k (q0 - q), with the exact
        # projector (J has full row rank in Baxter's working region), so it moves no end effector.
        pull = self.config.null_gain * (self.posture[side] - data.qpos[ids.qpos_ids])
        self._jjt_exact_diag += 1e-10
        mujoco.mju_cholFactor(jjt_exact, 0.0)
        mujoco.mju_cholSolve(y, jjt_exact, j @ pull)
        qd += pull - j.T @ y
        return qd

    def _joint_space(self, side: str, ref: JointReference, data: mujoco.MjData) -> np.ndarray:
        if not ref.engaged:
            return self._idle(data, side)
        self._engaged[side] = True
        kp, kd = self._joint_kp, self._joint_kd
        if len(kp) != self._n[side]:
            raise ValueError(f"{side}: joint-space PID needs {self._n[side]} gains, got {len(kp)}")
        error = np.asarray(ref.q_rad, dtype=float) - data.qpos[self.arms[side].qpos_ids]
        return kp * error + kd * self._derivative(side, error, ("joint",))

    # -- recording ---------------------------------------------------------------------------
    def reference_names(self, side: str) -> tuple[str, ...]:
        """Names of one arm's reference row (what :meth:`reference_row` returns)."""
        part = self.parts[self.sides.index(side)] if side in self.sides else None
        if part is None:
            raise KeyError(f"no arm {side!r}; arms: {self.sides}")
        pose = [f"{side}/pos/{a}" for a in "xyz"] + [f"{side}/quat/{a}" for a in "wxyz"]
        joints = [f"{side}/q/{j.rsplit('/', 1)[-1]}" for j in part.joints]
        flags = [f"{side}/engaged", f"{side}/track_position", f"{side}/track_orientation"]
        return (*pose, *joints, *flags)

    def reference_row(self, side: str, ref: object) -> list[float]:
        """One arm's reference as numbers: pose (zeros for a joint reference), q_d (zeros for a
        pose reference), engaged and the tracked halves (1/0)."""
        return self._row(side, ref)

    def _pose_row(self, side: str, ref: PoseReference) -> list[float]:
        return [
            *ref.pos,
            *ref.quat_wxyz,
            *[0.0] * self._n[side],
            float(ref.engaged),
            float(ref.track_position),
            float(ref.track_orientation),
        ]

    def _joint_row(self, side: str, ref: JointReference) -> list[float]:
        return [*[0.0] * 7, *ref.q_rad, float(ref.engaged), 0.0, 0.0]

    def reference_from_row(self, side: str, row: np.ndarray) -> PoseReference | JointReference:
        """The inverse of :meth:`reference_row` (what a policy at the autonomy hook emits).

        The flags are read as set at 0.5 (a regressed row is not exactly 0/1). A row with
        either tracked half set is a :class:`PoseReference` (the quaternion normalised), one
        with neither a :class:`JointReference` — as :meth:`reference_row` writes them: a pose
        reference always tracks a half (003 §V), a joint reference never.
        """
        row = np.asarray(row, dtype=float)
        size = len(self.reference_names(side))
        if row.shape != (size,) or not np.all(np.isfinite(row)):
            raise ValueError(f"{side}: a reference row is {size} finite numbers, got {row.shape}")
        engaged, track_position, track_orientation = (bool(f >= 0.5) for f in row[-3:])
        if not (track_position or track_orientation):
            return JointReference(q_rad=row[7:-3].copy(), engaged=engaged)
        norm = float(np.linalg.norm(row[3:7]))
        if not norm > 1e-9:
            raise ValueError(f"{side}: reference quaternion is zero")
        return PoseReference(
            pos=row[:3].copy(),
            quat_wxyz=row[3:7] / norm,
            engaged=engaged,
            track_position=track_position,
            track_orientation=track_orientation,
        )
