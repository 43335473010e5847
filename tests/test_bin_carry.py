"""BinCarry-v0 (envs/bin_carry.py) and its interface (interface/chest_imu.py): the task's success
and failure readings and metrics on hand-made states, the chest IMU's torso posture on
hand-computed cases and its bad-input rule, the EMG-to-spring mapping, the nullspace kernel of
Justin's two arms on its torso, and the simulated operator's success rate (printed)."""

from __future__ import annotations

import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.control.impedance import null_dimension
from bimanual_gym.control.two_arm_compliance import COUPLING_KEY
from bimanual_gym.envs.bin_carry import (
    BIN_HEIGHT_M,
    BIN_MASS_KG,
    BIN_RADIUS_M,
    BIN_REST_Z,
    BIN_WALL_FRACTION,
    bin_inertia,
)
from bimanual_gym.interface.chest_imu import (
    ArmbandsAndChestImu,
    JustinTeleimpedance,
    SpringRanges,
    torso_posture,
)
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_state import MyoArmState
from bimanual_gym.policies.bin_operator import BinCarryOperator

ENV_ID = "bimanual_gym/BinCarry-v0"


def _quat(axis, angle) -> np.ndarray:
    q = np.empty(4)
    mujoco.mju_axisAngle2Quat(q, np.asarray(axis, float), angle)
    return q


def _env():
    env = gym.make(ENV_ID).unwrapped
    env.reset(seed=0)
    return env


def _set_bin(env, pos, quat=(1.0, 0.0, 0.0, 0.0)) -> None:
    data = env.data
    data.qpos[env.task._qpos] = [*pos, *quat]
    data.qvel[env.task._qvel] = 0.0
    mujoco.mj_forward(env.model, data)


def test_bin_inertia_is_a_thin_wall_and_bottom():
    m_w, m_b = BIN_MASS_KG * BIN_WALL_FRACTION, BIN_MASS_KG * (1 - BIN_WALL_FRACTION)
    r, h = BIN_RADIUS_M, BIN_HEIGHT_M
    across, _, axial = bin_inertia()
    assert axial == pytest.approx(m_w * r**2 + 0.5 * m_b * r**2)
    assert across == pytest.approx(m_w * (r**2 / 2 + h**2 / 12) + m_b * (r**2 / 4 + h**2 / 4))


def test_tipping_the_bin_fails_as_tipped():
    env = _env()
    _set_bin(env, (0.45, -0.15, BIN_REST_Z + 0.05), _quat([1, 0, 0], math.radians(50)))
    outcome = env.task.evaluate(env.model, env.data)
    assert outcome.failure == "tipped" and not outcome.success
    assert env.task.metrics()["max_tilt_deg"] == pytest.approx(50.0)


def test_a_lifted_bin_on_the_table_outside_the_target_unheld_is_dropped():
    env = _env()
    _set_bin(env, (0.45, -0.15, BIN_REST_Z + 0.10))  # lifted
    assert env.task.evaluate(env.model, env.data).failure is None
    _set_bin(env, (0.45, -0.05, BIN_REST_Z - 0.0005))  # back on the table, not in the target
    outcome = env.task.evaluate(env.model, env.data)
    assert outcome.failure == "dropped"
    assert env.task.metrics()["dropped"] == 1.0


def test_set_down_upright_in_the_target_and_released_is_success():
    env = _env()
    target = env.task.target_pos
    _set_bin(env, (*target[:2], BIN_REST_Z + 0.10))
    env.task.evaluate(env.model, env.data)
    _set_bin(env, (target[0] + 0.03, target[1], BIN_REST_Z - 0.0005), _quat([0, 1, 0], 0.1))
    outcome = env.task.evaluate(env.model, env.data)
    assert outcome.success and outcome.failure is None
    assert outcome.reward_terms["success"] > 0
    metrics = env.task.metrics()
    assert metrics["success"] == 1.0
    assert metrics["duration_s"] == pytest.approx(env.data.time)
    # Not in the target (7 cm off, radius 6 cm): no success.
    env = _env()
    _set_bin(env, (*target[:2], BIN_REST_Z + 0.10))
    env.task.evaluate(env.model, env.data)
    _set_bin(env, (target[0] + 0.07, target[1], BIN_REST_Z - 0.0005))
    assert not env.task.evaluate(env.model, env.data).success


@pytest.mark.parametrize(
    ("axis", "angle", "expected"),
    [
        ([0, 0, 1], math.radians(30), [math.radians(30), 0.0, 0.0]),  # turn: roll
        ([0, 1, 0], math.radians(20), [0.0, math.radians(20), 0.0]),  # lean forward: pitch 1
        ([0, 1, 0], -math.radians(20), [0.0, -math.radians(20), math.radians(20)]),  # back
        ([0, 1, 0], math.radians(120), [0.0, math.radians(90), 0.0]),  # clipped at 90°
    ],
)
def test_chest_orientation_sets_the_torso_posture(axis, angle, expected):
    np.testing.assert_allclose(torso_posture(_quat(axis, angle)), expected, atol=1e-12)


def test_turned_and_leaning_chest():
    """Turned 40° and leaning 15° forward along the new heading: roll 40°, pitch 15°."""
    turned = _quat([0, 0, 1], math.radians(40))
    lean = _quat([0, 1, 0], math.radians(15))  # about the chest's own y
    q = np.empty(4)
    mujoco.mju_mulQuat(q, turned, lean)
    np.testing.assert_allclose(
        torso_posture(q), [math.radians(40), math.radians(15), 0.0], atol=1e-12
    )


def test_chest_dropouts_hold_the_last_valid_reading_and_are_reported():
    interface = ArmbandsAndChestImu()
    lean = _quat([0, 1, 0], 0.2)
    hands = {
        "left": (np.array([0.4, 0.22, 0.8]), np.array([1.0, 0.0, 0.0, 0.0])),
        "right": (np.array([0.4, -0.22, 0.8]), np.array([1.0, 0.0, 0.0, 0.0])),
    }
    action = interface.action_for(hands)
    action[-4:] = lean
    state, faults = interface.decode(action)
    assert faults == ()
    np.testing.assert_allclose(state["chest"].torso_q_rad, [0.0, 0.2, 0.0], atol=1e-12)
    for bad in ([np.nan, 0, 0, 0], [0.1, 0.0, 0.0, 0.0], [np.inf, 1, 0, 0]):
        action[-4:] = bad
        state, faults = interface.decode(action)
        assert faults == tuple(f"chest_imu/{c}" for c in "wxyz")
        np.testing.assert_allclose(state["chest"].torso_q_rad, [0.0, 0.2, 0.0], atol=1e-12)
    action[-4:] = 1.2 * lean  # a scaled quaternion is normalised, not a dropout
    assert interface.decode(action)[1] == ()


def _arm(s: float, y: float) -> MyoArmState:
    return MyoArmState(np.array([0.45, y, 0.6]), np.array([1.0, 0, 0, 0]), s, Gesture.REST)


def test_stiffness_indices_set_the_springs_within_their_ranges():
    ranges = SpringRanges()
    layer = JustinTeleimpedance(ranges)
    chest = ArmbandsAndChestImu().decode(
        ArmbandsAndChestImu().action_for(
            {
                "left": (np.array([0.4, 0.22, 0.8]), np.array([1.0, 0, 0, 0])),
                "right": (np.array([0.4, -0.22, 0.8]), np.array([1.0, 0, 0, 0])),
            }
        )
    )[0]["chest"]
    refs = layer({"left": _arm(1.0, 0.1), "right": _arm(0.25, -0.1), "chest": chest}, {})
    k_left, k_right = refs["left"].stiffness, refs["right"].stiffness
    # Identity desired frames: K is diag(k_h, k_h, k_v, k_r, k_r, k_r).
    np.testing.assert_allclose(np.diag(k_left), [400, 400, 1000, 50, 50, 50])
    np.testing.assert_allclose(np.diag(k_right), [175, 175, 475, 23.75, 23.75, 23.75])
    # The coupling spring from the weaker arm's index: 100 + 600 * 0.25 = 250 N/m, horizontal.
    coupling = refs[COUPLING_KEY]
    np.testing.assert_allclose(coupling.stiffness, [250, 250, 0, 0, 0, 0], atol=1e-9)
    np.testing.assert_allclose(coupling.offset[:3], [0.0, -0.2, 0.0])
    np.testing.assert_allclose(refs["torso"].q_rad, 0.0, atol=1e-12)


def test_justins_posture_kernel_is_five():
    env = _env()
    parts = env.robot_parts
    assert [p.name for p in parts] == ["torso", "left", "right"]
    assert null_dimension(parts, parts[1]) == 5
    assert env.controller.inner.null[0].shape == (5, 17)


def test_the_simulated_operator_carries_the_bin_in_45_of_50_episodes():
    wins = []
    for seed in range(50):
        operator = BinCarryOperator(seed=seed)
        env = gym.make(ENV_ID, operator=operator.myo_config())
        obs, info = env.reset(seed=seed)
        operator.reset(env.unwrapped)
        terminated = truncated = False
        while not (terminated or truncated):
            obs, _, terminated, truncated, info = env.step(operator.act(obs))
        wins.append(bool(info["is_success"]))
        env.close()
    print(f"BinCarry-v0, simulated operator: {sum(wins)}/50 seeded successes")
    assert sum(wins) >= 45


def test_flexible_joints_carry_the_bin_too():
    """004 eq. 1-2 (robot=JustinConfig(flexible=True)): the same operator, seed 0, succeeds;
    the peak torques are the motors'."""
    from bimanual_gym.robots.justin import JustinConfig

    operator = BinCarryOperator(seed=0)
    env = gym.make(ENV_ID, operator=operator.myo_config(), robot=JustinConfig(flexible=True))
    obs, info = env.reset(seed=0)
    operator.reset(env.unwrapped)
    terminated = truncated = False
    while not (terminated or truncated):
        obs, _, terminated, truncated, info = env.step(operator.act(obs))
    assert info["is_success"] and not info.get("diverged", False)
    assert info["metrics"]["peak_arm_torque_nm"] > 1.0
