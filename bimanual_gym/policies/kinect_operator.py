"""001's simulated operator: a person in front of a Kinect v2 whose left arm leads Baxter's
(ShelfBricks-v0), emitting the 25-joint body frames the sensor would give.

Task plan → Baxter joint targets → the operator's arm angles (the inverse of eq. 14-15) →
skeleton points (per-user anthropometry, :mod:`~bimanual_gym.interface.kinect.body`) → what the
sensor reports, with its imperfections as parameters (:class:`KinectOperatorParams`).

The plan (001 §4, Test II): guide the hand to the bricks' near end (seen, :mod:`.perception`),
make a fist for ``fist_s`` (the stiffness rises), show a thumb-up for ``thumb_up_s`` (held),
relax the hand and push along the shelf on a minimum-jerk path (001 eq. 16) to the goal plus an
overshoot, then keep pushing slowly while the far brick (fixated every 0.3 s, seen resting on
the shelf: :meth:`~bimanual_gym.policies.perception.Vision.see_on_plane`) has not passed the goal
by ``goal_margin_m``; then spread the fingers for ``spread_s`` (the arm back to compliant). The
operator moves the robot's hand: it picks its own arm angles by inverse kinematics of the
robot's arm (s0 s1 e0 e1, the wrist held: w0 = the start's, w1 = w2 = 0, the hand kept
pointing down) — a person watching the robot learns which arm posture puts its hand where.

Sensor model (Kinect v2): joint jitter with standard deviation σ0 + σ2 z² per axis (z the depth [m]:
Khoshelham & Elberink 2012 give a Kinect's depth noise growing with the square of the distance; 1.5
mm + 0.3 mm/m² z², 3 mm at 2.2 m, is our choice for a still person's joints), the hand joints
switching to *inferred* (twice the jitter) during occlusion episodes (a two-state Markov chain:
``occlusion_rate_per_s`` in, ``occlusion_s`` mean duration), the reported hand state flickering to
UNKNOWN with probability ``flicker`` a frame. Gestures are held for the chosen durations; each frame
is one 30 Hz step.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.control.biomimetic import minimum_jerk
from bimanual_gym.interface.kinect import Anthropometry, Gesture, HandState, TrackingState
from bimanual_gym.interface.kinect.body import skeleton_points
from bimanual_gym.interface.kinect.geometry import cross
from bimanual_gym.interface.kinect.mapping import robot_to_human
from bimanual_gym.interface.kinect.skeleton import JOINT_INDEX, JOINTS
from bimanual_gym.policies.perception import Vision, VisionParams, scene_truth

DOWN = np.array([0.0, 0.0, -1.0])
HAND_JOINTS = ("WristLeft", "HandLeft", "HandTipLeft", "ThumbLeft")
# Where the operator stands to watch Baxter and the shelf (ours): behind Baxter's left
# shoulder, eyes 0.75 m above the torso frame.
SHELF_EYE_POS_M = (-0.5, 0.3, 0.75)


@dataclass(frozen=True)
class KinectOperatorParams:
    """One simulated subject and their sensor (module docstring). Lengths [m], times [s]."""

    seed: int = 0
    height_m: tuple[float, float] = (1.60, 1.90)  # uniform
    distance_m: tuple[float, float] = (1.8, 2.6)  # from the sensor, uniform
    jitter_m: float = 0.0015  # σ0
    jitter_per_m2: float = 0.0003  # σ2
    occlusion_rate_per_s: float = 0.2
    occlusion_s: float = 0.5
    flicker: float = 0.05
    approach_s: float = 1.2
    fist_s: float = 3.2  # P from 1 to its threshold takes 2.75 s at 4 /s
    thumb_up_s: float = 0.6
    push_s: float = 3.0
    overshoot_m: float = 0.05  # the target beyond the goal
    creep_m_per_s: float = 0.02  # then, while the bricks lag
    max_overshoot_m: float = 0.12
    goal_margin_m: float = 0.015  # pushed on until the far brick looks this much past the goal
    spread_s: float = 1.5  # then fingers spread this long (001: "return compliant")
    contact_gap_m: float = 0.06  # hand axis to the bricks' face: the hand's radius + 2 cm
    gestures: bool = True  # False: 001's Test I, no fist (the stiffness stays at P = 1)

    def __post_init__(self) -> None:
        for name in ("height_m", "distance_m"):
            lo, hi = getattr(self, name)
            if not 0.0 < lo <= hi:
                raise ValueError(f"KinectOperatorParams.{name} must be 0 < low <= high")
        for name in ("jitter_m", "jitter_per_m2", "occlusion_rate_per_s", "flicker"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"KinectOperatorParams.{name} must be >= 0")
        for name in ("approach_s", "push_s", "occlusion_s"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"KinectOperatorParams.{name} must be > 0")
        for name in ("fist_s", "thumb_up_s", "spread_s", "overshoot_m", "goal_margin_m"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"KinectOperatorParams.{name} must be >= 0")
        if not 0.0 <= self.overshoot_m <= self.max_overshoot_m:
            raise ValueError("KinectOperatorParams: need 0 <= overshoot_m <= max_overshoot_m")


def _hand_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site: int,
    qpos: np.ndarray,
    dofs: np.ndarray,
    q: np.ndarray,
    target: np.ndarray,
    iterations: int = 30,
) -> np.ndarray:
    """Baxter's joints s0 s1 e0 e1 putting the end effector at ``target`` with the hand kept
    pointing down (weighted 0.2), the wrist as in ``q`` (damped least squares, in joint limits)."""
    q = q.copy()
    free = np.arange(4)
    jac = np.zeros((6, model.nv))
    lo = model.jnt_range[model.dof_jntid[dofs], 0]
    hi = model.jnt_range[model.dof_jntid[dofs], 1]
    weights = np.array([1.0, 1.0, 1.0, 0.2, 0.2])[:, None]
    for _ in range(iterations):
        data.qpos[qpos] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        err_pos = target - data.site_xpos[site]
        err_rot = rot.T @ cross(rot[:, 2], DOWN)
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site)
        j = jac[:, dofs][:, free]
        a = weights * np.vstack([j[:3], (rot.T @ j[3:])[:2]])
        e = weights[:, 0] * np.concatenate([err_pos, err_rot[:2]])
        dq = a.T @ np.linalg.solve(a @ a.T + 1e-6 * np.eye(5), e)
        q[free] = np.clip(q[free] + dq, lo[free], hi[free])
        if np.abs(dq).max() < 1e-7:  # converged (4 joints cannot meet all 5 rows exactly)
            break
    return q


class KinectOperator:
    """The simulated subject (module docstring): ``reset(env)`` after the env's reset, then
    ``act(obs)`` every step."""

    def __init__(self, params: KinectOperatorParams | None = None) -> None:
        self.params = params if params is not None else KinectOperatorParams()
        self.done = False

    def reset(self, env) -> None:
        p = self.params
        u = env.unwrapped
        self.env = u
        self.rng = np.random.default_rng(p.seed)
        self.body = Anthropometry(
            height_m=float(self.rng.uniform(*p.height_m)),
            distance_m=float(self.rng.uniform(*p.distance_m)),
        )
        self.vision = Vision(VisionParams(eye_pos=SHELF_EYE_POS_M), self.rng)
        task = u.task
        # The bricks, nearest first; each resting on the shelf (seen by its declination).
        bricks = [
            g.name
            for g in task.observation_layout.groups
            if g.name.startswith("brick") and g.name.endswith("/pos")
        ]
        truth = scene_truth(u, bricks)
        near, self._far = bricks[0], bricks[-1]
        seen = self.vision.see_on_plane(truth[near], float(truth[near][2]))
        self._far_start = self.vision.see_on_plane(truth[self._far], float(truth[self._far][2]))
        self._far_seen = self._far_start
        self._next_look = 0.0
        self.q = np.array(task.home_joint_positions["left"], dtype=float)
        ids = u.arms["left"]
        self._ids = ids
        self._scratch = mujoco.MjData(u.model)
        self._scratch.qpos[ids.qpos_ids] = self.q
        mujoco.mj_kinematics(u.model, self._scratch)
        self._start = self._scratch.site_xpos[ids.site_id].copy()
        half_x = 0.05  # a brick's half length, as seen on the shelf (10 cm bricks)
        near_face = seen[0] - half_x
        self._pre = np.array([near_face - p.contact_gap_m, seen[1], self._start[2]])
        self._goal = task.config.push_distance_m
        self._t = 0.0
        self._occluded = False
        self._push_extra = 0.0
        self._pushed_at: float | None = None
        self.done = False
        phases = [("approach", p.approach_s)]
        if p.gestures:
            phases += [("fist", p.fist_s), ("thumb_up", p.thumb_up_s)]
        self._phases = []
        t = 0.0
        for name, duration in phases:
            self._phases.append((name, t, t + duration))
            t += duration
        self._push_start = t

    # -- plan ----------------------------------------------------------------------------------
    def _plan(self, t: float, obs: np.ndarray) -> tuple[np.ndarray, Gesture]:
        p = self.params
        for name, start, end in self._phases:
            if start <= t < end:
                if name == "approach":
                    return minimum_jerk(
                        self._start, self._pre - self._start, (t - start) / (end - start)
                    ), Gesture.NONE
                return self._pre, Gesture.FIST if name == "fist" else Gesture.THUMB_UP
        layout = self.env.task.observation_layout
        far = obs[len(obs) - layout.size :][layout.slice(self._far)]
        if t >= self._next_look:  # a fixation on the far brick, resting on the shelf
            self._far_seen = self.vision.see_on_plane(far, float(far[2]))
            self._next_look = t + self.vision.params.fixation_s
        moved = self._far_seen[0] - self._far_start[0]
        k = (t - self._push_start) / p.push_s
        reach = self._goal + p.overshoot_m
        if k >= 1.0 and self._pushed_at is None:
            if moved < self._goal + p.goal_margin_m:
                self._push_extra = min(
                    p.max_overshoot_m - p.overshoot_m,
                    self._push_extra + p.creep_m_per_s * self.env.dt,
                )
            else:  # the bricks look far enough: done, relax the arm
                self._pushed_at = t
        distance = reach + self._push_extra + p.contact_gap_m - 0.04
        target = minimum_jerk(self._pre, np.array([distance, 0.0, 0.0]), k)
        if self._pushed_at is not None and t < self._pushed_at + p.spread_s:
            return target, Gesture.SPREAD
        self.done = self._pushed_at is not None
        return target, Gesture.NONE

    # -- sensor ---------------------------------------------------------------------------------
    def _frame(self, points: np.ndarray, gesture: Gesture) -> np.ndarray:
        p, u = self.params, self.env
        dt = u.dt
        if self._occluded:
            self._occluded = self.rng.random() >= dt / p.occlusion_s
        else:
            self._occluded = self.rng.random() < p.occlusion_rate_per_s * dt
        sigma = p.jitter_m + p.jitter_per_m2 * points[:, 2] ** 2
        tracking = np.full(len(JOINTS), float(TrackingState.TRACKED))
        if self._occluded:
            idx = [JOINT_INDEX[j] for j in HAND_JOINTS]
            sigma[idx] *= 2.0
            tracking[idx] = float(TrackingState.INFERRED)
        noisy = points + sigma[:, None] * self.rng.standard_normal(points.shape)
        action = u.interface.skeleton_action(noisy, gesture)
        action[u.interface.layout.slice("kinect/tracking")] = tracking
        if self.rng.random() < p.flicker:
            action[u.interface.layout.slice("kinect/hand_state/left")] = float(HandState.UNKNOWN)
        return action

    def act(self, obs: np.ndarray) -> np.ndarray:
        u, ids = self.env, self._ids
        target, gesture = self._plan(self._t, obs)
        self.q = _hand_ik(
            u.model, self._scratch, ids.site_id, ids.qpos_ids, ids.dof_ids, self.q, target
        )
        points = skeleton_points(robot_to_human(self.q), self.body, gesture)
        self._t += u.dt
        return self._frame(points, gesture)


__all__ = ["KinectOperator", "KinectOperatorParams"]
