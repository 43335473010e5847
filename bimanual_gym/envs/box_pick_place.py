"""BoxPickPlace: 000 §IV-B.1, "a simple pick and place action of a cubic box".

"Two square areas of length 0.26 m were drawn on the table, at a distance of ~0.5 m along the
y axis. The user had to pick up the box from the right area and place it in the left one. A
small obstacle 8 cm tall was positioned in the middle between the two areas ... The obstacle was
not fixed on the table. We considered a succeeded trial if the subject puts the box in the left
area without dropping it during the motion and if it didn't hit the obstacle."

Our reading, where 000 is silent:

* "puts the box in the left area": the box, after having been lifted, rests on the table
  (height within 1 cm of resting, tilt < 10°, speed < 5 cm/s) with its centre inside the left
  area. Releasing it is not required.
* "dropping": after the lift, the box touches the table (or floor) anywhere outside the left
  area, or tips over (tilt > 45°).
* "hit the obstacle": any contact between the obstacle and the box or a robot, or the
  obstacle displaced by more than 1 cm.
* The obstacle's footprint is not given: a 6 x 6 cm block, 8 cm tall, 0.2 kg.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, vec3
from bimanual_gym.control.impedance import ImpedanceArms
from bimanual_gym.envs import box_workcell
from bimanual_gym.envs.box_workcell import AREA_SIDE_M, PALMS_FACING
from bimanual_gym.envs.contact_sensors import add_contact_sensor, contact_sensor_adr
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms

AREA_SPACING_M = 0.5  # 000 §IV-B.1, "~0.5 m along the y axis"
OBSTACLE_HEIGHT_M = 0.08  # 000 §IV-B.1
OBSTACLE_HALF_XY_M = 0.03  # our choice (000 gives only the height)
OBSTACLE_MASS_KG = 0.2  # our choice

__all__ = [
    "AREA_SIDE_M",
    "AREA_SPACING_M",
    "PALMS_FACING",
    "BoxPickPlace",
    "BoxPickPlaceConfig",
    "StepOutcome",
]


@dataclass(frozen=True)
class BoxPickPlaceConfig:
    """Layout of the task (000 §IV-B.1) and the start randomisation."""

    start_area_center: tuple[float, float] = (box_workcell.WORK_X_M, -AREA_SPACING_M / 2)
    goal_area_center: tuple[float, float] = (box_workcell.WORK_X_M, AREA_SPACING_M / 2)
    box_start_noise_m: float = 0.01  # uniform in ± this, per horizontal axis
    box_start_yaw_noise_rad: float = 0.05
    time_limit_s: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.box_start_noise_m <= (AREA_SIDE_M - box_workcell.BOX_SIDE_M) / 2:
            raise ValueError("box_start_noise_m must keep the box inside its start area")


@dataclass
class _Episode:
    lifted: bool = False
    done: bool = False
    success: bool = False
    dropped: bool = False
    obstacle_hit: bool = False
    grip: box_workcell.GripRecord = field(default_factory=lambda: box_workcell.GripRecord(()))


class BoxPickPlace(box_workcell.BoxTask):
    """Pick the box up in the right area, carry it over the obstacle, place it in the left one."""

    name = "BoxPickPlace"

    def __init__(
        self, config: BoxPickPlaceConfig | None = None, robots: ImpedanceArms | None = None
    ) -> None:
        config = config or BoxPickPlaceConfig()
        layout = ChannelLayout(
            [vec3("obstacle/pos", unit="m (world)"), vec3("goal/pos", unit="m (world)")]
        )
        super().__init__(config, robots, config.start_area_center, layout)
        self.goal_pos = np.array([*config.goal_area_center, self.box_rest_z])
        self.obstacle_start = np.array(
            [
                (self.start_pos[0] + self.goal_pos[0]) / 2,
                (self.start_pos[1] + self.goal_pos[1]) / 2,
                box_workcell.TABLE_TOP_Z + OBSTACLE_HEIGHT_M / 2,
            ]
        )
        self._episode = _Episode()

    # -- scene ------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        box_workcell.add_table_and_box(spec, self.start_pos)
        box_workcell.add_area(spec, "start_area", self.start_pos[:2], [0.6, 0.3, 0.2, 1.0])
        box_workcell.add_area(spec, "goal_area", self.goal_pos[:2], [0.2, 0.6, 0.3, 1.0])
        obstacle = spec.worldbody.add_body(name="obstacle", pos=list(self.obstacle_start))
        obstacle.add_freejoint(name="obstacle")
        obstacle.add_geom(
            name="obstacle",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[OBSTACLE_HALF_XY_M, OBSTACLE_HALF_XY_M, OBSTACLE_HEIGHT_M / 2],
            mass=OBSTACLE_MASS_KG,
            rgba=[0.75, 0.15, 0.15, 1.0],
        )
        # Native contact sensors ("found": number of contacts) for drop and obstacle checks.
        box_workcell.add_box_contact_sensors(spec)
        add_contact_sensor(spec, "obstacle_any", "obstacle", None)
        add_contact_sensor(spec, "obstacle_table", "obstacle", "table")

    def bind(self, model: mujoco.MjModel) -> None:
        super().bind(model)
        joint = model.joint("obstacle").id
        adr = model.jnt_qposadr[joint]
        self._obstacle_qpos = slice(adr, adr + 7)
        self._obstacle_any = contact_sensor_adr(model, "obstacle_any")
        self._obstacle_table = contact_sensor_adr(model, "obstacle_table")

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        grip = self.reset_box(data, rng)
        data.qpos[self._obstacle_qpos] = [*self.obstacle_start, 1.0, 0.0, 0.0, 0.0]
        self._episode = _Episode(grip=grip)

    # -- per step -----------------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate(
            (
                box_workcell.observe_box(data, self.box),
                data.qpos[self._obstacle_qpos][:3],
                self.goal_pos,
            )
        )

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: object = None
    ) -> StepOutcome:
        ep = self._episode
        box = self.watch.read(data)
        sd = data.sensordata
        obstacle_contact = sd[self._obstacle_any] > sd[self._obstacle_table]
        gx, gy = self.goal_pos[0], self.goal_pos[1]
        half_area = AREA_SIDE_M / 2
        in_goal = abs(box.x - gx) <= half_area and abs(box.y - gy) <= half_area

        if not ep.done:
            ep.lifted |= box.height_m > box_workcell.LIFT_MIN_M
            ox, oy = data.qpos[self._obstacle_qpos][:2].tolist()
            obstacle_moved = (
                math.hypot(ox - self.obstacle_start[0], oy - self.obstacle_start[1]) > 0.01
            )
            ep.obstacle_hit |= bool(obstacle_contact) or obstacle_moved
            on_ground = box.on_table or box.on_floor
            ep.dropped |= box.upright_tilt_rad > box_workcell.TIPPED_RAD or (
                ep.lifted and on_ground and not in_goal
            )
            ep.grip.update(float(data.time), box)
            placed = ep.lifted and in_goal and box.resting
            ep.success = placed and not (ep.dropped or ep.obstacle_hit)
            ep.done = ep.success or ep.dropped or ep.obstacle_hit

        failure = "dropped" if ep.dropped else "obstacle_hit" if ep.obstacle_hit else None
        terms = {
            **box_workcell.handling_terms(box),
            "place": -math.hypot(box.x - gx, box.y - gy),
            **outcome_terms(ep.success, failure),
        }
        return StepOutcome(terms, ep.success, failure)

    def metrics(self) -> dict[str, float]:
        """000's measures for this episode so far (normal force: Fig. 7, manipulation phase)."""
        ep = self._episode
        return {
            "success": float(ep.success),
            "dropped": float(ep.dropped),
            "obstacle_hit": float(ep.obstacle_hit),
            **ep.grip.metrics(),
        }
