"""Jobs for tests/test_runner.py that Ray workers import by name (the tests put this folder on
the workers' PYTHONPATH): a short real episode, one that kills its worker, one that raises."""

from __future__ import annotations

import os
import signal
from pathlib import Path

import numpy as np

ENV_ID = "bimanual_gym/BoxPickPlace-v0"
STEPS = 15


def short_episode(seed: int, kill_marker: str | None = None) -> dict:
    """``STEPS`` steps of the scripted operator; with ``kill_marker``, the first attempt kills
    its own process mid-episode (SIGKILL, as the OOM killer or a lost node would)."""
    from bimanual_gym.demos.scripted import make_env, scripted_operator

    env = make_env(ENV_ID, None, max_episode_steps=STEPS)
    operator = scripted_operator(env, "dual-arm", seed)
    obs, _ = env.reset(seed=seed)
    operator.reset(env.unwrapped)
    actions, info = [], {}
    for t in range(STEPS):
        if kill_marker is not None and t == STEPS // 2 and not Path(kill_marker).exists():
            Path(kill_marker).write_text(str(os.getpid()))
            os.kill(os.getpid(), signal.SIGKILL)
        action = operator.act(obs)
        actions.append(np.array(action, dtype=np.float64))
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    env.close()
    return {"actions": np.asarray(actions), "metrics": dict(info["metrics"]), "pid": os.getpid()}


def raises(seed: int) -> None:
    raise RuntimeError(f"episode {seed} diverged")
