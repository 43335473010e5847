"""The normalised form of any env of ours, for learning libraries (docs/architecture.md:
learning-friendly forms are wrappers; the env's own channels never change).

* Action: float32 in [−1, 1] per channel, mapped affinely onto the channel's bounds
  (u = −1 → low, 1 → high; clipped first). Every action channel of ours is bounded (the
  operator's sensors have ranges); an env with an unbounded action channel is refused, naming it.
* Observation: float32; a channel bounded on both sides is mapped affinely onto [−1, 1]; any
  other channel keeps its SI value, clipped to ±``unbounded_limit`` (and to its one finite
  bound, if it has one), so that every bound of the space is finite (both checkers warn on
  infinite bounds). Our choice: 10³ in SI units, far above anything a non-diverged episode of
  ours reaches (joint speeds of a few rad/s, contact forces of tens of N); learning code that
  wants unit scale normalises further from running statistics (stable-baselines3's
  ``VecNormalize``, as :mod:`bimanual_gym.baselines` does).
* Names are kept: ``action_names`` and ``observation_names`` on the wrapper are the inner
  env's, one per entry of the new spaces.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

UNBOUNDED_LIMIT = 1e3


class NormalizeChannels(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """float32 spaces: actions in [−1, 1], bounded observations in [−1, 1] (module docstring)."""

    def __init__(self, env: gym.Env, unbounded_limit: float = UNBOUNDED_LIMIT) -> None:
        if not (np.isfinite(unbounded_limit) and unbounded_limit > 0.0):
            raise ValueError(f"unbounded_limit must be finite and > 0, got {unbounded_limit!r}")
        for name, space in (("action", env.action_space), ("observation", env.observation_space)):
            if not (isinstance(space, gym.spaces.Box) and len(space.shape) == 1):
                raise TypeError(f"the {name} space must be a flat Box, got {space}")
        gym.utils.RecordConstructorArgs.__init__(self, unbounded_limit=unbounded_limit)
        gym.Wrapper.__init__(self, env)
        self.action_names: tuple[str, ...] = tuple(env.get_wrapper_attr("action_names"))
        self.observation_names: tuple[str, ...] = tuple(env.get_wrapper_attr("observation_names"))

        act = env.action_space
        self._a_low = act.low.astype(np.float64)
        self._a_high = act.high.astype(np.float64)
        unbounded = ~(np.isfinite(self._a_low) & np.isfinite(self._a_high))
        if unbounded.any():
            names = [self.action_names[i] for i in np.flatnonzero(unbounded)]
            raise ValueError(f"action channels without finite bounds cannot be normalised: {names}")
        self._a_dtype = act.dtype
        self.action_space = gym.spaces.Box(-1.0, 1.0, act.shape, dtype=np.float32)

        obs = env.observation_space
        low, high = obs.low.astype(np.float64), obs.high.astype(np.float64)
        self._bounded = np.isfinite(low) & np.isfinite(high)
        self._o_low = np.where(self._bounded, low, 0.0)
        self._o_span = np.where(self._bounded, high - low, 2.0)
        lim = float(np.float32(unbounded_limit))
        new_low = np.where(self._bounded, -1.0, np.clip(low, -lim, lim)).astype(np.float32)
        new_high = np.where(self._bounded, 1.0, np.clip(high, -lim, lim)).astype(np.float32)
        self.observation_space = gym.spaces.Box(new_low, new_high, dtype=np.float32)
        self._clip_low = new_low.astype(np.float64)
        self._clip_high = new_high.astype(np.float64)

    def channels(self, action: np.ndarray) -> np.ndarray:
        """The inner env's action for a normalised one (clipped to [−1, 1] first)."""
        u = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        return (self._a_low + 0.5 * (u + 1.0) * (self._a_high - self._a_low)).astype(self._a_dtype)

    def observation(self, observation: np.ndarray) -> np.ndarray:
        """The normalised form of an inner observation (float32)."""
        x = np.asarray(observation, dtype=np.float64)
        y = np.where(self._bounded, 2.0 * (x - self._o_low) / self._o_span - 1.0, x)
        return np.clip(y, self._clip_low, self._clip_high).astype(np.float32)

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self.observation(obs), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(self.channels(action))
        return self.observation(obs), float(reward), terminated, truncated, info
