"""002 Fig. 5-10 from one simulated run of CapRemoval: each reference the teleoperation law
sends (post-gain) against the robot's feedback, the trigger's active intervals shaded.

The six panels, as 002's figures: the A1's forward velocity (Fig. 5), its yaw rate (Fig. 6),
the Pincher's end-effector x (Fig. 7), the A1's sideways velocity (002 Fig. 8 is printed as a
second yaw chart; its caption's stage (f) is the A1's sideways move, which we plot), the
ViperX's end-effector x (Fig. 9) and the Aliengo's sideways velocity (Fig. 10). Velocities are
in each trunk's own frame; end-effector positions in the trunk's frame (002 reads them from
the arms' joint positions). A reference that is not sent (its trigger released) is drawn
where it was last sent: 002 §IV, "no further changes in the reference value will ...
be sent to the system until the respective teleoperation trigger is activated again".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import numpy as np

import bimanual_gym  # noqa: F401
from bimanual_gym.interface.mocap_gloves import Mode
from bimanual_gym.policies.mocap_operator import MocapOperator, MocapOperatorParams

ENV_ID = "bimanual_gym/CapRemoval-v0"


@dataclass(frozen=True)
class Panel:
    """One chart: its title (the figure it mirrors), the hand and mode whose trigger shades it,
    what is plotted (a base velocity component or an arm's end-effector x) and its unit."""

    title: str
    hand: str
    modes: tuple[Mode, ...]
    part: str
    component: int
    unit: str


PANELS = (
    Panel("Fig. 5: A1 forward velocity", "left", (Mode.BASE_LINEAR,), "a1", 0, "m/s"),
    Panel("Fig. 6: A1 yaw rate", "left", (Mode.BASE_YAW,), "a1", 2, "rad/s"),
    Panel("Fig. 7: Pincher end effector x", "left", (Mode.ARM,), "pincher", 0, "m"),
    Panel("Fig. 8 (stage f): A1 sideways velocity", "left", (Mode.BASE_LINEAR,), "a1", 1, "m/s"),
    Panel("Fig. 9: ViperX end effector x", "right", (Mode.ARM,), "viperx", 0, "m"),
    Panel("Fig. 10: Aliengo sideways velocity", "right", (Mode.BASE_LINEAR,), "aliengo", 1, "m/s"),
)


def run_traces(seed: int = 0) -> dict[str, np.ndarray]:
    """One seeded episode of the default simulated operator: per step the time, each panel's
    reference and feedback, and whether its trigger was active."""
    env = gym.make(ENV_ID)
    u = env.unwrapped
    operator = MocapOperator(MocapOperatorParams(seed=seed))
    obs, _ = env.reset(seed=seed)
    operator.reset(u)
    controller = u.controller
    rows: list[list[float]] = []
    last_ref = {p.title: math.nan for p in PANELS}
    info: dict = {}
    while True:
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
        state = u.operator_state
        row = [float(u.data.time)]
        for p in PANELS:
            active = state[p.hand].mode in p.modes
            if p.part in ("a1", "aliengo"):
                yaw = u.data.joint(f"{p.part}/yaw").qpos[0]
                v = [u.data.joint(f"{p.part}/{a}").qvel[0] for a in ("x", "y", "yaw")]
                c, s = math.cos(yaw), math.sin(yaw)
                feedback = (c * v[0] + s * v[1], -s * v[0] + c * v[1], v[2])[p.component]
                ref = float(controller.base_command[p.part][p.component]) if active else None
            else:
                feedback = float(controller.task_state(u.data, p.part)[p.component])
                target = controller.task_target[p.part]
                ref = float(target[p.component]) if active and target is not None else None
            if ref is not None:
                last_ref[p.title] = ref
            row += [last_ref[p.title], feedback, float(active)]
        rows.append(row)
        if terminated or truncated or operator.done:
            break
    env.close()
    data = np.array(rows)
    out = {"time_s": data[:, 0], "success": np.array(bool(info.get("is_success")))}
    for i, p in enumerate(PANELS):
        out[f"{p.title}/reference"] = data[:, 1 + 3 * i]
        out[f"{p.title}/feedback"] = data[:, 2 + 3 * i]
        out[f"{p.title}/active"] = data[:, 3 + 3 * i] > 0.5
    return out


def plot_traces(traces: dict[str, np.ndarray], path: Path) -> Path:
    """The six panels in one figure (PNG)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = traces["time_s"]
    fig, axes = plt.subplots(len(PANELS), 1, figsize=(8, 2.0 * len(PANELS)), sharex=True)
    for ax, p in zip(axes, PANELS, strict=True):
        active = traces[f"{p.title}/active"]
        ax.fill_between(
            t,
            0,
            1,
            where=active,
            transform=ax.get_xaxis_transform(),
            color="tab:orange",
            alpha=0.2,
            step="post",
            label="trigger active",
        )
        ax.plot(t, traces[f"{p.title}/reference"], "--", color="tab:red", label="reference")
        ax.plot(t, traces[f"{p.title}/feedback"], color="tab:blue", label="feedback")
        ax.set_title(p.title, fontsize=9)
        ax.set_ylabel(p.unit)
    axes[0].legend(loc="upper right", fontsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
