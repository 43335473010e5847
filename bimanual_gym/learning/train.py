"""``bimanual-gym train``: behaviour cloning from an exported dataset, checkpoints chosen by
rollouts, a final evaluation, the results table and the learning curve — one command.

Every ``eval_every`` optimisation steps the current policy is saved
(``checkpoints/step_NNNNNN``) and rolled out on ``val_episodes`` validation seeds; the
checkpoint with the highest validation success (then the highest mean return of those
episodes, the task's own progress: a long task's checkpoints may all fail, as WhiteboardWipe's
did while one wiped 86 % and the others nothing; then the later one: it has trained longer) is
``best`` — by rollouts, not by validation loss, which robomimic (Mandlekar et al.
2021) found a poor predictor of a BC policy's success. ``best`` is then evaluated on
``test_episodes`` test seeds, disjoint from the validation seeds and from the demonstrations'
(collected from seed 0 up). Training stops at ``steps`` or after ``minutes`` of training
(rollouts not counted), whichever comes first; the last checkpoint is always evaluated.

Written into ``out``: ``checkpoints/``, ``best/`` (a copy), ``curve.csv`` (step, minutes, loss,
validation successes and mean return), ``learning_curve.png`` (``[viz]`` extra),
``results.json`` and ``results.md``.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
import time
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from bimanual_gym._extras import progress_bar, require
from bimanual_gym.learning.data import TARGETS, LabelSpace, load_demonstrations
from bimanual_gym.learning.evaluate import make_env, results_table, rollouts, summarise
from bimanual_gym.learning.policies import LEARNERS, POLICY_CONFIGS, load_policy

VAL_SEED = 100_000  # validation episodes' first seed
TEST_SEED = 200_000  # test episodes' first seed


@dataclass(frozen=True)
class TrainConfig:
    """What ``train`` does besides the model (its config: :data:`POLICY_CONFIGS`)."""

    policy: str = "mlp"
    target: str = "autonomy"
    fixed_stiffness: bool = False
    steps: int = 20_000
    minutes: float | None = None
    eval_every: int = 2_000
    val_episodes: int = 10
    test_episodes: int = 100
    max_demos: int | None = None
    successful_only: bool = True
    keep_idle_start: bool = False  # autonomy: keep the frames before the first command (data.py)
    step_factor: float = 2.0
    seed: int = 0
    threads: int = 1  # torch threads (the machine is shared)
    # Fields of the task's config replaced in the validation and test rollouts
    # (evaluate.make_env), e.g. {"start_jitter_rad": 0.03}: a dataset of one fixed start, whose
    # deterministic policy would replay one episode on every seed, validated on varied starts.
    task_options: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.policy not in LEARNERS:
            raise ValueError(f"unknown policy {self.policy!r}; policies: {', '.join(LEARNERS)}")
        if self.target not in TARGETS:
            raise ValueError(f"unknown target {self.target!r}; targets: {', '.join(TARGETS)}")
        for name in ("steps", "eval_every", "threads"):
            if getattr(self, name) < 1:
                raise ValueError(f"TrainConfig.{name} must be >= 1, got {getattr(self, name)}")
        if self.val_episodes < 0 or self.test_episodes < 0:
            raise ValueError("TrainConfig: episode counts must be >= 0")
        if self.minutes is not None and not self.minutes > 0:
            raise ValueError(f"TrainConfig.minutes must be > 0, got {self.minutes}")
        if not self.step_factor > 0:
            raise ValueError(f"TrainConfig.step_factor must be > 0, got {self.step_factor}")


def _max_steps(policy: Any, factor: float) -> int:
    return max(1, round(factor * policy.meta["max_demo_steps"]))


def evaluate_checkpoint(
    checkpoint: str | Path,
    episodes: int,
    seed: int = TEST_SEED,
    step_factor: float = 2.0,
    progress: bool = True,
    task_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """Roll a saved policy out on seeds ``seed .. seed + episodes - 1``; :func:`summarise`
    plus what the policy is (name, target, demos, the training it had). ``task_options``: as
    :func:`~bimanual_gym.learning.evaluate.rollouts`', recorded in the row."""
    policy = load_policy(checkpoint)
    meta = policy.meta
    outcomes = rollouts(
        policy,
        meta["env"],
        meta["target"],
        range(seed, seed + episodes),
        _max_steps(policy, step_factor),
        progress=progress,
        desc=f"evaluate {Path(checkpoint).name}",
        task_options=task_options,
    )
    return checkpoint_row(checkpoint, meta, outcomes, task_options)


def checkpoint_row(
    checkpoint: str | Path,
    meta: dict[str, Any],
    outcomes: list,
    task_options: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """A results-table row: :func:`summarise` of ``outcomes`` plus what the policy is and the
    task options its episodes ran with."""
    train = meta.get("train", {})
    return {
        "name": policy_label(meta),
        "checkpoint": str(checkpoint),
        "target": meta["target"],
        "demos": meta["episodes"],
        "train": f"{train.get('step', '?')} steps, {train.get('minutes', float('nan')):.1f} min",
        **summarise(outcomes),
        "outcomes": [asdict(o) for o in outcomes],
        "task_options": dict(task_options or {}),
    }


def policy_label(meta: dict[str, Any]) -> str:
    """A checkpoint's name in a results table: its kind and what tells two of a kind apart
    (ACT's chunk, which decided WhiteboardWipe; the MLP's history and clock; a fixed K)."""
    c, parts = meta["config"], [meta["kind"]]
    if meta["kind"] == "act":
        parts.append(f"chunk {c['chunk_size']}/{c['n_action_steps']}")
    if c.get("history", 1) > 1:
        parts.append(f"history {c['history']}")
    if c.get("clock"):
        parts.append("clock")
    if meta["labels"]["fixed_stiffness"]:
        parts.append("fixed K")
    return " ".join(parts)


def _plot_curve(rows: list[dict[str, Any]], path: Path, title: str) -> Path | None:
    try:
        import matplotlib
    except ImportError:
        return None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from bimanual_gym.learning.evaluate import wilson_interval

    fig, (ax_loss, ax_val) = plt.subplots(1, 2, figsize=(10, 3.6))
    steps = [r["step"] for r in rows]
    ax_loss.plot(steps, [r["loss"] for r in rows], "o-")
    ax_loss.set(xlabel="optimisation step", ylabel="training loss (mean of the interval)")
    ax_loss.set_yscale("log")
    evaluated = [r for r in rows if r["val_episodes"]]
    if evaluated:
        rate = [r["val_successes"] / r["val_episodes"] for r in evaluated]
        ci = np.array([wilson_interval(r["val_successes"], r["val_episodes"]) for r in evaluated])
        x = [r["step"] for r in evaluated]
        ax_val.fill_between(x, ci[:, 0], ci[:, 1], alpha=0.25, label="Wilson 95 %")
        ax_val.plot(x, rate, "o-", label="validation rollouts")
        ax_val.legend(loc="lower right")
        returns = [r.get("val_return", float("nan")) for r in evaluated]
        ax_return = ax_val.twinx()  # the tie-breaker of the choice: the task's own progress
        ax_return.plot(x, returns, "s--", color="tab:gray")
        ax_return.set_ylabel("mean return (dashed)")
    ax_val.set(xlabel="optimisation step", ylabel="success rate", ylim=(-0.02, 1.02))
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def train(
    dataset: str | Path,
    out: str | Path,
    config: TrainConfig = TrainConfig(),
    model_config: Any = None,
    progress: bool = True,
) -> dict[str, Any]:
    """Train, select by rollouts, evaluate, report (module docstring). Returns results.json."""
    torch = require("torch", "lerobot")
    torch.set_num_threads(config.threads)
    out = Path(out)
    model_config = model_config or POLICY_CONFIGS[config.policy]()
    if not isinstance(model_config, POLICY_CONFIGS[config.policy]):
        raise TypeError(f"{config.policy} takes a {POLICY_CONFIGS[config.policy].__name__}")
    demos = load_demonstrations(
        dataset,
        config.target,
        config.successful_only,
        config.max_demos,
        drop_idle_start=False if config.keep_idle_start else None,
    )
    if config.task_options:  # an unknown field fails now, not after the first interval
        make_env(demos.env_spec, config.task_options).close()
    labels = LabelSpace.of(demos, config.fixed_stiffness)
    learner = LEARNERS[config.policy](demos, labels, model_config, config.seed)
    rng = np.random.default_rng(config.seed)
    out.mkdir(parents=True, exist_ok=True)
    print(
        f"train {config.policy} on {demos.episodes} demonstrations ({len(demos.observation)} "
        f"frames) of {demos.env_spec['id']}: target {config.target} "
        f"({len(labels.learned)} of {len(labels.names)} columns learned)",
        file=sys.stderr,
    )
    curve, losses, best = [], [], None
    trained_s, step, stop = 0.0, 0, False
    bar = progress_bar(config.steps, f"train {config.policy}", "step", progress)
    while not stop:
        start = time.perf_counter()
        losses.append(learner.train_step(rng))
        trained_s += time.perf_counter() - start
        step += 1
        if bar is not None:
            bar.update(1)
            if step % 50 == 0:
                bar.set_postfix(loss=f"{np.mean(losses[-50:]):.4f}")
        out_of_time = config.minutes is not None and trained_s >= 60 * config.minutes
        stop = step >= config.steps or out_of_time
        if step % config.eval_every and not stop:
            continue
        checkpoint = out / "checkpoints" / f"step_{step:06d}"
        learner.save(checkpoint)
        meta_path = checkpoint / "bc_policy.json"
        meta = json.loads(meta_path.read_text())
        meta["train"] = {**asdict(config), "step": step, "minutes": trained_s / 60}
        meta_path.write_text(json.dumps(meta, indent=1))
        successes, val_return = 0, float("nan")
        if config.val_episodes:
            policy = load_policy(checkpoint)
            outcomes = rollouts(
                policy,
                demos.env_spec,
                config.target,
                range(VAL_SEED, VAL_SEED + config.val_episodes),
                _max_steps(policy, config.step_factor),
                progress=progress,
                desc=f"validate step {step}",
                task_options=config.task_options,
            )
            successes = sum(o.success for o in outcomes)
            val_return = float(np.mean([o.reward for o in outcomes]))
        curve.append(
            {
                "step": step,
                "minutes": trained_s / 60,
                "loss": float(np.mean(losses)),
                "val_successes": successes,
                "val_episodes": config.val_episodes,
                "val_return": val_return,
            }
        )
        losses = []
        score = (successes, -np.inf if np.isnan(val_return) else val_return)
        if best is None or score >= best[1]:
            best = (checkpoint, score)
        if bar is not None:
            bar.write(
                f"step {step}: loss {curve[-1]['loss']:.4f}, validation "
                f"{successes}/{config.val_episodes}"
            )
    if bar is not None:
        bar.close()

    with open(out / "curve.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(curve[0]))
        writer.writeheader()
        writer.writerows(curve)
    title = f"{config.policy} → {config.target}, {demos.episodes} demos of {demos.env_spec['id']}"
    _plot_curve(curve, out / "learning_curve.png", title)
    best_dir = out / "best"
    shutil.rmtree(best_dir, ignore_errors=True)
    shutil.copytree(best[0], best_dir)
    results: dict[str, Any] = {
        "dataset": str(dataset),
        "config": asdict(config),
        "model_config": asdict(model_config),
        "best_checkpoint": best[0].name,
        "curve": curve,
    }
    if config.test_episodes:
        row = evaluate_checkpoint(
            best_dir,
            config.test_episodes,
            TEST_SEED,
            config.step_factor,
            progress,
            config.task_options,
        )
        results["test"] = row
        table = results_table([row], table_metrics(row))
        (out / "results.md").write_text(
            f"# {title}\n\nbest checkpoint by validation rollouts: {best[0].name}\n\n{table}\n"
        )
        print(table)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    return results


def table_metrics(row: dict[str, Any]) -> list[str]:
    """The metrics worth a column of a results table: all when few, else the forces and the
    wiped surface."""
    names = list(row["metrics"])
    return names if len(names) <= 6 else [n for n in names if "force" in n or "wiped" in n][:6]
