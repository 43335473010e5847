"""The whiteboard workcell of 003 (Baxter, magnetic whiteboard, eraser with F/T) and its tasks.

003 §IV-A-B: "a magnetic whiteboard attached to a plate with 7 neodymium magnets mounted on
Baxter's left wrist", "an eraser ... attached as a tool on the right arm ... aligned with the
eraser, a 6 axes force-torque sensor", "a pattern was painted on the surface of the whiteboard".

* **T1, ``WhiteboardPose-v0``**: bring the whiteboard from its start pose to the reference pose
  p_d = [0.613, −0.022, 0.201] m, o_d = [2.5, −0.5, −0.7] rad (003 §V) with the Falcon.
* **T2, ``WhiteboardWipe-v0``**: the board held at the reference pose, wipe the pattern with the
  eraser through the Omni; ink goes where the eraser passes pressing with 5 to 15 N (003 §IV-A.2:
  "absolute force above 5 N to start cleaning ... below 15 N to avoid risk of pulling the
  magnetic whiteboard apart"); the board falls if its magnets let go.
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
* **Magnets** (``detach_force_n`` = 32 N): the weld holding the board breaks when the force it
  carries along the board normal (push or pull) exceeds it. 003 gives no figure but two
  outcomes that pin one: without assistance F_max = 29.09 ± 9.61 N and 7 of 21 subjects dropped
  the board, with it F_max = 16.91 ± 9.12 N and 1 of 21. If F_max is normal, the threshold
  exceeded by a third of the first group is 29.09 + 0.43·9.61 = 33.2 N, by 1/21 of the second
  16.91 + 1.67·9.12 = 32.1 N: both give ≈ 32 N. Checked once per operator step (20 ms).
* **Ink**: a wave 4 cm thick across the board (a cell grid of 1 cm, :func:`ink_pattern`). A cell
  is wiped when, at a step, it lies under the eraser face (within 1 mm of the face plane, so a
  tilted eraser wipes only the strip it touches) and the axial force is within the bounds.
  003's wiped surface was graded by eye; ours counts cells.
* **Force** (003 eq. 24-27): the right flange F/T after gravity compensation (the static weight
  of hand and eraser removed), as the force the environment applies to the tool in the sensor
  frame: compression is F_z < 0, as in 003.
* **T1 success**: the board within ``pose_tolerance_m`` (3 cm) and ``pose_tolerance_rad``
  (0.1 rad) of the target while the Falcon's deadman is released (003: the trial ends "when
  the users think the whiteboard is placed in the reference configuration"). **T2 success**:
  ``wiped_success_pct`` (95 %) of the pattern wiped (003: "when the whiteboard is wiped
  completely"; the last cells under the eraser's rounded corners are not worth a minute).
  Failure: the board dropped. t_max = 150 s (003 §V); ``WhiteboardClean`` gets 300 s, two of
  003's trials (003 ran the tasks apart: T1 and T2 took 89 s and 92 s on average).
* **Metrics** (003 §V-A, :mod:`~bimanual_gym.envs.surface_metrics`): T1's on the board's pose,
  T2's on the eraser (pose, force, torque, alignment with the board, wiped cells); the trial
  starts at the first deadman press (003 §V-A). ``WhiteboardClean`` reports both, prefixed
  ``pose/`` and ``wipe/``, each from its device's first deadman press to the episode's end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, quat, scalar, vec3
from bimanual_gym.control.kinematic import KinematicConfig, KinematicPid, add_joint_servos
from bimanual_gym.envs import surface_metrics as sm
from bimanual_gym.envs.contact_sensors import add_contact_sensor, contact_sensor_adr
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms
from bimanual_gym.geometry import mat_to_quat, quat_to_mat
from bimanual_gym.robots.baxter import BAXTER, baxter_parts, baxter_spec
from bimanual_gym.robots.parts import RobotPart

# --- the workcell ------------------------------------------------------------------------------
BOARD_HALF_M = (0.15, 0.11)  # a 30 x 22 cm board (003 does not give its size)
BOARD_THICKNESS_M = 0.008
BOARD_MASS_KG = 0.4
PLATE_HALF_M = (0.045, 0.045, 0.005)  # the magnet plate on the left hand, 1 cm thick
BOARD_FACE_Z_M = 2 * PLATE_HALF_M[2] + BOARD_THICKNESS_M  # CSw in the left hand frame
FT_BODY = (0.035, 0.015)  # F/T sensor housing on the right hand: radius, half length [m]
ERASER_HALF_M = (0.06, 0.025, 0.0175)  # felt face 12 x 5 cm
ERASER_FACE_Z_M = 2 * FT_BODY[1] + 2 * ERASER_HALF_M[2]  # CSe in the right hand frame
ERASER_MASS_KG = 0.15
FT_BODY_MASS_KG = 0.2
CELL_M = 0.01
WIPE_GAP_M = 0.001
DETACH_FORCE_N = 32.0
_EQUALITY = mujoco.mjtConstraint.mjCNSTR_EQUALITY
# Baxter's pedestal: the floor is 0.93 m below the torso frame (baxter.xml).
FLOOR_Z_M = -0.93

# Start postures [rad] (s0 s1 e0 e1 w0 w1 w2), found offline by IK and checked in the tests:
# the board at e_p(0) = 0.66 m, e_o(0) = 2.34 rad from the T1 target (near Rethink's neutral);
# the board at the target (T2); the eraser 18 cm off the board centre, facing it, e0 = 1.0 rad
# held (003 §IV-C.2 freezes Baxter's e0; 1.0 rad keeps the whole board within reach).
LEFT_Q_START = (-0.2985, -0.6625, -0.1711, 0.6868, 0.0039, 1.191, 0.2087)
LEFT_Q_TARGET = (-0.426725, -0.768932, -0.75039, 1.744057, -0.421179, 0.731091, -2.158723)
RIGHT_Q_HOME = (-0.025007, 0.693867, 1.0, 0.833786, 0.565207, 1.865996, -0.0688)
# Where the right arm waits while the board is being placed (T1, Clean): swung 0.8 rad out on
# s0, clear of the board's sweep (e0 the same: it is the joint the Omni map holds).
RIGHT_Q_PARK = (-0.825007, *RIGHT_Q_HOME[1:])


def right_start(subtasks: tuple[str, ...]) -> tuple[float, ...]:
    """The right arm's start: facing the board for T2 alone, parked when the board moves."""
    return RIGHT_Q_PARK if "pose" in subtasks else RIGHT_Q_HOME


ERASER_STANDOFF_M = 0.18


def ink_pattern() -> tuple[np.ndarray, np.ndarray]:
    """The painted pattern: (cell centres in the board frame [m], (n, 2); the full grid's
    mask (nx, ny)). A sine wave of amplitude 5 cm and one period across the board, 4 cm thick."""
    hx, hy = BOARD_HALF_M
    xs = np.arange(-hx + CELL_M / 2, hx, CELL_M)
    ys = np.arange(-hy + CELL_M / 2, hy, CELL_M)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    span = 2 * (hx - 0.02)
    wave = 0.05 * np.sin(2 * np.pi * (gx + hx - 0.02) / span)
    mask = (np.abs(gy - wave) <= 0.02) & (np.abs(gx) <= hx - 0.02)
    return np.column_stack([gx[mask], gy[mask]]), mask


@dataclass(frozen=True)
class BaxterArms:
    """Baxter's arms ``sides`` (both, as 003 uses them; one alone, as 001 leads it) under 003's
    kinematic PID: the ``Robots`` of the whiteboard tasks."""

    arm = BAXTER
    sides: tuple[str, ...] = ("left", "right")
    floor_z: float = FLOOR_Z_M
    servo_config: KinematicConfig = field(default_factory=KinematicConfig)

    @property
    def parts(self) -> tuple[RobotPart, ...]:
        return baxter_parts(self.sides)

    def new_spec(self) -> mujoco.MjSpec:
        return baxter_spec()

    def build(self, spec: mujoco.MjSpec) -> None:
        add_joint_servos(spec, self.parts, self.servo_config.servo)

    def controller(
        self, model: mujoco.MjModel, config: KinematicConfig | None, period_s: float
    ) -> KinematicPid:
        return KinematicPid(model, self.parts, config, period_s)


def add_tools(spec: mujoco.MjSpec, pattern_xy: np.ndarray) -> None:
    """Magnet plate + whiteboard (free body welded to the plate, with its ink) and eraser."""
    hand = spec.body("left/hand")
    hand.add_geom(
        name="left/plate",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(PLATE_HALF_M),
        pos=[0.0, 0.0, PLATE_HALF_M[2]],
        rgba=[0.5, 0.5, 0.55, 1.0],
        mass=0.3,
    )
    spec.site("left/ee").pos = [0.0, 0.0, BOARD_FACE_Z_M]
    # gravcomp: Baxter's controller is told its payload (the board, like the eraser, is in its
    # gravity model); switched off when the magnets let go, so a dropped board falls.
    board = spec.worldbody.add_body(name="board", pos=[0.0, 0.0, 1.0], gravcomp=1.0)
    board.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    board.add_freejoint(name="board")
    hx, hy = BOARD_HALF_M
    board.add_geom(
        name="board",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, BOARD_THICKNESS_M / 2],
        pos=[0.0, 0.0, -BOARD_THICKNESS_M / 2],
        rgba=[0.95, 0.95, 0.95, 1.0],
        mass=BOARD_MASS_KG,
        friction=[0.3, 0.005, 0.0001],
    )
    board.add_site(name="board", group=4)
    for k, (x, y) in enumerate(pattern_xy):
        board.add_geom(
            name=f"ink{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[CELL_M / 2, CELL_M / 2, 0.0002],
            pos=[float(x), float(y), 0.0002],
            contype=0,
            conaffinity=0,
            mass=0.0,
            group=1,
            rgba=[0.1, 0.2, 0.7, 1.0],
        )
    spec.add_exclude(bodyname1="board", bodyname2="left/hand")
    weld = spec.add_equality(
        name="magnets",
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1="board",
        name2="left/hand",
        solref=[0.004, 1.0],
    )
    # data: anchor (3), relpose = body2's pose in body1's frame (pos 3, quat 4), torquescale.
    weld.data = [0.0, 0.0, 0.0, 0.0, 0.0, -BOARD_FACE_Z_M, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]

    rhand = spec.body("right/hand")
    tool = rhand.add_body(name="right/eraser", pos=[0.0, 0.0, 0.0], gravcomp=1.0)
    tool.add_geom(
        name="right/ft_housing",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[FT_BODY[0], FT_BODY[1]],
        pos=[0.0, 0.0, FT_BODY[1]],
        rgba=[0.3, 0.3, 0.3, 1.0],
        mass=FT_BODY_MASS_KG,
    )
    ex, ey, ez = ERASER_HALF_M
    tool.add_geom(
        name="right/eraser",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[ex, ey, ez],
        pos=[0.0, 0.0, 2 * FT_BODY[1] + ez],
        rgba=[0.15, 0.15, 0.15, 1.0],
        mass=ERASER_MASS_KG,
        friction=[0.4, 0.005, 0.0001],
        # Felt: a softer contact than the default (≈ 5 mm of compression at 15 N).
        solref=[0.01, 1.0],
    )
    spec.site("right/ee").pos = [0.0, 0.0, ERASER_FACE_Z_M]
    add_contact_sensor(spec, "eraser_board", "right/eraser", "board")
    # 003 §IV-D: "Baxter's right hand camera ... facing longitudinally with the eraser", beside
    # it and looking along the eraser's axis (a camera looks along its -z).
    rhand.add_camera(
        name="right/hand_camera", pos=[0.0, 0.07, -0.06], xyaxes=[1, 0, 0, 0, -1, 0], fovy=70.0
    )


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


@dataclass
class _Episode:
    attached: bool = True
    success: bool = False
    started: dict[str, bool] = field(default_factory=lambda: {"pose": False, "wipe": False})
    wiped_cells: np.ndarray | None = None
    wiped_pct: float = 0.0  # of wiped_cells, updated with it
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
            ]
        )
        self._metrics = {t: sm.SurfaceMetrics(c.metrics, pattern=None) for t in c.subtasks}
        self._episode = _Episode()
        self._reading: tuple[float, ToolReading] | None = None

    # -- scene --------------------------------------------------------------------------------
    def build(self, spec: mujoco.MjSpec) -> None:
        add_tools(spec, self.pattern_xy)
        world = spec.worldbody
        # The reference pose as a ghost outline (003 §IV-D: "a virtual model of the whiteboard
        # was placed in the target configuration, as a visual aid"); an outline, so it never
        # hides the board's face.
        hx, hy = BOARD_HALF_M
        R = quat_to_mat(self.target_quat)
        for k, (cx, cy, sx, sy) in enumerate(
            ((0, hy, hx, 0.003), (0, -hy, hx, 0.003), (hx, 0, 0.003, hy), (-hx, 0, 0.003, hy))
        ):
            world.add_geom(
                name=f"target_board{k}",
                type=mujoco.mjtGeom.mjGEOM_BOX,
                size=[sx, sy, 0.002],
                pos=list(self.target_pos + R @ np.array([cx, cy, 0.0])),
                quat=list(self.target_quat),
                contype=0,
                conaffinity=0,
                group=2,
                rgba=[0.2, 0.8, 0.3, 0.6],
            )
        world.add_camera(
            name="overview", pos=[2.0, 0.0, 0.9], xyaxes=[0.0, 1.0, 0.0, -0.35, 0.0, 0.94]
        )
        world.add_camera(  # 003 §IV-D: Baxter's front (chest) camera
            name="front", pos=[0.25, 0.0, 0.55], xyaxes=[0.0, -1.0, 0.0, 0.6, 0.0, 0.8]
        )

    def bind(self, model: mujoco.MjModel) -> None:
        self._board_body = model.body("board").id
        joint = model.joint("board").id
        self._board_qpos = slice(model.jnt_qposadr[joint], model.jnt_qposadr[joint] + 7)
        self._weld = model.equality("magnets").id
        self._left_hand = model.body("left/hand").id
        self._right_hand = model.body("right/hand").id
        self._eraser_site = model.site("right/ee").id
        self._ft_site = model.site("right/flange").id
        self._contact_adr = contact_sensor_adr(model, "eraser_board")
        self._ink_geoms = np.array([model.geom(f"ink{k}").id for k in range(len(self.pattern_xy))])
        self._ink_rgba = model.geom_rgba[self._ink_geoms].copy()
        f = model.sensor("right/ft_force")
        t = model.sensor("right/ft_torque")
        self._ft = (slice(f.adr[0], f.adr[0] + 3), slice(t.adr[0], t.adr[0] + 3))
        # Gravity compensation of the right F/T: the weight of what hangs past the sensor (hand
        # and tool) and where its centre of mass sits in the sensor frame (rigid: constant).
        scratch = mujoco.MjData(model)
        mujoco.mj_forward(model, scratch)
        self._tool_mass = float(model.body_subtreemass[self._right_hand])
        R = scratch.site_xmat[self._ft_site].reshape(3, 3)
        self._tool_com = R.T @ (
            scratch.subtree_com[self._right_hand] - scratch.site_xpos[self._ft_site]
        )
        self._gravity = model.opt.gravity.copy()
        self._cells3 = np.column_stack([self.pattern_xy, np.zeros(len(self.pattern_xy))])
        # The start poses of the end effectors (what the Falcon holds at reset).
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
        # The board on the plate: its pose from the left hand's (forward kinematics first).
        mujoco.mj_kinematics(model, data)
        R = data.xmat[self._left_hand].reshape(3, 3)
        pos = data.xpos[self._left_hand] + R[:, 2] * BOARD_FACE_Z_M
        data.qpos[self._board_qpos] = [*pos, *mat_to_quat(R)]
        data.eq_active[self._weld] = 1
        model.body_gravcomp[self._board_body] = 1.0
        model.geom_rgba[self._ink_geoms] = self._ink_rgba
        self._episode = _Episode(wiped_cells=np.zeros(len(self.pattern_xy), dtype=bool))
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
        eraser_pos = data.site_xpos[self._eraser_site].copy()
        eraser_R = data.site_xmat[self._eraser_site].reshape(3, 3)
        R_ft = data.site_xmat[self._ft_site].reshape(3, 3)
        # MuJoCo's force/torque sensors give what the wrist exerts on hand + tool (sensor
        # frame); at rest that is the weight held up, −m g. The environment's force on the tool
        # is the rest of it, with the sign flipped: F_ext = −(F − F_rest).
        hold = -self._tool_mass * (R_ft.T @ self._gravity)
        force = -(data.sensordata[self._ft[0]] - hold)
        c = self._tool_com  # c x hold, written out (np.cross costs 30x more here)
        lever = [
            c[1] * hold[2] - c[2] * hold[1],
            c[2] * hold[0] - c[0] * hold[2],
            c[0] * hold[1] - c[1] * hold[0],
        ]
        torque = -(data.sensordata[self._ft[1]] - lever)
        board_R = data.xmat[self._board_body].reshape(3, 3)
        alignment = float(board_R[:, 2] @ eraser_R[:, 2])
        return ToolReading(
            board_pos=board_pos,
            board_quat=board_quat,
            eraser_pos=eraser_pos,
            eraser_quat=mat_to_quat(eraser_R),
            force_n=force,
            torque_nm=torque,
            contact=bool(data.sensordata[self._contact_adr] > 0),
            alignment=alignment,
            magnet_force_n=self._magnet_force(data, board_R[:, 2]),
            position_error_m=math.dist(board_pos, self.target_pos),
            orientation_error_rad=math.acos(
                min(1.0, max(-1.0, 2.0 * float(board_quat @ self.target_quat) ** 2 - 1.0))
            ),
        )

    def _magnet_force(self, data: mujoco.MjData, normal: np.ndarray) -> float:
        """|f · n|: the weld's constraint force (its first three rows: the force, world axes)
        along the board normal. MuJoCo puts equality rows first, in the order of their ids; the
        weld is this scene's only equality, so its rows are 0-2 while it is active."""
        if not data.eq_active[self._weld] or data.nefc < 3:
            return 0.0
        if data.efc_type[0] != _EQUALITY or data.efc_id[0] != self._weld:
            raise RuntimeError("the magnets' weld is not the first constraint")  # model changed
        f = data.efc_force
        return abs(f[0] * normal[0] + f[1] * normal[1] + f[2] * normal[2])

    def _wipe(self, data: mujoco.MjData, reading: ToolReading) -> np.ndarray:
        """Cells wiped at this step (mask over the pattern)."""
        lo, hi = self.config.metrics.force_bounds_n
        if not (reading.contact and lo <= -reading.force_n[2] <= hi):
            return np.zeros(len(self.pattern_xy), dtype=bool)
        board_R = data.xmat[self._board_body].reshape(3, 3)
        cells = reading.board_pos + self._cells3 @ board_R.T
        eraser_R = data.site_xmat[self._eraser_site].reshape(3, 3)
        local = (cells - reading.eraser_pos) @ eraser_R
        ex, ey, _ = ERASER_HALF_M
        return (
            (np.abs(local[:, 0]) <= ex)
            & (np.abs(local[:, 1]) <= ey)
            & (local[:, 2] <= WIPE_GAP_M)
            & (local[:, 2] >= -0.02)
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
            )
        )

    def ink_left(self) -> np.ndarray:
        """Board-frame centres [m] of the pattern's cells not wiped yet, (n, 2)."""
        cells = self._episode.wiped_cells
        return self.pattern_xy if cells is None else self.pattern_xy[~cells]

    def wiped_pct(self) -> float:
        return self._episode.wiped_pct

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: dict | None = None
    ) -> StepOutcome:
        c, ep = self.config, self._episode
        r = self.read(data)
        if ep.attached and r.magnet_force_n > c.detach_force_n:
            data.eq_active[self._weld] = 0  # the magnets let go; the board falls
            model.body_gravcomp[self._board_body] = 0.0
            ep.attached = False
        newly = self._wipe(data, r) & ~ep.wiped_cells
        if newly.any():
            ep.wiped_cells |= newly
            ep.wiped_pct = 100.0 * float(ep.wiped_cells.mean())
            rgba = model.geom_rgba[self._ink_geoms[newly]]
            rgba[:, 3] = 0.0
            model.geom_rgba[self._ink_geoms[newly]] = rgba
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
            terms["pose_error"] = -0.02 * (
                0.5 * e_p / c.metrics.ep0_m + 0.5 * e_o / c.metrics.eo0_rad
            )
        if "wipe" in self.subtasks:
            fz = -float(r.force_n[2])
            lo, hi = c.metrics.force_bounds_n
            terms["wiped"] = 0.1 * (wiped - ep.last_wiped_pct)
            terms["force_in_bounds"] = 0.01 if r.contact and lo <= fz <= hi else 0.0
            terms["excess_force"] = -0.002 * max(0.0, fz - hi)
        ep.last_wiped_pct = wiped
        terms.update(outcome_terms(success, failure))
        return StepOutcome(reward_terms=terms, success=success, failure=failure)

    def _update_metrics(self, t: float, r: ToolReading, engaged: dict[str, bool]) -> None:
        ep = self._episode
        for task, metrics in self._metrics.items():
            side = "left" if task == "pose" else "right"
            ep.started[task] |= engaged.get(side, False)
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
                    wiped=ep.wiped_cells,
                )

    def tool_force_world(self, data: mujoco.MjData) -> np.ndarray:
        """The environment's force on the eraser [N], world (CS0) axes: what the Omni renders."""
        R_ft = data.site_xmat[self._ft_site].reshape(3, 3)
        return R_ft @ self.read(data).force_n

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
