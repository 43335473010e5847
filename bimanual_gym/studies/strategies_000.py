"""000 §IV: dual-arm vs synergistic single-arm strategy on the three box tasks.

Protocol (000 §IV-B): each subject performs each task with both strategies; the measure is
n_s, the number of repetitions correctly performed in 2 minutes, and, for the box tilting task,
the normal contact force at both end effectors during the manipulation (Fig. 7: similar means,
higher variance with the dual-arm strategy). 000 had five subjects after one minute of
training; the simulated subjects (:func:`sample_population`) vary in anthropometry, reaction
delay, movement speed, motor noise, grip habit and armband placement, and need no training;
they plan from what they see (``policies/perception.py``), and their hands' separation drifts
while they grip (the bimanual coordination cost of ``policies/human_model.py``, what 000 §I
names as the dual-arm strategy's burden), whichever strategy they use.

Our reading of "repetitions in 2 minutes": repetitions run back to back; each costs the
subject's whole motion cycle (their plan, including releasing and retreating, or the episode
if that ran longer, e.g. until the time limit), and counts if the env judged it a success;
repetitions are started while less than 120 s of simulated time has been used.

What 000 reports (Fig. 6(a); the paper gives no numbers in the text, so only its findings are
compared): single-arm better than dual-arm on pick-and-place and tilting, with a larger spread
across subjects for dual-arm; dual-arm better on rotation; Fig. 7 force variance higher in
dual-arm.

Statistics (``studies/stats.py``): n_s and the forces with 95 % t intervals across subjects,
and dual minus single paired over the same subjects (paired t test). :func:`sensitivity` runs
every human-model parameter at ±50 % for the headline effects (n_s per strategy from success
rate and cycle time, the BoxTilt force variance of Fig. 7).
"""

from __future__ import annotations

import ast
import csv
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import numpy as np

import bimanual_gym
from bimanual_gym._extras import require
from bimanual_gym.demos.scripted import make_env, run_episode, strategy
from bimanual_gym.policies import OperatorParams, ScriptedOperator, sample_population
from bimanual_gym.policies.human_model import PARAMETER_SOURCES, scaled
from bimanual_gym.studies import sensitivity as sensitivity_table
from bimanual_gym.studies.stats import mean_ci, paired_t

BUDGET_S = 120.0  # "in a period of 2 minutes", 000 §IV-B
TASKS = ("BoxPickPlace", "BoxRotate", "BoxTilt")
STRATEGY_NAMES = ("dual-arm", "single-arm")
PAPER_FINDINGS = {  # 000 §V on Fig. 6(a): the better strategy per task
    "BoxPickPlace": "single-arm",
    "BoxRotate": "dual-arm",
    "BoxTilt": "single-arm",
}


@dataclass(frozen=True)
class Repetition:
    """One repetition of a block: its episode seed, outcome, the subject's whole cycle [s] and
    the pads' normal contact force while both hold the box [N, N^2]."""

    subject: int
    task: str
    strategy: str
    seed: int
    success: bool
    failure: str  # "" on success; the task's failure, or "incomplete"
    cycle_s: float
    force_mean: dict[str, float] = field(default_factory=dict)
    force_var: dict[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Block:
    """One subject, one task, one strategy: 2 minutes of repetitions."""

    subject: int
    task: str
    strategy: str
    n_s: int
    attempts: int
    failures: dict[str, int] = field(default_factory=dict)
    # Normal contact force during manipulation, averaged over the successful repetitions [N, N^2]
    # (0 when none succeeded).
    force_mean: dict[str, float] = field(default_factory=dict)
    force_var: dict[str, float] = field(default_factory=dict)
    repetitions: tuple[Repetition, ...] = field(default=(), compare=False, repr=False)


BLOCK_COLUMNS = tuple(f.name for f in fields(Block) if f.name != "repetitions")


def env_id(task: str) -> str:
    return f"{bimanual_gym.envs.NAMESPACE}/{task}-v0"


def run_repetition(env, subject: int, params: OperatorParams, strategy_name: str, seed: int):
    """One seeded repetition on ``env`` (made by ``make_env`` for ``strategy_name``)."""
    planner = strategy(strategy_name).planner_for(env.unwrapped.task)
    result = run_episode(env, ScriptedOperator(params, seed=seed, planner=planner), seed)
    sides = env.unwrapped.sides
    return Repetition(
        subject=subject,
        task=env.unwrapped.task.name,
        strategy=strategy_name,
        seed=seed,
        success=result.success,
        failure="" if result.success else (result.failure or "incomplete"),
        cycle_s=float(result.cycle_s),
        force_mean={s: float(result.metrics[f"{s}/normal_force_mean"]) for s in sides},
        force_var={s: float(result.metrics[f"{s}/normal_force_var"]) for s in sides},
    )


def run_block(
    task: str,
    strategy_name: str,
    subject: int,
    params: OperatorParams,
    first_seed: int,
    budget_s: float = BUDGET_S,
) -> Block:
    """Repetitions back to back until the 2-minute budget is used (module docstring)."""
    env = make_env(env_id(task), params, strategy_name)
    used, n_s, attempts, failures = 0.0, 0, 0, {}
    means: dict[str, list[float]] = {s: [] for s in env.unwrapped.sides}
    variances: dict[str, list[float]] = {s: [] for s in env.unwrapped.sides}
    repetitions = []
    while used < budget_s:
        rep = run_repetition(env, subject, params, strategy_name, first_seed + attempts)
        if used + rep.cycle_s > budget_s:  # this repetition would not finish in 2 minutes
            break
        repetitions.append(rep)
        attempts += 1
        used += rep.cycle_s
        if rep.success:
            n_s += 1
            for side in means:
                means[side].append(rep.force_mean[side])
                variances[side].append(rep.force_var[side])
        else:
            failures[rep.failure] = failures.get(rep.failure, 0) + 1
    env.close()
    return Block(
        subject=subject,
        task=task,
        strategy=strategy_name,
        n_s=n_s,
        attempts=attempts,
        failures=failures,
        force_mean={s: float(np.mean(v)) if v else 0.0 for s, v in means.items()},
        force_var={s: float(np.mean(v)) if v else 0.0 for s, v in variances.items()},
        repetitions=tuple(repetitions),
    )


def run_study(
    n_subjects: int = 5,
    tasks: Sequence[str] = TASKS,
    strategies: Sequence[str] = STRATEGY_NAMES,
    seed: int = 0,
    progress: bool = True,
    budget_s: float = BUDGET_S,
    workers: int = 1,
    ray_address: str | None = None,
    partial: Path | None = None,
) -> tuple[list[OperatorParams], list[Block]]:
    """Every subject x task x strategy block (000's design, order fixed: no learning here), one
    runner job per block (:mod:`bimanual_gym.runner`: in process for ``workers=1``, else on
    ``workers`` local cores or the Ray cluster at ``ray_address``); the blocks come back in the
    same order and with the same numbers whatever the split. A block that raises is reported on
    stderr with its subject and seed and left out."""
    from bimanual_gym import runner

    if n_subjects < 1:
        raise ValueError("n_subjects must be >= 1")
    subjects = sample_population(n_subjects, np.random.default_rng(seed))
    jobs = [
        runner.Job(
            run_block,
            {
                "task": task,
                "strategy_name": name,
                "subject": i,
                "params": params,
                "first_seed": 1000 * (i + 1),
                "budget_s": budget_s,
            },
            seed=1000 * (i + 1),
            label=f"{task} {name} subject {i}",
        )
        for task in tasks
        for name in strategies
        for i, params in enumerate(subjects)
    ]
    config = runner.RunnerConfig(
        workers=workers, ray_address=ray_address, progress=progress, desc="blocks", partial=partial
    )
    results = runner.run(jobs, config)
    for r in runner.failures(results):
        last = (r.error or "").strip().splitlines()[-1:] or ["?"]
        print(f"block failed: {r.label} (seed {r.seed}): {last[0]}", file=sys.stderr)
    blocks = [r.value for r in results if r.ok]
    if progress:
        for b in blocks:
            print(
                f"{b.task:13s} {b.strategy:10s} subject {b.subject}: "
                f"n_s = {b.n_s} of {b.attempts} {b.failures or ''}",
                file=sys.stderr,
            )
    return subjects, blocks


def _pooled_force(block: Block, key: str) -> float:
    """A block's force statistic ``key`` (force_mean or force_var) averaged over the pads."""
    values = getattr(block, key)
    return float(np.mean(list(values.values())))


def summary(blocks: Sequence[Block]) -> list[dict]:
    """Per task and strategy: n_s across subjects (mean, sd, 95 % t interval), the repetitions
    and their success rate, and each pad's force mean and variance (mean and 95 % interval
    over the subjects with at least one success)."""
    rows = []
    for task in dict.fromkeys(b.task for b in blocks):
        for name in dict.fromkeys(b.strategy for b in blocks):
            group = [b for b in blocks if b.task == task and b.strategy == name]
            if not group:
                continue
            ns = np.array([b.n_s for b in group], dtype=float)
            held = [b for b in group if b.n_s > 0]
            sides = list(group[0].force_mean)
            attempts = int(sum(b.attempts for b in group))
            failures: dict[str, int] = {}
            for b in group:
                for kind, n in b.failures.items():
                    failures[kind] = failures.get(kind, 0) + n
            row = {
                "task": task,
                "strategy": name,
                "n_s_mean": float(ns.mean()),
                "n_s_std": float(ns.std(ddof=1)) if ns.size > 1 else 0.0,
                "n_s_ci": mean_ci(ns),
                "attempts": attempts,
                "success_rate": float(ns.sum() / attempts) if attempts else math.nan,
                "failures": dict(sorted(failures.items())),
            }
            for s in sides:
                for key in ("force_mean", "force_var"):
                    ci = mean_ci([getattr(b, key)[s] for b in held])
                    row[f"{s}_{key}"] = ci.mean
                    row[f"{s}_{key}_ci"] = ci
            rows.append(row)
    return rows


def strategy_differences(blocks: Sequence[Block]) -> list[dict]:
    """Per task, dual-arm minus single-arm over the same subjects (paired t tests): n_s, and
    the pads' force mean and variance (averaged over the two pads; subjects with a success in
    both strategies)."""
    out = []
    for task in dict.fromkeys(b.task for b in blocks):
        by = {(b.strategy, b.subject): b for b in blocks if b.task == task}
        subjects = sorted(
            {s for (name, s) in by if name == "dual-arm"}
            & {s for (name, s) in by if name == "single-arm"}
        )
        if not subjects:
            continue
        dual = [by["dual-arm", s] for s in subjects]
        single = [by["single-arm", s] for s in subjects]
        held = [(d, s) for d, s in zip(dual, single, strict=True) if d.n_s and s.n_s]
        row = {
            "task": task,
            "n_subjects": len(subjects),
            "n_s": paired_t([b.n_s for b in dual], [b.n_s for b in single]),
        }
        for key in ("force_mean", "force_var"):
            row[key] = paired_t(
                [_pooled_force(d, key) for d, _ in held], [_pooled_force(s, key) for _, s in held]
            )
        out.append(row)
    return out


def _p(value: float) -> str:
    return "–" if math.isnan(value) else f"{value:.3f}"


def comparison_markdown(rows: Sequence[dict], differences: Sequence[dict] = ()) -> str:
    """The summary, the paired differences and 000's findings beside the simulation's."""
    lines = [
        "| task | strategy | n_s mean [95 % CI] (sd) | repetitions (success %) | failures | "
        "left F mean / var [N, N²] | right F mean / var [N, N²] |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        fails = ", ".join(f"{k} {n}" for k, n in r["failures"].items()) or "–"
        lines.append(
            f"| {r['task']} | {r['strategy']} | {r['n_s_ci']} ({r['n_s_std']:.1f}) | "
            f"{r['attempts']} ({100 * r['success_rate']:.0f} %) | {fails} | "
            f"{r['left_force_mean_ci']} / {r['left_force_var_ci']} | "
            f"{r['right_force_mean_ci']} / {r['right_force_var_ci']} |"
        )
    if differences:
        lines += [
            "",
            "Dual-arm minus single-arm, paired over subjects (mean [95 % CI], two-sided p of the "
            "paired t test; forces averaged over the two pads):",
            "",
            "| task | subjects | Δ n_s | p | Δ F mean [N] | p | Δ F var [N²] | p |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for d in differences:
            lines.append(
                f"| {d['task']} | {d['n_subjects']} | {d['n_s'].difference} | {_p(d['n_s'].p)} | "
                f"{d['force_mean'].difference} | {_p(d['force_mean'].p)} | "
                f"{d['force_var'].difference} | {_p(d['force_var'].p)} |"
            )
    lines += ["", "| task | better in 000 (Fig. 6a) | better here |", "|---|---|---|"]
    for task in dict.fromkeys(r["task"] for r in rows):
        by = {r["strategy"]: r["n_s_mean"] for r in rows if r["task"] == task}
        here = max(by, key=by.get) if len(set(by.values())) > 1 else "tie"
        lines.append(f"| {task} | {PAPER_FINDINGS.get(task, '?')} | {here} |")
    return "\n".join(lines)


def read_blocks(path: Path) -> list[Block]:
    """The blocks of a ``blocks.csv`` written by :func:`write_outputs` (without repetitions)."""
    with Path(path).open(newline="") as f:
        return [
            Block(
                subject=int(r["subject"]),
                task=r["task"],
                strategy=r["strategy"],
                n_s=int(r["n_s"]),
                attempts=int(r["attempts"]),
                failures=ast.literal_eval(r["failures"]),
                force_mean=ast.literal_eval(r["force_mean"]),
                force_var=ast.literal_eval(r["force_var"]),
            )
            for r in csv.DictReader(f)
        ]


def read_repetitions(path: Path) -> list[Repetition]:
    """The repetitions of a ``repetitions.csv`` written by :func:`write_outputs`."""
    with Path(path).open(newline="") as f:
        return [
            Repetition(
                subject=int(r["subject"]),
                task=r["task"],
                strategy=r["strategy"],
                seed=int(r["seed"]),
                success=r["success"] == "True",
                failure=r["failure"],
                cycle_s=float(r["cycle_s"]),
                force_mean=ast.literal_eval(r["force_mean"]),
                force_var=ast.literal_eval(r["force_var"]),
            )
            for r in csv.DictReader(f)
        ]


def force_traces(task: str, params: OperatorParams, seed: int = 0) -> dict[str, np.ndarray]:
    """One repetition per strategy with the pads' normal force per step (000 Fig. 7)."""
    traces = {}
    for name in STRATEGY_NAMES:
        env = make_env(env_id(task), params, name)
        planner = strategy(name).planner_for(env.unwrapped.task)
        result = run_episode(
            env, ScriptedOperator(params, seed=seed, planner=planner), seed, trace=True
        )
        traces[name] = result.force_trace
        env.close()
    return traces


def plot_bars(rows: Sequence[dict], path: Path) -> Path:
    """000 Fig. 6(a) style: mean n_s and its 95 % interval per task, dual-arm blue, single-arm
    orange."""
    plt = require("matplotlib.pyplot", "viz")
    tasks = list(dict.fromkeys(r["task"] for r in rows))
    colors = {"dual-arm": "tab:blue", "single-arm": "tab:orange"}
    fig, ax = plt.subplots(figsize=(6, 3.5))
    width = 0.38
    for k, name in enumerate(STRATEGY_NAMES):
        vals = [
            next((r for r in rows if r["task"] == t and r["strategy"] == name), None) for t in tasks
        ]
        x = np.arange(len(tasks)) + (k - 0.5) * width
        ax.bar(
            x,
            [v["n_s_mean"] if v else 0 for v in vals],
            width,
            yerr=[
                [v["n_s_mean"] - v["n_s_ci"].low if v and v["n_s_ci"].n > 1 else 0 for v in vals],
                [v["n_s_ci"].high - v["n_s_mean"] if v and v["n_s_ci"].n > 1 else 0 for v in vals],
            ],
            capsize=4,
            color=colors[name],
            label=name,
        )
    ax.set_xticks(np.arange(len(tasks)), tasks)
    ax.set_ylabel("n_s in 2 min (simulated)")
    ax.set_title("n_s: mean and 95 % CI over subjects (cf. 000 Fig. 6a)")
    ax.legend()
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def plot_force_traces(traces: dict[str, np.ndarray], task: str, path: Path) -> Path:
    """000 Fig. 7 style: normal force at the left and right end effector, per strategy."""
    plt = require("matplotlib.pyplot", "viz")
    fig, axes = plt.subplots(1, len(traces), figsize=(9, 3.2), sharey=True)
    for ax, (name, trace) in zip(np.atleast_1d(axes), traces.items(), strict=True):
        if trace.size:
            ax.plot(trace[:, 0], trace[:, 1], label="left EE", color="tab:green")
            ax.plot(trace[:, 0], trace[:, 2], label="right EE", color="tab:red")
        ax.set_title(f"{name}")
        ax.set_xlabel("time [s]")
    np.atleast_1d(axes)[0].set_ylabel("normal contact force [N]")
    np.atleast_1d(axes)[0].legend()
    fig.suptitle(f"{task}: one repetition (cf. 000 Fig. 7)")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_outputs(
    subjects: Sequence[OperatorParams], blocks: Sequence[Block], out: Path, trace_task: str
) -> dict[str, Path]:
    """Table (Markdown), every block and every repetition (CSV), Fig. 6(a)- and Fig. 7-style
    PNGs."""
    out.mkdir(parents=True, exist_ok=True)
    table = out / "summary.md"
    table.write_text(comparison_markdown(summary(blocks), strategy_differences(blocks)) + "\n")
    with (out / "blocks.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(BLOCK_COLUMNS))
        writer.writeheader()
        for b in blocks:
            writer.writerow({k: v for k, v in asdict(b).items() if k in BLOCK_COLUMNS})
    with (out / "repetitions.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=[x.name for x in fields(Repetition)])
        writer.writeheader()
        for b in blocks:
            for rep in b.repetitions:
                writer.writerow(asdict(rep))
    traces = force_traces(trace_task, subjects[0])
    return {
        "summary": table,
        "blocks": out / "blocks.csv",
        "repetitions": out / "repetitions.csv",
        "bars": plot_bars(summary(blocks), out / "fig6a_n_s.png"),
        "forces": plot_force_traces(traces, trace_task, out / "fig7_forces.png"),
    }


# --- sensitivity (issue 14 point 2) -------------------------------------------------------------


def sensitivity_effects(reps: Sequence[Repetition], budget_s: float = BUDGET_S) -> dict:
    """Headline effects from repetitions: per task, the n_s each strategy would reach in the
    budget at the observed success rate and cycle time (budget × successes / total cycle
    time) and dual minus single; the Fig. 7 force variance (BoxTilt, mean over pads and
    successful repetitions) per strategy."""
    out: dict[str, float] = {}
    for task in dict.fromkeys(r.task for r in reps):
        rate = {}
        for name in STRATEGY_NAMES:
            group = [r for r in reps if r.task == task and r.strategy == name]
            cycle = sum(r.cycle_s for r in group)
            rate[name] = budget_s * sum(r.success for r in group) / cycle if cycle else math.nan
            held = [float(np.mean(list(r.force_var.values()))) for r in group if r.success]
            out[f"{task}/{name}/n_s"] = rate[name]
            out[f"{task}/{name}/success"] = (
                sum(r.success for r in group) / len(group) if group else math.nan
            )
            out[f"{task}/{name}/force_var"] = float(np.mean(held)) if held else math.nan
        out[f"{task}/dn_s"] = rate["dual-arm"] - rate["single-arm"]
    return out


def _repetitions(
    task: str, strategy_name: str, subject: int, params: OperatorParams, repetitions: int
) -> list[Repetition]:
    """``repetitions`` repetitions of one subject on one task and strategy (a runner job)."""
    env = make_env(env_id(task), params, strategy_name)
    try:
        return [
            run_repetition(env, subject, params, strategy_name, 1000 * (subject + 1) + j)
            for j in range(repetitions)
        ]
    finally:
        env.close()


def sensitivity(
    parameters: Sequence[str] = tuple(PARAMETER_SOURCES),
    factors: Sequence[float] = (0.5, 1.5),
    n_subjects: int = 2,
    repetitions: int = 1,
    tasks: Sequence[str] = TASKS,
    seed: int = 0,
    progress: bool = True,
    on_row: Callable[[list[dict]], object] | None = None,
    workers: int = 1,
    ray_address: str | None = None,
) -> list[dict]:
    """Every human-model parameter scaled by each factor in turn (the population around the
    scaled base subject; the same subjects' other traits and the same episode seeds, so the
    rows differ only by the parameter): the headline effects of :func:`sensitivity_effects`
    for ``repetitions`` repetitions per subject, task and strategy. The first row is the
    unscaled model. ``on_row`` is called with the rows so far after each one (a long run
    can write its table as it goes). The cells of a row run on the runner (``workers``,
    ``ray_address`` as in :func:`run_study`)."""
    from bimanual_gym import runner

    configs = [("(none)", 1.0)] + [(p, f) for p in parameters for f in factors]
    rows = []
    for k, (name, factor) in enumerate(configs):
        base = OperatorParams() if name == "(none)" else scaled(OperatorParams(), name, factor)
        subjects = sample_population(n_subjects, np.random.default_rng(seed), base)
        jobs = [
            runner.Job(
                _repetitions,
                {
                    "task": task,
                    "strategy_name": strategy_name,
                    "subject": i,
                    "params": params,
                    "repetitions": repetitions,
                },
                seed=1000 * (i + 1),
                label=f"{name} x{factor} {task} {strategy_name} subject {i}",
            )
            for task in tasks
            for strategy_name in STRATEGY_NAMES
            for i, params in enumerate(subjects)
        ]
        config = runner.RunnerConfig(
            workers=workers, ray_address=ray_address, progress=False, desc="cells"
        )
        results = runner.run(jobs, config)
        for r in runner.failures(results):
            last = (r.error or "").strip().splitlines()[-1:] or ["?"]
            print(f"cell failed: {r.label} (seed {r.seed}): {last[0]}", file=sys.stderr)
        reps = [rep for r in results if r.ok for rep in r.value]
        rows.append({"parameter": name, "factor": factor, **sensitivity_effects(reps)})
        if progress:
            r = rows[-1]
            deltas = " ".join(f"{t} {r[f'{t}/dn_s']:+.1f}" for t in tasks)
            print(f"[{k + 1}/{len(configs)}] {name} x{factor}: Δn_s {deltas}", file=sys.stderr)
        if on_row is not None:
            on_row(rows)
    return rows


def sensitivity_markdown(rows: Sequence[dict], tasks: Sequence[str] = TASKS) -> str:
    """One line per (parameter, factor): the parameter's kind, Δn_s per task (dual − single,
    n_s per 2 minutes from success rate and cycle time) and the BoxTilt force variance."""
    head = " | ".join(f"Δn_s {t}" for t in tasks)
    lines = [
        f"| parameter | kind | × | {head} | BoxTilt F var dual / single [N²] |",
        "|---|---|---|" + "---|" * len(tasks) + "---|",
    ]
    for r in rows:
        kind = PARAMETER_SOURCES.get(r["parameter"], ("–",))[0]
        cells = " | ".join(f"{r[f'{t}/dn_s']:+.1f}" for t in tasks)
        tilt = (
            f"{r['BoxTilt/dual-arm/force_var']:.1f} / {r['BoxTilt/single-arm/force_var']:.1f}"
            if "BoxTilt/dual-arm/force_var" in r
            else "–"
        )
        lines.append(f"| {r['parameter']} | {kind} | {r['factor']:g} | {cells} | {tilt} |")
    return "\n".join(lines)


def write_sensitivity(rows: Sequence[dict], out: Path, tasks: Sequence[str] = TASKS) -> Path:
    """``sensitivity.md`` and ``sensitivity.csv`` in ``out``."""
    return sensitivity_table.write_table(rows, sensitivity_markdown(rows, tasks), out)
