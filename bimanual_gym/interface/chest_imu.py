"""000's armbands plus one IMU on the operator's chest, and their mapping onto 004's two-arm
compliance (Justin): an interface and a robot family composed freely (issue 17).

004 names no operator interface; every choice here is ours:

* **Channels**: the 56 of :class:`~bimanual_gym.interface.myo_armbands.MyoArmbands` (three IMUs
  and two EMG armbands per arm, unchanged), then ``chest_imu`` (a quaternion, wxyz, the chest
  sensor's orientation in the world frame Ψ0; identity: standing upright, facing +x).
* **Chest → torso posture** (:func:`torso_posture`): the chest's turn about the vertical (the
  twist of its swing-twist decomposition) sets the torso roll, its forward lean (the angle of
  the chest's z axis from the vertical, signed by its forward component) the first pitch
  joint; the second pitch joint stays at its lower limit ``max(0, -q2)`` (004 §III-B), so a
  backward lean keeps the upper link vertical.
  Clipped to the joints' ranges. The torso posture enters as the nullspace posture of the
  two-arm controller (control/two_arm_compliance.py): leaning moves the torso without moving
  the hands' targets.
* **Bad input**: a chest quaternion that is not finite or whose norm is outside [0.5, 1.5] is a
  dropout: the last valid one is held and its four channels are reported in the faults (the
  armbands' own rule, README "Bad input"); before any valid sample, upright.
* **Hands → desired frames**: the armbands' hand poses (000 eq. 1) are H_l,d and H_r,d, with the
  operator's shoulders placed at Justin's (``JUSTIN_OPERATOR_SHOULDERS``: the subject's
  anthropometry's ``shoulder_center_world``).
* **EMG → springs** (:class:`JustinTeleimpedance`): each arm's stiffness index s (000 eq. 3) sets
  its arm spring within :class:`SpringRanges` (vertical and horizontal translation, rotation);
  the smaller of the two indices sets the coupling spring (squeezing harder with both arms
  grips harder: the grip is as firm as the weaker arm's squeeze).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bimanual_gym.channels import SIDES, ChannelLayout, quat, values
from bimanual_gym.control.references import JointReference, PoseReference
from bimanual_gym.control.two_arm_compliance import COUPLING_KEY, TwoArmCompliance, arm_stiffness
from bimanual_gym.interface.myo_armbands import MyoArmbands, MyoConfig
from bimanual_gym.interface.myo_state import MyoArmState
from bimanual_gym.interface.operator_command import ArmCommand, Control
from bimanual_gym.robots.justin import TORSO_RANGES_RAD

CHEST = "chest"
CHEST_GROUP = "chest_imu"
UPRIGHT_WXYZ = (1.0, 0.0, 0.0, 0.0)
# The operator's shoulder centre in the world [m]: Justin's (robots/justin.py: chest joint at
# 0.8 m above the stand, shoulders 0.1 m above it).
JUSTIN_OPERATOR_SHOULDERS = (0.0, 0.0, 0.90)


@dataclass(frozen=True)
class ChestState:
    """The chest IMU decoded: its orientation (wxyz) and the torso posture it asks for [rad]
    (roll, pitch1, pitch2)."""

    quat_wxyz: np.ndarray
    torso_q_rad: np.ndarray


def torso_posture(chest_wxyz: np.ndarray) -> np.ndarray:
    """Torso joint angles (roll, pitch1, pitch2) [rad] for a chest orientation (module doc)."""
    w, x, y, z = (float(v) for v in chest_wxyz)
    # Turn: the twist about the vertical (swing-twist decomposition; defined at any lean).
    yaw = 2.0 * math.atan2(z, w)
    yaw = math.atan2(math.sin(yaw), math.cos(yaw))
    up = (2 * (x * z + w * y), 2 * (y * z - w * x), 1 - 2 * (x * x + y * y))  # chest z, world
    # Lean: the up axis's angle from the vertical, forward (along the heading) positive.
    forward = up[0] * math.cos(yaw) + up[1] * math.sin(yaw)
    lean = math.atan2(forward, up[2])
    (r_lo, r_hi), (p_lo, p_hi), _ = TORSO_RANGES_RAD
    q1 = min(max(yaw, r_lo), r_hi)
    q2 = min(max(lean, p_lo), p_hi)
    return np.array([q1, q2, max(0.0, -q2)])


class ArmbandsAndChestImu:
    """The 000 armbands (56 channels) and one chest IMU (4): the ``Interface`` of the Justin
    family (envs/teleop_env.py)."""

    sides = SIDES

    def __init__(self, config: MyoConfig | None = None, ranges: SpringRanges | None = None) -> None:
        self.myo = MyoArmbands(config)
        self.config = self.myo.config
        self.ranges = ranges or SpringRanges()
        self.sample_period_s = self.myo.sample_period_s
        self.layout = ChannelLayout([*self.myo.layout.groups, quat(CHEST_GROUP)])
        self.action_names = self.layout.names
        self._myo = slice(0, self.myo.layout.size)
        self._chest = self.layout.slice(CHEST_GROUP)
        self._chest_names = tuple(self.action_names[self._chest])
        self.state_layout = ChannelLayout(
            [*self.myo.state_layout.groups, values("operator/chest/torso_q", 3, unit="rad")]
        )
        self.feedback_layout = ChannelLayout([])
        self.reset()

    def reset(self, home_hand_poses: Mapping | None = None) -> None:
        self.myo.reset(home_hand_poses)
        self._held = np.array(UPRIGHT_WXYZ)
        self._state: dict | None = None

    def default_autonomy(self) -> JustinTeleimpedance:
        return JustinTeleimpedance(self.ranges)

    def decode(self, action: np.ndarray) -> tuple[dict[str, object], tuple[str, ...]]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (self.layout.size,):
            raise ValueError(f"action must have shape ({self.layout.size},), got {a.shape}")
        states, faults = self.myo.decode(a[self._myo])
        q = a[self._chest]
        norm = float(np.sqrt(q @ q)) if np.all(np.isfinite(q)) else float("nan")
        if 0.5 <= norm <= 1.5:
            self._held = q / norm
        else:
            faults = (*faults, *self._chest_names)
        chest = ChestState(self._held.copy(), torso_posture(self._held))
        state: dict[str, object] = {**states, CHEST: chest}
        self._state = state
        return state, faults

    def state_vector(self, state: Mapping[str, object] | None) -> np.ndarray:
        if state is None:
            return np.concatenate([self.myo.state_vector(None), np.zeros(3)])
        arms = {s: state[s] for s in SIDES}
        return np.concatenate([self.myo.state_vector(arms), state[CHEST].torso_q_rad])

    def feedback(self, env: object) -> np.ndarray:
        return np.zeros(0)

    def action_for(self, hand_poses: Mapping) -> np.ndarray:
        """A relaxed operator at ``hand_poses``, standing upright."""
        return np.concatenate([self.myo.action_for(hand_poses), UPRIGHT_WXYZ])

    def task_controls(self, side: str) -> tuple[Control, ...]:
        return self.myo.task_controls(side)

    def operator_command(self, env: object = None) -> dict[str, ArmCommand]:
        return self.myo.operator_command(env)

    def channels_for(self, env: object, commands: Mapping[str, ArmCommand]) -> np.ndarray:
        """The armbands' channels for the arms' commands; the chest as last decoded (the
        task-space commands are the arms': the chest is not one of them)."""
        return np.concatenate([self.myo.channels_for(env, commands), self._held])


@dataclass(frozen=True)
class SpringRanges:
    """Stiffness ranges the stiffness indices map into, linearly as 000 eq. 6 (ours: 004 gives
    no values). Arm springs: vertical [N/m], horizontal [N/m] (0 in 004 §V-D; carrying needs
    some), rotational [Nm/rad]; the coupling spring, horizontal [N/m]."""

    arm_vertical: tuple[float, float] = (300.0, 1000.0)
    arm_horizontal: tuple[float, float] = (100.0, 400.0)
    arm_rotational: tuple[float, float] = (15.0, 50.0)
    coupling: tuple[float, float] = (100.0, 700.0)

    def __post_init__(self) -> None:
        for name in ("arm_vertical", "arm_horizontal", "arm_rotational", "coupling"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo <= hi):
                raise ValueError(f"SpringRanges.{name} must be 0 <= low <= high, got {lo}, {hi}")

    def at(self, name: str, s: float) -> float:
        lo, hi = getattr(self, name)
        return lo + (hi - lo) * min(max(float(s), 0.0), 1.0)


class JustinTeleimpedance:
    """The direct mapping of :class:`ArmbandsAndChestImu` onto 004's compliance (module doc):
    references for both arms' springs, the coupling spring and the torso posture."""

    name = "justin_teleimpedance"

    def __init__(self, ranges: SpringRanges | None = None) -> None:
        self.ranges = ranges or SpringRanges()
        self._coupling = TwoArmCompliance()  # the coupling's damping ratio and mass

    def reset(self) -> None:
        pass

    def __call__(
        self, operator: Mapping[str, object], targets: Mapping[str, object]
    ) -> dict[str, object]:
        r = self.ranges
        arms: dict[str, MyoArmState] = {s: operator[s] for s in SIDES}  # type: ignore[misc]
        desired = {s: (a.hand_pos, a.hand_quat_wxyz) for s, a in arms.items()}
        grip = min(a.stiffness_index for a in arms.values())
        refs: dict[str, object] = {}
        for side, state in arms.items():
            s = state.stiffness_index
            stiffness = arm_stiffness(
                r.at("arm_vertical", s),
                r.at("arm_horizontal", s),
                r.at("arm_rotational", s),
                state.hand_quat_wxyz,
            )
            refs[side] = PoseReference(
                np.asarray(state.hand_pos, float),
                np.asarray(state.hand_quat_wxyz, float),
                stiffness,
            )
        refs[COUPLING_KEY] = self._coupling.coupling_reference(desired, r.at("coupling", grip))
        refs["torso"] = JointReference(operator[CHEST].torso_q_rad.copy())  # type: ignore[union-attr]
        return refs
