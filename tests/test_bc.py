"""Behaviour cloning (bimanual_gym/learning): a dataset the test records and exports itself,
a few optimisation steps, checkpoints, rollouts; the Wilson interval; the CLI.

Skipped where the ``lerobot`` extra is not installed. Training at full budget is
``bimanual-gym train`` (docs/results/bc/), never a test.
"""

from __future__ import annotations

import csv
import json
import re

import pytest

pytest.importorskip("lerobot")

import gymnasium as gym
import numpy as np

import bimanual_gym  # noqa: F401
from bimanual_gym import cli
from bimanual_gym.demos import lerobot_export
from bimanual_gym.demos.recording import SessionRecorder
from bimanual_gym.learning.data import (
    LabelSpace,
    idle_start_rows,
    input_columns,
    load_demonstrations,
    stiffness_columns,
)
from bimanual_gym.learning.evaluate import wilson_interval
from bimanual_gym.learning.policies import MlpConfig, MlpLearner, load_policy
from bimanual_gym.learning.train import TrainConfig, train
from bimanual_gym.policies import ScriptedOperator

ENV_ID = "bimanual_gym/BoxPickPlace-v0"
STEPS = (40, 30)  # two short episodes (the start of the reach): seconds to record and export


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    base = tmp_path_factory.mktemp("bc")
    op = ScriptedOperator(seed=0)
    env = SessionRecorder(gym.make(ENV_ID, operator=op.myo_config()), base / "session")
    for seed, steps in enumerate(STEPS):
        obs, _ = env.reset(seed=seed)
        op.reset(env.unwrapped)
        for _ in range(steps):
            obs, *_ = env.step(op.act(obs))
    env.close()
    return lerobot_export.export_session(base / "session", "local/bc", base / "ds", progress=False)


def test_wilson_interval_known_values():
    assert wilson_interval(0, 10) == pytest.approx((0.0, 0.2775), abs=1e-4)
    assert wilson_interval(50, 100) == pytest.approx((0.4038, 0.5962), abs=1e-4)
    assert wilson_interval(10, 10) == pytest.approx((0.7225, 1.0), abs=1e-4)
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def test_demonstrations_through_lerobot(dataset):
    demos = load_demonstrations(dataset, "autonomy", successful_only=False)
    assert demos.episodes == 2 and len(demos.observation) == sum(STEPS)
    stored = lerobot_export.episode_arrays(lerobot_export.read_back(dataset), 1)
    assert np.array_equal(demos.label[STEPS[0] :], stored["next.arm_targets"])
    assert demos.label_names == tuple(
        lerobot_export.read_back(dataset).features["next.arm_targets"]["names"]
    )
    # a robot policy does not see the decoded operator state (nearly its label); an operator
    # does; neither sees velocities unless asked (the copycat problem)
    seen = [demos.observation_names[i] for i in input_columns(demos)]
    assert not [n for n in seen if n.startswith("operator/")] and "box/pos/x" in seen
    assert "operator/left/hand_pos/x" in demos.observation_names
    assert not [n for n in seen if "/qd/" in n or "vel/" in n] and "left/q/0" in seen
    with_velocities = [demos.observation_names[i] for i in input_columns(demos, True)]
    assert "left/qd/0" in with_velocities and "box/linvel/x" in with_velocities
    operator = load_demonstrations(dataset, "operator", successful_only=False)
    assert len(input_columns(operator, True)) == len(operator.observation_names)
    # history windows stay inside their episode, oldest first
    rows = np.array([0, 2, STEPS[0], STEPS[0] + 5])
    assert demos.history_rows(rows, 3).tolist() == [
        [0, 0, 0],
        [0, 1, 2],
        [STEPS[0]] * 3,
        [STEPS[0] + 3, STEPS[0] + 4, STEPS[0] + 5],
    ]
    chunk, pad = demos.chunk_rows(np.array([STEPS[0] - 2]), 4)
    assert chunk.tolist() == [[STEPS[0] - 2, STEPS[0] - 1, STEPS[0] - 1, STEPS[0] - 1]]
    assert pad.tolist() == [[False, False, True, True]]
    with pytest.raises(ValueError, match="no successful episodes"):
        load_demonstrations(dataset)  # two cut-short episodes: neither successful


def test_idle_start_rows_drop_the_operators_reaction_only():
    """The frames before the operator's first command go, but for the last hold (003's deadman
    press 37 frames in); an episode that moves from its second frame on (the armbands' tremor)
    or never moves keeps every frame; a later pause (a clutch) stays."""
    hold, a, b = [0.0, 1.0], [0.2, 1.0], [0.3, 0.0]
    label = np.array([hold, hold, hold, a, b, a, a, hold, a, b, b, b, b])
    episode = np.array([0] * 7 + [1] * 3 + [2] * 3)
    idle = idle_start_rows(label, episode)
    assert idle.tolist() == [True, True] + [False] * 11
    assert not idle_start_rows(label[:1], episode[:1]).any()


def test_task_options_replace_the_task_config_for_evaluation(dataset):
    from bimanual_gym.learning.evaluate import make_env

    spec = lerobot_export.export_metadata(dataset)["session"]["env"]
    plain = make_env(spec).unwrapped.task.config
    env = make_env(spec, {"time_limit_s": 3.0})
    assert env.unwrapped.task.config.time_limit_s == 3.0 != plain.time_limit_s
    with pytest.raises(ValueError, match="no field nope"):
        make_env(spec, {"nope": 1})


def test_train_validates_and_tests_with_the_task_options(dataset, tmp_path):
    """``--task-option`` of ``train`` reaches its validation and test rollouts (a fixed-start
    dataset validated on varied starts); an unknown field fails before any training."""
    period = gym.make(ENV_ID).unwrapped.dt
    config = TrainConfig(
        steps=2,
        eval_every=2,
        val_episodes=1,
        test_episodes=1,
        successful_only=False,
        task_options={"time_limit_s": 3 * period},
    )
    results = train(dataset, tmp_path / "run", config, MlpConfig(hidden=8), progress=False)
    test = results["test"]
    assert test["task_options"] == {"time_limit_s": 3 * period}
    assert [o["steps"] for o in test["outcomes"]] == [3]  # the task's limit, not 2 x the demos
    assert results["config"]["task_options"] == {"time_limit_s": 3 * period}
    bad = TrainConfig(steps=1, successful_only=False, task_options={"nope": 1})
    with pytest.raises(ValueError, match="no field nope"):
        train(dataset, tmp_path / "bad", bad, progress=False)

    args = cli.build_parser().parse_args(
        ["train", "ds", "--out", "o", "--clock", "--task-option", "start_jitter_rad=0.03"]
    )
    assert args.clock and args.task_option == ["start_jitter_rad=0.03"]


def test_label_space_constant_and_fixed_stiffness(dataset):
    demos = load_demonstrations(dataset, "autonomy", successful_only=False)
    labels = LabelSpace.of(demos)
    k = stiffness_columns(demos.label_names)
    off_diagonal = [i for i in k if demos.label_names[i][-2] != demos.label_names[i][-1]]
    assert not set(off_diagonal) & set(labels.learned)  # the dual-arm K is diagonal
    fixed = LabelSpace.of(demos, fixed_stiffness=True)
    assert not set(k) & set(fixed.learned) and set(fixed.learned) < set(labels.learned)
    row = fixed.full(np.zeros(len(fixed.learned)))
    assert np.allclose(row[k], demos.label[:, k].mean(axis=0))  # K: the demos' mean
    with pytest.raises(ValueError, match="fixed stiffness"):
        LabelSpace.of(load_demonstrations(dataset, "operator", False), fixed_stiffness=True)


def test_mlp_fits_its_demonstrations(dataset):
    demos = load_demonstrations(dataset, "autonomy", successful_only=False)
    learner = MlpLearner(
        demos, LabelSpace.of(demos), MlpConfig(hidden=64, batch_size=64, obs_noise=0.0), 0
    )
    rng = np.random.default_rng(0)
    first = np.mean([learner.train_step(rng) for _ in range(5)])
    for _ in range(100):
        learner.train_step(rng)
    last = np.mean([learner.train_step(rng) for _ in range(5)])
    assert last < 0.4 * first


def test_a_policy_reads_its_channels_by_name_when_the_observation_changes(dataset):
    """A checkpoint outlives the observation layout it was trained on: an env that gained a
    channel (WhiteboardWipe's ``ink/nearest``) or reorders them still feeds the policy the
    channels it learned from; one it no longer has is an error, not another channel."""
    demos = load_demonstrations(dataset, "autonomy", successful_only=False)
    policy = MlpLearner(demos, LabelSpace.of(demos), MlpConfig(hidden=16), 0).policy()
    names = tuple(policy.meta["observation_names"])
    obs = gym.make(ENV_ID, operator=ScriptedOperator(seed=0).myo_config()).reset(seed=0)[0]
    policy.reset()
    expected = policy(obs)

    order = np.random.default_rng(1).permutation(len(names))
    moved = (*(names[i] for i in order), "task/new_channel")
    policy.bind(moved)
    policy.reset()
    assert np.array_equal(policy(np.append(obs[order], 123.0)), expected)

    read = policy.meta["input_columns"][0]
    gone = tuple(n for n in moved if n != names[read])
    with pytest.raises(ValueError, match=re.escape(names[read])):
        policy.bind(gone)


def test_train_checkpoint_evaluate_end_to_end(dataset, tmp_path, capsys):
    config = TrainConfig(
        steps=6,
        eval_every=3,
        val_episodes=1,
        test_episodes=2,
        successful_only=False,
        step_factor=0.5,
    )
    out = tmp_path / "run"
    model = MlpConfig(hidden=32, history=2, clock=True)  # the history and clock paths too
    results = train(dataset, out, config, model, progress=False)
    assert [r["step"] for r in results["curve"]] == [3, 6]
    assert (out / "checkpoints" / "step_000003" / "model.pt").exists()
    assert (out / "learning_curve.png").stat().st_size > 0
    with open(out / "curve.csv") as f:
        assert len(list(csv.DictReader(f))) == 2
    # best: the most validation successes, then the highest return, then the later
    scores = [(r["val_successes"], r["val_return"]) for r in results["curve"]]
    chosen = max(range(len(scores)), key=lambda i: (scores[i], i))
    best_step = results["curve"][chosen]["step"]
    assert results["best_checkpoint"] == f"step_{best_step:06d}"
    test = results["test"]
    assert test["episodes"] == 2 and [o["seed"] for o in test["outcomes"]] == [200_000, 200_001]
    assert all(o["steps"] == 20 for o in test["outcomes"])  # 0.5 x the longest demo
    assert "left/normal_force_var" in test["metrics"]
    assert "success [95 % CI]" in (out / "results.md").read_text()
    from bimanual_gym.learning.evaluate import FORCE_METRICS, tabulate_runs

    table = tabulate_runs([out], FORCE_METRICS)
    assert (
        f"| mlp history 2 clock (run) | autonomy | 2 | {best_step} steps" in table
        and "right/normal_force_var" in table
    )

    policy = load_policy(out / "best")
    policy.reset()
    obs, _ = gym.make(ENV_ID, operator=ScriptedOperator(seed=0).myo_config()).reset(seed=0)
    row = policy(obs)
    labels = policy.labels
    assert row.shape == (len(labels.names),)
    constant = np.setdiff1d(np.arange(len(row)), labels.learned)
    assert np.array_equal(row[constant], labels.fill[constant])

    assert cli.main(["evaluate", str(out / "best"), "--episodes", "1", "--out", str(tmp_path)]) == 0
    assert "| mlp history 2 clock | autonomy | 2 |" in capsys.readouterr().out
    assert json.loads((tmp_path / "results.json").read_text())[0]["episodes"] == 1


def test_act_and_learned_operator_through_cli(dataset, tmp_path):
    out = tmp_path / "act"
    argv = ["train", str(dataset), "--out", str(out), "--policy", "act", "--target", "operator"]
    argv += ["--steps", "2", "--eval-every", "2", "--val-episodes", "0", "--episodes", "1"]
    argv += ["--chunk-size", "5", "--lr", "3e-4"]
    # the two demonstrations are not successful: train on them anyway through the API
    with pytest.raises(SystemExit):
        cli.main([*argv, "--bogus"])
    assert cli.main(argv) == 1  # the cut-short demonstrations are refused by default
    config = TrainConfig(
        policy="act",
        target="operator",
        steps=2,
        eval_every=2,
        val_episodes=0,
        test_episodes=1,
        successful_only=False,
        step_factor=0.5,
    )
    from bimanual_gym.learning.policies import ActConfig

    results = train(dataset, out, config, ActConfig(chunk_size=5, n_action_steps=5), False)
    assert results["test"]["outcomes"][0]["steps"] == 20
    assert results["test"]["name"] == "act chunk 5/5"  # tables tell ACT runs apart
    policy = load_policy(out / "best")
    policy.reset()
    env = gym.make(ENV_ID, operator=ScriptedOperator(seed=0).myo_config())
    obs, _ = env.reset(seed=0)
    action = policy(obs)
    assert action.shape == env.action_space.shape
    env.step(action)  # a learned operator's channels drive the env


def test_lerobot_eval_loop_agrees_with_ours(dataset, tmp_path):
    """LeRobot's own eval loop (``eval_policy``) and ours, on the same seeds, run the same
    episodes with a LeRobot policy at the hook: equal success and equal summed rewards."""
    from bimanual_gym.learning.evaluate import rollouts
    from bimanual_gym.learning.lerobot_eval import evaluate_with_lerobot
    from bimanual_gym.learning.policies import ActConfig

    config = TrainConfig(
        policy="act",
        steps=2,
        eval_every=2,
        val_episodes=0,
        test_episodes=0,
        successful_only=False,
    )
    train(dataset, tmp_path, config, ActConfig(chunk_size=5, n_action_steps=5), False)
    theirs = evaluate_with_lerobot(tmp_path / "best", 2, seed=7, step_factor=0.5)["per_episode"]
    policy = load_policy(tmp_path / "best")
    ours = rollouts(policy, policy.meta["env"], "autonomy", [7, 8], max_steps=20)
    assert [e["seed"] for e in theirs] == [7, 8]
    assert [e["success"] for e in theirs] == [o.success for o in ours]
    assert [e["sum_reward"] for e in theirs] == pytest.approx([o.reward for o in ours], rel=1e-9)
    assert all(o.steps == 20 for o in ours)


def test_demonstrator_row():
    from bimanual_gym.learning.evaluate import demonstrator_row, results_table

    row = demonstrator_row(ENV_ID, [0])
    assert (row["episodes"], row["successes"]) == (1, 1)  # seed 0's demonstration succeeds
    assert "| scripted operator | operator |" in results_table([row])
