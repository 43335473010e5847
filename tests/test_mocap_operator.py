"""002's simulated operator: it completes CapRemoval through the suit's channels, with 002
§IV's order of triggers, and never commands with both hands open."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401
from bimanual_gym.demos.scripted import run_episode, run_scripted
from bimanual_gym.policies.mocap_operator import MocapOperator, MocapOperatorParams

ENV_ID = "bimanual_gym/CapRemoval-v0"


def test_one_episode_follows_002s_sequence():
    env = gym.make(ENV_ID)
    operator = MocapOperator(MocapOperatorParams(seed=0))
    result = run_episode(env, operator, seed=0)
    m = result.metrics
    assert result.success, result.failure
    assert m["commands_while_hands_open"] == 0.0
    # Left: linear, yaw, arm (then a re-take after the gripper), sideways; right: walk, turn,
    # arm. One gripper toggle per hand.
    assert m["left_engagements"] >= 4 and m["right_engagements"] >= 3
    assert m["left_gripper_toggles"] == 1 and m["right_gripper_toggles"] == 1
    assert all(m[f"duration_{p}_s"] > 0 for p in ("approach_pick", "carry", "approach_cap"))
    # The operator turned towards the Aliengo before driving it (002 eq. 2 in the loop).
    assert operator.heading == pytest.approx(operator._turn_to) and operator.heading > 0.3
    assert 0.0 < m["pincher_ee_error_rms_m"] < 0.05 and 0.0 < m["a1_velocity_error_rms"] < 0.1


def test_parameters_are_validated():
    with pytest.raises(ValueError, match="reaction_s"):
        MocapOperatorParams(reaction_s=(0.3, 0.1))
    with pytest.raises(ValueError, match="hand_speed"):
        MocapOperatorParams(hand_speed_m_s=0.0)
    assert MocapOperatorParams().turn_rad[1] < math.pi / 2


def test_default_operator_succeeds_in_40_of_50_seeded_episodes():
    results = run_scripted(ENV_ID, range(50), strategy_name="triggers")
    successes = sum(r.success for r in results)
    failures = {r.seed: r.failure or "time" for r in results if not r.success}
    print(
        f"\nCapRemoval, default simulated operator: {successes}/50 successes; failures: {failures}"
    )
    assert successes >= 40
    assert all(r.metrics["commands_while_hands_open"] == 0.0 for r in results)


def test_references_change_only_while_their_trigger_is_held():
    from bimanual_gym.studies.cap_removal_002 import PANELS, run_traces

    traces = run_traces(seed=1)
    assert bool(traces["success"])
    for p in PANELS:
        ref, active = traces[f"{p.title}/reference"], traces[f"{p.title}/active"]
        changed = np.flatnonzero(np.diff(ref) != 0) + 1
        changed = changed[np.isfinite(ref[changed]) & np.isfinite(ref[changed - 1])]
        assert active[changed].all(), p.title  # 002 §IV, Fig. 5-10
        assert active.any(), p.title
