"""The Phantom Omni's joint map to the right arm (003 §IV-C.2, eq. 14-15): the device only.

Joint map q_d = E q_p + f (003 eq. 14-15): E is 7×6 with one ±1 per column, the Omni's six
joints go to Baxter's s0, s1, e1, w0, w1, w2 in order, and the third row (Baxter's e0, q3 of 003
Fig. 2) is zero, so e0 is held at f_3. The map is absolute (003: the operator feels "as if the
haptic device was the robotic arm itself"), so it is not re-anchored. What the Omni renders (the
filtered, scaled F/T force) is the haptic assistance's:
:mod:`bimanual_gym.wrappers.haptic_assistance`. Bad input:
:mod:`~bimanual_gym.interface.haptic.dropouts`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.haptic.channels import (
    BAXTER_HELD_JOINT,
    BAXTER_JOINTS,
    BAXTER_NEUTRAL_Q_RAD,
    BUTTON_PRESSED_AT,
    OMNI_BUTTONS,
    OMNI_CENTRE_RAD,
    OMNI_JOINT_RANGES_RAD,
    OMNI_JOINTS,
    OMNI_TO_BAXTER,
    omni_layout,
)
from bimanual_gym.interface.haptic.dropouts import hold_dropouts


def omni_map_matrix(signs: tuple[int, ...]) -> np.ndarray:
    """E of 003 eq. 15, shape (7, 6): E[OMNI_TO_BAXTER[j], j] = signs[j], row 3 (e0) zero."""
    E = np.zeros((len(BAXTER_JOINTS), OMNI_JOINTS))
    E[list(OMNI_TO_BAXTER), range(OMNI_JOINTS)] = signs
    return E


def omni_joint_map(q_omni_rad: np.ndarray, E: np.ndarray, f_rad: np.ndarray) -> np.ndarray:
    """q_d = E q_p + f, 003 eq. 15: 6 Omni joint angles [rad] → 7 Baxter joint targets [rad]."""
    return E @ np.asarray(q_omni_rad, dtype=float) + f_rad


def _default_omni_offset() -> tuple[float, ...]:
    """f that maps the middle of the Omni's ranges to Baxter's neutral posture (signs +1)."""
    E = omni_map_matrix((1,) * OMNI_JOINTS)
    return tuple(float(v) for v in np.array(BAXTER_NEUTRAL_Q_RAD) - E @ OMNI_CENTRE_RAD)


@dataclass(frozen=True)
class OmniConfig:
    """Parameters of the Omni joint map (003 eq. 15).

    003 fixes the structure of E (±1 per joint pair, zero third row) but not its signs nor f.
    Ours: ``signs`` all +1 — the sign depends on how each device's joint angles are zeroed and
    oriented, which 003 does not give; flip one when a joint moves the wrong way for a given
    device driver. ``offset_rad`` (f, 7 values, f_3 the held e0 angle) maps the middle of the
    Omni's joint ranges to Baxter's neutral posture; :meth:`centred` rebuilds it for other signs.
    The force feedback's parameters are the assistance's:
    :class:`~bimanual_gym.interface.haptic.filters.OmniFeedbackConfig`.
    """

    signs: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
    offset_rad: tuple[float, ...] = _default_omni_offset()

    def __post_init__(self) -> None:
        if len(self.signs) != OMNI_JOINTS or any(s not in (1, -1) for s in self.signs):
            raise ValueError(f"signs must be {OMNI_JOINTS} values of +1 or -1, got {self.signs!r}")
        f = np.asarray(self.offset_rad, dtype=float)
        if f.shape != (len(BAXTER_JOINTS),) or not np.all(np.isfinite(f)):
            raise ValueError(f"offset_rad must be 7 finite angles [rad], got {self.offset_rad!r}")

    @classmethod
    def centred(cls, signs: tuple[int, ...], held_e0_rad: float = 0.0) -> OmniConfig:
        """Config whose f maps the middle of the Omni ranges to Baxter's neutral posture."""
        neutral = np.array(BAXTER_NEUTRAL_Q_RAD)
        neutral[BAXTER_HELD_JOINT] = held_e0_rad
        return cls.centred_at(tuple(neutral), signs)

    @classmethod
    def centred_at(
        cls, q_rad: tuple[float, ...], signs: tuple[int, ...] = (1,) * OMNI_JOINTS
    ) -> OmniConfig:
        """Config whose f maps the middle of the Omni ranges to the Baxter posture ``q_rad``
        (its e0 is the held joint's angle)."""
        f = np.asarray(q_rad, dtype=float) - omni_map_matrix(signs) @ OMNI_CENTRE_RAD
        return cls(signs=tuple(signs), offset_rad=tuple(float(v) for v in f))


@dataclass(frozen=True)
class OmniCommand:
    """Baxter right-arm joint targets ``q_rad`` (s0..w2) [rad], (7,); ``engaged``: deadman held."""

    q_rad: np.ndarray
    engaged: bool
    gripper: bool


class OmniInterface:
    """Omni channels → right-arm joint targets (003 eq. 14-15)."""

    def __init__(self, config: OmniConfig | None = None) -> None:
        self.config = config if config is not None else OmniConfig()
        c = self.config
        self.layout = omni_layout()
        self.action_names = self.layout.names
        self.E = omni_map_matrix(c.signs)
        self.f = np.array(c.offset_rad)
        self._q_slice = slice(0, OMNI_JOINTS)
        self._button_slice = self.layout.slice("omni/button")
        self._q_lo, self._q_hi = np.array(OMNI_JOINT_RANGES_RAD).T
        self.reset()

    def reset(self, q_baxter_rad: np.ndarray | None = None) -> None:
        """Hold ``q_baxter_rad`` (default: the map of the Omni's centre) until the deadman."""
        if q_baxter_rad is None:
            q_baxter_rad = omni_joint_map(np.array(OMNI_CENTRE_RAD), self.E, self.f)
        self._q_cmd = np.array(q_baxter_rad, dtype=float)
        if self._q_cmd.shape != (len(BAXTER_JOINTS),):
            raise ValueError(f"q_baxter_rad must have shape (7,), got {self._q_cmd.shape}")
        self._held = np.concatenate([OMNI_CENTRE_RAD, np.zeros(len(OMNI_BUTTONS))])
        self._engaged = False
        self._gripper = False

    def sanitize(self, channels: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Replace dropouts (:mod:`~bimanual_gym.interface.haptic.dropouts`); returns (clean
        channels, names of the faulty)."""
        clean, faults, self._held = hold_dropouts(
            "omni",
            channels,
            self.layout,
            self.action_names,
            self._held,
            self._button_slice.start,
        )
        return clean, faults

    def update(self, channels: np.ndarray) -> tuple[OmniCommand, tuple[str, ...]]:
        """One device sample → (joint command, names of the channels that were dropouts)."""
        clean, faults = self.sanitize(channels)
        deadman, gripper = (clean[self._button_slice] >= BUTTON_PRESSED_AT).tolist()
        self._engaged = bool(deadman)
        self._gripper = bool(gripper)
        if self._engaged:
            self._q_cmd = omni_joint_map(clean[self._q_slice], self.E, self.f)
        return self.command(), faults

    def channels_for(self, q_baxter_rad: np.ndarray, deadman: bool, gripper: bool) -> np.ndarray:
        """The Omni channels (8,) of a perfect operator meaning the right arm at the joint
        targets ``q_baxter_rad`` (7,): eq. 15 inverted, q_p = Eᵀ (q_d − f) (E has one ±1 per
        column, so EᵀE = I; the held e0 drops out), clipped to the Omni's joint ranges."""
        q_p = self.E.T @ (np.asarray(q_baxter_rad, dtype=float) - self.f)
        return np.array([*np.clip(q_p, self._q_lo, self._q_hi), float(deadman), float(gripper)])

    def command(self) -> OmniCommand:
        """The joint command after the last update."""
        return OmniCommand(self._q_cmd.copy(), self._engaged, self._gripper)
