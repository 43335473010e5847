"""002's interface: a Perception Neuron suit with gloves, one hand per legged manipulator.

**Action** (what the suit streams for the upper body, 002 §II-B; per hand ``left``, ``right``):
``<hand>/hand_pos`` the hand link's position in the world [m] (z up, the suit's origin where
it was initialised); ``<hand>/hand_quat`` the hand's orientation relative to the forearm link
(wxyz; 002: "the relative orientation of the hand is instead taken with respect to the fore arm
link", so body tilt does not enter); ``<hand>/finger_distance/{index,middle,ring,pinky}`` each
finger tip's distance to the hand's centre link [m]; ``<hand>/thumb_euler/{x,y,z}`` the thumb's
end link's Euler angles (roll, pitch, yaw) relative to its base link [rad]; then
``spine/quat``, the central back link's orientation in the world (wxyz).

**Teleoperation law** (per hand; 002 §II, Fig. 2; the left hand drives the A1 system, the right
the Aliengo system, 002 §II-A):

* triggers (:mod:`~bimanual_gym.interface.mocap_triggers`, eq. 3-4): ring + pinky closed
  engage the hand's robot (both hands open: nothing is commanded); with the thumb folded the
  hand drives the **base**, index + middle closed for linear x-y velocity, open for yaw rate;
  with a thumbs-up it drives the **arm**, and opening index + middle toggles the gripper
  (002 §IV: "opening their index and middle finger to toggle the gripper closure state");
* body-yaw compensation (eq. 2): h_local = R_yaw⁻¹ h, R_yaw from the spine link's yaw, so the
  operator commands in their own frame whichever way they face;
* relative motion (eq. 1): x_sd = x_sd^0 + μ (x_m − x_m^0), x_m = [h_local, the hand's roll,
  pitch, yaw relative to the forearm]; the origin x_m^0 is re-taken at every engagement and
  every trigger change (002 §IV: "the reference is generated again"), and the robot takes
  x_sd^0 at the same moments (the reference's ``anchor``). For the base μ (x_m − x_m^0) is a
  velocity (forward and sideways from the hand's displacement, yaw rate from its roll: 002
  §IV, "rolling the left hand will result in a corresponding yaw velocity"); for the arm it is
  the end effector's offset (position, roll, pitch).

**Bad input** (per hand; README "Bad input"): a non-finite value or a quaternion far from unit
in a hand's channels, a finger distance outside [0, 0.25] m, or a hand position that jumps
faster than ``max_hand_speed_m_s`` from the last sample (a teleporting hand) is a lost sample:
the hand's lost channels are reported in the faults (``info["sensor_faults"]``: the channels
of each group that was lost), its last valid pose is held, **its triggers are
released** (the robot stops: no dropout leaves a trigger engaged), and the origin is re-taken
at the next valid sample, so the reference does not jump. A lost spine holds its last valid yaw.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, quat, scalar, vec3
from bimanual_gym.control.references import BodyVelocityReference, OffsetReference
from bimanual_gym.geometry import quat_wxyz_to_rpy, rpy_to_quat_wxyz, wrap_to_pi
from bimanual_gym.interface.mocap_triggers import (
    FINGERS,
    TriggerThresholds,
    fingers_closed,
    thumb_up,
)
from bimanual_gym.interface.operator_command import ArmCommand, Control, check_controls

HANDS = ("left", "right")
# Axis Neuron's broadcast rate for a full-body suit (Noitom's Perception Neuron: 60 Hz; 002
# does not say which it used).
MOCAP_SAMPLE_PERIOD_S = 1.0 / 60.0
MAX_FINGER_DISTANCE_M = 0.25
# The rest posture of the simulated and the perfect operator: hands 25 cm ahead of the
# shoulders' line at 1.0 m, 20 cm either side (ours).
REST_HAND_POS_M = {"left": (0.25, 0.2, 1.0), "right": (0.25, -0.2, 1.0)}
OPEN_FINGER_M = 0.09
CLOSED_FINGER_M = 0.035
THUMB_IN_RAD = (0.0, 0.0, 0.0)
THUMB_UP_RAD = (0.0, 1.1, 0.0)
CONTROLS = (
    Control("engage", levels=2, unit="1 ring + pinky closed"),
    Control("thumb_up", levels=2, unit="1 thumbs-up: the arm, 0: the base"),
    Control("index_middle", levels=2, unit="1 closed: linear / gripper held, 0 open"),
)


class Mode(enum.IntEnum):
    """What a hand commands (Fig. 2)."""

    OFF = 0  # ring + pinky open: nothing
    BASE_LINEAR = 1  # thumb in, index + middle closed: forward and sideways velocity
    BASE_YAW = 2  # thumb in, index + middle open: yaw rate
    ARM = 3  # thumbs-up: the end effector (index + middle opening toggles the gripper)


@dataclass(frozen=True)
class HandRobot:
    """Which robot a hand drives: its base part and its arm part."""

    hand: str
    base: str
    arm: str


@dataclass(frozen=True)
class MocapConfig:
    """The suit's rate, the law's gains μ (eq. 1) and the trigger thresholds per hand.

    ``arm_gain``: end-effector displacement per hand displacement; ``arm_rotation_gain``:
    tool roll and pitch per hand roll and pitch; ``base_gain`` [1/s]: trunk velocity [m/s] per
    hand displacement [m]; ``yaw_gain`` [1/s]: yaw rate [rad/s] per hand roll [rad]. 002 gives
    no values; ours: a 20 cm hand displacement is 0.3 m/s, the arm moves half the hand's
    motion. ``max_hand_speed_m_s``: a hand faster than this between two samples is a spike
    (human hands peak near 2-3 m/s).
    """

    sample_period_s: float = MOCAP_SAMPLE_PERIOD_S
    thresholds: Mapping[str, TriggerThresholds] = field(
        default_factory=lambda: dict.fromkeys(HANDS, TriggerThresholds())
    )
    arm_gain: float = 0.5
    arm_rotation_gain: float = 1.0
    base_gain: float = 1.5
    yaw_gain: float = 1.5
    max_hand_speed_m_s: float = 4.0
    robots: tuple[HandRobot, ...] = (
        HandRobot("left", "a1", "pincher"),
        HandRobot("right", "aliengo", "viperx"),
    )

    def __post_init__(self) -> None:
        for name in ("sample_period_s", "max_hand_speed_m_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        for name in ("arm_gain", "arm_rotation_gain", "base_gain", "yaw_gain"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value!r}")
        hands = tuple(r.hand for r in self.robots)
        if hands != HANDS or set(self.thresholds) != set(HANDS):
            raise ValueError(f"one robot and one set of thresholds per hand {HANDS}")


@dataclass(frozen=True)
class HandState:
    """One hand's decoded state after a sample (what the mapping turns into references)."""

    valid: bool
    closed: tuple[bool, bool, bool, bool]  # index, middle, ring, pinky
    thumb_up: bool
    mode: Mode
    gripper_closed: bool
    anchor: int  # increments at every re-take of the origin
    base_velocity: np.ndarray  # forward, sideways [m/s], yaw rate [rad/s] (zero unless base)
    arm_offset: np.ndarray  # μ (x_m − x_m^0): x, y, z [m], roll, pitch, yaw [rad]
    hand_pos: np.ndarray  # last valid, world [m]
    hand_quat_wxyz: np.ndarray  # last valid, relative to the forearm

    @property
    def engaged(self) -> bool:
        return self.mode is not Mode.OFF

    @property
    def index_middle(self) -> bool:
        return self.closed[0] and self.closed[1]


def hand_layout(hand: str) -> ChannelLayout:
    return ChannelLayout(
        [
            vec3(f"{hand}/hand_pos", -3.0, 3.0, unit="m, world (z up)"),
            quat(f"{hand}/hand_quat"),
            ChannelGroup(
                f"{hand}/finger_distance", FINGERS, 0.0, MAX_FINGER_DISTANCE_M, unit="m tip-palm"
            ),
            vec3(f"{hand}/thumb_euler", -math.pi, math.pi, unit="rad, end vs base link"),
        ]
    )


def mocap_layout() -> ChannelLayout:
    """The action: both hands' channels, then the spine's."""
    layout = ChannelLayout([])
    for hand in HANDS:
        layout = layout + hand_layout(hand)
    return layout + ChannelLayout([quat("spine/quat")])


def mocap_state_layout() -> ChannelLayout:
    groups = []
    for hand in HANDS:
        groups += [
            scalar(f"operator/{hand}/valid", 0.0, 1.0, unit="1 tracked"),
            scalar(f"operator/{hand}/mode", 0.0, 3.0, unit="0 off, 1 linear, 2 yaw, 3 arm"),
            scalar(f"operator/{hand}/gripper_closed", 0.0, 1.0),
            scalar(f"operator/{hand}/anchor", 0.0, unit="origin re-takes"),
            vec3(f"operator/{hand}/base_velocity", unit="m/s, m/s, rad/s (trunk frame)"),
            ChannelGroup(
                f"operator/{hand}/arm_offset",
                ("x", "y", "z", "roll", "pitch", "yaw"),
                -np.inf,
                np.inf,
                unit="m, rad (trunk frame)",
            ),
        ]
    return ChannelLayout(groups)


def spine_yaw(quat_wxyz: np.ndarray) -> float:
    """The spine link's heading [rad]: the yaw of its orientation (z up)."""
    return float(quat_wxyz_to_rpy(quat_wxyz)[2])


def local_hand(pos_m: np.ndarray, yaw_rad: float) -> np.ndarray:
    """002 eq. 2: h_local = R_yaw⁻¹ h."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    x, y, z = pos_m
    return np.array([c * x + s * y, -s * x + c * y, z])


class HandLaw:
    """One hand's triggers and relative-motion law (module docstring), sample by sample."""

    def __init__(self, hand: str, thresholds: TriggerThresholds, config: MocapConfig) -> None:
        self.hand = hand
        self.thresholds = thresholds
        self.config = config
        self.reset()

    def reset(self) -> None:
        self._closed = np.zeros(4, dtype=bool)
        self._thumb = False
        self._mode = Mode.OFF
        self._im = False
        self._gripper = False
        self._anchor = 0
        self._origin: np.ndarray | None = None  # x_m^0: h_local (3) + hand rpy (3)
        self._last_raw: np.ndarray | None = None
        self._pos = np.array(REST_HAND_POS_M[self.hand], dtype=float)
        self._quat = np.array([1.0, 0.0, 0.0, 0.0])
        self.state = self._state(True, np.zeros(3), np.zeros(6))

    def _state(self, valid: bool, velocity: np.ndarray, offset: np.ndarray) -> HandState:
        return HandState(
            valid=valid,
            closed=tuple(bool(c) for c in self._closed),  # type: ignore[arg-type]
            thumb_up=self._thumb,
            mode=self._mode,
            gripper_closed=self._gripper,
            anchor=self._anchor,
            base_velocity=velocity,
            arm_offset=offset,
            hand_pos=self._pos.copy(),
            hand_quat_wxyz=self._quat.copy(),
        )

    def lost(self) -> HandState:
        """A lost sample: triggers released, origin dropped, pose held."""
        self._closed[:] = False
        self._thumb = False
        self._mode = Mode.OFF
        self._im = False
        self._origin = None
        self.state = self._state(False, np.zeros(3), np.zeros(6))
        return self.state

    def update(
        self,
        pos_m: np.ndarray,
        quat_wxyz: np.ndarray,
        distance_m: np.ndarray,
        thumb_rad: np.ndarray,
        yaw_rad: float,
    ) -> tuple[HandState, bool]:
        """One valid-looking sample → the hand's state and whether it was a spike."""
        jump = self._last_raw is not None and math.dist(pos_m, self._last_raw) > (
            self.config.max_hand_speed_m_s * self.config.sample_period_s
        )
        self._last_raw = pos_m.copy()
        if jump:
            return self.lost(), True
        self._pos, self._quat = pos_m.copy(), quat_wxyz.copy()
        self._closed = fingers_closed(distance_m, self._closed, self.thresholds)
        self._thumb = thumb_up(thumb_rad, self._thumb, self.thresholds)
        im = bool(self._closed[0] and self._closed[1])
        if self._closed[2] and self._closed[3]:
            if self._thumb:
                mode = Mode.ARM
            else:
                mode = Mode.BASE_LINEAR if im else Mode.BASE_YAW
        else:
            mode = Mode.OFF
        if mode is Mode.ARM and self._mode is Mode.ARM and self._im and not im:
            self._gripper = not self._gripper  # 002 §IV: opening index + middle toggles it
        master = np.concatenate([local_hand(pos_m, yaw_rad), quat_wxyz_to_rpy(quat_wxyz)])
        if mode is not Mode.OFF and (self._origin is None or (mode, im) != (self._mode, self._im)):
            self._origin = master  # x_m^0 re-taken (002 §IV), and the robot's x_sd^0 with it
            self._anchor += 1
        elif mode is Mode.OFF:
            self._origin = None
        self._mode, self._im = mode, im
        velocity, offset = np.zeros(3), np.zeros(6)
        if self._origin is not None:
            delta = master - self._origin
            delta[3:] = wrap_to_pi(delta[3:])
            c = self.config
            if mode is Mode.BASE_LINEAR:
                velocity = np.array([c.base_gain * delta[0], c.base_gain * delta[1], 0.0])
            elif mode is Mode.BASE_YAW:
                velocity = np.array([0.0, 0.0, c.yaw_gain * delta[3]])
            elif mode is Mode.ARM:
                offset = np.concatenate([c.arm_gain * delta[:3], c.arm_rotation_gain * delta[3:]])
                offset[5] = 0.0  # the arm's yaw follows its position (robots/legged_control.py)
        self.state = self._state(True, velocity, offset)
        return self.state, False


class GloveMapping:
    """The first layer of the gloves' autonomy chain: each hand's state → its robot's base
    and arm references (a base not driven gets zero velocity, an arm not driven holds)."""

    name = "glove_mapping"

    def __init__(self, robots: tuple[HandRobot, ...]) -> None:
        self.robots = robots

    def reset(self) -> None:
        pass

    def __call__(self, operator: Mapping[str, HandState], targets: Mapping[str, Any]) -> dict:
        out: dict[str, Any] = dict(targets)
        for robot in self.robots:
            state = operator[robot.hand]
            out[robot.base] = BodyVelocityReference(state.base_velocity)
            out[robot.arm] = OffsetReference(
                state.arm_offset,
                state.anchor,
                engaged=state.mode is Mode.ARM,
                gripper_closed=state.gripper_closed,
            )
        return out


class MocapGloves:
    """The Perception Neuron suit with gloves: 002's interface (module docstring)."""

    feedback_layout = ChannelLayout([])  # the suit renders nothing

    def __init__(self, config: MocapConfig | None = None) -> None:
        self.config = config if config is not None else MocapConfig()
        self.sample_period_s = self.config.sample_period_s
        self.layout = mocap_layout()
        self.action_names = self.layout.names
        self.state_layout = mocap_state_layout()
        self.robots = self.config.robots
        self.sides = tuple(r.arm for r in self.robots)  # the arms, as the env names them
        self._hand_of = {r.arm: r.hand for r in self.robots}
        self.laws = {h: HandLaw(h, self.config.thresholds[h], self.config) for h in HANDS}
        self._hand_slices = {h: self.layout.slice(f"{h}/hand_pos").start for h in HANDS}
        self._spine = self.layout.slice("spine/quat")
        # A lost group is reported as its channels (info["sensor_faults"] names channels).
        self._channels_of = {
            g.name: self.action_names[self.layout.slice(g.name)] for g in self.layout.groups
        }
        self.reset()

    def reset(self, home_hand_poses: Mapping[str, Any] | None = None) -> None:
        """Everything released, origins dropped, the spine facing +x (the robots' poses are
        not what the suit measures: ``home_hand_poses`` is not used)."""
        for law in self.laws.values():
            law.reset()
        self._yaw = 0.0
        self._spine_quat = np.array([1.0, 0.0, 0.0, 0.0])

    def hand_of(self, side: str) -> str:
        if side not in self._hand_of:
            raise ValueError(f"unknown side {side!r}; valid sides: {self.sides}")
        return self._hand_of[side]

    # -- decoding --------------------------------------------------------------------------
    def decode(self, action: np.ndarray) -> tuple[dict[str, HandState], tuple[str, ...]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.layout.size,):
            raise ValueError(f"action must have shape ({self.layout.size},), got {a.shape}")
        faults: list[str] = []
        finite = np.isfinite(a).tolist()
        spine = a[self._spine]
        j = self._spine.start
        norm = math.sqrt(float(spine @ spine)) if all(finite[j : j + 4]) else 0.0
        if norm > 0.5:
            self._spine_quat = spine / norm
            self._yaw = spine_yaw(self._spine_quat)
        else:
            faults += self._channels_of["spine/quat"]
        states = {}
        for hand in HANDS:
            i = self._hand_slices[hand]
            q = a[i + 3 : i + 7]
            q_norm = math.sqrt(float(q @ q)) if all(finite[i + 3 : i + 7]) else 0.0
            dist = a[i + 7 : i + 11]
            fingers_ok = all(finite[i + 7 : i + 11]) and (
                0.0 <= float(dist.min()) and float(dist.max()) <= MAX_FINGER_DISTANCE_M
            )
            bad = [
                name
                for name, ok in (
                    ("hand_pos", all(finite[i : i + 3])),
                    ("hand_quat", q_norm > 0.5),
                    ("finger_distance", fingers_ok),
                    ("thumb_euler", all(finite[i + 11 : i + 14])),
                )
                if not ok
            ]
            law = self.laws[hand]
            if bad:
                faults += [c for name in bad for c in self._channels_of[f"{hand}/{name}"]]
                states[hand] = law.lost()
                continue
            state, spike = law.update(a[i : i + 3], q / q_norm, dist, a[i + 11 : i + 14], self._yaw)
            if spike:
                faults += self._channels_of[f"{hand}/hand_pos"]
            states[hand] = state
        return states, tuple(faults)

    def default_autonomy(self) -> GloveMapping:
        return GloveMapping(self.robots)

    def state_vector(self, state: Mapping[str, HandState] | None) -> np.ndarray:
        rows = []
        for hand in HANDS:
            s = self.laws[hand].state if state is None else state[hand]
            rows += [float(s.valid), float(s.mode), float(s.gripper_closed), float(s.anchor)]
            rows += [*s.base_velocity, *s.arm_offset]
        return np.array(rows)

    def feedback(self, env: Any) -> np.ndarray:
        return np.zeros(0)

    # -- the perfect operator's side ---------------------------------------------------------
    def action_for(self, hand_poses: Mapping[str, Any] | None = None) -> np.ndarray:
        """Both hands open at the rest posture, thumbs in, the operator facing +x (the robots'
        hand poses are not what the suit measures)."""
        return self.channels(
            {
                hand: (np.array(REST_HAND_POS_M[hand]), np.array([1.0, 0.0, 0.0, 0.0]))
                for hand in HANDS
            },
            dict.fromkeys(HANDS, (False, False, False)),
            np.array([1.0, 0.0, 0.0, 0.0]),
        )

    def channels(
        self,
        poses: Mapping[str, tuple[np.ndarray, np.ndarray]],
        triggers: Mapping[str, tuple[bool, bool, bool]],
        spine_quat_wxyz: np.ndarray,
    ) -> np.ndarray:
        """The suit's channels of a hand pose (world position, orientation relative to the
        forearm) and triggers (engage: ring + pinky, thumbs-up, index + middle) per hand."""
        out = np.empty(self.layout.size)
        for hand in HANDS:
            i = self._hand_slices[hand]
            engage, up, im = triggers[hand]
            pos, q = poses[hand]
            out[i : i + 3] = pos
            out[i + 3 : i + 7] = q
            out[i + 7 : i + 11] = [CLOSED_FINGER_M if c else OPEN_FINGER_M for c in (im, im)] + [
                CLOSED_FINGER_M if engage else OPEN_FINGER_M
            ] * 2
            out[i + 11 : i + 14] = THUMB_UP_RAD if up else THUMB_IN_RAD
        out[self._spine] = spine_quat_wxyz
        return out

    def task_controls(self, side: str) -> tuple[Control, ...]:
        """Per arm's hand besides its pose: engage (ring + pinky), thumbs-up, index + middle."""
        self.hand_of(side)
        return CONTROLS

    def operator_command(self, env: Any) -> dict[str, ArmCommand]:
        """Each hand's last valid pose (world position, orientation relative to the forearm)
        and its triggers, per arm it drives."""
        out = {}
        for side in self.sides:
            s = self.laws[self.hand_of(side)].state
            controls = {
                "engage": float(s.closed[2] and s.closed[3]),
                "thumb_up": float(s.thumb_up),
                "index_middle": float(s.index_middle),
            }
            out[side] = ArmCommand(s.hand_pos, s.hand_quat_wxyz, controls)
        return out

    def channels_for(self, env: Any, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The channels of a perfect operator meaning ``commands`` (hand poses and triggers),
        facing where the spine last faced."""
        poses, triggers = {}, {}
        for side in self.sides:
            hand = self.hand_of(side)
            c = check_controls(side, commands[side], CONTROLS)
            q = np.asarray(commands[side].quat_wxyz, dtype=float)
            poses[hand] = (np.asarray(commands[side].pos, dtype=float), q / np.linalg.norm(q))
            triggers[hand] = (c["engage"] >= 1.0, c["thumb_up"] >= 1.0, c["index_middle"] >= 1.0)
        return self.channels(poses, triggers, self._spine_quat)


def spine_facing(yaw_rad: float) -> np.ndarray:
    """The spine's orientation (wxyz) of an upright operator facing ``yaw_rad``."""
    return rpy_to_quat_wxyz(np.array([0.0, 0.0, yaw_rad]))
