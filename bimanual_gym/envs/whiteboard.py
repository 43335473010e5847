"""The whiteboard workcell of 003 (Baxter, magnetic whiteboard, eraser with F/T) and its tasks.

003 §IV-A-B: "a magnetic whiteboard attached to a plate with 7 neodymium magnets mounted on
Baxter's left wrist", "an eraser ... attached as a tool on the right arm ... aligned with the
eraser, a 6 axes force-torque sensor", "a pattern was painted on the surface of the whiteboard".

* **T1, ``WhiteboardPose-v0``**: bring the whiteboard from its start pose to the reference pose
  p_d = [0.613, −0.022, 0.201] m, o_d = [2.5, −0.5, −0.7] rad (003 §V) with the Falcon.
* **T2, ``WhiteboardWipe-v0``**: the board held at the reference pose, wipe the pattern with the
  eraser through the Omni; ink wears off where the eraser slides pressing hard enough
  (Preston's law; 003 §IV-A.2's "absolute force above 5 N to start cleaning ... below 15 N to
  avoid risk of pulling the magnetic whiteboard apart" is the operators' instruction and a
  metric, not what wipes); the board falls if its magnets let go.
* **``WhiteboardClean-v0``**: both, one operator on both devices.

Our readings, where 003 is silent (each is a config field):

* **Frames.** Baxter's torso frame is CS0 and the world origin. The board frame CSw sits at the
  centre of the board's front (wiped) face, z (B_w) its outward normal, x along the board's
  long side; the eraser frame CSe at the centre of the eraser's felt face, z (B_e) out of the
  tool (003 eq. 28: a = B_w · B_e = −1 when "the eraser point[s] towards the whiteboard").
  The left end-effector site ``left/ee`` is where the board's frame is while the magnets hold
  it, so the Falcon controls CSw; ``right/ee`` is CSe.
* **Start of T1**: a left-arm posture whose board pose is e_p(0) = 0.66 m and e_o(0) = 2.34 rad
  from the target — 003 eq. 19's normalisers, so the simulated trial starts where 003's did
  (``tests/test_whiteboard.py`` checks both to 1 %). The right arm waits parked, clear of the
  board's sweep (a board turned near the target reaches 19 cm from its centre); in T2 alone it
  starts with the eraser 18 cm off the board, facing it.
* **Magnets** (``detach_force_n`` = 32 N, calibrated on 003's F_max and drop counts): the weld
  holding the board breaks when the force it carries along the board normal exceeds it
  (:mod:`~bimanual_gym.envs.whiteboard_cell.magnets`; a change of MuJoCo state, not of the model).
* **Ink**: a wave 4 cm thick across the board, 1 cm cells, worn off by the felt in contact
  (pressure over the touching area, sliding distance;
  :mod:`~bimanual_gym.envs.whiteboard_cell.ink`). 003's wiped surface was graded by eye; ours
  counts cells. Observed: the share wiped (``ink/wiped``) and where the nearest ink still
  showing is from the eraser (``ink/nearest``, board frame) — what 003's GUI picture of the
  board shows its operator; without it a learned policy cannot tell where to go once its
  sweeps are done.
* **Force** (003 eq. 24-27): the right flange F/T after gravity compensation, the force the
  environment applies to the tool in the sensor frame: compression is F_z < 0, as in 003
  (:mod:`~bimanual_gym.envs.whiteboard_cell.tool_wrench`).
* **T1 success**: the board within ``pose_tolerance_m`` (3 cm) and ``pose_tolerance_rad``
  (0.1 rad) of the target while the Falcon's deadman is released (003: the trial ends "when
  the users think the whiteboard is placed in the reference configuration"). **T2 success**:
  ``wiped_success_pct`` (95 %) of the pattern wiped (003: "when the whiteboard is wiped
  completely"; the last cells under the eraser's rounded corners are not worth a minute).
  Failure: the board dropped. t_max = 150 s (003 §V); ``WhiteboardClean`` gets 300 s, two of
  003's trials (003 ran the tasks apart: T1 and T2 took 89 s and 92 s on average).
* **Metrics** (003 §V-A, :mod:`~bimanual_gym.envs.surface_metrics`): T1's on the board's pose,
  T2's on the eraser (pose, force, torque, alignment with the board, wiped cells); the trial
  starts at the first deadman press (003 §V-A; for an arm a robot policy drives at the autonomy
  hook, at the first step). ``WhiteboardClean`` reports both, prefixed ``pose/`` and ``wipe/``,
  each from its device's first deadman press to the episode's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, quat, scalar, vec3
from bimanual_gym.control.kinematic import KinematicConfig, KinematicPid, add_joint_servos
from bimanual_gym.envs import surface_metrics as sm
from bimanual_gym.envs.contact_sensors import contact_sensor_adr
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms
from bimanual_gym.envs.whiteboard_cell import reward
from bimanual_gym.envs.whiteboard_cell.ink import Ink
from bimanual_gym.envs.whiteboard_cell.magnets import DETACH_FORCE_N, Magnets
from bimanual_gym.envs.whiteboard_cell.scene import (
    BOARD_FACE_Z_M,
    BOARD_HALF_M,
    ERASER_STANDOFF_M,
    FLOOR_Z_M,
    LEFT_Q_START,
    LEFT_Q_TARGET,
    add_target_and_cameras,
    add_tools,
    ink_pattern,
    right_start,
)
from bimanual_gym.envs.whiteboard_cell.tool_wrench import ToolWrench
from bimanual_gym.geometry import mat_to_quat, quat_dot_angle
from bimanual_gym.robots.baxter import BAXTER, BaxterRobots

__all__ = [
    "BOARD_HALF_M",
    "DETACH_FORCE_N",
    "ERASER_STANDOFF_M",
    "BaxterArms",
    "ToolReading",
    "Whiteboard",
    "WhiteboardConfig",
    "ink_pattern",
    "right_start",
]


@dataclass(frozen=True)
class BaxterArms(BaxterRobots):
    """Baxter's arms ``sides`` (both, as 003 uses them; one alone, as 001 leads it) under 003's
    kinematic PID: the ``Robots`` of the whiteboard tasks."""

    floor_z: float = FLOOR_Z_M
    servo_config: KinematicConfig = field(default_factory=KinematicConfig)

    def build(self, spec: mujoco.MjSpec) -> None:
        add_joint_servos(spec, self.parts, self.servo_config.servo)

    def controller(
        self, model: mujoco.MjModel, config: KinematicConfig | None, period_s: float
    ) -> KinematicPid:
        return KinematicPid(model, self.parts, config, period_s)


@dataclass(frozen=True)
class WhiteboardConfig:
    """The task variant and our readings of 003 (module docstring)."""

    subtasks: tuple[str, ...] = ("pose",)  # "pose" (T1), "wipe" (T2), or both
    # 003's t_max per trial; both tasks in one episode get two trials' time (003 ran them apart).
    time_limit_s: float | None = None  # None: t_max × the number of subtasks
    detach_force_n: float = DETACH_FORCE_N
    pose_tolerance_m: float = 0.03
    pose_tolerance_rad: float = 0.1
    wiped_success_pct: float = 95.0
    # Uniform offsets [rad] of the right (eraser) arm's start joints, drawn from the episode's
    # seed. 0: 003's fixed start — every seed then starts the same state, and only the
    # operator's variability tells episodes apart; a policy at the autonomy hook, with the
    # operator resting, is evaluated over varied starts with it (e.g. 0.03, ~1.7°).
    start_jitter_rad: float = 0.0
    metrics: sm.SurfaceMetricsConfig = field(default_factory=sm.SurfaceMetricsConfig)

    def __post_init__(self) -> None:
        if self.time_limit_s is None:
            object.__setattr__(self, "time_limit_s", sm.T_MAX_S * len(self.subtasks))
        if not self.subtasks or any(t not in ("pose", "wipe") for t in self.subtasks):
            raise ValueError(
                f"subtasks must be a non-empty subset of ('pose', 'wipe'): {self.subtasks}"
            )
        for name in ("time_limit_s", "detach_force_n", "pose_tolerance_m", "pose_tolerance_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if not 0.0 < self.wiped_success_pct <= 100.0:
            raise ValueError(f"wiped_success_pct must be in (0, 100], got {self.wiped_success_pct}")
        if not (math.isfinite(self.start_jitter_rad) and self.start_jitter_rad >= 0.0):
            raise ValueError(
                f"start_jitter_rad must be finite and >= 0, got {self.start_jitter_rad}"
            )


@dataclass
class _Episode:
    attached: bool = True
    success: bool = False
    started: dict[str, bool] = field(default_factory=lambda: {"pose": False, "wipe": False})
    last_wiped_pct: float = 0.0


@dataclass(frozen=True)
class ToolReading:
    """One step's reading of both tools (003's quantities)."""

    board_pos: np.ndarray
    board_quat: np.ndarray
    eraser_pos: np.ndarray
    eraser_quat: np.ndarray
    force_n: np.ndarray  # on the eraser, F/T frame, gravity-compensated, compression F_z < 0
    torque_nm: np.ndarray
    contact: bool  # eraser touching the board
    alignment: float  # a(t) = B_w · B_e, 003 eq. 28
    magnet_force_n: float  # along the board normal, carried by the weld
    position_error_m: float  # the board's, 003 eq. 17
    orientation_error_rad: float  # the board's, 003 eq. 18
    ft_R: np.ndarray  # the F/T sensor frame's rotation in the world (3x3)


class Whiteboard:
    """003's whiteboard tasks on Baxter (module docstring); ``config.subtasks`` picks T1/T2."""

    def __init__(
        self, config: WhiteboardConfig | None = None, robots: BaxterArms | None = None
    ) -> None:
        self.config = config if config is not None else WhiteboardConfig()
        # The task is handed its robots (dm_control's way); by default 003's Baxter.
        self.robots = robots if robots is not None else BaxterArms()
        c = self.config
        self.subtasks = c.subtasks
        self.name = {("pose",): "WhiteboardPose", ("wipe",): "WhiteboardWipe"}.get(
            c.subtasks, "WhiteboardClean"
        )
        self.time_limit_s = c.time_limit_s
        self.pattern_xy, _ = ink_pattern()
        left = LEFT_Q_TARGET if c.subtasks == ("wipe",) else LEFT_Q_START
        right = right_start(c.subtasks)
        self.home_joint_positions = {"left": np.array(left), "right": np.array(right)}
        self.home_hand_poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.target_pos = np.array(c.metrics.target_pos_m)
        self.target_quat = np.array(c.metrics.target_quat_wxyz)
        self._target_pos = self.target_pos.tolist()
        self.observation_layout = ChannelLayout(
            [
                vec3("board/pos", unit="m (CS0)"),
                quat("board/quat"),
                scalar("board/attached", 0.0, 1.0, unit="1 held by the magnets"),
                scalar("board/position_error", 0.0, unit="m, 003 eq. 17"),
                scalar("board/orientation_error", 0.0, np.pi, unit="rad, 003 eq. 18"),
                vec3("eraser/force", unit="N on the tool, F/T frame, compression z < 0"),
                vec3("eraser/torque", unit="N m, F/T frame"),
                scalar("eraser/contact", 0.0, 1.0, unit="1 touching the board"),
                scalar("eraser/alignment", -1.0, 1.0, unit="a = B_w.B_e, 003 eq. 28"),
                scalar("ink/wiped", 0.0, 100.0, unit="% of the pattern"),
                # Where the ink left is, as the GUI shows it (module docstring, "Ink").
                ChannelGroup(
                    "ink/nearest",
                    ("x", "y"),
                    -np.inf,
                    np.inf,
                    unit="m, board frame: eraser centre to the nearest cell still inked, 0 if none",
                ),
            ]
        )
        self._metrics = {t: sm.SurfaceMetrics(c.metrics, pattern=None) for t in c.subtasks}
        # Arms a robot policy drives at the autonomy hook: their trial starts at the first step.
        self._policy_sides: set[str] = set()
        self._episode = _Episode()
        self._reading: tuple[float, ToolReading] | None = None
        self._ink: Ink | None = None

    # -- scene --------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        add_tools(spec, self.pattern_xy)
        add_target_and_cameras(spec, self.target_pos, self.target_quat)

    def bind(self, model: mujoco.MjModel) -> None:
        self._board_body = model.body("board").id
        joint = model.joint("board").id
        self._board_qpos = slice(model.jnt_qposadr[joint], model.jnt_qposadr[joint] + 7)
        self._magnets = Magnets(model)
        self._wrench = ToolWrench(model)
        self._ink = Ink(model, self.pattern_xy)
        self._left_hand = model.body("left/hand").id
        self._right_qpos = model.jnt_qposadr[[model.joint(f"right/{j}").id for j in BAXTER.joints]]
        self._eraser_site = model.site("right/ee").id
        # right/ee is aligned with its body (TeleopEnv checks it): the body's quaternion is the
        # eraser frame's.
        self._eraser_body = model.site_bodyid[self._eraser_site]
        self._ft_site = model.site("right/flange").id
        self._contact_adr = contact_sensor_adr(model, "eraser_board")
        # The start poses of the end effectors (what the Falcon holds at reset).
        scratch = mujoco.MjData(model)
        for side, q in self.home_joint_positions.items():
            ids = [model.joint(f"{side}/{j}").id for j in BAXTER.joints]
            scratch.qpos[model.jnt_qposadr[ids]] = q
        mujoco.mj_kinematics(model, scratch)
        for side in ("left", "right"):
            site = model.site(f"{side}/ee").id
            self.home_hand_poses[side] = (
                scratch.site_xpos[site].copy(),
                mat_to_quat(scratch.site_xmat[site].reshape(3, 3)),
            )

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        jitter = self.config.start_jitter_rad
        if jitter > 0.0:  # no draw at 0: the fixed start's episodes replay as recorded
            data.qpos[self._right_qpos] += rng.uniform(-jitter, jitter, len(self._right_qpos))
        # The board on the plate: its pose from the left hand's (forward kinematics first).
        mujoco.mj_kinematics(model, data)
        R = data.xmat[self._left_hand].reshape(3, 3)
        pos = data.xpos[self._left_hand] + R[:, 2] * BOARD_FACE_Z_M
        data.qpos[self._board_qpos] = [*pos, *mat_to_quat(R)]
        self._magnets.attach(data)
        self._ink.reset(model)
        self._episode = _Episode()
        self._reading = None
        for metrics in self._metrics.values():
            metrics.reset()

    # -- per step -----------------------------------------------------------------------------
    def read(self, data: mujoco.MjData) -> ToolReading:
        """Both tools' poses, the eraser's compensated wrench, contact, alignment, magnet load
        (computed once per simulated instant: evaluate, observe and the feedback share it)."""
        if self._reading is not None and self._reading[0] == data.time:
            return self._reading[1]
        reading = self._read(data)
        self._reading = (data.time, reading)
        return reading

    def _read(self, data: mujoco.MjData) -> ToolReading:
        board_pos = data.xpos[self._board_body].copy()
        board_quat = data.xquat[self._board_body].copy()
        force, torque, R_ft = self._wrench.read(data)
        board_R = data.xmat[self._board_body].reshape(3, 3)
        normal = board_R[:, 2]
        eraser_R = data.site_xmat[self._eraser_site].reshape(3, 3)
        return ToolReading(
            board_pos=board_pos,
            board_quat=board_quat,
            eraser_pos=data.site_xpos[self._eraser_site].copy(),
            eraser_quat=data.xquat[self._eraser_body].copy(),
            force_n=force,
            torque_nm=torque,
            contact=bool(data.sensordata[self._contact_adr] > 0),
            alignment=float(normal @ eraser_R[:, 2]),
            magnet_force_n=self._magnets.normal_force(data, normal.tolist()),
            position_error_m=math.dist(board_pos.tolist(), self._target_pos),
            orientation_error_rad=quat_dot_angle(board_quat, self.target_quat),
            ft_R=R_ft,
        )

    def observe(self, data: mujoco.MjData) -> np.ndarray:
        r = self.read(data)
        ep = self._episode
        return np.concatenate(
            (
                r.board_pos,
                r.board_quat,
                [float(ep.attached)],
                [r.position_error_m],
                [r.orientation_error_rad],
                r.force_n,
                r.torque_nm,
                [float(r.contact)],
                [r.alignment],
                [self.wiped_pct()],
                # ink/nearest: from the eraser's centre, projected on the board (board frame)
                self._ink.nearest_left(
                    (r.eraser_pos - r.board_pos) @ data.xmat[self._board_body].reshape(3, 3)[:, :2]
                ),
            )
        )

    def ink_left(self) -> np.ndarray:
        """Board-frame centres [m] of the pattern's cells not wiped yet, (n, 2)."""
        return self.pattern_xy if self._ink is None else self._ink.left()

    def wiped_pct(self) -> float:
        return 0.0 if self._ink is None else self._ink.wiped_pct

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: dict | None = None
    ) -> StepOutcome:
        c, ep = self.config, self._episode
        r = self.read(data)
        if ep.attached and r.magnet_force_n > c.detach_force_n:
            self._magnets.release(data)  # the magnets let go; the board falls
            ep.attached = False
        fz = -float(r.force_n[2])
        # Wear from the contact (pressure, felt area, sliding), not from 003's force bounds.
        self._ink.wipe(
            model,
            r.board_pos,
            data.xmat[self._board_body].reshape(3, 3),
            r.eraser_pos,
            data.site_xmat[self._eraser_site].reshape(3, 3),
            fz,
            r.contact,
        )
        engaged = {
            side: bool(getattr(state, "engaged", False)) for side, state in (operator or {}).items()
        }
        self._update_metrics(data.time, r, engaged)

        e_p, e_o = r.position_error_m, r.orientation_error_rad
        wiped = self.wiped_pct()
        placed = e_p <= c.pose_tolerance_m and e_o <= c.pose_tolerance_rad
        if self.subtasks == ("pose",):
            success = placed and not engaged.get("left", False)
        else:
            success = wiped >= c.wiped_success_pct
        failure = None if ep.attached else "board_dropped"
        success = success and failure is None
        ep.success |= success
        terms: dict[str, float] = {}
        if "pose" in self.subtasks:
            terms.update(reward.pose_terms(e_p, e_o, c.metrics.ep0_m, c.metrics.eo0_rad))
        if "wipe" in self.subtasks:
            terms.update(
                reward.wipe_terms(wiped, ep.last_wiped_pct, fz, r.contact, c.metrics.force_bounds_n)
            )
        ep.last_wiped_pct = wiped
        terms.update(outcome_terms(success, failure))
        return StepOutcome(reward_terms=terms, success=success, failure=failure)

    def _update_metrics(self, t: float, r: ToolReading, engaged: dict[str, bool]) -> None:
        ep = self._episode
        for task, metrics in self._metrics.items():
            side = "left" if task == "pose" else "right"
            ep.started[task] |= engaged.get(side, False) or side in self._policy_sides
            if not ep.started[task]:
                continue  # 003 §V-A: the trial starts at the first deadman press
            if task == "pose":
                metrics.update(t, r.board_pos, r.board_quat)
            else:
                metrics.update(
                    t,
                    r.eraser_pos,
                    r.eraser_quat,
                    force_n=r.force_n,
                    torque_nm=r.torque_nm,
                    contact=r.contact,
                    board_quat_wxyz=r.board_quat,
                    wiped=self._ink.wiped,
                )

    def policy_drives(self, sides: tuple[str, ...]) -> None:
        """A robot policy supplies these arms' references (:mod:`bimanual_gym.autonomy`): no
        operator presses their device's deadman, so their trial starts at the first step (the
        policy commands from it), where 003 §V-A starts the operator's at the first press."""
        self._policy_sides |= set(sides)

    def tool_force_world(self, data: mujoco.MjData) -> np.ndarray:
        """The environment's force on the eraser [N], world (CS0) axes: what the Omni renders."""
        r = self.read(data)
        return r.ft_R @ r.force_n

    def metrics(self) -> dict[str, float]:
        ep = self._episode
        out: dict[str, float] = {}
        for task, metrics in self._metrics.items():
            values = metrics.metrics()
            keys = sm.T1_METRIC_KEYS if task == "pose" else sm.T2_METRIC_KEYS
            prefix = "" if len(self._metrics) == 1 else f"{task}/"
            out.update({f"{prefix}{k}": values[k] for k in keys})
        out["success"] = float(ep.success)
        out["board_dropped"] = float(not ep.attached)
        return out
