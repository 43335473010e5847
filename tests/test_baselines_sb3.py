"""The RL baseline end to end at a tiny budget: train (2 processes), evaluate on seeded
episodes, logs, curves and result.json written; the shaping term is named and summed."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from bimanual_gym.baselines import sb3


@pytest.mark.parametrize(
    ("env_id", "algo", "vec_env"),
    [
        ("bimanual_gym/BoxPickPlace-v0", "ppo", "shared_memory"),
        ("bimanual_gym/WhiteboardWipe-v0", "sac", "subproc"),
    ],
)
def test_tiny_training_run_writes_everything(tmp_path, env_id, algo, vec_env):
    config = sb3.RLConfig(
        env_id=env_id,
        algo=algo,
        total_steps=128,
        episode_s=1.0,
        n_envs=2,
        vec_env=vec_env,
        eval_episodes=2,
        eval_every_steps=64,
        algo_kwargs={"n_steps": 32, "batch_size": 64} if algo == "ppo" else {"learning_starts": 96},
    )
    run = tmp_path / "run"
    result = sb3.train(config, run, progress=False)
    assert result["steps"] >= 128
    # the shaping the run had: BoxPickPlace's progress, the wipe's approach term
    assert result["shaping"] == ["progress" if "Box" in env_id else "eraser_approach"]
    final = result["final"]
    assert final["episodes"] == 2 and 0.0 <= final["success_rate"] <= 1.0
    lo, hi = final["success_ci95"]
    assert lo <= final["success_rate"] <= hi
    for name in ("progress.csv", "eval.csv", "curves.png", "model.zip", "vecnormalize.pkl"):
        assert (run / name).stat().st_size > 0, name
    assert json.loads((run / "result.json").read_text())["steps"] == result["steps"]
    assert len((run / "eval.csv").read_text().splitlines()) >= 3  # header, mid-run, final
    table = sb3.results_table(tmp_path).splitlines()
    assert len(table) == 4  # header, rule, the run, the scripted operator on the same seeds
    assert f"| {algo.upper()} | {result['steps']:,} |" in table[2]
    assert "scripted operator" in table[3]
    assert (
        json.loads((tmp_path / f"scripted_{sb3.task_name(env_id)}.json").read_text())["episodes"]
        == 2
    )


def test_learning_env_and_shaping_term():
    env = sb3.make_learning_env("bimanual_gym/WhiteboardWipe-v0", episode_s=0.1)
    assert env.spec is None or env.spec.max_episode_steps in (None, 5)
    obs, _ = env.reset(seed=0)
    assert obs.dtype == np.float32 and env.action_space.dtype == np.float32
    steps = 0
    while True:
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        assert "eraser_approach" in info["reward_terms"]
        assert info["reward_terms"]["eraser_approach"] < 0.0  # 18 cm off the board
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        if terminated or truncated:
            break
    assert steps == 5
    plain = sb3.make_learning_env("bimanual_gym/BoxPickPlace-v0")
    assert (
        isinstance(plain, gym.wrappers.TimeLimit)
        and plain.get_wrapper_attr("_max_episode_steps") == 1500
    )


def test_box_progress_pays_change_not_distance():
    """BoxPickPlace's ``progress`` term cancels the task's per-step distance and handling
    terms and pays their change: over an episode the handling terms and it sum to Φ_last − Φ_first
    (telescoping), so holding still earns about nothing where the task's own terms charge
    every step."""
    env = sb3.make_learning_env("bimanual_gym/BoxPickPlace-v0", episode_s=0.4)
    weights = sb3.BOX_PROGRESS_WEIGHTS
    for action in (np.zeros(env.action_space.shape, np.float32), None):
        env.reset(seed=3)
        env.action_space.seed(3)
        own, shaped, phis = 0.0, 0.0, []
        while True:
            a = env.action_space.sample() if action is None else action
            _, reward, terminated, truncated, info = env.step(a)
            terms = info["reward_terms"]
            assert reward == pytest.approx(sum(terms.values()))
            own += sum(terms[n] for n in weights)
            shaped += sum(terms[n] for n in weights) + terms["progress"]
            phis.append(sum(w * terms[n] for n, w in weights.items()))
            if terminated or truncated:
                break
        assert shaped == pytest.approx(phis[-1] - phis[0], abs=1e-9)
        assert own < -5.0  # the task's own: ~0.35 a step for the box's distance to the goal
        if action is not None:
            assert abs(shaped) < 0.5  # holding still: nothing gained, nothing charged


def test_config_validation():
    with pytest.raises(ValueError, match="algo"):
        sb3.RLConfig(algo="dqn")
    with pytest.raises(ValueError, match="env id"):
        sb3.RLConfig(env_id="bimanual_gym/Nope-v0")
    with pytest.raises(ValueError, match="total_steps"):
        sb3.RLConfig(total_steps=0)
