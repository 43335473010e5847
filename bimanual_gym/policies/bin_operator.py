"""The simulated operator of BinCarry (004's bin, Justin): 000's scripted subject wearing the
armbands, plus the chest IMU, with its shoulders placed at Justin's (interface/chest_imu.py).

It sees the bin and the target through :mod:`~bimanual_gym.policies.perception` (one glance at
the start, both known to rest on the table) and executes :func:`plan_bin_carry` open loop; its
chest stays upright, the chest IMU reading the subject's IMU noise."""

from __future__ import annotations

import dataclasses

import numpy as np

from bimanual_gym.envs.bin_carry import (
    BIN_RADIUS_M,
    BIN_REST_Z,
    GRASP_ABOVE_CENTER_M,
)
from bimanual_gym.geometry import quat_mul, rotvec_to_quat
from bimanual_gym.interface.chest_imu import JUSTIN_OPERATOR_SHOULDERS, UPRIGHT_WXYZ
from bimanual_gym.interface.myo_armbands import MyoConfig
from bimanual_gym.policies.human_model import OperatorParams
from bimanual_gym.policies.perception import Vision, glance
from bimanual_gym.policies.plans import home_keys, pads_around
from bimanual_gym.policies.scripted_operator import Keyframe, Plan, ScriptedOperator

SCENE_NAMES = ("bin/pos", "target/pos")
APPROACH_CLEARANCE_M = 0.07  # pads this far outside the bin's wall before closing in
LIFT_M = 0.12
HOVER_M = 0.05
ABOVE_M = 0.22  # pads this far above the grasp height: their lower edge clears the bin's rim
# The operator's eyes: 0.25 m above its shoulders (ours, as perception's EYE_POS_M for 000).
EYE_ABOVE_SHOULDERS_M = 0.25


def justin_placed(params: OperatorParams) -> OperatorParams:
    """``params`` with the subject's shoulders at Justin's and its eyes above them."""
    anthropometry = dataclasses.replace(
        params.anthropometry, shoulder_center_world=JUSTIN_OPERATOR_SHOULDERS
    )
    x, y, z = JUSTIN_OPERATOR_SHOULDERS
    vision = dataclasses.replace(params.vision, eye_pos=(x, y, z + EYE_ABOVE_SHOULDERS_M))
    return dataclasses.replace(params, anthropometry=anthropometry, vision=vision)


def plan_bin_carry(env, params: OperatorParams, scene) -> Plan:
    """Hands to either side of the bin, squeeze (co-contract: the coupling spring stiffens),
    lift, carry to the target, lower, release, back off."""
    grasp = np.array([0.0, 0.0, GRASP_ABOVE_CENTER_M])
    start = np.asarray(scene["bin/pos"], float) + grasp
    goal = np.asarray(scene["target/pos"], float) + grasp
    y_open = BIN_RADIUS_M + APPROACH_CLEARANCE_M
    y_closed = BIN_RADIUS_M - params.squeeze_depth_m
    up, lift = np.array([0.0, 0.0, HOVER_M]), np.array([0.0, 0.0, LIFT_M])
    relaxed, grip = params.relaxed_cocontraction, params.grasp_cocontraction

    above = np.array([0.0, 0.0, ABOVE_M])
    keys = [
        Keyframe(1.2, pads_around(start + above, y_open, relaxed)),
        Keyframe(1.2, pads_around(start, y_open, relaxed)),
        Keyframe(0.9, pads_around(start, y_closed, grip)),
        Keyframe(0.4, pads_around(start, y_closed, grip)),  # feel the grip before lifting
        Keyframe(1.2, pads_around(start + lift, y_closed, grip)),
        Keyframe(2.4, pads_around(goal + lift, y_closed, grip)),
        Keyframe(1.2, pads_around(goal, y_closed, grip)),
        Keyframe(0.5, pads_around(goal, y_closed, grip)),
        Keyframe(0.8, pads_around(goal, y_open, relaxed)),
        Keyframe(1.0, pads_around(goal + up, y_open, relaxed)),
    ]
    return Plan(home_keys(env, params), keys)


class BinCarryOperator:
    """000's scripted subject (:class:`ScriptedOperator`) and a chest IMU: 60 channels."""

    def __init__(self, params: OperatorParams | None = None, seed: int | None = None) -> None:
        self.params = justin_placed(params or OperatorParams())
        self.arms = ScriptedOperator(self.params, seed=seed)
        self._chest_rng = np.random.default_rng(None if seed is None else [seed, 13])
        self._vision_rng = np.random.default_rng(None if seed is None else [seed, 14])

    def myo_config(self) -> MyoConfig:
        """The armbands calibrated for this subject (its shoulders at Justin's)."""
        return self.arms.myo_config()

    def reset(self, env) -> None:
        vision = Vision(self.params.vision, self._vision_rng)
        scene = glance(env, vision, SCENE_NAMES, dict.fromkeys(SCENE_NAMES, BIN_REST_Z))
        self.scene = scene
        self.arms.reset(env, plan_bin_carry(env, self.params, scene))

    @property
    def done(self) -> bool:
        return self.arms.done

    @property
    def execution_s(self) -> float:
        return self.arms.execution_s

    def act(self, observation: np.ndarray | None = None) -> np.ndarray:
        noise = rotvec_to_quat(self._chest_rng.normal(0.0, self.params.imu_noise_rad, 3))
        chest = quat_mul(noise, np.array(UPRIGHT_WXYZ))
        return np.concatenate([self.arms.act(observation), chest])
