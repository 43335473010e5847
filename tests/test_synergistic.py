"""The synergistic single-arm mode (000 §III-B, eq. 9-16) and the autonomy-wrapper mechanism."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from bimanual_gym.autonomy import IndependentDualArm, stiffness_matrix
from bimanual_gym.channels import ChannelLayout, scalar
from bimanual_gym.envs.box_pick_place import PALMS_FACING
from bimanual_gym.geometry import adjoint, quat_mul, quat_to_mat, rotvec_to_quat, skew
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_state import MyoArmState
from bimanual_gym.wrappers import AutonomyWrapper, SynergisticSingleArm
from bimanual_gym.wrappers.synergistic import (
    SYNERGISTIC,
    SynergisticConfig,
    SynergisticLayer,
    virtual_frame_stiffness,
)

DT = 0.02
HOME = {"left": np.array([0.35, 0.15, 0.30]), "right": np.array([0.35, -0.15, 0.30])}


def _operator(
    left_gesture=Gesture.REST,
    right_gesture=Gesture.REST,
    left_pos=None,
    right_pos=None,
    right_quat=None,
    s_a=0.4,
):
    return {
        "left": MyoArmState(
            HOME["left"] if left_pos is None else left_pos, PALMS_FACING["left"], s_a, left_gesture
        ),
        "right": MyoArmState(
            HOME["right"] if right_pos is None else right_pos,
            PALMS_FACING["right"] if right_quat is None else right_quat,
            s_a,
            right_gesture,
        ),
    }


def _step(layer, operator):
    return layer(operator, IndependentDualArm()(operator, {}))


def _switch_on(layer, **kwargs):
    _step(layer, _operator(left_gesture=Gesture.SPREAD, **kwargs))
    out = None
    for _ in range(round(layer.config.transfer_s / DT) + 2):
        out = _step(layer, _operator(**kwargs))
    return out


def test_mode_toggles_once_per_spread_without_chatter():
    layer = SynergisticLayer(None, DT)
    modes = []
    for gesture, steps in (
        (Gesture.REST, 5),
        (Gesture.SPREAD, 100),
        (Gesture.REST, 5),
        (Gesture.FIST, 10),
        (Gesture.SPREAD, 3),
        (Gesture.REST, 5),
    ):
        for _ in range(steps):
            _step(layer, _operator(left_gesture=gesture))
            modes.append(layer.mode)
    assert layer.switches == 2
    assert np.count_nonzero(np.diff(modes)) == 2  # on at the first spread, off at the second
    assert modes[-1] == 0


def test_l_o_starts_at_half_hand_distance_and_saturates():
    cfg = SynergisticConfig()
    layer = SynergisticLayer(cfg, DT)
    _switch_on(layer)
    assert layer.l_o == pytest.approx(0.15)  # |p_hL - p_hR| / 2, eq. 10
    before = layer.l_o
    _step(layer, _operator(right_gesture=Gesture.FIST))
    assert layer.l_o == pytest.approx(before - cfg.alpha_m_per_s * DT)  # eq. 13-14
    for _ in range(500):
        _step(layer, _operator(right_gesture=Gesture.FIST))
    assert layer.l_o == cfg.l_o_min_m
    _step(layer, _operator(right_gesture=Gesture.SPREAD))
    assert layer.l_o == pytest.approx(cfg.l_o_min_m + cfg.alpha_m_per_s * DT)  # no windup
    for _ in range(1000):
        _step(layer, _operator(right_gesture=Gesture.SPREAD))
    assert layer.l_o == cfg.l_o_max_m


def test_targets_follow_eq_11_12():
    layer = SynergisticLayer(None, DT)
    R_turn = rotvec_to_quat(np.array([0.0, 0.4, 0.0]))
    right_quat = quat_mul(R_turn, PALMS_FACING["right"])
    _switch_on(layer)
    moved = HOME["right"] + np.array([0.05, 0.02, 0.1])
    for _ in range(round(layer.config.transfer_s / DT) + 2):
        out = _step(layer, _operator(right_pos=moved, right_quat=right_quat))
    R_v = quat_to_mat(right_quat)
    p_v = moved + (HOME["left"] - HOME["right"]) / 2  # eq. 9-10: offset fixed at t_s in Ψ0
    np.testing.assert_allclose(out["right"].pos, p_v - layer.l_o * R_v[:, 2], atol=1e-12)
    np.testing.assert_allclose(out["left"].pos, p_v + layer.l_o * R_v[:, 2], atol=1e-12)
    np.testing.assert_allclose(
        quat_to_mat(out["left"].quat_wxyz), R_v @ np.diag([1.0, -1.0, -1.0]), atol=1e-12
    )  # R_x(π)
    assert np.linalg.norm(out["left"].pos - out["right"].pos) == pytest.approx(2 * layer.l_o)


def test_adjoint_stiffness_pure_translation_by_hand():
    k_l, k_w, l_o = 350.0, 35.0, 0.12
    K_v = np.diag([k_l] * 3 + [k_w] * 3)
    p = np.array([0.0, 0.0, -l_o])
    K = virtual_frame_stiffness(K_v, np.eye(3), p)
    S = skew(p)
    expected = np.block([[k_l * np.eye(3), k_l * S], [k_l * S.T, k_l * S.T @ S + k_w * np.eye(3)]])
    np.testing.assert_allclose(K, expected, atol=1e-12)
    # A rotation of the pad about x moves Ψ_v (l_o behind it along z) along y: coupling -k_l l_o.
    assert K[1, 3] == pytest.approx(-k_l * l_o)


@pytest.mark.parametrize("seed", range(5))
def test_adjoint_stiffness_is_symmetric_positive_definite(seed):
    rng = np.random.default_rng(seed)
    R = quat_to_mat(rotvec_to_quat(rng.normal(size=3)))
    K_v = np.diag([rng.uniform(100, 600)] * 3 + [rng.uniform(10, 60)] * 3)
    K = virtual_frame_stiffness(K_v, R, rng.normal(size=3) * 0.2)
    np.testing.assert_allclose(K, K.T, atol=1e-9)
    assert np.linalg.eigvalsh(K).min() > 0.0
    ad = adjoint(R, np.zeros(3))
    np.testing.assert_allclose(virtual_frame_stiffness(K_v, R, np.zeros(3)), ad.T @ K_v @ ad)


def test_switching_either_way_moves_no_target_more_than_1mm():
    layer = SynergisticLayer(None, DT)
    tilt = rotvec_to_quat(np.array([0.1, 0.0, 0.15]))  # palms not exactly facing
    right_quat = quat_mul(tilt, PALMS_FACING["right"])
    prev = _step(layer, _operator(right_quat=right_quat))
    out = _step(layer, _operator(left_gesture=Gesture.SPREAD, right_quat=right_quat))
    for side in out:
        assert np.linalg.norm(out[side].pos - prev[side].pos) <= 1e-3
    for _ in range(40):
        prev = _step(layer, _operator(right_quat=right_quat))
    assert layer.mode == SYNERGISTIC
    far_left = HOME["left"] + np.array([-0.2, 0.2, -0.3])  # left hand rested elsewhere
    prev = _step(layer, _operator(left_pos=far_left, right_quat=right_quat))
    out = _step(
        layer, _operator(left_gesture=Gesture.SPREAD, left_pos=far_left, right_quat=right_quat)
    )
    assert layer.mode == 0
    for side in out:
        assert np.linalg.norm(out[side].pos - prev[side].pos) <= 1e-3
    for _ in range(40):
        out = _step(layer, _operator(left_pos=far_left, right_quat=right_quat))
    np.testing.assert_allclose(out["left"].pos, far_left, atol=1e-12)  # transfer completed


def test_wrapper_passes_check_env_and_shows_state():
    env = SynergisticSingleArm(gym.make("bimanual_gym/BoxPickPlace-v0"))
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (len(env.observation_names),)
    assert env.observation_names[-2:] == ("autonomy/synergistic/mode", "autonomy/synergistic/l_o")
    assert info["autonomy"]["synergistic_single_arm"]["mode"] == "independent"
    env.close()


def test_wrapper_passes_sb3_check_env():
    sb3_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env = SynergisticSingleArm(gym.make("bimanual_gym/BoxPickPlace-v0"))
    with pytest.warns(UserWarning):
        sb3_checker.check_env(env, warn=True)


class _Echo:
    """A stub layer: records what reaches it and passes it on unchanged."""

    name = "echo"

    def __init__(self):
        self.seen = []
        self.observation_layout = ChannelLayout([scalar("autonomy/echo/calls")])

    def reset(self):
        self.seen.clear()

    def __call__(self, operator, targets):
        self.seen.append(targets)
        return targets

    def observation(self):
        return np.array([float(len(self.seen))])

    def info(self):
        return {"calls": len(self.seen)}


def test_wrappers_stack_in_order_and_appear_in_spec():
    echo = _Echo()
    env = AutonomyWrapper(SynergisticSingleArm(gym.make("bimanual_gym/BoxPickPlace-v0")), echo)
    layers = [layer.name for layer in env.unwrapped.autonomy]
    assert layers == ["independent_dual_arm", "synergistic_single_arm", "echo"]
    names = [w.name for w in env.spec.additional_wrappers]
    assert "SynergisticSingleArm" in names and "AutonomyWrapper" in names
    obs, _ = env.reset(seed=0)
    obs, *_, info = env.step(env.unwrapped.home_action())
    assert obs[-1] == 1.0 and env.observation_names[-1] == "autonomy/echo/calls"
    assert set(info["autonomy"]) == {"synergistic_single_arm", "echo"}
    # The stub sees the synergistic layer's output, which is what the arms receive.
    assert echo.seen[-1] is not None
    np.testing.assert_array_equal(echo.seen[-1]["left"].pos, env.unwrapped.arm_targets["left"].pos)


def _real_subject_session(with_other_motions: bool):
    """A real-looking subject (tests/real_myo.py: raw int8 200 Hz EMG, rest offsets, armband
    rotated by 3 pods) calibrated as docs/inputs.md says, then holding the home pose relaxed
    while the left wrist flexes for 2 s, then spreading the left fingers."""
    from real_myo import (
        RealSubject,
        gesture_session,
        motion_recording,
        rest_recording,
        stiffening_trial,
    )

    from bimanual_gym.envs import make_box_pick_place
    from bimanual_gym.interface.myo_armbands import ArmCalibration, MyoConfig

    subject = RealSubject(3, rotation=3)
    forearm, labels = gesture_session(subject)
    others = [motion_recording(subject, m) for m in ("wrist_flexion", "wrist_extension")]
    cal = ArmCalibration.from_recordings(
        stiffening_trial(subject),
        forearm,
        labels,
        rest_upper_arm_emg=rest_recording(subject),
        other_motions=others if with_other_motions else (),
    )
    env = SynergisticSingleArm(make_box_pick_place(operator=MyoConfig(left=cal, right=cal)))
    env.reset(seed=0)
    u = env.unwrapped
    home = u.home_action()
    relaxed_upper = rest_recording(subject, 3.0, trial=1)[::4]  # 200 Hz -> 50 Hz
    left = np.vstack(
        [
            motion_recording(subject, "wrist_flexion", 2.0, trial=1)[::4],
            motion_recording(subject, "spread", 1.0, trial=1)[::4],
        ]
    )
    right = motion_recording(subject, "rest", 3.0, trial=1)[::4]
    stiffness, switches = [], []
    for k in range(left.shape[0]):
        action = home.copy()
        for side in ("left", "right"):
            action[u.interface.layout.slice(f"{side}/upper_arm_emg")] = relaxed_upper[k]
        action[u.interface.layout.slice("left/forearm_emg")] = left[k]
        action[u.interface.layout.slice("right/forearm_emg")] = right[k]
        env.step(action)
        stiffness.append(stiffness_matrix(u.arm_targets["right"])[0, 0])
        switches.append(env.layer.switches)
    return np.array(stiffness), np.array(switches)


def test_a_real_subjects_wrist_flexion_does_not_switch_the_mode():
    """Issue 12: calibrated with other motions, 2 s of wrist flexion switch nothing and the
    finger spread after it switches once; the relaxed arm commands k_min (rest floor)."""
    stiffness, switches = _real_subject_session(with_other_motions=True)
    flexion = slice(0, 100)
    assert switches[flexion].max() == 0
    assert switches[-1] == 1
    assert np.median(stiffness) == pytest.approx(100.0)
    _, plain = _real_subject_session(with_other_motions=False)
    assert plain[flexion].max() >= 1  # 000's relay: the flexion reads as a spread
