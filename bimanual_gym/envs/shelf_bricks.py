"""001's object-moving task (§3, Fig. 10-11): ``ShelfBricks-v0``, Baxter's left arm, led by the
operator's left arm through a Kinect, pushes four bricks along a bookshelf's shelf.

001 §3: "insert a book shelf from gazebo environment library and 4 bricks ... their total
weights are modified to 5 kg. Baxter robot is supposed to move the four bricks"; the human's
left arm leads Baxter's left arm, with visual feedback. Our readings, where 001 is silent (each
a config field or a constant below, with its reason):

* **Scene** (torso frame = world, x forward, y left, z up): a shelf board 90 x 30 cm whose
  top is 10 cm below Baxter's torso frame (0.83 m above the floor), its long side along x, to
  Baxter's front left (centre x = 0.70 m, y = 0.62 m), a back panel behind it; four bricks of
  10 x 8 x 6 cm and 1.25 kg (5 kg together) in a row along the shelf, their near end at
  x = 0.40 m; brick-wood and brick-brick friction μ = 0.5 (fired clay on wood, 0.4-0.6), so
  pushing the row takes ≈ 25 N. The row's start is jittered by ±1 cm (the env's ``rng``).
* **Success**: every brick moved along the shelf (+x) by ``push_distance_m`` (8 cm) without
  falling. **Failure**: a brick fallen — more than 3 cm below its resting height, or tilted
  by more than 30°.
* **Metrics** (``info["metrics"]``): success, duration_s, the bricks' displacement along the
  shelf (minimum and mean), bricks_fallen, the operator's stiffness index and commanded joint
  stiffness (λ = P ε, eq. 2) and the achieved one (eq. 20, J^T K_b J at the arm's posture) at
  S0 — their maxima —, the S0 joint torque (001 Fig. 13's trace: its peak), and the gesture
  events (confirmed onsets of fist, thumb-up, spread). The whole traces, one row a step, are
  :meth:`ShelfBricks.traces` (time, S0 torque, P, commanded and achieved joint stiffness (7
  each), gesture, bricks' mean displacement).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar, values, vec3
from bimanual_gym.control.biomimetic import BaxterBiomimetic, block_rotate, joint_stiffness
from bimanual_gym.envs.task_outcome import StepOutcome, outcome_terms
from bimanual_gym.geometry import mat_to_quat

N_BRICKS = 4
BRICK_HALF_M = (0.05, 0.04, 0.03)  # 10 x 8 x 6 cm
BRICK_MASS_KG = 5.0 / N_BRICKS  # 001 §3: "total weights ... 5 kg"
FRICTION = 0.5  # fired clay on wood, and on clay
SHELF_TOP_Z_M = -0.10
SHELF_CENTRE_M = (0.70, 0.62)
SHELF_HALF_M = (0.45, 0.15, 0.02)
ROW_START_X_M = 0.40  # the near end of the row
ROW_Y_M = 0.60
BRICK_GAP_M = 0.002
# Baxter's start: the end effector 7 cm before the row's near end, 3.5 cm above the shelf,
# the hand pointing down (its 4 cm disc then meets the bricks' end face), w1 = w2 = 0 and
# e0 ≈ 0 (found by IK over s0 s1 e0 e1; ``tests/test_shelf_bricks.py`` checks it).
LEFT_Q_START = (0.1133, -0.5672, 0.0005, 2.0958, 0.4, 0.0, 0.0)
FALL_DROP_M = 0.03
FALL_TILT_RAD = math.radians(30.0)


@dataclass(frozen=True)
class ShelfBricksConfig:
    """The task's parameters (module docstring)."""

    push_distance_m: float = 0.08
    time_limit_s: float = 40.0
    start_jitter_m: float = 0.01

    def __post_init__(self) -> None:
        for name in ("push_distance_m", "time_limit_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ValueError(f"ShelfBricksConfig.{name} must be finite and > 0, got {v!r}")
        if not (math.isfinite(self.start_jitter_m) and 0.0 <= self.start_jitter_m < 0.05):
            raise ValueError("ShelfBricksConfig.start_jitter_m must be in [0, 0.05)")


def brick_start_x(row_start_x: float) -> np.ndarray:
    """The bricks' centres along x for a row whose near end is at ``row_start_x``."""
    step = 2 * BRICK_HALF_M[0] + BRICK_GAP_M
    return row_start_x + BRICK_HALF_M[0] + step * np.arange(N_BRICKS)


def add_shelf_and_bricks(spec: mujoco.MjSpec) -> None:
    """The bookshelf (board, back panel, two legs) and the four free bricks."""
    wood = [0.55, 0.38, 0.22, 1.0]
    shelf = spec.worldbody.add_body(name="shelf", pos=[*SHELF_CENTRE_M, SHELF_TOP_Z_M])
    hx, hy, hz = SHELF_HALF_M
    shelf.add_geom(
        name="shelf/board",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, hz],
        pos=[0.0, 0.0, -hz],
        rgba=wood,
        friction=[FRICTION, 0.005, 0.0001],
    )
    shelf.add_geom(
        name="shelf/back",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, 0.01, 0.25],
        pos=[0.0, hy + 0.01, 0.25 - 2 * hz],
        rgba=wood,
    )
    for sign in (-1.0, 1.0):
        shelf.add_geom(
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.02, hy, 0.4],
            pos=[sign * (hx - 0.02), 0.0, -2 * hz - 0.4],
            rgba=wood,
            contype=0,
            conaffinity=0,
        )
    for i, x in enumerate(brick_start_x(ROW_START_X_M)):
        brick = spec.worldbody.add_body(
            name=f"brick{i}", pos=[x, ROW_Y_M, SHELF_TOP_Z_M + BRICK_HALF_M[2]]
        )
        brick.add_freejoint(name=f"brick{i}")
        brick.add_geom(
            name=f"brick{i}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=list(BRICK_HALF_M),
            mass=BRICK_MASS_KG,
            rgba=[0.7, 0.25, 0.15, 1.0],
            friction=[FRICTION, 0.005, 0.0001],
        )
    cam = spec.worldbody.add_camera(name="overview", pos=[-0.9, -0.5, 0.9])
    cam.mode = mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY
    cam.targetbody = "shelf"
    spec.worldbody.add_light(pos=[0.3, 0.0, 1.5], dir=[0.0, 0.2, -1.0])


@dataclass
class _Episode:
    success: bool = False
    fallen: bool = False
    start_x: np.ndarray = field(default_factory=lambda: np.zeros(N_BRICKS))
    rest_z: float = 0.0
    last_gesture: int = 0
    events: dict[str, int] = field(default_factory=lambda: {"fist": 0, "thumb_up": 0, "spread": 0})
    rows: list = field(default_factory=list)
    duration_s: float = 0.0
    index_max: float = 1.0
    s0_cmd_max: float = 0.0
    s0_achieved_max: float = 0.0
    s0_torque_peak: float = 0.0
    displacement: np.ndarray = field(default_factory=lambda: np.zeros(N_BRICKS))


GESTURE_NAMES = {1: "fist", 2: "thumb_up", 3: "spread"}


class ShelfBricks:
    """001's object-moving task (module docstring)."""

    name = "ShelfBricks"

    def __init__(
        self, config: ShelfBricksConfig | None = None, robots: BaxterBiomimetic | None = None
    ) -> None:
        self.config = config if config is not None else ShelfBricksConfig()
        self.robots = robots if robots is not None else BaxterBiomimetic()
        self.time_limit_s = self.config.time_limit_s
        self.home_joint_positions = {"left": np.array(LEFT_Q_START)}
        self.home_hand_poses: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self.observation_layout = ChannelLayout(
            [
                *(vec3(f"brick{i}/pos", unit="m") for i in range(N_BRICKS)),
                values("bricks/displacement", N_BRICKS, unit="m along the shelf (+x)"),
                scalar("bricks/fallen", 0.0, 1.0, unit="1 a brick fell"),
            ]
        )
        self._episode = _Episode()

    def build(self, spec: mujoco.MjSpec) -> None:
        add_shelf_and_bricks(spec)

    def bind(self, model: mujoco.MjModel) -> None:
        self._model = model
        self._bricks = np.array([model.body(f"brick{i}").id for i in range(N_BRICKS)])
        self._brick_qpos = np.array(
            [model.jnt_qposadr[model.joint(f"brick{i}").id] for i in range(N_BRICKS)]
        )
        self._site = model.site("left/ee").id
        joints = [model.joint(f"left/{j}").id for j in self.robots.arm.joints]
        self._dofs = model.jnt_dofadr[joints]
        self._jac = np.zeros((6, model.nv))
        scratch = mujoco.MjData(model)
        scratch.qpos[model.jnt_qposadr[joints]] = LEFT_Q_START
        mujoco.mj_kinematics(model, scratch)
        self.home_hand_poses["left"] = (
            scratch.site_xpos[self._site].copy(),
            mat_to_quat(scratch.site_xmat[self._site].reshape(3, 3)),
        )

    def reset(self, model: mujoco.MjModel, data: mujoco.MjData, rng: np.random.Generator) -> None:
        jitter = self.config.start_jitter_m
        dx, dy = rng.uniform(-jitter, jitter, size=2)
        xs = brick_start_x(ROW_START_X_M + dx)
        for adr, x in zip(self._brick_qpos, xs, strict=True):
            data.qpos[adr : adr + 7] = [
                x,
                ROW_Y_M + dy,
                SHELF_TOP_Z_M + BRICK_HALF_M[2],
                1,
                0,
                0,
                0,
            ]
        self._episode = _Episode(start_x=xs.copy(), rest_z=SHELF_TOP_Z_M + BRICK_HALF_M[2])

    def _displacement(self, data: mujoco.MjData) -> np.ndarray:
        return data.xpos[self._bricks, 0] - self._episode.start_x

    def observe(self, data: mujoco.MjData) -> np.ndarray:
        return np.concatenate(
            [
                data.xpos[self._bricks].reshape(-1),
                self._displacement(data),
                [float(self._episode.fallen)],
            ]
        )

    def evaluate(
        self, model: mujoco.MjModel, data: mujoco.MjData, operator: dict | None = None
    ) -> StepOutcome:
        ep, c = self._episode, self.config
        moved = self._displacement(data)
        drop = ep.rest_z - data.xpos[self._bricks, 2]
        tilt = np.arccos(np.clip(data.xmat[self._bricks, 8], -1.0, 1.0))
        ep.fallen |= bool(np.any(drop > FALL_DROP_M) or np.any(tilt > FALL_TILT_RAD))
        failure = "brick_fallen" if ep.fallen else None
        success = bool(np.all(moved >= c.push_distance_m)) and failure is None
        ep.success |= success
        ep.duration_s = float(data.time)
        ep.displacement = moved
        self._record(data, (operator or {}).get("left"), moved)
        terms = {
            "push": float(np.clip(moved.min(), 0.0, c.push_distance_m) / c.push_distance_m),
            **outcome_terms(success, failure),
        }
        return StepOutcome(reward_terms=terms, success=success, failure=failure)

    def _record(self, data: mujoco.MjData, state: object, moved: np.ndarray) -> None:
        """One row of the traces; gesture onsets counted."""
        ep = self._episode
        index = float(getattr(state, "index", 1.0))
        gesture = int(getattr(state, "gesture", 0))
        commanded = np.asarray(getattr(state, "joint_stiffness", np.zeros(7)), dtype=float)
        k_ee = getattr(state, "stiffness", None)
        achieved = np.zeros(7)
        if k_ee is not None:
            mujoco.mj_jacSite(self._model, data, self._jac[:3], self._jac[3:], self._site)
            rot = data.site_xmat[self._site].reshape(3, 3)
            jac = self._jac[:, self._dofs]
            achieved = np.diag(joint_stiffness(jac, block_rotate(np.asarray(k_ee), rot)))
        if gesture != ep.last_gesture and gesture in GESTURE_NAMES:
            ep.events[GESTURE_NAMES[gesture]] += 1
        ep.last_gesture = gesture
        torque = float(data.qfrc_actuator[self._dofs[0]])
        ep.index_max = max(ep.index_max, index)
        ep.s0_cmd_max = max(ep.s0_cmd_max, float(commanded[0]))
        ep.s0_achieved_max = max(ep.s0_achieved_max, float(achieved[0]))
        ep.s0_torque_peak = max(ep.s0_torque_peak, abs(torque))
        ep.rows.append([data.time, torque, index, *commanded, *achieved, gesture, moved.mean()])

    def traces(self) -> dict[str, np.ndarray]:
        """The episode's traces, one row a step (module docstring)."""
        rows = np.array(self._episode.rows) if self._episode.rows else np.zeros((0, 19))
        return {
            "time_s": rows[:, 0],
            "s0_torque_nm": rows[:, 1],
            "stiffness_index": rows[:, 2],
            "joint_stiffness_cmd": rows[:, 3:10],
            "joint_stiffness_achieved": rows[:, 10:17],
            "gesture": rows[:, 17],
            "displacement_mean_m": rows[:, 18],
        }

    def metrics(self) -> dict[str, float]:
        ep = self._episode
        last = ep.displacement
        return {
            "success": float(ep.success),
            "duration_s": ep.duration_s,
            "displacement_min_m": float(last.min()),
            "displacement_mean_m": float(last.mean()),
            "bricks_fallen": float(ep.fallen),
            "stiffness_index_max": ep.index_max,
            "s0_stiffness_cmd_max": ep.s0_cmd_max,
            "s0_stiffness_achieved_max": ep.s0_achieved_max,
            "s0_torque_peak_nm": ep.s0_torque_peak,
            "fist_events": float(ep.events["fist"]),
            "thumb_up_events": float(ep.events["thumb_up"]),
            "spread_events": float(ep.events["spread"]),
        }
