"""Plans for the synergistic single-arm strategy (000 §III-B): one arm and gestures.

The operator spreads the left fingers to switch mode, then moves only the right hand: the
virtual frame Ψ_v between the end effectors follows it (p_v = p_hR + l_o(t_s), R_v = R_hR,
eq. 9-10), a right fist closes the end effectors on the box at α = 3 cm/s and a right spread
opens them (eq. 13-14). The left hand rests where it was; its pose and EMG no longer matter
until the next left spread switches back.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from bimanual_gym.envs import box_workcell as workcell
from bimanual_gym.envs.box_pick_place import PALMS_FACING
from bimanual_gym.geometry import quat_mul, rotvec_to_quat
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.policies.human_model import OperatorParams
from bimanual_gym.policies.plans import (
    APPROACH_CLEARANCE_M,
    GRASP_ABOVE_CENTER_M,
    HOVER_M,
    LIFT_M,
    QUARTER_RAD,
    ROTATE_TURNS,
    TILT_TURNS,
    TURN_LIFT_M,
    Y_AXIS,
    Scene,
    home_keys,
    planner_of,
    scene_or_truth,
)
from bimanual_gym.policies.scripted_operator import HandKey, Keyframe, Plan
from bimanual_gym.wrappers.synergistic import SynergisticConfig

GESTURE_S = 0.4  # a deliberate spread, held long enough for the relay (000 §II-C)
# Opening at 3 cm/s is slow: the operator opens only as far as needed to clear the box faces.
RELEASE_CLEARANCE_M = 0.025


class SingleArmPlan:
    """Build a keyframe plan from virtual-frame waypoints and right-hand gestures."""

    def __init__(self, env, params: OperatorParams, config: SynergisticConfig | None = None):
        self.config = config or SynergisticConfig()
        self.params = params
        self.home = home_keys(env, params)
        # eq. 10 at the switch: the world offset from the right hand to Ψ_v, and l_o(t_s).
        self.offset = (self.home["left"].pos - self.home["right"].pos) / 2.0
        self.l_o = float(np.linalg.norm(self.offset))
        self.keys: list[Keyframe] = []
        self._right = self.home["right"]
        self._left = self.home["left"]

    def _add(self, duration_s: float, right: HandKey, left_gesture: Gesture = Gesture.REST):
        left = HandKey(self._left.pos, self._left.quat_wxyz, self._left.cocontraction, left_gesture)
        self.keys.append(Keyframe(duration_s, {"left": left, "right": right}))
        self._right = right

    def switch(self) -> None:
        """Left finger spread, held, then relaxed: toggles the mode."""
        self._add(GESTURE_S, self._right, Gesture.SPREAD)
        self._add(0.3, self._right)

    def move(
        self,
        duration_s: float,
        p_v: np.ndarray,
        rotation: np.ndarray | None = None,
        cocontraction: float | None = None,
    ) -> None:
        """Move Ψ_v to ``p_v`` with the right hand turned by ``rotation`` (world rotvec)."""
        quat = PALMS_FACING["right"]
        if rotation is not None:
            quat = quat_mul(rotvec_to_quat(rotation), quat)
        c = self._right.cocontraction if cocontraction is None else cocontraction
        self._add(duration_s, HandKey(p_v - self.offset, quat, c))

    def squeeze_to(self, l_o: float, cocontraction: float) -> None:
        """Fist (closing) or spread (opening) until the half distance is ``l_o``."""
        cfg = self.config
        target = min(cfg.l_o_max_m, max(cfg.l_o_min_m, l_o))
        gesture = Gesture.FIST if target < self.l_o else Gesture.SPREAD
        # The operator watches the gap close and holds the gesture as long as it takes, whatever
        # their movement speed (plans are played back slowed by movement_time_scale).
        duration = abs(target - self.l_o) / cfg.alpha_m_per_s / self.params.movement_time_scale
        r = self._right
        self._add(duration, HandKey(r.pos, r.quat_wxyz, cocontraction, gesture))
        self._add(0.3, HandKey(r.pos, r.quat_wxyz, cocontraction))  # see the pads settle
        self.l_o = target

    def plan(self) -> Plan:
        return Plan(self.home, self.keys)


def plan_box_pick_place_single_arm(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """Switch, bring Ψ_v around the box, close, lift over the obstacle, carry, place, open."""
    grasp = np.array([0.0, 0.0, GRASP_ABOVE_CENTER_M])
    box = scene_or_truth(env, scene, "box/pos") + grasp
    goal = scene_or_truth(env, scene, "goal/pos") + grasp
    up, lift = np.array([0.0, 0.0, HOVER_M]), np.array([0.0, 0.0, LIFT_M])
    half = workcell.BOX_SIDE_M / 2
    relaxed, grip = params.relaxed_cocontraction, params.grasp_cocontraction
    p = SingleArmPlan(env, params)
    p.switch()
    if p.l_o < half + RELEASE_CLEARANCE_M:
        p.squeeze_to(half + APPROACH_CLEARANCE_M, relaxed)  # open wide enough to clear the box
    p.move(1.6, box + up)
    p.move(1.2, box)
    p.squeeze_to(half - params.squeeze_depth_m, grip)
    p.move(1.1, box + lift)
    p.move(2.8, goal + lift)
    p.move(1.2, goal)
    p.move(0.6, goal)
    p.squeeze_to(half + RELEASE_CLEARANCE_M, relaxed)
    p.move(1.2, goal + up)
    p.switch()
    return p.plan()


def plan_box_turns_single_arm(
    env,
    params: OperatorParams,
    turns: Sequence[tuple[float, float]],
    place_angle_rad: float,
    scene: Scene | None = None,
) -> Plan:
    """Switch, bring Ψ_v to the box centre, close, lift, turn the right hand about its palm
    normal (world y: Ψ_v and both end effectors turn with it, eq. 9-12) through ``turns``
    ((angle [rad], duration [s]) keyframes), set down at ``place_angle_rad``, open, retreat."""
    box = scene_or_truth(env, scene, "box/pos")
    half = workcell.BOX_SIDE_M / 2
    up, lifted = np.array([0.0, 0.0, HOVER_M]), box + np.array([0.0, 0.0, TURN_LIFT_M])
    relaxed, grip = params.relaxed_cocontraction, params.grasp_cocontraction
    p = SingleArmPlan(env, params)
    p.switch()
    if p.l_o < half + RELEASE_CLEARANCE_M:
        p.squeeze_to(half + APPROACH_CLEARANCE_M, relaxed)
    p.move(1.6, box + up)
    p.move(1.2, box)
    p.squeeze_to(half - params.squeeze_depth_m, grip)
    p.move(1.2, lifted)
    for angle, duration in turns:
        p.move(duration, lifted, rotation=angle * Y_AXIS)
    p.move(1.4, box, rotation=place_angle_rad * Y_AXIS)
    p.move(0.6, box, rotation=place_angle_rad * Y_AXIS)
    p.squeeze_to(half + RELEASE_CLEARANCE_M, relaxed)
    p.move(1.2, box + up, rotation=place_angle_rad * Y_AXIS)
    p.switch()
    return p.plan()


def plan_box_rotate_single_arm(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """000 §IV-B.2 with one arm: the right wrist turns 90° and the box turns with Ψ_v."""
    return plan_box_turns_single_arm(env, params, ROTATE_TURNS, QUARTER_RAD, scene)


def plan_box_tilt_single_arm(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """000 §IV-B.3 with one arm: tilt 50° one way, 50° the other, level, put back."""
    return plan_box_turns_single_arm(env, params, TILT_TURNS, 0.0, scene)


SINGLE_ARM_PLANNERS: dict[str, Callable[..., Plan]] = {
    "BoxPickPlace": plan_box_pick_place_single_arm,
    "BoxRotate": plan_box_rotate_single_arm,
    "BoxTilt": plan_box_tilt_single_arm,
}


def single_arm_plan_for(task) -> Callable[..., Plan]:
    """The single-arm planner of a task; unknown tasks fail with the list of tasks that have one."""
    return planner_of(SINGLE_ARM_PLANNERS, task, "single-arm")
