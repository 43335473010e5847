"""002's simulated operator: a person in the suit executing 002 §IV's sequence with both hands.

**The plan** (002 §IV, the figures' order of triggers; by default the experiment ends when the
cap is off, 002 §III): left hand closed (thumb in, index + middle closed) → the A1 walks to the
stand (Fig. 5); index + middle open → yaw to face the can (Fig. 6); hand opened, then closed
without the thumb → the Pincher to the can (Fig. 7), index + middle opened → the gripper
closes, the can is lifted; left hand closed again → the A1 steps sideways into the open (Fig.
8's sideways reading); left hand open; the operator turns towards the Aliengo; right hand
closed → the Aliengo walks up to the A1 (Fig. 10); right hand closed without the thumb → the
ViperX to the cap (Fig. 9), index + middle opened → its gripper closes, the cap is pulled up.
With the task's ``final_moves`` (002 §IV's last sentences): the right hand opened, then closed
again with the thumb (in) → the Aliengo steps 0.7 m sideways, to the A1's left, out of its path
(a sideways velocity, as Fig. 10 charts); the right hand open, the left hand closed → the A1
walks forward until its trunk is 0.9 m past the Aliengo's (the task counts it past at 0.575 m).

**What the operator perceives** (:mod:`~bimanual_gym.policies.perception`'s
:class:`VisualTracker`: a fixation every 0.3 s, 0.1 s visuomotor delay): the offsets that the
plan needs, each between two nearby things seen together — the can from the A1's trunk and
from the Pincher's gripper, the cap from the ViperX's gripper, the can from the Aliengo's
trunk — with the direction error of :class:`VisionParams` at the operator's viewing distance
plus 2 % of the offset (``RelativeVision``: judging a gap between two things side by side is
a relative judgement, far better than either absolute distance; our choice, the depth
fraction of :class:`VisionParams` applied to the gap), and each trunk's heading with a 1.5°
error per fixation (ours). Three goals are set, once, from where a thing is at that moment (read
from the observation: an oracle of that instant, as "lift it 12 cm from here" is): the lift's
and the pull's (12 cm above the gripper) and the sideways walk's (0.6 m beside the trunk), and
with the final moves two more, the Aliengo's sidestep (0.7 m beside its trunk) and the A1's
walk past it (0.9 m beyond the Aliengo's trunk along the A1's perceived heading); the operator
then steers to them through the tracked gaps.
The gains μ of the law are the interface's (the operator has practised with them).

**Human imperfection** (:class:`MocapOperatorParams`): postural tremor of the hands (1.5 mm,
correlated over 0.15 s: :mod:`~bimanual_gym.policies.human_model`'s values) plus noise
proportional to the hand's speed (2 %); trigger timing — each trigger change comes after a
reaction time drawn in 0.15-0.35 s and the fingers take 0.15 s to close or open, sweeping
through their thresholds; finger readings with 2 mm noise; body sway (±2° of heading at
0.2 Hz, ±1 cm of the trunk); and the turn towards the Aliengo (a heading drawn in 20-50°)
before the right hand's part, which 002 eq. 2 compensates.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field

import numpy as np

from bimanual_gym.interface.mocap_gloves import (
    CLOSED_FINGER_M,
    HANDS,
    OPEN_FINGER_M,
    REST_HAND_POS_M,
    THUMB_UP_RAD,
    spine_facing,
)
from bimanual_gym.policies.noise import CorrelatedNoise
from bimanual_gym.policies.perception import Vision, VisionParams, VisualTracker

# Where the operator stands: beside the scene, 2.5 m from its centre (ours; 002: "in line of
# sight of the robot").
OPERATOR_EYE_M = (0.0, -2.5, 1.6)


@dataclass(frozen=True)
class MocapOperatorParams:
    """One simulated subject (module docstring's sources)."""

    seed: int = 0
    tremor_m: float = 0.0015
    tremor_time_s: float = 0.15
    speed_noise_fraction: float = 0.02
    hand_speed_m_s: float = 0.25  # how fast the hand moves to where it means to be (ours)
    reaction_s: tuple[float, float] = (0.15, 0.35)
    finger_motion_s: float = 0.15
    finger_noise_m: float = 0.002
    sway_rad: float = math.radians(2.0)
    sway_m: float = 0.01
    sway_hz: float = 0.2
    turn_rad: tuple[float, float] = (math.radians(20.0), math.radians(50.0))
    heading_noise_rad: float = math.radians(1.5)
    vision: VisionParams = field(default_factory=lambda: VisionParams(eye_pos=OPERATOR_EYE_M))

    def __post_init__(self) -> None:
        for name in ("tremor_m", "speed_noise_fraction", "finger_noise_m", "sway_rad", "sway_m"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not (self.hand_speed_m_s > 0.0 and self.finger_motion_s > 0.0):
            raise ValueError("hand_speed_m_s and finger_motion_s must be > 0")
        if not 0.0 <= self.reaction_s[0] <= self.reaction_s[1]:
            raise ValueError(f"reaction_s must be an interval, got {self.reaction_s}")


class RelativeVision:
    """The gap between two things seen side by side (module docstring): the true offset plus
    an error of std (direction std x viewing distance + depth fraction x the gap) per axis.
    Duck-types a :class:`Vision` for :class:`VisualTracker` (``params``, ``see``)."""

    def __init__(self, params: VisionParams, rng: np.random.Generator, distance_m: float):
        self.params = params
        self._rng = rng
        self._floor = distance_m * math.tan(params.direction_floor_rad)

    def see(self, offset: np.ndarray, gaze: np.ndarray | None = None) -> np.ndarray:
        offset = np.asarray(offset, dtype=float)
        std = self._floor + self.params.depth_fraction * float(np.linalg.norm(offset))
        return offset + std * self._rng.standard_normal(offset.shape)


class _Hand:
    """One hand: where it means to be (displacement from rest, operator frame; roll) and its
    fingers (closure 0 open … 1 closed of ring + pinky, thumb-up, index + middle)."""

    def __init__(self, hand: str) -> None:
        self.rest = np.array(REST_HAND_POS_M[hand], dtype=float)
        self.disp = np.zeros(3)
        self.goal = np.zeros(3)
        self.roll = 0.0
        self.roll_goal = 0.0
        self.closure = np.zeros(3)
        self.want = np.zeros(3)
        self.pending: tuple[float, np.ndarray] | None = None

    @property
    def settled(self) -> bool:
        return self.pending is None and bool(np.all(self.closure == self.want))


class MocapOperator:
    """The plan of 002 §IV in the suit's channels (module docstring)."""

    def __init__(self, params: MocapOperatorParams | None = None) -> None:
        self.params = params if params is not None else MocapOperatorParams()
        self.done = False

    # -- episode ----------------------------------------------------------------------------
    def reset(self, env) -> None:
        p = self.params
        self.env = env
        self.dt = env.dt
        self.rng = np.random.default_rng(p.seed)
        self.t = 0.0
        self.done = False
        self.config = env.interface.config
        self.layout = env.observation_layout
        self.hands = {h: _Hand(h) for h in HANDS}
        self._tremor = {h: CorrelatedNoise(self.rng, 3, p.tremor_time_s, self.dt) for h in HANDS}
        self._sway_phase = self.rng.uniform(0.0, 2.0 * math.pi, 2)
        self.heading = 0.0
        self._turn_to = self.rng.uniform(*p.turn_rad)
        eye = np.asarray(p.vision.eye_pos)
        self._trackers: dict[str, VisualTracker] = {}
        self._headings: dict[str, tuple[float, float]] = {}
        self._eye = eye
        self.vision = Vision(p.vision, self.rng)
        self._plan = self._script()
        self._obs: np.ndarray | None = None

    def _see(self, name: str, offset: np.ndarray, where: np.ndarray) -> np.ndarray:
        """The tracked estimate of an offset between two things near ``where``."""
        if name not in self._trackers:
            distance = float(np.linalg.norm(where - self._eye))
            self._trackers[name] = VisualTracker(
                RelativeVision(self.params.vision, self.rng, distance)
            )
        return self._trackers[name].update(self.t, offset)

    def _get(self, name: str) -> np.ndarray:
        return self._obs[self.layout.slice(name)]

    def _heading(self, base: str) -> float:
        return float(
            self._get(f"{base}/pose")[2] + self.params.heading_noise_rad * self.rng.normal()
        )

    # -- one step ------------------------------------------------------------------------------
    def act(self, observation: np.ndarray) -> np.ndarray:
        self._obs = np.asarray(observation, dtype=float)
        if not self.done:
            try:
                next(self._plan)
            except StopIteration:
                self.done = True
        channels = self._channels()
        self.t += self.dt
        return channels

    def _channels(self) -> np.ndarray:
        p = self.params
        sway = math.sin(2.0 * math.pi * p.sway_hz * self.t + self._sway_phase[0])
        yaw = self.heading + p.sway_rad * sway
        body = p.sway_m * math.sin(2.0 * math.pi * p.sway_hz * self.t + self._sway_phase[1])
        c, s = math.cos(yaw), math.sin(yaw)
        R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        step = p.hand_speed_m_s * self.dt
        poses, triggers = {}, {}
        fingers = {}
        for name, hand in self.hands.items():
            move = np.clip(hand.goal - hand.disp, -step, step)
            hand.disp = hand.disp + move
            hand.roll += float(np.clip(hand.roll_goal - hand.roll, -3.0 * self.dt, 3.0 * self.dt))
            noise = (p.tremor_m + p.speed_noise_fraction * np.linalg.norm(move) / self.dt) * (
                self._tremor[name]()
            )
            local = hand.rest + hand.disp + noise
            poses[name] = (
                R @ local + [body, 0.0, 0.0],
                np.array([math.cos(hand.roll / 2), math.sin(hand.roll / 2), 0.0, 0.0]),
            )
            if hand.pending is not None and self.t >= hand.pending[0]:
                hand.want, hand.pending = hand.pending[1], None
            rate = self.dt / p.finger_motion_s
            hand.closure = np.clip(
                hand.closure + np.clip(hand.want - hand.closure, -rate, rate), 0, 1
            )
            triggers[name] = (False, False, False)
            fingers[name] = hand.closure.copy()
        action = self.env.interface.channels(poses, triggers, spine_facing(yaw))
        for name in HANDS:
            # The fingers as they are: partly closed while they move (through the thresholds).
            i = self.env.interface.layout.slice(f"{name}/finger_distance").start
            ring, thumb, index = fingers[name]
            dist = np.array([index, index, ring, ring]) * (CLOSED_FINGER_M - OPEN_FINGER_M)
            action[i : i + 4] = OPEN_FINGER_M + dist + p.finger_noise_m * self.rng.normal(size=4)
            action[i + 4 : i + 7] = np.asarray(THUMB_UP_RAD) * thumb + 0.03 * self.rng.normal(
                size=3
            )
        return action

    # -- the plan ------------------------------------------------------------------------------
    def _set(self, hand: str, engage: bool, thumb: bool, index_middle: bool) -> Iterator[None]:
        """Change a hand's triggers (after a reaction time) and wait until the fingers are
        there."""
        h = self.hands[hand]
        want = np.array([engage, thumb, index_middle], dtype=float)
        if np.array_equal(want, h.want) and h.pending is None:
            return
        h.pending = (self.t + self.rng.uniform(*self.params.reaction_s), want)
        while not h.settled:
            yield

    def _release(self, hand: str) -> Iterator[None]:
        """Open the hand and bring it back to rest (nothing is commanded while it is open)."""
        yield from self._set(hand, False, False, False)
        h = self.hands[hand]
        h.goal, h.roll_goal = np.zeros(3), 0.0
        while np.linalg.norm(h.disp) > 1e-6 or abs(h.roll) > 1e-6:
            yield

    def _drive_base(
        self, hand: str, base: str, offset: Callable[[], np.ndarray], tol_m: float, max_s: float
    ) -> Iterator[None]:
        """Linear mode: move the hand so the trunk walks until the seen ``offset`` (the goal
        relative to the trunk, world x-y) is within ``tol_m``."""
        yield from self._set(hand, True, False, True)
        h, c = self.hands[hand], self.config
        start, calm = self.t, 0
        while self.t - start < max_s:
            error = offset()
            yaw = self._heading(base)
            cy, sy = math.cos(yaw), math.sin(yaw)
            body = np.array([cy * error[0] + sy * error[1], -sy * error[0] + cy * error[1]])
            v = np.clip(0.9 * body, -0.25, 0.25)
            h.goal = np.array([v[0] / c.base_gain, v[1] / c.base_gain, 0.0])
            calm = calm + 1 if np.linalg.norm(error[:2]) < tol_m else 0
            if calm * self.dt > 0.4:
                break
            yield
        h.goal = np.zeros(3)  # the hand back to its origin: the trunk stops
        while np.linalg.norm(h.disp) > 0.004:
            yield
        yield from self._release(hand)

    def _turn_base(self, hand: str, base: str, heading: float, max_s: float) -> Iterator[None]:
        """Yaw mode: roll the hand until the trunk faces ``heading``."""
        yield from self._set(hand, True, False, False)
        h, c = self.hands[hand], self.config
        start, calm = self.t, 0
        while self.t - start < max_s:
            error = math.remainder(heading - self._heading(base), 2.0 * math.pi)
            h.roll_goal = float(np.clip(1.0 * error, -0.4, 0.4)) / c.yaw_gain
            calm = calm + 1 if abs(error) < 0.03 else 0
            if calm * self.dt > 0.4:
                break
            yield
        h.roll_goal = 0.0
        while abs(h.roll) > 0.01:
            yield
        yield from self._release(hand)

    def _reach(
        self,
        hand: str,
        base: str,
        offset: Callable[[], np.ndarray],
        tol_m: float,
        max_s: float,
    ) -> Iterator[None]:
        """Arm mode (must be engaged): move the hand until the seen ``offset`` (the goal
        relative to the end effector, world) is within ``tol_m``."""
        h, c = self.hands[hand], self.config
        start, calm = self.t, 0
        while self.t - start < max_s:
            error = offset()
            yaw = self._heading(base)
            cy, sy = math.cos(yaw), math.sin(yaw)
            body = np.array(
                [cy * error[0] + sy * error[1], -sy * error[0] + cy * error[1], error[2]]
            )
            # Where the hand should be: corrected from what is seen, about half the seen error
            # per fixation (a faster correction oscillates against the visuomotor delay).
            h.goal = h.goal + np.clip(0.03 * body / c.arm_gain, -0.004, 0.004)
            calm = calm + 1 if np.linalg.norm(error) < tol_m else 0
            if calm * self.dt > 0.3:
                return
            yield

    def _toggle_gripper(self, hand: str) -> Iterator[None]:
        """Open index + middle (the gripper toggles), wait, close them again."""
        yield from self._set(hand, True, True, False)
        for _ in range(round(0.6 / self.dt)):
            yield
        yield from self._set(hand, True, True, True)

    def _script(self) -> Iterator[None]:
        env = self.env
        picker, puller = env.task.picker, env.task.puller
        trunk_z = picker.quadruped.standing_height_m
        where = np.zeros(3)

        def can() -> np.ndarray:
            return self._get("can/pos")

        def trunk(base: str) -> np.ndarray:
            x, y, _ = self._get(f"{base}/pose")
            return np.array([x, y, trunk_z])

        def seen(name: str, a: Callable[[], np.ndarray], b: Callable[[], np.ndarray], extra):
            """The seen offset a - b (a tracked gap) plus ``extra()``."""
            return lambda: self._see(name, a() - b(), where) + extra(3)

        # 1. The A1 to the stand: its trunk 0.31 m short of the can (Fig. 5).
        stand_off = np.array([-0.31, 0.0, 0.0])
        yield from self._drive_base(
            "left",
            picker.base,
            seen("can-a1", can, lambda: trunk(picker.base), lambda _: stand_off),
            0.01,
            25.0,
        )
        # 2. Face the can (Fig. 6).
        yield from self._turn_base("left", picker.base, 0.0, 8.0)
        # 3. The Pincher to the can, grip, lift (Fig. 7).
        yield from self._set("left", True, True, True)
        ee = lambda: self._get(f"{picker.arm}/ee_pos")  # noqa: E731
        behind = np.array([-0.07, 0.0, 0.0])
        yield from self._reach(
            "left", picker.base, seen("can-pincher", can, ee, lambda _: behind), 0.015, 12.0
        )
        yield from self._reach(
            "left",
            picker.base,
            seen("can-pincher", can, ee, lambda _: np.array([-0.008, 0, 0])),
            0.008,
            10.0,
        )
        yield from self._toggle_gripper("left")
        for _ in range(round(0.4 / self.dt)):
            yield
        lift = ee() + np.array([0.0, 0.0, 0.12])
        yield from self._reach(
            "left", picker.base, seen("lift-pincher", lambda: lift, ee, np.zeros), 0.015, 8.0
        )
        yield from self._release("left")
        # 4. Sideways into the open (Fig. 8): 0.6 m to the A1's right.
        goal = trunk(picker.base) + np.array([0.0, -0.6, 0.0])
        yield from self._drive_base(
            "left",
            picker.base,
            lambda: self._see("a1-goal", goal - trunk(picker.base), goal),
            0.03,
            15.0,
        )
        # 5. Turn towards the Aliengo; the Aliengo walks up to the can (Fig. 10).
        while self.heading < self._turn_to:
            self.heading = min(self._turn_to, self.heading + 0.6 * self.dt)
            yield
        reach = np.array([0.55, 0.0, 0.0])  # its trunk 0.55 m beyond the can (facing -x)
        yield from self._drive_base(
            "right",
            puller.base,
            seen("can-aliengo", can, lambda: trunk(puller.base), lambda _: reach),
            0.015,
            30.0,
        )
        yield from self._turn_base("right", puller.base, math.pi, 8.0)
        # 6. The ViperX around the cap, grip, pull (Fig. 9).
        yield from self._set("right", True, True, True)
        cap = lambda: self._get("cap/pos")  # noqa: E731
        vee = lambda: self._get(f"{puller.arm}/ee_pos")  # noqa: E731
        above = np.array([0.06, 0.0, 0.02])
        yield from self._reach(
            "right", puller.base, seen("cap-viperx", cap, vee, lambda _: above), 0.015, 12.0
        )
        yield from self._reach(
            "right",
            puller.base,
            seen("cap-viperx", cap, vee, lambda _: np.array([0.003, 0, 0.012])),
            0.008,
            10.0,
        )
        yield from self._toggle_gripper("right")
        for _ in range(round(0.4 / self.dt)):
            yield
        up = vee() + np.array([0.0, 0.0, 0.12])
        yield from self._reach(
            "right", puller.base, seen("pull-viperx", lambda: up, vee, np.zeros), 0.015, 8.0
        )
        yield from self._release("right")
        if env.task.config.final_moves:
            yield from self._final_moves(picker, puller, trunk)

    def _final_moves(self, picker, puller, trunk: Callable[[str], np.ndarray]) -> Iterator[None]:
        """002 §IV after the cap (module docstring): the Aliengo sideways, the A1 forward."""
        # 7. The Aliengo 0.7 m to the A1's left (its trunk line's side), right hand, thumb in.
        yaw = self._heading(picker.base)
        left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
        aside = trunk(puller.base) + 0.7 * left
        yield from self._drive_base(
            "right",
            puller.base,
            lambda: self._see("aliengo-aside", aside - trunk(puller.base), aside),
            0.03,
            15.0,
        )
        # 8. The A1 forward past the Aliengo, "concluding the experiment" (002 §IV).
        yaw = self._heading(picker.base)
        forward = np.array([math.cos(yaw), math.sin(yaw), 0.0])
        a1, aliengo = trunk(picker.base), trunk(puller.base)
        past = a1 + forward * (float(forward @ (aliengo - a1)) + 0.9)
        yield from self._drive_base(
            "left",
            picker.base,
            lambda: self._see("a1-past", past - trunk(picker.base), past),
            0.03,
            20.0,
        )
