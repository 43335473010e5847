"""The Falcon's attractive field of 003 eq. 13 (the haptic assistance's force, §IV-C.1).

Position mode: the spring-damper of eq. 13 between the commanded position p_d and the arm's
measured position p^L, e_p = p_d − p^L; the force on the handle is the spring's restoring force
−(K e_p + D ė_p), i.e. it points from p_d towards p^L with |F| = K ‖e_p‖ (D = 0), so fast handle
motions the arm cannot follow are resisted (003: "the further and the faster the handle moves
away ... the higher the force"). Orientation mode: once the intention prediction
(:mod:`~bimanual_gym.interface.haptic.intention`) has picked the axis the operator means to
move along, the two springs perpendicular to it are enabled and the one along it is
disconnected (003 Fig. 6-7), pulling the handle back onto the line through the point where the
axis was locked. Forces are saturated at the Falcon's peak force. (The body of eq. 13 is lost
from our text of 003; its terms are in the surrounding text: "K and D are diagonal matrices ...;
F_f the 3-element vector of force-feedback actions ...; e_p = p_d − p^L ... the elongation from
the resting position".)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.interface.haptic._validate import check_nonneg, check_positive
from bimanual_gym.interface.haptic.channels import FALCON_MAX_FORCE_N
from bimanual_gym.interface.haptic.falcon import FalconCommand, FalconMode


def attractive_force(
    point: np.ndarray,
    attractor: np.ndarray,
    stiffness: float,
    damping: float = 0.0,
    error_rate: np.ndarray | None = None,
) -> np.ndarray:
    """Attractive potential-field force K (x_a − x) + D d/dt(x_a − x) of 003 eq. 13.

    Points from ``point`` towards ``attractor`` with magnitude K ‖x_a − x‖ when D = 0 (the
    values of 003 §V). Units: N with K in N/m and positions in m (N/rad and rad in orientation).

    Args:
        point: x, where the spring is attached (the commanded pose), shape (n,).
        attractor: x_a, its rest point, shape (n,).
        stiffness: K ≥ 0.
        damping: D ≥ 0.
        error_rate: d/dt(x_a − x), needed when D > 0, shape (n,).
    """
    force = stiffness * (np.asarray(attractor, dtype=float) - np.asarray(point, dtype=float))
    if damping != 0.0:
        if error_rate is None:
            raise ValueError("damping > 0 needs error_rate")
        force = force + damping * np.asarray(error_rate, dtype=float)
    return force


def saturate(force: np.ndarray, max_norm: float) -> np.ndarray:
    """``force`` scaled down, direction kept, so that its norm is at most ``max_norm``."""
    norm = math.hypot(*force)
    return force * (max_norm / norm) if norm > max_norm else force


def saturate_list(force: list[float], max_norm: float) -> list[float]:
    """:func:`saturate` on plain floats (the per-step form; the same operations)."""
    norm = math.hypot(*force)
    if norm > max_norm:
        k = max_norm / norm
        return [f * k for f in force]
    return force


@dataclass(frozen=True)
class FalconFieldConfig:
    """The field's gains, from 003 §V: ``k_position`` = 10 [N/m], ``k_orientation`` = 15
    [N/rad], both dampings 0 ("K = diag({10, 10, 10}) ... D = 0_3,3; ... K = diag({15, 15, 15})
    and D = 0_3,3"). ``max_force_n``: the Falcon's peak force (datasheet), where it saturates."""

    k_position: float = 10.0
    d_position: float = 0.0
    k_orientation: float = 15.0
    d_orientation: float = 0.0
    max_force_n: float = FALCON_MAX_FORCE_N

    def __post_init__(self) -> None:
        check_nonneg(self, ("k_position", "d_position", "k_orientation", "d_orientation"))
        check_positive(self, ("max_force_n",))


class FalconField:
    """Eq. 13's force [N] on the Falcon's handle at each sample (module docstring)."""

    def __init__(self, config: FalconFieldConfig, sample_period_s: float) -> None:
        if not (math.isfinite(sample_period_s) and sample_period_s > 0.0):
            raise ValueError(f"sample_period_s must be finite and > 0, got {sample_period_s!r}")
        self.config = config
        self.sample_period_s = sample_period_s  # for ė when D > 0
        self.reset()

    def reset(self) -> None:
        self._prev_error: np.ndarray | None = None

    def force(
        self,
        command: FalconCommand | None,
        ee_pos_m: np.ndarray,
        locked_axis: int | None,
        rpy_lock_rad: np.ndarray,
    ) -> np.ndarray:
        """Force in the handle axes, (3,), after the Falcon's sample ``command``.

        Position mode: K (p^L − p_d) + D d/dt(p^L − p_d), towards the arm's measured position
        ``ee_pos_m`` = p^L [m]. Orientation mode: K_o P⊥ (o_lock − o), the two springs
        perpendicular to ``locked_axis`` pulling the handle back onto the lock line through
        ``rpy_lock_rad`` (zero while no axis is locked). Zero while disengaged (the handle is
        free to be repositioned). Saturated at ``max_force_n``.
        """
        c = self.config
        if command is None or not command.engaged or command.anchored:
            self._prev_error = None
            if command is None or not command.engaged:
                return np.zeros(3)
        if command.mode is FalconMode.POSITION:
            point, attractor = command.pos_m, np.asarray(ee_pos_m, dtype=float)
            k, d = c.k_position, c.d_position
        elif locked_axis is None:
            self._prev_error = None
            return np.zeros(3)
        else:
            perpendicular = np.ones(3)
            perpendicular[locked_axis] = 0.0
            point, attractor = perpendicular * command.rpy_rad, perpendicular * rpy_lock_rad
            k, d = c.k_orientation, c.d_orientation
        if d == 0.0:  # 003 §V: plain floats (it runs every step), the same operations
            error = [a - p for a, p in zip(attractor.tolist(), point.tolist(), strict=True)]
            self._prev_error = np.array(error)
            return np.array(saturate_list([k * e for e in error], c.max_force_n))
        error = attractor - point
        prev = self._prev_error
        rate = np.zeros(3) if prev is None else (error - prev) / self.sample_period_s
        self._prev_error = error
        return saturate(attractive_force(point, attractor, k, d, rate), c.max_force_n)
