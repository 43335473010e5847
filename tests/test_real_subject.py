"""Issue 12 end to end: a real-looking subject's raw recordings, calibrated as docs/inputs.md
says, through RecordingSource and drive into BoxPickPlace."""

from __future__ import annotations

import math

import numpy as np
from real_myo import (
    RealSubject,
    gesture_session,
    motion_recording,
    rest_recording,
    stiffening_trial,
)

from bimanual_gym.channels import SIDES
from bimanual_gym.envs import make_box_pick_place
from bimanual_gym.geometry import axis_angle_to_quat, quat_conj, quat_mul, rotvec_to_quat
from bimanual_gym.inputs import ChannelRecording, RecordingSource, drive
from bimanual_gym.interface.arm_kinematics import arm_segments_from_hand, calibrate_mounting
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.interface.myo_armbands import ArmCalibration, MyoConfig

SEGMENTS = ("upper_arm", "forearm", "hand")


def _true_mounting(seed: int):
    """Each armband turned on its segment, each IMU frame with its own heading."""
    rng = np.random.default_rng(seed)
    mounts = {s: rotvec_to_quat(rng.uniform(-1.5, 1.5, 3)) for s in SEGMENTS}
    headings = {s: float(rng.uniform(-math.pi, math.pi)) for s in SEGMENTS}

    def reading(segment_quat, s):  # what the armband on segment s reads
        heading = axis_angle_to_quat([0.0, 0.0, 1.0], headings[s])
        return quat_mul(quat_conj(heading), quat_mul(segment_quat, mounts[s]))

    return reading


def test_real_subject_recording_drives_box_pick_place():
    """The recording starts with the hands 15 cm above home, relaxed: the arms engage from
    home without a jump, the relaxed arms command k_min, no gesture is read, and the decoded
    hands end where the subject's are."""
    subject = RealSubject(9, rotation=2)
    env = make_box_pick_place()
    home = env.task.home_hand_poses
    anthropometry = env.interface.config.anthropometry
    readings = {side: _true_mounting(10 + k) for k, side in enumerate(SIDES)}

    # The calibration of docs/inputs.md: two IMU reference poses, then 000's EMG trials and
    # the two extensions (relaxed upper arm, other forearm motions).
    forward = {"upper_arm": np.array([1.0, 0, 0, 0]), "forearm": np.array([1.0, 0, 0, 0])}
    forward["hand"] = np.array([0.0, 1.0, 0, 0])
    down = {s: quat_mul(axis_angle_to_quat([0, 1, 0], np.pi / 2), q) for s, q in forward.items()}
    forearm, labels = gesture_session(subject)
    others = [motion_recording(subject, m) for m in ("wrist_flexion", "wrist_extension")]
    arms = {}
    for side in SIDES:
        read = readings[side]
        arms[side] = ArmCalibration.from_recordings(
            stiffening_trial(subject),
            forearm,
            labels,
            mounting=calibrate_mounting(
                {s: read(q, s) for s, q in forward.items()},
                forward,
                ({s: read(q, s) for s, q in down.items()}, down),
            ),
            rest_upper_arm_emg=rest_recording(subject),
            other_motions=others,
        )
    env = make_box_pick_place(operator=MyoConfig(**arms))

    # The session: 3 s, IMU at 50 Hz, raw int8 EMG at 200 Hz, one table.
    names = env.action_names
    n = 600
    time = np.arange(n) / 200.0
    values = np.full((n, len(names)), np.nan)
    column = {name: i for i, name in enumerate(names)}
    held = {side: (pos + np.array([0.0, 0.0, 0.15]), q) for side, (pos, q) in home.items()}
    for side in SIDES:
        shoulder = anthropometry.shoulder_pos(side)
        segments = arm_segments_from_hand(*held[side], shoulder, anthropometry, side)
        for s, q in zip(SEGMENTS, segments, strict=True):
            for a, v in zip("wxyz", readings[side](q, s), strict=True):
                values[::4, column[f"{side}/{s}_imu/{a}"]] = v
        upper = subject.raw(np.tile(subject.upper_arm_level(0.0), (n, 1)), 1, trial=50)
        fore = subject.raw(np.tile(subject.forearm_level("rest"), (n, 1)), 0, trial=51)
        for i in range(8):
            values[:, column[f"{side}/upper_arm_emg/{i}"]] = upper[:, i]
            values[:, column[f"{side}/forearm_emg/{i}"]] = fore[:, i]
    source = RecordingSource(ChannelRecording(time, values, names), raw_emg=True)

    first_targets = {}

    class Watch:  # the references of the first step, then pass-through
        name = "watch"

        def reset(self) -> None:
            first_targets.clear()

        def __call__(self, operator, targets):
            if not first_targets:
                first_targets.update({s: t.pos.copy() for s, t in targets.items()})
            return dict(targets)

    env.install_autonomy(Watch())
    result = drive(env, source)
    assert not result.sensor_faults
    u = env.unwrapped
    for side in SIDES:
        # engaged: the first reference a short step from home, not the 15 cm jump
        assert np.linalg.norm(first_targets[side] - home[side][0]) < 0.25 * u.dt
        state = u.operator_state[side]
        np.testing.assert_allclose(state.hand_pos, held[side][0], atol=1e-6)
        assert state.gesture == Gesture.REST
        assert u.arm_targets[side].stiffness[0] < 110.0  # k_min = 100 N/m at rest
