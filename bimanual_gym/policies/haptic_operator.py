"""A simulated operator of 003's station: one hand on the Falcon, one on the Omni.

It emits the 15 raw device channels (:mod:`~bimanual_gym.interface.haptic_teleop`) from what it
sees and feels, the way 003's subjects worked: look, move, look again.

**Falcon, T1 (place the board).** Corrective submovements (the intermittent control of human
aiming, Meyer et al. 1988): perceive the board's pose error (visual noise: a Weber fraction plus
a floor), plan a minimum-jerk handle movement correcting ``aim_gain`` of it (amplitude noise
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
the board covering the pattern, then scrub the ink still visible), turns them into Omni joint
angles the way a user of 003's joint map does (Baxter's right-arm inverse kinematics with e0
held, then eq. 15 inverted: q_p = E^T (q_d − f)), and regulates the pressing depth to hold
``target_force_n`` with an integral law on the force it perceives. Force perception is the
difference assistance makes: with the Omni rendering the F/T force the operator feels it
(``haptic_delay_s``, ``haptic_force_noise_n``); without, it reads 003's GUI force graph
(``visual_force_period_s`` between glances, the visual ``reaction_delay_s``,
``visual_force_noise_n``).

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import mujoco
import numpy as np

from bimanual_gym.envs.whiteboard_cell.scene import ERASER_STANDOFF_M
from bimanual_gym.geometry import mat_to_quat, quat_to_mat, quat_wxyz_to_rpy, wrap_to_pi
from bimanual_gym.interface.haptic.channels import (
    BAXTER_HELD_JOINT,
    FALCON_WORKSPACE_M,
    OMNI_JOINT_RANGES_RAD,
)
from bimanual_gym.robots.ik import solve_ik
from bimanual_gym.trajectory import min_jerk

FALCON_REACH_M = 0.045  # the handle's comfortably usable half-range
REACH_S = 3.0  # the eraser's move from a parked arm to its stand-off
MAX_DEPTH_M = 0.08  # how far past the board surface the operator ever means the eraser
CLUTCH_TO_M = 0.035  # where a clutching hand puts the handle, on the axes that ran out


@dataclass(frozen=True)
class HapticOperatorParams:
    """One simulated subject of 003's study. Lengths [m], times [s], angles [rad], forces [N].

    Defaults: a careful adult. Visual reaction 0.25 s; kinesthetic (force) reaction ≈ 60 ms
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
    settle_speed_m_s: float = 0.02
    settle_rate_rad_s: float = 0.05
    settle_max_s: float = 2.0
    aim_gain: float = 0.85
    aim_noise: float = 0.12
    ori_coupling: float = 0.6
    ori_confusion: float = 0.5
    ori_clear_spread_rad: float = 0.1
    pos_tolerance_m: float = 0.012
    ori_tolerance_rad: float = 0.05
    perception_pos_m: float = 0.003
    perception_ori_rad: float = 0.02
    perception_rel: float = 0.08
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
    satisfied_wiped_pct: float = 97.0
    seed: int = 0

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if name != "seed" and not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def sample_haptic_population(
    n: int, rng: np.random.Generator, base: HapticOperatorParams | None = None
) -> list[HapticOperatorParams]:
    """``n`` subjects varying in skill (speed, aim, coupling, noise), patience, hand stiffness,
    reaction times and how they regulate force, around ``base``."""
    base = base or HapticOperatorParams()
    subjects = []
    for i in range(n):
        skill = float(rng.uniform(0.0, 1.0))  # 0: novice, 1: expert
        subjects.append(
            replace(
                base,
                reaction_delay_s=float(rng.uniform(0.2, 0.35)),
                haptic_delay_s=float(rng.uniform(0.05, 0.09)),
                hand_stiffness_falcon_n_m=float(rng.uniform(200.0, 450.0)),
                hand_stiffness_omni_n_m=float(rng.uniform(350.0, 700.0)),
                submovement_s=base.submovement_s * (1.3 - 0.5 * skill),
                dwell_s=base.dwell_s * float(rng.uniform(0.7, 1.5)),
                aim_noise=base.aim_noise * (1.6 - skill),
                ori_coupling=base.ori_coupling * float(rng.uniform(0.6, 1.5)),
                tremor_m=base.tremor_m * (1.5 - skill),
                omni_joint_noise_rad=base.omni_joint_noise_rad * (1.6 - skill),
                omni_gimbal_noise_rad=base.omni_gimbal_noise_rad * (1.6 - skill),
                wipe_speed_m_s=base.wipe_speed_m_s * float(rng.uniform(0.7, 1.4)),
                target_force_n=float(rng.uniform(8.0, 12.0)),
                force_gain_m_per_ns=base.force_gain_m_per_ns * float(rng.uniform(0.6, 1.8)),
                visual_force_period_s=float(rng.uniform(0.35, 0.8)),
                seed=int(rng.integers(0, 2**31)) + i,
            )
        )
    return subjects


class _Noise:
    """Zero-mean Gaussian noise correlated over ``tau`` (an AR(1) process), unit std."""

    def __init__(self, rng: np.random.Generator, dim: int, tau_s: float, dt: float) -> None:
        self.rng, self.a = rng, math.exp(-dt / max(tau_s, 1e-9))
        self.x = rng.normal(size=dim)

    def __call__(self) -> np.ndarray:
        self.x = self.a * self.x + math.sqrt(1.0 - self.a**2) * self.rng.normal(size=self.x.size)
        return self.x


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
        # The devices that render their feedback in this trial (the assistance condition).
        self.rendering = {d for layer in u.autonomy for d in getattr(layer, "devices", ())}
        self.t = 0.0
        self.done = False
        self.falcon = _FalconHand(self, u)
        self.omni = _OmniHand(self, u)
        self.phase = self.subtasks[0]
        self._start_at = p.reaction_delay_s + 0.5

    def obs(self, observation: np.ndarray, group: str) -> np.ndarray:
        """The channels of one observation group (what the operator sees or feels of it)."""
        return observation[self.layout.slice(group)]

    def act(self, observation: np.ndarray) -> np.ndarray:
        self.t += self.dt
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
        self.target_pos = env.task.target_pos
        self.target_rpy = quat_wxyz_to_rpy(env.task.target_quat)
        self.hand = np.zeros(3)  # where the hand means the handle to be
        self.handle = np.zeros(3)  # where the handle is (hand + compliance)
        self.deadman = 0.0
        self.mode_button = (0.0, 0.0)  # (position, orientation) pressed
        self.mode = "position"
        self.segment: tuple[float, np.ndarray, np.ndarray, float] | None = None
        self.axis = 0  # the handle axis the current orientation movement means to move along
        self.wait_until = 0.0
        self.clutch: list | None = None
        self.tremor = _Noise(op.rng, 3, 0.1, op.dt)
        self.finished = False
        self._prev_board: tuple[np.ndarray, np.ndarray] | None = None
        self.counts = {"position": 0, "orientation": 0, "clutch": 0, "switch": 0}

    # What the operator sees (visual noise).
    def _perceive(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        p, op = self.p, self.op
        pos = op.obs(observation, "board/pos")
        quat = op.obs(observation, "board/quat")
        e_pos = self.target_pos - pos
        e_pos = e_pos + op.rng.normal(size=3) * (
            p.perception_pos_m + p.perception_rel * np.abs(e_pos)
        )
        e_rpy = wrap_to_pi(self.target_rpy - quat_wxyz_to_rpy(quat))
        # A rotation spread over several axes is hard to decompose by eye (003 §IV-C.1: users
        # "got confused and did not know how to compensate undesired rotations"): the error
        # off the largest axis blurs the judgement of every axis.
        spread = float(np.linalg.norm(e_rpy) - np.max(np.abs(e_rpy)))
        confusion = p.ori_confusion * max(0.0, spread - p.ori_clear_spread_rad)
        e_rpy = e_rpy + op.rng.normal(size=3) * (
            p.perception_ori_rad + p.perception_rel * np.abs(e_rpy) + confusion
        )
        return e_pos, e_rpy

    def _board_moving(self, observation: np.ndarray) -> bool:
        op = self.op
        pos = op.obs(observation, "board/pos").copy()
        quat = op.obs(observation, "board/quat").copy()
        prev, self._prev_board = self._prev_board, (pos, quat)
        if prev is None:
            return False
        speed = float(np.linalg.norm(pos - prev[0])) / op.dt
        turn = 2.0 * math.acos(min(1.0, abs(float(quat @ prev[1])))) / op.dt
        return speed > self.p.settle_speed_m_s or turn > self.p.settle_rate_rad_s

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
        self.q = np.array(env.data.qpos[ids.qpos_ids])  # Baxter right-arm joints intended
        self.scratch.qpos[:] = env.data.qpos
        self.deadman = 0.0
        self.noise = _Noise(op.rng, 6, self.p.noise_correlation_s, op.dt)
        self.gimbal = _Noise(op.rng, 3, self.p.gimbal_noise_correlation_s, op.dt)
        # The board frame as the operator sees it (it hardly moves in T2).
        self.depth = -0.01  # commanded eraser face position below the board surface [m]
        self.plan: list[tuple[np.ndarray, float]] = []  # (board-frame xy target, speed)
        self.state = "reach"
        self.reach: tuple[float, np.ndarray, np.ndarray] | None = None  # t0, pos, quat at start
        self.xy = np.zeros(2)
        self.standoff = ERASER_STANDOFF_M
        self.force_seen = 0.0
        self.next_glance = 0.0
        self.force_history: list[tuple[float, float]] = []
        self.push_back = np.zeros(3)
        self.board: tuple[np.ndarray, np.ndarray] | None = None
        self.finished = False

    # -- what the operator knows and feels ------------------------------------------------------
    def _board(self, observation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The board pose as the operator tracks it: seen, low-passed over ``board_tracking_s``
        (an operator does not follow millimetre shifts of the board as it yields)."""
        op = self.op
        pos = op.obs(observation, "board/pos")
        quat = op.obs(observation, "board/quat")
        if self.board is None:
            self.board = (pos.copy(), quat.copy())
        a = min(1.0, op.dt / max(self.p.board_tracking_s, 1e-9))
        b_pos, b_quat = self.board
        b_quat = b_quat + a * ((quat if quat @ b_quat >= 0 else -quat) - b_quat)
        self.board = (b_pos + a * (pos - b_pos), b_quat / np.linalg.norm(b_quat))
        return self.board[0], quat_to_mat(self.board[1])

    def _perceived_force(self, observation: np.ndarray) -> float:
        """The axial force the operator believes the eraser applies (≥ 0: pressing)."""
        op, p = self.op, self.p
        t = op.t
        felt = "omni" in op.rendering  # the subject knows whether the stylus pushes back
        actual = -float(op.obs(observation, "eraser/force")[2])
        self.force_history.append((t, actual))
        delay = p.haptic_delay_s if felt else p.reaction_delay_s
        while len(self.force_history) > 2 and self.force_history[1][0] <= t - delay:
            self.force_history.pop(0)
        delayed = self.force_history[0][1]
        if felt:  # through the hand, continuously
            self.force_seen = delayed + p.haptic_force_noise_n * op.rng.normal()
        elif t >= self.next_glance:  # a glance at the GUI's force graph
            self.force_seen = delayed + p.visual_force_noise_n * op.rng.normal()
            self.next_glance = t + p.visual_force_period_s
        return self.force_seen

    def _remaining_ink(self) -> np.ndarray:
        return self.env.task.ink_left()  # what the operator sees through the hand camera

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
                wiped = 100.0 - 100.0 * len(remaining) / max(1, len(self.env.task.pattern_xy))
                if wiped >= p.satisfied_wiped_pct or not len(remaining):
                    self.state = "retract"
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
        data = self.env.data
        if self.reach is None:
            quat = mat_to_quat(data.site_xmat[self.site].reshape(3, 3))
            self.reach = (self.op.t, data.site_xpos[self.site].copy(), quat)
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
