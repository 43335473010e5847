"""The operator interface of 000 §IV-A: three Myo armbands per arm.

"The orientations and the muscles activity of the arms links were obtained using three Myo
armbands on each arm ... each armband provides eight sEMG signals" (000 §IV-A). Per arm the
action carries the IMU quaternion (wxyz) of the upper arm, forearm and hand, and the 8-channel
EMG envelopes (full-scale units, [0, 1]; :mod:`bimanual_gym.interface.emg` makes them from raw
Myo samples) of the upper-arm and forearm armbands. Decoding, per arm:

* hand pose from the three segment orientations, 000 eq. 1 (:func:`hand_pose_floats`);
* stiffness index s_a from the upper-arm envelopes, 000 eq. 2-3 (:func:`stiffness_index`);
* fist / spread / rest from two forearm channels, 000 §II-C (:class:`GestureRelay`).

Bad input (documented per channel kind; the channel names are listed in ``info["sensor_faults"]``
of the step where it happens):

* IMU quaternion (4 channels): a dropout when any component is non-finite or the norm is
  outside [0.5, 1.5] (a zero quaternion is a dead sensor); the segment then keeps its last valid
  orientation. Otherwise the quaternion is normalised, so the slightly non-unit quaternions of
  fixed-point sensors are accepted. Before the first valid sample a segment holds the posture
  of the task's home hand pose.
* EMG envelope (each channel on its own): a dropout when non-finite or outside [0, 1] (a spike
  beyond full scale); the channel keeps its last valid value (0 before the first).

Engage (bumpless start; not in 000, whose subjects start at the robots' pose). At an arm's first
sample with all three IMU segments valid, and again after its IMUs were out (any segment a
dropout) for ``ENGAGE_AFTER_DROPOUT_S`` or longer, the decoded hand pose does not jump to the
operator's: it moves from the pose it held (the home posture before the first sample, the last
pose during a dropout: where the reference, and so the robot, was) to the operator's live pose
along a minimum-jerk blend, ``p = p_0 + s(t/T) (p_op(t) - p_0)`` (orientation: the same fraction
of the rotation from q_0 to q_op(t)). T is the time a minimum-jerk move at peak speed
``ENGAGE_SPEED_M_S`` (and ``ENGAGE_ANGULAR_SPEED_RAD_S``) takes over the gap at the start,
``T = 1.875 max(d / v, θ / ω)`` (1.875: the profile's peak over mean speed); a gap one sample
covers (T <= the sample period) is taken at once.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from bimanual_gym.autonomy import IndependentDualArm
from bimanual_gym.channels import SIDES, ChannelLayout, quat, values
from bimanual_gym.geometry import quat_angle, quat_mul, rotvec_between, rotvec_to_quat
from bimanual_gym.interface.arm_kinematics import (
    Anthropometry,
    ImuMounting,
    arm_segments_from_hand,
    hand_pose_floats,
)
from bimanual_gym.interface.gestures import Gesture, GestureCalibration, GestureRelay
from bimanual_gym.interface.myo_state import (
    MyoArmState,
    myo_state_layout,
    myo_state_row,
)
from bimanual_gym.interface.operator_command import ArmCommand, Control, check_controls
from bimanual_gym.interface.stiffness import (
    calibrate_a_max,
    calibrate_rest_floor,
    stiffness_index,
)
from bimanual_gym.trajectory import min_jerk

SEGMENTS = ("upper_arm", "forearm", "hand")
EMG_CHANNELS = 8  # one Myo armband
# Myo IMU rate, 50 Hz: the operator channels arrive at the sensor rate (docs/architecture.md);
# the default of MyoConfig.sample_period_s, the one place the interface (and so the env, its
# physics substeps and its controllers) reads the operator period from.
MYO_SAMPLE_PERIOD_S = 0.02
# Nominal user without calibration: each upper-arm pod's envelope at maximal co-contraction is
# 0.0625 of full scale, so a_max = 8 x 0.0625 = 0.5 (eq. 2): the middle of the a_max of real Myo
# sessions through the front end of interface/emg.py, 0.4-0.67 (issue 12; the int8 raw stream
# uses a small part of its range). Real users: ArmCalibration.from_recordings.
NOMINAL_A_MAX = EMG_CHANNELS * 0.0625
# Engage (module docstring): peak speed of the blend, ISO 10218-1:2011 §5.6's "reduced speed"
# of a robot beside a person (250 mm/s); the angular one is ours (a 0.11 m palm turning at
# 1 rad/s moves its fingertips at about that speed).
ENGAGE_SPEED_M_S = 0.25
ENGAGE_ANGULAR_SPEED_RAD_S = 1.0
# Real Myo envelopes through interface/emg.py stay low: fists 0.10-0.16 of full scale, a whole
# arm's maximal co-contraction summing to 0.4-0.67 (issue 12's sessions). An envelope at or
# above half of full scale is no real reading (e.g. an env checker's uniform random actions:
# all 16 of an arm below it has odds 2^-16), so the uncalibrated-EMG warning ignores it.
REAL_EMG_CEILING = 0.5
# A dropout this long re-engages the arm: the stale-sample age of the input sources
# (inputs.source.DEFAULT_MAX_AGE_S), beyond which a held sample is no longer the operator's.
ENGAGE_AFTER_DROPOUT_S = 0.25
# What an agent commands per arm besides the hand pose (Interface.task_controls).
MYO_CONTROLS = (
    Control("stiffness", unit="s_a, 000 eq. 2"),
    Control("gesture", levels=3, unit="0 rest, 1 fist, 2 spread (000 §II-C)"),
)


@dataclass(frozen=True)
class ArmCalibration:
    """One arm's per-session calibration: a_max (000 eq. 2), the rest floor a_rest (an
    extension of 000: :func:`~bimanual_gym.interface.stiffness.calibrate_rest_floor`; 0 is
    000's eq. 2), gesture channels, IMU mounting."""

    a_max: float = NOMINAL_A_MAX
    gestures: GestureCalibration = field(default_factory=GestureCalibration)
    mounting: ImuMounting = field(default_factory=ImuMounting)
    a_rest: float = 0.0

    def __post_init__(self) -> None:
        if not (np.isfinite(self.a_max) and self.a_max > 0.0):
            raise ValueError(f"a_max must be finite and > 0, got {self.a_max}")
        if not (np.isfinite(self.a_rest) and 0.0 <= self.a_rest < self.a_max):
            raise ValueError(
                f"need 0 <= a_rest < a_max, got a_rest={self.a_rest}, a_max={self.a_max}: a "
                "resting level at or above the stiffening trial's is not a rest recording"
            )

    def upper_arm_total(self, stiffness_index: float) -> float:
        """Σ_i a_i [full-scale units] that decodes to ``stiffness_index`` (inverse of eq. 2
        with the rest floor)."""
        return self.a_rest + stiffness_index * (self.a_max - self.a_rest)

    @classmethod
    def from_recordings(
        cls,
        stiffening_upper_arm_emg: np.ndarray,
        gesture_forearm_emg: np.ndarray,
        gesture_labels: np.ndarray,
        mounting: ImuMounting | None = None,
        *,
        settle_samples: int | None = None,
        a_max_hold_samples: int = 1,
        rest_upper_arm_emg: np.ndarray | None = None,
        other_motions: Sequence[np.ndarray] = (),
        label_convention: Mapping[int, Gesture | str] | None = None,
    ) -> ArmCalibration:
        """Calibrate from 000 §IV-A's stiffening trial and a labelled gesture recording
        (``settle_samples``: see :func:`~bimanual_gym.interface.gestures.calibrate_gestures`,
        None: its default; ``a_max_hold_samples``: ``hold_samples`` of
        :func:`~bimanual_gym.interface.stiffness.calibrate_a_max`; ``rest_upper_arm_emg``
        (T, 8): the upper-arm envelopes of the relaxed arm, for the rest floor a_rest; None:
        no floor, 000's eq. 2; ``other_motions`` and ``label_convention``: those of
        :func:`~bimanual_gym.interface.gestures.calibrate_gestures`)."""
        from bimanual_gym.interface.gestures import SETTLE_SAMPLES, calibrate_gestures

        return cls(
            a_rest=0.0 if rest_upper_arm_emg is None else calibrate_rest_floor(rest_upper_arm_emg),
            a_max=calibrate_a_max(stiffening_upper_arm_emg, a_max_hold_samples),
            gestures=calibrate_gestures(
                gesture_forearm_emg,
                gesture_labels,
                settle_samples=SETTLE_SAMPLES if settle_samples is None else settle_samples,
                other_motions=other_motions,
                label_convention=label_convention,
            ),
            mounting=mounting or ImuMounting(),
        )


@dataclass(frozen=True)
class MyoConfig:
    """Everything the interface model knows about the user; ``engage``: the bumpless engage of
    the module docstring (False: the decoded pose is the operator's from the first sample).
    ``sample_period_s``: the period the channels arrive at [s] (the Myo's 50 Hz; another rate
    for a resampled or different stream), which is the env's operator step."""

    anthropometry: Anthropometry = field(default_factory=Anthropometry)
    left: ArmCalibration = field(default_factory=ArmCalibration)
    right: ArmCalibration = field(default_factory=ArmCalibration)
    engage: bool = True
    sample_period_s: float = MYO_SAMPLE_PERIOD_S

    def __post_init__(self) -> None:
        if not (math.isfinite(self.sample_period_s) and self.sample_period_s > 0.0):
            raise ValueError(f"MyoConfig.sample_period_s must be > 0, got {self.sample_period_s}")

    def arm(self, side: str) -> ArmCalibration:
        if side not in SIDES:
            raise ValueError(f"unknown side {side!r}; valid sides: {SIDES}")
        return getattr(self, side)


def _emg_uncalibrated(calibration: ArmCalibration) -> bool:
    """Is an arm's EMG decoded with the nominal values (no per-session calibration)?"""
    return (
        calibration.a_max == NOMINAL_A_MAX
        and calibration.a_rest == 0.0
        and calibration.gestures == GestureCalibration()
    )


def myo_layout() -> ChannelLayout:
    """The action layout: per arm 3 IMU quaternions then 2 x 8 EMG envelopes (56 channels)."""
    groups = []
    for side in SIDES:
        groups += [quat(f"{side}/{segment}_imu") for segment in SEGMENTS]
        groups += [
            values(
                f"{side}/{segment}_emg", EMG_CHANNELS, 0.0, 1.0, "emg", unit="envelope, full scale"
            )
            for segment in ("upper_arm", "forearm")
        ]
    return ChannelLayout(groups)


class MyoArmbands:
    """Operator channels of three Myo armbands per arm → :class:`MyoArmState` per arm."""

    sides = SIDES

    def __init__(self, config: MyoConfig | None = None) -> None:
        self.config = config or MyoConfig()
        self.sample_period_s = self.config.sample_period_s
        self.layout = myo_layout()
        self.action_names = self.layout.names
        # Per side: the three IMU quaternions (contiguous), then upper-arm and forearm EMG.
        self._side_slices = {
            side: (
                slice(
                    self.layout.slice(f"{side}/upper_arm_imu").start,
                    self.layout.slice(f"{side}/hand_imu").stop,
                ),
                self.layout.slice(f"{side}/upper_arm_emg"),
                self.layout.slice(f"{side}/forearm_emg"),
            )
            for side in SIDES
        }
        self._calibration = {side: self.config.arm(side) for side in SIDES}
        self._quat_starts = [
            self.layout.slice(g.name).start for g in self.layout.groups if g.kind == "quat"
        ]
        self._emg_channels = self.layout.indices("emg").tolist()
        self._identity_mounting = {
            side: self.config.arm(side).mounting == ImuMounting() for side in SIDES
        }
        self._relays = {side: GestureRelay(self.config.arm(side).gestures) for side in SIDES}
        # Uncalibrated arms are watched for EMG that looks real (see _warn_if_uncalibrated).
        self._uncalibrated = [side for side in SIDES if _emg_uncalibrated(self.config.arm(side))]
        self._last_emg: dict[str, list[float]] = {}
        self._shoulders = {side: self.config.anthropometry.shoulder_pos(side) for side in SIDES}
        self._shoulder_xyz = {side: pos.tolist() for side, pos in self._shoulders.items()}
        self._held: list[float] = [0.0] * self.layout.size
        self.state_layout = ChannelLayout(
            g for side in SIDES for g in myo_state_layout(side).groups
        )
        self.feedback_layout = ChannelLayout([])  # armbands render nothing
        self.reset()

    def default_autonomy(self) -> IndependentDualArm:
        """Independent dual-arm tele-impedance (000 eq. 4-7)."""
        return IndependentDualArm()

    def state_vector(self, state: Mapping[str, MyoArmState] | None) -> np.ndarray:
        """The decoded state as ``state_layout`` numbers; before the first step, a relaxed
        operator at the home hand poses."""
        if state is None:
            return np.array(
                [
                    v
                    for side in SIDES
                    for v in (*self._home[side][0], *self._home[side][1], 0.0, 0.0)
                ],
                dtype=float,
            )
        if state is self._decoded[0]:  # the states of the last decode: their row is at hand
            return np.array(self._decoded[1])
        return np.array([v for side in SIDES for v in myo_state_row(state[side])])

    def feedback(self, env: object) -> np.ndarray:
        return np.zeros(0)

    def action_for(self, hand_poses: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
        """Channels of a relaxed operator (EMG 0) holding each hand at (pos, quat_wxyz).

        The segment orientations come from the human-arm inverse kinematics and are turned
        into what each arm's armbands read through its calibrated IMU mounting
        (:meth:`ImuMounting.sensor_quat`), so decoding this action gives back ``hand_poses``
        (for reachable poses) for a calibrated subject too.
        """
        relaxed = {"stiffness": 0.0, "gesture": float(Gesture.REST)}
        return self.channels_for(
            None, {side: ArmCommand(*hand_poses[side], relaxed) for side in SIDES}
        )

    def task_controls(self, side: str) -> tuple[Control, ...]:
        """Per arm besides the hand pose: the stiffness index s_a and the gesture."""
        self.config.arm(side)  # validates the side
        return MYO_CONTROLS

    def operator_command(self, env: object = None) -> dict[str, ArmCommand]:
        """The decoded state of the last step as commands (before any: relaxed, at home)."""
        states = self._decoded[0]
        if states is None:
            return {
                side: ArmCommand(np.array(pos), np.array(quat), {"stiffness": 0.0, "gesture": 0.0})
                for side, (pos, quat) in self._home.items()
            }
        return {
            side: ArmCommand(
                s.hand_pos,
                s.hand_quat_wxyz,
                {"stiffness": s.stiffness_index, "gesture": float(s.gesture)},
            )
            for side, s in states.items()
        }

    def channels_for(self, env: object, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The channels of a perfect operator meaning ``commands`` (one per side).

        * IMUs: the human-arm inverse kinematics of the hand pose (inverse of 000 eq. 1), then
          each sensor's reading through the calibrated mounting (:meth:`ImuMounting.sensor_quat`).
        * Upper-arm EMG: every channel at (a_rest + s_a (a_max - a_rest)) / 8
          (:meth:`ArmCalibration.upper_arm_total`), so eq. 2 with the rest floor gives back s_a;
          a channel cannot exceed full scale, so where that total passes 8 it saturates.
        * Forearm EMG: :meth:`GestureCalibration.envelope_for` of the arm's calibration (its
          resting level, plus the gesture's pattern with its dominant channel at 2 th_max, above
          the relay's resting threshold of 000 §II-C), so the gesture is recognised in the same
          sample.

        ``env`` is not needed (the interface's own calibration says everything).
        """
        action = np.zeros(self.layout.size)
        for side in SIDES:
            command = commands[side]
            controls = check_controls(side, command, MYO_CONTROLS)
            calibration = self._calibration[side]
            segments = arm_segments_from_hand(
                command.pos,
                command.quat_wxyz,
                self._shoulders[side],
                self.config.anthropometry,
                side,
            )
            for seg, q in zip(SEGMENTS, segments, strict=True):
                if not self._identity_mounting[side]:
                    q = calibration.mounting.sensor_quat(q, seg)
                action[self.layout.slice(f"{side}/{seg}_imu")] = q
            level = calibration.upper_arm_total(controls["stiffness"]) / EMG_CHANNELS
            action[self.layout.slice(f"{side}/upper_arm_emg")] = min(1.0, level)
            gesture = calibration.gestures.envelope_for(Gesture(int(controls["gesture"])))
            action[self.layout.slice(f"{side}/forearm_emg")] = np.clip(gesture, 0.0, 1.0)
        return action

    def reset(
        self, home_hand_poses: Mapping[str, tuple[np.ndarray, np.ndarray]] | None = None
    ) -> None:
        """Forget held values; a dead sensor then holds the posture of ``home_hand_poses``."""
        if home_hand_poses is None:
            held = np.zeros(self.layout.size)
            for side in SIDES:
                mounting = self._calibration[side].mounting
                for seg in SEGMENTS:  # the readings of segments at the identity orientation
                    held[self.layout.slice(f"{side}/{seg}_imu")] = mounting.sensor_quat(
                        np.array([1.0, 0.0, 0.0, 0.0]), seg
                    )
            identity = [1.0, 0.0, 0.0, 0.0] * len(SEGMENTS)
            home_hand_poses = {
                side: hand_pose_floats(
                    self._shoulder_xyz[side], identity, self.config.anthropometry
                )
                for side in SIDES
            }
        else:
            held = self.action_for(home_hand_poses)
        self._home = {side: (list(p), list(q)) for side, (p, q) in home_hand_poses.items()}
        self._held = held.tolist()
        for relay in self._relays.values():
            relay.reset()
        self._decoded: tuple[object, list[float]] = (None, [])
        # Engage state per side (module docstring): ever live, samples since last live, the
        # pose decoded last, and the blend in progress (p_0, q_0, elapsed [s], T [s]) or None.
        self._live = dict.fromkeys(SIDES, False)
        self._out = dict.fromkeys(SIDES, 0)
        self._last_pose = {side: (list(p), list(q)) for side, (p, q) in self._home.items()}
        self._engage: dict[str, list | None] = dict.fromkeys(SIDES, None)
        self._bad_quats: list[int] = []  # first channels of the IMU quaternions out this sample

    def sanitize(self, action: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Replace dropouts by held values (see the module docstring); returns (clean, faults)."""
        values, faults = self._sanitized_floats(action)
        return np.array(values), faults

    def _sanitized_floats(self, action: np.ndarray) -> tuple[list[float], tuple[str, ...]]:
        # Plain floats: 56 channels are too few for numpy to pay off, and this runs every step.
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.layout.size,):
            raise ValueError(f"action must have shape ({self.layout.size},), got {a.shape}")
        values = a.tolist()
        held = self._held
        bad: list[int] = []
        bad_quats = self._bad_quats = []
        for i in self._quat_starts:
            w, x, y, z = values[i : i + 4]
            n2 = w * w + x * x + y * y + z * z  # inf or NaN for non-finite input
            if 0.25 <= n2 <= 2.25:  # norm in [0.5, 1.5]; False for NaN
                n = math.sqrt(n2)
                values[i : i + 4] = (w / n, x / n, y / n, z / n)
            else:
                values[i : i + 4] = held[i : i + 4]
                bad += range(i, i + 4)
                bad_quats.append(i)
        for i in self._emg_channels:
            if not 0.0 <= values[i] <= 1.0:  # False for NaN
                values[i] = held[i]
                bad.append(i)
        self._held = values
        if not bad:
            return values, ()
        return values, tuple(self.action_names[i] for i in sorted(bad))

    def _engaged_pose(
        self, side: str, imu: slice, pos: list[float], quat_wxyz: list[float]
    ) -> tuple[list[float], list[float]]:
        """The hand pose after the engage blend (module docstring); updates its state."""
        live = not any(imu.start <= i < imu.stop for i in self._bad_quats)
        if live:
            out = self._out[side]
            if not self._live[side] or out * self.sample_period_s >= ENGAGE_AFTER_DROPOUT_S:
                p0, q0 = self._last_pose[side]
                gap = math.dist(p0, pos)
                turn = quat_angle(np.array(q0), np.array(quat_wxyz))
                duration = 1.875 * max(gap / ENGAGE_SPEED_M_S, turn / ENGAGE_ANGULAR_SPEED_RAD_S)
                if duration > self.sample_period_s:
                    self._engage[side] = [p0, q0, 0.0, duration]
            self._live[side], self._out[side] = True, 0
        else:
            self._out[side] += 1
        blend = self._engage[side]
        if blend is not None:
            p0, q0, elapsed, duration = blend
            elapsed += self.sample_period_s
            if elapsed >= duration:
                self._engage[side] = None
            else:
                blend[2] = elapsed
                s, _ = min_jerk(elapsed / duration)
                pos = [a + s * (b - a) for a, b in zip(p0, pos, strict=True)]
                q0 = np.array(q0)
                turn = rotvec_between(np.array(quat_wxyz), q0)
                quat_wxyz = quat_mul(rotvec_to_quat(s * turn), q0).tolist()
        self._last_pose[side] = (pos, quat_wxyz)
        return pos, quat_wxyz

    def _warn_if_uncalibrated(self, values: list[float]) -> None:
        """Warn once when an arm on the nominal EMG calibration gets EMG that looks real.

        Looks real: every one of the arm's 16 envelopes is non-zero, below
        ``REAL_EMG_CEILING`` and changed since the last sample, and neither armband's 8 are all
        equal — the noise of real electrodes at the low levels a Myo reads. The
        channels a gamepad or SpaceMouse makes (``inputs.teleop``: equal upper-arm envelopes,
        held between button presses) never do. The nominal a_max and thresholds fit a typical
        real Myo (module constants), not a given subject: amplitudes differ between people and
        sessions by a factor of several.
        """
        for side in list(self._uncalibrated):
            _, upper, forearm = self._side_slices[side]
            emg = values[upper] + values[forearm]
            last = self._last_emg.get(side)
            self._last_emg[side] = emg
            if (
                last is None
                or min(emg) <= 0.0
                or max(emg) >= REAL_EMG_CEILING
                or any(a == b for a, b in zip(emg, last, strict=True))
                or len(set(emg[:EMG_CHANNELS])) == 1
                or len(set(emg[EMG_CHANNELS:])) == 1
            ):
                continue
            warnings.warn(
                f"MyoArmbands: the {side} arm runs on the nominal EMG calibration (a_max "
                f"{NOMINAL_A_MAX}, gesture thresholds of a typical Myo) but its EMG looks like a "
                "real sensor's; calibrate the subject (ArmCalibration.from_recordings, "
                "docs/inputs.md) or the stiffness and gestures will not be theirs",
                UserWarning,
                stacklevel=3,
            )
            self._uncalibrated = []  # once per interface
            return

    @property
    def engaging(self) -> dict[str, bool]:
        """Per side: is the engage blend (module docstring) in progress?"""
        return {side: self._engage[side] is not None for side in SIDES}

    def decode(self, action: np.ndarray) -> tuple[dict[str, MyoArmState], tuple[str, ...]]:
        """One operator sample → (state per arm, names of the channels that were dropouts)."""
        values, faults = self._sanitized_floats(action)
        if self._uncalibrated:
            self._warn_if_uncalibrated(values)
        anthropometry = self.config.anthropometry
        states, row = {}, []
        for side, (imu, upper_emg, forearm_emg) in self._side_slices.items():
            calibration = self._calibration[side]
            quats = values[imu]
            if not self._identity_mounting[side]:
                mounting = calibration.mounting
                quats = [
                    c
                    for k, segment in enumerate(SEGMENTS)
                    for c in mounting.segment_quat(np.array(quats[4 * k : 4 * k + 4]), segment)
                ]
            pos, quat_wxyz = hand_pose_floats(self._shoulder_xyz[side], quats, anthropometry)
            if self.config.engage:
                pos, quat_wxyz = self._engaged_pose(side, imu, pos, quat_wxyz)
            gestures = calibration.gestures
            forearm = values[forearm_emg]
            s_a = stiffness_index(values[upper_emg], calibration.a_max, calibration.a_rest)
            gesture = self._relays[side].update(
                forearm[gestures.extend_channel], forearm[gestures.close_channel], forearm
            )
            states[side] = MyoArmState(
                hand_pos=np.array(pos),
                hand_quat_wxyz=np.array(quat_wxyz),
                stiffness_index=s_a,
                gesture=gesture,
            )
            row += (*pos, *quat_wxyz, s_a, float(gesture))  # myo_state_row's order
        self._decoded = (states, row)
        return states, faults
