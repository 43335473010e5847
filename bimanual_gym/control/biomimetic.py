"""001's discrete-time biomimetic controller for Baxter (001 §2.3, eq. 16-20), native in MuJoCo.

    p(k) = P_0 + ΔP (6k^5 − 15k^4 + 10k^3),  0 <= k = t/T <= 1                   (001 eq. 16)
    F_b = D_b Δẋ + K_b Δx + F_g                                                 (001 eq. 18)
    τ = J^T F_b                                                                 (001 eq. 19)
    K_r^q ≈ J^T K_h J                                                           (001 eq. 20)

The arm's reference is a :class:`~bimanual_gym.control.references.JointReference`: the joint
command of 001's mapping (eq. 14-15) and the endpoint stiffness K_b (from the operator's, eq. 2)
in the end effector's frame.

* **Minimum-jerk reference** (eq. 16): the joint reference q_r follows the commands through a
  minimum-jerk segment to the latest command, re-planned at every command from q_r's position,
  velocity and acceleration (the general quintic of Flash & Hogan with those boundary values:
  for a rest-to-rest move to a command that stays it is eq. 16 itself, ``horizon_s`` its T;
  a moving command is followed with a lag of about T/2, and the 30 Hz steps of the stream are
  smoothed). x_d is the end-effector pose of q_r, ẋ_d = J(q_r) q̇_r.
* **Impedance** (eq. 18-19): per arm six ``general`` actuators with ``site`` transmission from
  the end-effector site to a mocap target frame at x_d (``refsite``), affine bias: their length
  is the end effector's displacement from x_d in the target frame (translation, then rotation
  vector), so with gears along K_b's eigenvectors e_i and biasprm = [d_i e_i·ẋ_d, −k_i, −d_i]
  MuJoCo applies J^T (K_b Δx + D_b Δẋ) at every 1 kHz step (as ``control/impedance.py`` does for
  000). K_b is block-diagonal (translation, rotation; :mod:`~bimanual_gym.interface.kinect.
  stiffness`), each block decomposed on its own. **D_b = c K_b** (001: "D_b is set proportional
  to K_b with a fixed ratio, to be specified by the designer"): d_i = c k_i, c =
  ``damping_ratio_s``.
* **F_g**: Baxter's bodies carry ``gravcomp``; MuJoCo applies the gravity torques J^T F_g as a
  passive force.
* **Redundancy** (001 is silent; the 7-joint arm has one direction eq. 19 does not hold): a
  weak joint-space spring to q_r, ``posture_stiffness`` (2 N m/rad a joint, below a tenth of
  001's lowest initial joint stiffness), keeps the elbow where the operator's mapped elbow is.
* **Eq. 20**: :func:`joint_stiffness` gives J^T K_b J at the arm's configuration (K_b in world
  axes), what the task reports as the achieved joint stiffness.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.control.impedance import add_site_actuators, add_target_frame
from bimanual_gym.control.references import Dispatch, JointReference, check_keys
from bimanual_gym.robots.baxter import BAXTER_FLOOR_Z_M, BaxterRobots
from bimanual_gym.robots.parts import ArmHandles, RobotPart, arm_handles, arm_parts

_AFFINE = mujoco.mjtBias.mjBIAS_AFFINE
TASK_DIM = 6


def minimum_jerk(p0: np.ndarray, dp: np.ndarray, k: float) -> np.ndarray:
    """001 eq. 16: the position at phase k = t/T of a rest-to-rest move by dp from p0."""
    k = min(1.0, max(0.0, float(k)))
    return np.asarray(p0, dtype=float) + np.asarray(dp, dtype=float) * (
        6 * k**5 - 15 * k**4 + 10 * k**3
    )


@functools.lru_cache(maxsize=64)
def _quintic_inverse(duration: float) -> np.ndarray:
    """The inverse of the end conditions' matrix of the quintic's c3, c4, c5 (the same few
    durations recur: the horizon, then it less whole periods)."""
    T = duration
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    return np.linalg.inv(m)


def quintic_step(
    q: np.ndarray, v: np.ndarray, a: np.ndarray, goal: np.ndarray, duration: float, dt: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Position, velocity, acceleration after ``dt`` along the minimum-jerk quintic from (q, v,
    a) to (goal, 0, 0) in ``duration`` (at rest at the goal once dt >= duration)."""
    if dt >= duration:
        return goal.copy(), np.zeros_like(q), np.zeros_like(q)
    T = duration
    m = np.array(
        [[T**3, T**4, T**5], [3 * T**2, 4 * T**3, 5 * T**4], [6 * T, 12 * T**2, 20 * T**3]]
    )
    rhs = np.stack([goal - q - v * T - 0.5 * a * T**2, -v - a * T, -a])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    t = dt
    pos = q + v * t + 0.5 * a * t**2 + c3 * t**3 + c4 * t**4 + c5 * t**5
    vel = v + a * t + 3 * c3 * t**2 + 4 * c4 * t**3 + 5 * c5 * t**4
    acc = a + 6 * c3 * t + 12 * c4 * t**2 + 20 * c5 * t**3
    return pos, vel, acc


@dataclass(frozen=True)
class BiomimeticConfig:
    """The controller's parameters (module docstring)."""

    damping_ratio_s: float = 0.08  # c of D_b = c K_b [s]: ours, ξ ≈ 0.5-1 for Baxter's hand
    horizon_s: float = 0.2  # T of eq. 16's re-planned segments [s]: ours
    posture_stiffness: float = 2.0  # [N m/rad] a joint
    posture_damping: float = 0.0  # [N m s/rad] (the joints' own damping is in baxter.xml)

    def __post_init__(self) -> None:
        for name in ("damping_ratio_s", "horizon_s"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) > 0.0):
                raise ValueError(f"BiomimeticConfig.{name} must be finite and > 0")
        for name in ("posture_stiffness", "posture_damping"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0.0):
                raise ValueError(f"BiomimeticConfig.{name} must be finite and >= 0")


def add_biomimetic_control(scene: mujoco.MjSpec, parts: Sequence[RobotPart]) -> None:
    """Every arm part's target frame, six impedance actuators and a posture servo a joint
    (gains written by :class:`BiomimeticController` every operator step)."""
    scene.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    for part in arm_parts(tuple(parts)):
        target = add_target_frame(scene, part)
        add_site_actuators(scene, f"{part.name}/biomimetic", part.ee_site, target)
        for joint in part.joints:
            scene.add_actuator(
                name=f"{joint}_posture",
                trntype=mujoco.mjtTrn.mjTRN_JOINT,
                target=joint,
                gainprm=[0.0] * 10,
                biastype=_AFFINE,
                biasprm=[0.0] * 10,
            )


def joint_stiffness(jac: np.ndarray, stiffness_world: np.ndarray) -> np.ndarray:
    """001 eq. 20: K_r^q = J^T K_b J, J (6, n) the end-effector Jacobian (linear rows, then
    angular), K_b (6, 6) in world axes."""
    return jac.T @ stiffness_world @ jac


def block_rotate(k: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """A (6, 6) stiffness given in a frame whose axes are ``rot``'s columns, in the outer axes."""
    r6 = np.zeros((6, 6))
    r6[:3, :3] = r6[3:, 3:] = rot
    return r6 @ k @ r6.T


class BiomimeticController:
    """001's controller of every arm part (module docstring); names resolved once here."""

    def __init__(
        self,
        model: mujoco.MjModel,
        parts: Sequence[RobotPart],
        config: BiomimeticConfig | None,
        period_s: float,
    ) -> None:
        if not (math.isfinite(period_s) and period_s > 0.0):
            raise ValueError(f"period_s must be > 0, got {period_s!r}")
        self.config = config if config is not None else BiomimeticConfig()
        self.parts = arm_parts(tuple(parts))
        self.sides = tuple(p.name for p in self.parts)
        self.period_s = float(period_s)
        self._model = model
        self._scratch = mujoco.MjData(model)
        self.arms: dict[str, ArmHandles] = {
            p.name: arm_handles(model, p, f"{p.name}/target") for p in self.parts
        }
        self._imp = {
            p.name: np.array([model.actuator(f"{p.name}/biomimetic{i}").id for i in range(6)])
            for p in self.parts
        }
        self._posture = {
            p.name: np.array([model.actuator(f"{j}_posture").id for j in p.joints])
            for p in self.parts
        }
        self._range = {
            p.name: model.jnt_range[[model.joint(j).id for j in p.joints]].copy()
            for p in self.parts
        }
        self._law = Dispatch({JointReference: self._joint})
        self._row = Dispatch({JointReference: self._joint_row})
        self._jac = np.zeros((6, model.nv))
        self.reset()

    def accepts(self) -> dict[str, tuple[type, ...]]:
        return dict.fromkeys(self.sides, self._law.types)

    def reset(self, data: mujoco.MjData | None = None) -> None:
        """Gains zero (gravity compensation only) until the first command; with ``data``, the
        reference at the arms' current posture, at rest."""
        n = {side: len(ids.qpos_ids) for side, ids in self.arms.items()}
        self.q_ref = {s: np.zeros(k) for s, k in n.items()}
        self.qd_ref = {s: np.zeros(k) for s, k in n.items()}
        self._qdd = {s: np.zeros(k) for s, k in n.items()}
        self._goal: dict[str, np.ndarray | None] = dict.fromkeys(self.sides)
        self._remaining = dict.fromkeys(self.sides, 0.0)
        #: K_b in world axes at the last command, per arm (for eq. 20).
        self.stiffness_world = {s: np.zeros((6, 6)) for s in self.sides}
        #: ẋ_d of the last command, world axes [m/s, rad/s].
        self.reference_velocity = {s: np.zeros(6) for s in self.sides}
        for side in self.sides:
            self._model.actuator_biasprm[self._imp[side]] = 0.0
            self._model.actuator_biasprm[self._posture[side]] = 0.0
            self._model.actuator_gear[self._imp[side]] = np.eye(6)
        if data is not None:
            for side, ids in self.arms.items():
                self.q_ref[side] = data.qpos[ids.qpos_ids].copy()
                data.mocap_pos[ids.mocap_id] = data.site_xpos[ids.site_id]
                mujoco.mju_mat2Quat(data.mocap_quat[ids.mocap_id], data.site_xmat[ids.site_id])

    def command(self, data: mujoco.MjData, references: Mapping[str, object]) -> None:
        if len(references) != len(self.sides):
            check_keys(self.accepts(), references)
        for side in self.sides:
            self._law(side, references[side], data)

    def _advance(self, side: str, goal: np.ndarray) -> None:
        """One operator period along the minimum-jerk segment to ``goal`` (module docstring)."""
        last = self._goal[side]
        if last is None or not np.array_equal(last, goal):
            self._goal[side], self._remaining[side] = goal.copy(), self.config.horizon_s
        dt = self.period_s
        self.q_ref[side], self.qd_ref[side], self._qdd[side] = quintic_step(
            self.q_ref[side], self.qd_ref[side], self._qdd[side], goal, self._remaining[side], dt
        )
        self._remaining[side] = max(0.0, self._remaining[side] - dt)

    def _joint(self, side: str, ref: JointReference, data: mujoco.MjData) -> None:
        ids, model, c = self.arms[side], self._model, self.config
        if ref.stiffness is None:
            raise ValueError(f"{side}: the biomimetic controller needs K_b in the reference")
        k_ee = np.asarray(ref.stiffness, dtype=float)
        if k_ee.shape != (6, 6) or not np.all(np.isfinite(k_ee)):
            raise ValueError(f"{side}: K_b must be a finite (6, 6) matrix")
        lo, hi = self._range[side][:, 0], self._range[side][:, 1]
        goal = np.clip(np.asarray(ref.q_rad, dtype=float), lo, hi)
        if not ref.engaged:
            goal = self._goal[side] if self._goal[side] is not None else self.q_ref[side]
        self._advance(side, goal)
        q_r, qd_r = self.q_ref[side], self.qd_ref[side]
        # x_d, J(q_r): forward kinematics of the reference on a scratch copy of the state.
        s = self._scratch
        s.qpos[:] = data.qpos
        s.qpos[ids.qpos_ids] = q_r
        mujoco.mj_kinematics(model, s)
        mujoco.mj_comPos(model, s)
        mujoco.mj_jacSite(model, s, self._jac[:3], self._jac[3:], ids.site_id)
        xd_world = self._jac[:, ids.dof_ids] @ qd_r
        rot = s.site_xmat[ids.site_id].reshape(3, 3).copy()
        data.mocap_pos[ids.mocap_id] = s.site_xpos[ids.site_id]
        mujoco.mju_mat2Quat(data.mocap_quat[ids.mocap_id], s.site_xmat[ids.site_id])
        xd_local = np.concatenate([rot.T @ xd_world[:3], rot.T @ xd_world[3:]])
        # Gears along each block's eigenvectors; d_i = c k_i (D_b = c K_b).
        blocks = np.stack([k_ee[:3, :3], k_ee[3:, 3:]])
        w, v = np.linalg.eigh(0.5 * (blocks + blocks.transpose(0, 2, 1)))  # both in one call
        gains = np.maximum(w, 0.0).reshape(6)
        gears = np.zeros((6, 6))
        gears[:3, :3], gears[3:, 3:] = v.transpose(0, 2, 1)  # rows: e_i
        damping = c.damping_ratio_s * gains
        imp = self._imp[side]
        model.actuator_gear[imp] = gears
        bias = model.actuator_biasprm
        bias[imp, 0] = damping * (gears @ xd_local)
        bias[imp, 1] = -gains
        bias[imp, 2] = -damping
        posture = self._posture[side]
        bias[posture, 0] = c.posture_stiffness * q_r + c.posture_damping * qd_r
        bias[posture, 1] = -c.posture_stiffness
        bias[posture, 2] = -c.posture_damping
        k_sym = np.zeros((6, 6))
        k_sym[:3, :3] = gears[:3, :3].T @ np.diag(gains[:3]) @ gears[:3, :3]
        k_sym[3:, 3:] = gears[3:, 3:].T @ np.diag(gains[3:]) @ gears[3:, 3:]
        self.stiffness_world[side] = block_rotate(k_sym, rot)
        self.reference_velocity[side] = xd_world

    # -- rows: what sessions record and datasets export ---------------------------------------
    def reference_names(self, side: str) -> tuple[str, ...]:
        """One arm's reference row: q_d (7), engaged, K_b (6x6, row-major, ee frame)."""
        if side not in self.sides:
            raise KeyError(f"no arm {side!r}; arms: {self.sides}")
        part = self.parts[self.sides.index(side)]
        joints = [f"{side}/q/{j.rsplit('/', 1)[-1]}" for j in part.joints]
        return (
            *joints,
            f"{side}/engaged",
            *(f"{side}/K/{i}{j}" for i in range(6) for j in range(6)),
        )

    def reference_row(self, side: str, reference: object) -> list[float]:
        return self._row(side, reference)

    def _joint_row(self, side: str, ref: JointReference) -> list[float]:
        if ref.stiffness is None:
            raise ValueError(f"{side}: the biomimetic controller's reference carries K_b")
        return [*ref.q_rad, float(ref.engaged), *np.asarray(ref.stiffness).reshape(-1)]

    def reference_from_row(self, side: str, row: np.ndarray) -> JointReference:
        """The inverse of :meth:`reference_row` (the flag read as set at 0.5; K symmetrised)."""
        row = np.asarray(row, dtype=float)
        size = len(self.reference_names(side))
        if row.shape != (size,) or not np.all(np.isfinite(row)):
            raise ValueError(f"{side}: a reference row is {size} finite numbers, got {row.shape}")
        n = len(self.arms[side].qpos_ids)
        k = row[n + 1 :].reshape(6, 6)
        return JointReference(
            q_rad=row[:n].copy(), engaged=bool(row[n] >= 0.5), stiffness=0.5 * (k + k.T)
        )


@dataclass(frozen=True)
class BaxterBiomimetic(BaxterRobots):
    """Baxter's arms ``sides`` (001 leads the left one) under the biomimetic controller: the
    ``Robots`` of 001's tasks."""

    sides: tuple[str, ...] = ("left",)
    floor_z: float = BAXTER_FLOOR_Z_M
    config: BiomimeticConfig = field(default_factory=BiomimeticConfig)

    def build(self, spec: mujoco.MjSpec) -> None:
        add_biomimetic_control(spec, self.parts)

    def controller(
        self, model: mujoco.MjModel, config: BiomimeticConfig | None, period_s: float
    ) -> BiomimeticController:
        return BiomimeticController(model, self.parts, config or self.config, period_s)
