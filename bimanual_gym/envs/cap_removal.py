"""CapRemoval: 002 §III-IV, two legged manipulators take the cap off a spray can.

"The two robots are placed approximately 1.5 meters either side of the [can], which is located
in the centre of the testing area ... the A1 system will travel forward, rotate as needed and
pick up the spray can from a flat surface and then move into an open area. Next, the Aliengo
system will approach the A1 system and then both robots will be orientated to allow the
Aliengo's robotic arm to proceed in removing the cap of the spray can."

Our reading, where 002 is silent:

* The flat surface: a 20 x 20 cm stand, its top 0.28 m above the floor, at the world origin; the
  A1 starts 1.5 m behind it facing it (+x), the Aliengo 1.5 m beyond it facing back (-x), each
  start pose drawn within ±5 cm and ±0.05 rad, the can within ±2 cm on the stand.
* The can: a 5 cm x 11 cm cylinder of 150 g (a small spray can; the Pincher lifts 250 g at
  10 cm); the cap: 4.4 cm x 3 cm, 10 g, held on by a weld that breaks when the force it carries
  exceeds ``cap_pull_off_n`` (4 N, ours: a snap-on cap comes off with a few newtons), checked
  once per operator step.
* **Success**: the cap separated from the can (the weld broken and the cap 3 cm or more from
  its seat), the can still held by the Pincher (touching both its pads, off the stand and the
  floor), nothing dropped, the robots never in contact.
* **002's final moves** (``CapRemovalConfig.final_moves``, off by default): 002 §IV goes on
  after the cap: "closing it again, thumb included, to generate a sideways velocity so the
  Aliengo moves out of the path of the A1 ... the left hand closes to move the A1 forward past
  the Aliengo, concluding the experiment" (§III ends the experiment at the cap: the default
  keeps that, so the recorded sessions and the issue's success stay as they were). With the
  option the episode goes on after the cap comes off, and **success** needs, besides the cap off
  with the can held, the A1 **past the Aliengo**, once the Aliengo has cleared its path (the
  ``sidestep`` phase below) — the A1's trunk centre ahead of the Aliengo's, along the A1's
  heading, by ``PASS_M`` (0.575 m: half of each robot's published overall length, 0.5 m and
  0.65 m, so the A1 is wholly beyond it) — with the can still held by the Pincher (off the
  stand and the floor), nothing dropped and the robots never in contact.
* **Failure**: ``dropped`` (the can or the cap touches the floor, or the can falls back on the
  stand after the lift without the Pincher holding it), ``robots_collided`` (any contact between
  a part of one robot and a part of the other).
* **Metrics** (002 §IV, Fig. 5-10): the phase durations (``approach_pick``: to the lift;
  ``carry``: the can 0.3 m clear of the stand; ``approach_cap``: the ViperX's pads both on the
  cap; ``pull``: the cap off; with the final moves ``sidestep``: the Aliengo's trunk clear of
  the A1's path, its centre ``PATH_CLEARANCE_M`` (0.405 m: half of each robot's published
  overall width, 0.3 m and 0.31 m, plus 0.1 m) or more to the side of the A1's trunk line, and
  ``pass``: the A1 past it), trigger events (engagements) and mode switches per hand, gripper
  toggles, commands issued while both hands were open (the robots' actuator commands changing:
  must be 0), and reference-versus-feedback tracking as RMS errors — each trunk's velocity in its
  own frame against the command while its hand drives it (Fig. 5, 6, 8, 10) and each end
  effector's position against the arm's target while its hand drives it (Fig. 7, 9).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, quat, scalar, vec3
from bimanual_gym.envs.contact_sensors import add_contact_sensor, contact_sensor_adr
from bimanual_gym.envs.metrics import RunningStats
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms
from bimanual_gym.interface.mocap_gloves import HandState, Mode
from bimanual_gym.robots.legged_control import LeggedManipulators

STAND_HALF_M = 0.1  # our choice: a 20 x 20 cm stand
STAND_TOP_Z_M = 0.28  # our choice: the can within the Pincher's reach from beside the stand
CAN_RADIUS_M = 0.025
CAN_HALF_HEIGHT_M = 0.055
CAN_MASS_KG = 0.15
CAP_RADIUS_M = 0.022
CAP_HALF_HEIGHT_M = 0.015
CAP_MASS_KG = 0.01
ROBOT_DISTANCE_M = 1.5  # 002 §III: "approximately 1.5 meters either side"
LIFT_M = 0.01
CLEAR_OF_STAND_M = 0.3
CAP_OFF_M = 0.03
PHASES = ("approach_pick", "carry", "approach_cap", "pull")
FINAL_PHASES = ("sidestep", "pass")  # 002 §IV's final moves (module docstring)
# Unitree's published overall sizes (length x width): A1 0.50 x 0.30 m, Aliengo 0.65 x 0.31 m.
PASS_M = 0.5 * (0.50 + 0.65)  # the A1 wholly past the Aliengo
PATH_CLEARANCE_M = 0.5 * (0.30 + 0.31) + 0.1  # the Aliengo beside the A1's path, 0.1 m spare


@dataclass(frozen=True)
class CapRemovalConfig:
    """Layout, start randomisation, the cap's pull-off force, the time limit, and whether the
    episode goes on to 002 §IV's final moves (module docstring)."""

    robot_distance_m: float = ROBOT_DISTANCE_M
    start_noise_m: float = 0.05
    start_yaw_noise_rad: float = 0.05
    can_noise_m: float = 0.02
    cap_pull_off_n: float = 4.0
    time_limit_s: float = 150.0
    final_moves: bool = False

    def __post_init__(self) -> None:
        if not 0.5 <= self.robot_distance_m <= 2.5:
            raise ValueError(f"robot_distance_m must be in [0.5, 2.5], got {self.robot_distance_m}")
        if not 0.0 <= self.can_noise_m <= STAND_HALF_M - CAN_RADIUS_M - 0.02:
            raise ValueError("can_noise_m must keep the can on the stand")
        for name in ("start_noise_m", "start_yaw_noise_rad", "cap_pull_off_n", "time_limit_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


@dataclass
class _Episode:
    lifted: bool = False
    cap_off: bool = False
    success: bool = False
    dropped: bool = False
    collided: bool = False
    phase_end: dict[str, float] = field(default_factory=dict)
    engagements: dict[str, int] = field(default_factory=lambda: {"left": 0, "right": 0})
    switches: dict[str, int] = field(default_factory=lambda: {"left": 0, "right": 0})
    toggles: dict[str, int] = field(default_factory=lambda: {"left": 0, "right": 0})
    open_commands: int = 0
    last: dict[str, HandState] = field(default_factory=dict)
    base_error: dict[str, RunningStats] = field(default_factory=dict)
    ee_error: dict[str, RunningStats] = field(default_factory=dict)


class CapRemoval:
    """Pick the can with the A1's Pincher, carry it clear, pull its cap off with the ViperX."""

    name = "CapRemoval"

    def __init__(
        self, config: CapRemovalConfig | None = None, robots: LeggedManipulators | None = None
    ) -> None:
        self.config = config or CapRemovalConfig()
        self.robots = robots if robots is not None else LeggedManipulators()
        if len(self.robots.robots) != 2:
            raise ValueError("CapRemoval takes two legged manipulators (the picker first)")
        self.picker, self.puller = self.robots.robots
        self.time_limit_s = self.config.time_limit_s
        self.phases = PHASES + (FINAL_PHASES if self.config.final_moves else ())
        self.home_hand_poses = {}  # the suit does not measure the robots' poses
        self.observation_layout = ChannelLayout(
            [
                vec3("can/pos", unit="m (world)"),
                quat("can/quat"),
                vec3("cap/pos", unit="m (world)"),
                scalar("cap/attached", 0.0, 1.0, unit="1 on the can"),
                scalar(f"{self.picker.arm}/gripper_opening", 0.0, unit="m"),
                scalar(f"{self.puller.arm}/gripper_opening", 0.0, unit="m"),
            ]
        )
        d = self.config.robot_distance_m
        self.start_poses = {self.picker.base: (-d, 0.0, 0.0), self.puller.base: (d, 0.0, math.pi)}
        self.home_joint_positions: dict[str, np.ndarray] = {}
        for robot in self.robots.robots:
            base, arm = robot.parts()
            self.home_joint_positions[base.name] = np.array(self.start_poses[base.name])
            self.home_joint_positions[arm.name] = np.array(arm.posture)
        self.controller = None  # the env's controller, handed over by the env's factory
        self._episode = _Episode()

    # -- scene --------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        # Held things must not creep out of a grip over a minute: frictional constraints ten
        # times stiffer than the normal ones (MuJoCo's impratio, for elliptic cones).
        spec.option.impratio = 10.0
        world = spec.worldbody
        world.add_camera(name="overview", pos=[0.0, -3.2, 2.2], xyaxes=[1, 0, 0, 0, 0.55, 0.83])
        world.add_geom(
            name="stand",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[STAND_HALF_M, STAND_HALF_M, STAND_TOP_Z_M / 2],
            pos=[0.0, 0.0, STAND_TOP_Z_M / 2],
            rgba=[0.6, 0.5, 0.35, 1.0],
        )
        can = world.add_body(name="can", pos=[0.0, 0.0, STAND_TOP_Z_M + CAN_HALF_HEIGHT_M])
        can.add_freejoint(name="can")
        can.add_geom(
            name="can",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[CAN_RADIUS_M, CAN_HALF_HEIGHT_M, 0.0],
            mass=CAN_MASS_KG,
            friction=[1.0, 0.02, 0.001],
            condim=4,
            rgba=[0.2, 0.35, 0.8, 1.0],
        )
        seat = CAN_HALF_HEIGHT_M + CAP_HALF_HEIGHT_M
        cap = world.add_body(name="cap", pos=[0.0, 0.0, STAND_TOP_Z_M + CAN_HALF_HEIGHT_M + seat])
        cap.add_freejoint(name="cap")
        cap.add_geom(
            name="cap",
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[CAP_RADIUS_M, CAP_HALF_HEIGHT_M, 0.0],
            mass=CAP_MASS_KG,
            friction=[1.0, 0.02, 0.001],
            condim=4,
            rgba=[0.9, 0.9, 0.9, 1.0],
        )
        # The cap sits on the can, held by the weld: their shapes never push each other.
        spec.add_exclude(bodyname1="can", bodyname2="cap")
        spec.add_equality(
            name="cap_on_can",
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_BODY,
            name1="cap",
            name2="can",
            # anchor, relpose (a zero quaternion: the relative pose the model is built in), torque
            data=[0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0],
        )
        for arm in (self.picker.arm, self.puller.arm):
            for pad in ("left", "right"):
                for prop in ("can", "cap"):
                    add_contact_sensor(spec, f"{prop}_{arm}_{pad}", prop, f"{arm}/pad_{pad}")
        for prop in ("can", "cap"):
            add_contact_sensor(spec, f"{prop}_floor", prop, "floor")
        add_contact_sensor(spec, "can_stand", "can", "stand")

    def bind(self, model: mujoco.MjModel) -> None:
        self._can_qpos = _free_qpos(model, "can")
        self._cap_qpos = _free_qpos(model, "cap")
        self._can_body = model.body("can").id
        self._cap_body = model.body("cap").id
        self._weld = model.equality("cap_on_can").id
        self._seat = CAN_HALF_HEIGHT_M + CAP_HALF_HEIGHT_M
        self._sensor = {
            name: contact_sensor_adr(model, name)
            for name in [
                f"{prop}_{arm}_{pad}"
                for arm in (self.picker.arm, self.puller.arm)
                for pad in ("left", "right")
                for prop in ("can", "cap")
            ]
            + ["can_floor", "cap_floor", "can_stand"]
        }
        # Which robot each geom belongs to (0: none), for the collision check.
        owner = np.zeros(model.ngeom, dtype=int)
        for k, robot in enumerate(self.robots.robots, start=1):
            root = model.body(robot.trunk_body).id
            for g in range(model.ngeom):
                body = model.geom_bodyid[g]
                while body not in (0, root):
                    body = model.body_parentid[body]
                if body == root:
                    owner[g] = k
        self._owner = owner
        self._fingers = {
            robot.arm: model.jnt_qposadr[[model.joint(f).id for f in robot.fingers]]
            for robot in self.robots.robots
        }
        self._base_act = {
            robot.base: np.array(
                [model.actuator(f"{robot.base}/{a}_velocity").id for a in ("x", "y", "yaw")]
            )
            for robot in self.robots.robots
        }
        self._arm_act = {
            robot.arm: np.array(
                [model.actuator(f"{robot.arm}/{j.name}_servo").id for j in robot.kinematics.joints]
            )
            for robot in self.robots.robots
        }
        self._base_qvel = {
            robot.base: model.jnt_dofadr[
                [model.joint(f"{robot.base}/{a}").id for a in ("x", "y", "yaw")]
            ]
            for robot in self.robots.robots
        }
        self._base_yaw = {
            robot.base: model.jnt_qposadr[model.joint(f"{robot.base}/yaw").id]
            for robot in self.robots.robots
        }
        self._ee = {robot.arm: model.site(f"{robot.arm}/ee").id for robot in self.robots.robots}
        self._base_xy = {
            robot.base: model.jnt_qposadr[[model.joint(f"{robot.base}/{a}").id for a in "xy"]]
            for robot in self.robots.robots
        }

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        cfg = self.config
        for robot in self.robots.robots:
            adr = model.jnt_qposadr[[model.joint(j).id for j in robot.parts()[0].joints]]
            x, y, yaw = self.start_poses[robot.base]
            noise = rng.uniform(-1.0, 1.0, 3) * [cfg.start_noise_m] * 2 + [0.0]
            data.qpos[adr] = [x + noise[0], y + noise[1], yaw]
            data.qpos[adr[2]] += rng.uniform(-1.0, 1.0) * cfg.start_yaw_noise_rad
        cx, cy = rng.uniform(-1.0, 1.0, 2) * cfg.can_noise_m
        z = STAND_TOP_Z_M + CAN_HALF_HEIGHT_M
        data.qpos[self._can_qpos] = [cx, cy, z, 1.0, 0.0, 0.0, 0.0]
        data.qpos[self._cap_qpos] = [cx, cy, z + self._seat, 1.0, 0.0, 0.0, 0.0]
        data.eq_active[self._weld] = 1
        self._episode = _Episode(
            base_error={r.base: RunningStats() for r in self.robots.robots},
            ee_error={r.arm: RunningStats() for r in self.robots.robots},
        )
        self._last_arm_ctrl: dict[str, np.ndarray] | None = None

    # -- per step -------------------------------------------------------------------------------
    def observe(self, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate(
            (
                data.qpos[self._can_qpos],
                data.qpos[self._cap_qpos][:3],
                [float(data.eq_active[self._weld])],
                [self._opening(data, self.picker.arm), self._opening(data, self.puller.arm)],
            )
        )

    def _opening(self, data: mujoco.MjData, arm: str) -> float:
        return float(data.qpos[self._fingers[arm]].sum())

    def _touching(self, data: mujoco.MjData, prop: str, arm: str) -> bool:
        sd = data.sensordata
        return all(sd[self._sensor[f"{prop}_{arm}_{pad}"]] > 0 for pad in ("left", "right"))

    def weld_force_n(self, data: mujoco.MjData) -> float:
        """The force the cap's weld carries now [N] (0 once broken). Equality rows come first
        in MuJoCo's constraint arrays (``data.ne`` of them)."""
        ne = data.ne
        if not ne:
            return 0.0
        rows = np.flatnonzero(data.efc_id[:ne] == self._weld)
        return float(np.linalg.norm(data.efc_force[rows[:3]])) if rows.size else 0.0

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: dict | None = None
    ) -> StepOutcome:
        ep, sd, t = self._episode, data.sensordata, float(data.time)
        can = data.xpos[self._can_body]
        held = self._touching(data, "can", self.picker.arm)
        on_stand = sd[self._sensor["can_stand"]] > 0
        if data.eq_active[self._weld] and self.weld_force_n(data) > self.config.cap_pull_off_n:
            data.eq_active[self._weld] = 0  # the cap comes off (module docstring)
        seat = (
            data.xpos[self._can_body] + data.xmat[self._can_body].reshape(3, 3)[:, 2] * self._seat
        )
        cap_gap = float(np.linalg.norm(data.xpos[self._cap_body] - seat))
        if not (ep.success or ep.dropped or ep.collided):
            lifted_now = can[2] > STAND_TOP_Z_M + CAN_HALF_HEIGHT_M + LIFT_M and not on_stand
            if lifted_now and not ep.lifted:
                ep.lifted = True
                ep.phase_end["approach_pick"] = t
            clear = math.hypot(can[0], can[1]) > STAND_HALF_M + CLEAR_OF_STAND_M
            if ep.lifted and clear and "carry" not in ep.phase_end:
                ep.phase_end["carry"] = t
            if "carry" in ep.phase_end and "approach_cap" not in ep.phase_end:
                if self._touching(data, "cap", self.puller.arm):
                    ep.phase_end["approach_cap"] = t
            ep.dropped = bool(
                sd[self._sensor["can_floor"]] > 0
                or sd[self._sensor["cap_floor"]] > 0
                or (ep.lifted and on_stand and not held)
            )
            ep.collided = self._robots_touch(data)
            ep.cap_off = not data.eq_active[self._weld] and cap_gap >= CAP_OFF_M
            carried = held and ep.lifted and not on_stand and not ep.dropped and not ep.collided
            if ep.cap_off and carried and "pull" not in ep.phase_end:
                ep.phase_end["pull"] = t
            if self.config.final_moves:
                self._final_moves(data, t, carried)
                ep.success = "pass" in ep.phase_end
            else:
                ep.success = "pull" in ep.phase_end
        if operator:
            self._watch_operator(data, operator)
        failure = "dropped" if ep.dropped else "robots_collided" if ep.collided else None
        terms = {
            "lift": float(ep.lifted),
            "cap_gap": min(cap_gap, 0.1),
            **outcome_terms(ep.success, failure),
        }
        return StepOutcome(terms, ep.success, failure)

    def _final_moves(self, data: mujoco.MjData, t: float, carried: bool) -> None:
        """002 §IV after the cap: the Aliengo clear of the A1's path, then the A1 past it with
        the can (module docstring)."""
        ep = self._episode
        if "pull" not in ep.phase_end:
            return
        yaw = float(data.qpos[self._base_yaw[self.picker.base]])
        gap = (
            data.qpos[self._base_xy[self.puller.base]] - data.qpos[self._base_xy[self.picker.base]]
        )
        ahead = math.cos(yaw) * gap[0] + math.sin(yaw) * gap[1]  # the Aliengo, A1's frame
        beside = -math.sin(yaw) * gap[0] + math.cos(yaw) * gap[1]
        if "sidestep" not in ep.phase_end and abs(beside) >= PATH_CLEARANCE_M:
            ep.phase_end["sidestep"] = t
        if "sidestep" in ep.phase_end and carried and -ahead >= PASS_M:
            ep.phase_end["pass"] = t

    def _robots_touch(self, data: mujoco.MjData) -> bool:
        if data.ncon == 0:
            return False
        owners = self._owner[data.contact.geom[: data.ncon]]
        return bool(
            np.any((owners[:, 0] > 0) & (owners[:, 1] > 0) & (owners[:, 0] != owners[:, 1]))
        )

    def _watch_operator(self, data: mujoco.MjData, operator: dict[str, HandState]) -> None:
        """Trigger events, mode switches, commands while both hands are open, and tracking."""
        ep = self._episode
        for hand, state in operator.items():
            before = ep.last.get(hand)  # None: the first step, every trigger released before
            was_engaged = before is not None and before.engaged
            ep.engagements[hand] += int(state.engaged and not was_engaged)
            if before is not None:
                ep.switches[hand] += int(
                    was_engaged and state.engaged and state.mode != before.mode
                )
                ep.toggles[hand] += int(state.gripper_closed != before.gripper_closed)
        arm_ctrl = {arm: data.ctrl[act].copy() for arm, act in self._arm_act.items()}
        if not any(s.engaged for s in operator.values()):
            moving_bases = any(np.any(data.ctrl[a] != 0.0) for a in self._base_act.values())
            last = self._last_arm_ctrl
            moving_arms = last is not None and any(
                np.any(arm_ctrl[arm] != last[arm]) for arm in arm_ctrl
            )
            ep.open_commands += int(moving_bases or moving_arms)
        self._last_arm_ctrl = arm_ctrl
        robots = {r.base: r for r in self.robots.robots}
        hands = ("left", "right")
        for hand, (base, robot) in zip(hands, robots.items(), strict=True):
            state = operator.get(hand)
            if state is None:
                continue
            if state.mode in (Mode.BASE_LINEAR, Mode.BASE_YAW):
                yaw = data.qpos[self._base_yaw[base]]
                v = data.qvel[self._base_qvel[base]]
                c, s = math.cos(yaw), math.sin(yaw)
                body = np.array([c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2]])
                ep.base_error[base].add(float(np.linalg.norm(body - state.base_velocity)))
            target = None if self.controller is None else self.controller.task_target[robot.arm]
            if state.mode is Mode.ARM and target is not None:
                now = self.controller.task_state(data, robot.arm)
                ep.ee_error[robot.arm].add(float(np.linalg.norm(now[:3] - target[:3])))
        ep.last = dict(operator)

    def metrics(self) -> dict[str, float]:
        ep = self._episode
        out = {
            "success": float(ep.success),
            "dropped": float(ep.dropped),
            "robots_collided": float(ep.collided),
            "cap_off": float(ep.cap_off),
            "commands_while_hands_open": float(ep.open_commands),
        }
        start = 0.0
        for phase in self.phases:
            end = ep.phase_end.get(phase)
            out[f"duration_{phase}_s"] = 0.0 if end is None else end - start
            start = start if end is None else end
        for hand in ("left", "right"):
            out[f"{hand}_engagements"] = float(ep.engagements[hand])
            out[f"{hand}_mode_switches"] = float(ep.switches[hand])
            out[f"{hand}_gripper_toggles"] = float(ep.toggles[hand])
        for base, stats in ep.base_error.items():
            out[f"{base}_velocity_error_rms"] = math.sqrt(stats.mean**2 + stats.variance)
        for arm, stats in ep.ee_error.items():
            out[f"{arm}_ee_error_rms_m"] = math.sqrt(stats.mean**2 + stats.variance)
        return out


def _free_qpos(model: mujoco.MjModel, joint: str) -> slice:
    adr = int(model.jnt_qposadr[model.joint(joint).id])
    return slice(adr, adr + 7)
