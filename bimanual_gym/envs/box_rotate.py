"""BoxRotate: 000 §IV-B.2, rotating the box 90° about the axis through the end effectors.

"The second task consisted of rotating the same box used for the first task 90° around an axis
parallel to the ground and passing through the centers of the end effectors ... The box was
positioned on the table centered with respect to the two Pandas. Subjects had to pick up the
box, rotate it through the abduction of the wrist and then position it back on the table, in
the new configuration. The trial was successfully executed if the user completed the asked
rotation of the box without touching the table."

The pads squeeze the box along world y (the line between the arms), so the axis through the
end-effector centres is parallel to world y; the rotation is measured about world y.

Our reading, where 000 is silent:

* Start: the box centred between the arms, its centre at (``box_workcell.WORK_X_M``, 0) on the
  table, with BoxPickPlace's seeded noise (± 1 cm per horizontal axis, ± 0.05 rad yaw).
* Rotation θ: the signed twist about world y of the box's rotation since the start
  (:func:`box_workcell.rotation_about_y_rad`); either direction counts, so |θ| is judged.
* "completed the asked rotation": |θ| within 90° ± 15°. "position it back on the table": the
  box, after having been lifted (centre 2 cm above resting), rests on the table (BoxPickPlace's
  resting test: height within 1 cm, any face down within 10°, slower than 5 cm/s) with
  |θ| in that band. Anywhere on the table; releasing it is not required.
* "without touching the table" (failure ``table_touch``): once lifted, any box–table contact
  while |θ| is outside 90° ± 15° and both pads hold the box (set down short of the rotation,
  a corner grazing the table while turning, or overshot). A box that rolls over on the table
  counts as lifted as soon as its centre rises 2 cm (about 11° about an edge), so rolling
  fails too.
* ``dropped``: the box touches the floor, or, once lifted, it touches the table outside the
  90° ± 15° band while not held by both pads (it slipped out, or tipped over after release).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar
from bimanual_gym.control.impedance import ImpedanceArms
from bimanual_gym.envs import box_workcell
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms

TARGET_ROTATION_RAD = math.radians(90.0)  # 000 §IV-B.2


@dataclass(frozen=True)
class BoxRotateConfig:
    """Layout of the task (000 §IV-B.2), the success band and the start randomisation."""

    box_center: tuple[float, float] = (box_workcell.WORK_X_M, 0.0)  # "centered" between the Pandas
    rotation_tolerance_rad: float = math.radians(15.0)  # our choice
    box_start_noise_m: float = 0.01  # uniform in ± this, per horizontal axis
    box_start_yaw_noise_rad: float = 0.05
    time_limit_s: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 < self.rotation_tolerance_rad < TARGET_ROTATION_RAD / 2:
            raise ValueError("rotation_tolerance_rad must lie in (0, 45°)")
        if (
            not 0.0
            <= self.box_start_noise_m
            <= (box_workcell.AREA_SIDE_M - box_workcell.BOX_SIDE_M) / 2
        ):
            raise ValueError("box_start_noise_m must keep the box within a 0.26 m area")
        if self.box_start_yaw_noise_rad < 0.0:
            raise ValueError("box_start_yaw_noise_rad must be >= 0")


@dataclass
class _Episode:
    lifted: bool = False
    done: bool = False
    success: bool = False
    dropped: bool = False
    table_touch: bool = False
    rotation_rad: float = 0.0
    max_rotation_rad: float = 0.0  # of |θ|
    grip: box_workcell.GripRecord = field(default_factory=lambda: box_workcell.GripRecord(()))


class BoxRotate(box_workcell.BoxTask):
    """Pick the centred box up, turn it 90° about the grasp axis (world y), set it down."""

    name = "BoxRotate"

    def __init__(
        self, config: BoxRotateConfig | None = None, robots: ImpedanceArms | None = None
    ) -> None:
        config = config or BoxRotateConfig()
        layout = ChannelLayout(
            [
                scalar("box/rotation_y", -math.pi, math.pi, unit="rad, about world y since start"),
                scalar("task/lifted", 0.0, 1.0, unit="1 once the box was lifted"),
            ]
        )
        super().__init__(config, robots, config.box_center, layout)
        self._episode = _Episode()

    # -- scene ------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        box_workcell.add_table_and_box(spec, self.start_pos)
        box_workcell.add_box_contact_sensors(spec)

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        self._episode = _Episode(grip=self.reset_box(data, rng))

    # -- per step -----------------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        ep = self._episode
        return np.concatenate(
            (
                box_workcell.observe_box(data, self.box),
                (self.turn_about_y_rad(data), float(ep.lifted)),
            )
        )

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: object = None
    ) -> StepOutcome:
        ep = self._episode
        box = self.watch.read(data)
        theta = self.turn_about_y_rad(data)
        off_target = abs(abs(theta) - TARGET_ROTATION_RAD)
        rotated = off_target <= self.config.rotation_tolerance_rad

        if not ep.done:
            ep.rotation_rad = theta
            ep.max_rotation_rad = max(ep.max_rotation_rad, abs(theta))
            ep.lifted |= box.height_m > box_workcell.LIFT_MIN_M
            wrong_contact = ep.lifted and box.on_table and not rotated
            ep.table_touch |= wrong_contact and box.gripped
            ep.dropped |= box.on_floor or (wrong_contact and not box.gripped)
            ep.grip.update(float(data.time), box)
            failed = ep.dropped or ep.table_touch
            ep.success = ep.lifted and rotated and box.on_table and box.resting and not failed
            ep.done = ep.success or failed

        failure = "dropped" if ep.dropped else "table_touch" if ep.table_touch else None
        terms = {
            **box_workcell.handling_terms(box),
            # Progress towards the asked rotation: 0 at 0° (and 180°), 1 at ±90°.
            "rotation": max(0.0, 1.0 - off_target / TARGET_ROTATION_RAD),
            **outcome_terms(ep.success, failure),
        }
        return StepOutcome(terms, ep.success, failure)

    def metrics(self) -> dict[str, float]:
        """000's measures for this episode so far, and the rotation reached [deg]."""
        ep = self._episode
        return {
            "success": float(ep.success),
            "dropped": float(ep.dropped),
            "table_touch": float(ep.table_touch),
            **ep.grip.metrics(),
            "rotation_deg": math.degrees(ep.rotation_rad),
            "max_rotation_deg": math.degrees(ep.max_rotation_rad),
        }
