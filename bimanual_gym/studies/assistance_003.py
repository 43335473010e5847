"""003 §V-VI: haptic assistance off vs on, T1 (place the whiteboard) and T2 (wipe it).

Protocol (003 §V): every subject performs each task alone, once without and once with the
force-feedback assistance, t_max = 150 s; the metrics of §V-A. 003 had 22 subjects (two could
not use the Falcon at all and were discarded from T1, one from T2). Ours: ``n`` simulated
subjects (:func:`~bimanual_gym.policies.haptic_operator.sample_haptic_population`), each trial
with the subject's own noise seed in both conditions (so the conditions differ only by the
assistance), assistance = :class:`~bimanual_gym.wrappers.HapticAssistance` on both devices.
003's GUI (§IV-D, with its force graph: :class:`~bimanual_gym.wrappers.ForceGraphGui`) is on the
operator's screen in both conditions, as in 003, and the simulated operator perceives only
what the devices render, the GUI and the scene through its views
(:mod:`bimanual_gym.policies.haptic_operator`). ``detach_force_n`` sets the magnets' limit
(32 N by default, calibrated on 003's outcomes: ``envs/whiteboard_cell/magnets.py``), so the
headline figures can be shown at other values (``scripts/study_003.py --detach-force``).
Statistics as in 003: one-way ANOVA per metric across the two conditions (F test; for two
groups the same p as a two-sided t test with pooled variance).

Reported next to 003's §VI numbers (mean ± std over subjects), and 003's style of figures:
box plots of every metric (Figs. 9 and 11), the board's errors over time for one subject
(Fig. 10) and the axial force with its bounds for one subject (Fig. 12).
"""

from __future__ import annotations

import csv
import json
import math
import sys
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path

import gymnasium as gym
import numpy as np

import bimanual_gym
from bimanual_gym._extras import require
from bimanual_gym.envs.surface_metrics import EO0_RAD, EP0_M, FORCE_BOUNDS_N
from bimanual_gym.envs.whiteboard import WhiteboardConfig
from bimanual_gym.envs.whiteboard_cell.magnets import DETACH_FORCE_N
from bimanual_gym.policies.haptic_operator import (
    CALIBRATED,
    HapticOperator,
    HapticOperatorParams,
    sample_haptic_population,
)
from bimanual_gym.policies.parameters import scale_parameter
from bimanual_gym.policies.perception import VisionParams
from bimanual_gym.studies import sensitivity as sensitivity_table
from bimanual_gym.studies.stats import betai
from bimanual_gym.wrappers import ForceGraphGui, HapticAssistance

TASKS = ("WhiteboardPose", "WhiteboardWipe")
CONDITIONS = ("off", "on")

# 003 §VI, mean ± std (None where 003 reports only a relative change, given in the note).
PAPER = {
    "WhiteboardPose": {
        "duration_s": ((118.75, 29.48), (88.75, 33.67), ""),
        "final_position_error_m": (None, None, "−55 % with assistance (n.s.)"),
        "final_orientation_error_rad": (None, None, "−32 % with assistance (n.s.)"),
        "mean_normalized_error": (None, None, "−40 % with assistance (n.s.)"),
        "max_linear_velocity_m_s": ((0.466, 0.196), (0.349, 0.154), "p = 0.043"),
        "max_angular_velocity_rad_s": ((1.879, 0.951), (1.464, 0.794), "p = 0.14"),
        "max_linear_jerk_m_s3": (None, None, "> 19 % lower with assistance"),
        "max_angular_jerk_rad_s3": (None, None, "> 19 % lower with assistance"),
    },
    "WhiteboardWipe": {
        "duration_s": ((109.14, 37.42), (92.33, 26.67), "p = 0.1"),
        "wiped_surface_pct": ((62.143, 45.32), (89.286, 21.23), "p = 0.017"),
        "bounded_force_pct": ((51.97, 18.96), (66.26, 10.79), "p = 0.0046"),
        "max_force_n": ((29.09, 9.61), (16.91, 9.12), "p = 1e-4"),
        "mean_force_n": (None, None, "lower with assistance (significant)"),
        "mean_torque_nm": (None, None, "lower with assistance (significant)"),
        "max_linear_jerk_m_s3": (None, None, "−35 % with assistance"),
        "max_angular_jerk_rad_s3": (None, None, "−29 % with assistance"),
        "bounded_alignment_pct": (None, None, "better aligned with assistance (Fig. 13)"),
        "board_dropped": ((7 / 21, None), (1 / 21, None), "7 of 21 vs 1 of 21 dropped it"),
    },
}


@dataclass(frozen=True)
class Trial:
    subject: int
    task: str
    condition: str
    success: bool
    failure: str | None
    operator_done: bool  # the subject ended the trial (else: the time limit or a failure)
    metrics: dict[str, float]
    # Per step: time [s], then T1 e_p [m], e_o [rad] or T2 F_z [N] (003's sign); subject 0 only.
    trace: list[list[float]] = field(default_factory=list)

    @property
    def outcome(self) -> str:
        """success (the env's), the failure's name, stopped (the subject gave up or judged it
        done short of success), or t_max."""
        if self.success:
            return "success"
        if self.failure is not None:
            return self.failure
        return "stopped" if self.operator_done else "t_max"


def env_id(task: str) -> str:
    return f"{bimanual_gym.envs.NAMESPACE}/{task}-v0"


SUBTASKS = {"WhiteboardPose": ("pose",), "WhiteboardWipe": ("wipe",)}


def run_trial(
    task: str,
    condition: str,
    subject: int,
    params: HapticOperatorParams,
    trace: bool = False,
    detach_force_n: float = DETACH_FORCE_N,
) -> Trial:
    """One subject, one task, one condition: until the subject is done, a failure or t_max."""
    config = WhiteboardConfig(subtasks=SUBTASKS[task], detach_force_n=detach_force_n)
    env = gym.make(env_id(task), task=config)
    if condition == "on":
        env = HapticAssistance(env)
    env = ForceGraphGui(env)  # 003's GUI, in both conditions (it renders only when asked)
    obs, info = env.reset(seed=params.seed)
    u = env.unwrapped
    operator = HapticOperator(params)
    operator.reset(env)
    names = u.observation_names
    cols = (
        [names.index("board/position_error"), names.index("board/orientation_error")]
        if task == "WhiteboardPose"
        else [names.index("eraser/force/z")]
    )
    rows = []
    terminated = truncated = False
    while not (terminated or truncated or operator.done):
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
        if trace:
            rows.append([float(u.data.time), *(float(obs[c]) for c in cols)])
    env.close()
    return Trial(
        subject=subject,
        task=task,
        condition=condition,
        success=bool(info["is_success"]),
        failure=info["failure"],
        operator_done=operator.done,
        metrics={k: float(v) for k, v in info["metrics"].items()},
        trace=rows,
    )


def run_study(
    n_subjects: int = 22,
    tasks: Sequence[str] = TASKS,
    seed: int = 0,
    workers: int = 1,
    progress: bool = True,
    ray_address: str | None = None,
    partial: Path | None = None,
    detach_force_n: float = DETACH_FORCE_N,
) -> tuple[list[HapticOperatorParams], list[Trial]]:
    """Every subject × task × condition (module docstring), one runner job per trial
    (:mod:`bimanual_gym.runner`: in process for ``workers=1``, else on ``workers`` local cores
    or the Ray cluster at ``ray_address``); trials in the same order whatever the split. A trial
    that raises is reported on stderr with its subject and seed and left out."""
    subjects = sample_haptic_population(n_subjects, np.random.default_rng(seed))
    jobs = _trial_jobs(subjects, tasks, detach_force_n)
    trials = [t for t in _run_trials(jobs, workers, ray_address, progress, "trials", partial) if t]
    if progress:
        for t in trials:
            _report(t)
    return subjects, trials


def _trial_jobs(
    subjects: Sequence[HapticOperatorParams],
    tasks: Sequence[str],
    detach_force_n: float,
    label: str = "",
    trace: bool = True,
) -> list:
    """One runner job per subject × task × condition (subject 0's traces kept if ``trace``)."""
    from bimanual_gym import runner

    return [
        runner.Job(
            run_trial,
            {
                "task": task,
                "condition": c,
                "subject": i,
                "params": params,
                "trace": trace and i == 0,
                "detach_force_n": detach_force_n,
            },
            seed=params.seed,
            label=f"{label}subject {i} {task} assistance {c}",
        )
        for i, params in enumerate(subjects)
        for task in tasks
        for c in CONDITIONS
    ]


def _run_trials(
    jobs: Sequence,
    workers: int,
    ray_address: str | None,
    progress: bool,
    desc: str,
    partial: Path | None = None,
) -> list[Trial | None]:
    """The jobs' trials in job order; a trial that raised is reported on stderr with its
    label and seed and is None in the list."""
    from bimanual_gym import runner

    config = runner.RunnerConfig(
        workers=workers, ray_address=ray_address, progress=progress, desc=desc, partial=partial
    )
    results = runner.run(list(jobs), config)
    for r in runner.failures(results):
        last = (r.error or "").strip().splitlines()[-1:] or ["?"]
        print(f"trial failed: {r.label} (seed {r.seed}): {last[0]}", file=sys.stderr)
    return [r.value if r.ok else None for r in results]


def _report(t: Trial) -> None:
    print(
        f"subject {t.subject} {t.task} assistance {t.condition}: {t.outcome}, "
        f"{t.metrics.get('duration_s', 0.0):.1f} s",
        file=sys.stderr,
    )


# --- statistics -----------------------------------------------------------------------------


def anova_p(groups: Sequence[Sequence[float]]) -> float:
    """p of the one-way ANOVA F test across ``groups`` (NaN when undefined)."""
    groups = [np.asarray(g, dtype=float) for g in groups if len(g)]
    k, n = len(groups), sum(g.size for g in groups)
    if k < 2 or n <= k:
        return math.nan
    grand = np.concatenate(groups).mean()
    between = sum(g.size * (g.mean() - grand) ** 2 for g in groups) / (k - 1)
    within = sum(((g - g.mean()) ** 2).sum() for g in groups) / (n - k)
    if within == 0.0:
        return 0.0 if between > 0.0 else math.nan
    f = between / within
    d1, d2 = k - 1, n - k
    return betai(d2 / 2.0, d1 / 2.0, d2 / (d2 + d1 * f))


# --- outputs ----------------------------------------------------------------------------------


def _values(trials: Sequence[Trial], task: str, condition: str, key: str) -> np.ndarray:
    return np.array([t.metrics[key] for t in trials if t.task == task and t.condition == condition])


def summary_rows(trials: Sequence[Trial]) -> list[dict]:
    """Per task and metric: ours (mean, std per condition, ANOVA p) beside 003's."""
    rows = []
    for task in dict.fromkeys(t.task for t in trials):
        for key, (paper_off, paper_on, note) in PAPER[task].items():
            off, on = (_values(trials, task, c, key) for c in CONDITIONS)
            rows.append(
                {
                    "task": task,
                    "metric": key,
                    "off_mean": float(off.mean()),
                    "off_std": float(off.std(ddof=1)) if off.size > 1 else 0.0,
                    "on_mean": float(on.mean()),
                    "on_std": float(on.std(ddof=1)) if on.size > 1 else 0.0,
                    "p": anova_p([off, on]),
                    "paper_off": paper_off,
                    "paper_on": paper_on,
                    "paper_note": note,
                }
            )
    return rows


def _fmt(pair: tuple | None) -> str:
    if pair is None:
        return "—"
    mean, std = pair
    return f"{mean:.3g}" if std is None else f"{mean:.3g} ± {std:.3g}"


def summary_markdown(
    subjects: Sequence[HapticOperatorParams],
    trials: Sequence[Trial],
    detach_force_n: float = DETACH_FORCE_N,
) -> str:
    n = len(subjects)
    lines = [
        f"# 003 in simulation: haptic assistance off vs on ({n} simulated subjects)",
        "",
        "Ours: mean ± std over subjects, p of a one-way ANOVA (as 003). 003: §VI. Magnets "
        f"detach at {detach_force_n:g} N (calibrated: {DETACH_FORCE_N:g} N is fitted to 003's "
        "F_max and drop counts).",
        "",
        "| task | metric | ours off | ours on | p | 003 off | 003 on | 003 note |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary_rows(trials):
        lines.append(
            f"| {r['task']} | {r['metric']} | {r['off_mean']:.3g} ± {r['off_std']:.3g} | "
            f"{r['on_mean']:.3g} ± {r['on_std']:.3g} | {r['p']:.2g} | {_fmt(r['paper_off'])} | "
            f"{_fmt(r['paper_on'])} | {r['paper_note']} |"
        )
    lines += ["", "How the trials ended, per task and condition:", ""]
    for task in dict.fromkeys(t.task for t in trials):
        for c in CONDITIONS:
            ends: dict[str, int] = {}
            for t in trials:
                if t.task == task and t.condition == c:
                    ends[t.outcome] = ends.get(t.outcome, 0) + 1
            text = ", ".join(f"{n} {name}" for name, n in sorted(ends.items()))
            lines.append(f"- {task}, assistance {c}: {text}")
    return "\n".join(lines) + "\n"


def write_outputs(
    subjects: Sequence[HapticOperatorParams],
    trials: Sequence[Trial],
    out: Path,
    detach_force_n: float = DETACH_FORCE_N,
) -> dict[str, Path]:
    """summary.md, trials.csv, subjects.json and the figures (PNG); returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = {
        "summary": out / "summary.md",
        "trials": out / "trials.csv",
        "subjects": out / "subjects.json",
    }
    paths["summary"].write_text(summary_markdown(subjects, trials, detach_force_n))
    keys = sorted({k for t in trials for k in t.metrics})
    with paths["trials"].open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["subject", "task", "condition", "success", "failure", "done", *keys])
        for t in trials:
            writer.writerow(
                [t.subject, t.task, t.condition, t.success, t.failure or "", t.operator_done]
                + [t.metrics.get(k, "") for k in keys]
            )
    paths["subjects"].write_text(json.dumps([asdict(s) for s in subjects], indent=1))
    plt = require("matplotlib.pyplot", "viz")
    tasks = list(dict.fromkeys(t.task for t in trials))
    for task, name in (
        ("WhiteboardPose", "fig9_t1_metrics"),
        ("WhiteboardWipe", "fig11_t2_metrics"),
    ):
        if task in tasks:
            paths[name] = _boxplots(plt, trials, task, out / f"{name}.png")
    if "WhiteboardPose" in tasks:
        paths["fig10_t1_errors"] = _t1_traces(plt, trials, out / "fig10_t1_errors.png")
    if "WhiteboardWipe" in tasks:
        paths["fig12_t2_force"] = _t2_traces(plt, trials, out / "fig12_t2_force.png")
    return paths


def _boxplots(plt, trials: Sequence[Trial], task: str, path: Path) -> Path:
    keys = [k for k in PAPER[task] if k != "board_dropped"]
    fig, axes = plt.subplots(
        2, math.ceil(len(keys) / 2), figsize=(3.0 * math.ceil(len(keys) / 2), 6)
    )
    for ax, key in zip(axes.flat, keys, strict=False):
        data = [_values(trials, task, c, key) for c in CONDITIONS]
        ax.boxplot(data, showmeans=True, meanprops={"marker": "o", "markerfacecolor": "g"})
        ax.set_xticks([1, 2], ["OFF", "ON"])
        p = anova_p(data)
        ax.set_title(f"{key}\np = {p:.2g}", fontsize=8)
        ax.tick_params(labelsize=7)
    for ax in list(axes.flat)[len(keys) :]:
        ax.axis("off")
    fig.suptitle(
        f"{task}: haptic assistance OFF / ON (simulated subjects; cf. 003 Fig. "
        f"{'9' if task == 'WhiteboardPose' else '11'})",
        fontsize=9,
    )
    return _save(plt, fig, path)


def _save(plt, fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _trace(trials: Sequence[Trial], task: str, condition: str) -> np.ndarray:
    for t in trials:
        if t.task == task and t.condition == condition and t.trace:
            return np.array(t.trace)
    return np.zeros((0, 3))


def _t1_traces(plt, trials: Sequence[Trial], path: Path) -> Path:
    fig, axes = plt.subplots(3, 1, figsize=(7, 6), sharex=True)
    for c, style in zip(CONDITIONS, ("r-", "b-"), strict=True):
        tr = _trace(trials, "WhiteboardPose", c)
        if not tr.size:
            continue
        t = tr[:, 0] - tr[0, 0]
        e_mean = 0.5 * tr[:, 1] / EP0_M + 0.5 * tr[:, 2] / EO0_RAD
        for ax, y in zip(axes, (tr[:, 1], tr[:, 2], e_mean), strict=True):
            ax.plot(t, y, style, lw=1, label=f"assistance {c.upper()}")
    for ax, label in zip(axes, ("e_p [m]", "e_o [rad]", "normalized error"), strict=True):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("T1 errors over time, subject 0 (cf. 003 Fig. 10)", fontsize=9)
    return _save(plt, fig, path)


def _t2_traces(plt, trials: Sequence[Trial], path: Path) -> Path:
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, sharey=True)
    for ax, c in zip(axes, CONDITIONS, strict=True):
        tr = _trace(trials, "WhiteboardWipe", c)
        if tr.size:
            ax.plot(tr[:, 0] - tr[0, 0], tr[:, 1], "r-", lw=0.8, label="F_z")
        lo, hi = FORCE_BOUNDS_N
        ax.axhline(-lo, color="c", lw=1, label=f"−{lo:g} N (003: lower bound)")
        ax.axhline(-hi, color="b", lw=1, label=f"−{hi:g} N (003: safety bound)")
        ax.set_ylabel("F_z [N]")
        ax.set_title(f"assistance {c.upper()}", fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, loc="lower right")
    axes[-1].set_xlabel("time [s]")
    fig.suptitle("T2 axial force on the eraser, subject 0 (cf. 003 Fig. 12)", fontsize=9)
    return _save(plt, fig, path)


# --- sensitivity (issue 14 point 2) -------------------------------------------------------------

# The headline effects of T2 (003 §VI): per condition the subjects' mean of each.
SENSITIVITY_METRICS = ("bounded_force_pct", "max_force_n", "wiped_surface_pct", "duration_s")
_PERCENT_PARAMETERS = ("satisfied_wiped_pct", "resweep_below_pct")


def human_parameters() -> tuple[str, ...]:
    """Every parameter of the simulated subject (:class:`HapticOperatorParams`, and its vision
    as ``vision.<field>``), in declaration order."""
    own = [f.name for f in fields(HapticOperatorParams) if f.name not in ("seed", "vision")]
    seen = [f"vision.{f.name}" for f in fields(VisionParams) if f.name != "eye_pos"]
    return (*own, *seen)


def parameter_kind(name: str) -> str:
    return "calibrated" if name in CALIBRATED else "literature / ours"


def scaled(params: HapticOperatorParams, name: str, factor: float) -> HapticOperatorParams:
    """``params`` with the parameter ``name`` (of :func:`human_parameters`) times ``factor``;
    the percentages the subject aims for are capped at 100."""
    if name not in human_parameters():
        raise KeyError(f"no subject parameter {name!r}; have: {list(human_parameters())}")
    return scale_parameter(params, name, factor, 100.0 if name in _PERCENT_PARAMETERS else None)


def sensitivity_effects(trials: Sequence[Trial], task: str = "WhiteboardWipe") -> dict:
    """Per condition the mean over subjects of each :data:`SENSITIVITY_METRICS` and the boards
    dropped, and the on − off difference of the means."""
    out: dict[str, float] = {}
    for key in (*SENSITIVITY_METRICS, "board_dropped"):
        means = {}
        for c in CONDITIONS:
            values = [t.metrics[key] for t in trials if t.task == task and t.condition == c]
            reduce = np.sum if key == "board_dropped" else np.mean
            means[c] = float(reduce(values)) if values else math.nan
            out[f"{key}/{c}"] = means[c]
        out[f"{key}/on-off"] = means["on"] - means["off"]
    return out


def sensitivity(
    parameters: Sequence[str] | None = None,
    factors: Sequence[float] = (0.5, 1.5),
    n_subjects: int = 1,
    tasks: Sequence[str] = ("WhiteboardWipe",),
    seed: int = 0,
    workers: int = 1,
    ray_address: str | None = None,
    progress: bool = True,
    partial: Path | None = None,
    detach_force_n: float = DETACH_FORCE_N,
) -> list[dict]:
    """Every subject parameter (default :func:`human_parameters`) scaled by each factor in turn:
    the population is drawn around the scaled base subject with the same random draws and
    noise seeds, so the rows differ only by the parameter. The headline effects
    (:func:`sensitivity_effects`) per row; the first row is the unscaled model. All cells'
    trials go to the runner as one list (``workers`` cores or the Ray cluster at
    ``ray_address`` stay busy across cells)."""
    parameters = human_parameters() if parameters is None else tuple(parameters)
    configs = [("(none)", 1.0)] + [(p, f) for p in parameters for f in factors]
    cells = []
    for name, factor in configs:
        base = HapticOperatorParams()
        if name != "(none)":
            base = scaled(base, name, factor)
        subjects = sample_haptic_population(n_subjects, np.random.default_rng(seed), base)
        cells.append(_trial_jobs(subjects, tasks, detach_force_n, f"{name} x{factor:g} ", False))
    jobs = [job for cell in cells for job in cell]
    trials = _run_trials(jobs, workers, ray_address, progress, "sensitivity trials", partial)
    rows, start = [], 0
    for (name, factor), cell in zip(configs, cells, strict=True):
        done = [t for t in trials[start : start + len(cell)] if t is not None]
        start += len(cell)
        effects = {}
        for task in tasks:
            if task == "WhiteboardWipe":
                effects.update(sensitivity_effects(done, task))
        rows.append({"parameter": name, "factor": factor, "trials": len(done), **effects})
    return rows


def sensitivity_markdown(rows: Sequence[dict]) -> str:
    """One line per (parameter, factor): T2's headline figures off → on."""
    lines = [
        "| parameter | kind | × | bounded force off → on [%] | F_max off → on [N] | "
        "wiped off → on [%] | dropped off / on | duration off → on [s] |",
        "|---|---|---|---|---|---|---|---|",
    ]

    def pair(r: dict, key: str, fmt: str) -> str:
        return f"{r[f'{key}/off']:{fmt}} → {r[f'{key}/on']:{fmt}}"

    for r in rows:
        kind = "–" if r["parameter"] == "(none)" else parameter_kind(r["parameter"])
        lines.append(
            f"| {r['parameter']} | {kind} | {r['factor']:g} | {pair(r, 'bounded_force_pct', '.1f')}"
            f" | {pair(r, 'max_force_n', '.1f')} | {pair(r, 'wiped_surface_pct', '.1f')} | "
            f"{r['board_dropped/off']:.0f} / {r['board_dropped/on']:.0f} | "
            f"{pair(r, 'duration_s', '.0f')} |"
        )
    return "\n".join(lines)


def write_sensitivity(rows: Sequence[dict], out: Path) -> Path:
    """``sensitivity.md`` and ``sensitivity.csv`` in ``out``."""
    return sensitivity_table.write_table(rows, sensitivity_markdown(rows), out)
