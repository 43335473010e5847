"""Rollouts of a BC policy in the env its demonstrations came from; success rate with a Wilson
95 % interval and the task's ``info["metrics"]``.

A learned robot policy (target ``autonomy``) drives every arm through
:class:`~bimanual_gym.wrappers.RobotPolicy` while the operator rests
(``env.unwrapped.home_action()``); a learned operator (target ``operator``) is the action. An
episode ends as the env ends it (success, failure, its time limit) or after
``step_factor`` times the longest demonstration (2 by default: the scripted operator takes
~9.5 s on BoxPickPlace, so a policy gets 19 s instead of the task's time limit; a policy that
stalls costs the evaluation no more than that).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from collections.abc import Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bimanual_gym._extras import progress_bar
from bimanual_gym.wrappers import RobotPolicy

Z_95 = 1.959963984540054  # two-sided 95 % normal quantile


@dataclass(frozen=True)
class Outcome:
    seed: int
    success: bool
    failure: str | None
    steps: int
    reward: float  # the episode's summed reward
    metrics: dict[str, float] = field(default_factory=dict)


def wilson_interval(successes: int, n: int, z: float = Z_95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (Wilson 1927); (0, 1) for n = 0."""
    if n == 0:
        return 0.0, 1.0
    if not 0 <= successes <= n:
        raise ValueError(f"successes must be in 0..{n}, got {successes}")
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z * z / (4 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def rollouts(
    policy: Any,
    env_spec: dict[str, Any],
    target: str,
    seeds: Iterable[int],
    max_steps: int,
    progress: bool = False,
    desc: str = "evaluate",
    task_options: Mapping[str, Any] | None = None,
) -> list[Outcome]:
    """One episode per seed (module docstring). ``task_options``: fields of the task's config
    replaced for these episodes (:func:`make_env`)."""
    if target not in ("autonomy", "operator"):
        raise ValueError(f"unknown target {target!r}; targets: autonomy, operator")
    seeds = list(seeds)
    with _one_torch_thread():
        env = make_env(env_spec, task_options)
        return _rollouts(policy, env, target, seeds, max_steps, progress, desc)


def make_env(env_spec: dict[str, Any], task_options: Mapping[str, Any] | None = None) -> Any:
    """The demonstrations' env (its recorded spec and wrappers), with ``task_options`` replacing
    fields of its task's config (every task's factory takes ``task=``, its config), e.g.
    ``{"start_jitter_rad": 0.03}`` to evaluate a WhiteboardWipe policy over varied starts."""
    from bimanual_gym.demos.recording import make_from_spec_dict

    env = make_from_spec_dict(env_spec)
    if not task_options:
        return env
    config = env.unwrapped.task.config
    env.close()
    fields = {f.name for f in dataclasses.fields(config)}
    unknown = sorted(set(task_options) - fields)
    if unknown:
        raise ValueError(
            f"{type(config).__name__} has no field {', '.join(unknown)}; fields: "
            f"{', '.join(sorted(fields))}"
        )
    return make_from_spec_dict(env_spec, task=dataclasses.replace(config, **task_options))


@contextmanager
def _one_torch_thread() -> Iterator[None]:
    """Torch on one thread while a policy acts on one observation at a time: its intra-op
    threads gain nothing on tensors this small and, beside other busy processes, spin: on this
    2-core machine, beside a training run, ACT's forward pass took 0.66 s on two threads, and a
    500-step WhiteboardWipe rollout 5.3 s on one (about 40 s on two)."""
    torch = sys.modules.get("torch")
    if torch is None:
        yield
        return
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


def _rollouts(
    policy: Any, env: Any, target: str, seeds: list[int], max_steps: int, progress: bool, desc: str
) -> list[Outcome]:
    if hasattr(policy, "bind"):  # a saved policy reads the channels it learned by name
        policy.bind(env.get_wrapper_attr("observation_names"))
    if target == "autonomy":
        env = RobotPolicy(env, policy)
    rest = env.unwrapped.home_action()
    bar = progress_bar(len(seeds), desc, "ep", progress)
    out = []
    for seed in seeds:
        obs, info = env.reset(seed=seed)
        if target == "operator":
            policy.reset()
        steps, total = 0, 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(
                rest if target == "autonomy" else policy(obs)
            )
            steps += 1
            total += reward
            if terminated or truncated or steps >= max_steps:
                break
        out.append(
            Outcome(
                seed=seed,
                success=bool(info["is_success"]),
                failure=info["failure"] or ("diverged" if info.get("diverged") else None),
                steps=steps,
                reward=total,
                metrics={k: float(v) for k, v in info["metrics"].items()},
            )
        )
        if bar is not None:
            bar.update(1)
            bar.set_postfix(success=f"{sum(o.success for o in out)}/{len(out)}")
    if bar is not None:
        bar.close()
    env.close()
    return out


def rollout_job(
    checkpoint: str,
    seed: int,
    step_factor: float = 2.0,
    task_options: Mapping[str, Any] | None = None,
) -> Outcome:
    """One runner job (:mod:`bimanual_gym.runner`): a saved policy's episode on ``seed``,
    loaded where the job runs (a worker keeps torch imported between jobs)."""
    from bimanual_gym.learning.policies import load_policy
    from bimanual_gym.learning.train import _max_steps

    policy = load_policy(checkpoint)
    meta = policy.meta
    (outcome,) = rollouts(
        policy,
        meta["env"],
        meta["target"],
        [seed],
        _max_steps(policy, step_factor),
        task_options=task_options,
    )
    return outcome


def evaluate_checkpoints(
    checkpoints: Sequence[Any],
    episodes: int,
    seed: int,
    config: Any = None,
    step_factor: float = 2.0,
    task_options: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """Every checkpoint on seeds ``seed .. seed + episodes - 1``, one runner job per episode
    (in process, on local cores or a Ray cluster: ``config``, a
    :class:`~bimanual_gym.runner.RunnerConfig`); one results row per checkpoint
    (``train.checkpoint_row``). An episode that raised is left out of its row's statistics and
    listed in its ``errors`` with its seed. ``task_options``: as :func:`rollouts`', recorded in
    each row."""
    from pathlib import Path

    from bimanual_gym import runner
    from bimanual_gym.learning.policies import load_policy
    from bimanual_gym.learning.train import checkpoint_row

    seeds = range(seed, seed + episodes)
    jobs = [
        runner.Job(
            rollout_job,
            {
                "checkpoint": str(c),
                "seed": s,
                "step_factor": step_factor,
                "task_options": dict(task_options or {}),
            },
            seed=s,
            label=Path(c).name,
        )
        for c in checkpoints
        for s in seeds
    ]
    results = runner.run(jobs, config or runner.RunnerConfig(desc="evaluate"))
    rows = []
    for k, checkpoint in enumerate(checkpoints):
        mine = results[k * episodes : (k + 1) * episodes]
        meta = load_policy(checkpoint).meta
        row = checkpoint_row(checkpoint, meta, [r.value for r in mine if r.ok], task_options)
        row["errors"] = [{"seed": r.seed, "error": r.error} for r in mine if not r.ok]
        rows.append(row)
    return rows


def summarise(outcomes: Sequence[Outcome]) -> dict[str, Any]:
    """Success rate, its Wilson 95 % interval, failures by kind, mean of each metric."""
    n = len(outcomes)
    k = sum(o.success for o in outcomes)
    low, high = wilson_interval(k, n)
    failures: dict[str, int] = {}
    for o in outcomes:
        if not o.success:
            failures[o.failure or "time"] = failures.get(o.failure or "time", 0) + 1
    names = sorted({m for o in outcomes for m in o.metrics})
    metrics = {}
    for m in names:
        values = np.array([o.metrics.get(m, np.nan) for o in outcomes], dtype=float)
        metrics[m] = float(np.nanmean(values)) if np.isfinite(values).any() else float("nan")
    return {
        "episodes": n,
        "successes": k,
        "success_rate": k / n if n else float("nan"),
        "ci95": [low, high],
        "failures": failures,
        "mean_steps": float(np.mean([o.steps for o in outcomes])) if n else float("nan"),
        "metrics": metrics,
        "seeds": [outcomes[0].seed, outcomes[-1].seed] if n else [],
    }


def results_table(rows: Sequence[dict[str, Any]], metrics: Sequence[str] = ()) -> str:
    """A Markdown table of evaluation rows (``summarise`` plus ``name``, ``train``)."""
    head = ["policy", "target", "demos", "train", "episodes", "success [95 % CI]", *metrics]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lo, hi = r["ci95"]
        cells = [
            r["name"],
            r.get("target", ""),
            str(r.get("demos", "")),
            r.get("train", ""),
            str(r["episodes"]),
            f"{100 * r['success_rate']:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]",
            *(f"{r['metrics'].get(m, float('nan')):.3g}" for m in metrics),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


FORCE_METRICS = (
    "left/normal_force_mean",
    "left/normal_force_var",
    "right/normal_force_mean",
    "right/normal_force_var",
)


def tabulate_runs(runs: Sequence[Any], metrics: Sequence[str] = ()) -> str:
    """One table of the test evaluations of ``train`` runs (their ``results.json``)."""
    import json
    from pathlib import Path

    rows = []
    for run in runs:
        results = json.loads((Path(run) / "results.json").read_text())
        if "test" not in results:
            raise ValueError(f"{run}: no test evaluation in results.json")
        rows.append({**results["test"], "name": f"{results['test']['name']} ({Path(run).name})"})
    return results_table(rows, metrics)


def demonstrator_row(env_id: str, seeds: Sequence[int], strategy: str = "dual-arm") -> dict:
    """The simulated operator that gave the demonstrations (``bimanual-gym collect``'s), on the
    same seeds as the policies: a results-table row (:func:`summarise`)."""
    from bimanual_gym.demos.scripted import run_scripted

    outcomes = [
        Outcome(r.seed, r.success, r.failure, r.steps, float("nan"), r.metrics)
        for r in run_scripted(env_id, seeds, strategy_name=strategy)
    ]
    return {
        "name": "scripted operator",
        "target": "operator",
        "demos": "",
        "train": "",
        **summarise(outcomes),
    }
