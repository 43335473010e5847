"""Reinforcement-learning baselines with stable-baselines3: PPO and SAC on any of our tasks,
acting through the task-space action with normalised observations.

The agent's env (``make_learning_env``): the registered task → :class:`TaskSpaceAction` (per arm
an end-effector displacement and rotation plus the family's controls, turned into the
operator's channels, so the whole interface pipeline runs) → :class:`NormalizeChannels`
(float32, bounded observations in [−1, 1]) → the shaping terms the task needs
(:data:`SHAPING`, named, in ``info["reward_terms"]``) → ``TimeLimit`` at ``episode_s`` →
``Monitor``. Vectorised over ``n_envs`` sub-envs on up to one worker process per core
(:class:`~bimanual_gym.vector_env.SharedMemoryVectorEnv` through its stable-baselines3 adapter:
each worker steps its block of sub-envs per message and the arrays lie in shared memory, where
``SubprocVecEnv``, ``vec_env="subproc"``, pays a pipe round trip per env and step), observations
further
standardised by running statistics (``VecNormalize``; the statistics are saved beside the
model and frozen for evaluation).

Budget: training stops at ``total_steps`` or after ``wall_clock_s`` (whichever first). The
intended full budget is ≤ 2 h of this 2-core machine per run (``scripts/train_sb3.py``
documents it); the runs in ``docs/results/rl/`` say what they had.

Outputs in ``out``: ``progress.csv`` (stable-baselines3's logger: rollout returns, losses; and
TensorBoard event files when tensorboard is installed), ``eval.csv`` (success rate and return
of ``eval_episodes`` seeded episodes every ``eval_every_steps``), ``curves.png``, ``model.zip``,
``vecnormalize.pkl``, ``result.json`` (the final evaluation: success rate with its 95 % Wilson
interval over seeded episodes, mean return, the task's mean metrics, steps, wall time, the
command's config, the shaping terms it had).
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym._extras import progress_bar, require
from bimanual_gym.learning.evaluate import wilson_interval
from bimanual_gym.vector_env import SharedMemoryVectorEnv, as_sb3
from bimanual_gym.wrappers import NormalizeChannels, TaskSpaceAction

ALGOS = ("ppo", "sac")
# How the n_envs sub-envs are stepped: our shared-memory vector env (default; the workers step
# blocks of sub-envs per message, README "Scaling out") or stable-baselines3's own
# SubprocVecEnv (one process per sub-env, a pipe round trip per step).
VEC_ENVS = ("shared_memory", "subproc")
EVAL_SEED0 = 10_000
# Worker processes step envs only (no torch in them): fork starts them in a fraction of a
# second, where spawn / forkserver re-import torch and MuJoCo in each (seconds apiece).
START_METHOD = (
    "fork" if "fork" in __import__("multiprocessing").get_all_start_methods() else "spawn"
)  # evaluation episodes use seeds EVAL_SEED0, EVAL_SEED0 + 1, ...


# Our defaults where stable-baselines3's do not fit a CPU budget of minutes to 2 hours (its
# others stand): PPO collects 512 steps per env per update in minibatches of 128; SAC learns
# from step 1000 on, with 128-sample batches and a 128 x 128 MLP (not 256 x 256), so a gradient
# step costs about a quarter and the replay buffer (1e6) is kept.
ALGO_DEFAULTS: dict[str, dict[str, Any]] = {
    "ppo": {"n_steps": 512, "batch_size": 128},
    "sac": {"learning_starts": 1000, "batch_size": 128, "policy_kwargs": {"net_arch": [128, 128]}},
}


# -- shaping: named reward terms some tasks need to learn --------------------------------------
# A term is ``term(env, terms, last_terms) -> float``: the unwrapped task's env, this step's
# own reward terms and the previous step's (None at an episode's first step).


def eraser_approach(env: gym.Env, terms: dict[str, float], last: dict[str, float] | None) -> float:
    """WhiteboardWipe: −0.01 × the distance [m] from the eraser's felt face to the board's face
    centre, per step. The task's own terms pay only once the felt touches the ink
    (``wiped``, ``force_in_bounds``); the eraser starts 18 cm off the board, a distance random
    actions do not cross. Scaled like the pose task's ``pose_error`` term (≤ 0.02 a step)."""
    u = env.unwrapped
    reading = u.task.read(u.data)
    return -0.01 * float(np.linalg.norm(reading.eraser_pos - reading.board_pos))


# Φ's weight on each of BoxPickPlace's own per-step terms (box_workcell.handling_terms and
# ``place``): 5 per metre of the pads' distance to the box faces (``reach`` is 0.1 × −d), 1 for
# the grip, 5 for the full 15 cm lift, 10 per metre of the box's distance to the goal; the
# outcome terms (±10) stand beside them.
BOX_PROGRESS_WEIGHTS = {"reach": 50.0, "grasp": 10.0, "lift": 10.0, "place": 10.0}


def box_progress(env: gym.Env, terms: dict[str, float], last: dict[str, float] | None) -> float:
    """BoxPickPlace: pays the *change* of the task's handling and place terms instead of their
    value, Φ(s′) − Φ(s) with Φ = Σ w·term (:data:`BOX_PROGRESS_WEIGHTS`; potential-based
    shaping, Ng, Harada & Russell 1999, undiscounted).

    The task's own terms pay the distances every step (−0.35 a step at the start), so living
    costs and the quickest failure pays best: an hour of PPO learned to tip the box within 7
    steps (return −14 against −652 for trying; ``docs/results/rl/README.md``). With this term
    the per-step values cancel: holding still earns 0, a failure costs its 10, and reaching,
    gripping, lifting and carrying earn what they gain (given back if undone)."""

    def phi(t: dict[str, float]) -> float:
        return sum(w * t[n] for n, w in BOX_PROGRESS_WEIGHTS.items())

    gained = 0.0 if last is None else phi(terms) - phi(last)
    return gained - sum(terms[n] for n in BOX_PROGRESS_WEIGHTS)


# Per task (the registered id without namespace and version), the shaping terms added.
SHAPING: dict[str, dict[str, Callable[..., float]]] = {
    "BoxPickPlace": {"progress": box_progress},
    "WhiteboardWipe": {"eraser_approach": eraser_approach},
    "WhiteboardClean": {"eraser_approach": eraser_approach},
}


class ShapingTerms(gym.Wrapper):
    """Adds named reward terms: each is put in ``info["reward_terms"]`` and the reward."""

    def __init__(self, env: gym.Env, terms: dict[str, Callable[..., float]]) -> None:
        super().__init__(env)
        self.terms = dict(terms)
        self._last: dict[str, float] | None = None  # the task's own terms, previous step

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        self._last = None
        return self.env.reset(**kwargs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        own = dict(info.get("reward_terms", {}))
        extra = {name: term(self.env, own, self._last) for name, term in self.terms.items()}
        self._last = own
        info["reward_terms"] = {**own, **extra}
        return obs, float(reward) + sum(extra.values()), terminated, truncated, info


def task_name(env_id: str) -> str:
    return env_id.split("/")[-1].rsplit("-v", 1)[0]


def make_learning_env(env_id: str, episode_s: float | None = None) -> gym.Env:
    """The agent's view of a task (module docstring); ``episode_s`` None: the task's limit."""
    env = gym.make(env_id)
    dt = env.unwrapped.dt
    max_steps = env.unwrapped.max_episode_steps if episode_s is None else round(episode_s / dt)
    env = NormalizeChannels(TaskSpaceAction(env.unwrapped))
    shaping = SHAPING.get(task_name(env_id), {})
    if shaping:
        env = ShapingTerms(env, shaping)
    return gym.wrappers.TimeLimit(env, max_episode_steps=max_steps)


@dataclass(frozen=True)
class RLConfig:
    """One training run. ``episode_s``: the RL horizon (shorter than the task's own limit, so
    that a 15-minute budget sees a few hundred episodes); ``n_envs``: processes (default: the
    machine's cores); ``algo_kwargs``: passed to the algorithm (its defaults otherwise)."""

    env_id: str = "bimanual_gym/BoxPickPlace-v0"
    algo: str = "ppo"
    total_steps: int = 1_000_000
    wall_clock_s: float = 7200.0
    episode_s: float = 20.0
    n_envs: int = field(default_factory=lambda: os.cpu_count() or 1)
    vec_env: str = "shared_memory"
    seed: int = 0
    eval_episodes: int = 20
    eval_every_steps: int = 50_000
    algo_kwargs: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.algo not in ALGOS:
            raise ValueError(f"unknown algo {self.algo!r}; valid: {ALGOS}")
        if self.vec_env not in VEC_ENVS:
            raise ValueError(f"unknown vec_env {self.vec_env!r}; valid: {VEC_ENVS}")
        if self.env_id not in gym.registry:
            raise ValueError(f"unknown env id {self.env_id!r}")
        for name in ("total_steps", "n_envs", "eval_episodes", "eval_every_steps"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        for name in ("wall_clock_s", "episode_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")


def evaluate(
    model: Any, vec_normalize: Any, config: RLConfig, episodes: int, progress: bool = False
) -> dict[str, Any]:
    """``episodes`` seeded episodes (seeds EVAL_SEED0 + i) of the deterministic policy:
    success rate with its 95 % Wilson interval, mean return, mean of each task metric."""
    env = make_learning_env(config.env_id, config.episode_s)
    successes, returns, metrics = 0, [], []
    bar = progress_bar(episodes, "evaluate", "episode", progress)
    for i in range(episodes):
        obs, _ = env.reset(seed=EVAL_SEED0 + i)
        total, success, info = 0.0, False, {}
        while True:
            norm_obs = vec_normalize.normalize_obs(obs[None]) if vec_normalize else obs[None]
            action, _ = model.predict(norm_obs, deterministic=True)
            obs, reward, terminated, truncated, info = env.step(action[0])
            total += reward
            success |= bool(info.get("is_success", False))
            if terminated or truncated:
                break
        successes += success
        returns.append(total)
        metrics.append(info.get("metrics", {}))
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    env.close()
    lo, hi = wilson_interval(successes, episodes)
    keys = sorted({k for m in metrics for k, v in m.items() if isinstance(v, int | float)})
    return {
        "episodes": episodes,
        "success_rate": successes / episodes,
        "success_ci95": [lo, hi],
        "mean_return": float(np.mean(returns)),
        "metrics_mean": {k: float(np.mean([m[k] for m in metrics if k in m])) for k in keys},
    }


def train(config: RLConfig, out: Path, progress: bool = True) -> dict[str, Any]:
    """Train one agent (module docstring); returns the final evaluation (also ``result.json``)."""
    sb3 = require("stable_baselines3", "rl")
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    factories = [
        _EnvFactory(config.env_id, config.episode_s, config.seed + i) for i in range(config.n_envs)
    ]
    if config.n_envs > 1 and config.vec_env == "subproc":
        venv = SubprocVecEnv(factories, start_method=START_METHOD)
    elif config.n_envs > 1:
        workers = min(config.n_envs, os.cpu_count() or 1)
        venv = as_sb3(SharedMemoryVectorEnv(factories, workers, context=START_METHOD))
    else:
        venv = DummyVecEnv(factories)
    venv = VecNormalize(venv, norm_obs=True, norm_reward=True, clip_obs=10.0)
    algo = {"ppo": sb3.PPO, "sac": sb3.SAC}[config.algo]
    # One torch thread: the env processes have the other cores (on 2 cores, two torch threads
    # fighting the envs made the tiny SAC run 3x slower).
    require("torch", "rl").set_num_threads(1)
    kwargs = {**ALGO_DEFAULTS[config.algo], **config.algo_kwargs}
    model = algo("MlpPolicy", venv, seed=config.seed, verbose=0, device="cpu", **kwargs)
    formats = ["csv"]
    try:
        import tensorboard  # noqa: F401

        formats.append("tensorboard")
    except ImportError:
        pass
    model.set_logger(configure(str(out), formats))

    eval_rows: list[dict[str, Any]] = []
    start = time.monotonic()

    class Budget(BaseCallback):
        """Stops at the wall-clock budget; evaluates every ``eval_every_steps``."""

        def __init__(self) -> None:
            super().__init__()
            self.next_eval = config.eval_every_steps
            self.bar = progress_bar(
                config.total_steps, f"{config.algo} {task_name(config.env_id)}", "step", progress
            )

        def _on_step(self) -> bool:
            if self.bar is not None:
                self.bar.update(self.training_env.num_envs)
            if self.num_timesteps >= self.next_eval:
                self.next_eval += config.eval_every_steps
                venv.training = False
                row = evaluate(self.model, venv, config, config.eval_episodes)
                venv.training = True
                eval_rows.append(
                    {
                        "steps": self.num_timesteps,
                        "wall_s": time.monotonic() - start,
                        "success_rate": row["success_rate"],
                        "mean_return": row["mean_return"],
                    }
                )
                _write_csv(out / "eval.csv", eval_rows)
            return time.monotonic() - start < config.wall_clock_s

    callback = Budget()
    # log_interval 1: every PPO update, every SAC episode (its default, 4, logs nothing in a
    # tiny run).
    model.learn(total_timesteps=config.total_steps, callback=callback, log_interval=1)
    if callback.bar is not None:
        callback.bar.close()
    wall = time.monotonic() - start
    steps = int(model.num_timesteps)
    model.save(out / "model.zip")
    venv.save(str(out / "vecnormalize.pkl"))
    venv.training = False
    final = evaluate(model, venv, config, config.eval_episodes, progress=progress)
    venv.close()
    eval_rows.append(
        {
            "steps": steps,
            "wall_s": wall,
            "success_rate": final["success_rate"],
            "mean_return": final["mean_return"],
        }
    )
    _write_csv(out / "eval.csv", eval_rows)
    result = {
        "config": asdict(config),
        "shaping": sorted(SHAPING.get(task_name(config.env_id), {})),
        "steps": steps,
        "train_wall_s": wall,
        "steps_per_s": steps / wall,
        "final": final,
    }
    (out / "result.json").write_text(json.dumps(result, indent=2) + "\n")
    plot_curves(out)
    return result


class _EnvFactory:
    """A picklable env constructor for the worker processes (seeded, monitored)."""

    def __init__(self, env_id: str, episode_s: float, seed: int) -> None:
        self.env_id, self.episode_s, self.seed = env_id, episode_s, seed

    def __call__(self) -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        import bimanual_gym  # noqa: F401  (registers the ids in a spawned process)

        env = Monitor(make_learning_env(self.env_id, self.episode_s), info_keywords=("is_success",))
        env.reset(seed=self.seed)
        env.action_space.seed(self.seed)
        return env


def _write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _read_csv(path: Path) -> dict[str, np.ndarray]:
    with path.open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        return {}
    out = {}
    for key in rows[0]:
        try:
            out[key] = np.array([float(r[key]) if r[key] != "" else np.nan for r in rows])
        except ValueError:
            continue
    return out


def plot_curves(out: Path) -> Path:
    """``curves.png``: the training episodes' mean return and success against steps
    (``progress.csv``), and the seeded evaluations' success rate (``eval.csv``)."""
    plt = require("matplotlib.pyplot", "viz")
    out = Path(out)
    progress = _read_csv(out / "progress.csv") if (out / "progress.csv").exists() else {}
    evals = _read_csv(out / "eval.csv") if (out / "eval.csv").exists() else {}
    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(10, 3.6))
    steps = progress.get("time/total_timesteps")
    if steps is not None and "rollout/ep_rew_mean" in progress:
        ax_r.plot(steps, progress["rollout/ep_rew_mean"], label="training episodes")
    ax_r.set_xlabel("environment steps")
    ax_r.set_ylabel("mean episode return")
    if steps is not None and "rollout/success_rate" in progress:
        ax_s.plot(steps, progress["rollout/success_rate"], label="training episodes")
    if "steps" in evals:
        ax_s.plot(evals["steps"], evals["success_rate"], "o-", label="seeded evaluation")
    ax_s.set_ylim(-0.05, 1.05)
    ax_s.set_xlabel("environment steps")
    ax_s.set_ylabel("success rate")
    for ax in (ax_r, ax_s):
        if ax.get_lines():
            ax.legend(loc="best")
    fig.suptitle(out.name)
    fig.tight_layout()
    path = out / "curves.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# -- results table ------------------------------------------------------------------------------


def scripted_reference(env_id: str, episodes: int, episode_s: float) -> dict[str, Any]:
    """The task's default simulated operator (000's dual-arm subject; 003's subject without
    assistance, as the agent's env has none) on the evaluation's seeds and horizon."""
    from bimanual_gym.demos.scripted import default_strategy, run_scripted

    strategy = "dual-arm" if default_strategy(env_id) == "dual-arm" else "unassisted"
    max_steps = round(episode_s / gym.make(env_id).unwrapped.dt)
    results = run_scripted(
        env_id,
        range(EVAL_SEED0, EVAL_SEED0 + episodes),
        strategy_name=strategy,
        max_episode_steps=max_steps,
    )
    successes = sum(r.success for r in results)
    keys = sorted({k for r in results for k in r.metrics})
    return {
        "strategy": strategy,
        "episodes": episodes,
        "success_rate": successes / episodes,
        "success_ci95": list(wilson_interval(successes, episodes)),
        "metrics_mean": {k: float(np.mean([r.metrics[k] for r in results])) for k in keys},
    }


def results_table(root: Path, metric_keys: dict[str, tuple[str, ...]] | None = None) -> str:
    """A Markdown table of every run under ``root`` (one folder with ``result.json`` each)
    beside the scripted operator on the same seeds and horizon (``scripted_<task>.json``,
    computed once and kept)."""
    root = Path(root)
    metric_keys = metric_keys or {
        "BoxPickPlace": ("contact_time_s",),
        "WhiteboardWipe": ("wiped_surface_pct", "bounded_force_pct"),
    }
    rows = [
        "| task | agent | env steps | training wall time | success (95 % CI) | mean return | "
        "task metrics (mean) |",
        "|---|---|---|---|---|---|---|",
    ]
    runs = sorted(p.parent for p in root.glob("*/result.json"))
    by_task: dict[str, list[Path]] = {}
    for run in runs:
        config = json.loads((run / "result.json").read_text())["config"]
        by_task.setdefault(config["env_id"], []).append(run)
    for env_id, task_runs in by_task.items():
        task = task_name(env_id)
        keys = metric_keys.get(task, ())
        first = json.loads((task_runs[0] / "result.json").read_text())
        episodes, horizon = first["final"]["episodes"], first["config"]["episode_s"]
        cache = root / f"scripted_{task}.json"
        if not cache.exists():
            cache.write_text(
                json.dumps(scripted_reference(env_id, episodes, horizon), indent=2) + "\n"
            )
        scripted = json.loads(cache.read_text())
        for run in task_runs:
            r = json.loads((run / "result.json").read_text())
            f = r["final"]
            rows.append(
                f"| {task} | {r['config']['algo'].upper()} | {r['steps']:,} | "
                f"{r['train_wall_s'] / 60:.1f} min | {_rate(f)} | {f['mean_return']:.2f} | "
                f"{_metrics(f['metrics_mean'], keys)} |"
            )
        rows.append(
            f"| {task} | scripted operator ({scripted['strategy']}) | — | — | "
            f"{_rate(scripted)} | — | {_metrics(scripted['metrics_mean'], keys)} |"
        )
    return "\n".join(rows) + "\n"


def _rate(result: dict[str, Any]) -> str:
    lo, hi = result["success_ci95"]
    n = result["episodes"]
    k = round(result["success_rate"] * n)
    return f"{k}/{n} = {100 * result['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _metrics(metrics: dict[str, float], keys: tuple[str, ...]) -> str:
    return ", ".join(f"{k} {metrics[k]:.3g}" for k in keys if k in metrics) or "—"
