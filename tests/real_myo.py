"""Synthetic recordings that look like a real subject's Myo armbands (issue 12), for tests.

Not data: a small generative model with the properties real recordings have and the simulated
operator lacks. Raw int8 samples at 200 Hz with a DC offset per pod, a noise floor at rest that
differs between pods (0.010-0.025 of full scale), gestures at the amplitudes real Myo armbands
reach (fists 0.10-0.16 of full scale, co-contraction 0.05-0.08 per upper-arm pod), antagonist
co-activation in every gesture, wrist flexion and extension that drive pods near the gestures'
ones, an armband put on rotated by any number of pods, and cues the subject follows a reaction
time late. Everything is drawn from the caller's seed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.emg import INT8_MAX, INT8_MIN, envelope
from bimanual_gym.interface.gestures import Gesture

RATE_HZ = 200.0
N = 8
# Motions a forearm armband sees: (centre pod before the armband's rotation, pod width).
MOTIONS = {
    "fist": (0.0, 1.0),  # finger flexors, palmar side
    "spread": (4.0, 1.0),  # finger extensors, dorsal side
    "wrist_flexion": (3.0, 1.0),  # wrist flexors, between (crosses th_max on the spread's pod)
    "wrist_extension": (6.5, 1.0),  # wrist extensors
}


def _bump(center: float, width: float) -> np.ndarray:
    pods = np.arange(N)
    ring = np.minimum((pods - center) % N, (center - pods) % N)
    return np.exp(-0.5 * (ring / width) ** 2)


@dataclass(frozen=True)
class RealSubject:
    """One session of one subject: what varies between real recordings."""

    seed: int
    rotation: int = 0  # forearm armband rotated by this many pods

    def _rng(self, *key: int) -> np.random.Generator:
        return np.random.default_rng([self.seed, self.rotation, *key])

    @property
    def rest_floor(self) -> np.ndarray:
        """Per-pod rectified noise at rest [full scale], forearm then upper arm, (2, 8)."""
        return self._rng(1).uniform(0.010, 0.025, (2, N))

    @property
    def dc_offset(self) -> np.ndarray:
        return self._rng(2).integers(-4, 5, (2, N))

    def forearm_level(self, motion: str) -> np.ndarray:
        """Rectified mean per pod while holding ``motion`` (or "rest") [full scale], (8,)."""
        rest = self.rest_floor[0]
        if motion == "rest":
            return rest
        center, width = MOTIONS[motion]
        gain = self._rng(3, list(MOTIONS).index(motion)).uniform(0.10, 0.16)
        antagonist = {"fist": "spread", "spread": "fist"}.get(motion)
        level = rest + gain * _bump(center, width)
        if antagonist is not None:  # co-activation of the antagonists, 25 % of the gesture
            c, w = MOTIONS[antagonist]
            level = level + 0.25 * gain * _bump(c, w)
        return np.roll(level, self.rotation)

    def upper_arm_level(self, cocontraction: float) -> np.ndarray:
        """Rectified mean per upper-arm pod at a co-contraction in [0, 1] [full scale], (8,)."""
        mvc = self._rng(4).uniform(0.05, 0.08, N)
        return self.rest_floor[1] + cocontraction * mvc

    def raw(self, levels: np.ndarray, armband: int, trial: int = 0) -> np.ndarray:
        """Raw int8 samples (T, 8) whose rectified mean follows ``levels`` (T, 8); each
        ``trial`` number draws its own noise."""
        rng = self._rng(5, armband, trial)
        sigma = levels * 128.0 * np.sqrt(0.5 * np.pi)
        samples = rng.standard_normal(levels.shape) * sigma + self.dc_offset[armband]
        return np.clip(np.rint(samples), INT8_MIN, INT8_MAX).astype(np.int8)

    def envelopes(self, levels: np.ndarray, armband: int, trial: int = 0) -> np.ndarray:
        """Through the documented front end (``interface.emg.envelope``)."""
        return envelope(self.raw(levels, armband, trial))


def cued(motions: list[tuple[str, float]], reaction_s: float = 0.25) -> tuple[list[str], list]:
    """Per sample (200 Hz): the motion the subject does, and the cue shown (reaction_s earlier)."""
    done, cue = [], []
    for motion, seconds in motions:
        cue += [motion] * int(seconds * RATE_HZ)
    lag = int(reaction_s * RATE_HZ)
    done = [cue[0]] * lag + cue[: len(cue) - lag]
    return done, cue


GESTURE_OF = {"rest": Gesture.REST, "fist": Gesture.FIST, "spread": Gesture.SPREAD}


def gesture_session(
    subject: RealSubject, repeats: int = 3, hold_s: float = 2.0, trial: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """A cued rest / fist / spread recording: (forearm envelopes (T, 8), labels (T,))."""
    seq = [(m, hold_s) for _ in range(repeats) for m in ("rest", "fist", "rest", "spread")]
    done, cue = cued(seq)
    levels = np.stack([subject.forearm_level(m) for m in done])
    labels = np.array([int(GESTURE_OF[m]) for m in cue])
    return subject.envelopes(levels, 0, trial), labels


def motion_recording(
    subject: RealSubject, motion: str, seconds: float = 3.0, trial: int = 0
) -> np.ndarray:
    """Forearm envelopes (T, 8) of one held motion ("rest" too), the front end's 0.5 s
    start-up cut off."""
    n = int((seconds + 0.5) * RATE_HZ)
    levels = np.tile(subject.forearm_level(motion), (n, 1))
    return subject.envelopes(levels, 0, 100 + trial)[int(0.5 * RATE_HZ) :]


def stiffening_trial(subject: RealSubject, seconds: float = 4.0) -> np.ndarray:
    """Upper-arm envelopes (T, 8): relaxed, a ramp to maximal co-contraction, relaxed."""
    n = int(seconds * RATE_HZ)
    ramp = np.clip(1.2 * np.sin(np.linspace(0.0, np.pi, n)), 0.0, 1.0)
    return subject.envelopes(np.stack([subject.upper_arm_level(c) for c in ramp]), 1, 200)


def rest_recording(subject: RealSubject, seconds: float = 3.0, trial: int = 0) -> np.ndarray:
    """Upper-arm envelopes (T, 8) of the relaxed arm, the front end's start-up cut off."""
    n = int((seconds + 0.5) * RATE_HZ)
    levels = np.tile(subject.upper_arm_level(0.0), (n, 1))
    return subject.envelopes(levels, 1, 300 + trial)[int(0.5 * RATE_HZ) :]
