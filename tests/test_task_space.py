"""The task-space action: commanded pose → operator channels → decoded operator state equals
the command, for every interface family (armbands, Falcon, Omni); controls; bad input."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym
from bimanual_gym.geometry import quat_mul, rotvec_to_quat
from bimanual_gym.interface.arm_kinematics import ImuMounting
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.haptic_devices import FalconMode
from bimanual_gym.interface.myo_armbands import ArmCalibration, MyoConfig
from bimanual_gym.interface.operator_command import ArmCommand, Control
from bimanual_gym.policies import ScriptedOperator
from bimanual_gym.wrappers import TaskSpaceAction


def _qdist(a: np.ndarray, b: np.ndarray) -> float:
    """Distance of two unit quaternions up to sign (acos-free: exact near zero)."""
    return float(min(np.linalg.norm(a - b), np.linalg.norm(a + b)))


def _close(got: ArmCommand, meant: ArmCommand, tol: float = 1e-9) -> None:
    assert np.linalg.norm(got.pos - meant.pos) < tol
    assert _qdist(got.quat_wxyz, meant.quat_wxyz) < tol


@pytest.mark.parametrize("calibrated", [False, True])
def test_armbands_round_trip_pose_stiffness_and_gesture(calibrated):
    operator = None
    if calibrated:  # a simulated subject's calibration, and IMUs mounted askew
        config = ScriptedOperator(seed=3).myo_config()
        mounting = ImuMounting(
            forearm_mount_quat_wxyz=tuple(rotvec_to_quat([0.3, -0.2, 0.5])),
            world_align_quat_wxyz=tuple(rotvec_to_quat([0.0, 0.0, 0.4])),
            hand_heading_rad=0.7,
        )
        right = ArmCalibration(config.right.a_max, config.right.gestures, mounting)
        operator = MyoConfig(config.anthropometry, config.left, right)
    env = gym.make("bimanual_gym/BoxPickPlace-v0", operator=operator).unwrapped
    env.reset(seed=0)
    home = env.interface.operator_command(env)
    for k, (gesture, s_a) in enumerate(
        [(Gesture.REST, 0.0), (Gesture.FIST, 0.4), (Gesture.SPREAD, 1.0), (Gesture.REST, 0.7)]
    ):
        commands = {
            side: ArmCommand(
                home[side].pos + np.array([0.03, -0.02, 0.04]) * k,
                rotvec_to_quat([0.1 * k, -0.05 * k, 0.15 * k]),
                {"stiffness": s_a, "gesture": float(gesture)},
            )
            for side in env.sides
        }
        commands = {
            s: ArmCommand(c.pos, _mul(c.quat_wxyz, home[s].quat_wxyz), c.controls)
            for s, c in commands.items()
        }
        _, _, _, _, info = env.step(env.interface.channels_for(env, commands))
        assert info["sensor_faults"] == ()
        decoded = env.interface.operator_command(env)
        for side in env.sides:
            _close(decoded[side], commands[side], 1e-9)
            state = env.operator_state[side]
            assert state.gesture is gesture
            assert state.stiffness_index == pytest.approx(s_a, abs=1e-12)


def _mul(a, b):
    return quat_mul(np.asarray(a), np.asarray(b))


def test_imu_mounting_sensor_quat_inverts_segment_quat():
    rng = np.random.default_rng(1)
    mounting = ImuMounting(
        upper_arm_mount_quat_wxyz=tuple(rotvec_to_quat(rng.normal(size=3))),
        world_align_quat_wxyz=tuple(rotvec_to_quat(rng.normal(size=3))),
        upper_arm_heading_rad=1.1,
    )
    for _ in range(10):
        q = rotvec_to_quat(rng.normal(size=3))
        back = mounting.segment_quat(mounting.sensor_quat(q, "upper_arm"), "upper_arm")
        assert _qdist(back, q) < 1e-12


def test_falcon_round_trip_in_each_mode_and_clutch():
    env = gym.make("bimanual_gym/WhiteboardPose-v0").unwrapped
    env.reset(seed=0)
    hd = env.interface

    def step(pos, quat, mode, deadman=1.0):
        now = hd.operator_command(env)
        commands = {
            "left": ArmCommand(pos, quat, {"deadman": deadman, "mode": float(mode), "gripper": 0}),
            "right": ArmCommand(
                now["right"].pos, now["right"].quat_wxyz, {"deadman": 0, "gripper": 0}
            ),
        }
        channels = hd.channels_for(env, commands)
        env.step(channels)
        return channels, hd.operator_command(env)["left"]

    start = hd.operator_command(env)["left"]
    _, got = step(start.pos, start.quat_wxyz, FalconMode.POSITION)  # press: anchors, no motion
    assert got.controls["deadman"] == 1.0
    for _ in range(5):  # position mode: the position follows, the orientation is held
        meant = got.pos + np.array([0.01, -0.005, 0.008])
        held = got.quat_wxyz
        _, got = step(meant, rotvec_to_quat([0.0, 0.0, 0.1]), FalconMode.POSITION)
        assert np.linalg.norm(got.pos - meant) < 1e-12
        assert _qdist(got.quat_wxyz, held) < 1e-12
    _, got = step(got.pos, got.quat_wxyz, FalconMode.ORIENTATION)  # switch: anchors
    assert got.controls["mode"] == 1.0
    for _ in range(4):  # orientation mode: the orientation follows, the position is held
        meant = _mul(rotvec_to_quat([0.0, 0.0, 0.04]), got.quat_wxyz)
        held = got.pos
        _, got = step(got.pos + 0.05, meant, FalconMode.ORIENTATION)
        assert _qdist(got.quat_wxyz, meant) < 1e-9
        assert np.linalg.norm(got.pos - held) < 1e-12
    # Beyond the handle's workspace: the operator clutches (releases), then presses again.
    channels, got = step(got.pos, _mul(rotvec_to_quat([0, 0, 2.5]), got.quat_wxyz), 1)
    assert channels[3] == 0.0 and got.controls["deadman"] == 0.0
    np.testing.assert_array_equal(channels[:3], 0.0)


def test_omni_round_trip_through_the_ik():
    env = gym.make("bimanual_gym/WhiteboardWipe-v0").unwrapped
    env.reset(seed=0)
    hd = env.interface
    start = hd.operator_command(env)
    for k in range(1, 15):
        meant = ArmCommand(
            start["right"].pos + 0.004 * k * np.array([1.0, -0.5, 0.3]),
            _mul(rotvec_to_quat([0.01 * k, 0.0, -0.02 * k]), start["right"].quat_wxyz),
            {"deadman": 1.0, "gripper": float(k % 2)},
        )
        left = ArmCommand(
            start["left"].pos, start["left"].quat_wxyz, {"deadman": 0, "mode": 0, "gripper": 0}
        )
        _, _, _, _, info = env.step(hd.channels_for(env, {"left": left, "right": meant}))
        assert info["sensor_faults"] == ()
        got = hd.operator_command(env)["right"]
        _close(got, meant, 1e-6)
        assert got.controls == meant.controls


@pytest.mark.parametrize(
    "env_id", ["bimanual_gym/BoxPickPlace-v0", "bimanual_gym/WhiteboardWipe-v0"]
)
def test_wrapper_action_is_what_the_operator_state_decodes(env_id):
    """Normalised action → meant commands → channels → the decoded state equals the command."""
    env = TaskSpaceAction(gym.make(env_id))
    u = env.unwrapped
    env.reset(seed=0)
    assert len(env.action_names) == env.action_space.shape[0]
    assert env.action_space.dtype == np.float32
    rng = np.random.default_rng(0)
    compared = 0
    for k in range(20):
        a = (0.4 * np.sin(0.2 * k + np.arange(env.action_space.shape[0]))).astype(np.float32)
        a[[i for i, n in enumerate(env.action_names) if n.endswith("deadman")]] = 1.0
        a += rng.uniform(-0.05, 0.05, a.shape).astype(np.float32)
        meant = env.commands(a)
        env.step(a)
        got = u.interface.operator_command(u)
        # The armbands' bumpless engage blends the first motion from home (a few samples);
        # from then on the decoded state is the command.
        engaging = getattr(u.interface, "engaging", {})
        for side in ("right",) if "Whiteboard" in env_id else u.sides:  # left: the Falcon
            if engaging.get(side, False):
                assert k < 10, "the engage blend should be over within 0.2 s"
                continue
            _close(got[side], meant[side], 1e-6)
            assert got[side].controls == pytest.approx(meant[side].controls, abs=1e-12)
            compared += 1
    assert compared >= 15


def test_wrapper_validates_and_names_bad_input():
    env = TaskSpaceAction(gym.make("bimanual_gym/BoxPickPlace-v0"))
    env.reset(seed=0)
    a = np.zeros(env.action_space.shape, dtype=np.float32)
    a[2] = np.nan
    with pytest.raises(ValueError, match="left/ee_displacement/z"):
        env.step(a)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3))
    with pytest.raises(ValueError, match="max_step_m"):
        TaskSpaceAction(gym.make("bimanual_gym/BoxPickPlace-v0"), max_step_m=0.0)
    # Out of [-1, 1] is clipped: 5 moves as far as 1.
    far = env.commands(np.full(env.action_space.shape, 5.0, dtype=np.float32))
    one = env.commands(np.ones(env.action_space.shape, dtype=np.float32))
    np.testing.assert_array_equal(far["left"].pos, one["left"].pos)


def test_controls_map_the_unit_interval():
    stiffness = Control("stiffness")
    assert stiffness.from_unit(-1.0) == 0.0 and stiffness.from_unit(1.0) == 1.0
    assert stiffness.from_unit(stiffness.to_unit(0.3)) == pytest.approx(0.3)
    gesture = Control("gesture", levels=3)
    assert [gesture.from_unit(u) for u in (-1.0, -0.5, 0.0, 0.5, 1.0)] == [0, 0, 1, 2, 2]
    assert all(gesture.from_unit(gesture.to_unit(v)) == v for v in (0, 1, 2))
    button = Control("deadman", levels=2)
    assert button.from_unit(-1e-6) == 0 and button.from_unit(0.0) == 1
    for bad in ({"name": "a/b"}, {"name": "x", "levels": 1}, {"name": "x", "low": 1, "high": 0}):
        with pytest.raises(ValueError):
            Control(**bad)


def test_every_family_declares_its_controls():
    for env_id in bimanual_gym.env_ids():
        u = gym.make(env_id).unwrapped
        for side in u.sides:
            names = [c.name for c in u.interface.task_controls(side)]
            assert names, env_id
        with pytest.raises(ValueError, match="side"):
            u.interface.task_controls("middle")


def test_unit_action_inverts_commands_within_one_step():
    env = TaskSpaceAction(gym.make("bimanual_gym/BoxPickPlace-v0"))
    env.reset(seed=0)
    a = np.linspace(-0.9, 0.9, env.action_space.shape[0]).astype(np.float32)
    a[[env.action_names.index(f"{s}/gesture") for s in ("left", "right")]] = 0.0  # fist bin
    meant = env.commands(a)
    back = env.unit_action(meant)
    again = env.commands(back)
    for side in ("left", "right"):
        _close(again[side], meant[side], 1e-6)
        assert again[side].controls == pytest.approx(meant[side].controls)
