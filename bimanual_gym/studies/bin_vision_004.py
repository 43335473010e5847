"""Issue 17 point 5: does the vision-based bin pose (004 §VI) help a less skilled operator?

A degraded simulated operator (:func:`degraded_operator`: three times 000's subject's depth
misjudgement, 2° of direction error, more tremor and speed-dependent noise; ours) carries the
bin in seeded episodes, with and without :class:`~bimanual_gym.wrappers.bin_grasp_assist.
BinGraspAssist`; the same seeds in both conditions (paired). :func:`run` returns one row per
episode; :func:`summary` the success rates with a paired sign count.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym

from bimanual_gym.policies.human_model import OperatorParams
from bimanual_gym.policies.perception import VisionParams

ENV_ID = "bimanual_gym/BinCarry-v0"


def degraded_operator() -> OperatorParams:
    """000's subject with worse perception and motor noise (ours, module docstring)."""
    return OperatorParams(
        vision=VisionParams(depth_fraction=0.08, direction_floor_rad=math.radians(2.0)),
        tremor_m=0.004,
        noise_per_speed=0.05,
    )


def episode(seed: int, assisted: bool, params: OperatorParams) -> dict[str, float]:
    """One seeded episode; its metrics and the assistance's estimate error [m]."""
    from bimanual_gym.policies.bin_operator import BinCarryOperator
    from bimanual_gym.wrappers.bin_grasp_assist import BinGraspAssist

    operator = BinCarryOperator(params, seed=seed)
    env = gym.make(ENV_ID, operator=operator.myo_config())
    if assisted:
        env = BinGraspAssist(env)
    obs, info = env.reset(seed=seed)
    operator.reset(env.unwrapped)
    truth = env.unwrapped.data.body("bin").xpos.copy()
    seen = operator.scene["bin/pos"]
    estimate = info["autonomy"]["bin_grasp_alignment"]["bin_center"] if assisted else seen
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
    env.close()
    return {
        "seed": float(seed),
        "assisted": float(assisted),
        **info["metrics"],
        "operator_bin_error_m": math.dist(seen[:2], truth[:2]),
        "vision_bin_error_m": math.dist(estimate[:2], truth[:2]) if assisted else float("nan"),
    }


def run(
    episodes: int,
    params: OperatorParams | None = None,
    progress: Callable[[str], None] | None = None,
) -> list[dict[str, float]]:
    """Both conditions on seeds 0..episodes-1 (paired)."""
    params = params or degraded_operator()
    rows = []
    for assisted in (False, True):
        for seed in range(episodes):
            rows.append(episode(seed, assisted, params))
            if progress is not None:
                wins = sum(r["success"] for r in rows if r["assisted"] == float(assisted))
                condition = "assisted" if assisted else "unassisted"
                progress(f"{condition} {seed + 1}/{episodes}: {wins:.0f} successes")
    return rows


def summary(rows: list[dict[str, float]]) -> dict[str, float]:
    """Success rates per condition and the paired counts (seeds only one condition won)."""
    by = {a: {int(r["seed"]): r for r in rows if r["assisted"] == a} for a in (0.0, 1.0)}
    seeds = sorted(by[0.0])
    only_assisted = sum(by[1.0][s]["success"] > by[0.0][s]["success"] for s in seeds)
    only_unassisted = sum(by[1.0][s]["success"] < by[0.0][s]["success"] for s in seeds)
    return {
        "episodes": float(len(seeds)),
        "success_unassisted": sum(by[0.0][s]["success"] for s in seeds) / len(seeds),
        "success_assisted": sum(by[1.0][s]["success"] for s in seeds) / len(seeds),
        "only_assisted_succeeded": float(only_assisted),
        "only_unassisted_succeeded": float(only_unassisted),
    }


def plot(rows: list[dict[str, float]], path) -> None:
    """Success rate per condition, as bars with the episode count (the ``viz`` extra)."""
    from bimanual_gym._extras import require

    plt = require("matplotlib.pyplot", "viz")

    result = summary(rows)
    fig, ax = plt.subplots(figsize=(4.0, 3.0))
    rates = [result["success_unassisted"], result["success_assisted"]]
    ax.bar(["unassisted", "vision-aligned grasp"], rates, color=["0.6", "tab:blue"])
    for i, rate in enumerate(rates):
        ax.text(i, rate + 0.02, f"{100 * rate:.0f} %", ha="center")
    ax.set_ylim(0.0, 1.1)
    ax.set_ylabel("success rate")
    ax.set_title(f"BinCarry, degraded operator, {result['episodes']:.0f} seeds", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
