"""DLR Justin's upper body (004): a 3-DoF torso with its passive, cable-coupled fourth joint and
two 7-DoF DLR LWR-III arms with passive hands, written as MJCF in Python (:func:`justin_spec`).

Sources, per number (every other number is ours and says so):

* **Torso** (004 §II-B, §III-B, Fig. 5): a roll axis, then two actuated pitch axes, then a
  fourth pitch joint coupled by cables to the base "such that the tilt resulting from the
  preceding two joints is compensated": here the equality ``q2 + q3 + q4 = 0`` on a fixed
  tendon (the chest keeps its tilt). Ranges: roll ``[-140, 200] deg``; pitch 1 ``[-90, 90]
  deg`` (our reading of "from zero (straight upright) to +-90 degrees"); pitch 2
  ``[max(0, -q2), 135] deg``: the joint range ``[0, 135] deg`` plus a limited tendon
  ``q2 + q3 >= 0``. The two pitch links are 0.30 m each: with these ranges the chest joint
  reaches Fig. 5's 0.30 m behind and 0.60 m ahead of the roll axis and 0.60 m above the first
  pitch joint, but 0.30 m below it where 004 says 0.21 m (q2 + q3 reaches 180 deg; no two
  link lengths give all four extents with 004's ranges, so Fig. 5's point is probably not the
  chest joint; tested). The roll link
  (0.20 m to the first pitch axis) and the chest (0.10 m to the shoulders, 0.20 m either
  side) are ours, chosen so that on Justin's 0.60 m stand the shoulders are at 004 §II's
  "human-like shoulder height of up to 150 cm" (0.6 + 0.2 + 0.6 + 0.1 = 1.5 m).
* **Arms**: joint sequence roll-pitch-roll-pitch, then a roll-pitch-pitch wrist (004 §III-A);
  link lengths 0.40 m (shoulder to elbow), 0.39 m (elbow to wrist), 0.078 m (wrist to flange)
  from the published Denavit-Hartenberg table of the KUKA LWR 4, the industrial version of
  the DLR LWR-III (Bischoff et al., "The KUKA-DLR Lightweight Robot arm", ISR 2010; its base
  column d1 = 0.31 m is not part of Justin's shoulder); joint ranges +-170 deg (roll) and
  +-120 deg (pitch) and torque limits 176, 176, 100, 100, 100, 38, 38 Nm from the same
  datasheet. Mass: 004 §III-A's "about 14 kg" for the arm, split over the links as
  :data:`LWR_LINK_MASSES_KG` (our split: equal joint modules, lighter wrist), each link a
  solid cylinder of radius :data:`LWR_LINK_RADIUS_M` for its inertia.
* **Hands**: "treated as passive end-effectors" (004 §V): a rigid palm with a rubber pad
  (12 x 10 cm, friction 1.2 as the Panda's pad) that squeezes the bin; 1.5 kg each (ours: the
  DLR-Hand-II's mass is not in 004). Site ``ee`` on the pad's face, z out of the palm; F/T
  sensor at the flange, touch sensor on the pad.
* **Whole robot**: 004 §II gives about 45 kg; 2 x 14 (arms) + 2 x 1.5 (hands) + 12.5 (torso
  links, ours) + 2 (head, ours) = 45.5 kg.

Joint elasticity (004 eq. 1-2), an option next to rigid joints (:class:`JustinConfig`): each
actuated joint's motor is a separate degree of freedom θ with the reflected motor inertia B,
joined to its link angle q by a spring of the joint stiffness K (a fixed tendon ``θ - q`` of
stiffness K: ``τ = K(θ - q)``). The motors form a massless kinematic copy of the link chain
(the *motor chain*: bodies with no mass to speak of, whose joints are the motor angles), so
that the site of its hand is at FK(θ): the outer loop's Cartesian springs act on the motors
through it, natively (control/two_arm_compliance.py). B enters as the joints' armature, which is
exactly eq. 2's reduced model (diagonal B, no gyroscopic coupling). Values
(:data:`LWR_JOINT_STIFFNESS`, :data:`LWR_MOTOR_INERTIA`) are ours, of the order Albu-Schäffer,
Ott and Hirzinger report for the LWR-III (IJRR 26(1), 2007: joint stiffness of the order of
10^4 Nm/rad; the seed gives none); state them as such wherever quoted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.robots.parts import PartKind, RobotPart

SIDES = ("left", "right")
DEG = math.pi / 180.0

# -- torso (004 §III-B, Fig. 5) ---------------------------------------------------------------
TORSO_JOINTS = ("torso/roll", "torso/pitch1", "torso/pitch2")  # actuated (the part's joints)
TORSO_PASSIVE = "torso/pitch3"  # the cable-coupled fourth joint (not actuated)
TORSO_RANGES_RAD = ((-140 * DEG, 200 * DEG), (-90 * DEG, 90 * DEG), (0.0, 135 * DEG))
TORSO_LINK_M = (0.20, 0.30, 0.30)  # roll link (ours), the two pitch links (Fig. 5, module doc)
TORSO_MASSES_KG = (4.0, 4.0, 4.5)  # ours: 12.5 kg of 004's ~45 kg
TORSO_TORQUE_NM = (300.0, 300.0, 200.0)  # ours: holds the arms and a 10 kg load at 1 m
CHEST_SHOULDER = (0.0, 0.20, 0.10)  # shoulder offset from the chest joint: lateral, up [m] (ours)
HEAD_MASS_KG = 2.0  # ours
# Shoulder: the arm's base z (joint 1) points out of the chest sideways and 30 deg down, the
# way Justin's arms hang (004 Fig. 2; the angle is ours).
SHOULDER_DOWN_RAD = 30 * DEG

# -- LWR-III arm -------------------------------------------------------------------------------
LWR_JOINTS = ("j1", "j2", "j3", "j4", "j5", "j6", "j7")
LWR_AXES = ("z", "y", "z", "y", "z", "y", "x")  # roll-pitch-roll-pitch, roll-pitch-pitch
# Distance from joint i to joint i+1 along the arm [m]: j1, j2 at the shoulder, j3 halfway up
# the upper arm (a roll about it: where it sits does not matter), j4 at the elbow (0.40), j5
# halfway along the forearm, j6 and j7 at the wrist (0.39), the flange 0.078 beyond.
LWR_SEGMENTS_M = (0.0, 0.20, 0.20, 0.195, 0.195, 0.0, 0.078)
LWR_RANGES_RAD = tuple((120 if a != "z" else 170) * DEG for a in LWR_AXES)
LWR_TORQUE_NM = (176.0, 176.0, 100.0, 100.0, 100.0, 38.0, 38.0)
LWR_LINK_MASSES_KG = (2.6, 2.6, 2.4, 2.4, 2.0, 1.4, 0.6)  # 14.0 kg (004 §III-A), our split
LWR_LINK_RADIUS_M = 0.06
HAND_MASS_KG = 1.5
HAND_PAD_M = 0.052  # flange to the pad's face [m] (ours: palm 4 cm + rubber 12 mm)
# Posture the nullspace term pulls towards (and the IK's rest posture) [rad]: elbows out and
# down, palms towards each other in front of the chest (ours).
LWR_POSTURE_RAD = (0.0, -0.9, 0.0, 1.6, 0.0, 0.0, 0.0)

# -- joint elasticity (004 eq. 1-2), ours in the order the LWR-III literature reports ---------
LWR_JOINT_STIFFNESS = (15000.0, 15000.0, 10000.0, 10000.0, 6000.0, 4000.0, 4000.0)  # [Nm/rad]
LWR_MOTOR_INERTIA = (0.40, 0.40, 0.25, 0.25, 0.15, 0.08, 0.08)  # reflected B [kg m^2]
TORSO_JOINT_STIFFNESS = (30000.0, 30000.0, 20000.0)  # [Nm/rad]
TORSO_MOTOR_INERTIA = (1.0, 1.0, 0.6)  # [kg m^2]


@dataclass(frozen=True)
class JustinConfig:
    """Which joint model: rigid (default) or flexible (004 eq. 1-2) with eq. 3's torque loop.

    ``torque_gain`` K_τ and ``torque_derivative_gain`` K_s [s] of eq. 3 (scalars: the same
    for every joint; ours): the loop scales the motor inertia to (1 + K_τ)^-1 B (004 §V-A,
    footnote 3) and adds (1 + K_τ)^-1 K_s K of damping on the joint deflection (see
    control/two_arm_compliance.py for how the 3 kHz loop is represented).
    """

    flexible: bool = False
    torque_gain: float = 3.0
    torque_derivative_gain: float = 0.004

    def __post_init__(self) -> None:
        if not self.torque_gain >= 0.0:
            raise ValueError(f"JustinConfig.torque_gain must be >= 0, got {self.torque_gain}")
        if not self.torque_derivative_gain >= 0.0:
            raise ValueError(
                "JustinConfig.torque_derivative_gain must be >= 0, got "
                f"{self.torque_derivative_gain}"
            )

    def motor_armature(self, inertia: float) -> float:
        """The motor inertia the closed torque loop leaves: (1 + K_τ)^-1 B (004 footnote 3)."""
        return inertia / (1.0 + self.torque_gain)

    def deflection_damping(self, stiffness: float) -> float:
        """Damping on θ - q that eq. 3's K_s τ' term gives after that scaling [Nm s/rad]."""
        return self.torque_derivative_gain * stiffness / (1.0 + self.torque_gain)


def _axis(name: str) -> list[float]:
    return {"x": [1.0, 0.0, 0.0], "y": [0.0, 1.0, 0.0], "z": [0.0, 0.0, 1.0]}[name]


def _cylinder_inertia(mass: float, radius: float, length: float) -> list[float]:
    """Diagonal inertia of a solid cylinder along z [kg m^2]."""
    side = mass * (3.0 * radius**2 + length**2) / 12.0
    return [side, side, 0.5 * mass * radius**2]


def _quat_x(angle: float) -> list[float]:
    return [math.cos(angle / 2), math.sin(angle / 2), 0.0, 0.0]


def _quat_mul(a: list[float], b: list[float]) -> list[float]:
    out = np.zeros(4)
    mujoco.mju_mulQuat(out, np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    return out.tolist()


def _shoulder_quat(side: str) -> list[float]:
    """The arm base's orientation on the chest: z out sideways (left +y), tilted down."""
    sign = 1.0 if side == "left" else -1.0
    out = _quat_x(-sign * (math.pi / 2 - SHOULDER_DOWN_RAD))
    return out


class _Builder:
    """Writes one kinematic chain (links, or the motor copy of them) into a spec."""

    def __init__(self, spec: mujoco.MjSpec, config: JustinConfig) -> None:
        self.spec, self.config = spec, config

    def armature(self, inertia: float, motor: bool) -> float:
        """A joint's armature: the motor's (1 + K_τ)^-1 B on the motor of a flexible joint or
        on the link of a rigid one (the motor then moves with it), none on a flexible link."""
        return 0.0 if self.config.flexible and not motor else self.config.motor_armature(inertia)

    def link(
        self,
        parent,
        name: str,
        pos: list[float],
        axis: str,
        mass: float,
        length: float,
        motor: bool,
        quat: list[float] | None = None,
        joint_range: tuple[float, float] | None = None,
        torque: float | None = None,
        armature: float = 0.0,
    ):
        """One body with one hinge; a motor-chain body has no geometry and no mass to speak
        of (1 g at the axis: MuJoCo needs some), its joint's inertia is the armature."""
        prefix = "motor/" if motor else ""
        body = parent.add_body(name=prefix + name, pos=pos, quat=quat or [1.0, 0.0, 0.0, 0.0])
        body.gravcomp = 1.0
        if motor:
            body.mass, body.ipos, body.inertia = 1e-3, [0.0, 0.0, 0.0], [1e-6, 1e-6, 1e-6]
            body.explicitinertial = True
        else:
            body.mass, body.ipos = mass, [0.0, 0.0, length / 2]
            body.inertia = _cylinder_inertia(mass, LWR_LINK_RADIUS_M, max(length, 0.05))
            body.explicitinertial = True
        joint = body.add_joint(name=prefix + name, axis=_axis(axis), armature=armature)
        if joint_range is not None and not motor:
            joint.range = list(joint_range)
            joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        if torque is not None and (motor or not self.config.flexible):
            joint.actfrcrange = [-torque, torque]
            joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.damping = [0.0 if motor else 0.5, 0.0, 0.0]  # ours: viscous bearing friction
        return body


# Collision bits: the robot's geoms touch the scene (contype 1, conaffinity 1) but not each
# other (ours: no self-collision, as the operator's arms never cross in these tasks).
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 2, 1


def _geom(body, **kwargs) -> None:
    body.add_geom(contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, density=0.0, **kwargs)


def _box(body, half_sizes: list[float], rgba: list[float], **kwargs) -> None:
    """A box geom of ``half_sizes`` [m] (MuJoCo's box size) on ``body``."""
    _geom(body, type=mujoco.mjtGeom.mjGEOM_BOX, size=half_sizes, rgba=rgba, **kwargs)


def _capsule(body, length: float, radius: float) -> None:
    rgba = [0.75, 0.78, 0.82, 1.0]
    if length <= 1e-6:
        _geom(body, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0], rgba=rgba)
        return
    _geom(
        body,
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        fromto=[0.0, 0.0, 0.0, 0.0, 0.0, length],
        size=[radius, 0, 0],
        rgba=rgba,
    )


def _torso(builder: _Builder, root, motor: bool):
    """The torso chain under ``root``: roll, pitch1, pitch2 and the passive pitch3 (chest)."""
    body = root
    lengths = (TORSO_LINK_M[0], TORSO_LINK_M[1], TORSO_LINK_M[2])
    pos = 0.0
    for i, (name, axis) in enumerate(zip(TORSO_JOINTS, ("z", "y", "y"), strict=True)):
        body = builder.link(
            body,
            name,
            [0.0, 0.0, pos],
            axis,
            TORSO_MASSES_KG[i],
            lengths[i],
            motor,
            joint_range=TORSO_RANGES_RAD[i],
            torque=TORSO_TORQUE_NM[i],
            armature=builder.armature(TORSO_MOTOR_INERTIA[i], motor),
        )
        if not motor:
            _capsule(body, lengths[i], 0.09 if i else 0.12)
        pos = lengths[i]
    chest = builder.link(body, TORSO_PASSIVE, [0.0, 0.0, pos], "y", HEAD_MASS_KG, 0.3, motor)
    if not motor:
        _box(chest, [0.08, 0.14, 0.09], [0.75, 0.78, 0.82, 1.0], pos=[0.0, 0.0, 0.09])
        head = chest.add_body(name="torso/head", pos=[0.05, 0.0, 0.30])
        _box(head, [0.06, 0.09, 0.05], [0.3, 0.3, 0.3, 1.0])
        # 004 §III-C's stereo head, looking 45° down; its 58° x 44° field of view (Table II).
        head.add_camera(
            name="head", pos=[0.06, 0.0, 0.0], xyaxes=[0, -1, 0, 0.7, 0, 0.7], fovy=44.0
        )
    return chest


def _arm(builder: _Builder, chest, side: str, motor: bool):
    """One LWR-III arm on the chest, and its hand (link chain only); returns the last body."""
    sign = 1.0 if side == "left" else -1.0
    shoulder = [CHEST_SHOULDER[0], sign * CHEST_SHOULDER[1], CHEST_SHOULDER[2]]
    body = chest
    for i, (joint, axis) in enumerate(zip(LWR_JOINTS, LWR_AXES, strict=True)):
        pos = shoulder if i == 0 else [0.0, 0.0, LWR_SEGMENTS_M[i - 1]]
        length = LWR_SEGMENTS_M[i]
        body = builder.link(
            body,
            f"{side}/{joint}",
            pos,
            axis,
            LWR_LINK_MASSES_KG[i],
            length,
            motor,
            quat=_shoulder_quat(side) if i == 0 else None,
            joint_range=(-LWR_RANGES_RAD[i], LWR_RANGES_RAD[i]),
            torque=LWR_TORQUE_NM[i],
            armature=builder.armature(LWR_MOTOR_INERTIA[i], motor),
        )
        if not motor:
            _capsule(body, length, 0.06 if i < 4 else 0.05)
    flange_z = LWR_SEGMENTS_M[-1]
    if motor:
        body.add_site(name=f"motor/{side}/ee", pos=[0.0, 0.0, flange_z + HAND_PAD_M], group=5)
        return body
    body.add_site(name=f"{side}/flange", pos=[0.0, 0.0, flange_z], group=4)
    hand = body.add_body(name=f"{side}/hand", pos=[0.0, 0.0, flange_z])
    hand.gravcomp = 1.0
    hand.mass, hand.ipos, hand.inertia = HAND_MASS_KG, [0.0, 0.0, 0.04], [3e-3, 3e-3, 2e-3]
    hand.explicitinertial = True
    _box(hand, [0.05, 0.06, 0.02], [0.6, 0.6, 0.65, 1.0], pos=[0.0, 0.0, 0.02])
    _box(
        hand,
        [0.05, 0.06, 0.006],
        [0.15, 0.15, 0.15, 1.0],
        name=f"{side}/pad",
        pos=[0.0, 0.0, HAND_PAD_M - 0.006],
        condim=4,
        friction=[1.2, 0.05, 0.001],
        solref=[0.004, 1.0],
        solimp=[0.95, 0.99, 0.001, 0.5, 2.0],
    )
    hand.add_site(name=f"{side}/ee", pos=[0.0, 0.0, HAND_PAD_M], group=4)
    hand.add_site(
        name=f"{side}/touch",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.052, 0.062, 0.006],
        pos=[0.0, 0.0, HAND_PAD_M],
        group=4,
    )
    return body


def _coupling_tendons(spec: mujoco.MjSpec, prefix: str) -> None:
    """004 §II-B's cable coupling: q2 + q3 + q4 = 0 (the chest keeps its tilt), and the range
    of pitch 2 that depends on pitch 1, q2 + q3 >= 0 (a limited tendon)."""
    level = spec.add_tendon(name=f"{prefix}torso/chest_level")
    for joint in (*TORSO_JOINTS[1:], TORSO_PASSIVE):
        level.wrap_joint(prefix + joint, 1.0)
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_TENDON, name1=f"{prefix}torso/chest_level", solref=[0.002, 1.0]
    )
    if not prefix:
        pitch = spec.add_tendon(name="torso/pitch_sum")
        for joint in TORSO_JOINTS[1:]:
            pitch.wrap_joint(joint, 1.0)
        pitch.range = [0.0, math.pi]
        pitch.limited = mujoco.mjtLimited.mjLIMITED_TRUE


def justin_spec(config: JustinConfig | None = None) -> mujoco.MjSpec:
    """Justin standing at the world origin (the top of its 0.60 m stand), facing +x."""
    config = config or JustinConfig()
    spec = mujoco.MjSpec()
    spec.compiler.degree = False
    spec.option.timestep = 0.001  # 004 §IV-B: 1 kHz
    builder = _Builder(spec, config)
    stand = spec.worldbody.add_body(name="torso/base")
    _geom(
        stand,
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[0.15, 0.05, 0],
        pos=[0.0, 0.0, 0.05],
        rgba=[0.3, 0.3, 0.35, 1.0],
    )
    chains = [False, True] if config.flexible else [False]
    for motor in chains:
        chest = _torso(builder, stand, motor)
        for side in SIDES:
            _arm(builder, chest, side, motor)
        _coupling_tendons(spec, "motor/" if motor else "")
    # Under control the robot must respond to every new target: its moving trees never sleep.
    for root in stand.bodies:
        root.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    if config.flexible:
        drives = [(TORSO_JOINTS, TORSO_JOINT_STIFFNESS)] + [
            (tuple(f"{side}/{j}" for j in LWR_JOINTS), LWR_JOINT_STIFFNESS) for side in SIDES
        ]
        for joints, stiffness in drives:
            for joint, k in zip(joints, stiffness, strict=True):
                spring = spec.add_tendon(name=f"elastic/{joint}")
                spring.wrap_joint(f"motor/{joint}", 1.0)
                spring.wrap_joint(joint, -1.0)
                spring.stiffness = [k, 0.0, 0.0]
                spring.damping = [config.deflection_damping(k), 0.0, 0.0]
                spring.springlength = [0.0, 0.0]
    for side in SIDES:
        spec.add_sensor(
            name=f"{side}/ft_force",
            type=mujoco.mjtSensor.mjSENS_FORCE,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{side}/flange",
        )
        spec.add_sensor(
            name=f"{side}/ft_torque",
            type=mujoco.mjtSensor.mjSENS_TORQUE,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{side}/flange",
        )
        spec.add_sensor(
            name=f"{side}/pad_touch",
            type=mujoco.mjtSensor.mjSENS_TOUCH,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            objname=f"{side}/touch",
        )
    return spec


def justin_parts(config: JustinConfig | None = None, motor: bool = False) -> tuple[RobotPart, ...]:
    """Justin's parts: the torso (its three actuated joints) and the two arms it carries.

    ``motor``: the same parts on the motor chain (flexible joints only): joints θ and the motor
    chain's hand site, what the controller's springs act on."""
    p = "motor/" if motor else ""
    torso = RobotPart(
        "torso", PartKind.TORSO, tuple(p + j for j in TORSO_JOINTS), posture=(0.0, 0.0, 0.0)
    )
    arms = tuple(
        RobotPart(
            name=side,
            kind=PartKind.ARM,
            joints=tuple(f"{p}{side}/{j}" for j in LWR_JOINTS),
            ee_site=f"{p}{side}/ee",
            ft_force_sensor=None if motor else f"{side}/ft_force",
            ft_torque_sensor=None if motor else f"{side}/ft_torque",
            touch_sensor=None if motor else f"{side}/pad_touch",
            pad_geom=None if motor else f"{side}/pad",
            posture=_posture(side),
            carried_by="torso",
        )
        for side in SIDES
    )
    return (torso, *arms)


def _posture(side: str) -> tuple[float, ...]:
    sign = 1.0 if side == "left" else -1.0
    q = list(LWR_POSTURE_RAD)
    q[0] *= sign
    q[2] *= sign
    return tuple(q)
