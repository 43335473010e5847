"""Robots as sets of named parts, and mounting arm models in a scene.

A robot is what its parts are (docs/architecture.md, "Robots are parts"): each
:class:`RobotPart` names, in the compiled scene, its kind (an arm, a torso, a mobile base), its
joints, and for an arm its end-effector site and sensors, and which part carries it (a torso or
a base, whose joints then belong to the arm's kinematic chain). The env's observation layout
(:meth:`RobotPart.observation_layout`) and the controllers follow from the parts, so arms of
different DoF, a moving base, a torso and a single arm are ordinary cases.

An :class:`ArmModel` names what an arm's MJCF file provides (before prefixing); an
:class:`ArmMount` says where one copy of it sits, and :func:`attach_arm` places it in a scene
under a ``name/`` prefix (Menagerie's ``left/`` / ``right/`` convention).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, quat, scalar, values, vec3

ASSETS = Path(__file__).parent / "assets"


class PartKind(enum.Enum):
    """What a part is, which fixes what it observes (:meth:`RobotPart.observation_layout`)."""

    ARM = "arm"  # joints, an end effector with F/T (and a pad's touch sensor, if it has one)
    TORSO = "torso"  # joints that carry arms
    BASE = "base"  # a planar mobile base: joints x [m], y [m], yaw [rad], in that order


@dataclass(frozen=True)
class ArmModel:
    """What an arm's MJCF file provides, by name (before prefixing)."""

    xml_path: Path
    root_body: str
    joints: tuple[str, ...]
    ee_site: str
    ft_force_sensor: str | None
    ft_torque_sensor: str | None
    touch_sensor: str | None  # a touch sensor on the contact pad, if the end effector has one
    pad_geom: str | None  # the end effector's contact pad geom, if it has one
    # Posture the nullspace term pulls towards [rad] (one per joint).
    posture: tuple[float, ...]

    def __post_init__(self) -> None:
        if len(self.posture) != len(self.joints):
            raise ValueError(
                f"ArmModel posture has {len(self.posture)} values for {len(self.joints)} joints"
            )

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def part(self, name: str, carried_by: str | None = None) -> RobotPart:
        """This arm as the part ``name`` of a scene (its elements prefixed ``name/``)."""
        p = f"{name}/"

        def prefixed(element: str | None) -> str | None:
            return None if element is None else p + element

        return RobotPart(
            name=name,
            kind=PartKind.ARM,
            joints=tuple(p + j for j in self.joints),
            ee_site=p + self.ee_site,
            ft_force_sensor=prefixed(self.ft_force_sensor),
            ft_torque_sensor=prefixed(self.ft_torque_sensor),
            touch_sensor=prefixed(self.touch_sensor),
            pad_geom=prefixed(self.pad_geom),
            posture=self.posture,
            carried_by=carried_by,
        )


def _check_name(name: str) -> None:
    if not name or "/" in name or name != name.strip():
        raise ValueError(f"a part name is a non-empty word without '/', got {name!r}")


@dataclass(frozen=True)
class RobotPart:
    """One named part of the robots of a scene; every element name is as compiled (prefixed).

    ``carried_by``: the part this one stands on (a torso or a base), whose joints come first in
    this part's kinematic chain (:func:`chain_joints`). ``posture``: per own joint, where a
    redundant chain's nullspace term pulls [rad] (arms and torsos).
    """

    name: str
    kind: PartKind
    joints: tuple[str, ...]
    ee_site: str | None = None
    ft_force_sensor: str | None = None
    ft_torque_sensor: str | None = None
    touch_sensor: str | None = None
    pad_geom: str | None = None
    posture: tuple[float, ...] = ()
    carried_by: str | None = None

    def __post_init__(self) -> None:
        _check_name(self.name)
        if not isinstance(self.kind, PartKind):
            raise ValueError(f"{self.name}: kind must be a PartKind, got {self.kind!r}")
        if not self.joints:
            raise ValueError(f"part {self.name!r} has no joints")
        if self.kind is PartKind.ARM and self.ee_site is None:
            raise ValueError(f"arm {self.name!r} needs an end-effector site")
        if self.kind is not PartKind.ARM and (self.ee_site or self.touch_sensor):
            raise ValueError(f"only an arm has an end effector ({self.name!r} is a {self.kind})")
        if self.kind is PartKind.BASE and len(self.joints) != 3:
            raise ValueError(f"base {self.name!r}: joints are x, y, yaw, got {self.joints}")
        if self.posture and len(self.posture) != len(self.joints):
            raise ValueError(f"{self.name}: posture has {len(self.posture)} values")

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    @property
    def sensors(self) -> tuple[str, ...]:
        """The part's sensors in observation order (F/T force, F/T torque, pad touch)."""
        named = (self.ft_force_sensor, self.ft_torque_sensor, self.touch_sensor)
        return tuple(s for s in named if s is not None)

    def observation_layout(self) -> ChannelLayout:
        """What the env observes of this part, in this order (names of the six 000/003 envs):

        * arm: ``q``, ``qd``, ``ee_pos``, ``ee_quat``, then ``ft_force``, ``ft_torque`` and
          ``pad_normal_force`` where it has those sensors;
        * torso: ``q``, ``qd``;
        * base: ``pose`` (x [m], y [m], yaw [rad], world) and ``velocity`` (their rates).
        """
        n, s = self.n_joints, self.name
        if self.kind is PartKind.BASE:
            return ChannelLayout(
                [
                    ChannelGroup(f"{s}/pose", ("x", "y", "yaw"), -np.inf, np.inf, unit="m, rad"),
                    ChannelGroup(
                        f"{s}/velocity", ("x", "y", "yaw"), -np.inf, np.inf, unit="m/s, rad/s"
                    ),
                ]
            )
        groups = [values(f"{s}/q", n, unit="rad"), values(f"{s}/qd", n, unit="rad/s")]
        if self.kind is PartKind.ARM:
            groups += [vec3(f"{s}/ee_pos", unit="m (world)"), quat(f"{s}/ee_quat")]
            if self.ft_force_sensor is not None:
                groups.append(vec3(f"{s}/ft_force", unit="N (flange frame)"))
            if self.ft_torque_sensor is not None:
                groups.append(vec3(f"{s}/ft_torque", unit="N m (flange frame)"))
            if self.touch_sensor is not None:
                groups.append(scalar(f"{s}/pad_normal_force", 0.0, unit="N"))
        return ChannelLayout(groups)


def part_named(parts: tuple[RobotPart, ...], name: str) -> RobotPart:
    """The part called ``name``; a missing one fails with the list of the parts there are."""
    for part in parts:
        if part.name == name:
            return part
    raise KeyError(f"no robot part {name!r}; parts: {tuple(p.name for p in parts)}")


def chain_joints(parts: tuple[RobotPart, ...], part: RobotPart) -> tuple[str, ...]:
    """The joints that move ``part``'s end effector: those of the parts carrying it (outermost
    first), then its own — e.g. 004's torso (3) + arm (7) = 10."""
    chain: list[str] = list(part.joints)
    seen = {part.name}
    carrier = part.carried_by
    while carrier is not None:
        if carrier in seen:
            raise ValueError(f"parts carry each other in a loop: {sorted(seen)}")
        seen.add(carrier)
        above = part_named(parts, carrier)
        chain[:0] = above.joints
        carrier = above.carried_by
    return tuple(chain)


def arm_parts(parts: tuple[RobotPart, ...]) -> tuple[RobotPart, ...]:
    return tuple(p for p in parts if p.kind is PartKind.ARM)


@dataclass(frozen=True)
class ArmMount:
    """Where one copy of an arm model sits in the world: the part's ``name`` (its elements'
    prefix), the model, the base position [m] and orientation (wxyz)."""

    name: str
    arm: ArmModel
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        _check_name(self.name)
        if not np.isclose(np.linalg.norm(self.quat_wxyz), 1.0):
            raise ValueError(f"mount quaternion must be unit, got {self.quat_wxyz}")

    @property
    def side(self) -> str:
        """The part's name (the box tasks call their two arms sides)."""
        return self.name

    @property
    def prefix(self) -> str:
        return f"{self.name}/"

    @property
    def part(self) -> RobotPart:
        return self.arm.part(self.name)


def attach_arm(scene: mujoco.MjSpec, mount: ArmMount) -> None:
    """Attach one copy of ``mount.arm`` to ``scene``'s world body, names prefixed ``name/``."""
    arm = mount.arm
    arm_spec = mujoco.MjSpec.from_file(str(arm.xml_path))
    # An arm under impedance control must respond to every new target: never put it to sleep.
    # (The policy belongs to the first moving body, the root of the kinematic tree.)
    arm_spec.joint(arm.joints[0]).parent.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    frame = scene.worldbody.add_frame(pos=list(mount.pos), quat=list(mount.quat_wxyz))
    frame.attach_body(arm_spec.body(arm.root_body), mount.prefix, "")


@dataclass(frozen=True)
class ArmHandles:
    """One arm part's ids in the compiled model, resolved once (``mocap_id`` -1: no target
    frame). ``qpos_ids``/``dof_ids``: the part's own joints (what it observes)."""

    side: str
    site_id: int
    mocap_id: int
    qpos_ids: np.ndarray
    dof_ids: np.ndarray


def arm_handles(
    model: mujoco.MjModel, part: RobotPart, mocap_body: str | None = None
) -> ArmHandles:
    """Resolve ``part``'s names in ``model`` (``mocap_body``: its target frame, if any)."""
    joint_ids = [model.joint(j).id for j in part.joints]
    mocap = -1 if mocap_body is None else int(model.body_mocapid[model.body(mocap_body).id])
    return ArmHandles(
        side=part.name,
        site_id=model.site(part.ee_site).id,
        mocap_id=mocap,
        qpos_ids=model.jnt_qposadr[joint_ids],
        dof_ids=model.jnt_dofadr[joint_ids],
    )


def joint_ids(model: mujoco.MjModel, joints: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """(qpos addresses, dof addresses) of one-dof ``joints`` (hinges and slides)."""
    ids = [model.joint(j).id for j in joints]
    return model.jnt_qposadr[ids], model.jnt_dofadr[ids]


def chain_posture(parts: tuple[RobotPart, ...], part: RobotPart) -> tuple[float, ...]:
    """The postures along :func:`chain_joints` (zeros for a carrier that gives none)."""
    values = list(part.posture or (0.0,) * part.n_joints)
    carrier = part.carried_by
    while carrier is not None:
        above = part_named(parts, carrier)
        values[:0] = above.posture or (0.0,) * above.n_joints
        carrier = above.carried_by
    return tuple(values)
