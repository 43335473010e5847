"""One table of every learner beside the scripted operator, per task (issue 13): the RL runs of
``scripts/train_sb3.py`` (a folder of run folders with ``result.json``, and the scripted
operator on their seeds and horizon, ``scripted_<task>.json``) and the ``bimanual-gym train``
runs (``results.json``; the demonstrator on the BC test seeds is ``scripts/bc_table.py
--scripted``'s).

    python scripts/learning_table.py --rl docs/results/rl \\
        --bc BoxPickPlace=docs/results/bc/session7/act_20min_step1500 \\
             BoxPickPlace=docs/results/bc/session7/act_fixedK

Each row says what it was trained on, for how long, and on which seeds and horizon it was tested:
the RL evaluation (seeds 10000-, a fixed horizon) and the BC test (seeds 200000-, twice the
longest demonstration) are different episodes, so compare rates within a block, and across
blocks only with the horizon in mind.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from bimanual_gym.baselines.sb3 import EVAL_SEED0, task_name
from bimanual_gym.learning.train import TrainConfig

METRICS = {
    "BoxPickPlace": ("contact_time_s", "left/normal_force_var", "right/normal_force_var"),
    "WhiteboardWipe": ("wiped_surface_pct", "bounded_force_pct", "max_force_n"),
}

HEAD = (
    "| task | method | trained on | training | tested on | success [95 % CI] "
    "| task metrics (mean) |\n|---|---|---|---|---|---|---|"
)


def _rate(successes: int, episodes: int, ci: list[float]) -> str:
    lo, hi = ci
    rate = 100 * successes / episodes
    return f"{successes}/{episodes} = {rate:.0f} % [{100 * lo:.0f}, {100 * hi:.0f}]"


def _metrics(task: str, metrics: dict[str, float]) -> str:
    keys = METRICS.get(task, ())
    return ", ".join(f"{k} {metrics[k]:.3g}" for k in keys if k in metrics) or "—"


def rl_rows(root: Path) -> list[tuple[str, str]]:
    """(task, row) for each RL run and each task's scripted reference under ``root``."""
    rows: list[tuple[str, str]] = []
    horizons: dict[str, float] = {}
    for path in sorted(root.glob("*/result.json")):
        r = json.loads(path.read_text())
        task, f, c = task_name(r["config"]["env_id"]), r["final"], r["config"]
        horizons[task] = c["episode_s"]
        k = round(f["success_rate"] * f["episodes"])
        shaping = "".join(f", shaping: {name}" for name in r.get("shaping", []))
        rows.append(
            (
                task,
                f"| {task} | RL: {c['algo'].upper()} (task-space action{shaping}) | "
                "its own rollouts | "
                f"{r['steps']:,} env steps, {r['train_wall_s'] / 60:.0f} min | "
                f"seeds {EVAL_SEED0}+, {c['episode_s']:g} s | "
                f"{_rate(k, f['episodes'], f['success_ci95'])} | "
                f"{_metrics(task, f['metrics_mean'])} |",
            )
        )
    for task, horizon in horizons.items():
        scripted = root / f"scripted_{task}.json"
        if scripted.exists():
            s = json.loads(scripted.read_text())
            k = round(s["success_rate"] * s["episodes"])
            rows.append(
                (
                    task,
                    f"| {task} | scripted operator ({s['strategy']}) | — | — | "
                    f"seeds {EVAL_SEED0}+, {horizon:g} s | "
                    f"{_rate(k, s['episodes'], s['success_ci95'])} | "
                    f"{_metrics(task, s['metrics_mean'])} |",
                )
            )
    return rows


def bc_row(task: str, run: Path) -> str:
    """A BC policy's test evaluation as a row: a ``bimanual-gym train`` folder (its
    ``results.json`` holds the test) or an ``evaluate --out`` folder of one checkpoint (its
    ``results.json``: one row per checkpoint evaluated, at the default episode cut)."""
    results = json.loads((run / "results.json").read_text())
    if isinstance(results, list):
        if len(results) != 1:
            raise SystemExit(f"{run}: evaluated {len(results)} checkpoints; pass a folder of one")
        t, step_factor = results[0], TrainConfig.step_factor
    else:
        t, step_factor = results["test"], results["config"]["step_factor"]
    if not t["episodes"]:
        raise SystemExit(f"{run}: no test episodes")
    seeds = f"seeds {t['seeds'][0]}-{t['seeds'][-1]}, {step_factor:g} x longest demo"
    options = t.get("task_options") or {}  # evaluate --task-option: other episodes than the demos'
    seeds += "".join(f", {k}={v}" for k, v in sorted(options.items()))
    return (
        f"| {task} | BC: {t['name']} ({t['target']}) | {t['demos']} demos | {t['train']} | "
        f"{seeds} | {_rate(t['successes'], t['episodes'], t['ci95'])} | "
        f"{_metrics(task, t['metrics'])} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rl", type=Path, help="folder of scripts/train_sb3.py runs")
    parser.add_argument(
        "--bc",
        nargs="*",
        default=[],
        metavar="TASK=RUN",
        help="bimanual-gym train --out folders, or evaluate --out folders of one checkpoint",
    )
    args = parser.parse_args()

    def pairs(specs: list[str], flag: str) -> list[tuple[str, str]]:
        out = [spec.partition("=")[::2] for spec in specs]
        if any(not value for _, value in out):
            parser.error(f"{flag} takes TASK=VALUE pairs, got {specs}")
        return out

    rows = rl_rows(args.rl) if args.rl else []
    rows += [(task, bc_row(task, Path(run))) for task, run in pairs(args.bc, "--bc")]
    order = list(dict.fromkeys(task for task, _ in rows))
    print(HEAD)
    for task in order:
        for t, row in rows:
            if t == task:
                print(row)


if __name__ == "__main__":
    main()
