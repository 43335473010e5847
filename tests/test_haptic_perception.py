"""The haptic operator perceives what a person at 003's station would (issue 14): the devices'
rendering, the GUI's force graph when it is shown, the scene through perception.py's noise
model; and the study's magnet limit is a parameter (25 / 32 / 40 N)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.policies import haptic_operator as ho
from bimanual_gym.studies import assistance_003 as study
from bimanual_gym.wrappers import ForceGraphGui, HapticAssistance

WIPE = "bimanual_gym/WhiteboardWipe-v0"


def test_gui_views_fuse_the_two_views_and_the_top_view_gives_depth():
    rng = np.random.default_rng(0)
    views = ho.GuiViews(np.array([0.25, 0.0, 0.55]), rng)
    point = np.array([0.6, 0.0, 0.2])
    front = views.views[0]
    fused = np.array([views.see(point) for _ in range(2000)])
    alone = np.array([front.see(point) for _ in range(2000)])
    np.testing.assert_allclose(fused.mean(axis=0), point, atol=5e-4)  # unbiased
    u = (point - front.eye) / np.linalg.norm(point - front.eye)
    # Along the front camera's line of sight the top view does better than 2 % of 0.5 m.
    depth_alone = float(np.std((alone - point) @ u))
    depth_fused = float(np.std((fused - point) @ u))
    assert depth_alone == pytest.approx(front.std(point)[0], rel=0.1)
    assert depth_fused < 0.5 * depth_alone


def _operator(env, seed=0):
    env.reset(seed=0)
    op = ho.HapticOperator(ho.HapticOperatorParams(seed=seed))
    op.reset(env)
    op.look()
    op.omni.board = None
    return op


def _obs(env, fz, rendered):
    """An observation with the eraser's F_z (003 sign) and the Omni's rendered force set."""
    u = env.unwrapped
    obs = u._observe().copy()
    layout = u.observation_layout
    force = np.zeros(3)
    force[2] = fz
    obs[layout.slice("eraser/force")] = force
    obs[layout.slice("haptic/omni/force")] = rendered
    return obs


def test_force_perception_is_the_same_code_in_every_condition():
    # No GUI, nothing rendered: the operator knows nothing of the 10 N it presses with.
    env = gym.make(WIPE)
    op = _operator(env)
    normal = op.board[1][:, 2]
    for _ in range(50):
        op.t += op.dt
        seen = op.omni._perceived_force(_obs(env, -10.0, np.zeros(3)))
    assert seen == 0.0 and not op.gui
    # No GUI, the Omni renders 2 N along the board normal: felt through the practised gain.
    op = _operator(env)
    for _ in range(50):
        op.t += op.dt
        seen = op.omni._perceived_force(_obs(env, -10.0, 2.0 * normal))
    assert seen == pytest.approx(10.0, abs=4 * op.params.haptic_force_noise_n)
    # The GUI shown, nothing rendered: the graph's F_z, glanced at (held between glances).
    gui = ForceGraphGui(gym.make(WIPE))
    op = _operator(gui)
    assert op.gui
    values = []
    for _ in range(100):
        op.t += op.dt
        values.append(op.omni._perceived_force(_obs(gui, -12.0, np.zeros(3))))
    assert np.mean(values[30:]) == pytest.approx(12.0, abs=3 * op.params.visual_force_noise_n)
    changes = np.count_nonzero(np.diff(values))
    assert 1 <= changes <= 100 * op.dt / op.params.visual_force_period_s + 1


def test_the_operator_sees_the_board_through_vision_not_the_truth():
    env = gym.make(WIPE)
    op = _operator(env)
    u = env.unwrapped
    truth = u.task.read(u.data).board_pos
    errors = []
    for _ in range(30):
        op.t += 0.31  # a new fixation each time
        op.look()
        errors.append(op.board[0] - truth)
    errors = np.array(errors)
    assert np.all(np.linalg.norm(errors, axis=1) > 0.0)  # never the exact pose
    assert np.linalg.norm(errors.mean(axis=0)) < 0.003  # but an unbiased look at it
    assert 1e-4 < float(np.std(np.linalg.norm(errors, axis=1))) < 0.01


def test_the_study_runs_at_another_magnet_limit_with_the_gui_in_both_conditions(monkeypatch):
    seen = []

    class Done:
        def __init__(self, params):
            self.done = False

        def reset(self, env):
            u = env.unwrapped
            seen.append((u.task.config.detach_force_n, ho._gui_shown(env), env))

        def act(self, obs):
            self.done = True
            return np.zeros(15)

    monkeypatch.setattr(study, "HapticOperator", Done)
    for condition in study.CONDITIONS:
        study.run_trial("WhiteboardWipe", condition, 0, ho.HapticOperatorParams(), False, 25.0)
    assert [s[:2] for s in seen] == [(25.0, True), (25.0, True)]
    assert not isinstance(seen[0][2].env, HapticAssistance)
    assert study.summary_markdown([ho.HapticOperatorParams()], [], 40.0).count("40 N") == 1


def test_calibrated_parameters_are_named_and_exist():
    fields = ho.HapticOperatorParams.__dataclass_fields__
    assert ho.CALIBRATED and all(name in fields for name in ho.CALIBRATED)
