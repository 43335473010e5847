"""A simulated human operator's body and sensors: the parameters of its imperfection.

Everything a real operator does to the channels that a plan does not: reaction delay, motor
noise that grows with movement speed, IMU noise and drift, armband placement, muscle gains and
anthropometry. A population of simulated subjects is a list of :class:`OperatorParams`
(:func:`sample_population`).

Sources of the default values (typical adults, not fitted to 000's five subjects):

* reaction delay 0.25 s: simple visual reaction time of adults is 0.2-0.3 s.
* motor noise: the signal-dependent noise of Harris & Wolpert (Nature 394, 1998): the std of the
  hand's deviation grows in proportion to its speed; 2 % of the distance covered per second of
  movement plus 1.5 mm of postural tremor, correlated over 0.15 s.
* IMU: Myo's fused orientation, 0.3° noise per sample and a heading (yaw) drift of 0.5°/min,
  the order of consumer MEMS IMUs without a magnetometer.
* EMG: the upper-arm envelope at maximal co-contraction of 0.35 of full scale per channel with
  ±20 % spread between channels; gestures drive the forearm pods under the flexors (fist) and
  the extensors (spread), 0.30 above a resting level of 0.03.
* bimanual coordination (issue 14; 000 §I names "the cognitive load of coordinating two hands"
  as what the single-arm strategy removes): the distance between the two hands is held by
  position sense alone (000's operator has no force feedback, and the box hides how far the
  pads press into it), and matching one hand's position to the other's is imprecise:
  contralateral elbow position-matching errors of healthy adults are 2-4° (Goble 2010,
  *Proprioceptive acuity assessment via joint position matching*, Phys. Ther. 90:1176; Adamo &
  Martin 2009, *Position sense asymmetry*, Exp. Brain Res. 192:87). 3° over the 0.35 m from
  elbow to palm is 1.8 cm: the standard deviation of the hands' separation error along the
  axis joining them. Without vision of the hands the held position drifts over tens of seconds
  (Wann & Ibrahim 1992, *Does limb proprioception drift?*, Exp. Brain Res. 91:162; Brown,
  Rosenbaum & Sainburg 2003, *Limb position drift*, J. Neurophysiol. 90:3105); the error is an
  Ornstein-Uhlenbeck process with a 10 s correlation time (our choice within that range). It
  acts while the hands grip (in free space the operator sees the pads and corrects the gap:
  our choice), whatever the strategy; it matters where the task depends on the hands'
  separation: the dual-arm squeeze (000 §III-A), not the single-arm strategy, where the robot
  holds the distance between the end effectors (000 eq. 13-14) and the left hand rests.
* vision: :class:`bimanual_gym.policies.perception.VisionParams` (sources there).

:data:`PARAMETER_SOURCES` says for every parameter whether it comes from the literature, is our
choice, was tuned so that the scripted plans work, or was calibrated (fitted to a paper's
outcome); no parameter of this model is fitted to 000's results.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from bimanual_gym.interface.arm_kinematics import Anthropometry
from bimanual_gym.interface.gestures import DEFAULT_CLOSE_CHANNEL, DEFAULT_EXTEND_CHANNEL, Gesture
from bimanual_gym.policies.parameters import scale_parameter
from bimanual_gym.policies.perception import VisionParams

N_EMG = 8


@dataclass(frozen=True)
class OperatorParams:
    """One simulated subject. Lengths [m], times [s], angles [rad], EMG in full-scale units."""

    anthropometry: Anthropometry = field(default_factory=Anthropometry)
    reaction_delay_s: float = 0.25
    movement_time_scale: float = 1.0  # > 1: slower, more careful movements
    tremor_m: float = 0.0015
    noise_per_speed: float = 0.02  # [m of std per m/s of hand speed]
    noise_correlation_s: float = 0.15
    imu_noise_rad: float = math.radians(0.3)
    imu_yaw_drift_rad_per_s: float = math.radians(0.5) / 60.0
    mvc_envelope: float = 0.35
    emg_channel_spread: float = 0.2
    emg_rest: float = 0.03
    gesture_envelope: float = 0.30
    armband_rotation: int = 0  # forearm armband rotated by this many pods
    grasp_cocontraction: float = 0.6  # fraction of maximal co-contraction while holding
    relaxed_cocontraction: float = 0.10
    # How far inside the box faces the operator presses. Tuned, not measured (000 gives no
    # squeeze; a parameter for issue 14's sensitivity table). 5 cm: with the references' velocity
    # fed forward (control/impedance.py) the arms follow the hands' motor noise instead of
    # low-passing it behind a 0.26 s lag, and 4 cm then lost the grip in 20 of 50 BoxPickPlace
    # episodes (both pads' force dropping to 0 as the hands' independent noise parted them).
    squeeze_depth_m: float = 0.05
    # The hands' separation error (bimanual coordination, module docstring): std along the axis
    # joining the hands [m] and its correlation time [s].
    separation_sd_m: float = 0.018
    separation_correlation_s: float = 10.0
    vision: VisionParams = field(default_factory=VisionParams)
    seed: int = 0  # the subject's fixed traits (channel gains)

    def __post_init__(self) -> None:
        positive = (
            "movement_time_scale",
            "noise_correlation_s",
            "separation_correlation_s",
            "mvc_envelope",
            "gesture_envelope",
        )
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f"OperatorParams.{name} must be > 0, got {getattr(self, name)}")
        non_negative = (
            "reaction_delay_s",
            "tremor_m",
            "noise_per_speed",
            "imu_noise_rad",
            "imu_yaw_drift_rad_per_s",
            "emg_channel_spread",
            "emg_rest",
            "squeeze_depth_m",
            "separation_sd_m",
        )
        for name in non_negative:
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"OperatorParams.{name} must be >= 0, got {getattr(self, name)}")
        for name in ("grasp_cocontraction", "relaxed_cocontraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"OperatorParams.{name} must lie in [0, 1]")
        if self.emg_rest + max(self.mvc_envelope, self.gesture_envelope) > 0.5:
            # Beyond 0.5 the int8 raw signal clips and the envelope saturates (interface.emg).
            raise ValueError("emg_rest + mvc/gesture envelope must stay <= 0.5 of full scale")

    def upper_arm_gains(self) -> np.ndarray:
        """Envelope of each upper-arm channel at maximal co-contraction (fixed per subject)."""
        rng = np.random.default_rng([self.seed, 1])
        spread = rng.uniform(-self.emg_channel_spread, self.emg_channel_spread, N_EMG)
        return self.mvc_envelope * (1.0 + spread) / (1.0 + self.emg_channel_spread)

    def forearm_pattern(self, gesture: Gesture) -> np.ndarray:
        """Forearm envelopes of a held gesture; the armband rotation shifts the pods."""
        pattern = np.full(N_EMG, self.emg_rest)
        if gesture == Gesture.REST:
            return pattern
        center = DEFAULT_CLOSE_CHANNEL if gesture == Gesture.FIST else DEFAULT_EXTEND_CHANNEL
        pods = np.arange(N_EMG)
        ring = np.minimum((pods - center) % N_EMG, (center - pods) % N_EMG)
        pattern += self.gesture_envelope * np.exp(-0.5 * ring**2 / 0.6**2)
        return np.roll(pattern, self.armband_rotation)


# Where each parameter's default comes from (module docstring for the references). Kinds:
# "literature" (a published measurement of people), "choice" (ours, where no source fixes it),
# "tuned" (set so that the scripted plans do the tasks, not to any paper's result) and
# "calibrated" (fitted to a paper's outcome: none in this model). The study's sensitivity table
# (bimanual_gym.studies.strategies_000.sensitivity) varies every one of them by ±50 %.
PARAMETER_SOURCES: dict[str, tuple[str, str]] = {
    "separation_sd_m": ("literature", "contralateral position matching, Goble 2010"),
    "separation_correlation_s": ("choice", "proprioceptive drift over tens of seconds"),
    "squeeze_depth_m": ("tuned", "how far inside the box faces the hands press (000: none)"),
    "grasp_cocontraction": ("tuned", "fraction of maximal co-contraction while holding"),
    "tremor_m": ("literature", "postural tremor of the hand, about 1.5 mm"),
    "noise_per_speed": ("literature", "signal-dependent noise, Harris & Wolpert 1998"),
    "reaction_delay_s": ("literature", "simple visual reaction time of adults, 0.2-0.3 s"),
    "movement_time_scale": ("choice", "1 = the plans' durations; the population spreads it"),
    "vision.depth_fraction": ("literature", "depth thresholds, Cutting & Vishton 1995"),
    "vision.direction_floor_rad": ("literature", "foveal positional acuity"),
    "vision.eccentricity_fraction": ("literature", "Levi et al. 1985; White et al. 1992"),
    "vision.delay_s": ("literature", "visuomotor delay, Saunders & Knill 2003"),
    "vision.fixation_s": ("literature", "fixation duration, Henderson 2003"),
    "noise_correlation_s": ("choice", "motor noise correlated over 0.15 s"),
    "imu_noise_rad": ("literature", "MEMS IMU orientation noise, 0.3° per sample"),
    "imu_yaw_drift_rad_per_s": ("literature", "MEMS IMU heading drift without magnetometer"),
    "mvc_envelope": ("choice", "Myo envelope at maximal co-contraction, 0.35 of full scale"),
    "emg_channel_spread": ("choice", "±20 % gain spread between electrodes"),
    "emg_rest": ("choice", "resting envelope 0.03 of full scale"),
    "gesture_envelope": ("choice", "forearm envelope of a held gesture, 0.30 above rest"),
    "relaxed_cocontraction": ("choice", "fraction of maximal co-contraction at rest"),
}


def scaled(params: OperatorParams, name: str, factor: float) -> OperatorParams:
    """``params`` with the parameter ``name`` (a key of :data:`PARAMETER_SOURCES`;
    ``vision.x`` for the vision's) multiplied by ``factor``. Unknown names fail with the list."""
    if name not in PARAMETER_SOURCES:
        raise KeyError(f"no human-model parameter {name!r}; have: {list(PARAMETER_SOURCES)}")
    limit = None
    if name in ("grasp_cocontraction", "relaxed_cocontraction"):
        limit = 1.0
    if name in ("mvc_envelope", "gesture_envelope"):  # the int8 signal clips beyond 0.5
        limit = 0.5 - params.emg_rest
    return scale_parameter(params, name, factor, limit)


def sample_population(
    n: int, rng: np.random.Generator, base: OperatorParams | None = None
) -> list[OperatorParams]:
    """``n`` subjects varying in anthropometry (±6 % stature), skill (noise, speed, delay),
    grip habit and armband placement around ``base`` (every spread is relative to ``base``'s
    value, so scaling a parameter of ``base`` scales the whole population's)."""
    base = base or OperatorParams()
    subjects = []
    for i in range(n):
        scale = float(rng.uniform(0.94, 1.06))
        a = base.anthropometry
        anthropometry = replace(
            a,
            upper_arm_m=a.upper_arm_m * scale,
            forearm_m=a.forearm_m * scale,
            hand_m=a.hand_m * scale,
            shoulder_width_m=a.shoulder_width_m * scale,
        )
        skill = float(rng.uniform(0.0, 1.0))  # 0: novice, 1: expert
        subjects.append(
            replace(
                base,
                anthropometry=anthropometry,
                reaction_delay_s=base.reaction_delay_s * float(rng.uniform(0.72, 1.4)),
                movement_time_scale=base.movement_time_scale * (1.4 - 0.5 * skill),
                tremor_m=base.tremor_m * (1.5 - skill),
                noise_per_speed=base.noise_per_speed * (1.6 - skill),
                # Grip habits spread around the base subject's (0.6, 5 cm by default).
                grasp_cocontraction=min(
                    1.0, base.grasp_cocontraction * float(rng.uniform(0.75, 1.25))
                ),
                squeeze_depth_m=base.squeeze_depth_m * float(rng.uniform(0.8, 1.2)),
                armband_rotation=int(rng.integers(0, N_EMG)),
                seed=int(rng.integers(0, 2**31)) + i,
            )
        )
    return subjects
