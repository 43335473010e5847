"""What every input source is, and the loop that runs an env from one.

A *channel source* produces the env's action: the operator's raw channels, one vector per
operator period, in the order of ``env.unwrapped.action_names``. Recorded sources replay a file,
live sources (Lab Streaming Layer, gamepad, SpaceMouse) read a device or the network. Missing
data is never invented: a source marks it NaN and the env's documented dropout handling (hold
the last valid value, flag the channel in ``info["sensor_faults"]``) takes over.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol, runtime_checkable

import gymnasium as gym
import numpy as np

# A sample older than this [s] is stale: the channel is missing (NaN, the env's dropout), for
# every source that holds samples between arrivals (LSL streams, recordings).
DEFAULT_MAX_AGE_S = 0.25


class ChannelNameError(ValueError):
    """Channel names that do not match the env's action names (the message lists them)."""


def check_channel_names(
    names: Sequence[str], expected: Sequence[str], what: str = "source"
) -> None:
    """Fail unless ``names`` holds each of ``expected`` exactly once (any order).

    The error lists the missing, unknown and duplicated names, so a recording made for another
    layout or a typo in a column header is found at once.
    """
    names = list(names)
    seen: set[str] = set()
    duplicates = sorted({n for n in names if n in seen or seen.add(n)})
    known = set(expected)
    missing = [n for n in expected if n not in seen]
    unknown = [n for n in names if n not in known]
    if not (missing or unknown or duplicates):
        return
    parts = [f"{what} channel names do not match the env's {len(expected)} action names"]
    if missing:
        parts.append(f"missing ({len(missing)}): {_some(missing)}")
    if unknown:
        parts.append(f"unknown ({len(unknown)}): {_some(unknown)}")
    if duplicates:
        parts.append(f"duplicated: {_some(duplicates)}")
    parts.append("the env's names: env.unwrapped.action_names, or docs/channels.md")
    raise ChannelNameError("; ".join(parts))


def _some(names: Sequence[str], most: int = 12) -> str:
    """The first ``most`` names, and how many more."""
    shown = ", ".join(names[:most])
    return shown if len(names) <= most else f"{shown} ... and {len(names) - most} more"


@runtime_checkable
class ChannelSource(Protocol):
    """A producer of operator channels.

    ``action_names``: the names of the channels :meth:`read` returns, in that order (after
    :meth:`reset` they equal the env's ``action_names``). ``live``: True when :meth:`read` returns
    what a device or the network holds *now* (then :func:`drive` paces the env to the wall
    clock); False for sources that are a function of ``t`` alone. ``n_steps``: how many operator
    periods the source can fill (``None``: endless).
    """

    action_names: tuple[str, ...]
    live: bool
    n_steps: int | None

    def reset(self, env: gym.Env) -> None:
        """Bind to ``env`` (its action names, operator period, home pose) and start over."""
        ...

    def read(self, t: float) -> np.ndarray:
        """The channels at operator time ``t`` [s] since :meth:`reset`, float64, NaN = missing."""
        ...

    def close(self) -> None:
        """Release the device or the network streams."""
        ...


@dataclass
class DriveResult:
    """What :func:`drive` saw: the actions sent, the rewards, and how the run ended.

    ``sensor_faults`` counts, per channel name, the steps the env flagged it as a dropout;
    ``late_steps`` the steps whose operator period the loop overran (live pacing only).
    """

    actions: np.ndarray
    rewards: np.ndarray
    terminated: bool
    truncated: bool
    info: dict[str, Any]
    sensor_faults: dict[str, int] = field(default_factory=dict)
    late_steps: int = 0

    @property
    def steps(self) -> int:
        return len(self.actions)


def drive(
    env: gym.Env,
    source: ChannelSource,
    seconds: float | None = None,
    *,
    seed: int | None = None,
    realtime: bool | None = None,
) -> DriveResult:
    """Reset ``env`` and ``source``, then step the env with the source's channels.

    Runs for ``seconds`` [s] of operator time (rounded to whole operator periods), or, when
    ``None``, until the source runs out (``source.n_steps``) or the episode ends. Stops early
    when the episode terminates or is truncated. ``realtime`` (default: ``source.live``) reads
    sample k at wall-clock time k·dt after the start, so a live source is sampled once per
    operator period; a recorded source is run as fast as the simulation goes. Wrap ``env`` in
    :class:`bimanual_gym.demos.recording.SessionRecorder` to record the session.
    """
    u = env.unwrapped
    dt = float(u.dt)
    if seconds is not None and not (np.isfinite(seconds) and seconds > 0.0):
        raise ValueError(f"seconds must be positive and finite, got {seconds!r}")
    env.reset(seed=seed)
    source.reset(env)
    check_channel_names(source.action_names, u.action_names, type(source).__name__)
    order = None
    if tuple(source.action_names) != tuple(u.action_names):
        index = {name: i for i, name in enumerate(source.action_names)}
        order = np.array([index[name] for name in u.action_names])
    if seconds is not None:
        steps = round(seconds / dt)
        if source.n_steps is not None:
            steps = min(steps, source.n_steps)
    elif source.n_steps is not None:
        steps = source.n_steps
    elif env.spec is not None and env.spec.max_episode_steps is not None:
        steps = env.spec.max_episode_steps
    elif getattr(u, "max_episode_steps", None) is not None:
        steps = u.max_episode_steps  # the task's own time limit
    else:
        raise ValueError("the source is endless and the env has no time limit: pass seconds")
    paced = source.live if realtime is None else realtime

    actions, rewards = [], []
    faults: dict[str, int] = {}
    terminated = truncated = False
    info: dict[str, Any] = {}
    late = 0
    start = time.perf_counter()
    for k in range(steps):
        if paced:
            due = start + k * dt
            now = time.perf_counter()
            if now < due:
                time.sleep(due - now)
            elif now > due + dt:
                late += 1
        action = np.asarray(source.read(k * dt), dtype=np.float64)
        if order is not None:
            action = action[order]
        _, reward, terminated, truncated, info = env.step(action)
        actions.append(action)
        rewards.append(reward)
        for name in info.get("sensor_faults", ()):
            faults[name] = faults.get(name, 0) + 1
        if terminated or truncated:
            break
    n = len(u.action_names)
    return DriveResult(
        actions=np.array(actions).reshape(-1, n),
        rewards=np.array(rewards, dtype=np.float64),
        terminated=bool(terminated),
        truncated=bool(truncated),
        info=info,
        sensor_faults=faults,
        late_steps=late,
    )
