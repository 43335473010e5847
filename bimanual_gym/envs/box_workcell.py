"""The bimanual workcell of 000 §IV-A (two Pandas, table, box), and what the three box tasks of
§IV-B share (the tasks of other papers build their own workcells).

Two Pandas "posed with the base frames equally oriented and aligned on the y axis at a distance
of 0.6 m"; the world frame Ψ0 midway between the bases, equally oriented (x forward, away from
the operator; y to the operator's left; z up); a table whose top is the bases' plane (z = 0).
The box: "a cubic box of ≃ 1 kg with l_box ≃ 0.22 m" (000 §IV-B.1), "the same box" in the
rotation and tilting tasks (§IV-B.2-3).

Shared by the box tasks (:class:`BoxTask`): the scene (table, box, camera, the box's contact
sensors, the areas drawn on the table), the operator's home pose, the box's start noise and
observation, one reading of the box per step (:class:`BoxWatch`: pose, tilt, speed, table/floor
contact, pad forces, grip), the resting test, the reach/grasp/lift reward terms and the
grip-force statistics (:class:`GripRecord`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, quat, vec3
from bimanual_gym.control.impedance import ImpedanceArms
from bimanual_gym.envs.contact_sensors import add_contact_sensor, contact_sensor_adr
from bimanual_gym.envs.metrics import RunningStats
from bimanual_gym.geometry import mat_to_quat
from bimanual_gym.robots.panda import PANDA
from bimanual_gym.robots.parts import ArmMount, RobotPart

ARM_SPACING_M = 0.6  # 000 §IV-A
MOUNTS = (
    ArmMount("left", PANDA, (0.0, ARM_SPACING_M / 2, 0.0)),
    ArmMount("right", PANDA, (0.0, -ARM_SPACING_M / 2, 0.0)),
)
# The two Pandas under Cartesian impedance: the robots every box task is handed by default.
PANDAS = ImpedanceArms(MOUNTS)
BOX_SIDE_M = 0.22  # 000 §IV-B.1
BOX_MASS_KG = 1.0  # 000 §IV-B.1
# Our choice: 000 does not give the box's distance from the base line. 0.38 m keeps both pads
# within the Panda's dexterous workspace at table height for every box position of the tasks.
WORK_X_M = 0.38
TABLE_TOP_Z = 0.0


@dataclass(frozen=True)
class BoxProps:
    """Ids of the box, resolved once."""

    body: int
    geom: int
    qpos: slice
    qvel: slice


def add_table_and_box(spec: mujoco.MjSpec, box_pos: np.ndarray) -> None:
    """Table (top at z = 0), the box on it at ``box_pos``, and the overview camera."""
    world = spec.worldbody
    world.add_geom(
        name="table",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5, 0.8, 0.025],
        pos=[0.35, 0.0, TABLE_TOP_Z - 0.025],
        rgba=[0.62, 0.5, 0.38, 1.0],
        friction=[0.8, 0.005, 0.0001],
    )
    for x in (-0.1, 0.8):
        for y in (-0.7, 0.7):
            world.add_geom(
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[0.03, 0.03, 0.36],
                pos=[x, y, -0.39],
                contype=0,
                conaffinity=0,
                rgba=[0.4, 0.32, 0.25, 1.0],
            )
    box = world.add_body(name="box", pos=list(box_pos))
    box.add_freejoint(name="box")
    half = BOX_SIDE_M / 2
    box.add_geom(
        name="box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[half, half, half],
        mass=BOX_MASS_KG,
        rgba=[0.85, 0.6, 0.25, 1.0],
        friction=[1.0, 0.02, 0.001],
    )
    box.add_site(name="box", group=4)
    # Seen from behind and above the operator, as the user sees the robots in 000 Fig. 5.
    world.add_camera(
        name="overview",
        pos=[-0.75, 0.0, 0.85],
        xyaxes=[0.0, -1.0, 0.0, 0.6, 0.0, 0.8],
        fovy=55.0,
    )


def bind_box(model: mujoco.MjModel) -> BoxProps:
    body = model.body("box").id
    joint = model.joint("box").id
    qadr, vadr = model.jnt_qposadr[joint], model.jnt_dofadr[joint]
    return BoxProps(body, model.geom("box").id, slice(qadr, qadr + 7), slice(vadr, vadr + 6))


# -- what the box tasks judge from ------------------------------------------------------------
# Our readings of 000 §IV-B where it gives no numbers; each task's docstring says how it uses them.
AREA_SIDE_M = 0.26  # 000 §IV-B.1, the side of the square areas drawn on the table
BOX_REST_Z = TABLE_TOP_Z + BOX_SIDE_M / 2  # box centre height resting on any face
LIFT_MIN_M = 0.02  # the box counts as lifted once 2 cm above its resting height
CONTACT_FORCE_MIN_N = 0.5  # a pad is "in contact" above this normal force
TIPPED_RAD = math.radians(45.0)  # beyond this tilt the box has fallen over
PLACED_TILT_RAD = math.radians(10.0)  # resting: tilt from the nearest face-down pose below this
RESTING_HEIGHT_TOL_M = 0.01  # resting: centre within 1 cm of the resting height
RESTING_SPEED_M_S = 0.05  # resting: centre slower than 5 cm/s
BOX_CONTACT_SENSORS = ("box_table", "box_floor")


def _palms_facing_quats() -> dict[str, np.ndarray]:
    """Hand frames with palms facing each other, fingers forward (x along fingers, z palm)."""
    left = np.column_stack(([1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]))  # palm normal -y
    right = np.column_stack(([1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]))  # palm normal +y
    return {"left": mat_to_quat(left), "right": mat_to_quat(right)}


PALMS_FACING = _palms_facing_quats()


def home_hand_poses() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Hands in front of the operator, palms facing, 0.3 m apart, 0.3 m above the table
    (above the 8 cm obstacle of 000 §IV-B.1 and the box top)."""
    return {
        "left": (np.array([0.35, 0.15, 0.30]), PALMS_FACING["left"]),
        "right": (np.array([0.35, -0.15, 0.30]), PALMS_FACING["right"]),
    }


def add_box_contact_sensors(spec: mujoco.MjSpec) -> None:
    """The box's contacts with the table and the floor (``BOX_CONTACT_SENSORS``)."""
    for name, other in zip(BOX_CONTACT_SENSORS, ("table", "floor"), strict=True):
        add_contact_sensor(spec, name, "box", other)


def place_box(
    data: mujoco.MjData,
    box: BoxProps,
    pos: np.ndarray,
    rng: np.random.Generator,
    noise_m: float,
    yaw_noise_rad: float,
) -> None:
    """Put the box at rest at ``pos`` plus uniform noise in ± ``noise_m`` per horizontal axis,
    turned about z by a uniform angle in ± ``yaw_noise_rad`` (the env's seeded ``rng``)."""
    offset = rng.uniform(-noise_m, noise_m, size=2)
    yaw = rng.uniform(-yaw_noise_rad, yaw_noise_rad)
    qpos = data.qpos[box.qpos]
    qpos[:3] = pos + np.array([offset[0], offset[1], 0.0])
    qpos[3:] = [np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)]


def add_area(spec: mujoco.MjSpec, name: str, xy: np.ndarray, rgba: list[float]) -> None:
    """A square area of side ``AREA_SIDE_M`` drawn on the table (visual only: no contact)."""
    spec.worldbody.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[AREA_SIDE_M / 2, AREA_SIDE_M / 2, 0.0005],
        pos=[xy[0], xy[1], TABLE_TOP_Z + 0.0005],
        contype=0,
        conaffinity=0,
        rgba=rgba,
    )


class BoxTask:
    """What the three box tasks share (a task of the :class:`~bimanual_gym.envs.teleop_env.Task`
    protocol; the subclass adds its scene, observation, evaluation and metrics): its config
    (``time_limit_s``, ``box_start_noise_m``, ``box_start_yaw_noise_rad``), its robots (by default
    000's two Pandas: the task is handed its robots, dm_control's way), the box starting at rest at
    ``box_xy``, the operator's home hand poses, the box's observation followed by the task's
    ``layout``, the box watched every step, and its start orientation (for the rotation about
    world y the rotation and tilting tasks measure)."""

    home_joint_positions = None  # solved by IK for the home hand poses

    def __init__(
        self,
        config: Any,
        robots: ImpedanceArms | None,
        box_xy: tuple[float, float],
        layout: ChannelLayout,
    ) -> None:
        self.config = config
        self.robots = robots if robots is not None else PANDAS
        self.time_limit_s = config.time_limit_s
        self.box_rest_z = BOX_REST_Z
        self.start_pos = np.array([*box_xy, BOX_REST_Z])
        self.home_hand_poses = home_hand_poses()
        self.observation_layout = box_observation_layout() + layout
        self._start_quat = np.array([1.0, 0.0, 0.0, 0.0])

    def bind(self, model: mujoco.MjModel) -> None:
        self.watch = BoxWatch(model, self.robots.parts)
        self.box = self.watch.box

    def reset_box(self, data: mujoco.MjData, rng: np.random.Generator) -> GripRecord:
        """Place the box (:func:`place_box`, the config's noise), remember its orientation, and
        return a fresh grip record for the episode."""
        cfg = self.config
        place_box(
            data, self.box, self.start_pos, rng, cfg.box_start_noise_m, cfg.box_start_yaw_noise_rad
        )
        self._start_quat = data.qpos[self.box.qpos][3:].copy()
        return GripRecord(self.watch.sides)

    def turn_about_y_rad(self, data: mujoco.MjData) -> float:
        """The box's signed rotation about world y since the start [rad]
        (:func:`rotation_about_y_rad`): 000's θ (rotation task) and φ (tilting task)."""
        return rotation_about_y_rad(data.xquat[self.box.body], self._start_quat)


def box_observation_layout() -> ChannelLayout:
    """The box's free-joint state, as :func:`observe_box` returns it."""
    return ChannelLayout(
        [
            vec3("box/pos", unit="m (world)"),
            quat("box/quat"),
            vec3("box/linvel", unit="m/s (world)"),
            vec3("box/angvel", unit="rad/s (box frame)"),
        ]
    )


def observe_box(data: mujoco.MjData, box: BoxProps) -> np.ndarray:
    return np.concatenate((data.qpos[box.qpos], data.qvel[box.qvel]))


def rotation_about_y_rad(quat_wxyz: np.ndarray, start_quat_wxyz: np.ndarray) -> float:
    """Signed angle [rad], in (-π, π], of the rotation from ``start`` to ``quat`` about world y.

    The twist about y of ``q ⊗ q_start⁻¹`` (the world-frame rotation since the start) in its
    swing-twist decomposition: 2 atan2(q_y, q_w). Positive is right-handed about +y (the box's
    +x face turns down), counter-clockwise seen from +y (the left arm's side).
    """
    qw, qx, qy, qz = quat_wxyz.tolist()
    sw, sx, sy, sz = start_quat_wxyz.tolist()
    w = qw * sw + qx * sx + qy * sy + qz * sz
    y = -qw * sy + qx * sz + qy * sw - qz * sx
    angle = 2.0 * math.atan2(y, w)
    if angle > math.pi:
        return angle - 2.0 * math.pi
    if angle <= -math.pi:
        return angle + 2.0 * math.pi
    return angle


@dataclass(frozen=True)
class BoxReading:
    """The box as the tasks judge it, at one instant."""

    x: float  # centre [m], world
    y: float
    z: float
    height_m: float  # centre above its resting height
    tilt_rad: float  # from the nearest face-down pose: world z to the box axis closest to it
    # Of the face that was up at the start (place_box starts every box with a pure yaw, so it
    # is the box's z axis) from world z: beyond TIPPED_RAD the box has fallen over.
    upright_tilt_rad: float
    speed_m_s: float  # of the centre
    on_table: bool
    on_floor: bool
    pad_forces_n: tuple[float, ...]  # pad normal forces, in the arms' order
    gripped: bool  # every pad above CONTACT_FORCE_MIN_N
    pad_distance_m: float  # sum over pads of the distance to the middle of its box face

    @property
    def resting(self) -> bool:
        """At rest on a face at table height: within 1 cm, tilt < 10°, slower than 5 cm/s."""
        return (
            abs(self.height_m) < RESTING_HEIGHT_TOL_M
            and self.tilt_rad < PLACED_TILT_RAD
            and self.speed_m_s < RESTING_SPEED_M_S
        )


class BoxWatch:
    """Reads the box, its table/floor contacts and the pads' grip; ids resolved once.

    Needs the scene of :func:`add_table_and_box` and :func:`add_box_contact_sensors`.
    """

    def __init__(self, model: mujoco.MjModel, arms: tuple[RobotPart, ...]) -> None:
        self.box = bind_box(model)
        self.sides = tuple(p.name for p in arms)
        self._table, self._floor = (contact_sensor_adr(model, n) for n in BOX_CONTACT_SENSORS)
        missing = [p.name for p in arms if p.touch_sensor is None]
        if missing:
            raise ValueError(f"the box tasks read pad touch sensors; arms without one: {missing}")
        self._touch = tuple(int(model.sensor(p.touch_sensor).adr[0]) for p in arms)
        self._pad_site = tuple(model.site(p.ee_site).id for p in arms)
        # The left pad grasps the box's +y face, the right pad its -y face.
        self._grasp_sign = tuple(1.0 if p.name == "left" else -1.0 for p in arms)

    def read(self, data: mujoco.MjData) -> BoxReading:
        x, y, z = data.xpos[self.box.body].tolist()
        R = data.xmat[self.box.body]
        tilt = math.acos(min(1.0, max(abs(R[6]), abs(R[7]), abs(R[8]))))
        vx, vy, vz = data.qvel[self.box.qvel][:3].tolist()
        sd = data.sensordata
        forces = [float(sd[adr]) for adr in self._touch]
        half_box = BOX_SIDE_M / 2
        distance = 0.0
        for site, sign in zip(self._pad_site, self._grasp_sign, strict=True):
            px, py, pz = data.site_xpos[site].tolist()
            distance += math.sqrt((px - x) ** 2 + (py - y - sign * half_box) ** 2 + (pz - z) ** 2)
        return BoxReading(
            x=x,
            y=y,
            z=z,
            height_m=z - BOX_REST_Z,
            tilt_rad=tilt,
            upright_tilt_rad=math.acos(max(-1.0, min(1.0, float(R[8])))),
            speed_m_s=math.sqrt(vx * vx + vy * vy + vz * vz),
            on_table=bool(sd[self._table] > 0.0),
            on_floor=bool(sd[self._floor] > 0.0),
            pad_forces_n=tuple(forces),
            gripped=min(forces) > CONTACT_FORCE_MIN_N,
            pad_distance_m=distance,
        )


def handling_terms(reading: BoxReading) -> dict[str, float]:
    """The reward terms every box task shares: reach the box faces, grip, lift (15 cm full)."""
    return {
        "reach": 0.1 * -reading.pad_distance_m,
        "grasp": 0.1 * float(reading.gripped),
        "lift": 0.5 * min(1.0, max(0.0, reading.height_m / 0.15)),
    }


class GripRecord:
    """Per-episode duration, time both pads hold the box, and each pad's normal force mean and
    variance over that time (000 Fig. 7: the forces "during the manipulation phase")."""

    def __init__(self, sides: tuple[str, ...]) -> None:
        self.duration_s = 0.0
        self.contact_time_s = 0.0
        self._last_time_s = 0.0
        self.forces = {side: RunningStats() for side in sides}

    def update(self, time_s: float, reading: BoxReading) -> None:
        """Account the step ending at ``time_s`` [s] (call while the episode is undecided)."""
        self.duration_s = time_s
        if reading.gripped:
            self.contact_time_s += time_s - self._last_time_s
            for stats, f in zip(self.forces.values(), reading.pad_forces_n, strict=True):
                stats.add(f)
        self._last_time_s = time_s

    def metrics(self) -> dict[str, float]:
        out = {"duration_s": self.duration_s, "contact_time_s": self.contact_time_s}
        for side, stats in self.forces.items():
            out[f"{side}/normal_force_mean"] = stats.mean
            out[f"{side}/normal_force_var"] = stats.variance
        return out
