"""Motion capture (BVH) → the Kinect v2 channels of 001's env (``ShelfBricks-v0``).

A BVH file holds a joint hierarchy (offsets, rotation channels) and its motion; forward
kinematics gives every joint's position per frame. :func:`kinect_recording` maps the BVH joints
named in ``joint_map`` (first name found per Kinect joint; the default covers the names of the
CMU / Motion Builder skeletons: ``LeftArm`` is the shoulder, ``LeftForeArm`` the elbow,
``LeftHand`` the wrist, ...) onto the 25 Kinect joints, places the performer in front of the
sensor, and returns a :class:`~bimanual_gym.inputs.recording.ChannelRecording` of the env's
action channels: joints the skeleton lacks are NaN and *not tracked* (the interface uses only
the hips and the left arm's shoulder, elbow, wrist, hand, hand tip and thumb), hands "unknown"
(gestures then come from the hand joints). Written as CSV it drives the env through
``bimanual-gym collect --source csv:FILE`` like any recording (docs/inputs.md).

Frames: the BVH world is y up with the performer facing +z (BVH's usual convention; ``yaw_rad``
turns a performer facing elsewhere), lengths in ``unit_m`` metres per BVH unit (0.01: cm). The
Kinect camera frame has x to the sensor's left, y up, z towards the performer, who faces the
sensor ``distance_m`` away with their root's first position on the sensor's axis.

Run as ``python -m bimanual_gym.inputs.bvh IN.bvh OUT.csv``.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bimanual_gym.inputs.recording import ChannelRecording, write_channels
from bimanual_gym.interface.kinect.skeleton import JOINTS, HandState, TrackingState, kinect_layout

# Kinect joint → BVH joint names, first found wins ("/end": the joint's End Site).
DEFAULT_JOINT_MAP: dict[str, tuple[str, ...]] = {
    "SpineBase": ("Hips",),
    "SpineMid": ("Spine", "Spine1"),
    "SpineShoulder": ("Spine2", "Spine1", "Chest"),
    "Neck": ("Neck",),
    "Head": ("Head",),
    "ShoulderLeft": ("LeftArm", "LeftShoulder"),
    "ElbowLeft": ("LeftForeArm",),
    "WristLeft": ("LeftHand",),
    "HandLeft": ("LeftHandMiddle1", "LeftFingerBase", "LeftHandIndex1", "LeftHand/end"),
    "HandTipLeft": (
        "LeftHandMiddle3/end",
        "LeftHandMiddle1/end",
        "LeftHandIndex1/end",
        "LeftHandIndex/end",
    ),
    "ThumbLeft": ("LeftHandThumb3/end", "LeftHandThumb1/end", "LThumb/end", "LThumb"),
    "ShoulderRight": ("RightArm", "RightShoulder"),
    "ElbowRight": ("RightForeArm",),
    "WristRight": ("RightHand",),
    "HandRight": ("RightHandMiddle1", "RightFingerBase", "RightHandIndex1", "RightHand/end"),
    "HandTipRight": (
        "RightHandMiddle3/end",
        "RightHandMiddle1/end",
        "RightHandIndex1/end",
        "RightHandIndex/end",
    ),
    "ThumbRight": ("RightHandThumb3/end", "RightHandThumb1/end", "RThumb/end", "RThumb"),
    "HipLeft": ("LeftUpLeg",),
    "KneeLeft": ("LeftLeg",),
    "AnkleLeft": ("LeftFoot",),
    "FootLeft": ("LeftToeBase", "LeftFoot/end"),
    "HipRight": ("RightUpLeg",),
    "KneeRight": ("RightLeg",),
    "AnkleRight": ("RightFoot",),
    "FootRight": ("RightToeBase", "RightFoot/end"),
}


@dataclass(frozen=True)
class BvhJoint:
    name: str
    parent: int  # -1: the root
    offset: np.ndarray  # (3,) in the parent's frame [BVH units]
    channels: tuple[str, ...]  # e.g. ("Xposition", ..., "Zrotation", "Xrotation", "Yrotation")


@dataclass(frozen=True)
class BvhMotion:
    joints: tuple[BvhJoint, ...]  # End Sites included, named "<parent>/end"
    frame_time_s: float
    frames: np.ndarray  # (T, channels)


def read_bvh(path: str | os.PathLike) -> BvhMotion:
    """Parse a BVH file (hierarchy and motion)."""
    tokens = Path(path).read_text().split()
    joints: list[BvhJoint] = []
    stack: list[int] = []
    i = 0

    def expect(word: str) -> None:
        nonlocal i
        if tokens[i] != word:
            raise ValueError(f"{path}: expected {word!r}, got {tokens[i]!r} (token {i})")
        i += 1

    expect("HIERARCHY")
    pending: str | None = None
    while tokens[i] != "MOTION":
        word = tokens[i]
        if word in ("ROOT", "JOINT"):
            pending = tokens[i + 1]
            i += 2
        elif word == "End":
            pending = f"{joints[stack[-1]].name}/end"
            i += 2
        elif word == "{":
            parent = stack[-1] if stack else -1
            i += 1
            expect("OFFSET")
            offset = np.array([float(t) for t in tokens[i : i + 3]])
            i += 3
            channels: tuple[str, ...] = ()
            if tokens[i] == "CHANNELS":
                n = int(tokens[i + 1])
                channels = tuple(tokens[i + 2 : i + 2 + n])
                i += 2 + n
            if pending is None:
                raise ValueError(f"{path}: a block without a joint name (token {i})")
            joints.append(BvhJoint(pending, parent, offset, channels))
            stack.append(len(joints) - 1)
            pending = None
        elif word == "}":
            stack.pop()
            i += 1
        else:
            raise ValueError(f"{path}: unexpected {word!r} in the hierarchy (token {i})")
    expect("MOTION")
    expect("Frames:")
    n_frames = int(tokens[i])
    i += 1
    expect("Frame")
    expect("Time:")
    frame_time = float(tokens[i])
    i += 1
    n_channels = sum(len(j.channels) for j in joints)
    values = np.array([float(t) for t in tokens[i : i + n_frames * n_channels]])
    if values.size != n_frames * n_channels:
        raise ValueError(f"{path}: {n_frames} frames of {n_channels} channels, got {values.size}")
    if not frame_time > 0.0:
        raise ValueError(f"{path}: Frame Time must be > 0, got {frame_time}")
    return BvhMotion(tuple(joints), frame_time, values.reshape(n_frames, n_channels))


def _axis_rotation(axis: str, angle_deg: np.ndarray) -> np.ndarray:
    """(T, 3, 3) rotations about x, y or z."""
    a = np.radians(angle_deg)
    c, s = np.cos(a), np.sin(a)
    one, zero = np.ones_like(a), np.zeros_like(a)
    rows = {
        "X": [[one, zero, zero], [zero, c, -s], [zero, s, c]],
        "Y": [[c, zero, s], [zero, one, zero], [-s, zero, c]],
        "Z": [[c, -s, zero], [s, c, zero], [zero, zero, one]],
    }[axis]
    return np.moveaxis(np.array(rows), (0, 1), (1, 2))


def joint_positions(motion: BvhMotion) -> dict[str, np.ndarray]:
    """Every joint's world position (T, 3) [BVH units]: rotations composed in each joint's
    channel order (BVH's intrinsic convention: the first listed is outermost)."""
    n = motion.frames.shape[0]
    rot: list[np.ndarray] = []
    pos: list[np.ndarray] = []
    column = 0
    out = {}
    for joint in motion.joints:
        local_r = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        local_p = np.broadcast_to(joint.offset, (n, 3)).copy()
        for ch in joint.channels:
            values = motion.frames[:, column]
            column += 1
            if ch.endswith("position"):  # added to the offset (zero for most roots)
                local_p[:, "XYZ".index(ch[0])] += values
            elif ch.endswith("rotation"):
                local_r = local_r @ _axis_rotation(ch[0], values)
            else:
                raise ValueError(f"unknown BVH channel {ch!r} of {joint.name}")
        if joint.parent < 0:
            r, p = local_r, local_p
        else:
            pr, pp = rot[joint.parent], pos[joint.parent]
            r = pr @ local_r
            p = pp + np.einsum("tij,tj->ti", pr, local_p)
        rot.append(r)
        pos.append(p)
        out[joint.name] = p
    return out


def kinect_recording(
    motion: BvhMotion,
    joint_map: Mapping[str, Sequence[str]] | None = None,
    *,
    unit_m: float = 0.01,
    distance_m: float = 2.0,
    sensor_height_m: float = 0.9,
    yaw_rad: float = 0.0,
) -> ChannelRecording:
    """The env's Kinect channels for the BVH motion (module docstring)."""
    if not (math.isfinite(unit_m) and unit_m > 0.0):
        raise ValueError(f"unit_m must be > 0, got {unit_m!r}")
    joint_map = DEFAULT_JOINT_MAP if joint_map is None else joint_map
    unknown = sorted(set(joint_map) - set(JOINTS))
    if unknown:
        raise KeyError(f"no Kinect joints {unknown}; Kinect joints: {JOINTS}")
    world = joint_positions(motion)
    root = world[motion.joints[0].name][0]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    yaw = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    # BVH (y up, facing +z) → camera (x to the sensor's left, y up, z towards the performer):
    # a half turn about y, then the performer placed distance_m along the sensor's axis.
    to_camera = np.diag([-1.0, 1.0, -1.0]) @ yaw
    offset = np.array([0.0, -sensor_height_m, distance_m])
    n = motion.frames.shape[0]
    layout = kinect_layout()
    values = np.full((n, layout.size), np.nan)
    track = layout.slice("kinect/tracking")
    tracking = np.full((n, len(JOINTS)), float(TrackingState.NOT_TRACKED))
    for k, name in enumerate(JOINTS):
        found = next((b for b in joint_map.get(name, ()) if b in world), None)
        if found is None:
            continue
        p = (world[found] - root * np.array([1.0, 0.0, 1.0])) * unit_m
        values[:, layout.slice(f"kinect/{name}")] = p @ to_camera.T + offset
        tracking[:, k] = float(TrackingState.TRACKED)
    values[:, track] = tracking
    values[:, layout.slice("kinect/hand_state/left")] = float(HandState.UNKNOWN)
    values[:, layout.slice("kinect/hand_state/right")] = float(HandState.UNKNOWN)
    return ChannelRecording(np.arange(n) * motion.frame_time_s, values, layout.names)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="BVH → a Kinect-channel CSV for ShelfBricks")
    parser.add_argument("bvh", type=Path)
    parser.add_argument("out", type=Path, help="the CSV (or NPZ) to write")
    parser.add_argument("--unit", type=float, default=0.01, help="metres per BVH unit")
    parser.add_argument("--distance", type=float, default=2.0, help="from the sensor [m]")
    parser.add_argument("--yaw", type=float, default=0.0, help="performer's heading [rad]")
    args = parser.parse_args(argv)
    recording = kinect_recording(
        read_bvh(args.bvh), unit_m=args.unit, distance_m=args.distance, yaw_rad=args.yaw
    )
    print(f"wrote {write_channels(args.out, recording)} ({len(recording.time)} frames)")


if __name__ == "__main__":
    main()
