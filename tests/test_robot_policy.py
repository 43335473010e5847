"""A robot policy at the autonomy hook (wrappers/robot_policy.py) and the controllers' reference
rows read back (``reference_from_row``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.control.references import JointReference, PoseReference
from bimanual_gym.demos.recording import _targets_row
from bimanual_gym.policies import ScriptedOperator
from bimanual_gym.wrappers import RobotPolicy

PICK = "bimanual_gym/BoxPickPlace-v0"


@pytest.fixture(scope="module")
def operator():
    return ScriptedOperator(seed=0)


def _pick(operator, **kwargs):
    return gym.make(PICK, operator=operator.myo_config(), **kwargs)


def _same(a, b):
    assert type(a) is type(b)
    for field in a.__dataclass_fields__:
        x, y = getattr(a, field), getattr(b, field)
        if x is None or y is None:
            assert x is y, field
            continue
        assert np.allclose(x, y, rtol=0, atol=1e-12), field
        assert np.shape(x) == np.shape(y), field


def test_impedance_rows_round_trip(operator):
    ctrl = _pick(operator).unwrapped.controller
    rng = np.random.default_rng(0)
    quat = rng.normal(size=4)
    quat /= np.linalg.norm(quat)
    a = rng.normal(size=(6, 6))
    for k in (np.array([300.0, 400, 500, 10, 20, 30]), a @ a.T):
        ref = PoseReference(pos=rng.normal(size=3), quat_wxyz=quat, stiffness=k)
        _same(ctrl.reference_from_row("left", np.array(ctrl.reference_row("left", ref))), ref)
    row = np.array(ctrl.reference_row("left", ref))
    row[3:7] *= 2.0  # a regressed quaternion is not unit: normalised
    assert np.allclose(ctrl.reference_from_row("left", row).quat_wxyz, quat)
    for bad in (row[:-1], np.r_[row[:3], np.zeros(4), row[7:]], np.full_like(row, np.nan)):
        with pytest.raises(ValueError, match="left"):
            ctrl.reference_from_row("left", bad)


def test_kinematic_rows_round_trip():
    ctrl = gym.make("bimanual_gym/WhiteboardPose-v0").unwrapped.controller
    quat = np.array([0.5, 0.5, -0.5, 0.5])
    refs = [
        PoseReference(np.array([0.6, 0.1, 0.2]), quat, engaged=True, track_orientation=False),
        PoseReference(np.array([0.6, 0.1, 0.2]), quat, engaged=False, track_position=False),
        JointReference(np.linspace(-1, 1, 7), True),
        JointReference(np.linspace(-1, 1, 7), False),
    ]
    for ref in refs:
        _same(ctrl.reference_from_row("left", np.array(ctrl.reference_row("left", ref))), ref)
    row = np.array(ctrl.reference_row("left", refs[0]))
    row[-3:] = [0.9, 0.6, 0.2]  # regressed flags: thresholded at 0.5
    got = ctrl.reference_from_row("left", row)
    assert (got.engaged, got.track_position, got.track_orientation) == (True, True, False)


def _home_row(env):
    """The references of the home pose at a stiffness the operator never uses (a policy's)."""
    u = env.unwrapped
    k = np.array([700.0, 650, 600, 40, 35, 30])
    return np.concatenate(
        [
            u.controller.reference_row(
                side, PoseReference(pos + np.array([0.0, 0.0, 0.05]), quat, k)
            )
            for side, (pos, quat) in u.task.home_hand_poses.items()
        ]
    )


def test_policy_at_hook_replaces_operator_references(operator):
    env = _pick(operator)
    row = _home_row(env)
    seen = []

    def policy(obs):
        seen.append(obs.copy())
        return row

    env = RobotPolicy(env, policy)
    obs, _ = env.reset(seed=0)
    operator.reset(env.unwrapped)
    assert env.observation_names == env.unwrapped.observation_names  # adds nothing
    assert env.reference_names == tuple(
        n for s in env.unwrapped.sides for n in env.unwrapped.controller.reference_names(s)
    )
    for _ in range(20):
        action = operator.act(obs)
        obs, _, _, _, info = env.step(action)
    u = env.unwrapped
    assert np.array_equal(_targets_row(u), row)  # the policy's references reached the arms
    # ... while the operator's channels were still decoded: not the policy's pose / stiffness
    assert not np.allclose(u.operator_state["left"].hand_pos, row[:3])
    assert info["autonomy"]["robot_policy"] == {"sides": ("left", "right")}
    assert len(seen) == 20 and np.array_equal(seen[0], env.reset(seed=0)[0])
    assert [w.name for w in env.spec.additional_wrappers] == ["RobotPolicy"]


def test_policy_drives_one_arm_operator_the_other(operator):
    env = _pick(operator)
    row = _home_row(env)
    n = len(row) // 2
    env = RobotPolicy(env, lambda obs: row[:n], sides=("left",))
    obs, _ = env.reset(seed=1)
    operator.reset(env.unwrapped)
    for _ in range(10):
        obs, *_ = env.step(operator.act(obs))
    u = env.unwrapped
    assert np.array_equal(_targets_row(u)[:n], row[:n])
    # the right arm: the operator's own references (000 eq. 4-7 of the decoded state)
    right = u.autonomy[0](u.operator_state, {})["right"]
    assert np.array_equal(_targets_row(u)[n:], u.controller.reference_row("right", right))


def test_replaying_recorded_references_at_hook_reproduces_the_episode(operator):
    """The recorded ``arm_targets`` of a scripted episode, sent by a policy at the hook while
    the operator rests, give the same trajectory and the same success: the hook is the whole
    of what reaches the robots."""
    env = _pick(operator)
    obs, _ = env.reset(seed=3)
    operator.reset(env.unwrapped)
    rows, qpos, success = [], [], False
    while not success:
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
        rows.append(_targets_row(env.unwrapped))
        qpos.append(env.unwrapped.data.qpos.copy())
        success = info["is_success"]
        assert not truncated and (success or not terminated)
    rest = env.unwrapped.home_action()
    replay = iter(rows)
    env = RobotPolicy(_pick(operator), lambda obs: next(replay))
    env.reset(seed=3)
    for t in range(len(rows)):
        _, _, terminated, _, info = env.step(rest)
        assert np.allclose(env.unwrapped.data.qpos, qpos[t], atol=1e-6), t
    assert info["is_success"] and terminated


def test_bad_use(operator):
    env = _pick(operator)
    with pytest.raises(ValueError, match="sides"):
        RobotPolicy(env, lambda obs: None, sides=("middle",))
    wrapped = RobotPolicy(_pick(operator), lambda obs: np.zeros(3))
    wrapped.reset(seed=0)
    with pytest.raises(ValueError, match="reference row has 86"):
        wrapped.step(wrapped.unwrapped.home_action())
    no_policy = RobotPolicy(_pick(operator))
    no_policy.reset(seed=0)
    with pytest.raises(RuntimeError, match="no policy"):
        no_policy.step(no_policy.unwrapped.home_action())
    layer = wrapped.layer
    layer.reset()
    with pytest.raises(RuntimeError, match="no references"):
        layer({}, {})


def test_trial_of_a_policy_driven_arm_starts_at_the_first_step():
    """003's T2 metrics run from the first deadman press; a robot policy at the hook presses
    none (the operator rests), so its arm's trial starts at the first step instead — without
    the policy the same resting operator never starts it."""
    wipe = "bimanual_gym/WhiteboardWipe-v0"

    def run(env):
        env.reset(seed=0)
        rest = env.unwrapped.home_action()
        for _ in range(10):
            _, _, _, _, info = env.step(rest)
        return info["metrics"]["duration_s"]

    hold = gym.make(wipe)
    hold.reset(seed=0)
    u = hold.unwrapped
    hold.step(u.home_action())  # the resting operator's references: the policy holds them
    row = np.concatenate([u.controller.reference_row(s, u.arm_targets[s]) for s in u.sides])
    assert run(gym.make(wipe)) == 0.0
    assert run(RobotPolicy(gym.make(wipe), lambda obs: row)) > 0.15  # 10 steps of 20 ms
