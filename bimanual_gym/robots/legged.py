"""002's robots: two quadrupeds, each carrying an arm on its trunk (002 §II-C), as MJCF built in
Python (no mesh files: the package works offline).

* **Unitree A1 + PhantomX Pincher** (4-DoF) and **Unitree Aliengo + ViperX 300** (5-DoF), each
  arm mounted on the top of its trunk, with a two-finger gripper (002 §III: the Pincher's was
  redesigned for cylinders; ours are flat pads, which hold a cylinder on two lines).
* **The trunk is a planar platform** that tracks commanded velocities (forward, sideways, yaw
  rate, in its own frame) within the robot's speed limits with a first-order response: joints
  x, y (slides) and yaw (hinge) at the trunk's standing height. The legs' gait is the robots'
  own locomotion controller, which 002 does not model either (it sends velocity commands to
  Unitree's controller, 002 §II-C, Fig. 3); our legs are rigid capsules in a standing stance
  (they collide with props and the other robot, not with the floor). A documented
  simplification (docs/architecture.md, README "Modelling choices").
* **Arms** are chains of hinge joints with the manufacturers' joint ranges, each driven by a
  position servo (a Dynamixel in position mode) whose torque is limited to the servo's stall
  torque; the gripper's fingers are slides under position servos with a limited force.

Published numbers (each constant below names its source):

* Unitree A1: trunk 0.267 x 0.194 x 0.114 m, hips at (±0.183, ±0.047) m, thigh and calf 0.2 m
  (``a1_description/urdf/a1.urdf`` of unitreerobotics/unitree_ros); 12 kg with battery, top
  speed 3.3 m/s (Unitree's A1 product page).
* Unitree Aliengo: trunk 0.647 x 0.15 x 0.112 m, hips at (±0.2399, ±0.051) m, thigh and calf
  0.25 m (``aliengo_description/urdf/aliengo.urdf``, unitree_ros); 21.5 kg with battery, top
  speed 1.5 m/s (Unitree's Aliengo product page).
* PhantomX Pincher (Trossen Robotics): four Dynamixel AX-12A joints + one on the gripper;
  AX-12A stall torque 1.5 N m and no-load speed 59 rev/min at 12 V, 300° range (Robotis AX-12A
  e-manual), 54.6 g each; links of 105 mm between shoulder, elbow and wrist (Trossen's
  PhantomX Pincher arm assembly guide; ``turtlebot_arm_description`` lists the same).
* ViperX 300 5-DoF (Trossen Robotics): reach 750 mm, payload 750 g; joint limits as the
  ``vx300`` model of Interbotix's ``interbotix_xs_descriptions`` (waist ±180°, shoulder
  −106°…72°, elbow −101°…92°, wrist angle −107°…128°, wrist rotate ±180°); links: shoulder
  0.127 m above the base, elbow at (0.05955, 0, 0.3) m from the shoulder, wrist 0.3 m beyond;
  servos XM540-W270 (waist, 2x shoulder, 2x elbow, wrist angle: 10.6 N m stall each at 12 V,
  30 rev/min) and XM430-W350 (wrist rotate, gripper: 4.1 N m, 46 rev/min) (Robotis e-manual).

Our choices (not published): the trunks' lateral speed and yaw-rate limits, the time constant of
their velocity response (``QuadrupedModel.response_time_s``), link masses and inertias of the
arms (servo masses placed at the joints, light links), servo gains, finger forces.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.robots.parts import PartKind, RobotPart

_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
RPM_TO_RAD_S = 2.0 * math.pi / 60.0


@dataclass(frozen=True)
class QuadrupedModel:
    """A quadruped trunk as a velocity-tracking planar platform (module docstring).

    ``trunk_size_m``: the trunk box's full sizes; ``hip_m``: the hips' (x, y) offsets;
    ``leg_m``: thigh and calf lengths; ``standing_height_m``: the trunk centre above the floor
    in the stance; ``mass_kg``: the whole robot with battery (put in the trunk: the legs are
    massless shapes); ``max_velocity``: forward [m/s], sideways [m/s], yaw rate [rad/s] limits;
    ``response_time_s``: the first-order time constant of the velocity response; ``arm_mount_m``:
    where the arm's base sits on the trunk's top (x forward of the trunk centre [m]).
    """

    name: str
    trunk_size_m: tuple[float, float, float]
    hip_m: tuple[float, float]
    leg_m: tuple[float, float]
    standing_height_m: float
    mass_kg: float
    max_velocity: tuple[float, float, float]
    response_time_s: float
    arm_mount_m: float

    def __post_init__(self) -> None:
        numbers = (*self.trunk_size_m, *self.leg_m, self.standing_height_m, self.mass_kg)
        if not all(math.isfinite(v) and v > 0.0 for v in numbers):
            raise ValueError(f"{self.name}: sizes, height and mass must be > 0")
        if not all(v > 0.0 for v in self.max_velocity) or not self.response_time_s > 0.0:
            raise ValueError(f"{self.name}: speed limits and response time must be > 0")

    @property
    def top_z_m(self) -> float:
        """The trunk's top above the floor in the stance [m] (where the arm stands)."""
        return self.standing_height_m + 0.5 * self.trunk_size_m[2]


# Unitree A1 (unitree_ros a1.urdf; product page: 12 kg, 3.3 m/s). Sideways 1.0 m/s, yaw 2 rad/s,
# 0.25 s response: our choice. The stance: knees bent to 0.28 m (a1.urdf's thigh/calf 0.2 m).
UNITREE_A1 = QuadrupedModel(
    name="Unitree A1",
    trunk_size_m=(0.267, 0.194, 0.114),
    hip_m=(0.183, 0.047),
    leg_m=(0.2, 0.2),
    standing_height_m=0.28,
    mass_kg=12.0,
    max_velocity=(3.3, 1.0, 2.0),
    response_time_s=0.25,
    arm_mount_m=0.09,
)
# Unitree Aliengo (unitree_ros aliengo.urdf; product page: 21.5 kg, 1.5 m/s). Sideways
# 0.6 m/s, yaw 1.5 rad/s, 0.3 s response: our choice. Stance 0.37 m (thigh/calf 0.25 m).
UNITREE_ALIENGO = QuadrupedModel(
    name="Unitree Aliengo",
    trunk_size_m=(0.647, 0.15, 0.112),
    hip_m=(0.2399, 0.051),
    leg_m=(0.25, 0.25),
    standing_height_m=0.37,
    mass_kg=21.5,
    max_velocity=(1.5, 0.6, 1.5),
    response_time_s=0.3,
    arm_mount_m=0.2,
)


@dataclass(frozen=True)
class ArmJoint:
    """One arm joint: its name, axis in its body, range [rad], servo torque limit [N m] and
    speed limit [rad/s], and the servo mass at it [kg] (module docstring's sources)."""

    name: str
    axis: tuple[float, float, float]
    range_rad: tuple[float, float]
    torque_nm: float
    speed_rad_s: float
    mass_kg: float


@dataclass(frozen=True)
class ArmKinematics:
    """A serial arm: a waist hinge about z at ``shoulder_m`` below the shoulder, then pitch
    joints along the links ``links_m`` (each the next joint's offset from the last, in the zero
    posture: upper arm up, forearm and wrist forward), then an optional wrist roll, then the
    gripper whose centre (the end-effector site) is ``tool_m`` beyond the last joint.

    ``gains``: servo stiffness [N m/rad] and damping [N m s/rad] per joint (ours);
    ``finger_travel_m``: each finger's stroke from closed; ``finger_force_n``: the most each
    finger squeezes with [N] (ours, within the gripper servo's torque on its horn).
    """

    name: str
    joints: tuple[ArmJoint, ...]
    shoulder_m: float
    links_m: tuple[tuple[float, float, float], ...]
    tool_m: float
    kp: tuple[float, ...]
    kv: tuple[float, ...]
    finger_travel_m: float
    finger_force_n: float
    finger_length_m: float
    link_radius_m: float
    posture: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.joints)
        for field, v in (("kp", self.kp), ("kv", self.kv), ("posture", self.posture)):
            if len(v) != n:
                raise ValueError(f"{self.name}: {field} has {len(v)} values for {n} joints")
        if len(self.links_m) != n - 2 - int(self.has_wrist_roll):
            raise ValueError(f"{self.name}: one link per pitch joint after the first")

    @property
    def has_wrist_roll(self) -> bool:
        return self.joints[-1].axis == (1.0, 0.0, 0.0)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    @property
    def speed_limits(self) -> np.ndarray:
        return np.array([j.speed_rad_s for j in self.joints])


_AX12_TORQUE_NM = 1.5  # Robotis AX-12A e-manual: stall torque at 12 V
_AX12_SPEED = 59.0 * RPM_TO_RAD_S  # no-load speed at 12 V
_AX12_MASS_KG = 0.0546
_AX12_RANGE = (-math.radians(150.0), math.radians(150.0))  # 300° of travel about the centre

# PhantomX Pincher: waist, shoulder, elbow, wrist (AX-12A each; the links' own mechanical stops
# keep shoulder, elbow and wrist within ±120°, Trossen's assembly guide).
PINCHER = ArmKinematics(
    name="PhantomX Pincher",
    joints=(
        ArmJoint("waist", (0.0, 0.0, 1.0), _AX12_RANGE, _AX12_TORQUE_NM, _AX12_SPEED, 0.1),
        ArmJoint("shoulder", (0.0, 1.0, 0.0), (-2.1, 2.1), _AX12_TORQUE_NM, _AX12_SPEED, 0.06),
        ArmJoint("elbow", (0.0, 1.0, 0.0), (-2.1, 2.1), _AX12_TORQUE_NM, _AX12_SPEED, 0.06),
        ArmJoint("wrist", (0.0, 1.0, 0.0), (-2.1, 2.1), _AX12_TORQUE_NM, _AX12_SPEED, 0.06),
    ),
    shoulder_m=0.07,
    links_m=((0.0, 0.0, 0.105), (0.105, 0.0, 0.0)),
    tool_m=0.1,
    # AX-12A's compliance slope: the full torque ~9° from the goal (8-9 N m/rad).
    kp=(8.0, 8.0, 8.0, 6.0),
    kv=(0.4, 0.4, 0.3, 0.2),
    finger_travel_m=0.035,
    finger_force_n=8.0,
    finger_length_m=0.05,
    link_radius_m=0.018,
    posture=(0.0, -0.2, 0.8, -0.4),  # the tool pitched 0.2 rad down, ahead of the trunk
)

_XM540_TORQUE_NM, _XM540_SPEED = 10.6, 30.0 * RPM_TO_RAD_S  # Robotis XM540-W270, 12 V
_XM430_TORQUE_NM, _XM430_SPEED = 4.1, 46.0 * RPM_TO_RAD_S  # Robotis XM430-W350, 12 V

# ViperX 300 5-DoF (interbotix_xs_descriptions vx300; servos: Trossen's spec sheet). Shoulder
# and elbow each have two XM540s: twice the torque. Our pitch axis is +y, Interbotix's -y
# for shoulder, elbow and wrist angle, so their ranges are mirrored here.
VIPERX_300 = ArmKinematics(
    name="ViperX 300",
    joints=(
        ArmJoint(
            "waist", (0.0, 0.0, 1.0), (-math.pi, math.pi), _XM540_TORQUE_NM, _XM540_SPEED, 0.5
        ),
        ArmJoint(
            "shoulder",
            (0.0, 1.0, 0.0),
            (-math.radians(72.0), math.radians(106.0)),
            2 * _XM540_TORQUE_NM,
            _XM540_SPEED,
            0.4,
        ),
        ArmJoint(
            "elbow",
            (0.0, 1.0, 0.0),
            (-math.radians(92.0), math.radians(101.0)),
            2 * _XM540_TORQUE_NM,
            _XM540_SPEED,
            0.4,
        ),
        ArmJoint(
            "wrist_angle",
            (0.0, 1.0, 0.0),
            (-math.radians(128.0), math.radians(107.0)),
            _XM540_TORQUE_NM,
            _XM540_SPEED,
            0.2,
        ),
        ArmJoint(
            "wrist_rotate",
            (1.0, 0.0, 0.0),
            (-math.pi, math.pi),
            _XM430_TORQUE_NM,
            _XM430_SPEED,
            0.1,
        ),
    ),
    shoulder_m=0.127,
    links_m=((0.05955, 0.0, 0.3), (0.3, 0.0, 0.0)),
    tool_m=0.15,
    # The XM servos' position loops are stiff (the arm sags about 1 cm fully stretched).
    kp=(300.0, 400.0, 300.0, 120.0, 40.0),
    kv=(15.0, 15.0, 9.0, 2.5, 0.5),
    finger_travel_m=0.037,
    finger_force_n=15.0,
    finger_length_m=0.06,
    link_radius_m=0.03,
    posture=(0.0, 0.0, 0.6, 0.4, 0.0),
)


@dataclass(frozen=True)
class LeggedManipulator:
    """One of 002's robots: a quadruped and the arm on its trunk, named in the scene by
    ``base`` (the trunk's part: ``base/x``, ``base/y``, ``base/yaw``) and ``arm`` (its joints
    ``arm/waist`` ...; the gripper ``arm/finger_left``, ``arm/finger_right``)."""

    base: str
    arm: str
    quadruped: QuadrupedModel
    kinematics: ArmKinematics

    def parts(self) -> tuple[RobotPart, RobotPart]:
        """The trunk (a base part) and the arm (carried by it)."""
        b, a = self.base, self.arm
        return (
            RobotPart(b, PartKind.BASE, (f"{b}/x", f"{b}/y", f"{b}/yaw")),
            RobotPart(
                a,
                PartKind.ARM,
                tuple(f"{a}/{j}" for j in self.kinematics.joint_names),
                ee_site=f"{a}/ee",
                posture=self.kinematics.posture,
                carried_by=b,
            ),
        )

    @property
    def fingers(self) -> tuple[str, str]:
        return (f"{self.arm}/finger_left", f"{self.arm}/finger_right")

    @property
    def trunk_body(self) -> str:
        return f"{self.base}/trunk"


def add_legged_manipulator(spec: mujoco.MjSpec, robot: LeggedManipulator) -> None:
    """Add ``robot`` to ``spec``'s world: the trunk on its planar joints at the standing height
    (its start pose is the joints' qpos), legs, the arm and its gripper, and the servos."""
    quad = robot.quadruped
    b = robot.base
    trunk = spec.worldbody.add_body(name=robot.trunk_body, pos=[0.0, 0.0, quad.standing_height_m])
    trunk.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER  # under control: never asleep
    for name, jtype, axis in (("x", _SLIDE, (1, 0, 0)), ("y", _SLIDE, (0, 1, 0))):
        trunk.add_joint(name=f"{b}/{name}", type=jtype, axis=list(axis), damping=0.0)
    trunk.add_joint(name=f"{b}/yaw", type=_HINGE, axis=[0, 0, 1])
    sx, sy, sz = quad.trunk_size_m
    trunk.add_geom(
        name=f"{b}/trunk",
        type=_BOX,
        size=[sx / 2, sy / 2, sz / 2],
        mass=quad.mass_kg,
        rgba=[0.15, 0.15, 0.17, 1.0],
    )
    hx, hy = quad.hip_m
    thigh = quad.leg_m[0]  # the stance: knees bent so the feet are under the hips
    # Standing stance: feet under the hips, 2 cm above the floor (the legs never touch it).
    drop = quad.standing_height_m - 0.035
    # Unitree's knees point backwards: each knee behind its hip, the foot under the hip.
    back = math.sqrt(max(thigh**2 - (drop / 2) ** 2, 0.0))
    for i, (fx, fy) in enumerate(((hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy))):
        knee = [fx - back, fy, -drop / 2]
        for part, start, end, radius in (
            ("thigh", [fx, fy, 0.0], knee, 0.022),
            ("calf", knee, [fx, fy, -drop], 0.015),
        ):
            trunk.add_geom(
                name=f"{b}/{part}{i}",
                type=_CAPSULE,
                fromto=[*start, *end],
                size=[radius, 0, 0],
                mass=0.0,
                rgba=[0.25, 0.25, 0.28, 1.0],
            )
    _add_arm(spec, trunk, robot, [quad.arm_mount_m, 0.0, sz / 2])
    _add_base_servos(spec, robot)


def _hinge(body: mujoco.MjsBody, a: str, joint: ArmJoint, degree: bool) -> None:
    """A hinge with ``joint``'s range (in the spec's angle unit: MJCF's default is degrees)."""
    scale = 180.0 / math.pi if degree else 1.0
    body.add_joint(
        name=f"{a}/{joint.name}",
        type=_HINGE,
        axis=list(joint.axis),
        range=[scale * v for v in joint.range_rad],
        armature=0.005,  # the servos' geared rotors (ours)
        damping=0.02,
    )


def _add_arm(
    spec: mujoco.MjSpec, trunk: mujoco.MjsBody, robot: LeggedManipulator, mount: list[float]
) -> None:
    """The arm's chain on the trunk's top (``ArmKinematics``' zero posture: upper arm up,
    forearm and wrist forward), its gripper, and a position servo per joint."""
    kin, a = robot.kinematics, robot.arm
    r = kin.link_radius_m
    colour = [0.55, 0.1, 0.1, 1.0] if kin is PINCHER else [0.1, 0.1, 0.12, 1.0]
    base = trunk.add_body(name=f"{a}/base", pos=mount)
    base.add_geom(
        type=_CYLINDER,
        size=[1.4 * r, kin.shoulder_m / 2, 0],
        pos=[0, 0, kin.shoulder_m / 2],
        mass=0.05,
        rgba=colour,
    )
    # The arm's base sits on the trunk: never in contact with it.
    spec.add_exclude(bodyname1=robot.trunk_body, bodyname2=f"{a}/base")
    waist, *rest = kin.joints
    body = base.add_body(name=f"{a}/{waist.name}_link", pos=[0, 0, kin.shoulder_m])
    _hinge(body, a, waist, spec.compiler.degree)
    body.add_geom(type=_CYLINDER, size=[r, r, 0], mass=waist.mass_kg, rgba=colour)
    pitch = [j for j in rest if j.axis == (0.0, 1.0, 0.0)]
    reaches = [*kin.links_m, (0.5 * (kin.tool_m - kin.finger_length_m), 0.0, 0.0)]
    offset = (0.0, 0.0, 0.0)
    for joint, reach in zip(pitch, reaches, strict=True):
        body = body.add_body(name=f"{a}/{joint.name}_link", pos=list(offset))
        _hinge(body, a, joint, spec.compiler.degree)
        body.add_geom(
            type=_CAPSULE,
            fromto=[0, 0, 0, *reach],
            size=[0.8 * r, 0, 0],
            mass=joint.mass_kg,
            rgba=colour,
        )
        offset = reach
    for joint in rest[len(pitch) :]:  # the wrist roll, about the forearm's axis
        body = body.add_body(name=f"{a}/{joint.name}_link")
        _hinge(body, a, joint, spec.compiler.degree)
        body.add_geom(
            type=_CYLINDER,
            size=[0.8 * r, 0.01, 0],
            quat=[0.7071068, 0, 0.7071068, 0],
            pos=[0.02, 0, 0],
            mass=joint.mass_kg,
            rgba=colour,
        )
    _add_gripper(spec, body, robot)
    # One arm's links never touch each other (its joint ranges keep them apart on the real
    # arm; the pads of a closed gripper meet): no contacts within the arm.
    names = [b.name for b in spec.bodies if b.name.startswith(f"{a}/")]
    for i, first in enumerate(names):
        for second in names[i + 1 :]:
            spec.add_exclude(bodyname1=first, bodyname2=second)
    for joint, kp, kv in zip(kin.joints, kin.kp, kin.kv, strict=True):
        name = f"{a}/{joint.name}"
        spec.add_actuator(
            name=f"{name}_servo",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=name,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[kp] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, -kp, -kv] + [0.0] * 7,
            ctrllimited=1,
            ctrlrange=list(joint.range_rad),
            forcelimited=1,
            forcerange=[-joint.torque_nm, joint.torque_nm],
        )


def _add_gripper(spec: mujoco.MjSpec, wrist: mujoco.MjsBody, robot: LeggedManipulator) -> None:
    """Palm at the wrist, two fingers sliding along the palm's y, the end-effector site between
    their pads (x forward out of the gripper, as the body's frame: its quat is the body's)."""
    kin, a = robot.kinematics, robot.arm
    palm_x = kin.tool_m - kin.finger_length_m
    palm = wrist.add_body(name=f"{a}/gripper", pos=[0.0, 0.0, 0.0])
    half_open = kin.finger_travel_m + 0.004
    palm.add_geom(
        type=_BOX,
        size=[0.01, half_open + 0.01, 0.015],
        pos=[palm_x - 0.01, 0, 0],
        mass=0.05,
        rgba=[0.3, 0.3, 0.3, 1.0],
    )
    palm.add_site(name=f"{a}/ee", pos=[kin.tool_m - 0.5 * kin.finger_length_m, 0.0, 0.0])
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = palm.add_body(name=f"{a}/finger_{side}_link", pos=[palm_x, 0.0, 0.0])
        finger.add_joint(
            name=f"{a}/finger_{side}",
            type=_SLIDE,
            axis=[0.0, sign, 0.0],
            range=[0.0, kin.finger_travel_m],
            damping=2.0,
            armature=0.01,
        )
        finger.add_geom(
            name=f"{a}/pad_{side}",
            type=_BOX,
            size=[kin.finger_length_m / 2, 0.004, 0.018],
            pos=[kin.finger_length_m / 2, sign * 0.004, 0.0],
            mass=0.02,
            # Rubber pads: torsional friction over a ~3 cm patch, so a held cylinder does not
            # pivot about the line between the two pads (ours).
            friction=[1.2, 0.03, 0.001],
            condim=4,
            rgba=[0.85, 0.85, 0.85, 1.0],
        )
        gain = kin.finger_force_n / 0.01  # the full force 1 cm short of the target
        spec.add_actuator(
            name=f"{a}/finger_{side}_servo",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=f"{a}/finger_{side}",
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[gain] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, -gain, -0.1 * gain * 0.05] + [0.0] * 7,
            ctrllimited=1,
            ctrlrange=[0.0, kin.finger_travel_m],
            forcelimited=1,
            forcerange=[-kin.finger_force_n, kin.finger_force_n],
        )


# The legs' own controller holds the trunk on its commanded velocity against what the arm
# does to it: a stiff velocity servo (time constant 10 ms, ours) behind the first-order filter.
BASE_SERVO_TIME_S = 0.01


def _add_base_servos(spec: mujoco.MjSpec, robot: LeggedManipulator) -> None:
    """Per planar joint (x, y, yaw) an actuator whose activation is the commanded velocity
    through a first-order filter (time constant ``response_time_s``: the response of the
    robot's locomotion), tracked by a stiff velocity servo, force = k_v (act − v). The gains
    follow from the robot's inertia, set when the controller is built (``k_v = M_ii /
    BASE_SERVO_TIME_S``), so they are placeholders here."""
    tau = robot.quadruped.response_time_s
    limits = robot.quadruped.max_velocity
    for name, limit in zip(("x", "y", "yaw"), (limits[0], limits[1], limits[2]), strict=True):
        spec.add_actuator(
            name=f"{robot.base}/{name}_velocity",
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            target=f"{robot.base}/{name}",
            dyntype=mujoco.mjtDyn.mjDYN_FILTEREXACT,
            dynprm=[tau] + [0.0] * 9,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[1.0] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, 0.0, -1.0] + [0.0] * 7,
            ctrllimited=1,
            ctrlrange=[-limit, limit] if name == "yaw" else [-max(limits[:2]), max(limits[:2])],
        )


# 002 §II-A: the left hand drives the A1 system, the right the Aliengo system.
A1_PINCHER = LeggedManipulator("a1", "pincher", UNITREE_A1, PINCHER)
ALIENGO_VIPERX = LeggedManipulator("aliengo", "viperx", UNITREE_ALIENGO, VIPERX_300)
