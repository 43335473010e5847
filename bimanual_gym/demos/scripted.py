"""Run simulated operators through a task and collect each episode's metrics.

Which operator drives an env, under which strategies and wrappers, is its task family's
declaration (:mod:`bimanual_gym.envs.registry`); nothing here names a family."""

from __future__ import annotations

import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.envs.registry import STRATEGIES, Strategy, families, family_of
from bimanual_gym.policies import OperatorParams, ScriptedOperator
from bimanual_gym.policies.haptic_operator import HapticOperator


@dataclass(frozen=True)
class EpisodeResult:
    seed: int
    success: bool
    failure: str | None
    steps: int
    metrics: dict[str, float]
    cycle_s: float  # the operator's whole repetition: the plan, or the episode if longer
    # Per step (time [s], left and right pad normal force [N]); empty unless asked for.
    force_trace: np.ndarray


def default_strategy(env_id: str) -> str:
    """The env's family's first strategy (dual-arm for the armband tasks, assisted for the
    haptic-device ones)."""
    return family_of(env_id).default_strategy.name


def scripted_operator(env: gym.Env, strategy_name: str, seed: int, params: Any = None):
    """A simulated operator for one episode of ``env`` under the strategy (its family's)."""
    chosen = strategy(strategy_name)
    family = next(f for f in families() if f.name == chosen.family)
    return family.scripted_operator(env, chosen, seed, params)


def strategy(name: str) -> Strategy:
    try:
        return STRATEGIES[name]
    except KeyError:
        raise KeyError(f"unknown strategy {name!r}; strategies: {list(STRATEGIES)}") from None


def run_episode(
    env: gym.Env,
    operator: ScriptedOperator | HapticOperator,
    seed: int,
    extra_steps: int = 25,
    trace: bool = False,
) -> EpisodeResult:
    """One seeded episode: the operator executes its plan; the episode ends on success,
    failure, the time limit, or ``extra_steps`` after the plan is done. ``trace``: the pads'
    normal forces per step (arms with pad touch sensors)."""
    obs, _ = env.reset(seed=seed)
    u = env.unwrapped
    operator.reset(u)
    pads = [p.touch_sensor for p in u.robot_parts if p.name in u.sides and p.touch_sensor]
    touch = [u.data.sensor(sensor).data for sensor in pads]
    steps, after_plan, forces = 0, 0, []
    info: dict = {}
    while True:
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
        steps += 1
        after_plan += operator.done
        if trace:
            forces.append((u.data.time, *(float(t[0]) for t in touch)))
        if terminated or truncated or after_plan > extra_steps:
            break
    return EpisodeResult(
        seed=seed,
        success=bool(info["is_success"]),
        failure=info["failure"],
        steps=steps,
        metrics=dict(info["metrics"]),
        cycle_s=max(steps * u.dt, getattr(operator, "execution_s", 0.0)),
        force_trace=np.array(forces).reshape(-1, 1 + len(touch)),
    )


def make_env(
    env_id: str, params: Any = None, strategy_name: str = "dual-arm", **make_kwargs
) -> gym.Env:
    """The env with what its family makes for ``params``' subject (the armbands calibrated
    for it) unless the caller brings it, wrapped for the strategy."""
    chosen = strategy(strategy_name)
    family = family_of(env_id)
    if chosen.family != family.name:
        raise ValueError(f"strategy {strategy_name!r} does not apply to {env_id}")
    for key, value in family.make_kwargs(params).items():
        make_kwargs.setdefault(key, value)
    return chosen.wrap(gym.make(env_id, **make_kwargs))


def run_scripted(
    env_id: str,
    seeds: Iterable[int],
    params: OperatorParams | None = None,
    progress: bool = False,
    strategy_name: str = "dual-arm",
    **make_kwargs,
) -> list[EpisodeResult]:
    """Episodes of one simulated subject (``params``), its interface calibrated first."""
    env = make_env(env_id, params, strategy_name, **make_kwargs)
    seeds = list(seeds)
    results = []
    for i, seed in enumerate(seeds):
        operator = scripted_operator(env, strategy_name, seed, params)
        results.append(run_episode(env, operator, seed))
        if progress:
            r = results[-1]
            status = "success" if r.success else f"failed ({r.failure or 'time'})"
            print(f"[{i + 1}/{len(seeds)}] seed {seed}: {status}, {r.steps} steps", file=sys.stderr)
    env.close()
    return results


def metrics_table(results: list[EpisodeResult]) -> str:
    """A plain-text table: one row per episode, then the mean of each metric."""
    keys = list(results[0].metrics)
    header = ["seed", *keys]
    rows = [[str(r.seed), *(f"{r.metrics[k]:.3f}" for k in keys)] for r in results]
    rows.append(["mean", *(f"{np.mean([r.metrics[k] for r in results]):.3f}" for k in keys)])
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(header)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(header, widths, strict=True))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(row, widths, strict=True)) for row in rows]
    return "\n".join(lines)


def render_scene(env_id: str, path: Path, width: int = 640, height: int = 480) -> Path:
    """Write a PNG of the task's start scene from its overview camera."""
    env = gym.make(env_id, render_mode="rgb_array", width=width, height=height)
    env.reset(seed=0)
    frame = env.render()
    env.close()
    plt = require("matplotlib.pyplot", "viz")
    path.parent.mkdir(parents=True, exist_ok=True)
    plt.imsave(path, frame)
    return path
