"""Task plans of the scripted operator: keyframes of both hands, as a person would do the task.

A plan is made once per episode from what the operator sees at the start (the box and goal
positions, through :mod:`bimanual_gym.policies.perception`: ``scene`` maps the names of
:data:`SCENE_NAMES` to the positions the operator saw) and the subject's habits (squeeze depth,
grip co-contraction); it is executed open loop. Without a ``scene`` a plan uses the true
positions from the task's observation: an oracle's plan (tests of the tasks use it).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence

import numpy as np

from bimanual_gym.envs import box_workcell as workcell
from bimanual_gym.envs.box_workcell import PALMS_FACING
from bimanual_gym.geometry import axis_angle_to_quat, quat_mul, rot_y
from bimanual_gym.policies.human_model import OperatorParams
from bimanual_gym.policies.perception import own_hand_poses, scene_truth
from bimanual_gym.policies.scripted_operator import HandKey, Keyframe, Plan

# What the box plans look at (names of the tasks' observation groups), and the height each is
# known to rest at: the box's centre on the table (the subjects are told the box's size) and
# the area drawn on the table (the goal's z is the box's resting height there).
SCENE_NAMES = ("box/pos", "goal/pos")
RESTING_Z = {"box/pos": workcell.BOX_REST_Z, "goal/pos": workcell.BOX_REST_Z}
Scene = Mapping[str, np.ndarray]

APPROACH_CLEARANCE_M = 0.06  # pads this far outside the box faces before closing in
HOVER_M = 0.22  # approach from this far above the grasp height: pad edge clears the box top
LIFT_M = 0.17  # box bottom then clears the 8 cm obstacle with margin for pad sag
# Grasp above the box's centre: the far arm's wrist then passes above the 8 cm obstacle, and the
# box hangs below the grasp axis (stable, like a pendulum).
GRASP_ABOVE_CENTER_M = 0.04


def scene_or_truth(env, scene: Scene | None, name: str) -> np.ndarray:
    """The position ``name`` as the operator saw it, or (no ``scene``: an oracle) the truth."""
    if scene is not None:
        return np.asarray(scene[name], float).copy()
    return scene_truth(env, [name])[name]


def home_keys(env, params: OperatorParams) -> dict[str, HandKey]:
    """The hands where they start (proprioception), relaxed."""
    return {
        s: HandKey(*pose, params.relaxed_cocontraction) for s, pose in own_hand_poses(env).items()
    }


def _pair(left: np.ndarray, right: np.ndarray, c: float) -> dict[str, HandKey]:
    return {
        "left": HandKey(left, PALMS_FACING["left"], c),
        "right": HandKey(right, PALMS_FACING["right"], c),
    }


def plan_box_pick_place(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """Reach around the box, squeeze, lift over the obstacle, carry, place, release, retreat."""
    grasp = np.array([0.0, 0.0, GRASP_ABOVE_CENTER_M])
    box = scene_or_truth(env, scene, "box/pos") + grasp
    goal = scene_or_truth(env, scene, "goal/pos") + grasp
    half = workcell.BOX_SIDE_M / 2
    y_open = half + APPROACH_CLEARANCE_M
    y_closed = half - params.squeeze_depth_m
    up = np.array([0.0, 0.0, HOVER_M])
    lift = np.array([0.0, 0.0, LIFT_M])
    relaxed, grip = params.relaxed_cocontraction, params.grasp_cocontraction

    home = home_keys(env, params)
    keys = [
        Keyframe(1.6, pads_around(box + up, y_open, relaxed)),
        Keyframe(1.2, pads_around(box, y_open, relaxed)),
        Keyframe(0.9, pads_around(box, y_closed, grip)),
        Keyframe(0.3, pads_around(box, y_closed, grip)),  # feel the grip before lifting
        Keyframe(1.1, pads_around(box + lift, y_closed, grip)),
        Keyframe(2.8, pads_around(goal + lift, y_closed, grip)),
        Keyframe(1.2, pads_around(goal, y_closed, grip)),
        Keyframe(0.6, pads_around(goal, y_closed, grip)),
        Keyframe(0.8, pads_around(goal, y_open, relaxed)),
        Keyframe(1.2, pads_around(goal + up, y_open, relaxed)),
    ]
    return Plan(home, keys)


# Rotation and tilting (000 §IV-B.2-3): the box is grasped at its centre, on the turning axis, so
# gravity does not twist it in the pads, and lifted until its corners, which sweep a circle of
# radius BOX_SIDE_M / √2 = 0.156 m about the centre, clear the table by 10 cm at any angle.
TURN_LIFT_M = 0.15
TILT_RAD = math.radians(50.0)  # 000 asks for > 45° each way; 5° of margin
QUARTER_RAD = math.radians(90.0)
# The turns of BoxRotate and BoxTilt, ((angle about world y [rad], duration [s]) keyframes): the
# same whether both hands turn the box (here) or the right one alone (single_arm_plans). BoxRotate
# sets the box down turned by QUARTER_RAD, BoxTilt level.
ROTATE_TURNS = ((QUARTER_RAD, 2.5), (QUARTER_RAD, 0.4))  # turn, then hold
TILT_TURNS = ((-TILT_RAD, 1.6), (-TILT_RAD, 0.3), (TILT_RAD, 2.6), (TILT_RAD, 0.3), (0.0, 1.6))
Y_AXIS = np.array([0.0, 1.0, 0.0])
Y_AXIS.setflags(write=False)  # shared with single_arm_plans: a constant


def pads_around(center: np.ndarray, half_width: float, c: float) -> dict[str, HandKey]:
    """Both hands' keys with the pads ``half_width`` either side of ``center`` along world y
    (the left hand at +y), at co-contraction ``c``: a squeeze of an object between the hands."""
    offset = np.array([0.0, half_width, 0.0])
    return _pair(center + offset, center - offset, c)


def _turned_pair(
    center: np.ndarray, half_width: float, angle_rad: float, c: float
) -> dict[str, HandKey]:
    """Both hands squeezing ``half_width`` either side of ``center``, the pair turned by
    ``angle_rad`` about the world y axis through ``center``: the same world rotation applied to
    both hand frames (about the right palm normal +y, against the left one) and to their
    offsets from the centre."""
    R = rot_y(angle_rad)
    turn = axis_angle_to_quat(Y_AXIS, angle_rad)
    hands = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        offset = R @ np.array([0.0, sign * half_width, 0.0])
        hands[side] = HandKey(center + offset, quat_mul(turn, PALMS_FACING[side]), c)
    return hands


def plan_box_turns(
    env,
    params: OperatorParams,
    turns: Sequence[tuple[float, float]],
    place_angle_rad: float,
    scene: Scene | None = None,
) -> Plan:
    """Reach around the box, squeeze at its centre, lift, turn the hands through ``turns``
    ((angle about world y [rad], duration [s]) keyframes), lower at ``place_angle_rad``,
    release (still turned), retreat upwards."""
    box = scene_or_truth(env, scene, "box/pos")
    half = workcell.BOX_SIDE_M / 2
    y_open = half + APPROACH_CLEARANCE_M
    y_closed = half - params.squeeze_depth_m
    up = np.array([0.0, 0.0, HOVER_M])
    lifted = box + np.array([0.0, 0.0, TURN_LIFT_M])
    relaxed, grip = params.relaxed_cocontraction, params.grasp_cocontraction
    home = home_keys(env, params)
    keys = [
        Keyframe(1.6, _turned_pair(box + up, y_open, 0.0, relaxed)),
        Keyframe(1.2, _turned_pair(box, y_open, 0.0, relaxed)),
        Keyframe(0.9, _turned_pair(box, y_closed, 0.0, grip)),
        Keyframe(0.3, _turned_pair(box, y_closed, 0.0, grip)),  # feel the grip before lifting
        Keyframe(1.2, _turned_pair(lifted, y_closed, 0.0, grip)),
    ]
    keys += [Keyframe(d, _turned_pair(lifted, y_closed, a, grip)) for a, d in turns]
    keys += [
        Keyframe(1.4, _turned_pair(box, y_closed, place_angle_rad, grip)),
        Keyframe(0.6, _turned_pair(box, y_closed, place_angle_rad, grip)),
        Keyframe(0.8, _turned_pair(box, y_open, place_angle_rad, relaxed)),
        Keyframe(1.2, _turned_pair(box + up, y_open, place_angle_rad, relaxed)),
    ]
    return Plan(home, keys)


def plan_box_rotate(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """000 §IV-B.2 with both hands: grasp, lift, turn both wrists 90° about the grasp axis in
    sync (+90° about world y: fingers end pointing down), set the box down turned, release."""
    return plan_box_turns(env, params, ROTATE_TURNS, QUARTER_RAD, scene)


def plan_box_tilt(env, params: OperatorParams, scene: Scene | None = None) -> Plan:
    """000 §IV-B.3 with both hands: grasp, lift, tilt 50° clockwise, 50° counter-clockwise,
    level again, put the box back where it was, release."""
    return plan_box_turns(env, params, TILT_TURNS, 0.0, scene)


PLANNERS: dict[str, Callable[..., Plan]] = {
    "BoxPickPlace": plan_box_pick_place,
    "BoxRotate": plan_box_rotate,
    "BoxTilt": plan_box_tilt,
}


def planner_of(planners: Mapping[str, Callable[..., Plan]], task, kind: str) -> Callable[..., Plan]:
    """``planners``' planner of ``task``; unknown tasks fail with the list of tasks that have a
    ``kind`` plan."""
    try:
        return planners[task.name]
    except KeyError:
        raise KeyError(f"no {kind} plan for task {task.name!r}; have: {list(planners)}") from None


def plan_for(task) -> Callable[..., Plan]:
    """The planner of a task; unknown tasks fail with the list of tasks that have one."""
    return planner_of(PLANNERS, task, "scripted")
