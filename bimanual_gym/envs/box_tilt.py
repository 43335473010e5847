"""BoxTilt: 000 §IV-B.3, tilting the box both ways about world y and placing it back.

"The third task consisted in tilting the same box of the other tasks around an axis parallel to
the y of world frame W0 and passing through the center of the box ... The box was positioned on
the table centered with respect to the two Pandas. After picking it up, each subject had to
lift it, tilt it clockwise, tilt it counter-clockwise and place it back in the initial
position. The trial was successfully executed if the box did not fall and both tilt angles
resulted greater than 45°."

Our reading, where 000 is silent:

* Start: as BoxRotate, the box centred between the arms at (``box_workcell.WORK_X_M``, 0) with
  BoxPickPlace's seeded noise. A 0.26 m square (BoxPickPlace's area size) is drawn around the
  nominal start: the "initial position" the box goes back to.
* Tilt angle φ: the signed twist about world y of the box's rotation since the start
  (:func:`box_workcell.rotation_about_y_rad`). Counter-clockwise = positive about +y, as seen from
  +y (the left arm's side): the box's far (+x) face turns down; clockwise = negative. Both
  maxima must exceed 45°, in either order; tilts count only once the box has been lifted.
* "place it back in the initial position": after both tilts, the box rests on the table
  (BoxPickPlace's resting test: height within 1 cm, any face down within 10°, slower than
  5 cm/s) with its centre inside the start area. Releasing it is not required.
* "the box did not fall" (failure ``dropped``): the box touches the floor; or, once lifted
  (centre 2 cm above resting), it touches the table before both tilts are done, or outside the
  start area, or with its start-up face tilted more than 45° from up (tipping over: the
  any-face tilt of BoxPickPlace's test never exceeds 45° for a turn about one axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar, vec3
from bimanual_gym.control.impedance import ImpedanceArms
from bimanual_gym.envs import box_workcell
from bimanual_gym.envs.box_workcell import AREA_SIDE_M
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms

TILT_MIN_RAD = math.radians(45.0)  # 000 §IV-B.3, "both tilt angles resulted greater than 45°"


@dataclass(frozen=True)
class BoxTiltConfig:
    """Layout of the task (000 §IV-B.3) and the start randomisation."""

    box_center: tuple[float, float] = (box_workcell.WORK_X_M, 0.0)  # "centered" between the Pandas
    box_start_noise_m: float = 0.01  # uniform in ± this, per horizontal axis
    box_start_yaw_noise_rad: float = 0.05
    time_limit_s: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.box_start_noise_m <= (AREA_SIDE_M - box_workcell.BOX_SIDE_M) / 2:
            raise ValueError("box_start_noise_m must keep the box inside its start area")
        if self.box_start_yaw_noise_rad < 0.0:
            raise ValueError("box_start_yaw_noise_rad must be >= 0")


@dataclass
class _Episode:
    lifted: bool = False
    done: bool = False
    success: bool = False
    dropped: bool = False
    max_ccw_rad: float = 0.0  # largest positive tilt about +y
    max_cw_rad: float = 0.0  # largest negative tilt, as a positive number
    grip: box_workcell.GripRecord = field(default_factory=lambda: box_workcell.GripRecord(()))

    @property
    def both_tilts(self) -> bool:
        return self.max_ccw_rad > TILT_MIN_RAD and self.max_cw_rad > TILT_MIN_RAD


class BoxTilt(box_workcell.BoxTask):
    """Pick the centred box up, tilt it > 45° both ways about world y, put it back."""

    name = "BoxTilt"

    def __init__(
        self, config: BoxTiltConfig | None = None, robots: ImpedanceArms | None = None
    ) -> None:
        config = config or BoxTiltConfig()
        layout = ChannelLayout(
            [
                scalar("box/tilt_y", -math.pi, math.pi, unit="rad, about world y since start"),
                scalar("task/max_tilt_ccw", 0.0, math.pi, unit="rad, largest positive tilt"),
                scalar("task/max_tilt_cw", 0.0, math.pi, unit="rad, largest negative tilt, > 0"),
                scalar("task/lifted", 0.0, 1.0, unit="1 once the box was lifted"),
                vec3("goal/pos", unit="m (world), the start area's centre"),
            ]
        )
        super().__init__(config, robots, config.box_center, layout)
        self.goal_pos = self.start_pos.copy()  # "place it back in the initial position"
        self._episode = _Episode()

    # -- scene ------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        box_workcell.add_table_and_box(spec, self.start_pos)
        box_workcell.add_area(spec, "start_area", self.start_pos[:2], [0.2, 0.6, 0.3, 1.0])
        box_workcell.add_box_contact_sensors(spec)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self._episode = _Episode(grip=self.reset_box(data, rng))

    # -- per step -----------------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        ep = self._episode
        return np.concatenate(
            (
                box_workcell.observe_box(data, self.box),
                (self.turn_about_y_rad(data), ep.max_ccw_rad, ep.max_cw_rad, float(ep.lifted)),
                self.goal_pos,
            )
        )

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: object = None
    ) -> StepOutcome:
        ep = self._episode
        box = self.watch.read(data)
        phi = self.turn_about_y_rad(data)
        gx, gy = self.goal_pos[0], self.goal_pos[1]
        half_area = AREA_SIDE_M / 2
        in_area = abs(box.x - gx) <= half_area and abs(box.y - gy) <= half_area

        if not ep.done:
            ep.lifted |= box.height_m > box_workcell.LIFT_MIN_M
            if ep.lifted:  # tilting the box on the table is no tilt
                ep.max_ccw_rad = max(ep.max_ccw_rad, phi)
                ep.max_cw_rad = max(ep.max_cw_rad, -phi)
            fell = (
                ep.lifted
                and box.on_table
                and (
                    not ep.both_tilts
                    or not in_area
                    or box.upright_tilt_rad > box_workcell.TIPPED_RAD
                )
            )
            ep.dropped |= box.on_floor or fell
            ep.grip.update(float(data.time), box)
            ep.success = ep.both_tilts and in_area and box.on_table and box.resting
            ep.success &= not ep.dropped
            ep.done = ep.success or ep.dropped

        failure = "dropped" if ep.dropped else None
        terms = {
            **box_workcell.handling_terms(box),
            # Progress: half for each direction, full once beyond 45°.
            "tilt": 0.5 * min(1.0, ep.max_ccw_rad / TILT_MIN_RAD)
            + 0.5 * min(1.0, ep.max_cw_rad / TILT_MIN_RAD),
            "place": -math.hypot(box.x - gx, box.y - gy),
            **outcome_terms(ep.success, failure),
        }
        return StepOutcome(terms, ep.success, failure)

    def metrics(self) -> dict[str, float]:
        """000's measures for this episode so far, and the largest tilts reached [deg]."""
        ep = self._episode
        return {
            "success": float(ep.success),
            "dropped": float(ep.dropped),
            **ep.grip.metrics(),
            "max_tilt_ccw_deg": math.degrees(ep.max_ccw_rad),
            "max_tilt_cw_deg": math.degrees(ep.max_cw_rad),
        }
