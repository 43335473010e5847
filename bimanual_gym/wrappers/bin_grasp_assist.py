"""Vision-based bin pose as shared autonomy (004 §VI, which names the known bin position of
§V-D as what vision must replace): a layer that aligns the operator's desired hand frames with
the bin's grasp points, as the head camera estimates them, while the operator approaches.

The layer (ours; the policy is not in 004):

* at each reset it estimates the bin's pose once from the head camera
  (:mod:`bimanual_gym.policies.bin_vision`, its randomness from the env's seeded generator);
* **approach**: the desired frames of both hands are shifted horizontally by w (c - m), c the
  estimated bin centre, m the midpoint of the operator's two desired hands, with the weight
  w = smoothstep(1 - |c - m|_xy / ``capture_m``): nothing far from the bin, the whole
  correction when the operator's hands bracket it; their separation, height and orientation
  stay the operator's;
* **grip**: once both stiffness indices pass ``grip_index`` (the operator squeezes), the shift
  of that moment is held and fades linearly to zero over ``fade_s``: the bin, held, moves with
  the hands back to where the operator puts them, so the operator places it where they mean to.
"""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import ChannelLayout, scalar, vec3
from bimanual_gym.control.references import PoseReference
from bimanual_gym.policies.bin_vision import BinPoseEstimator, BinVisionConfig, depth_point_cloud
from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper

SIDES = ("left", "right")


class BinGraspAlignment:
    """The layer of the module docstring."""

    name = "bin_grasp_alignment"

    def __init__(
        self,
        env,
        vision: BinVisionConfig | None = None,
        capture_m: float = 0.15,
        grip_index: float = 0.35,
        fade_s: float = 1.5,
    ) -> None:
        if not capture_m > 0.0 or not fade_s > 0.0 or not 0.0 < grip_index < 1.0:
            raise ValueError("need capture_m > 0, fade_s > 0 and 0 < grip_index < 1")
        self.env = env
        self.estimator = BinPoseEstimator(vision)
        self.capture_m, self.grip_index, self.fade_s = capture_m, grip_index, fade_s
        self._renderer = None
        p = self.name
        self.observation_layout = ChannelLayout(
            [vec3(f"{p}/bin_center", unit="m (world, estimated)"), scalar(f"{p}/weight", 0.0, 1.0)]
        )
        self.center = np.zeros(3)
        self.support = 0
        self._reset_state()

    def _reset_state(self) -> None:
        self.weight = 0.0
        self._held: np.ndarray | None = None  # the shift at the grip, fading
        self._since_grip = 0.0

    def reset(self) -> None:
        env = self.env
        if self._renderer is None:
            from bimanual_gym.rendering import make_renderer

            c = self.estimator.config
            self._renderer = make_renderer(env.model, c.height, c.width)
        rng = env.np_random
        points = depth_point_cloud(
            self._renderer, env.model, env.data, self.estimator.config.depth_noise_m, rng
        )
        pose = self.estimator.estimate(points, rng)
        self.center, self.support = pose.center, pose.support
        self._reset_state()

    def __call__(self, operator, targets):
        hands = {s: targets[s] for s in SIDES}
        mid = 0.5 * (hands["left"].pos + hands["right"].pos)
        gripping = min(operator[s].stiffness_index for s in SIDES) >= self.grip_index
        if self._held is None and gripping:
            self._held = self._shift(mid)
        if self._held is not None:
            self._since_grip += self.env.dt
            fade = max(0.0, 1.0 - self._since_grip / self.fade_s)
            shift = fade * self._held
            self.weight = fade
        else:
            shift = self._shift(mid)
        out = dict(targets)
        for side, ref in hands.items():
            out[side] = PoseReference(ref.pos + shift, ref.quat_wxyz, ref.stiffness)
        return out

    def _shift(self, mid: np.ndarray) -> np.ndarray:
        offset = self.center[:2] - mid[:2]
        x = max(0.0, 1.0 - math.hypot(*offset) / self.capture_m)
        self.weight = x * x * (3.0 - 2.0 * x)  # smoothstep
        return np.array([self.weight * offset[0], self.weight * offset[1], 0.0])

    def observation(self) -> np.ndarray:
        return np.array([*self.center, self.weight])

    def info(self) -> dict[str, Any]:
        return {"bin_center": self.center.copy(), "weight": self.weight, "support": self.support}


class BinGraspAssist(AutonomyWrapper):
    """Install :class:`BinGraspAlignment` on a BinCarry env (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        capture_m: float = 0.15,
        grip_index: float = 0.35,
        fade_s: float = 1.5,
    ) -> None:
        layer = BinGraspAlignment(env.unwrapped, None, capture_m, grip_index, fade_s)
        super().__init__(env, layer, capture_m=capture_m, grip_index=grip_index, fade_s=fade_s)
