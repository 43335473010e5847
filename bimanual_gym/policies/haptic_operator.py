"""A simulated operator of 003's station: one hand on the Falcon, one on the Omni.

It emits the 15 raw device channels (:mod:`~bimanual_gym.interface.haptic_teleop`) from what it
sees and feels, the way 003's subjects worked: look, move, look again.

**What the operator perceives** (the same code whatever the condition; nothing read from
``mjData``): (i) what the devices render, ``haptic/{falcon,omni}/force`` of the observation — the
hands yield to it and the right hand feels the Omni's force; (ii) the GUI's force graph
(003 §IV-D, Fig. 8), only when a :class:`~bimanual_gym.wrappers.ForceGraphGui` is in the env's
wrapper chain: glances at the F_z it plots every ``visual_force_period_s``, seen
``reaction_delay_s`` late with ``visual_force_noise_n``; (iii) vision of the scene through
:mod:`bimanual_gym.policies.perception`'s noise model (:class:`GuiViews`: 003's GUI shows the
robot's workspace through Baxter's front camera and a top view of the virtual model "for depth
sensing", each a :class:`~bimanual_gym.policies.perception.Vision`, the two estimates of a point
fused by their covariances, tracked by
:class:`~bimanual_gym.policies.perception.VisualTracker`): the board's pose (three of its
points), the target's ghost, the ink still showing. The force the operator believes the eraser
applies is the last glance at the graph plus the change in the felt force since
(``felt_force_gain`` × the rendered force along the board normal): without the Omni rendering
the estimate is the glances alone, without the graph the felt force alone. What the operator
knows beyond that, by name: the device maps it has practised (the Falcon's scales, the Omni's
joint map, an internal model of Baxter's right arm for the stylus's joint angles) and the
posture its hands start in (the interface maps the devices' start onto the robots', as
:func:`~bimanual_gym.policies.perception.own_hand_poses` for 000).

**Falcon, T1 (place the board).** Corrective submovements (the intermittent control of human
aiming, Meyer et al. 1988): perceive the board's pose error (board and ghost as seen), plan a
minimum-jerk handle movement correcting ``aim_gain`` of it (amplitude noise
``aim_noise``), execute in ``submovement_s``, watch ``dwell_s``, repeat. Position mode first,
then orientation one Euler axis at a time (the axis with the largest perceived error: 003's
map moves each handle axis along one Euler angle) — where the hand leaks into the two other
axes by ``ori_coupling`` of the movement (003 §IV-C.1: "the three rotations were highly
coupled"), a drift that builds up as the movement goes on (∝ s² of the minimum-jerk progress
s), so an intention prediction that locks early in the movement can hold most of it back. And a
rotation spread over several axes is hard to judge ("the users got confused and did not know how
to compensate undesired rotations"): the orientation error off the largest axis, beyond
``ori_clear_spread_rad`` (0.1 rad: small combined errors are seen clearly), adds
``ori_confusion`` × its size to the perception noise of every axis (0.5: our choice, not
fitted). When
a movement would leave the Falcon's workspace the operator clutches: releases the deadman,
brings the handle to the far side of the axis that ran out, presses again. Done when both
perceived errors are within tolerance: the deadman is released.

**Omni, T2 (wipe).** Plans eraser poses on the board (approach, find contact, sweep passes along
the board covering the pattern, again while less than ``resweep_below_pct`` of it looks wiped,
then scrub the ink still visible), turns them into Omni joint
angles the way a user of 003's joint map does (Baxter's right-arm inverse kinematics with e0
held, then eq. 15 inverted: q_p = E^T (q_d − f)), and regulates the pressing depth to hold
``target_force_n`` with an integral law on the force it perceives (above: felt with
``haptic_delay_s`` and ``haptic_force_noise_n`` when the Omni renders it, else glanced at).

**Both hands are compliant** (``hand_stiffness_*``, a first-order hand with
``hand_time_constant_s``): whatever force a device renders displaces its handle by F / k — the
Falcon's field pulls the handle onto the locked axis or back towards the arm; the Omni's force
pushes the stylus off the board, by F / k on the stylus, ``omni_scale`` times more at the
eraser (the Omni is a ~1/2.8 scale of Baxter's arm: 0.133 m links against 0.37 m). This is how
assistance reaches the robot in the simulation: through the operator's body, as in 003.

Motor noise: tremor on the Falcon handle, joint noise on the Omni (correlated over
``noise_correlation_s``) and a slower wobble of how the stylus is held on its three gimbal joints
(``omni_gimbal_noise_rad``, correlated over ``gimbal_noise_correlation_s``: the eraser's
alignment with the board, 003 eq. 28-29). The operator tracks the board's pose as it sees it,
low-passed over ``board_tracking_s``: it does not chase the millimetres the board yields when
pressed (a 1 s tracker made the force loop four times stiffer than the arms are).

**Calibrated constants.** Every default here is a literature value or our choice (stated
where it is set), except those of :data:`CALIBRATED`, set by trial against 003's outcomes:
they are no evidence for 003's effects on their own. The magnets' 32 N
(``envs/whiteboard_cell/magnets.py``) is calibrated on 003's outcomes too;
``scripts/study_003.py --detach-force`` reruns the study at another value.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from bimanual_gym.envs.whiteboard_cell.scene import BOARD_HALF_M, ERASER_STANDOFF_M
from bimanual_gym.geometry import mat_to_quat, quat_to_mat, quat_wxyz_to_rpy, wrap_to_pi
from bimanual_gym.interface.haptic.channels import (
    BAXTER_HELD_JOINT,
    FALCON_WORKSPACE_M,
    OMNI_JOINT_RANGES_RAD,
)
from bimanual_gym.policies.noise import CorrelatedNoise
from bimanual_gym.policies.perception import Vision, VisionParams, VisualTracker, scene_truth
from bimanual_gym.robots.ik import solve_ik
from bimanual_gym.trajectory import min_jerk

FALCON_REACH_M = 0.045  # the handle's comfortably usable half-range
REACH_S = 3.0  # the eraser's move from a parked arm to its stand-off
MAX_DEPTH_M = 0.08  # how far past the board surface the operator ever means the eraser
CLUTCH_TO_M = 0.035  # where a clutching hand puts the handle, on the axes that ran out
# 003's GUI top view of the virtual model (§IV-D: "a top view perspective ... also for depth
# sensing"): our choice, 1.3 m above the board's target, looking down.
TOP_VIEW_EYE_M = (0.6, 0.0, 1.5)
# The parameters of HapticOperatorParams set by trial against 003's (qualitative) outcomes
# rather than from a measurement, with the outcome each one was set against (the repository's
# history: each was changed after a simulated run was compared with 003). The others are
# literature values or our choices, said where they are set.
CALIBRATED = {
    "ori_coupling": "003 §IV-C.1: 'the three rotations were highly coupled' (no figure)",
    "omni_gimbal_noise_rad": "003 Fig. 13's misalignment (raised 0.02 -> 0.05 rad; no figure)",
    "wipe_speed_m_s": "a careful wipe (lowered 0.02 -> 0.01 m/s; 003 gives no speed)",
    "ori_confusion": "003 §VI's 'confused' users without the axis lock: the mechanism was added "
    "after T1 showed no assistance effect (its 0.5 is our choice, not fitted)",
}


@dataclass(frozen=True)
class HapticOperatorParams:
    """One simulated subject of 003's study. Lengths [m], times [s], angles [rad], forces [N].

    Defaults: a careful adult (vision: :class:`~bimanual_gym.policies.perception.VisionParams`'
    defaults; those set against 003's outcomes are listed in :data:`CALIBRATED`). Visual
    reaction 0.25 s; kinesthetic (force) reaction ≈ 60 ms
    (long-latency stretch reflexes, 50-100 ms); hand stiffness holding a stylus or a ball grip
    300-500 N/m (relaxed-grip endpoint stiffness of the human hand, Hogan 1985 and later
    measurements: a few hundred N/m); submovements 0.6-1 s; visual position acuity a few mm at
    arm's length. 003 gives none of these; see the study script for how subjects vary.
    """

    reaction_delay_s: float = 0.25
    haptic_delay_s: float = 0.06
    hand_stiffness_falcon_n_m: float = 300.0
    hand_stiffness_omni_n_m: float = 500.0
    hand_time_constant_s: float = 0.06
    omni_scale: float = 2.8
    submovement_s: float = 0.8
    dwell_s: float = 0.5
    settle_speed_m_s: float = 0.02  # of any of the board's seen points
    settle_max_s: float = 2.0
    aim_gain: float = 0.85
    aim_noise: float = 0.12
    ori_coupling: float = 0.6
    ori_confusion: float = 0.5
    ori_clear_spread_rad: float = 0.1
    pos_tolerance_m: float = 0.012
    ori_tolerance_rad: float = 0.05
    tremor_m: float = 0.0002
    omni_joint_noise_rad: float = 0.0015
    omni_gimbal_noise_rad: float = 0.05
    gimbal_noise_correlation_s: float = 0.5
    noise_correlation_s: float = 0.15
    wipe_speed_m_s: float = 0.01
    target_force_n: float = 10.0
    force_gain_m_per_ns: float = 0.0008
    max_press_speed_m_s: float = 0.01
    board_tracking_s: float = 3.0
    contact_force_n: float = 2.0
    visual_force_period_s: float = 0.5
    visual_force_noise_n: float = 1.5
    haptic_force_noise_n: float = 0.4
    # The subject's learned reading of the Omni's force (N at the eraser per N felt), practised
    # against the GUI before the trials: 1 / the assistance's force_scale of 0.2 (our choice).
    felt_force_gain: float = 5.0
    satisfied_wiped_pct: float = 97.0
    # Below this share wiped after the sweeps the operator sweeps the board again rather than
    # scrubbing spot by spot (our choice: a pass leaves a film where it pressed lightly).
    resweep_below_pct: float = 85.0
    # How precisely and how often the subject sees (the eyes are placed at the GUI's cameras).
    vision: VisionParams = field(default_factory=VisionParams)
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name not in ("seed", "vision") and not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def sample_haptic_population(
    n: int, rng: np.random.Generator, base: HapticOperatorParams | None = None
) -> list[HapticOperatorParams]:
    """``n`` subjects varying in skill (speed, aim, coupling, noise), patience, hand stiffness,
    reaction times and how they regulate force, around ``base``. Every spread is relative to
    ``base``'s value (the defaults give reaction 0.2-0.35 s, force reaction 50-90 ms, hand
    stiffness 200-450 N/m on the Falcon and 350-700 N/m on the Omni, target force 8-12 N,
    GUI glances every 0.35-0.8 s), so scaling a parameter of ``base`` scales the whole
    population's (the sensitivity table, :func:`~bimanual_gym.studies.assistance_003.
    sensitivity`)."""
    base = base or HapticOperatorParams()
    subjects = []
    for i in range(n):
        skill = float(rng.uniform(0.0, 1.0))  # 0: novice, 1: expert
        subjects.append(
            replace(
                base,
                reaction_delay_s=base.reaction_delay_s * float(rng.uniform(0.8, 1.4)),
                haptic_delay_s=base.haptic_delay_s * float(rng.uniform(5 / 6, 1.5)),
                hand_stiffness_falcon_n_m=base.hand_stiffness_falcon_n_m
                * float(rng.uniform(2 / 3, 1.5)),
                hand_stiffness_omni_n_m=base.hand_stiffness_omni_n_m * float(rng.uniform(0.7, 1.4)),
                submovement_s=base.submovement_s * (1.3 - 0.5 * skill),
                dwell_s=base.dwell_s * float(rng.uniform(0.7, 1.5)),
                aim_noise=base.aim_noise * (1.6 - skill),
                ori_coupling=base.ori_coupling * float(rng.uniform(0.6, 1.5)),
                tremor_m=base.tremor_m * (1.5 - skill),
                omni_joint_noise_rad=base.omni_joint_noise_rad * (1.6 - skill),
                omni_gimbal_noise_rad=base.omni_gimbal_noise_rad * (1.6 - skill),
                wipe_speed_m_s=base.wipe_speed_m_s * float(rng.uniform(0.7, 1.4)),
                target_force_n=base.target_force_n * float(rng.uniform(0.8, 1.2)),
                force_gain_m_per_ns=base.force_gain_m_per_ns * float(rng.uniform(0.6, 1.8)),
                visual_force_period_s=base.visual_force_period_s * float(rng.uniform(0.7, 1.6)),
                seed=int(rng.integers(0, 2**31)) + i,
            )
        )
    return subjects


class GuiViews:
    """003's GUI views of the workcell (§IV-D): Baxter's front (chest) camera and the top view
    of the virtual model, one :class:`~bimanual_gym.policies.perception.Vision` each (the eye
    at the camera). A point is seen in both and the two estimates combined by their
    covariances (depth std along each line of sight, direction std across it): the top view
    gives the depth the front camera judges worst. Duck-types a ``Vision`` for
    :class:`~bimanual_gym.policies.perception.VisualTracker` (``params``, ``see``)."""

    def __init__(
        self, front_eye: np.ndarray, rng: np.random.Generator, vision: VisionParams | None = None
    ) -> None:
        base = vision or VisionParams()
        self.params = replace(base, eye_pos=tuple(float(v) for v in front_eye))
        top = replace(self.params, eye_pos=TOP_VIEW_EYE_M)
        self.views = [Vision(self.params, rng), Vision(top, rng)]

    def see(self, point: np.ndarray, gaze: np.ndarray | None = None) -> np.ndarray:
        info = np.zeros((3, 3))
        weighted = np.zeros(3)
        for view in self.views:
            seen = view.see(point, gaze)
            ray = np.asarray(point, float) - view.eye
            dist = float(np.linalg.norm(ray))
            u = ray / dist
            depth_std, direction_std = view.std(point, gaze)
            across = max(dist * math.tan(direction_std), 1e-9)
            uu = np.outer(u, u)
            inv = uu / max(depth_std, 1e-9) ** 2 + (np.eye(3) - uu) / across**2
            info += inv
            weighted += inv @ seen
        return np.linalg.solve(info, weighted)


# The board's points the operator watches (board frame): its centre and the middles of two
# edges, from which a frame is built (the ghost's outline shows the same three).
_BOARD_POINTS = np.array(
    [[0.0, 0.0, 0.0], [BOARD_HALF_M[0], 0.0, 0.0], [0.0, BOARD_HALF_M[1], 0.0]]
)


def _frame_from_points(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, rotation) of a board seen as its three watched points (Gram-Schmidt)."""
    c = points[0]
    x = points[1] - c
    x /= np.linalg.norm(x)
    y = points[2] - c
    y -= (y @ x) * x
    y /= np.linalg.norm(y)
    return c, np.column_stack([x, y, np.cross(x, y)])


class _SeenBoard:
    """A board pose as the operator sees it: three points, each a VisualTracker (delay,
    fixations); ``fixated`` is True at the steps a new fixation arrived."""

    def __init__(self, views: GuiViews) -> None:
        self.trackers = [VisualTracker(views) for _ in _BOARD_POINTS]
        self.points: np.ndarray | None = None
        self.previous: np.ndarray | None = None  # the fixation before
        self.fixated = False

    def update(self, t: float, pos: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        seen = np.array(
            [tr.update(t, pos + R @ q) for tr, q in zip(self.trackers, _BOARD_POINTS, strict=True)]
        )
        self.fixated = self.points is None or not np.array_equal(seen, self.points)
        if self.fixated:
            self.previous, self.points = self.points, seen
        return _frame_from_points(self.points)


def _gui_shown(env) -> bool:
    """Whether 003's force graph is on the operator's screen (a ForceGraphGui in the chain)."""
    from bimanual_gym.wrappers.force_gui import ForceGraphGui

    while env is not None:
        if isinstance(env, ForceGraphGui):
            return True
        env = getattr(env, "env", None)
    return False


class HapticOperator:
    """Falcon + Omni operator for the whiteboard tasks (module docstring).

    ``reset(env)`` after ``env.reset``, then ``act(observation)`` each step; ``done`` says the
    operator considers the trial finished (T1: board placed; T2: ink gone; both for Clean).
    """

    def __init__(self, params: HapticOperatorParams | None = None) -> None:
        self.params = params if params is not None else HapticOperatorParams()

    # -- episode ------------------------------------------------------------------------------
    def reset(self, env) -> None:
        u = env.unwrapped
        p = self.params
        self.env = u
        self.dt = u.dt
        self.rng = np.random.default_rng(p.seed)
        # The env's own channels lead the observation (wrappers append theirs).
        self.layout = u.observation_layout
        self.subtasks = list(u.task.subtasks)
        # 003's GUI: the force graph if the env shows it, the two camera views of the scene.
        self.gui = _gui_shown(env)
        front = u.model.cam_pos[u.model.camera("front").id]
        self.views = GuiViews(front, self.rng, self.params.vision)
        self.board_seen = _SeenBoard(self.views)
        self.ghost_seen = _SeenBoard(self.views)
        self.t = 0.0
        self.done = False
        self.falcon = _FalconHand(self, u)
        self.omni = _OmniHand(self, u)
        self.phase = self.subtasks[0]
        self._start_at = p.reaction_delay_s + 0.5
        self.look()  # the first look at the scene, at the trial's start

    def obs(self, observation: np.ndarray, group: str) -> np.ndarray:
        """The channels of one observation group (what the operator sees or feels of it)."""
        return observation[self.layout.slice(group)]

    def look(self) -> None:
        """This step's look at the GUI's views: the board (from the task's observation: the
        scene in front of the operator) and the target's ghost, as seen."""
        u = self.env
        truth = scene_truth(u, ("board/pos", "board/quat"))
        self.board = self.board_seen.update(
            self.t, truth["board/pos"], quat_to_mat(truth["board/quat"])
        )
        self.ghost = self.ghost_seen.update(
            self.t, np.asarray(u.task.target_pos, float), quat_to_mat(u.task.target_quat)
        )

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.t += self.dt
        self.look()
        active = self.t >= self._start_at and not self.done
        if active and self.phase == "pose" and self.falcon.update(observation):
            self.subtasks.remove("pose")
            self.phase = self.subtasks[0] if self.subtasks else "done"
        elif active and self.phase == "wipe" and self.omni.update(observation):
            self.subtasks.remove("wipe")
            self.phase = self.subtasks[0] if self.subtasks else "done"
        self.done = self.phase == "done"
        return np.concatenate([self.falcon.channels(observation), self.omni.channels(observation)])


class _FalconHand:
    """The left hand on the Falcon (T1)."""

    def __init__(self, op: HapticOperator, env) -> None:
        self.op, self.p = op, op.params
        cfg = env.interface.falcon.config
        self.A = np.array(cfg.position_scale)
        self.C = np.array(cfg.orientation_scale)
        self.hand = np.zeros(3)  # where the hand means the handle to be
        self.handle = np.zeros(3)  # where the handle is (hand + compliance)
        self.deadman = 0.0
        self.mode_button = (0.0, 0.0)  # (position, orientation) pressed
        self.mode = "position"
        self.segment: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self.axis = 0  # the handle axis the current orientation movement means to move along
        self.wait_until = 0.0
        self.clutch: list | None = None
        self.tremor = CorrelatedNoise(op.rng, 3, 0.1, op.dt)
        self.finished = False
        self.counts = {"position": 0, "orientation": 0, "clutch": 0, "switch": 0}

    # What the operator sees: the board and the target's ghost through the GUI's views.
    def _perceive(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, op = self.p, self.op
        (pos, R), (target_pos, target_R) = op.board, op.ghost
        e_pos = target_pos - pos
        e_rpy = wrap_to_pi(
            quat_wxyz_to_rpy(mat_to_quat(target_R)) - quat_wxyz_to_rpy(mat_to_quat(R))
        )
        # A rotation spread over several axes is hard to decompose by eye (003 §IV-C.1: users
        # "got confused and did not know how to compensate undesired rotations"): the error
        # off the largest axis blurs the judgement of every axis.
        spread = float(np.linalg.norm(e_rpy) - np.max(np.abs(e_rpy)))
        confusion = p.ori_confusion * max(0.0, spread - p.ori_clear_spread_rad)
        e_rpy = e_rpy + op.rng.normal(size=3) * confusion
        return e_pos, e_rpy

    def _board_moving(self, observation: np.ndarray) -> bool:
        """Whether the board's seen points moved faster than ``settle_speed_m_s`` between the
        last two fixations."""
        seen = self.op.board_seen
        if seen.previous is None:
            return False
        gap = seen.trackers[0].vision.params.fixation_s
        speed = np.linalg.norm(seen.points - seen.previous, axis=1) / gap
        return bool(np.max(speed) > self.p.settle_speed_m_s)

    def update(self, observation: np.ndarray) -> bool:
        op, p = self.op, self.p
        t = op.t
        self.mode_button = (0.0, 0.0)
        if self.finished:
            self.deadman = 0.0
            return True
        if self.clutch:  # a scripted sequence: (until, deadman, hand target)
            until, deadman, target = self.clutch[0]
            self.deadman = deadman
            self._move_toward(target, until)
            if t >= until:
                self.clutch.pop(0)
            return False
        if self.segment is not None:
            t0, start, end, dur = self.segment
            s, _ = min_jerk((t - t0) / dur)
            # The meant axes follow the minimum-jerk profile; the leak into the others builds
            # up as the movement goes on (s²: a path that curves away, not a tilted line).
            drift = np.arange(3) != self.axis if self.mode == "orientation" else np.zeros(3, bool)
            self.hand = start + np.where(drift, s * s, s) * (end - start)
            if t - t0 >= dur:
                # In orientation mode the hand yields to the lock's field on the axes it did
                # not mean to move (it accepts the constraint there) and keeps its aim on the
                # one it did; in position mode the field fades as the arm catches up, and the
                # hand holds its aim. Then it watches.
                self.segment = None
                if self.mode == "orientation":
                    others = np.arange(3) != self.axis
                    self.hand[others] = self.handle[others]
                self.wait_until = t + p.dwell_s
            return False
        moving = self._board_moving(observation)
        if t < self.wait_until or (moving and t < self.wait_until + p.settle_max_s):
            return False  # watch the board come to rest before judging the result
        self.deadman = 1.0
        e_pos, e_rpy = self._perceive(observation)
        if self.mode == "position":
            if np.linalg.norm(e_pos) <= p.pos_tolerance_m:
                if np.max(np.abs(e_rpy)) <= p.ori_tolerance_rad:
                    self.finished = True
                    self.deadman = 0.0
                    return True
                self._switch("orientation")
                return False
            move = e_pos / self.A * p.aim_gain
        else:
            axis = int(np.argmax(np.abs(e_rpy)))
            if abs(e_rpy[axis]) <= p.ori_tolerance_rad:
                self._switch("position")
                return False
            self.axis = axis
            move = np.zeros(3)
            move[axis] = e_rpy[axis] / self.C[axis] * p.aim_gain
            leak = op.rng.normal(size=3) * p.ori_coupling * abs(move[axis])
            leak[axis] = 0.0
            move += leak
        move *= 1.0 + p.aim_noise * op.rng.normal()
        end = self.hand + move
        # Only the axes the operator means to move can run out of room (a leak is clipped).
        meant = np.ones(3, dtype=bool) if self.mode == "position" else np.arange(3) == self.axis
        over = (np.abs(end) > FALCON_REACH_M) & meant
        if np.any(over):
            # Clutch if that buys room (the hand is not already at the far side of the axes
            # that run out), else move as far as the workspace allows.
            far_side = -np.sign(move) * CLUTCH_TO_M
            if np.any(over & (np.abs(self.hand - far_side) > 0.01)):
                self._start_clutch(over, far_side)
                return False
            end = np.clip(end, -FALCON_REACH_M, FALCON_REACH_M)
        self.segment = (t, self.hand.copy(), end, p.submovement_s)
        self.counts[self.mode] += 1
        return False

    def _switch(self, mode: str) -> None:
        self.counts["switch"] += 1
        self.mode = mode
        self.mode_button = (1.0, 0.0) if mode == "position" else (0.0, 1.0)
        self.wait_until = self.op.t + self.p.dwell_s

    def _start_clutch(self, over: np.ndarray, far_side: np.ndarray) -> None:
        """Release, bring the handle to the far side of the axes that ran out, press again."""
        t, p = self.op.t, self.p
        self.counts["clutch"] += 1
        recentred = np.where(over, far_side, self.hand)
        self.clutch = [
            (t + 0.15, 0.0, self.hand.copy()),
            (t + 0.15 + p.submovement_s, 0.0, recentred),
            (t + 0.3 + p.submovement_s, 1.0, recentred),
        ]

    def _move_toward(self, target: np.ndarray, until: float) -> None:
        remaining = max(until - self.op.t, self.op.dt)
        self.hand = self.hand + (target - self.hand) * min(1.0, self.op.dt / remaining)

    def channels(self, observation: np.ndarray) -> np.ndarray:
        op, p = self.op, self.p
        force = op.obs(observation, "haptic/falcon/force")
        # Compliant hand: the handle settles at hand + F / k with the hand's time constant.
        goal = self.hand + force / p.hand_stiffness_falcon_n_m + p.tremor_m * self.tremor()
        alpha = min(1.0, op.dt / max(p.hand_time_constant_s, 1e-9))
        # The handle stops at the Falcon's workspace; the hand's aim cannot outrun it either.
        self.handle = np.clip(
            self.handle + alpha * (goal - self.handle), -FALCON_WORKSPACE_M, FALCON_WORKSPACE_M
        )
        self.hand = np.clip(self.hand, -FALCON_WORKSPACE_M, FALCON_WORKSPACE_M)
        return np.array([*self.handle, self.deadman, *self.mode_button, 0.0])


class _OmniHand:
    """The right hand on the Omni (T2)."""

    def __init__(self, op: HapticOperator, env) -> None:
        self.op, self.p = op, op.params
        self.env = env
        omni = env.interface.omni
        self.E, self.f = omni.E, omni.f
        self.lo = np.array([r[0] for r in OMNI_JOINT_RANGES_RAD])
        self.hi = np.array([r[1] for r in OMNI_JOINT_RANGES_RAD])
        ids = env.arms["right"]
        self.keep = [i for i in range(7) if i != BAXTER_HELD_JOINT]
        self.qpos_ids = ids.qpos_ids[self.keep]
        self.dof_ids = ids.dof_ids[self.keep]
        self.site = ids.site_id
        self.scratch = mujoco.MjData(env.model)
        # Proprioception and the practised joint map: the stylus starts where the interface
        # maps the right arm's start (module docstring), so the operator's internal model of
        # the arm starts there (the scratch data is that model: its other joints never matter).
        self.q = np.array(env.data.qpos[ids.qpos_ids])  # Baxter right-arm joints intended
        self.scratch.qpos[:] = env.data.qpos
        self.deadman = 0.0
        self.noise = CorrelatedNoise(op.rng, 6, self.p.noise_correlation_s, op.dt)
        self.gimbal = CorrelatedNoise(op.rng, 3, self.p.gimbal_noise_correlation_s, op.dt)
        # The board frame as the operator sees it (it hardly moves in T2).
        self.depth = -0.01  # commanded eraser face position below the board surface [m]
        self.plan: list[tuple[np.ndarray, float]] = []  # (board-frame xy target, speed)
        self.state = "reach"
        self.reach: tuple[float, np.ndarray, np.ndarray] | None = None  # t0, pos, quat at start
        self.xy = np.zeros(2)
        self.standoff = ERASER_STANDOFF_M
        self.glanced = 0.0  # the force last read off the GUI's graph [N, compression > 0]
        self.felt_at_glance = 0.0  # the felt force at the instant that glance saw
        self.next_glance = 0.0
        self.felt_history: list[tuple[float, float]] = []
        self.graph_history: list[tuple[float, float]] = []
        # The painted pattern, seen once at the start (how many cells of ink there were).
        self.ink_geoms = np.array(
            [env.model.geom(f"ink{k}").id for k in range(len(env.task.pattern_xy))]
        )
        self.push_back = np.zeros(3)
        self.board: tuple[np.ndarray, np.ndarray] | None = None
        self.finished = False

    # -- what the operator knows and feels ------------------------------------------------------
    def _board(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The board pose as the operator tracks it: seen (:class:`GuiViews`), low-passed over
        ``board_tracking_s`` (an operator does not follow millimetre shifts of the board as it
        yields)."""
        op = self.op
        pos, R = op.board
        quat = mat_to_quat(R)
        if self.board is None:
            self.board = (pos.copy(), quat.copy())
        a = min(1.0, op.dt / max(self.p.board_tracking_s, 1e-9))
        b_pos, b_quat = self.board
        b_quat = b_quat + a * ((quat if quat @ b_quat >= 0 else -quat) - b_quat)
        self.board = (b_pos + a * (pos - b_pos), b_quat / np.linalg.norm(b_quat))
        return self.board[0], quat_to_mat(self.board[1])

    def _delayed(self, history: list[tuple[float, float]], t: float, delay: float) -> float:
        """The value of ``history`` (time, value) ``delay`` ago; drops what no delay reaches."""
        keep = max(self.p.reaction_delay_s, self.p.haptic_delay_s) + self.op.dt
        while len(history) > 2 and history[1][0] <= t - keep:
            history.pop(0)
        value = history[0][1]
        for when, v in history:
            if when > t - delay + 1e-9:
                break
            value = v
        return value

    def _perceived_force(self, observation: np.ndarray) -> float:
        """The axial force the operator believes the eraser applies (≥ 0: pressing): the last
        glance at the GUI's graph plus the change of the felt force since (module docstring)."""
        op, p = self.op, self.p
        t = op.t
        # Felt: the Omni's rendered force along the board's outward normal (as seen), read
        # through the subject's practised gain, ``haptic_delay_s`` late.
        normal = quat_to_mat(self.board[1])[:, 2] if self.board is not None else op.board[1][:, 2]
        rendered = op.obs(observation, "haptic/omni/force")
        self.felt_history.append((t, p.felt_force_gain * float(rendered @ normal)))
        felt = self._delayed(self.felt_history, t, p.haptic_delay_s)
        felt += p.haptic_force_noise_n * op.rng.normal() if felt != 0.0 else 0.0
        if op.gui:  # the graph plots the F/T's F_z (003 Fig. 8: compression negative)
            self.graph_history.append((t, -float(op.obs(observation, "eraser/force")[2])))
            if t >= self.next_glance:
                seen = self._delayed(self.graph_history, t, p.reaction_delay_s)
                self.glanced = seen + p.visual_force_noise_n * op.rng.normal()
                # The felt force at the instant the glance shows (both seen that late).
                self.felt_at_glance = self._delayed(self.felt_history, t, p.reaction_delay_s)
                self.next_glance = t + p.visual_force_period_s
        return self.glanced + felt - self.felt_at_glance

    def _remaining_ink(self) -> np.ndarray:
        """Board-frame centres [m] of the ink the operator sees (the cells the GUI's picture
        still shows: their rendered colour), located through :class:`GuiViews` and the board
        as seen."""
        model = self.env.model
        showing = model.geom_rgba[self.ink_geoms, 3] > 0.0
        truth = scene_truth(self.env, ("board/pos", "board/quat"))
        R_true = quat_to_mat(truth["board/quat"])
        board_pos, board_R = self.op.board
        xy = self.env.task.pattern_xy[showing]
        seen = [
            self.op.views.see(truth["board/pos"] + R_true @ np.array([x, y, 0.0])) for x, y in xy
        ]
        if not seen:
            return np.zeros((0, 2))
        return ((np.array(seen) - board_pos) @ board_R)[:, :2]

    def _passes(self) -> list[tuple[np.ndarray, float]]:
        """Sweeps along the board's x at two heights: the eraser (12 cm across) covers the
        wave (±7 cm)."""
        v = self.p.wipe_speed_m_s
        return [
            (np.array([-0.12, 0.035]), 2 * v),
            (np.array([0.12, 0.035]), v),
            (np.array([0.12, -0.035]), 2 * v),
            (np.array([-0.12, -0.035]), v),
        ]

    def update(self, observation: np.ndarray) -> bool:
        op, p = self.op, self.p
        dt = op.dt
        if self.finished:
            self.deadman = 0.0
            return True
        self.deadman = 1.0
        force = self._perceived_force(observation)
        if self.state == "reach":  # from wherever the eraser is to its stand-off, facing the board
            if self._reach(observation):
                self.state = "approach"
            return False
        if self.state == "approach":
            self.standoff = max(0.01, self.standoff - 0.05 * dt)
            if self.standoff <= 0.01:
                self.state = "contact"
            self.depth = -self.standoff
        elif self.state == "contact":
            self.depth += 0.01 * dt  # creep towards the board until the contact is noticed
            if force >= p.contact_force_n:
                self.state = "wipe"
                self.plan = self._passes()
        elif self.state in ("wipe", "retract"):
            pass
        if self.state == "wipe":
            rate = p.force_gain_m_per_ns * (p.target_force_n - force)
            rate = max(-p.max_press_speed_m_s, min(p.max_press_speed_m_s, rate))
            self.depth = min(self.depth + rate * dt, MAX_DEPTH_M)
            if not self.plan:
                remaining = self._remaining_ink()
                wiped = 100.0 - 100.0 * len(remaining) / max(1, len(self.ink_geoms))
                if wiped >= p.satisfied_wiped_pct or not len(remaining):
                    self.state = "retract"
                elif wiped < p.resweep_below_pct:  # much ink still shows: sweep it all again
                    self.plan = self._passes()
                else:  # scrub the nearest ink still visible
                    goal = remaining[np.argmin(np.linalg.norm(remaining - self.xy, axis=1))]
                    goal = np.clip(goal, [-0.12, -0.08], [0.12, 0.08])
                    v = p.wipe_speed_m_s
                    half = np.array([0.015, 0.0])  # a short scrub across the spot
                    self.plan = [(goal + half, v), (goal - half, v)]
            else:
                goal, speed = self.plan[0]
                step = goal - self.xy
                dist = float(np.linalg.norm(step))
                if dist <= speed * dt:
                    self.xy = goal.copy()
                    self.plan.pop(0)
                else:
                    self.xy = self.xy + step / dist * speed * dt
        if self.state == "retract":
            self.depth -= 0.05 * dt
            if self.depth <= -0.05:
                self.finished = True
        self._solve(observation)
        return False

    def _goal(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where the operator means the eraser (face centre, rotation matrix) on the board."""
        board_pos, board_R = self._board(observation)
        # Eraser frame: z into the board, long side (x) across the sweeps (along the board's y).
        R_e = np.column_stack([board_R[:, 1], board_R[:, 0], -board_R[:, 2]])
        return board_pos + board_R[:, :2] @ self.xy - board_R[:, 2] * self.depth, R_e

    def _reach(self, observation: np.ndarray) -> bool:
        """A minimum-jerk move of the eraser to its stand-off (the trial's first 3 s when the
        arm starts parked); True when there."""
        if self.reach is None:  # from where the operator's own hand puts the eraser
            self.scratch.qpos[self.env.arms["right"].qpos_ids] = self.q
            mujoco.mj_kinematics(self.env.model, self.scratch)
            quat = mat_to_quat(self.scratch.site_xmat[self.site].reshape(3, 3))
            self.reach = (self.op.t, self.scratch.site_xpos[self.site].copy(), quat)
        t0, pos0, quat0 = self.reach
        self.depth = -self.standoff
        goal_pos, goal_R = self._goal(observation)
        goal_quat = mat_to_quat(goal_R)
        s, _ = min_jerk((self.op.t - t0) / REACH_S)
        if float(goal_quat @ quat0) < 0.0:
            goal_quat = -goal_quat
        quat = quat0 + s * (goal_quat - quat0)  # nlerp: a few tenths of a radian apart
        self._solve_pose(pos0 + s * (goal_pos - pos0), quat / np.linalg.norm(quat))
        return s >= 1.0

    def _solve(self, observation: np.ndarray) -> None:
        """The Baxter joint angles that put the eraser where the operator means it."""
        target, R_e = self._goal(observation)
        # The stylus yields to the rendered force: F / k on the stylus, omni_scale at the eraser.
        rendered = self.op.obs(observation, "haptic/omni/force")
        alpha = min(1.0, self.op.dt / max(self.p.hand_time_constant_s, 1e-9))
        goal = rendered * self.p.omni_scale / self.p.hand_stiffness_omni_n_m
        self.push_back += alpha * (goal - self.push_back)
        self._solve_pose(target + self.push_back, mat_to_quat(R_e))

    def _solve_pose(self, pos: np.ndarray, quat_wxyz: np.ndarray) -> None:
        """Baxter's right-arm joints (e0 held) for the eraser at (pos, quat), warm-started."""
        self.scratch.qpos[self.env.arms["right"].qpos_ids] = self.q
        q, _ = solve_ik(
            self.env.model,
            self.scratch,
            self.site,
            self.qpos_ids,
            self.dof_ids,
            pos,
            quat_wxyz,
            self.q[self.keep],
            iterations=8,
            tol=1e-6,
        )
        self.q[self.keep] = q

    def channels(self, observation: np.ndarray) -> np.ndarray:
        p = self.p
        q_p = self.E.T @ (self.q - self.f)  # eq. 15 inverted (E: one ±1 per column)
        if self.deadman:
            q_p = q_p + p.omni_joint_noise_rad * self.noise()
            q_p[3:] += p.omni_gimbal_noise_rad * self.gimbal()  # how the stylus is held
        q_p = np.clip(q_p, self.lo, self.hi)
        return np.array([*q_p, self.deadman, 0.0])
