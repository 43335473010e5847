"""The simulated operator: its channels decode back to its plan, and it completes the task."""

from __future__ import annotations

from dataclasses import replace

import gymnasium as gym
import numpy as np
import pytest

from bimanual_gym.demos import run_scripted
from bimanual_gym.interface.myo_armbands import MyoArmbands
from bimanual_gym.policies import OperatorParams, ScriptedOperator, sample_population
from bimanual_gym.trajectory import min_jerk

NOISELESS = OperatorParams(
    tremor_m=0.0,
    noise_per_speed=0.0,
    imu_noise_rad=0.0,
    imu_yaw_drift_rad_per_s=0.0,
    reaction_delay_s=0.0,
)


def test_min_jerk_profile():
    assert min_jerk(0.0) == (0.0, 0.0)
    assert min_jerk(1.0) == (1.0, 0.0)
    s, ds = min_jerk(0.5)
    assert s == pytest.approx(0.5) and ds == pytest.approx(1.875)  # peak speed 15/8
    taus = np.linspace(0, 1, 101)
    assert np.all(np.diff([min_jerk(t)[0] for t in taus]) >= 0)


def test_noiseless_channels_decode_to_the_plan():
    operator = ScriptedOperator(NOISELESS, seed=0)
    env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator.myo_config()).unwrapped
    env.reset(seed=0)
    operator.reset(env)
    interface = MyoArmbands(operator.myo_config())
    interface.reset(env.task.home_hand_poses)  # the plan starts there: nothing to engage
    for step in range(120):
        t = operator.t
        action = operator.act()
        hands, _ = operator.plan.at(t)
        states, faults = interface.decode(action)
        assert faults == ()
        for side, state in states.items():
            np.testing.assert_allclose(state.hand_pos, hands[side].pos, atol=1e-9)
            dot = abs(np.dot(state.hand_quat_wxyz, hands[side].quat_wxyz))
            assert dot == pytest.approx(1.0, abs=1e-9)
            if step > 40:  # after the envelope filter settles, s_a follows the co-contraction
                assert state.stiffness_index == pytest.approx(hands[side].cocontraction, abs=0.1)


def test_channels_lie_in_the_action_space():
    operator = ScriptedOperator(seed=3)
    env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator.myo_config())
    obs, _ = env.reset(seed=3)
    operator.reset(env.unwrapped)
    for _ in range(60):
        action = operator.act(obs)
        assert env.action_space.contains(action)
        obs, *_ = env.step(action)


def test_population_varies_and_is_reproducible():
    a = sample_population(6, np.random.default_rng(0))
    b = sample_population(6, np.random.default_rng(0))
    assert a == b
    assert len({p.anthropometry.upper_arm_m for p in a}) == 6
    assert len({p.armband_rotation for p in a}) > 1


def test_params_validation():
    with pytest.raises(ValueError, match="grasp_cocontraction"):
        replace(OperatorParams(), grasp_cocontraction=1.5)
    with pytest.raises(ValueError, match="full scale"):
        OperatorParams(mvc_envelope=0.6)


def test_default_operator_succeeds_in_45_of_50_seeded_episodes():
    results = run_scripted("bimanual_gym/BoxPickPlace-v0", range(50))
    successes = sum(r.success for r in results)
    failures = {r.seed: r.failure for r in results if not r.success}
    print(
        f"\nBoxPickPlace, default simulated operator: {successes}/50 successes; "
        f"failures: {failures}"
    )
    assert successes >= 45


def test_done_waits_for_a_slow_subject_to_finish_the_plan():
    slow = OperatorParams(movement_time_scale=1.4, reaction_delay_s=0.3)
    operator = ScriptedOperator(slow, seed=0)
    env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator.myo_config()).unwrapped
    env.reset(seed=0)
    operator.reset(env)
    assert operator.execution_s == pytest.approx(operator.plan.duration_s * 1.4 + 0.3)
    steps = 0
    while not operator.done:
        operator.act()
        steps += 1
    assert steps * env.dt == pytest.approx(operator.execution_s, abs=env.dt)


def test_hands_separation_drifts_only_while_gripping():
    """The bimanual coordination error (human_model): along the axis joining the hands, only
    once the planned co-contraction rises to the grip; none with separation_sd_m = 0."""
    gaps = {}
    for sd in (0.0, 0.02):
        params = replace(NOISELESS, separation_sd_m=sd)
        operator = ScriptedOperator(params, seed=1)
        env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator.myo_config()).unwrapped
        env.reset(seed=1)
        operator.reset(env)
        interface = MyoArmbands(operator.myo_config())
        interface.reset(env.task.home_hand_poses)
        rows = []
        for _ in range(int(4.5 / operator.dt)):
            t = operator.t
            states, _ = interface.decode(operator.act())
            hands, _ = operator.plan.at(t)
            decoded = states["left"].hand_pos - states["right"].hand_pos
            planned = hands["left"].pos - hands["right"].pos
            grip = hands["left"].cocontraction >= params.grasp_cocontraction - 1e-9
            rows.append((grip, np.linalg.norm(decoded) - np.linalg.norm(planned)))
        gaps[sd] = rows
    free = [g for grip, g in gaps[0.02] if not grip]
    held = [g for grip, g in gaps[0.02] if grip]
    assert len(free) > 100 and len(held) > 10
    assert max(abs(g) for g in free[:100]) < 1e-9  # the approach: relaxed, the gap seen
    assert min(abs(g) for g in held) > 1e-4  # the squeeze held: the hands' separation drifts
    assert max(abs(g) for _, g in gaps[0.0]) < 1e-9
