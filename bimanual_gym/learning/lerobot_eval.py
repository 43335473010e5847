"""LeRobot's own evaluation loop on our envs: ``lerobot.scripts.lerobot_eval.eval_policy``
rolling out a LeRobot policy (ACT trained by ``bimanual-gym train --policy act``).

What lerobot 0.4.4 supports offline: its ``lerobot-eval`` command builds the env from an
``EnvConfig`` of its own registry (aloha, pusht, libero, metaworld, ...) or downloads a hub
repository's ``env.py`` (network, and ``trust_remote_code``), so it cannot name our envs
offline. Its eval loop, ``eval_policy(env, policy, env_preprocessor, env_postprocessor,
preprocessor, postprocessor, n_episodes, start_seed=...)``, takes any Gymnasium vector env
whose observations use lerobot's keys (``agent_pos`` → ``observation.state``,
``environment_state`` → ``observation.environment_state``, ``pixels``), that exposes
``_max_episode_steps`` and reports ``final_info["is_success"]`` (``SAME_STEP`` autoreset, as
lerobot's own ``make_env`` builds them). :func:`lerobot_vector_env` makes one of ours:
:class:`LeRobotConventions` splits the observation as ACT was trained on it and takes ACT's
output columns as the action (into the hook for a learned robot policy, as the operator
channels for a learned operator), cut at the same step limit as
:func:`bimanual_gym.learning.evaluate.rollouts`, so on the same seeds both loops run the same
episodes.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.learning.policies import ActPolicy, load_policy
from bimanual_gym.wrappers import RobotPolicy


class LeRobotConventions(gym.Wrapper):
    """One of our envs as lerobot's eval loop expects it, for a saved ACT policy's columns."""

    def __init__(self, env: gym.Env, meta: dict[str, Any]) -> None:
        from bimanual_gym.learning.data import LabelSpace, columns_in

        self.target = meta["target"]
        self._row: np.ndarray | None = None
        if self.target == "autonomy":
            env = RobotPolicy(env, lambda obs: self._row)
        super().__init__(env)
        self.labels = LabelSpace.from_dict(meta["labels"])
        names = env.get_wrapper_attr("observation_names")
        self._state = columns_in(meta, "state_columns", names)
        self._env = columns_in(meta, "env_columns", names)
        self._rest = env.unwrapped.home_action()
        inner = env.observation_space

        def box(cols: np.ndarray) -> gym.spaces.Box:
            return gym.spaces.Box(inner.low[cols], inner.high[cols], dtype=np.float64)

        self.observation_space = gym.spaces.Dict(
            {"agent_pos": box(self._state), "environment_state": box(self._env)}
        )
        n = len(self.labels.learned)
        self.action_space = gym.spaces.Box(-np.inf, np.inf, (n,), dtype=np.float32)

    def _observation(self, obs: np.ndarray) -> dict[str, np.ndarray]:
        return {"agent_pos": obs[self._state], "environment_state": obs[self._env]}

    def reset(self, **kwargs: Any):
        obs, info = self.env.reset(**kwargs)
        return self._observation(obs), info

    def step(self, action: np.ndarray):
        full = self.labels.full(np.asarray(action, dtype=np.float64).reshape(-1))
        if self.target == "autonomy":
            self._row = full
            obs, reward, terminated, truncated, info = self.env.step(self._rest)
        else:
            obs, reward, terminated, truncated, info = self.env.step(full)
        return self._observation(obs), reward, terminated, truncated, info


def lerobot_vector_env(meta: dict[str, Any], max_steps: int) -> gym.vector.SyncVectorEnv:
    """A one-env vector env of the checkpoint's env in lerobot's conventions (module doc)."""
    from bimanual_gym.demos.recording import make_from_spec_dict

    def make() -> gym.Env:
        env = LeRobotConventions(make_from_spec_dict(meta["env"]), meta)
        return gym.wrappers.TimeLimit(env, max_steps)

    return gym.vector.SyncVectorEnv([make], autoreset_mode=gym.vector.AutoresetMode.SAME_STEP)


def evaluate_with_lerobot(
    checkpoint: str | Path, episodes: int, seed: int, step_factor: float = 2.0
) -> dict[str, Any]:
    """lerobot's ``eval_policy`` on seeds ``seed .. seed + episodes - 1``: its result dict
    (``per_episode``: success, sum_reward, seed; ``aggregated``: pc_success, ...)."""
    require("lerobot", "lerobot")
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.scripts.lerobot_eval import eval_policy

    policy = load_policy(checkpoint)
    if not isinstance(policy, ActPolicy):
        raise ValueError(f"{checkpoint}: lerobot's eval loop runs LeRobot policies (act) only")
    max_steps = max(1, round(step_factor * policy.meta["max_demo_steps"]))
    env = lerobot_vector_env(policy.meta, max_steps)
    try:
        return eval_policy(
            env,
            policy.model,
            PolicyProcessorPipeline(steps=[]),  # what lerobot's make_env_pre_post_processors
            PolicyProcessorPipeline(steps=[]),  # gives an env without its own processing
            policy.preprocessor,
            policy.postprocessor,
            n_episodes=episodes,
            start_seed=seed,
        )
    finally:
        env.close()
