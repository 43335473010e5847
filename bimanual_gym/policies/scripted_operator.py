"""A scripted operator that emits the same raw channels a person wearing the armbands would.

Per env step: the plan's desired hand poses (minimum-jerk between keyframes, Flash & Hogan 1985;
the profile 001 eq. 16 also uses) → the subject's motor noise → human-arm inverse kinematics →
segment orientations → IMU quaternions (mounting, noise, heading drift); the hands' separation
drift along the axis joining them (bimanual coordination, :mod:`.human_model`); the plan's
co-contraction and gestures → muscle activations → raw 200 Hz Myo samples → the armband's own
filtering and rectification (:class:`EmgFrontEnd`) → the envelopes in the action.

What the operator knows of the scene comes from :mod:`bimanual_gym.policies.perception`: at
``reset`` it glances at the task's objects (box, goal area) through its :class:`Vision` and
plans from what it saw; its hands start where they are (proprioception). One thing remains
knowledge rather than perception: the single-arm plans hold the closing gesture for as long as
the pads take to close at 000's α (the trained operator knows the interface's speed), instead
of watching the gap.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from bimanual_gym.channels import SIDES
from bimanual_gym.geometry import axis_angle_to_quat, quat_mul, rotvec_to_quat
from bimanual_gym.interface.arm_kinematics import SEGMENTS, arm_segments_from_hand
from bimanual_gym.interface.emg import (
    MYO_SAMPLE_RATE_HZ,
    EmgFrontEnd,
    EmgFrontEndConfig,
    synthesize_raw_emg,
)
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_armbands import ArmCalibration, MyoConfig, myo_layout
from bimanual_gym.policies.human_model import N_EMG, OperatorParams
from bimanual_gym.policies.perception import Vision, glance
from bimanual_gym.trajectory import min_jerk


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    if np.dot(a, b) < 0.0:
        b = -b
    dot = min(1.0, float(np.dot(a, b)))
    angle = np.arccos(dot)
    if angle < 1e-9:
        return a.copy()
    return (np.sin((1 - s) * angle) * a + np.sin(s * angle) * b) / np.sin(angle)


@dataclass(frozen=True)
class HandKey:
    """One arm at the end of a plan segment."""

    pos: np.ndarray
    quat_wxyz: np.ndarray
    cocontraction: float  # fraction of maximal co-contraction, drives the stiffness index
    gesture: Gesture = Gesture.REST


@dataclass(frozen=True)
class Keyframe:
    """Both arms reach ``hands`` after ``duration_s`` (minimum-jerk from the previous key)."""

    duration_s: float
    hands: dict[str, HandKey]


class Plan:
    """A sequence of keyframes, evaluated at any time: hand poses, speeds, muscle commands."""

    def __init__(self, start: dict[str, HandKey], keys: list[Keyframe]) -> None:
        self.start = start
        self.keys = keys
        self.ends = np.cumsum([k.duration_s for k in keys])
        self.duration_s = float(self.ends[-1]) if keys else 0.0

    def at(self, t: float) -> tuple[dict[str, HandKey], dict[str, float]]:
        """Desired hands at time ``t`` [s] and each hand's speed [m/s]."""
        if not self.keys or t <= 0.0:
            return self.start, dict.fromkeys(self.start, 0.0)
        i = int(np.searchsorted(self.ends, t))
        if i >= len(self.keys):
            return self.keys[-1].hands, dict.fromkeys(self.start, 0.0)
        prev = self.start if i == 0 else self.keys[i - 1].hands
        key = self.keys[i]
        t0 = self.ends[i] - key.duration_s
        s, ds = min_jerk((t - t0) / key.duration_s)
        hands, speeds = {}, {}
        for side, end in key.hands.items():
            a = prev[side]
            delta = end.pos - a.pos
            hands[side] = HandKey(
                pos=a.pos + s * delta,
                quat_wxyz=_slerp(a.quat_wxyz, end.quat_wxyz, s),
                cocontraction=a.cocontraction + s * (end.cocontraction - a.cocontraction),
                gesture=end.gesture,
            )
            speeds[side] = float(np.linalg.norm(delta)) * ds / key.duration_s
        return hands, speeds


class ScriptedOperator:
    """A simulated subject executing a task plan through the Myo channels.

    Usage::

        operator = ScriptedOperator(OperatorParams(), seed=0)
        env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator.myo_config())
        obs, info = env.reset(seed=0)
        operator.reset(env.unwrapped)
        action = operator.act()
    """

    def __init__(
        self,
        params: OperatorParams | None = None,
        seed: int | None = None,
        planner: Callable[..., Plan] | None = None,
    ) -> None:
        self.params = params or OperatorParams()
        self._seed = seed
        self.rng = np.random.default_rng(seed)
        # The perception and the hands' separation draw from streams of their own, so that the
        # motor, IMU and EMG noise of a seed stays the same whatever they draw.
        self._vision_rng = np.random.default_rng(None if seed is None else [seed, 12])
        self._separation_rng = np.random.default_rng(None if seed is None else [seed, 11])
        self.planner = planner
        self.layout = myo_layout()
        self._slices = {g.name: self.layout.slice(g.name) for g in self.layout.groups}
        self._front_end = EmgFrontEnd(EmgFrontEndConfig(n_channels=4 * N_EMG))
        self._gains = self.params.upper_arm_gains()
        self.plan: Plan | None = None
        self.t = 0.0
        self.dt = 0.02

    # -- calibration: what the subject does before the session (000 §IV-A) --------------------
    def calibration_recordings(self, seconds: float = 4.0) -> dict[str, dict[str, np.ndarray]]:
        """The stiffening trial and a labelled rest/fist/spread recording, per arm."""
        n = int(seconds * MYO_SAMPLE_RATE_HZ)
        rng = np.random.default_rng([0 if self._seed is None else self._seed, 7])
        out = {}
        for side in SIDES:
            ramp = np.clip(np.sin(np.linspace(0.0, np.pi, n)) * 1.1, 0.0, 1.0)
            upper = self.params.emg_rest + ramp[:, None] * self._gains[None, :]
            third = n // 3
            labels = np.repeat(
                [Gesture.REST, Gesture.FIST, Gesture.SPREAD], [third, third, n - 2 * third]
            )
            forearm = np.stack([self.params.forearm_pattern(Gesture(g)) for g in labels])
            raw = synthesize_raw_emg(np.hstack([upper, forearm]), rng)
            env = EmgFrontEnd(EmgFrontEndConfig(n_channels=2 * N_EMG)).process(raw)
            out[side] = {
                "upper_arm": env[:, :N_EMG],
                "forearm": env[:, N_EMG:],
                "labels": labels.astype(int),
            }
        return out

    def myo_config(self) -> MyoConfig:
        """The interface calibrated for this subject (anthropometry measured, EMG calibrated)."""
        rec = self.calibration_recordings()
        # settle_samples=0: the simulated subject's labels mark exactly what its muscles did
        # (no reaction time to a cue), so every sample counts.
        arms = {
            side: ArmCalibration.from_recordings(
                r["upper_arm"], r["forearm"], r["labels"], settle_samples=0
            )
            for side, r in rec.items()
        }
        return MyoConfig(anthropometry=self.params.anthropometry, **arms)

    # -- the session -----------------------------------------------------------------------------
    def reset(self, env, plan: Plan | None = None) -> None:
        """Look at the scene and plan the task (``plan`` overrides the planner)."""
        from bimanual_gym.policies.plans import RESTING_Z, SCENE_NAMES, plan_for

        self.dt = env.dt
        self.vision = Vision(self.params.vision, self._vision_rng)
        if plan is None:
            names = [
                n for n in SCENE_NAMES if n in {g.name for g in env.task.observation_layout.groups}
            ]
            self.scene = glance(env, self.vision, names, RESTING_Z)
            plan = (self.planner or plan_for(env.task))(env, self.params, self.scene)
        self.plan = plan
        self.t = 0.0
        self._noise = {side: np.zeros(3) for side in SIDES}
        # The separation error starts from its stationary distribution: the subject's hands are
        # not exactly matched at the start either.
        self._separation = self.params.separation_sd_m * float(
            self._separation_rng.standard_normal()
        )
        self._front_end.reset()
        self._shoulders = {s: self.params.anthropometry.shoulder_pos(s) for s in SIDES}

    @property
    def done(self) -> bool:
        """True once the whole plan has been executed (after the reaction delay, at the
        subject's movement speed)."""
        return self.plan is None or self.t >= self.execution_s

    @property
    def execution_s(self) -> float:
        """How long executing the plan takes this subject [s]."""
        p = self.params
        return self.plan.duration_s * p.movement_time_scale + p.reaction_delay_s

    def act(self, observation: np.ndarray | None = None) -> np.ndarray:
        """The 56 channels of the next operator sample."""
        if self.plan is None:
            raise RuntimeError("call reset(env) before act()")
        p = self.params
        hands, speeds = self.plan.at((self.t - p.reaction_delay_s) / p.movement_time_scale)
        action = np.empty(self.layout.size)
        alpha = np.exp(-self.dt / p.noise_correlation_s)
        yaw = axis_angle_to_quat(np.array([0.0, 0.0, 1.0]), p.imu_yaw_drift_rad_per_s * self.t)
        beta = np.exp(-self.dt / p.separation_correlation_s)
        self._separation = beta * self._separation + np.sqrt(1 - beta**2) * (
            p.separation_sd_m * float(self._separation_rng.standard_normal())
        )
        # Positive error: the hands further apart than planned, half each along their axis. It
        # acts while the hands grip (000 has no force feedback and the box hides how deep the
        # pads press); in free space the operator sees the pads and their gap and corrects it
        # (our choice: weighted by how far the planned co-contraction is from relaxed to grip).
        axis = hands["left"].pos - hands["right"].pos
        norm = float(np.linalg.norm(axis))
        axis = axis / norm if norm > 1e-6 else np.array([0.0, 1.0, 0.0])
        span = max(p.grasp_cocontraction - p.relaxed_cocontraction, 1e-6)
        gripping = np.mean(
            [
                np.clip((hands[s].cocontraction - p.relaxed_cocontraction) / span, 0.0, 1.0)
                for s in SIDES
            ]
        )
        error = gripping * self._separation
        apart = {"left": 0.5 * error * axis, "right": -0.5 * error * axis}
        activations = []
        for side in SIDES:
            key = hands[side]
            sigma = p.tremor_m + p.noise_per_speed * speeds[side] / p.movement_time_scale
            self._noise[side] = alpha * self._noise[side] + np.sqrt(1 - alpha**2) * sigma * (
                self.rng.standard_normal(3)
            )
            segments = arm_segments_from_hand(
                key.pos + self._noise[side] + apart[side],
                key.quat_wxyz,
                self._shoulders[side],
                p.anthropometry,
                side,
            )
            for segment, q in zip(SEGMENTS, segments, strict=True):
                noisy = quat_mul(rotvec_to_quat(self.rng.normal(0.0, p.imu_noise_rad, 3)), q)
                action[self._slices[f"{side}/{segment}_imu"]] = quat_mul(yaw, noisy)
            activations.append(p.emg_rest + key.cocontraction * self._gains)
            activations.append(p.forearm_pattern(key.gesture))
        # 200 Hz raw samples over this operator period, through the armbands' own filtering.
        n_raw = max(1, round(self.dt * MYO_SAMPLE_RATE_HZ))
        level = np.clip(np.concatenate(activations), 0.0, 1.0)
        raw = synthesize_raw_emg(np.broadcast_to(level, (n_raw, level.size)), self.rng)
        envelope = self._front_end.process(raw)[-1]
        for i, name in enumerate(
            f"{side}/{seg}_emg" for side in SIDES for seg in ("upper_arm", "forearm")
        ):
            action[self._slices[name]] = envelope[i * N_EMG : (i + 1) * N_EMG]
        self.t += self.dt
        return action
