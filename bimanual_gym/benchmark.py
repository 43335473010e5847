"""Env-step cost against raw MuJoCo on the same model, measured side by side in one run.

The env steps of a recorded scripted episode are timed; then, for each of those steps, the
physics state before it and the controller settings it wrote are restored and ``mj_step`` is
timed for the same substeps. The ratio env / raw therefore compares identical physics work on
the same machine in the same run (the machine is noisy: ratios of medians).
"""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np


@dataclass(frozen=True)
class BenchmarkResult:
    env_id: str
    steps: int
    substeps: int
    env_step_s: float  # median wall time of one env step
    raw_step_s: float  # median wall time of substeps x mj_step on the same state
    operator_period_s: float
    ratio: float  # median over repeats of (median env step / median raw step)
    ratio_range: tuple[float, float]

    @property
    def steps_per_s(self) -> float:
        return 1.0 / self.env_step_s

    @property
    def real_time_factor(self) -> float:
        return self.operator_period_s / self.env_step_s

    @property
    def raw_real_time_factor(self) -> float:
        return self.operator_period_s / self.raw_step_s

    def table(self) -> str:
        rows = [
            ("env", self.env_id),
            ("steps timed", f"{self.steps} (x{self.substeps} physics steps of 1 ms)"),
            ("env step", f"{self.env_step_s * 1e6:.0f} us  ({self.steps_per_s:.0f} steps/s)"),
            ("raw mj_step x substeps", f"{self.raw_step_s * 1e6:.0f} us"),
            (
                "ratio env / raw",
                f"{self.ratio:.3f}   (target <= 1.3; repeats "
                f"{self.ratio_range[0]:.3f}-{self.ratio_range[1]:.3f})",
            ),
            ("real-time factor", f"{self.real_time_factor:.1f}x   (target >= 40x)"),
            ("raw physics real-time factor", f"{self.raw_real_time_factor:.1f}x"),
        ]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


def _make(env_id: str) -> gym.Env:
    """The env as its default simulated operator drives it (armbands calibrated, or the haptic
    devices with assistance)."""
    from bimanual_gym.demos.scripted import default_strategy, make_env

    return make_env(env_id, None, default_strategy(env_id))


def _record_actions(env_id: str, seed: int) -> list[np.ndarray]:
    from bimanual_gym.demos.scripted import default_strategy, scripted_operator

    env = _make(env_id)
    operator = scripted_operator(env, default_strategy(env_id), seed)
    obs, _ = env.reset(seed=seed)
    operator.reset(env.unwrapped)
    actions = []
    while True:
        actions.append(operator.act(obs))
        obs, _, terminated, truncated, _ = env.step(actions[-1])
        if terminated or truncated or operator.done:
            break
    env.close()
    return actions


def benchmark(env_id: str = "bimanual_gym/BoxPickPlace-v0", seed: int = 0, repeats: int = 5):
    """Time a scripted episode's steps ``repeats`` times; returns a :class:`BenchmarkResult`.

    Once, untimed, the (deterministic) episode is replayed recording per step the physics state
    before it and the controller settings it wrote into the model. Then, ``repeats`` times,
    pass A times ``env.step`` over the episode with nothing else in the loop and pass B
    restores each recorded state and settings and times ``mj_step`` x substeps alone: the same
    physics work, without the framework. The reported times are the medians over all steps;
    the ratio is the median of the per-repeat ratios, so a slow spell of the (shared, noisy)
    machine during one pass does not decide it.
    """
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    actions = _record_actions(env_id, seed)
    env = _make(env_id).unwrapped
    model, data = env.model, env.data
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    size = mujoco.mj_stateSize(model, spec)
    # What the controllers and tasks write into the model (the rest is in the state).
    written = ("actuator_gear", "actuator_biasprm", "wrap_prm", "body_gravcomp", "geom_rgba")
    env.reset(seed=seed)
    states, settings = [], []
    for action in actions:
        state = np.empty(size)
        mujoco.mj_getState(model, data, state, spec)
        env.step(action)
        states.append(state)
        settings.append([getattr(model, name).copy() for name in written])
    env_times, raw_times, ratios = [], [], []
    clock = time.perf_counter
    for _ in range(repeats):
        env.reset(seed=seed)
        env_pass = []
        for action in actions:
            t0 = clock()
            env.step(action)
            env_pass.append(clock() - t0)
        raw_pass = []
        for state, values in zip(states, settings, strict=True):
            mujoco.mj_setState(model, data, state, spec)
            for name, value in zip(written, values, strict=True):
                getattr(model, name)[:] = value
            t0 = clock()
            mujoco.mj_step(model, data, nstep=env.substeps)
            raw_pass.append(clock() - t0)
        env_times += env_pass
        raw_times += raw_pass
        ratios.append(float(np.median(env_pass) / np.median(raw_pass)))
    return BenchmarkResult(
        env_id=env_id,
        steps=len(env_times),
        substeps=env.substeps,
        env_step_s=float(np.median(env_times)),
        raw_step_s=float(np.median(raw_times)),
        operator_period_s=env.dt,
        ratio=float(np.median(ratios)),
        ratio_range=(min(ratios), max(ratios)),
    )
