"""Cartesian impedance control, 000 eq. 8, executed natively by MuJoCo every physics step.

    tau = J^T (K x~ + D x~') + g + tau_null                                    (000 eq. 8)

How it is built (docs/architecture.md, "Data flow of one step"): per arm, six ``general`` actuators
with ``site`` transmission from the end-effector site to a mocap "target" frame (``refsite``).
Such an actuator's length is ``gear . x`` where ``x`` is the end-effector displacement from the
target — translation expressed in the target frame, then the rotation vector — and with
``biastype="affine"``, ``biasprm = [0, -k_i, -d_i]`` it applies ``J^T gear (-k_i gear.x - d_i
gear.x')``. Summed over six actuators whose gears are the eigenvectors ``e_i`` of the symmetric
stiffness ``K = sum k_i e_i e_i^T``, that is exactly ``J^T (K x~ + D x~')`` with ``x~ = -x``:
a full (non-diagonal) K, as the synergistic mode's adjoint mapping needs (000 eq. 15-16), costs
one 6x6 eigendecomposition per operator step and nothing per physics step.

Frame of the error: eq. 8 expresses x~ in the end-effector frame; the MuJoCo transmission uses
the desired (target) frame. The two coincide at zero error and differ by the rotation error
otherwise; we keep the target frame, where K is specified (000 eq. 7 and 15-16 give K at the
desired end-effector frame).

Damping (000 §III-A: "imposing a damping factor xi = 1"): D shares K's eigenvectors and
``d_i = 2 xi sqrt(k_i m_i)`` with ``m_i = 1 / (e_i^T J M^-1 J^T e_i)`` the effective mass of
the end effector along ``e_i`` (Khatib, "Inertial properties in robotic manipulation", IJRR
1995: the inertia a force along e_i meets) — a critically damped spring-mass along each
principal direction of K. It needs no inverse of the task-space inertia, only M^-1 J^T, and
stays finite at singularities, where it is capped (``ImpedanceConfig.max_*_inertia``, weighted
by e_i's translation and rotation parts).
Error rate (eq. 8's D x~' with x~' = x_d' - x'): the mocap target has no velocity in MuJoCo, so
the actuators' own velocity is the end effector's alone (``gear . J q'``, the target does not
enter). The references' velocity x_d' is fed forward through the affine bias's constant term,
``biasprm[0] = d_i e_i . x_d'``, so that each actuator applies ``-k_i gear.x - d_i (gear.x' -
e_i . x_d')``, eq. 8 with the full error rate. x_d' is the backward difference of the references
over the operator period (the time between two :meth:`CartesianImpedance.command` calls, from
``data.time``): translation ``R_dᵀ (p_d(k) - p_d(k-1)) / T`` and rotation ``log(q_d(k-1)⁻¹
q_d(k)) / T`` (the short way; its rotation vector is the same in both frames), both in the
target frame where the transmission measures the error. It is zero at the first command after
a reset and is scaled down to the Panda's Cartesian speed limits (Franka Control Interface
documentation: 1.7 m/s, 2.5 rad/s): a reference moving faster than the arm can is a jump, and
feeding its rate forward would only add a force spike. Without it (``ImpedanceConfig.
reference_velocity_feedforward=False``) the damping acts on the end-effector velocity alone and
the arm lags a moving hand by D/K (0.16-0.30 s at stiffness index 0.5, issue 12).
The velocity term is integrated implicitly (``integrator="implicitfast"``), so even the stiffest
setting is stable at 1 kHz.

Gravity compensation g: the arm bodies carry ``gravcomp="1"`` (applied as a passive force,
outside the joints' torque limits, like Franka's own gravity model).

All arms are commanded together, their per-arm algebra vectorised over arms (one call per
operation for both arms: the controller runs in Python once per operator step, and at 50 Hz
the cost of a call matters more than its size).

Nullspace posture: a chain with more joints than the task's six (the Panda's 7, 004's torso + arm
10) has a kernel of J of dimension k = n - 6 (zero for a 4- or 5-DoF arm: no posture term). One
fixed tendon per kernel direction, whose coefficients are an orthonormal basis n_1..n_k of ker J,
carries one more affine actuator each: ``tau_null = sum_j n_j (-k_n n_j.(q - q_0) - d_n
n_j.q')`` = ``N N^T (-k_n (q - q_0) - d_n q')`` with ``N N^T = I - J^T J^+T``, the classic
static nullspace projection of a joint-space posture spring, which applies no force at the end
effector. The basis is refreshed every operator step, continuous in time (the previous one
projected on the new kernel, then Gram-Schmidt).
Arms whose chains share joints (004's two arms on one torso) form one *posture group*
(:func:`posture_groups`): its posture term uses the stacked Jacobian of all its hands over the
union of their chains (004's Justin: 12 x 17, kernel 5), so a posture torque on the shared
torso moves none of the hands; an arm sharing nothing is a group of its own, as before. A joint
that moves a hand but is no part's joint, tied to chain joints by a fixed-tendon equality
(004 §II-B's passive fourth torso joint, cable-coupled so the chest keeps its tilt), enters J
through that constraint: its column is folded into those of the joints it follows
(``J_eff = J_chain + J_dep S``), and the posture term acts on the chain joints alone.
Robots of any kind: the controller is built from the robots' parts
(:class:`~bimanual_gym.robots.parts.RobotPart`): every arm part gets a target frame and the six
impedance actuators, on its whole kinematic chain (the joints of the torso or base carrying it
too); a base part gets velocity servos on its x, y, yaw joints (:class:`BaseVelocityReference`);
a declared pair of arms gets a coupling spring (:class:`SpringReference`, 004): six more
site-transmission actuators from one hand's site to the other's (``refsite``), so MuJoCo applies
the spring to both hands, equal and opposite, every physics step.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.control.references import (
    BaseVelocityReference,
    Dispatch,
    PoseReference,
    SpringReference,
    check_keys,
    spring_key,
)
from bimanual_gym.robots.parts import (
    ArmHandles,
    ArmMount,
    PartKind,
    RobotPart,
    arm_handles,
    arm_parts,
    attach_arm,
    chain_joints,
    chain_posture,
    joint_ids,
    part_named,
)

_AFFINE = mujoco.mjtBias.mjBIAS_AFFINE
TASK_DIM = 6  # a pose: 3 translations, 3 rotations
# Velocity servo gain of a mobile base's x, y, yaw joints [N s/m, N m s/rad]: a base's drives
# track their wheel velocities through their own loop; ours stiff enough to follow a 50 Hz
# reference within a step for a base of ~50 kg (time constant m / k_v = 25 ms).
BASE_VELOCITY_GAIN = 2000.0


@dataclass(frozen=True)
class ImpedanceConfig:
    """Parameters of the Cartesian impedance law."""

    damping_ratio: float = 1.0  # xi, 000 §III-A
    null_stiffness: float = 5.0  # k_n [Nm/rad]; low: the posture only stops the elbow drifting
    null_damping: float = 1.0  # d_n [Nms/rad]
    max_lin_inertia: float = 20.0  # cap on m_i for translation [kg] (singularities)
    max_rot_inertia: float = 1.0  # cap on m_i for rotation [kg m^2]
    # Feed the references' velocity forward into D x~' (module docstring); False: D acts on the
    # end-effector velocity alone (the behaviour before issue 12).
    reference_velocity_feedforward: bool = True
    # Caps on the fed-forward reference speed: the Panda's Cartesian limits (Franka Control
    # Interface documentation, "Limits for Panda": 1.7 m/s translation, 2.5 rad/s rotation).
    max_feedforward_lin_speed: float = 1.7  # [m/s]
    max_feedforward_rot_speed: float = 2.5  # [rad/s]
    # Low-pass on the fed-forward velocity (2nd-order Butterworth, at the operator rate) [Hz]:
    # a backward difference of the references turns the sensors' sample-to-sample noise into
    # velocity noise (0.3 deg of IMU noise per sample reads as ~0.4 rad/s); voluntary arm
    # movements stay below it. 0: no filter.
    feedforward_cutoff_hz: float = 5.0

    def __post_init__(self) -> None:
        for name in (
            "damping_ratio",
            "max_lin_inertia",
            "max_rot_inertia",
            "max_feedforward_lin_speed",
            "max_feedforward_rot_speed",
        ):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"ImpedanceConfig.{name} must be > 0, got {getattr(self, name)}")
        for name in ("null_stiffness", "null_damping", "feedforward_cutoff_hz"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"ImpedanceConfig.{name} must be >= 0, got {getattr(self, name)}")


def posture_groups(parts: Sequence[RobotPart]) -> tuple[tuple[RobotPart, ...], ...]:
    """The arm parts grouped by shared chain joints (module docstring, "Nullspace posture"):
    arms whose chains (:func:`~bimanual_gym.robots.parts.chain_joints`) share a joint, directly
    or through another arm, are one group; groups in the order of their first arm, arms in
    their parts' order. 000's two Pandas: two groups of one; 004's Justin: one group of two."""
    parts = tuple(parts)
    groups: list[tuple[list[RobotPart], set[str]]] = []
    for arm in arm_parts(parts):
        joints = set(chain_joints(parts, arm))
        touching = [g for g in groups if g[1] & joints]
        merged = ([arm], joints)
        for g in touching:
            merged = (g[0] + merged[0], g[1] | merged[1])
            groups.remove(g)
        groups.append(merged)
    order = {p.name: i for i, p in enumerate(parts)}
    ordered = [tuple(sorted(g[0], key=lambda p: order[p.name])) for g in groups]
    return tuple(sorted(ordered, key=lambda g: order[g[0].name]))


def group_joints(parts: Sequence[RobotPart], group: Sequence[RobotPart]) -> tuple[str, ...]:
    """The union of a posture group's chains: the first arm's chain, then each other arm's
    joints not yet listed (for a group of one, its chain)."""
    joints: list[str] = []
    for arm in group:
        joints += [j for j in chain_joints(tuple(parts), arm) if j not in joints]
    return tuple(joints)


def group_name(group: Sequence[RobotPart]) -> str:
    """A posture group's name: its arm's (a group of one), else its arms' joined by ``+``."""
    return "+".join(p.name for p in group)


def _group_of(parts: Sequence[RobotPart], part: RobotPart) -> tuple[RobotPart, ...]:
    for group in posture_groups(parts):
        if any(p.name == part.name for p in group):
            return group
    raise KeyError(f"{part.name!r} is not an arm of {tuple(p.name for p in parts)}")


def null_dimension(parts: Sequence[RobotPart], part: RobotPart) -> int:
    """k = n - 6 m: the kernel dimension of the full-rank stacked Jacobian of the posture group
    of ``part`` (m hands, n joints in the union of their chains; module docstring); 0 where
    that is not positive. A Panda: 7 - 6 = 1; one arm on a 3-DoF torso: 4; 004's two arms on
    it: 17 - 12 = 5."""
    group = _group_of(parts, part)
    return max(0, len(group_joints(parts, group)) - TASK_DIM * len(group))


def _dependent_joints(
    model: mujoco.MjModel, sites: Sequence[int], chain: Sequence[int]
) -> tuple[np.ndarray, np.ndarray]:
    """The dofs that move one of ``sites`` but are not in ``chain`` (dof ids), each tied to
    chain dofs by an active fixed-tendon equality (module docstring): (their dof ids, S) with
    ``q'_dep = S q'_chain``. A dof with no such equality fails: the posture term could not
    know how it moves."""
    moving: list[int] = []
    for site in sites:
        body = int(model.site_bodyid[site])
        while body > 0:
            for j in range(model.body_jntnum[body]):
                dof = int(model.jnt_dofadr[model.body_jntadr[body] + j])
                if dof not in chain and dof not in moving:
                    moving.append(dof)
            body = int(model.body_parentid[body])
    moving.sort()
    column = {int(d): i for i, d in enumerate(chain)}
    rows = np.zeros((len(moving), len(chain)))
    for r, dof in enumerate(moving):
        for eq in range(model.neq):
            if model.eq_type[eq] != mujoco.mjtEq.mjEQ_TENDON or model.eq_obj2id[eq] >= 0:
                continue
            tendon = int(model.eq_obj1id[eq])
            adr, num = model.tendon_adr[tendon], model.tendon_num[tendon]
            coef = {
                int(model.jnt_dofadr[model.wrap_objid[w]]): float(model.wrap_prm[w])
                for w in range(adr, adr + num)
                if model.wrap_type[w] == mujoco.mjtWrap.mjWRAP_JOINT
            }
            if dof in coef and all(d == dof or d in column for d in coef):
                for d, c in coef.items():
                    if d != dof:
                        rows[r, column[d]] = -c / coef[dof]
                break
        else:
            raise ValueError(
                f"dof {dof} ({model.joint(model.dof_jntid[dof]).name}) moves a hand but is no "
                "part's joint and no fixed-tendon equality ties it to the chain"
            )
    return np.array(moving, dtype=int), rows


def _posture_name(group: str, j: int, k: int) -> str:
    # One direction keeps the plain name (the Panda's and Baxter's 7-DoF arms).
    return f"{group}/posture" if k == 1 else f"{group}/posture{j}"


def add_target_frame(scene: mujoco.MjSpec, part: RobotPart) -> str:
    """A mocap body carrying the site ``<part>/target``: the frame a reference puts the part's
    end effector at (written by the controller every operator step); returns the site's name."""
    name = f"{part.name}/target"
    target = scene.worldbody.add_body(name=name, mocap=True)
    target.add_site(name=name, group=4, size=[0.01, 0.01, 0.01])
    return name


def add_site_actuators(scene: mujoco.MjSpec, prefix: str, site: str, refsite: str) -> None:
    """Six affine actuators ``<prefix>0`` .. ``<prefix>5`` with ``site`` transmission from
    ``site`` to ``refsite`` (their lengths: the site's translation, then rotation vector, in the
    refsite's frame); gear, gains and bias are placeholders the controller writes (a spring
    along K's eigenvectors, module docstring)."""
    for i in range(TASK_DIM):
        scene.add_actuator(
            name=f"{prefix}{i}",
            trntype=mujoco.mjtTrn.mjTRN_SITE,
            target=site,
            refsite=refsite,
            gear=np.eye(6)[i],
            gainprm=[0.0] * 10,
            biastype=_AFFINE,
            biasprm=[0.0] * 10,
        )


def add_cartesian_impedance(
    scene: mujoco.MjSpec,
    parts: Sequence[RobotPart],
    springs: Sequence[tuple[str, str]] = (),
    base_gain: float = BASE_VELOCITY_GAIN,
) -> None:
    """Add every arm part's target frame, impedance actuators and posture tendons, the coupling
    springs between the ``springs`` pairs of arms, and every base part's velocity servos.

    The parts must already be in the scene. The impedance actuators of all arms come first and
    consecutively, then the posture actuators, then the springs, then the bases, so the
    controller writes each kind of gain in one go. Gains are placeholders here:
    :class:`CartesianImpedance` writes them every operator step.
    """
    parts = tuple(parts)
    arms = arm_parts(parts)
    scene.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    targets = [add_target_frame(scene, part) for part in arms]
    for part, target in zip(arms, targets, strict=True):
        add_site_actuators(scene, f"{part.name}/impedance", part.ee_site, target)
    for group in posture_groups(parts):
        chain = group_joints(parts, group)
        k = null_dimension(parts, group[0])
        for j in range(k):
            name = _posture_name(group_name(group), j, k)
            tendon = scene.add_tendon(name=name)
            for joint in chain:
                tendon.wrap_joint(joint, 1.0 / np.sqrt(len(chain)))
            scene.add_actuator(
                name=name,
                trntype=mujoco.mjtTrn.mjTRN_TENDON,
                target=name,
                gainprm=[0.0] * 10,
                biastype=_AFFINE,
                biasprm=[0.0] * 10,
            )
    for first, second in springs:
        a, b = part_named(arms, first), part_named(arms, second)
        add_site_actuators(scene, f"{spring_key(first, second)}/spring", a.ee_site, b.ee_site)
    for part in parts:
        if part.kind is PartKind.BASE:
            for joint in part.joints:
                scene.add_actuator(
                    name=f"{joint}_velocity",
                    trntype=mujoco.mjtTrn.mjTRN_JOINT,
                    target=joint,
                    gainprm=[base_gain] + [0.0] * 9,
                    biastype=_AFFINE,
                    biasprm=[0.0, 0.0, -base_gain] + [0.0] * 7,
                )


@dataclass(frozen=True)
class ImpedanceArms:
    """Arms on their mounts, each under Cartesian impedance (000's two Pandas; arms of
    different models and DoF alike), optionally coupled by springs between pairs of them: the
    ``Robots`` of a task (see :class:`~bimanual_gym.envs.teleop_env.Robots`)."""

    mounts: tuple[ArmMount, ...]
    floor_z: float = -0.75  # [m]: the arms stand on a 0.75 m table
    springs: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        names = [m.name for m in self.mounts]
        if len(set(names)) != len(names):
            raise ValueError(f"arm names must be distinct, got {names}")

    @property
    def parts(self) -> tuple[RobotPart, ...]:
        return tuple(m.part for m in self.mounts)

    @property
    def sides(self) -> tuple[str, ...]:
        return tuple(m.name for m in self.mounts)

    def new_spec(self) -> mujoco.MjSpec:
        return mujoco.MjSpec()

    def build(self, spec: mujoco.MjSpec) -> None:
        for mount in self.mounts:
            attach_arm(spec, mount)
        add_cartesian_impedance(spec, self.parts, self.springs)

    def controller(
        self, model: mujoco.MjModel, config: ImpedanceConfig | None, period_s: float
    ) -> CartesianImpedance:
        # The impedance law needs no period: the reference velocity is differenced over the
        # time between two commands, read from data.time.
        return CartesianImpedance(model, self.parts, config, self.springs)


def _consecutive(ids: np.ndarray, what: str) -> slice:
    if not np.array_equal(ids, ids[0] + np.arange(ids.size)):
        raise ValueError(f"{what} must be consecutive in the model")
    return slice(int(ids[0]), int(ids[0]) + ids.size)


def _index(ids: np.ndarray) -> slice | np.ndarray:
    """A slice where ``ids`` are consecutive (a cheaper gather), else the ids themselves."""
    if np.array_equal(ids, ids[0] + np.arange(ids.size)):
        return slice(int(ids[0]), int(ids[0]) + ids.size)
    return ids


class CartesianImpedance:
    """The controller of every part; names are resolved to ids once, here.

    :meth:`command` is called once per operator step: it writes the target frames, the gains
    and the posture projections; MuJoCo then applies eq. 8 at every physics step until the
    next call. Per-arm results (``gains``, ``damping``, ``gears``) are arrays whose first axis
    follows ``sides`` (the arm parts); ``null`` and ``posture`` hold one (k, n) basis and one (n,)
    posture per posture group (:func:`posture_groups`; n: the union of its chains' joints; one
    group per arm where no arms share joints), as arrays over groups where every group's (k, n)
    is the same, else as lists.
    """

    def __init__(
        self,
        model: mujoco.MjModel,
        parts: Sequence[RobotPart],
        config: ImpedanceConfig | None = None,
        springs: Sequence[tuple[str, str]] = (),
    ) -> None:
        self.config = config or ImpedanceConfig()
        self.parts = tuple(parts)
        arms = arm_parts(self.parts)
        self.sides = tuple(p.name for p in arms)
        self._model = model
        n = len(arms)
        self.arms: dict[str, ArmHandles] = {
            p.name: arm_handles(model, p, f"{p.name}/target") for p in arms
        }
        handles = list(self.arms.values())
        self._sites = [h.site_id for h in handles]
        self._mocap = np.array([h.mocap_id for h in handles])
        imp = np.array(
            [model.actuator(f"{p.name}/impedance{i}").id for p in arms for i in range(TASK_DIM)]
        )
        self._imp = _consecutive(imp, "impedance actuators")
        # Each posture group's joints (the union of its arms' chains, carrier parts' joints
        # first), its kernel dimension, and the dofs tied to those joints by an equality.
        groups = posture_groups(self.parts)
        self._groups = [[self.sides.index(p.name) for p in g] for g in groups]
        self._null_dim = [null_dimension(self.parts, g[0]) for g in groups]
        chains = [joint_ids(model, group_joints(self.parts, g)) for g in groups]
        self._chain_qpos = [q for q, _ in chains]
        self._dofs = [_index(v) for _, v in chains]
        self._dependent = [
            _dependent_joints(model, [self._sites[a] for a in arms_g], v) if k else None
            for arms_g, k, (_, v) in zip(self._groups, self._null_dim, chains, strict=True)
        ]
        posture_names = [
            _posture_name(group_name(g), j, k)
            for g, k in zip(groups, self._null_dim, strict=True)
            for j in range(k)
        ]
        posture = np.array([model.actuator(name).id for name in posture_names], dtype=int)
        self._posture_act = _consecutive(posture, "posture actuators") if posture.size else None
        self._wrap_idx = np.array(
            [
                model.tendon_adr[t] + i
                for t in (model.tendon(name).id for name in posture_names)
                for i in range(model.tendon_num[t])
            ],
            dtype=int,
        )
        chains_q = self._chain_qpos
        if self._wrap_idx.size != sum(
            k * q.size for k, q in zip(self._null_dim, chains_q, strict=True)
        ):
            raise ValueError("each posture tendon must list its group's chain of joints")
        # Springs between pairs of arms (gears identity until a full K asks otherwise), and the
        # bases' velocity servos.
        self._springs: dict[str, np.ndarray] = {}
        for first, second in springs:
            key = spring_key(first, second)
            ids = np.array([model.actuator(f"{key}/spring{i}").id for i in range(TASK_DIM)])
            self._springs[key] = ids
        self._bases: dict[str, np.ndarray] = {
            p.name: np.array([model.actuator(f"{j}_velocity").id for j in p.joints])
            for p in self.parts
            if p.kind is PartKind.BASE
        }
        self._accepts: dict[str, tuple[type, ...]] = {
            **dict.fromkeys(self.sides, (PoseReference,)),
            **dict.fromkeys(self._springs, (SpringReference,)),
            **dict.fromkeys(self._bases, (BaseVelocityReference,)),
        }
        self._pose_dispatch = Dispatch({PoseReference: self._write_pose})
        self._spring_dispatch = Dispatch({SpringReference: self._write_spring})
        self._base_dispatch = Dispatch({BaseVelocityReference: self._base_velocity})
        self._row_dispatch = Dispatch(
            {
                PoseReference: self._pose_row,
                SpringReference: self._spring_row,
                BaseVelocityReference: self._base_row,
            }
        )

        # Working arrays (views into them are fixed, so no allocation per step but results).
        nv = model.nv
        self._jac = np.zeros((n, 6, nv))
        self._jac_t = np.zeros((n, 6, nv))
        self._minv_jt = np.zeros((n * 6, nv))
        self._R = np.zeros((n, 9))
        self._cap = np.tile(
            [self.config.max_lin_inertia] * 3 + [self.config.max_rot_inertia] * 3, (n, 1)
        )
        self._inv_cap = 1.0 / self._cap
        self._eye = np.broadcast_to(np.eye(6), (n, 6, 6))
        self._k = np.zeros((n, 6))
        self._identity_gears = True
        # Per posture group: its stacked Jacobian (6 m, n) and the work arrays of _project.
        rows_g = [TASK_DIM * len(g) for g in self._groups]
        self._null_work = [(np.empty(r), np.empty(r), np.empty((r, r))) for r in rows_g]
        self._arm_jac = [np.empty((r, q.size)) for r, q in zip(rows_g, chains_q, strict=True)]
        self._joint_axes = [np.eye(q.size) for q in chains_q]
        self._gear = model.actuator_gear[self._imp].reshape(n, 6, 6)  # views into the model
        self._bias = model.actuator_biasprm[self._imp]
        self._bias_k, self._bias_d = self._bias[:, 1], self._bias[:, 2]
        self._bias_v = self._bias[:, 0]  # d_i e_i . x_d' (the references' velocity, fed forward)
        self._ref_vel = np.zeros((n, 6))  # x_d' in the target frame [m/s, rad/s]
        self._ref_vel_flat = self._ref_vel.reshape(-1)
        self._lp_coeffs: tuple[float, ...] | None = None  # (period, b0, b1, b2, a1, a2)
        # Fixed views of the working arrays, so a step allocates no view objects for them.
        self._R_tw = self._R.reshape(n, 1, 3, 3).transpose(0, 1, 3, 2)  # R^T per arm
        self._jac_blocks = self._jac.reshape(n, 2, 3, nv)  # [arm, translation|rotation]
        self._jac_t_blocks = self._jac_t.reshape(n, 2, 3, nv)
        self._jac_t_flat = self._jac_t.reshape(n * 6, nv)
        self._minv_jt_arms = self._minv_jt.reshape(n, 6, nv)
        self._posture_bias = (
            model.actuator_biasprm[self._posture_act]
            if self._posture_act is not None
            else np.zeros((0, 10))
        )
        self._gear[:] = np.eye(6)
        # Per-arm views made once (a view made per step costs more than the work on it here).
        self._mocap_ids = [int(i) for i in self._mocap]
        self._R_rows = list(self._R)
        self._jac_rows = [(self._jac[a, :3], self._jac[a, 3:]) for a in range(n)]

        #: Posture q_0 the nullspace term pulls each posture group's joints to [rad], one (n,)
        #: per group (per arm where no arms share joints).
        postures = [_group_posture(self.parts, g) for g in groups]
        # Groups that share one (k, n) shape (000's two Pandas) keep the bases and the
        # postures as arrays over groups, so the posture terms of all cost one numpy call.
        self._uniform = (
            len({(k, q.size) for k, q in zip(self._null_dim, chains_q, strict=True)}) == 1
        )
        self.posture = np.array(postures) if self._uniform else postures
        self.reset()

    def accepts(self) -> dict[str, tuple[type, ...]]:
        return dict(self._accepts)

    def reset(self, data: mujoco.MjData | None = None) -> None:
        """Forget the history (the null vectors' continuity) and zero every gain, as at
        construction: until the first :meth:`command` the arms are only gravity-compensated.

        With ``data`` (kinematics up to date): the target frames go to the end effectors and
        the null-space posture becomes the arms' current one, so holding still is an
        equilibrium of the whole controller.
        """
        n = len(self.sides)
        if data is not None:
            for h in self.arms.values():
                data.mocap_pos[h.mocap_id] = data.site_xpos[h.site_id]
                mujoco.mju_mat2Quat(data.mocap_quat[h.mocap_id], data.site_xmat[h.site_id])
            for g, qpos in enumerate(self._chain_qpos):
                self.posture[g] = data.qpos[qpos]
            for ids in self._bases.values():
                data.ctrl[ids] = 0.0
        self._bias[:] = 0.0
        self._posture_bias[:] = 0.0
        for ids in self._springs.values():
            self._model.actuator_biasprm[ids] = 0.0
        self._gear[:] = np.eye(6)
        self._identity_gears = True
        null = [
            np.full((k, q.size), 1.0 / np.sqrt(q.size))
            for k, q in zip(self._null_dim, self._chain_qpos, strict=True)
        ]
        self.null = np.array(null) if self._uniform else null
        self.gains = np.zeros((n, 6))
        self.damping = np.zeros((n, 6))
        self.gears = self._eye
        #: The references' velocity x_d' fed forward at the last command, per arm, in the
        #: target frame: [m/s] x3, then [rad/s] x3 (zero until a second command).
        self.reference_velocity = np.zeros((n, 6))
        self._last_refs: list[tuple[list[float], list[float]]] | None = None
        self._last_time = 0.0
        self._lp_state: tuple[list[float], list[float]] | None = None  # the low-pass's z1, z2

    def side_index(self, side: str) -> int:
        try:
            return self.sides.index(side)
        except ValueError:
            raise KeyError(f"no arm {side!r}; arms: {self.sides}") from None

    def _write_pose(self, side: str, t: PoseReference, a: int, data: mujoco.MjData) -> bool:
        """Arm ``a``'s target frame, rotation and Jacobian; True where its K is diagonal."""
        if t.stiffness is None:
            raise ValueError(f"{side}: the Cartesian impedance needs a stiffness in its reference")
        if not (t.engaged and t.track_position and t.track_orientation):
            raise ValueError(f"{side}: the Cartesian impedance tracks the whole pose, always")
        mocap = self._mocap_ids[a]
        data.mocap_pos[mocap] = t.pos
        data.mocap_quat[mocap] = t.quat_wxyz
        mujoco.mju_quat2Mat(self._R_rows[a], t.quat_wxyz)
        jac_pos, jac_rot = self._jac_rows[a]
        mujoco.mj_jacSite(self._model, data, jac_pos, jac_rot, self._sites[a])
        if t.stiffness.ndim == 1:
            self._k[a] = t.stiffness
            return True
        return False

    def command(self, data: mujoco.MjData, targets: Mapping[str, PoseReference]) -> None:
        """Send one operator step's references: pose and stiffness per arm (required), the
        springs' and the bases' (optional: a spring left out is off, a base stops)."""
        model, config = self._model, self.config
        if len(targets) != len(self.sides):
            check_keys(self._accepts, targets)
        arm_targets = [targets[side] for side in self.sides]
        gains, jac = self._k, self._jac
        diagonal = True
        for a, t in enumerate(arm_targets):
            diagonal &= self._pose_dispatch(self.sides[a], t, a, data)

        if diagonal:
            gains = np.maximum(gains, 0.0)
            rows = self._eye
            if not self._identity_gears:
                self._gear[:] = rows
                self._identity_gears = True
            inv_cap = self._inv_cap
        else:
            full = np.array(
                [
                    np.diag(t.stiffness) if t.stiffness.ndim == 1 else t.stiffness
                    for t in arm_targets
                ]
            )
            gains, eigvecs = np.linalg.eigh(0.5 * (full + full.transpose(0, 2, 1)))
            gains = np.maximum(gains, 0.0)
            rows = eigvecs.transpose(0, 2, 1)  # rows[a, i] is e_i of arm a
            self._gear[:] = rows
            self._identity_gears = False
            inv_cap = 1.0 / np.einsum("aij,aj->ai", rows * rows, self._cap)

        # Effective task-space mass along each e_i, in the target frame (rows: translation,
        # rotation): m_i = 1 / (e_i^T J M^-1 J^T e_i).
        jac_t = self._jac_t
        np.matmul(self._R_tw, self._jac_blocks, out=self._jac_t_blocks)
        mujoco.mj_solveM(model, data, self._minv_jt, self._jac_t_flat)
        minv_jt = self._minv_jt_arms
        if diagonal:
            inv_mass = (jac_t * minv_jt).sum(axis=2)
        else:
            inv_mass = ((rows @ jac_t) * (rows @ minv_jt)).sum(axis=2)
        damping = np.sqrt(gains / np.maximum(inv_mass, inv_cap))  # sqrt(k_i m_i)
        damping *= 2.0 * config.damping_ratio
        np.negative(gains.reshape(-1), out=self._bias_k)
        np.negative(damping.reshape(-1), out=self._bias_d)
        ref_vel = self._reference_velocity(data, arm_targets)
        # biasprm[0] = d_i e_i . x_d' (rows e_i: identity for a diagonal K)
        if diagonal:
            self._bias_v[:] = (damping * ref_vel).reshape(-1)
        else:
            self._bias_v[:] = (damping * np.einsum("aij,aj->ai", rows, ref_vel)).reshape(-1)

        # Posture spring projected on the null space of each arm's chain Jacobian.
        null = self._null_vectors(jac)
        if self._posture_act is not None:
            k_n = config.null_stiffness
            posture = self._posture_bias
            if self._uniform:  # (arms, k, n) bases, (arms, n) postures
                model.wrap_prm[self._wrap_idx] = null.reshape(-1)
                posture[:, 0] = k_n * (null * self.posture[:, None, :]).sum(axis=2).reshape(-1)
            else:
                model.wrap_prm[self._wrap_idx] = np.concatenate([b.reshape(-1) for b in null])
                posture[:, 0] = np.concatenate(
                    [
                        k_n * (b * q0).sum(axis=1)
                        for b, q0 in zip(null, self.posture, strict=True)
                        if b.size
                    ]
                )
            if posture[0, 1] != -k_n or posture[0, 2] != -config.null_damping:
                posture[:, 1] = -k_n
                posture[:, 2] = -config.null_damping

        for key, ids in self._springs.items():
            spring = targets.get(key)
            if spring is None:
                model.actuator_biasprm[ids, :3] = 0.0
            else:
                self._spring_dispatch(key, spring, ids)
        for key, ids in self._bases.items():
            base = targets.get(key)
            data.ctrl[ids] = 0.0 if base is None else self._base_dispatch(key, base)

        self.gains, self.damping, self.gears, self.null = gains, damping, rows, null

    def _reference_velocity(
        self, data: mujoco.MjData, arm_targets: list[PoseReference]
    ) -> np.ndarray:
        """x_d' per arm in the target frame (module docstring), (n, 6); remembers the refs.

        Written on Python floats: for a handful of 3-vectors and quaternions an operator step,
        numpy's per-call overhead cost more than the arithmetic (≈ 200 µs a step, issue 12's
        first version; ≈ 25 µs now)."""
        config = self.config
        refs = [
            (np.asarray(t.pos, dtype=float).tolist(), np.asarray(t.quat_wxyz, dtype=float).tolist())
            for t in arm_targets
        ]
        last, period = self._last_refs, data.time - self._last_time
        self._last_refs, self._last_time = refs, data.time
        ref_vel = self._ref_vel
        if not (config.reference_velocity_feedforward and last is not None and period > 0.0):
            # first command (or the clock went back: MuJoCo reset itself): start afresh
            ref_vel[:] = 0.0
            self._lp_state = None
            self.reference_velocity = ref_vel.copy()
            return ref_vel
        rate = 1.0 / period
        values: list[float] = []
        for r, (p, q), (p0, q0) in zip(self._R.tolist(), refs, last, strict=True):
            # R_d^T (p_d(k) - p_d(k-1)); r holds R_d row-major.
            dx, dy, dz = p[0] - p0[0], p[1] - p0[1], p[2] - p0[2]
            values += (
                (r[0] * dx + r[3] * dy + r[6] * dz) * rate,
                (r[1] * dx + r[4] * dy + r[7] * dz) * rate,
                (r[2] * dx + r[5] * dy + r[8] * dz) * rate,
            )
            # log(q_d(k-1)^-1 q_d(k)) the short way (q and -q are the same rotation).
            w0, x0, y0, z0 = q0[0], -q0[1], -q0[2], -q0[3]
            w1, x1, y1, z1 = q
            w = w0 * w1 - x0 * x1 - y0 * y1 - z0 * z1
            x = w0 * x1 + x0 * w1 + y0 * z1 - z0 * y1
            y = w0 * y1 - x0 * z1 + y0 * w1 + z0 * x1
            z = w0 * z1 + x0 * y1 - y0 * x1 + z0 * w1
            if w < 0.0:
                w, x, y, z = -w, -x, -y, -z
            sin_half = math.sqrt(x * x + y * y + z * z)
            scale = (2.0 * math.atan2(sin_half, w) / sin_half if sin_half > 1e-12 else 2.0) * rate
            values += (x * scale, y * scale, z * scale)
        values = self._low_pass(values, period)
        caps = (config.max_feedforward_lin_speed, config.max_feedforward_rot_speed)
        for start in range(0, len(values), 3):
            x, y, z = values[start : start + 3]
            speed = math.sqrt(x * x + y * y + z * z)
            cap = caps[(start // 3) % 2]
            if speed > cap:
                scale = cap / speed
                values[start : start + 3] = (x * scale, y * scale, z * scale)
        self._ref_vel_flat[:] = values
        self.reference_velocity = ref_vel.copy()
        return ref_vel

    def _low_pass(self, x: list[float], period: float) -> list[float]:
        """``x`` through the fed-forward velocity's low-pass (direct form II transposed, primed
        with the first difference, so a ramp passes without a start-up transient)."""
        cutoff = self.config.feedforward_cutoff_hz
        if cutoff <= 0.0 or cutoff >= 0.5 / period:
            return x
        if self._lp_coeffs is None or self._lp_coeffs[0] != period:
            from bimanual_gym.interface.emg import butterworth2

            b, a = butterworth2("lowpass", cutoff, 1.0 / period)
            self._lp_coeffs = (period, *b.tolist(), *a.tolist()[1:])
        _, b0, b1, b2, a1, a2 = self._lp_coeffs
        if self._lp_state is None:  # the DC steady state
            self._lp_state = ([(1.0 - b0) * v for v in x], [(b2 - a2) * v for v in x])
        z1, z2 = self._lp_state
        y = [b0 * v + s for v, s in zip(x, z1, strict=True)]
        self._lp_state = (
            [b1 * v - a1 * o + s for v, o, s in zip(x, y, z2, strict=True)],
            [b2 * v - a2 * o for v, o in zip(x, y, strict=True)],
        )
        return y

    def _write_spring(self, key: str, spring: SpringReference, ids: np.ndarray) -> None:
        """A diagonal spring on identity gears; a full K (6, 6) on six actuators whose gears
        are K's eigenvectors e_i (as the arms' impedance), the damping taken in that basis
        (``d_i = e_i^T D e_i``: exact where D and K share eigenvectors, e.g. D ∝ K)."""
        model = self._model
        bias = model.actuator_biasprm
        k = np.asarray(spring.stiffness, dtype=float)
        d = np.asarray(spring.damping, dtype=float)
        offset = np.asarray(spring.offset, dtype=float)
        if k.ndim == 1 and d.ndim == 1:
            model.actuator_gear[ids] = np.eye(6)
            bias[ids, 0] = k * offset
            bias[ids, 1] = -k
            bias[ids, 2] = -d
            return
        full_k = np.diag(k) if k.ndim == 1 else 0.5 * (k + k.T)
        full_d = np.diag(d) if d.ndim == 1 else 0.5 * (d + d.T)
        gains, eigvecs = np.linalg.eigh(full_k)
        rows = eigvecs.T  # rows[i] is e_i
        gains = np.maximum(gains, 0.0)
        model.actuator_gear[ids] = rows
        bias[ids, 0] = gains * (rows @ offset)
        bias[ids, 1] = -gains
        bias[ids, 2] = -np.maximum(np.einsum("ij,jk,ik->i", rows, full_d, rows), 0.0)

    def _base_velocity(self, key: str, base: BaseVelocityReference) -> np.ndarray:
        return np.asarray(base.velocity, dtype=float)

    # -- rows: what sessions record and datasets export ---------------------------------------
    def reference_names(self, side: str) -> tuple[str, ...]:
        """Names of one key's reference row: for an arm its pose, then K (6x6, row-major); for a
        spring K and D (6x6 each, row-major) and the offset (6); for a base its velocity (x, y,
        yaw)."""
        if side in self._springs:
            full = tuple(
                f"{side}/{g}/{i}{j}" for g in ("K", "D") for i in range(6) for j in range(6)
            )
            return (*full, *(f"{side}/offset/{i}" for i in range(6)))
        if side in self._bases:
            return tuple(f"{side}/velocity/{a}" for a in ("x", "y", "yaw"))
        self.side_index(side)
        pose = [f"{side}/pos/{a}" for a in "xyz"] + [f"{side}/quat/{a}" for a in "wxyz"]
        return (*pose, *(f"{side}/K/{i}{j}" for i in range(6) for j in range(6)))

    def reference_row(self, side: str, reference: object) -> list[float]:
        """One key's reference as numbers (:meth:`reference_names`); an arm's K always full."""
        return self._row_dispatch(side, reference)

    def _pose_row(self, side: str, reference: PoseReference) -> list[float]:
        k = reference.stiffness
        k = k if k.ndim == 2 else np.diag(k)
        return [*reference.pos, *reference.quat_wxyz, *k.reshape(-1)]

    def _spring_row(self, key: str, spring: SpringReference) -> list[float]:
        k, d = (np.asarray(m, dtype=float) for m in (spring.stiffness, spring.damping))
        k, d = (m if m.ndim == 2 else np.diag(m) for m in (k, d))
        return [*k.reshape(-1), *d.reshape(-1), *spring.offset]

    def _base_row(self, key: str, base: BaseVelocityReference) -> list[float]:
        return [*base.velocity]

    def reference_from_row(
        self, side: str, row: np.ndarray
    ) -> PoseReference | SpringReference | BaseVelocityReference:
        """The inverse of :meth:`reference_row`: one key's reference from its numbers (what a
        policy at the autonomy hook emits, e.g. one imitating a dataset's ``next.arm_targets``).

        An arm's quaternion is normalised (a regressed one is not unit; a zero one fails); K is
        returned as its diagonal where every off-diagonal entry is zero (the fast path of
        :meth:`command`, and what :class:`~bimanual_gym.autonomy.IndependentDualArm` gives),
        else in full: :meth:`command` symmetrises it and clips negative eigenvalues, so any
        regressed K is a valid stiffness.
        """
        row = np.asarray(row, dtype=float)
        size = len(self.reference_names(side))
        if row.shape != (size,) or not np.all(np.isfinite(row)):
            raise ValueError(f"{side}: a reference row is {size} finite numbers, got {row.shape}")
        if side in self._springs:
            first, second = side.split("~")
            k, d = row[:36].reshape(6, 6), row[36:72].reshape(6, 6)
            k, d = (
                np.diag(m).copy() if not np.any(m[~np.eye(6, dtype=bool)]) else m.copy()
                for m in (k, d)
            )
            return SpringReference((first, second), k, d, row[72:].copy())
        if side in self._bases:
            return BaseVelocityReference(row.copy())
        quat = row[3:7].copy()
        norm = float(np.linalg.norm(quat))
        if not norm > 1e-9:
            raise ValueError(f"{side}: reference quaternion is zero")
        k = row[7:].reshape(6, 6)
        diagonal = not np.any(k[~np.eye(6, dtype=bool)])
        return PoseReference(
            pos=row[:3].copy(),
            quat_wxyz=quat / norm,
            stiffness=np.diag(k).copy() if diagonal else k.copy(),
        )

    def _null_vectors(self, jac: np.ndarray) -> np.ndarray | list[np.ndarray]:
        """Per posture group, an orthonormal basis (k, n) of the kernel of its stacked chain
        Jacobian, continuous in time: each previous basis vector projected on the kernel, less
        its components along the vectors kept before it (Gram-Schmidt).

        ``(I - J^T (J J^T)^-1 J) v``; where that is shorter than 0.1 |v| (v fell almost into
        the row space of J, or along the vectors already kept) the vector starts afresh from the
        joint axes. MuJoCo's small-matrix routines, not numpy's: on 6x7 matrices a call's
        overhead is the cost. A chain of six joints or fewer has no kernel (k = 0).
        """
        out = np.empty_like(self.null) if self._uniform else [np.empty_like(b) for b in self.null]
        for g, dofs in enumerate(self._dofs):
            previous = self.null[g]
            basis = out[g]
            if not basis.size:
                continue
            arm_jac = self._arm_jac[g]
            for r, a in enumerate(self._groups[g]):
                arm_jac[TASK_DIM * r : TASK_DIM * (r + 1)] = jac[a][:, dofs]
            dependent, coupling = self._dependent[g]
            if dependent.size:  # J_eff = J_chain + J_dep S (module docstring)
                for r, a in enumerate(self._groups[g]):
                    arm_jac[TASK_DIM * r : TASK_DIM * (r + 1)] += jac[a][:, dependent] @ coupling
            work = self._null_work[g]
            jjt = work[2]
            mujoco.mju_mulMatMatT(jjt, arm_jac, arm_jac)
            mujoco.mju_cholFactor(jjt, 1e-12)
            for i in range(basis.shape[0]):
                n = basis[i]
                norm = self._project(arm_jac, n, previous[i], basis[:i], work)
                for axis in self._joint_axes[g] if norm <= 0.1 else ():
                    norm = self._project(arm_jac, n, axis, basis[:i], work)
                    if norm > 0.1:
                        break
                n /= norm
        return out

    def _project(
        self,
        arm_jac: np.ndarray,
        n: np.ndarray,
        v: np.ndarray,
        kept: np.ndarray,
        work: tuple[np.ndarray, np.ndarray, np.ndarray],
    ) -> float:
        """``n = v - J^T (J J^T)^-1 J v`` (J J^T factored in ``work[2]``; ``work[:2]`` scratch
        of J's rows), less its components along the unit rows of ``kept``; returns |n|."""
        jv, y, jjt = work
        mujoco.mju_mulMatVec(jv, arm_jac, v)
        mujoco.mju_cholSolve(y, jjt, jv)
        mujoco.mju_mulMatTVec(n, arm_jac, y)
        mujoco.mju_sub(n, v, n)
        for b in kept:
            n -= mujoco.mju_dot(n, b) * b
        return math.sqrt(mujoco.mju_dot(n, n))


def _group_posture(parts: tuple[RobotPart, ...], group: Sequence[RobotPart]) -> np.ndarray:
    """A posture group's q_0 along :func:`group_joints`, from its arms' chain postures (a
    shared carrier's joints take the first arm's values: a carrier gives one posture)."""
    by_joint: dict[str, float] = {}
    for arm in group:
        for joint, q0 in zip(chain_joints(parts, arm), chain_posture(parts, arm), strict=True):
            by_joint.setdefault(joint, q0)
    return np.array([by_joint[j] for j in group_joints(parts, group)], dtype=float)
