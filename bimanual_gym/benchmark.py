"""Env-step cost against raw MuJoCo on the same model, measured side by side in one run.

The env steps of a recorded scripted episode are timed, each paired with ``mj_step`` x substeps
of raw MuJoCo from the same physics state with the same controller settings. The ratio env /
raw therefore compares identical physics work on the same machine in the same run, side by
side (the machine is noisy: ratios of medians).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

from bimanual_gym.rendering import RenderQuality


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
                f"{self.ratio:.3f}   (target <= 1.2, docs/architecture.md; repeats "
                f"{self.ratio_range[0]:.3f}-{self.ratio_range[1]:.3f})",
            ),
            ("real-time factor", f"{self.real_time_factor:.1f}x"),
            ("raw physics real-time factor", f"{self.raw_real_time_factor:.1f}x"),
            (
                "one raw mj_step (MuJoCo timers)",
                ", ".join(f"{k} {v * 1e6:.1f} us" for k, v in self.physics_breakdown.items()),
            ),
        ]
        return _table(rows)


def _table(rows: list[tuple[str, str]]) -> str:
    """Two aligned columns: a label, its figure."""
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


def _make(env_id: str, **make_kwargs) -> gym.Env:
    """The env as its default simulated operator drives it (armbands calibrated, or the haptic
    devices with assistance)."""
    from bimanual_gym.demos.scripted import default_strategy, make_env

    return make_env(env_id, None, default_strategy(env_id), **make_kwargs)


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


class _PairedStep:
    """Times one ``env.step`` and, beside it, the same physics on a second ``MjData`` of the
    model (:func:`benchmark`'s docstring): it gets the env's state from before the step with the
    target frames and controls the step wrote, and ``mj_step`` x substeps is timed on it."""

    def __init__(self, env, clock: Callable[[], float]) -> None:
        self.env, self.clock = env, clock
        self.raw = mujoco.MjData(env.model)
        self._spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._state = np.empty(mujoco.mj_stateSize(env.model, self._spec))

    def __call__(self, action: np.ndarray) -> tuple[float, float]:
        """(env step, raw step) times [s, of ``clock``] of one step of ``action``."""
        env, raw, clock = self.env, self.raw, self.clock
        model, data = env.model, env.data
        mujoco.mj_getState(model, data, self._state, self._spec)
        t0 = clock()
        env.step(action)
        env_s = clock() - t0
        mujoco.mj_setState(model, raw, self._state, self._spec)
        raw.mocap_pos[:] = data.mocap_pos
        raw.mocap_quat[:] = data.mocap_quat
        raw.ctrl[:] = data.ctrl
        t0 = clock()
        mujoco.mj_step(model, raw, nstep=env.substeps)
        return env_s, clock() - t0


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
    paired = _PairedStep(env, time.perf_counter)
    raw = paired.raw
    env_times, raw_times, ratios = [], [], []
    for timer in raw.timer:
        timer.duration, timer.number = 0.0, 0
    for _ in range(repeats):
        env.reset(seed=seed)
        env_pass, raw_pass = [], []
        for action in actions:
            env_s, raw_s = paired(action)
            env_pass.append(env_s)
            raw_pass.append(raw_s)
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


@dataclass(frozen=True)
class CameraBenchmarkResult:
    env_id: str
    camera: str
    height: int
    width: int
    frames: int  # frames timed per repeat
    quality: RenderQuality  # what the env's renderer draws at this size
    env_frame_s: float  # median wall time of env.render()
    bare_frame_s: float  # median of a bare mujoco.Renderer with the same settings
    mujoco_default_frame_s: float  # median of a bare mujoco.Renderer with MuJoCo's defaults
    env_step_s: float  # median env step without rendering, for scale
    ratio: float  # median over repeats of (median env frame / median bare frame)
    ratio_range: tuple[float, float]

    def table(self) -> str:
        q = self.quality
        drawn = ", ".join(
            f"{name} {'on' if on else 'off'}"
            for name, on in (("shadows", q.shadows), ("reflections", q.reflections))
        )
        samples = "model's" if q.multisamples is None else str(q.multisamples)
        facets = "model's" if q.slices_stacks is None else "{} x {}".format(*q.slices_stacks)
        rows = [
            ("env / camera", f"{self.env_id} / {self.camera} {self.width} x {self.height}"),
            ("render quality", f"{drawn}, multisamples {samples}, facets {facets}"),
            ("frames timed", f"{self.frames} per repeat, states along a scripted episode"),
            ("env frame (env.render())", f"{self.env_frame_s * 1e3:.2f} ms"),
            ("bare mujoco.Renderer, same", f"{self.bare_frame_s * 1e3:.2f} ms"),
            (
                "ratio env / bare",
                f"{self.ratio:.3f}   (target <= 1.1; repeats "
                f"{self.ratio_range[0]:.3f}-{self.ratio_range[1]:.3f})",
            ),
            (
                "bare, MuJoCo's defaults",
                f"{self.mujoco_default_frame_s * 1e3:.2f} ms  (shadows, reflections, the "
                f"model's multisampling and facets: "
                f"{self.mujoco_default_frame_s / self.env_frame_s:.1f}x the env's frame)",
            ),
            (
                "env step, no camera",
                f"{self.env_step_s * 1e3:.2f} ms  (a recorded frame adds "
                f"{self.env_frame_s / self.env_step_s:.1f}x a step)",
            ),
        ]
        return _table(rows)


def _bare_renderer(
    model: mujoco.MjModel, height: int, width: int, quality: RenderQuality | None
) -> mujoco.Renderer:
    """A ``mujoco.Renderer`` set up by hand, independently of ``rendering.make_renderer``:
    ``quality`` None leaves MuJoCo's defaults."""
    vis = model.vis.quality
    saved = (vis.offsamples, vis.numslices, vis.numstacks)
    if quality is not None and quality.multisamples is not None:
        vis.offsamples = quality.multisamples
    if quality is not None and quality.slices_stacks is not None:
        vis.numslices, vis.numstacks = quality.slices_stacks
    renderer = mujoco.Renderer(model, height=height, width=width)
    vis.offsamples, vis.numslices, vis.numstacks = saved
    if quality is not None:
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = quality.shadows
        renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = quality.reflections
    return renderer


def camera_benchmark(
    env_id: str = "bimanual_gym/BoxPickPlace-v0",
    width: int = 128,
    height: int = 96,
    seed: int = 0,
    repeats: int = 5,
    frames: int = 40,
    quality: RenderQuality | None = None,
) -> CameraBenchmarkResult:
    """Time the env's camera frame against a bare ``mujoco.Renderer`` of the same scene, size
    and settings, in pairs on the same states (``frames`` states spread along a scripted
    episode, ``repeats`` times; which of a pair goes first alternates): the ratio is what the
    env adds to MuJoCo's own rendering. A bare renderer with MuJoCo's defaults is timed on the
    same states in the first repeat, to show what the env's default :class:`RenderQuality`
    saves."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    actions = _record_actions(env_id, seed)
    env = _make(env_id, render_mode="rgb_array", width=width, height=height)
    u = env.unwrapped
    if quality is not None:
        u.render_quality = quality  # read when the env's renderer is created, below
    quality = u.render_quality or RenderQuality.default_for(height, width)
    camera = u.camera
    bare = _bare_renderer(u.model, height, width, quality)
    default = _bare_renderer(u.model, height, width, None)
    at = set(np.linspace(0, len(actions) - 1, min(frames, len(actions))).round().astype(int))
    clock = time.perf_counter
    env_times, bare_times, default_times, step_times, ratios = [], [], [], [], []
    for repeat in range(repeats):
        env.reset(seed=seed)
        env.render()  # the renderer exists before the first timed frame
        env_pass, bare_pass = [], []
        for k, action in enumerate(actions):
            t0 = clock()
            env.step(action)
            step_times.append(clock() - t0)
            if k not in at:
                continue

            # Alternate which goes first: the second of a pair finds caches warm.
            for first_env in (True, False) if len(env_pass) % 2 else (False, True):
                t0 = clock()
                if first_env:
                    env.render()
                else:
                    bare.update_scene(u.data, camera=camera)
                    bare.render()
                (env_pass if first_env else bare_pass).append(clock() - t0)
            if repeat == 0:
                t0 = clock()
                default.update_scene(u.data, camera=camera)
                default.render()
                default_times.append(clock() - t0)
        env_times += env_pass
        bare_times += bare_pass
        ratios.append(float(np.median(env_pass) / np.median(bare_pass)))
    bare.close()
    default.close()
    env.close()
    return CameraBenchmarkResult(
        env_id=env_id,
        camera=camera,
        height=height,
        width=width,
        frames=len(at),
        quality=quality,
        env_frame_s=float(np.median(env_times)),
        bare_frame_s=float(np.median(bare_times)),
        mujoco_default_frame_s=float(np.median(default_times)),
        env_step_s=float(np.median(step_times)),
        ratio=float(np.median(ratios)),
        ratio_range=(min(ratios), max(ratios)),
    )


class _Timed:
    """``fn`` with its wall time per call added to ``into`` (attributes pass through, so an
    autonomy layer wrapped here still offers ``render_feedback`` and is still called)."""

    def __init__(self, fn, into: list[float], clock=time.thread_time) -> None:
        self._fn, self._into, self._clock = fn, into, clock

    def __call__(self, *args, **kwargs):
        t0 = self._clock()
        try:
            return self._fn(*args, **kwargs)
        finally:
            self._into.append(self._clock() - t0)

    def __getattr__(self, name: str):
        return getattr(self._fn, name)


@dataclass(frozen=True)
class ProfileResult:
    """Where one env step's time goes: the mean per step [s] of each stage of
    :meth:`TeleopEnv.step`, over a replayed scripted episode."""

    env_id: str
    steps: int
    stages: dict[str, float]  # stage -> mean wall time per env step [s]
    env_step_s: float  # mean env step
    raw_step_s: float  # mean raw mj_step x substeps from the same states

    def table(self) -> str:
        python = sum(self.stages.values())
        rows = [("env", self.env_id), ("steps timed", str(self.steps))]
        rows += [(f"  {k}", f"{v * 1e6:7.1f} us") for k, v in self.stages.items()]
        rest = self.env_step_s - python
        rows += [
            ("  physics and the rest", f"{rest * 1e6:7.1f} us  (mj_step x substeps, kinematics)"),
            ("raw mj_step x substeps", f"{self.raw_step_s * 1e6:7.1f} us"),
            ("env step", f"{self.env_step_s * 1e6:7.1f} us"),
            (
                "Python per step",
                f"{python * 1e6:7.1f} us = {python / self.raw_step_s:.2f} x raw physics "
                f"(1.2x needs <= {0.2 * self.raw_step_s * 1e6:.0f} us, with mj_kinematics)",
            ),
        ]
        return _table(rows)


def profile(
    env_id: str = "bimanual_gym/BoxPickPlace-v0", seed: int = 0, repeats: int = 3
) -> ProfileResult:
    """Time each stage of :meth:`TeleopEnv.step` (docs/architecture.md, "Data flow of one
    step") on a recorded scripted episode, ``repeats`` times, pinned to one core: the
    interface's decode, the autonomy chain, the controller's command, the task's evaluate, the
    feedback, the observation and the info; what is left of the step is the physics
    (``mj_step`` x substeps, the closing ``mj_kinematics``) and the step's own glue. The raw
    physics of the same states is timed beside it, as in :func:`benchmark`. The stages are
    timed by wrapping the env's own objects' methods (about a microsecond a call of overhead)
    in CPU time of the thread, so the other jobs of a loaded machine count less than in the
    wall-time ratio of :func:`benchmark` (they still share the caches)."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})  # one core
    actions = _record_actions(env_id, seed)
    env = _make(env_id).unwrapped
    names = ("decode", "autonomy", "command", "evaluate", "feedback", "observe", "info")
    times: dict[str, list[float]] = {k: [] for k in names}
    env.interface.decode = _Timed(env.interface.decode, times["decode"])
    env.autonomy[:] = [_Timed(layer, times["autonomy"]) for layer in env.autonomy]
    env.controller.command = _Timed(env.controller.command, times["command"])
    env.task.evaluate = _Timed(env.task.evaluate, times["evaluate"])
    env._render_feedback = _Timed(env._render_feedback, times["feedback"])
    env._observe = _Timed(env._observe, times["observe"])
    env._info = _Timed(env._info, times["info"])
    # CPU time of this thread: other jobs' load does not count
    paired = _PairedStep(env, time.thread_time)
    env_total = raw_total = 0.0
    totals = dict.fromkeys(names, 0.0)
    steps = 0
    for _ in range(repeats):
        env.reset(seed=seed)
        for k in times:
            times[k].clear()  # the reset's own calls
        for action in actions:
            env_s, raw_s = paired(action)
            env_total += env_s
            raw_total += raw_s
            steps += 1
        for k, v in times.items():
            totals[k] += sum(v)
    env.close()
    return ProfileResult(
        env_id=env_id,
        steps=steps,
        stages={k: v / steps for k, v in totals.items()},
        env_step_s=env_total / steps,
        raw_step_s=raw_total / steps,
    )
