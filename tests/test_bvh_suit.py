"""Perception Neuron BVH → 002's suit channels (inputs/bvh.py): a skeleton with Axis Neuron's
bone names, offsets and channel order, posed by hand (open hand, fist, thumb folded, wrist
rolled, operator turned), its channels checked against the pose; then BVH files driving
CapRemoval-v0 and ShelfBricks-v0 through ``bimanual-gym collect --source bvh:FILE``."""

from __future__ import annotations

import math

import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.inputs.bvh import (
    MissingBonesError,
    bvh_recording,
    joint_positions,
    read_bvh,
    suit_recording,
)
from bimanual_gym.interface.mocap_gloves import local_hand, mocap_layout, spine_yaw
from bimanual_gym.interface.mocap_triggers import TriggerThresholds, fingers_closed, thumb_up

CAP, SHELF = "bimanual_gym/CapRemoval-v0", "bimanual_gym/ShelfBricks-v0"
# Axis Neuron's finger bones (cm): the metacarpal (InHand) offset from the hand, the knuckle's
# offset from it, then the three phalanges' lengths (the last to the End Site).
FINGER_BONES = {
    "Index": ((3.5, 0.552, 2.148), (5.664, -0.099, 1.085), (3.93, 2.228, 1.96)),
    "Middle": ((3.672, 0.562, 0.822), (5.618, -0.091, 0.341), (4.288, 2.688, 2.144)),
    "Ring": ((3.654, 0.584, -0.14), (5.032, -0.024, -0.52), (3.737, 2.593, 2.016)),
    "Pinky": ((3.432, 0.51, -1.305), (4.496, -0.024, -1.184), (2.993, 1.891, 1.786)),
}
FIST_DEG = (80.0, 90.0, 60.0)  # each finger's three joints flexed
THUMB_FOLD_DEG = (50.0, 30.0)  # Thumb2, Thumb3 flexed: 80° between the end and base links


def skeleton(drop: tuple[str, ...] = ()) -> list[tuple[str, str | None, tuple[float, ...]]]:
    """(bone, parent, offset) of Axis Neuron's skeleton (the legs as far as the knees), in
    BVH order; ``drop`` leaves bones (and what hangs from them) out."""
    bones: list[tuple[str, str | None, tuple[float, ...]]] = [("Hips", None, (0, 105.85, 0))]
    for side, sx in (("Right", -1.0), ("Left", 1.0)):
        bones += [
            (f"{side}UpLeg", "Hips", (11.5 * sx, -1.85, 0)),
            (f"{side}Leg", f"{side}UpLeg", (0, -48, 0)),
        ]
    bones += [("Spine", "Hips", (0, 16.654, 0)), ("Spine1", "Spine", (0, 11.312, 0))]
    bones += [("Spine2", "Spine1", (0, 11.78, 0)), ("Spine3", "Spine2", (0, 11.312, 0))]
    bones += [("Neck", "Spine3", (0, 12.091, 0)), ("Head", "Neck", (0, 9, 0))]
    for side, sx in (("Right", -1.0), ("Left", 1.0)):
        bones += [
            (f"{side}Shoulder", "Spine3", (3.5 * sx, 8.061, 0)),
            (f"{side}Arm", f"{side}Shoulder", (14 * sx, 0, 0)),
            (f"{side}ForeArm", f"{side}Arm", (29 * sx, 0, 0)),
            (f"{side}Hand", f"{side}ForeArm", (28 * sx, 0, 0)),
            (f"{side}HandThumb1", f"{side}Hand", (2.702 * sx, 0.206, 3.388)),
            (f"{side}HandThumb2", f"{side}HandThumb1", (3.998 * sx, 0, 0)),
            (f"{side}HandThumb3", f"{side}HandThumb2", (2.778 * sx, 0, 0)),
        ]
        for finger, (inhand, knuckle, (l2, l3, _)) in FINGER_BONES.items():
            name = f"{side}Hand{finger}"
            bones += [
                (f"{side}InHand{finger}", f"{side}Hand", (inhand[0] * sx, *inhand[1:])),
                (f"{name}1", f"{side}InHand{finger}", (knuckle[0] * sx, *knuckle[1:])),
                (f"{name}2", f"{name}1", (l2 * sx, 0, 0)),
                (f"{name}3", f"{name}2", (l3 * sx, 0, 0)),
            ]
    kept: list[tuple[str, str | None, tuple[float, ...]]] = []
    for bone in bones:
        if bone[0] not in drop and (bone[1] is None or bone[1] in {b[0] for b in kept}):
            kept.append(bone)
    return kept


def end_site(bone: str) -> tuple[float, ...] | None:
    side = "Left" if bone.startswith("Left") else "Right"
    sx = 1.0 if side == "Left" else -1.0
    for finger, (_, _, (_, _, tip)) in FINGER_BONES.items():
        if bone == f"{side}Hand{finger}3":
            return (tip * sx, 0, 0)
    ends = {f"{side}HandThumb3": (2.382 * sx, 0, 0), "Head": (0, 18, 0), f"{side}Leg": (0, -48, 0)}
    return ends.get(bone)


def write_bvh(path, frames: list[dict], drop: tuple[str, ...] = ()) -> list[str]:
    """A BVH of Axis Neuron's layout (root: 6 channels, X Y Z position then Y X Z rotation;
    every other bone Y X Z rotation); ``frames``: per frame, bone → (Y, X, Z) degrees, and
    ``"root"`` → the hips' position (cm). Returns the bones in channel order."""
    bones = skeleton(drop)
    children: dict[str | None, list] = {}
    for bone in bones:
        children.setdefault(bone[1], []).append(bone)
    lines, order = ["HIERARCHY"], []

    def block(bone, depth: int) -> None:
        name, parent, offset = bone
        order.append(name)
        pad = "  " * depth
        lines.append(f"{pad}{'ROOT' if parent is None else 'JOINT'} {name}")
        lines.append(f"{pad}{{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:g}' for v in offset)}")
        rotation = "Yrotation Xrotation Zrotation"
        if parent is None:
            lines.append(f"{pad}  CHANNELS 6 Xposition Yposition Zposition {rotation}")
        else:
            lines.append(f"{pad}  CHANNELS 3 {rotation}")
        for child in children.get(name, []):
            block(child, depth + 1)
        site = end_site(name)
        if site is not None and not children.get(name):
            lines.extend(
                [
                    f"{pad}  End Site",
                    f"{pad}  {{",
                    f"{pad}    OFFSET {' '.join(f'{v:g}' for v in site)}",
                    f"{pad}  }}",
                ]
            )
        lines.append(f"{pad}}}")

    block(bones[0], 0)
    lines += ["MOTION", f"Frames: {len(frames)}", "Frame Time: 0.0166667"]
    for frame in frames:
        row = list(frame.get("root", (0.0, 105.85, 0.0)))
        for name in order:
            row += list(frame.get(name, (0.0, 0.0, 0.0)))
        lines.append(" ".join(f"{v:.10g}" for v in row))
    path.write_text("\n".join(lines) + "\n")
    return order


def fist(side: str, thumb_folded: bool = True) -> dict:
    """A fist: every finger joint flexed towards the palm (palm down: about −z for the left
    hand, whose fingers point along +x; about +z for the right), the thumb folded or straight."""
    sign = -1.0 if side == "Left" else 1.0
    pose = {
        f"{side}Hand{finger}{j + 1}": (0.0, 0.0, sign * FIST_DEG[j])
        for finger in FINGER_BONES
        for j in range(3)
    }
    if thumb_folded:
        pose[f"{side}HandThumb2"] = (0.0, 0.0, sign * THUMB_FOLD_DEG[0])
        pose[f"{side}HandThumb3"] = (0.0, 0.0, sign * THUMB_FOLD_DEG[1])
    return pose


def expected_distance_m(finger: str, flexion_deg: tuple[float, float, float]) -> float:
    """The tip's distance to the hand's centre link (the middle finger's metacarpal bone) by
    plane geometry: the metacarpals' and the knuckle's offsets, then the phalanges at the
    accumulated flexion angles (all about the palm's normal)."""
    inhand, knuckle, lengths = FINGER_BONES[finger]
    base = np.subtract(inhand, FINGER_BONES["Middle"][0]) + knuckle
    angles = np.radians(np.cumsum(flexion_deg))
    along = base[0] + sum(length * math.cos(a) for length, a in zip(lengths, angles, strict=True))
    down = base[1] - sum(length * math.sin(a) for length, a in zip(lengths, angles, strict=True))
    return 0.01 * math.hypot(along, down, base[2])


def channels(recording, frame: int, group: str) -> np.ndarray:
    return recording.values[frame, mocap_layout().slice(group)]


def test_a_posed_perception_neuron_skeleton_gives_the_suits_channels(tmp_path):
    turned = {"root": (0.0, 105.85, 0.0), "Hips": (90.0, 0.0, 0.0)}  # turned 90° to the left
    wrist = {"LeftArm": (-90.0, 0.0, 0.0)}  # the left arm held forward
    frames = [
        {},  # 0: Axis Neuron's T-pose: hands open, thumbs straight
        fist("Left") | fist("Right"),  # 1: both fists, thumbs folded
        fist("Left", thumb_folded=False),  # 2: a left thumbs-up
        wrist | {"LeftHand": (0.0, 30.0, 0.0)},  # 3: the left hand rolled 30° on its forearm
        wrist | {"LeftHand": (0.0, 0.0, -20.0)},  # 4: ... flexed 20° palm-wards
        turned,  # 5
    ]
    write_bvh(tmp_path / "pn.bvh", frames)
    rec = suit_recording(read_bvh(tmp_path / "pn.bvh"))
    assert rec.names == mocap_layout().names and np.isfinite(rec.values).all()
    assert rec.time[1] == pytest.approx(1 / 60, rel=1e-5)
    # Units and axes: the hips 1.0585 m up (the root's position channels set its translation,
    # not added to its OFFSET); the left hand to the operator's left (+y), at shoulder height.
    p = joint_positions(read_bvh(tmp_path / "pn.bvh"))
    np.testing.assert_allclose(p["Hips"][0], [0.0, 105.85, 0.0])
    left = channels(rec, 0, "left/hand_pos")
    np.testing.assert_allclose(left, [0.0, 0.035 + 0.14 + 0.29 + 0.28, 1.0585 + 0.51058 + 0.08061])
    np.testing.assert_allclose(channels(rec, 0, "right/hand_pos"), left * [1, -1, 1])
    # Open hands and fists: each tip where plane geometry puts it; the default thresholds read
    # the fist closed and the open hand open.
    for hand in ("left", "right"):
        open_m = channels(rec, 0, f"{hand}/finger_distance")
        fist_m = channels(rec, 1, f"{hand}/finger_distance")
        for i, finger in enumerate(FINGER_BONES):
            assert open_m[i] == pytest.approx(expected_distance_m(finger, (0, 0, 0)), abs=1e-12)
            assert fist_m[i] == pytest.approx(expected_distance_m(finger, FIST_DEG), abs=1e-12)
        closed = fingers_closed(fist_m, np.zeros(4, bool), TriggerThresholds())
        assert closed.all() and not fingers_closed(open_m, closed, TriggerThresholds()).any()
    # The thumb: straight 0; folded 80° into the palm, a pitch of −80° in both hands.
    for hand in ("left", "right"):
        np.testing.assert_allclose(channels(rec, 0, f"{hand}/thumb_euler"), 0.0, atol=1e-12)
        np.testing.assert_allclose(
            channels(rec, 1, f"{hand}/thumb_euler"), [0.0, -math.radians(80.0), 0.0], atol=1e-12
        )
    np.testing.assert_allclose(channels(rec, 2, "left/thumb_euler"), 0.0, atol=1e-12)
    thresholds = TriggerThresholds(thumb_rad=(-math.pi, -0.7, -math.pi))  # a calibrated user's
    assert thumb_up(channels(rec, 2, "left/thumb_euler"), False, thresholds)
    assert not thumb_up(channels(rec, 1, "left/thumb_euler"), False, thresholds)
    # The hand relative to the forearm: rest is identity; a roll about the forearm is roll, a
    # palm-ward flexion a positive pitch, whatever the upper arm does.
    from bimanual_gym.geometry import quat_wxyz_to_rpy

    np.testing.assert_allclose(channels(rec, 0, "left/hand_quat"), [1, 0, 0, 0], atol=1e-12)
    rpy = quat_wxyz_to_rpy(channels(rec, 3, "left/hand_quat"))
    np.testing.assert_allclose(rpy, [math.radians(30.0), 0.0, 0.0], atol=1e-12)
    rpy = quat_wxyz_to_rpy(channels(rec, 4, "left/hand_quat"))
    np.testing.assert_allclose(rpy, [0.0, math.radians(20.0), 0.0], atol=1e-12)
    # The operator turned 90° left: the spine's heading is +90°, and in the operator's own
    # frame (002 eq. 2) the hands are where they were.
    assert spine_yaw(channels(rec, 0, "spine/quat")) == pytest.approx(0.0, abs=1e-12)
    yaw = spine_yaw(channels(rec, 5, "spine/quat"))
    assert yaw == pytest.approx(math.pi / 2)
    for hand in ("left", "right"):
        np.testing.assert_allclose(
            local_hand(channels(rec, 5, f"{hand}/hand_pos"), yaw),
            channels(rec, 0, f"{hand}/hand_pos"),
            atol=1e-12,
        )


def test_missing_bones_and_frames_are_nan_and_named(tmp_path):
    frames = [{}, {}, {}]
    path = tmp_path / "no_thumb.bvh"
    order = write_bvh(path, frames, drop=("LeftHandThumb3", "RightHandPinky1"))
    text = path.read_text().splitlines()
    row = text[-2].split()
    row[3 + 3 * order.index("Spine") + 1] = "nan"  # frame 1: one of the Spine's rotations lost
    text[-2] = " ".join(row)
    path.write_text("\n".join(text) + "\n")
    motion = read_bvh(path)
    rec = suit_recording(motion)
    assert np.isnan(channels(rec, 0, "left/thumb_euler")).all()
    assert np.isnan(channels(rec, 0, "right/finger_distance")[3])  # the pinky
    assert np.isfinite(channels(rec, 0, "right/finger_distance")[:3]).all()
    assert (
        np.isnan(channels(rec, 1, "spine/quat")).all()
        and np.isnan(channels(rec, 1, "left/hand_pos")).all()
        and np.isnan(channels(rec, 1, "right/thumb_euler")).all()  # not (0, π/2, NaN)
        and np.isnan(channels(rec, 1, "left/thumb_euler")).all()  # (no left thumb bone)
    )
    assert np.isfinite(channels(rec, 2, "spine/quat")).all()
    with pytest.raises(MissingBonesError) as err:
        bvh_recording(motion, mocap_layout().names)
    message = str(err.value)
    assert "left/thumb_end (LeftHandThumb3)" in message
    assert "right/tip/pinky (RightHandPinky3/end or RightHandPinky1/end)" in message
    assert message.count(" (") == 2  # nothing else


def _take(tmp_path, thumb_folded_after: int = 120, drop: tuple[str, ...] = ()):
    """2.5 s at 60 Hz: hands open (0.5 s), then a left fist with the thumb folded while the
    operator walks 12 cm forward (their hand with them), then the thumb straightened (frame
    ``thumb_folded_after`` on) without moving. The right hand stays open."""
    frames = []
    for k in range(150):
        forward_cm = 12.0 * min(max(k - 30, 0), 90) / 90
        frame: dict = {"root": (0.0, 105.85, forward_cm)}
        if k >= 30:
            frame |= fist("Left", thumb_folded=k < thumb_folded_after)
        frames.append(frame)
    path = tmp_path / "take.bvh"
    write_bvh(path, frames, drop)
    return path


def _column(env_id: str, name: str) -> int:
    import gymnasium as gym

    return list(gym.make(env_id).unwrapped.observation_names).index(name)


def test_a_bvh_drives_cap_removal_through_collect_and_replays(tmp_path, capsys):
    from bimanual_gym.cli import main
    from bimanual_gym.demos.recording import episode_paths, load_episode, replay

    out = tmp_path / "session"
    command = ["collect", "--env", CAP, "--source", f"bvh:{_take(tmp_path)}", "--out", str(out)]
    assert main([*command, "--episodes", "1"]) == 0
    episode = load_episode(episode_paths(out)[0])
    assert episode.steps == 150 and not episode["sensor_faults"].any()
    obs = episode["observation"][1:]  # after each step
    mode = obs[:, _column(CAP, "operator/left/mode")]
    assert (mode[:29] == 0).all() and (mode[40:] == 1).all()  # linear base (thumb folded)
    x = obs[:, _column(CAP, "a1/pose/x")]
    assert x[-1] - x[29] > 0.05  # the A1 walked forward with the hand
    assert (obs[:, _column(CAP, "operator/right/mode")] == 0).all()
    recorded, replayed = replay(out, 0)
    for key in ("qpos", "qvel", "observation"):
        np.testing.assert_array_equal(recorded[key], replayed[key])


def test_calibrated_thresholds_read_a_bvh_thumbs_up(tmp_path):
    """The default thumb threshold (pitch >= 0.6 rad) never reads a real thumb straight as a
    thumbs-up; thresholds calibrated from the take's own cued frames do (arm mode)."""
    from bimanual_gym.cli import main
    from bimanual_gym.demos.recording import episode_paths, load_episode
    from bimanual_gym.demos.serialize import save_env_kwargs
    from bimanual_gym.interface.mocap_gloves import MocapConfig
    from bimanual_gym.interface.mocap_triggers import calibrate

    path = _take(tmp_path, thumb_folded_after=90)
    rec = suit_recording(read_bvh(path))
    left = {
        g: rec.values[:, mocap_layout().slice(f"left/{g}")]
        for g in ("finger_distance", "thumb_euler")
    }
    thresholds = calibrate(
        left["finger_distance"][:30],
        left["finger_distance"][35:90],
        left["thumb_euler"][35:90],
        left["thumb_euler"][95:],
    )
    kwargs = save_env_kwargs(
        tmp_path / "subject.json",
        operator=MocapConfig(thresholds={"left": thresholds, "right": thresholds}),
    )
    modes = {}
    for name, extra in (("default", []), ("calibrated", ["--env-kwargs", str(kwargs)])):
        out = tmp_path / name
        argv = ["collect", "--env", CAP, "--source", f"bvh:{path}", "--out", str(out), *extra]
        assert main([*argv, "--episodes", "1"]) == 0
        obs = load_episode(episode_paths(out)[0])["observation"][1:]
        modes[name] = obs[:, _column(CAP, "operator/left/mode")]
    assert (modes["default"][95:] == 1).all()  # still the base
    assert (modes["calibrated"][40:89] == 1).all() and (modes["calibrated"][95:] == 3).all()


def test_a_perception_neuron_bvh_drives_shelf_bricks_through_collect(tmp_path):
    from bimanual_gym.cli import main
    from bimanual_gym.demos.recording import episode_paths, load_episode, replay

    bent = {"LeftForeArm": (-90.0, 0.0, 0.0)}  # the forearm forward: every arm plane exists
    path = tmp_path / "arm.bvh"
    write_bvh(path, [bent] * 30)  # 0.5 s at 60 Hz: 15 Kinect frames
    out = tmp_path / "shelf"
    assert main(["collect", "--env", SHELF, "--source", f"bvh:{path}", "--out", str(out)]) == 0
    episode = load_episode(episode_paths(out)[0])
    assert episode.steps == 15 and not episode["sensor_faults"].any()
    recorded, replayed = replay(out, 0)
    np.testing.assert_array_equal(recorded["observation"], replayed["observation"])


def test_the_kinect_performer_is_placed_by_the_first_finite_root_frame(tmp_path):
    from bimanual_gym.inputs.bvh import kinect_recording

    bent = {"LeftForeArm": (-90.0, 0.0, 0.0), "root": (4.0, 105.85, 7.0)}
    write_bvh(tmp_path / "lost.bvh", [{"root": (math.nan,) * 3}] + [bent] * 3)
    write_bvh(tmp_path / "kept.bvh", [bent] * 3)
    lost = kinect_recording(read_bvh(tmp_path / "lost.bvh")).values
    kept = kinect_recording(read_bvh(tmp_path / "kept.bvh")).values
    np.testing.assert_array_equal(lost[1:], kept)  # frame 0 lost, the others placed alike
    assert np.isfinite(kept).sum() > 50 and np.isnan(lost[0, :3]).all()
    write_bvh(tmp_path / "none.bvh", [{"root": (math.nan,) * 3}] * 2)
    with pytest.raises(ValueError, match="root"):
        kinect_recording(read_bvh(tmp_path / "none.bvh"))


def test_a_bvh_lacking_the_envs_bones_or_converter_is_a_one_line_error(tmp_path, capsys):
    from bimanual_gym.cli import main

    def error(argv) -> str:
        assert main(argv) == 1
        err = capsys.readouterr().err.strip()
        assert err.startswith("bimanual-gym: error: ") and "\n" not in err
        return err

    no_thumb = _take(tmp_path, drop=("LeftHandThumb3",))
    out = tmp_path / "s"
    err = error(["collect", "--env", CAP, "--source", f"bvh:{no_thumb}", "--out", str(out)])
    assert f"--source bvh:{no_thumb}" in err and "left/thumb_end (LeftHandThumb3)" in err
    write_bvh(tmp_path / "no_elbow.bvh", [{}], drop=("LeftForeArm",))
    argv = ["collect", "--env", SHELF, "--source", f"bvh:{tmp_path / 'no_elbow.bvh'}"]
    err = error([*argv, "--out", str(out)])
    assert "ElbowLeft (LeftForeArm)" in err and "WristLeft (LeftHand)" in err
    err = error(["collect", "--source", f"bvh:{no_thumb}", "--out", str(out)])
    assert "no BVH converter for bimanual_gym/BoxPickPlace-v0" in err
    assert f"envs with one: {CAP}, {SHELF}" in err
    assert not out.exists()


def test_the_converter_command_writes_the_suits_channels(tmp_path):
    from bimanual_gym.inputs.bvh import main
    from bimanual_gym.inputs.recording import read_channels

    path = _take(tmp_path)
    main([str(path), str(tmp_path / "suit.csv"), "--env", CAP])
    written = read_channels(tmp_path / "suit.csv", mocap_layout().names)
    expected = suit_recording(read_bvh(path))
    np.testing.assert_array_equal(written.values, expected.values)
    np.testing.assert_array_equal(written.time, expected.time)
    # The id as the help writes it, without the prefix; the unit named as collect's.
    main([str(path), str(tmp_path / "mm.csv"), "--env", "CapRemoval-v0", "--bvh-unit", "0.001"])
    written = read_channels(tmp_path / "mm.csv", mocap_layout().names)
    np.testing.assert_array_equal(
        written.values, suit_recording(read_bvh(path), unit_m=0.001).values
    )


@pytest.mark.parametrize(
    ("env", "drop", "expected"),
    [
        ("Nope-v0", (), "unknown env 'Nope-v0'; available: "),
        ("BoxPickPlace-v0", (), "no BVH converter writes these channels"),
        ("CapRemoval-v0", ("LeftHandThumb3",), "left/thumb_end (LeftHandThumb3)"),
    ],
)
def test_the_converter_commands_errors_are_one_line(tmp_path, capsys, env, drop, expected):
    from bimanual_gym.inputs.bvh import main

    path = _take(tmp_path, drop=drop)
    with pytest.raises(SystemExit) as exit_:
        main([str(path), str(tmp_path / "out.csv"), "--env", env])
    assert exit_.value.code == 2
    usage, err = capsys.readouterr().err.strip().splitlines()  # argparse's usage, one error
    assert usage.startswith("usage: ") and ": error: " in err
    assert expected in err and not (tmp_path / "out.csv").exists()
