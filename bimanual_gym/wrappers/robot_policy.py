"""A robot policy at the autonomy hook: the "autonomy" end of 003's chain (§I: manual
teleoperation → shared control → autonomy) as a layer + wrapper.

The policy supplies the robot references directly, in the controller's reference row
(``controller.reference_names``: what sessions record as ``arm_targets`` and LeRobot exports
as ``next.arm_targets``), for the arms it is given; the operator's channels still arrive as the
action and still run through the interface (decoded state, faults, feedback), and the arms the
policy does not drive keep the operator's references. So a learned robot policy and the
operator act in the same env: ``sides=("left",)`` hands one arm to the policy, the other stays
teleoperated; with every side, the operator only watches (send ``env.unwrapped.home_action()``,
a relaxed operator at the home pose, when nobody is there).

The policy is called once per step with the observation the wrapped env returned last (the
observation the operator saw, without anything this wrapper adds: it adds nothing), so a policy
trained on a dataset's ``observation.state`` sees what it saw in training. It may have a
``reset()`` (a history, an action queue), called at every env reset.

A session recorded through this wrapper replays only with the same policy: the references are
not a function of the recorded channels. The policy is not part of ``env.spec`` (it is not
serialisable); ``sides`` is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym.channels import ChannelLayout
from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper

ReferencePolicy = Callable[[np.ndarray], np.ndarray]


class RobotPolicyLayer:
    """Replaces the references of ``sides`` by those of the row given with :meth:`command`.

    The row is the concatenation of ``controller.reference_names(side)`` over ``sides`` (see
    :attr:`reference_names`); it is used for exactly one step: a step without a new row is a
    ``RuntimeError`` (a silent fallback to the operator would hide a broken policy loop).
    """

    name = "robot_policy"

    def __init__(self, controller: Any, sides: Sequence[str], all_sides: Sequence[str]) -> None:
        unknown = [s for s in sides if s not in all_sides]
        if unknown or not sides or len(set(sides)) != len(sides):
            raise ValueError(
                f"sides must be distinct names of the env's arms {tuple(all_sides)}, got "
                f"{tuple(sides)!r}"
            )
        self.controller = controller
        self.sides = tuple(s for s in all_sides if s in sides)  # the env's order
        self.drives = self.sides  # in place of the operator (bimanual_gym.autonomy)
        names = [controller.reference_names(side) for side in self.sides]
        self.reference_names: tuple[str, ...] = tuple(n for side in names for n in side)
        bounds = np.cumsum([0, *(len(n) for n in names)])
        self._slices = {
            s: slice(a, b) for s, a, b in zip(self.sides, bounds, bounds[1:], strict=False)
        }
        self.observation_layout = ChannelLayout(())
        self._row: np.ndarray | None = None

    def command(self, row: np.ndarray) -> None:
        """The references of the next step (one row of :attr:`reference_names`)."""
        row = np.asarray(row, dtype=float).reshape(-1)
        if row.shape != (len(self.reference_names),):
            raise ValueError(
                f"the policy's reference row has {len(self.reference_names)} numbers "
                f"({', '.join(self.reference_names[:3])}, ...), got shape {row.shape}"
            )
        self._row = row

    def reset(self) -> None:
        self._row = None

    def __call__(self, operator: Mapping[str, Any], targets: Mapping[str, Any]) -> dict[str, Any]:
        if self._row is None:
            raise RuntimeError("robot_policy: no references commanded for this step")
        row, self._row = self._row, None
        out = dict(targets)
        for side, sl in self._slices.items():
            out[side] = self.controller.reference_from_row(side, row[sl])
        return out

    def observation(self) -> np.ndarray:
        return np.zeros(0)

    def info(self) -> dict[str, Any]:
        return {"sides": self.sides}


class RobotPolicy(AutonomyWrapper):
    """A policy ``observation -> reference row`` drives ``sides`` (default: every arm) at the
    autonomy hook; the action stays the operator's channels (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        policy: ReferencePolicy | None = None,
        sides: Sequence[str] | None = None,
    ) -> None:
        u = env.unwrapped
        layer = RobotPolicyLayer(u.controller, sides or u.sides, u.sides)
        super().__init__(env, layer, sides=None if sides is None else tuple(sides))
        self.policy = policy
        self.reference_names = layer.reference_names
        self._last_obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = super().reset(**kwargs)
        if hasattr(self.policy, "reset"):
            self.policy.reset()
        self._last_obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        if self.policy is None:
            raise RuntimeError("RobotPolicy has no policy: pass policy= (it is not in env.spec)")
        if self._last_obs is None:
            raise RuntimeError("RobotPolicy: call reset() before step()")
        self.layer.command(self.policy(self._last_obs))
        obs, reward, terminated, truncated, info = super().step(action)
        self._last_obs = obs
        return obs, reward, terminated, truncated, info
