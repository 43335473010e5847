"""Env-step cost against raw MuJoCo on the same model, measured side by side in one run.

The env steps of a recorded scripted episode are timed, each paired with ``mj_step`` x substeps
of raw MuJoCo from the same physics state with the same controller settings. The ratio env /
raw therefore compares identical physics work on the same machine in the same run, side by
side (the machine is noisy: ratios of medians).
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
    # MuJoCo's own timers over the raw steps: mean time of one mj_step [s] per stage.
    physics_breakdown: dict[str, float]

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
            (
                "one raw mj_step (MuJoCo timers)",
                ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in self.physics_breakdown.items()),
            ),
        ]
        width = max(len(k) for k, _ in rows)
        return "\n".join(f"{k:<{width}}  {v}" for k, v in rows)


_TIMER = mujoco.mjtTimer
# Stages of one mj_step, as MuJoCo's timers split it; "other" is the rest of the step
# (kinematics, inertia, actuation, passive forces, integration).
_STAGES = {
    "collision": (_TIMER.mjTIMER_POS_COLLISION,),
    "constraints": (_TIMER.mjTIMER_POS_MAKE, _TIMER.mjTIMER_POS_PROJECT, _TIMER.mjTIMER_CONSTRAINT),
}


def _physics_breakdown(data: mujoco.MjData) -> dict[str, float]:
    steps = data.timer[_TIMER.mjTIMER_STEP].number
    per_step = {
        stage: sum(data.timer[t].duration for t in timers) / steps
        for stage, timers in _STAGES.items()
    }
    total = data.timer[_TIMER.mjTIMER_STEP].duration / steps
    return {"total": total, **per_step, "other": total - sum(per_step.values())}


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

    The env and raw MuJoCo are timed in pairs, step by step, so a slow spell of the (shared,
    noisy) machine slows both sides of a pair: ``env.step`` is timed; then a second ``MjData``
    of the same model is given the env's physics state from before that step with the target
    frames and controls the step wrote, and ``mj_step`` x substeps is timed on it: the same
    physics work, with the gains the controller just wrote into the model, without the
    framework. The reported times are medians over all steps; the ratio is the median over
    repeats of (median env step / median raw step).
    """
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    actions = _record_actions(env_id, seed)
    env = _make(env_id).unwrapped
    model, data = env.model, env.data
    raw = mujoco.MjData(model)
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    state = np.empty(mujoco.mj_stateSize(model, spec))
    env_times, raw_times, ratios = [], [], []
    clock = time.perf_counter
    for timer in raw.timer:
        timer.duration, timer.number = 0.0, 0
    for _ in range(repeats):
        env.reset(seed=seed)
        env_pass, raw_pass = [], []
        for action in actions:
            mujoco.mj_getState(model, data, state, spec)
            t0 = clock()
            env.step(action)
            env_pass.append(clock() - t0)
            mujoco.mj_setState(model, raw, state, spec)
            raw.mocap_pos[:] = data.mocap_pos
            raw.mocap_quat[:] = data.mocap_quat
            raw.ctrl[:] = data.ctrl
            t0 = clock()
            mujoco.mj_step(model, raw, nstep=env.substeps)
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
        physics_breakdown=_physics_breakdown(raw),
    )
