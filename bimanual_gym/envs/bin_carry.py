"""BinCarry: 004 §V-D's experiment, "grasping and manipulating of a simple cylindrical trash bin",
as a task: DLR Justin grasps a bin between its hands, lifts it, carries it to a target area on
the table and sets it down upright.

004 names the bin and the controller (§V-D) but no task layout, bin size or mass; our reading:

* **The bin**: a plastic kitchen bin, 0.30 m across, 0.35 m tall, 1.2 kg (:data:`BIN_RADIUS_M`,
  :data:`BIN_HEIGHT_M`, :data:`BIN_MASS_KG`), modelled as a solid cylinder for contact with the
  inertia of a thin-walled open cylinder (the mass is in its wall and bottom); plastic on the
  table: sliding friction 0.5; the hands' rubber pads 1.2 (robots/justin.py).
* **The scene**: a table in front of Justin (its top 0.35 m above Justin's stand, so the bin's
  grasp height is at the operator's natural hand height: 0.3 m below the shoulders), the bin
  starting 0.45 m in front at y = -0.15 m (±1 cm, ±0.1 rad of yaw), the target area a disc of
  0.06 m radius at y = +0.15 m.
* **Success**: the bin, after having been lifted (bottom 3 cm above the table), rests on the
  table (speed < 5 cm/s) with its centre inside the target area, upright (tilt < 10°), and
  released (neither pad touches it).
* **Failures**: ``tipped`` — the bin's axis more than 45° from vertical at any time;
  ``dropped`` — after the lift, the bin touches the table outside the target area with neither
  pad on it, or falls below the table top.
* **Metrics** (``info["metrics"]``): success, duration [s] (to success, else so far), the
  internal (squeeze) force — the smaller of the two pads' normal forces, the part of the grip
  that cancels between the hands — its mean and variance while both pads touch [N], the bin's
  maximum tilt [deg], its slip in the hands [m] (the largest displacement of the bin's centre
  in the frame of the hands' midpoint, from the moment both pads touch it), and the peak
  actuator torques of the torso and of the arms [Nm] (the motors' with flexible joints).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, quat, vec3
from bimanual_gym.control.two_arm_compliance import JustinRobots
from bimanual_gym.envs.box_workcell import PALMS_FACING
from bimanual_gym.envs.contact_sensors import add_contact_sensor, contact_sensor_adr
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms
from bimanual_gym.robots.parts import PartKind

TABLE_TOP_Z = 0.35  # [m] above Justin's stand (ours, module docstring)
TABLE_HALF = (0.25, 0.55, 0.02)  # [m] half extents of the table top
TABLE_CENTER_X = 0.50
BIN_RADIUS_M = 0.15
BIN_HEIGHT_M = 0.35
BIN_MASS_KG = 1.2
BIN_WALL_FRACTION = 0.8  # of the mass in the wall, the rest in the bottom (ours)
BIN_REST_Z = TABLE_TOP_Z + BIN_HEIGHT_M / 2  # the bin's centre resting on the table
TARGET_RADIUS_M = 0.06
LIFT_MIN_M = 0.03
UPRIGHT_RAD = math.radians(10.0)
TIPPED_RAD = math.radians(45.0)
REST_SPEED_M_S = 0.05
# Where the operator grasps: this far above the bin's centre (a third of the way up from the
# centre: the bin hangs below the grasp line, like a pendulum).
GRASP_ABOVE_CENTER_M = 0.06


def bin_inertia() -> list[float]:
    """Diagonal inertia [kg m^2] of the open bin about its centre of mass: a thin wall (m_w r²
    about the axis, m_w (r²/2 + h²/12) across) and a thin bottom disc (m_b r²/2, m_b r²/4)."""
    m_w, m_b = BIN_MASS_KG * BIN_WALL_FRACTION, BIN_MASS_KG * (1.0 - BIN_WALL_FRACTION)
    r, h = BIN_RADIUS_M, BIN_HEIGHT_M
    z_b = -h / 2  # the bottom's offset from the geometric centre (the com shift is ignored)
    axial = m_w * r**2 + m_b * r**2 / 2
    across = m_w * (r**2 / 2 + h**2 / 12) + m_b * (r**2 / 4 + z_b**2)
    return [across, across, axial]


@dataclass(frozen=True)
class BinCarryConfig:
    """Layout of the task and the start randomisation (module docstring)."""

    start_xy: tuple[float, float] = (0.45, -0.15)
    target_xy: tuple[float, float] = (0.45, 0.15)
    start_noise_m: float = 0.01  # uniform in ± this, per horizontal axis
    start_yaw_noise_rad: float = 0.1
    time_limit_s: float = 25.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.start_noise_m <= 0.05:
            raise ValueError("start_noise_m must lie in [0, 0.05] m")
        if not self.time_limit_s > 0.0:
            raise ValueError("time_limit_s must be > 0")


def home_hand_poses() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Hands in front of the chest, palms facing, 0.44 m apart, 0.10 m below the shoulders,
    0.1 m above the bin's top."""
    return {
        "left": (np.array([0.40, 0.22, 0.80]), PALMS_FACING["left"]),
        "right": (np.array([0.40, -0.22, 0.80]), PALMS_FACING["right"]),
    }


@dataclass
class _Episode:
    lifted: bool = False
    done: bool = False
    success: bool = False
    failure: str | None = None
    end_time: float | None = None
    time: float = 0.0
    max_tilt: float = 0.0
    squeeze: list[float] = field(default_factory=list)
    grasp_ref: tuple[float, float, float] | None = None  # the bin in the hands' frame, at grasp
    slip: float = 0.0
    peak_torso: float = 0.0
    peak_arms: float = 0.0


class BinCarry:
    """Grasp the bin between the hands, lift it, carry it to the target, set it down upright."""

    name = "BinCarry"
    home_joint_positions = None  # the arms solved by IK for the home hand poses

    def __init__(
        self, config: BinCarryConfig | None = None, robots: JustinRobots | None = None
    ) -> None:
        self.config = config or BinCarryConfig()
        self.robots = robots if robots is not None else JustinRobots()
        self.time_limit_s = self.config.time_limit_s
        self.start_pos = np.array([*self.config.start_xy, BIN_REST_Z])
        self.target_pos = np.array([*self.config.target_xy, BIN_REST_Z])
        self.home_hand_poses = home_hand_poses()
        self.observation_layout = ChannelLayout(
            [
                vec3("bin/pos", unit="m (world)"),
                quat("bin/quat"),
                vec3("target/pos", unit="m (world, the bin's centre resting there)"),
            ]
        )
        self._episode = _Episode()

    # -- scene ------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        world = spec.worldbody
        world.add_geom(
            name="table",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(TABLE_HALF),
            pos=[TABLE_CENTER_X, 0.0, TABLE_TOP_Z - TABLE_HALF[2]],
            friction=[0.5, 0.005, 0.0001],
            rgba=[0.55, 0.42, 0.3, 1.0],
        )
        world.add_geom(
            name="target_area",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[TARGET_RADIUS_M, 0.0005, 0.0],
            pos=[*self.target_pos[:2], TABLE_TOP_Z + 0.0005],
            contype=0,
            conaffinity=0,
            rgba=[0.2, 0.6, 0.3, 1.0],
        )
        body = world.add_body(name="bin", pos=list(self.start_pos))
        body.add_freejoint(name="bin")
        body.mass, body.inertia, body.explicitinertial = BIN_MASS_KG, bin_inertia(), True
        body.ipos = [0.0, 0.0, 0.0]
        body.add_geom(
            name="bin",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[BIN_RADIUS_M, BIN_HEIGHT_M / 2, 0.0],
            friction=[0.5, 0.005, 0.0001],
            condim=4,
            rgba=[0.25, 0.45, 0.75, 1.0],
        )
        add_contact_sensor(spec, "bin_table", "bin", "table")
        add_contact_sensor(spec, "bin_floor", "bin", "floor")
        for side in ("left", "right"):
            add_contact_sensor(spec, f"bin_{side}_pad", "bin", f"{side}/pad")

    def bind(self, model: mujoco.MjModel) -> None:
        adr = model.jnt_qposadr[model.joint("bin").id]
        self._qpos = slice(adr, adr + 7)
        vadr = model.jnt_dofadr[model.joint("bin").id]
        self._qvel = slice(vadr, vadr + 6)
        self._bin_table = contact_sensor_adr(model, "bin_table")
        self._bin_floor = contact_sensor_adr(model, "bin_floor")
        self._pads = [contact_sensor_adr(model, f"bin_{s}_pad") for s in ("left", "right")]
        self._touch = [
            int(model.sensor(p.touch_sensor).adr[0])
            for p in self.robots.parts
            if p.kind is PartKind.ARM
        ]
        self._hand_sites = [
            model.site(p.ee_site).id for p in self.robots.parts if p.kind is PartKind.ARM
        ]
        dofs = {
            kind: np.array(
                [
                    model.joint(j).dofadr[0]
                    for p in self.robots.actuated_parts
                    if p.kind is kind
                    for j in p.joints
                ]
            )
            for kind in (PartKind.TORSO, PartKind.ARM)
        }
        self._torso_dofs, self._arm_dofs = dofs[PartKind.TORSO], dofs[PartKind.ARM]

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        cfg = self.config
        xy = self.start_pos[:2] + rng.uniform(-cfg.start_noise_m, cfg.start_noise_m, 2)
        yaw = rng.uniform(-cfg.start_yaw_noise_rad, cfg.start_yaw_noise_rad)
        data.qpos[self._qpos] = [*xy, BIN_REST_Z, math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        data.qvel[self._qvel] = 0.0
        self._episode = _Episode()

    # -- per step -----------------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate((data.qpos[self._qpos], self.target_pos))

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: object = None
    ) -> StepOutcome:
        ep = self._episode
        pos = data.qpos[self._qpos][:3]
        _, x, y, _ = data.qpos[self._qpos][3:].tolist()
        # The bin's axis (body z) in the world: its angle from the vertical.
        axis_z = 1.0 - 2.0 * (x * x + y * y)
        tilt = math.acos(max(-1.0, min(1.0, axis_z)))
        speed = float(np.linalg.norm(data.qvel[self._qvel][:3]))
        sd = data.sensordata
        pads = [sd[i] > 0 for i in self._pads]
        held = any(pads)
        on_table = sd[self._bin_table] > 0
        height = float(pos[2] - BIN_REST_Z)
        dist = math.hypot(pos[0] - self.target_pos[0], pos[1] - self.target_pos[1])
        in_target = dist <= TARGET_RADIUS_M

        if not ep.done:
            ep.time = float(data.time)
            ep.lifted |= height > LIFT_MIN_M
            ep.max_tilt = max(ep.max_tilt, tilt)
            self._track_grip(data, pos, pads)
            if tilt > TIPPED_RAD:
                ep.failure = "tipped"
            elif ep.lifted and (
                (on_table and not held and not in_target)
                or pos[2] < TABLE_TOP_Z
                or sd[self._bin_floor] > 0
            ):
                ep.failure = "dropped"
            placed = ep.lifted and on_table and in_target and speed < REST_SPEED_M_S
            ep.success = ep.failure is None and placed and tilt < UPRIGHT_RAD and not held
            ep.done = ep.success or ep.failure is not None
            if ep.done:
                ep.end_time = float(data.time)
        terms = {
            "tilt": -tilt,
            "carry": -dist,
            **outcome_terms(ep.success, ep.failure),
        }
        return StepOutcome(terms, ep.success, ep.failure)

    def _track_grip(self, data: mujoco.MjData, pos: np.ndarray, pads: list[bool]) -> None:
        ep = self._episode
        ep.peak_torso = max(
            ep.peak_torso, float(np.abs(data.qfrc_actuator[self._torso_dofs]).max())
        )
        ep.peak_arms = max(ep.peak_arms, float(np.abs(data.qfrc_actuator[self._arm_dofs]).max()))
        if not all(pads):
            return
        sd = data.sensordata
        ep.squeeze.append(float(min(sd[self._touch[0]], sd[self._touch[1]])))
        # The bin in the level frame of the hands' midpoint, its y along the left-to-right line
        # (plain floats: a few products per step).
        (lx, ly, lz), (rx, ry, rz) = (data.site_xpos[s].tolist() for s in self._hand_sites)
        ax, ay = rx - lx, ry - ly
        norm = max(math.hypot(ax, ay), 1e-9)
        ax, ay = ax / norm, ay / norm
        bx, by, bz = (
            pos[0] - 0.5 * (lx + rx),
            pos[1] - 0.5 * (ly + ry),
            pos[2] - 0.5 * (lz + rz),
        )
        local = (ay * bx - ax * by, ax * bx + ay * by, bz)
        if ep.grasp_ref is None:
            ep.grasp_ref = local
        g = ep.grasp_ref
        slip = math.sqrt((local[0] - g[0]) ** 2 + (local[1] - g[1]) ** 2 + (local[2] - g[2]) ** 2)
        ep.slip = max(ep.slip, slip)

    def metrics(self) -> dict[str, float]:
        """The measures of the module docstring for this episode so far."""
        ep = self._episode
        squeeze = np.array(ep.squeeze) if ep.squeeze else np.zeros(1)
        return {
            "success": float(ep.success),
            "dropped": float(ep.failure == "dropped"),
            "tipped": float(ep.failure == "tipped"),
            "duration_s": ep.end_time if ep.end_time is not None else ep.time,
            "squeeze_force_mean_n": float(squeeze.mean()),
            "squeeze_force_var_n2": float(squeeze.var()),
            "max_tilt_deg": math.degrees(ep.max_tilt),
            "slip_m": ep.slip,
            "peak_torso_torque_nm": ep.peak_torso,
            "peak_arm_torque_nm": ep.peak_arms,
        }
