"""The synergistic single-arm strategy of 000 §III-B (eq. 9-16), as an autonomy layer + wrapper.

A finger spread of the left hand switches between the independent dual-arm mapping and this
mode (and back). At the switch instant t_s a virtual frame Ψ_v is created midway between the
hands, oriented as the right hand and moving with it (eq. 9-10):

    p_v(t) = p_hR(t) + l_o(t_s),   l_o(t_s) = (p_hL(t_s) - p_hR(t_s)) / 2,   R_v(t) = R_hR(t)

and the end effectors face each other at ∓l_o(t) along z_v (eq. 11-12):

    H_eeR = H_v [I, (0, 0, -l_o)],   H_eeL = H_v [R_x(π), (0, 0, +l_o)].

The half distance l_o(t) starts at |l_o(t_s)| and integrates +α under a right-hand spread and -α
under a right-hand fist (α = 3 cm/s, 000 §IV-A), saturated to [l_o,min, l_o,max] (eq. 13-14).
Stiffness comes from the right arm only (eq. 6-7), is assigned at Ψ_v and mapped to each end
effector through the adjoint, K_ee = Ad^T K_v Ad with Ad = Ad(^vH_ee) (eq. 15-16): a full 6x6 K.

Our readings, where 000 is silent or literal would surprise a user:

* eq. 13 written literally saturates the output but lets the integral wind up beyond the limits
  (a user who kept closing past l_o,min would have to open as long before anything moved); we
  saturate the integrator itself. l_o,min = 4 cm and l_o,max = 35 cm ("arbitrary chosen" in
  000: the pads' half thickness plus margin, and a reach both arms keep).
* "switching in either direction" must not jerk the arms. Eq. 9-12 are exactly continuous only
  when the palms face each other at t_s, and switching back hands the arms to wherever the left
  hand happens to be. So each switch starts a bumpless transfer: the difference between the
  last references sent and the new mapping's is faded out along a minimum-jerk profile over
  ``transfer_s`` (0.5 s); the first step of a switch moves a reference by 0.06 % of that
  difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.autonomy import stiffness_matrix
from bimanual_gym.channels import ChannelLayout, scalar
from bimanual_gym.control.references import PoseReference
from bimanual_gym.geometry import (
    adjoint,
    quat_mul,
    quat_to_mat,
    rot_x,
    rotvec_between,
    rotvec_to_quat,
)
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_state import MyoArmState
from bimanual_gym.interface.stiffness import StiffnessRange
from bimanual_gym.trajectory import min_jerk
from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper

INDEPENDENT, SYNERGISTIC = 0, 1
R_X_PI = rot_x(np.pi)
Q_X_PI = np.array([0.0, 1.0, 0.0, 0.0])  # R_x(π), wxyz


@dataclass(frozen=True)
class SynergisticConfig:
    """Parameters of 000 §III-B; α from 000 §IV-A, the limits our choice (module docstring)."""

    alpha_m_per_s: float = 0.03
    l_o_min_m: float = 0.04
    l_o_max_m: float = 0.35
    transfer_s: float = 0.5
    stiffness_range: StiffnessRange = field(default_factory=StiffnessRange)

    def __post_init__(self) -> None:
        if not self.alpha_m_per_s > 0.0:
            raise ValueError(f"alpha_m_per_s must be > 0, got {self.alpha_m_per_s}")
        if not 0.0 < self.l_o_min_m < self.l_o_max_m:
            raise ValueError("need 0 < l_o_min_m < l_o_max_m")
        if not self.transfer_s >= 0.0:
            raise ValueError(f"transfer_s must be >= 0, got {self.transfer_s}")


def virtual_frame_stiffness(K_v: np.ndarray, R_v_ee: np.ndarray, p_v_ee: np.ndarray) -> np.ndarray:
    """000 eq. 15-16: the end-effector stiffness of a spring K_v assigned at Ψ_v.

    ``Ad = Ad(^vH_ee)`` maps end-effector twists (ee coordinates, [linear; angular]) to Ψ_v,
    so the spring's energy ½ ξ_v^T K_v ξ_v is ½ ξ_ee^T (Ad^T K_v Ad) ξ_ee.
    """
    ad = adjoint(R_v_ee, p_v_ee)
    return ad.T @ K_v @ ad


class SynergisticLayer:
    """The autonomy layer: independent mapping until a left spread, then eq. 9-16."""

    name = "synergistic_single_arm"

    def __init__(self, config: SynergisticConfig | None, dt: float) -> None:
        self.config = config or SynergisticConfig()
        self.dt = dt
        self.observation_layout = ChannelLayout(
            [
                scalar("autonomy/synergistic/mode", 0.0, 1.0, unit="0 independent, 1 synergistic"),
                scalar("autonomy/synergistic/l_o", 0.0, self.config.l_o_max_m, unit="m"),
            ]
        )
        self.reset()

    def reset(self) -> None:
        self.mode = INDEPENDENT
        self.l_o = 0.0
        self.switches = 0
        self._l_o_vec = np.zeros(3)
        self._last_left_gesture = Gesture.REST
        self._last_out: dict[str, PoseReference] | None = None
        self._transfer: dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self._transfer_t = np.inf
        self._right_gesture = Gesture.REST

    # -- the layer --------------------------------------------------------------------------------
    def __call__(
        self, operator: dict[str, MyoArmState], targets: dict[str, PoseReference]
    ) -> dict[str, PoseReference]:
        left, right = operator["left"], operator["right"]
        self._right_gesture = right.gesture
        spread_onset = left.gesture == Gesture.SPREAD and self._last_left_gesture != Gesture.SPREAD
        self._last_left_gesture = left.gesture
        if spread_onset:
            self._switch(targets)
        if self.mode == SYNERGISTIC:
            c = {Gesture.SPREAD: 1.0, Gesture.FIST: -1.0}.get(right.gesture, 0.0)
            cfg = self.config
            self.l_o = min(
                cfg.l_o_max_m, max(cfg.l_o_min_m, self.l_o + c * cfg.alpha_m_per_s * self.dt)
            )
            out = self._synergistic(right)
        else:
            out = dict(targets)
        if spread_onset:
            self._start_transfer(out)
        out = self._apply_transfer(out)
        self._last_out = out
        return out

    def _switch(self, targets: dict[str, PoseReference]) -> None:
        self.switches += 1
        if self.mode == INDEPENDENT:
            # eq. 10 at t_s: the hands coincide with the desired end-effector frames until now.
            self._l_o_vec = (targets["left"].pos - targets["right"].pos) / 2.0
            cfg = self.config
            self.l_o = min(cfg.l_o_max_m, max(cfg.l_o_min_m, float(np.linalg.norm(self._l_o_vec))))
            self.mode = SYNERGISTIC
        else:
            self.mode = INDEPENDENT

    def _synergistic(self, right: MyoArmState) -> dict[str, PoseReference]:
        R_v = quat_to_mat(right.hand_quat_wxyz)
        p_v = right.hand_pos + self._l_o_vec  # eq. 9-10
        z_v = R_v[:, 2]
        k_lin, k_rot = self.config.stiffness_range.gains(right.stiffness_index)  # eq. 6
        K_v = np.diag([k_lin] * 3 + [k_rot] * 3)  # eq. 7, at Ψ_v
        offset = np.array([0.0, 0.0, self.l_o])
        return {
            "right": PoseReference(  # eq. 11-12, 15
                pos=p_v - self.l_o * z_v,
                quat_wxyz=right.hand_quat_wxyz,
                stiffness=virtual_frame_stiffness(K_v, np.eye(3), -offset),
            ),
            "left": PoseReference(  # eq. 11-12, 16
                pos=p_v + self.l_o * z_v,
                quat_wxyz=quat_mul(right.hand_quat_wxyz, Q_X_PI),
                stiffness=virtual_frame_stiffness(K_v, R_X_PI, offset),
            ),
        }

    # -- bumpless transfer at switches -------------------------------------------------------------
    def _start_transfer(self, new: dict[str, PoseReference]) -> None:
        self._transfer_t = 0.0
        last = self._last_out or new
        self._transfer = {
            side: (
                last[side].pos - new[side].pos,
                rotvec_between(last[side].quat_wxyz, new[side].quat_wxyz),
                stiffness_matrix(last[side]) - stiffness_matrix(new[side]),
            )
            for side in new
        }

    def _apply_transfer(self, out: dict[str, PoseReference]) -> dict[str, PoseReference]:
        if self._transfer_t >= self.config.transfer_s:
            return out
        remaining = 1.0 - min_jerk(self._transfer_t / self.config.transfer_s)[0]
        self._transfer_t += self.dt
        blended = {}
        for side, target in out.items():
            d_pos, d_rot, d_k = self._transfer[side]
            blended[side] = PoseReference(
                pos=target.pos + remaining * d_pos,
                quat_wxyz=quat_mul(rotvec_to_quat(remaining * d_rot), target.quat_wxyz),
                stiffness=stiffness_matrix(target) + remaining * d_k,
            )
        return blended

    # -- what the wrapper shows ------------------------------------------------------------------
    def observation(self) -> np.ndarray:
        return np.array([float(self.mode), self.l_o])

    def info(self) -> dict[str, Any]:
        return {
            "mode": "synergistic" if self.mode == SYNERGISTIC else "independent",
            "l_o": self.l_o,
            "switches": self.switches,
            "left_gesture": self._last_left_gesture.name.lower(),
            "right_gesture": self._right_gesture.name.lower(),
        }


class SynergisticSingleArm(AutonomyWrapper):
    """000 §III-B: a left finger spread toggles control of both arms by the right arm alone."""

    def __init__(
        self,
        env: gym.Env,
        alpha_m_per_s: float = 0.03,
        l_o_min_m: float = 0.04,
        l_o_max_m: float = 0.35,
        transfer_s: float = 0.5,
    ) -> None:
        config = SynergisticConfig(alpha_m_per_s, l_o_min_m, l_o_max_m, transfer_s)
        super().__init__(
            env,
            SynergisticLayer(config, env.unwrapped.dt),
            alpha_m_per_s=alpha_m_per_s,
            l_o_min_m=l_o_min_m,
            l_o_max_m=l_o_max_m,
            transfer_s=transfer_s,
        )
