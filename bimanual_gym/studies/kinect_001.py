"""001's experiment in simulation (§4, Fig. 13): Test I and Test II on ``ShelfBricks-v0``.

001 §4: *Test I* — the operator guides Baxter to the shelf and moves the bricks, first with
pose 1 then with pose 2, with Baxter at its initial low joint stiffness: "the object does not
move at all". *Test II* — the same, raising the stiffness with a fist (thumb-up: enough): pose
1 still fails, pose 2 "can finish the task easily", and a finger spread returns the arm to
compliant. Fig. 13 traces S0's torque.

Ours: each test is a simulated subject (:class:`~bimanual_gym.policies.kinect_operator.
KinectOperator`, one seed a subject) pushing in 001's pose 2 (the forearm vertical, the hand
against the row's end); Test I without gestures, Test II with fist → thumb-up → push →
spread. Pose 1 is not modelled: 001 shows it only as a figure (Fig. 11a, "the red arrows denote
the force directions") and gives neither its joint angles nor why it fails. The episode runs
its whole ``duration_s`` (stepping on past the task's success, as Fig. 13 shows what follows).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

from bimanual_gym import runner
from bimanual_gym._extras import require

ENV_ID = "bimanual_gym/ShelfBricks-v0"
TESTS = ("I", "II")
# 001 §4's outcome per test (pose 2, the pose modelled here).
PAPER_OUTCOME = {"I": "bricks do not move", "II": "bricks moved, task finished"}


@dataclass(frozen=True)
class TestRun:
    test: str
    seed: int
    success: bool
    metrics: dict[str, float]
    traces: dict[str, np.ndarray]


def run_test(test: str, seed: int, duration_s: float = 14.0) -> TestRun:
    """One subject's run of Test ``test`` ("I" or "II") for ``duration_s``."""
    from bimanual_gym.envs.shelf_bricks import ShelfBricksConfig
    from bimanual_gym.policies.kinect_operator import KinectOperator, KinectOperatorParams

    if test not in TESTS:
        raise ValueError(f"unknown test {test!r}; tests: {TESTS}")
    env = gym.make(ENV_ID, task=ShelfBricksConfig(time_limit_s=duration_s))
    obs, _ = env.reset(seed=seed)
    operator = KinectOperator(KinectOperatorParams(seed=seed, gestures=test == "II"))
    operator.reset(env)
    info: dict = {}
    while True:
        obs, _, _, truncated, info = env.step(operator.act(obs))
        if truncated:
            break
    task = env.unwrapped.task
    run = TestRun(
        test, seed, bool(info["metrics"]["success"]), dict(info["metrics"]), task.traces()
    )
    env.close()
    return run


def run_study(
    subjects: int, duration_s: float = 14.0, config: runner.RunnerConfig | None = None
) -> list[TestRun]:
    """Both tests for ``subjects`` simulated subjects (seeds 0 …), through the runner."""
    jobs = [
        runner.Job(run_test, {"test": test, "seed": s, "duration_s": duration_s}, s, f"{test}/{s}")
        for test in TESTS
        for s in range(subjects)
    ]
    results = runner.run(jobs, config)
    failed = [r.label for r in results if not r.ok]
    if failed:
        raise RuntimeError(f"study jobs failed: {failed}: {results[0].error}")
    return [r.value for r in results]


def table(runs: list[TestRun]) -> str:
    """Markdown: per test, the outcome over the subjects beside 001's."""
    rows = [
        "| test | subjects | success | bricks moved, mean (min) [cm] | peak S0 torque [N m] | "
        "max index P | max S0 stiffness cmd / achieved [N m/rad] | 001 (pose 2) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for test in TESTS:
        mine = [r for r in runs if r.test == test]
        m = {k: np.array([r.metrics[k] for r in mine]) for k in mine[0].metrics}
        moved, least = 100 * m["displacement_mean_m"].mean(), 100 * m["displacement_min_m"].min()
        rows.append(
            f"| {test} | {len(mine)} | {int(m['success'].sum())}/{len(mine)} | "
            f"{moved:.1f} ({least:.1f})"
            f" | {m['s0_torque_peak_nm'].mean():.1f} | {m['stiffness_index_max'].mean():.1f} | "
            f"{m['s0_stiffness_cmd_max'].mean():.0f} / {m['s0_stiffness_achieved_max'].mean():.0f}"
            f" | {PAPER_OUTCOME[test]} |"
        )
    return "\n".join(rows)


def figure(runs: list[TestRun], path: Path) -> Path:
    """Fig. 13's layout: per test (columns) the S0 torque, the stiffness (index P; S0's
    commanded and achieved joint stiffness) and the bricks' displacement, gesture phases shaded
    (fist red, thumb-up green, spread blue)."""
    plt = require("matplotlib.pyplot", "viz")
    first = {test: next(r for r in runs if r.test == test) for test in TESTS}
    fig, axes = plt.subplots(3, len(TESTS), figsize=(11, 7.5), sharex=True, squeeze=False)
    colours = {1: "tab:red", 2: "tab:green", 3: "tab:blue"}
    for col, test in enumerate(TESTS):
        tr = first[test].traces
        t = tr["time_s"]
        ax_tau, ax_k, ax_d = axes[:, col]
        ax_tau.plot(t, tr["s0_torque_nm"], color="k", lw=0.8)
        ax_tau.set_ylabel("S0 torque [N m]")
        ax_tau.set_title(f"Test {test} (seed {first[test].seed})")
        ax_k.plot(t, tr["joint_stiffness_cmd"][:, 0], label="S0 commanded (P ε)")
        ax_k.plot(t, tr["joint_stiffness_achieved"][:, 0], label="S0 achieved (eq. 20)")
        ax_k.set_ylabel("S0 stiffness [N m/rad]")
        ax_k.legend(fontsize=7, loc="upper left")
        ax_d.plot(t, 100 * tr["displacement_mean_m"], color="tab:brown")
        ax_d.axhline(8.0, ls="--", color="grey", lw=0.8)
        ax_d.set_ylabel("bricks moved [cm]")
        ax_d.set_xlabel("time [s]")
        for ax in (ax_tau, ax_k, ax_d):
            gesture = tr["gesture"]
            for code, colour in colours.items():
                on = gesture == code
                if on.any():
                    ax.fill_between(
                        t,
                        0,
                        1,
                        where=on,
                        color=colour,
                        alpha=0.15,
                        transform=ax.get_xaxis_transform(),
                        lw=0,
                    )
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
