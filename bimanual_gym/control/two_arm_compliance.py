"""004 §V: Justin's two-arm Cartesian compliance — two spatial springs from the desired frames to
the hands and a coupling spring between the hands — on rigid or flexible joints.

    V = V_dr(H_r,d, H_sr(q)) + V_dl(H_l,d, H_sl(q)) + V_rl(H_sr(q), H_sl(q))      (004 §V-C)
    V_ab = ½ Δpᵀ K_t Δp + (rotational part),  K_t, K_r full symmetric 3x3

How it runs, natively in MuJoCo every physics step (as 000's impedance, control/impedance.py):
the arm springs are each arm's six site-transmission actuators to its mocap target (a full 6x6
K in the target frame, block-diagonal: ``R_dᵀ K_t R_d`` for K_t given in the world, where 004
writes Δp, and K_r in the desired frame, where 004's ε_ab lives); the coupling spring is six
actuators from the right hand's site to a *level frame* that follows the left hand's position
with the world's orientation (:func:`add_level_frame`), so it measures 004's Δp = p_r - p_l in
the base frame and its force is the exact gradient of V_rl with K_t in the world
(:class:`SpringReference`; its "second part's frame" is that level frame). Damping D(q): the
arm springs' is 000's critically damped law on the effective mass
(``ImpedanceConfig.damping_ratio``), the coupling spring's ``2 ξ sqrt(k m_c)`` per principal
direction (:class:`TwoArmCompliance`).

Rotational potential: MuJoCo's site transmission measures the rotation vector r, so the
rotational spring is ``½ rᵀ K_r r`` (its torque ``-K_r r``), where 004 writes ``2 εᵀ K_r ε``
with ε = sin(|r|/2) r/|r| the quaternion's vector part: the two agree to second order
(``2 sin²(φ/2) = φ²/2 (1 - φ²/12 + ...)``: 0.2 % at 10°, 1.9 % at 30°); for an isotropic K_r
the torque is the exact gradient of ½ k |r|² (r is an eigenvector of the SO(3) Jacobian), for
an anisotropic one to first order in r (tests/test_two_arm_compliance.py checks both).

Joint elasticity (004 §V-A): with :class:`~bimanual_gym.robots.justin.JustinConfig`
``flexible=True`` the springs act on the *motor chain* (robots/justin.py: a massless copy of
the links whose joints are the motor angles θ), so their torques are motor torques τ_d and
the links follow through the joint springs K(θ - q): eq. 5's outer loop with the compliance
evaluated at the motor positions (q̄(θ) ≈ θ: 004 evaluates it at the quasi-static link
position q̄(θ) that solves eq. 4; the two differ by the joint deflection K⁻¹ ∂V/∂q, 4-6 % of
the link-side compliance at our K) and gravity compensated on the links (MuJoCo's gravcomp:
statically eq. 4's g(q) term, applied where it acts rather than through the springs). Eq. 3's
inner torque loop runs at 3 kHz on the real robot; with τ_m = τ_d - K_τ(τ - τ_d) - K_s τ'
substituted into eq. 2, its K_τ part is exactly a motor of inertia (1 + K_τ)^-1 B driven by τ_d
(004 footnote 3): that is the motors' armature; the K_s part becomes (1 + K_τ)^-1 K_s K of
damping on the joint deflection θ - q (a tendon damper: on the real robot it acts on the motor
side only, here on both sides of the joint — the one approximation of the loop). Physics and
both loops run at 004's 1 kHz (:data:`PHYSICS_DT_S`).

Passivity (004 §V-A): with the desired frames still, the storage

    S = ½ q̇ᵀ M(q) q̇ + ½ θ̇ᵀ (1 + K_τ)^-1 B θ̇ + ½ (θ - q)ᵀ K (θ - q) + V(H(θ))

never increases (flexible joints; rigid: the first and last terms with H(q)): the springs'
forces are V's gradient where they act, on the motor chain H(θ); the joint springs are
conservative; D, the deflection damping and the bearings' friction only dissipate; gravity
and its compensation cancel on every body (all carry ``gravcomp``), so S has no gravity term.
V taken at the link hands H(q) is no storage of this controller: its rate differs from S's by
d/dt [V(q) - V(θ)], which follows the oscillating joint deflection, and in the tests'
scenario it gains ~1 % of its value in the first 0.2 s at any time step (the controller's
choice of storage, not the integrator's: with S no step of implicitfast at 1 ms gains,
tests/test_two_arm_compliance.py). 004's eq. 5 evaluates V at q̄(θ); with our
q̄(θ) ≈ θ (above) the storage takes it at θ.

The torso: a :class:`JointReference` for ``"torso"`` sets the posture the nullspace term pulls
the torso joints towards (the chest IMU's reading, interface/chest_imu.py); the torso is part
of both hands' chains, so the posture term uses the stacked two-hand Jacobian (kernel 5:
control/impedance.py, "Nullspace posture").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np

from bimanual_gym.control.impedance import (
    CartesianImpedance,
    ImpedanceConfig,
    add_cartesian_impedance,
    add_site_actuators,
    group_joints,
    posture_groups,
)
from bimanual_gym.control.references import (
    Dispatch,
    JointReference,
    PoseReference,
    SpringReference,
    check_keys,
    spring_key,
)
from bimanual_gym.robots.justin import JustinConfig, justin_parts, justin_spec
from bimanual_gym.robots.parts import ArmHandles, RobotPart, arm_handles, arm_parts

PHYSICS_DT_S = 0.001  # 004 §IV-B: sensors and controller blocks at 1 kHz
# The coupling spring between the hands: the right hand's displacement from the left's.
COUPLING = ("right", "left")
COUPLING_KEY = spring_key(*COUPLING)
_VERTICAL = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class SpatialSpring:
    """One spatial spring of 004 §V-C: ``translational`` K_t (3x3, world frame: 004's Δp is
    expressed in the base frame H_s) [N/m] and ``rotational`` K_r (3x3, in the spring's first
    frame, where ε_ab is) [Nm/rad]; both symmetric positive semi-definite."""

    translational: np.ndarray
    rotational: np.ndarray

    def __post_init__(self) -> None:
        for name in ("translational", "rotational"):
            k = np.asarray(getattr(self, name), dtype=float)
            if k.shape != (3, 3) or not np.all(np.isfinite(k)) or not np.allclose(k, k.T):
                raise ValueError(f"SpatialSpring.{name} must be a finite symmetric 3x3 matrix")
            if np.linalg.eigvalsh(k).min() < -1e-9 * max(1.0, np.abs(k).max()):
                raise ValueError(f"SpatialSpring.{name} must be positive semi-definite")

    def in_frame(self, frame_quat_wxyz: np.ndarray) -> np.ndarray:
        """The 6x6 stiffness in the frame ``frame_quat_wxyz`` (the transmission's reference):
        ``blockdiag(Rᵀ K_t R, K_r)``."""
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, np.asarray(frame_quat_wxyz, dtype=float))
        rot = rot.reshape(3, 3)
        out = np.zeros((6, 6))
        out[:3, :3] = rot.T @ self.translational @ rot
        out[3:, 3:] = self.rotational
        return out


def horizontal(k: float) -> np.ndarray:
    """K_t acting in the horizontal plane only, k [N/m] (004 §V-D's coupling spring)."""
    return k * (np.eye(3) - np.outer(_VERTICAL, _VERTICAL))


def vertical(k: float) -> np.ndarray:
    """K_t acting along the vertical only, k [N/m] (004 §V-D's arm springs)."""
    return k * np.outer(_VERTICAL, _VERTICAL)


@dataclass(frozen=True)
class TwoArmCompliance:
    """The springs' stiffness, 004 §V-D's configuration by default: the arm springs act on the
    vertical translation and the orientation, the coupling spring on the horizontal
    translation (004 gives no values: ours, chosen for a 1-2 kg bin — the coupling spring
    squeezes ~30 N at 5 cm of compression, 7x the 2 x 1.2 x F >= m g friction needs).

    ``arm_horizontal`` [N/m]: our addition, 0 in 004 §V-D; carrying the bin horizontally needs
    some (the operator mapping sets it, interface/chest_imu.py). ``coupling_mass_kg``: the
    effective mass the coupling spring's damping is critical for (ours: a hand, a forearm and
    half a bin).
    """

    arm_vertical: float = 800.0  # [N/m]
    arm_horizontal: float = 0.0  # [N/m]
    arm_rotational: float = 40.0  # [Nm/rad], isotropic
    coupling: float = 600.0  # [N/m], horizontal
    damping_ratio: float = 1.0  # ξ of the coupling spring
    coupling_mass_kg: float = 3.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"TwoArmCompliance.{f.name} must be finite and >= 0, got {value}")
        if not self.coupling_mass_kg > 0.0:
            raise ValueError("TwoArmCompliance.coupling_mass_kg must be > 0")

    def arm_spring(self) -> SpatialSpring:
        k_t = vertical(self.arm_vertical) + self.arm_horizontal * (
            np.eye(3) - np.outer(_VERTICAL, _VERTICAL)
        )
        return SpatialSpring(k_t, self.arm_rotational * np.eye(3))

    def coupling_spring(self) -> SpatialSpring:
        """Translation only (§V-D; a rotational coupling would need the hands' relative
        orientation, which the level frame does not measure)."""
        return SpatialSpring(horizontal(self.coupling), np.zeros((3, 3)))

    def arm_stiffness(self, frame_quat_wxyz: np.ndarray) -> np.ndarray:
        """:meth:`arm_spring` in the desired frame (6x6): :func:`arm_stiffness`."""
        return arm_stiffness(
            self.arm_vertical, self.arm_horizontal, self.arm_rotational, frame_quat_wxyz
        )

    def references(
        self, desired: Mapping[str, tuple[np.ndarray, np.ndarray]]
    ) -> dict[str, PoseReference | SpringReference]:
        """The arm springs' and the coupling spring's references for desired hand frames
        (side -> (pos [m], quat wxyz), world): the coupling spring's rest displacement is the
        desired frames' (the hands pulled to the separation the operator commands: commanding
        them closer than the bin is wide squeezes it)."""
        refs: dict[str, PoseReference | SpringReference] = {
            side: PoseReference(
                np.asarray(pos, dtype=float), np.asarray(q, dtype=float), self.arm_stiffness(q)
            )
            for side, (pos, q) in desired.items()
        }
        refs[COUPLING_KEY] = self.coupling_reference(desired)
        return refs

    def coupling_reference(
        self, desired: Mapping[str, tuple[np.ndarray, np.ndarray]], stiffness: float | None = None
    ) -> SpringReference:
        """V_rl as a :class:`SpringReference` in the level frame (world axes at the left hand:
        :func:`add_level_frame`): K_t as given, the rest displacement the desired frames', and
        critical damping for ``coupling_mass_kg`` along each principal direction;
        ``stiffness`` [N/m]: instead of :attr:`coupling` (the operator mapping's)."""
        (p_r, _), (p_l, _) = desired[COUPLING[0]], desired[COUPLING[1]]
        c = self.coupling if stiffness is None else float(stiffness)
        # Horizontal K_t in the level frame is diagonal: k along x and y, nothing else.
        k, d = np.zeros(6), np.zeros(6)
        k[:2] = c
        d[:2] = 2.0 * self.damping_ratio * math.sqrt(max(c, 0.0) * self.coupling_mass_kg)
        offset = np.zeros(6)
        offset[:3] = np.asarray(p_r, float) - np.asarray(p_l, float)
        return SpringReference(COUPLING, k, d, offset)


def arm_stiffness(
    vertical: float, horizontal: float, rotational: float, frame_quat_wxyz: np.ndarray
) -> np.ndarray:
    """The 6x6 stiffness of an arm spring in its desired frame R (what
    :meth:`SpatialSpring.in_frame` gives for K_t = k_v e_z e_zᵀ + k_h (I - e_z e_zᵀ) and an
    isotropic K_r, without building one): ``Rᵀ K_t R = k_h I + (k_v - k_h) n nᵀ``, n = Rᵀ e_z
    (the vertical in the desired frame), and ``k_r I``. Once per arm and operator step."""
    w, x, y, z = (float(v) for v in frame_quat_wxyz)
    norm2 = w * w + x * x + y * y + z * z
    # Rᵀ e_z is R's third row: (2(xz - wy), 2(yz + wx), 1 - 2(x² + y²)) for a unit quaternion.
    n = (2 * (x * z - w * y) / norm2, 2 * (y * z + w * x) / norm2, 1 - 2 * (x * x + y * y) / norm2)
    a, h, r = vertical - horizontal, horizontal, rotational
    # Python floats: a handful of products, where numpy's per-call cost would dominate.
    return np.array(
        [
            [a * n[0] * n[0] + h, a * n[0] * n[1], a * n[0] * n[2], 0.0, 0.0, 0.0],
            [a * n[1] * n[0], a * n[1] * n[1] + h, a * n[1] * n[2], 0.0, 0.0, 0.0],
            [a * n[2] * n[0], a * n[2] * n[1], a * n[2] * n[2] + h, 0.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, r, 0.0, 0.0],
            [0.0, 0.0, 0.0, 0.0, r, 0.0],
            [0.0, 0.0, 0.0, 0.0, 0.0, r],
        ]
    )


class JustinController:
    """The Controller of Justin's parts (the ``Controller`` protocol of control/references.py):
    the Cartesian springs and the posture term of :class:`CartesianImpedance` on the link chain
    (rigid joints) or the motor chain (flexible), plus the torso's posture reference.

    ``arms`` are the link-side ids (the hands the env observes and solves IK for).
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        robot: JustinConfig,
        config: ImpedanceConfig | None = None,
    ) -> None:
        self.robot = robot
        parts = justin_parts(robot, motor=robot.flexible)
        self.inner = CartesianImpedance(model, parts, config, (COUPLING,))
        self.config = self.inner.config
        self.sides = self.inner.sides
        self.arms: dict[str, ArmHandles] = {
            p.name: arm_handles(model, p, f"{p.name}/target") for p in arm_parts(justin_parts())
        }
        self._model = model
        # The torso's place in the posture group's joints (its joints come first in each arm's
        # chain: carrier parts first), for its JointReference.
        (group,) = posture_groups(parts)
        joints = group_joints(parts, group)
        torso = parts[0]
        self._torso_idx = np.array([joints.index(j) for j in torso.joints])
        level = [model.joint(f"{LEVEL_FRAME}/{a}").id for a in "xyz"]
        self._level_q, self._level_v = model.jnt_qposadr[level], model.jnt_dofadr[level]
        self._level_hand = model.site(next(p.ee_site for p in parts if p.name == COUPLING[1])).id
        self._accepts = {**self.inner.accepts(), "torso": (JointReference,)}
        self._torso_dispatch = Dispatch({JointReference: self._torso_posture})
        if robot.flexible:  # link and motor joints, paired, for the reset (θ = q)
            names = [j for p in justin_parts() for j in p.joints]
            self._link_q = model.jnt_qposadr[[model.joint(j).id for j in names]]
            self._motor_q = model.jnt_qposadr[[model.joint("motor/" + j).id for j in names]]
            passive = [model.joint(n).id for n in ("torso/pitch3", "motor/torso/pitch3")]
            self._passive_q = model.jnt_qposadr[passive]

    def accepts(self) -> dict[str, tuple[type, ...]]:
        return dict(self._accepts)

    def reset(self, data: mujoco.MjData) -> None:
        """Hold where ``data`` is; flexible joints start undeflected (θ = q), the level frame
        on the left hand."""
        if self.robot.flexible:
            data.qpos[self._motor_q] = data.qpos[self._link_q]
            data.qpos[self._passive_q[1]] = data.qpos[self._passive_q[0]]
            mujoco.mj_kinematics(self._model, data)
        data.qpos[self._level_q] = data.site_xpos[self._level_hand]
        data.qvel[self._level_v] = 0.0
        mujoco.mj_kinematics(self._model, data)
        self.inner.reset(data)

    def command(self, data: mujoco.MjData, references: Mapping[str, Any]) -> None:
        check_keys(self._accepts, references)
        torso = references.get("torso")
        if torso is not None:
            self._torso_dispatch("torso", torso)
        self.inner.command(data, {k: v for k, v in references.items() if k != "torso"})

    def _torso_posture(self, key: str, torso: JointReference) -> None:
        q = np.asarray(torso.q_rad, dtype=float)
        if q.shape != (self._torso_idx.size,) or not np.all(np.isfinite(q)):
            raise ValueError(f"{key}: q_rad must be {self._torso_idx.size} finite angles")
        self.inner.posture[0][self._torso_idx] = q

    @property
    def posture(self):
        return self.inner.posture

    def reference_names(self, key: str) -> tuple[str, ...]:
        if key == "torso":
            return tuple(f"torso/q/{i}" for i in range(self._torso_idx.size))
        return self.inner.reference_names(key)

    def reference_row(self, key: str, reference: Any) -> list[float]:
        if key == "torso":
            return [float(v) for v in reference.q_rad]
        return self.inner.reference_row(key, reference)

    def reference_from_row(self, key: str, row: np.ndarray) -> Any:
        if key == "torso":
            row = np.asarray(row, dtype=float)
            if row.shape != (self._torso_idx.size,) or not np.all(np.isfinite(row)):
                raise ValueError(f"torso: a reference row is {self._torso_idx.size} numbers")
            return JointReference(row.copy())
        return self.inner.reference_from_row(key, row)


LEVEL_FRAME = "coupling/level"
# Constraint time constant of the level frame's attachment [s]: two physics steps, the
# stiffest MuJoCo integrates stably; the frame trails the hand by well under a millimetre.
LEVEL_SOLREF = (0.002, 1.0)


def add_level_frame(spec: mujoco.MjSpec, hand_site: str) -> str:
    """A frame that keeps the world's orientation and follows ``hand_site``'s position: a 1 g
    body on three world slides, its site held on the hand's by a ``connect`` equality. The
    coupling spring's reference: the right hand's displacement from it is 004 §V-C's Δp in the
    base frame, so V_rl = ½ Δpᵀ K_t Δp with K_t in the world (horizontal for §V-D) is exactly
    the potential MuJoCo's actuators derive their forces from; the spring's force on the frame
    reaches the left hand through the constraint. (A spring referenced to the left hand's own
    frame measures Δp in a frame that turns with that hand, and MuJoCo's transmission does not
    differentiate that frame's turn: not a potential force.) Returns the frame's site name."""
    body = spec.worldbody.add_body(name=LEVEL_FRAME, gravcomp=1.0)
    body.mass, body.inertia, body.explicitinertial = 1e-3, [1e-7, 1e-7, 1e-7], True
    body.ipos = [0.0, 0.0, 0.0]
    for name, axis in zip("xyz", np.eye(3), strict=True):
        body.add_joint(name=f"{LEVEL_FRAME}/{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    body.add_site(name=LEVEL_FRAME, group=5)
    body.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_CONNECT,
        objtype=mujoco.mjtObj.mjOBJ_SITE,
        name1=LEVEL_FRAME,
        name2=hand_site,
        solref=list(LEVEL_SOLREF),
    )
    return LEVEL_FRAME


@dataclass(frozen=True)
class JustinRobots:
    """Justin as the ``Robots`` of a task (envs/teleop_env.py): its torso and arms, the
    springs' actuators, and :class:`JustinController`. ``floor_z``: Justin stands on a 0.60 m
    platform (004 §II), the world origin on its top."""

    config: JustinConfig = field(default_factory=JustinConfig)
    floor_z: float = -0.60

    @property
    def parts(self) -> tuple[RobotPart, ...]:
        return justin_parts(self.config)

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(p.name for p in arm_parts(self.parts))

    @property
    def actuated_parts(self) -> tuple[RobotPart, ...]:
        """The parts as the controller drives them: the links' (rigid joints) or the motors'
        (flexible: the springs' torques are motor torques)."""
        return justin_parts(self.config, motor=self.config.flexible)

    def new_spec(self) -> mujoco.MjSpec:
        return justin_spec(self.config)

    def build(self, spec: mujoco.MjSpec) -> None:
        """The arm springs and the posture term (control/impedance.py) and the coupling spring,
        whose reference is the level frame at the left hand (:func:`add_level_frame`)."""
        # MuJoCo cannot put a tree with a tendon equality to sleep (004's cable coupling is
        # one): no sleeping in Justin's scenes.
        spec.option.enableflags &= ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        parts = justin_parts(self.config, motor=self.config.flexible)
        add_cartesian_impedance(spec, parts)
        left = f"{'motor/' if self.config.flexible else ''}{COUPLING[1]}/ee"
        right = f"{'motor/' if self.config.flexible else ''}{COUPLING[0]}/ee"
        level = add_level_frame(spec, left)
        add_site_actuators(spec, f"{COUPLING_KEY}/spring", right, level)

    def controller(
        self, model: mujoco.MjModel, config: ImpedanceConfig | None, period_s: float
    ) -> JustinController:
        return JustinController(model, self.config, config)
