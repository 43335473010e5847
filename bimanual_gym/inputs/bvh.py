"""Motion capture (BVH) → the channels of the env it drives: the Kinect v2 skeleton of 001's
``ShelfBricks-v0`` or the Perception Neuron suit of 002's ``CapRemoval-v0``.

A BVH file holds a joint hierarchy (offsets, rotation channels) and its motion; forward
kinematics (:func:`joint_transforms`) gives every joint's world rotation and position per frame.
A position channel is the joint's translation in its parent's frame on that axis: it replaces
the OFFSET's component, which is its rest value, as Blender's importer reads it (a root with a
zero OFFSET, the usual case, reads the same either way; Axis Neuron's export "with
displacement" gives every bone position channels beside non-zero OFFSETs). End Sites are
joints named ``<parent>/end`` with their parent's rotation.

* :func:`kinect_recording` maps the BVH joints named in ``joint_map`` (first name found per
  Kinect joint; the default covers the CMU / Motion Builder and Perception Neuron names:
  ``LeftArm`` is the shoulder, ``LeftForeArm`` the elbow, ``LeftHand`` the wrist, ...) onto the
  25 Kinect joints and places the performer in front of the sensor: joints the skeleton lacks
  are NaN and *not tracked* (the interface uses the hips and the left arm's shoulder, elbow,
  wrist, hand, hand tip and thumb), hands "unknown" (gestures then come from the hand joints).
  Frames: the BVH world is y up with the performer facing +z (``yaw_rad`` turns a performer
  facing elsewhere); the Kinect camera frame has x to the sensor's left, y up, z towards the
  performer, who faces the sensor ``distance_m`` away with their root's first position on the
  sensor's axis.
* :func:`suit_recording` gives 002's suit channels (``interface/mocap_gloves.py``) from a
  Perception Neuron skeleton (:data:`SUIT_BONES`): see its docstring for the frames.

:func:`bvh_recording` picks the converter whose channels are the env's action channels and
refuses a file lacking bones it needs (:class:`MissingBonesError`, naming them). Lengths are
``unit_m`` metres per BVH unit (0.01: Axis Neuron's and CMU's centimetres). A frame with
``nan`` in it gives NaN in the channels computed from it: the env's dropout handling takes it.
``bimanual-gym collect --source bvh:FILE`` drives an env from a BVH file directly; ``python -m
bimanual_gym.inputs.bvh IN.bvh OUT.csv [--env ENV]`` writes the channels as a recording.
"""

from __future__ import annotations

import argparse
import math
import os
from collections.abc import Callable, Container, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from bimanual_gym.geometry import mat_to_quat, quat_wxyz_to_rpy
from bimanual_gym.inputs.recording import ChannelRecording, write_channels
from bimanual_gym.interface.kinect.interface import GEOMETRY_JOINTS, HAND_JOINTS
from bimanual_gym.interface.kinect.skeleton import JOINTS, HandState, TrackingState, kinect_layout
from bimanual_gym.interface.mocap_gloves import HANDS, mocap_layout
from bimanual_gym.interface.mocap_triggers import FINGERS

# Kinect joint → BVH joint names, first found wins ("/end": the joint's End Site).
DEFAULT_JOINT_MAP: dict[str, tuple[str, ...]] = {
    "SpineBase": ("Hips",),
    "SpineMid": ("Spine", "Spine1"),
    "SpineShoulder": ("Spine3", "Spine2", "Spine1", "Chest"),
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


def joint_transforms(motion: BvhMotion) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Every joint's world rotation (T, 3, 3) and position (T, 3) [BVH units], End Sites
    included (their parent's rotation). Rotations are composed in each joint's channel order
    (BVH's intrinsic convention: the first listed is outermost); a position channel sets the
    joint's translation on its axis (module docstring)."""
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
            if ch.endswith("position"):
                local_p[:, "XYZ".index(ch[0])] = values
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
        out[joint.name] = (r, p)
    return out


def joint_positions(motion: BvhMotion) -> dict[str, np.ndarray]:
    """Every joint's world position (T, 3) [BVH units] (:func:`joint_transforms`)."""
    return {name: p for name, (_, p) in joint_transforms(motion).items()}


def _first(names: Sequence[str], world: Container[str]) -> str | None:
    """The first of ``names`` that ``world`` has."""
    return next((b for b in names if b in world), None)


def _missing(
    roles: Sequence[str], bones: Mapping[str, Sequence[str]], motion: BvhMotion
) -> list[str]:
    """The roles none of whose candidate bones the motion has, each with its candidates."""
    have = {j.name for j in motion.joints}
    return [
        f"{role} ({' or '.join(bones.get(role, ())) or 'no bone named'})"
        for role in roles
        if _first(bones.get(role, ()), have) is None
    ]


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
    # The performer is placed by the root's first finite position (a lost first frame must not
    # make every frame NaN).
    roots = world[motion.joints[0].name]
    finite = np.flatnonzero(np.isfinite(roots).all(axis=1))
    if finite.size == 0:
        raise ValueError(f"no frame gives the root's ({motion.joints[0].name}) position")
    root = roots[finite[0]]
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
        found = _first(joint_map.get(name, ()), world)
        if found is None:
            continue
        p = (world[found] - root * np.array([1.0, 0.0, 1.0])) * unit_m
        values[:, layout.slice(f"kinect/{name}")] = p @ to_camera.T + offset
        tracking[:, k] = float(TrackingState.TRACKED)
    values[:, track] = tracking
    values[:, layout.slice("kinect/hand_state/left")] = float(HandState.UNKNOWN)
    values[:, layout.slice("kinect/hand_state/right")] = float(HandState.UNKNOWN)
    return ChannelRecording(np.arange(n) * motion.frame_time_s, values, layout.names)


def _suit_bones() -> dict[str, tuple[str, ...]]:
    bones: dict[str, tuple[str, ...]] = {}
    for hand in HANDS:
        side = hand.capitalize()
        bones[f"{hand}/forearm"] = (f"{side}ForeArm",)
        bones[f"{hand}/hand"] = (f"{side}Hand",)
        bones[f"{hand}/centre"] = (f"{side}InHandMiddle", f"{side}HandMiddle1")
        for finger in FINGERS:
            name = f"{side}Hand{finger.capitalize()}"
            bones[f"{hand}/tip/{finger}"] = (f"{name}3/end", f"{name}1/end")
        bones[f"{hand}/thumb_base"] = (f"{side}HandThumb1",)
        bones[f"{hand}/thumb_end"] = (f"{side}HandThumb3",)
    bones["spine"] = ("Spine2", "Spine1", "Spine")
    return bones


# The suit's links → BVH bone names (Perception Neuron / Axis Neuron), first found wins.
SUIT_BONES: dict[str, tuple[str, ...]] = _suit_bones()

# BVH (x the performer's left, y up, z forward) → the env's world (x forward, y left, z up).
BVH_TO_WORLD = np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
# Per hand, a link's frame in its BVH frame (columns): x along the limb towards the finger tips
# (±x of the T-pose), z out of the back of the hand (up, palms down), y = z × x. An arm held
# forward, palm down, then has the world's axes, as the suit's operator at rest
# (interface/mocap_gloves.py: roll about the forearm, pitch about its left).
_LINK_FRAME = {
    "left": np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]]),
    "right": np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]]),
}
# The thumb's frame: the link frame turned half a turn about its x axis, so that extending the
# thumb is the positive direction (eq. 4 reads the thumbs-up as w >= s: the extended thumb must
# have the larger angles, and folding the thumb into the palm turns its end link the other way).
_THUMB_FRAME = {hand: f @ np.diag([1.0, -1.0, -1.0]) for hand, f in _LINK_FRAME.items()}


def _quats(rot: np.ndarray) -> np.ndarray:
    """(T, 4) wxyz of (T, 3, 3) rotations; NaN where a rotation is not finite."""
    out = np.full((len(rot), 4), np.nan)
    for k in np.flatnonzero(np.isfinite(rot).all(axis=(1, 2))):
        out[k] = mat_to_quat(rot[k])
    return out


def suit_recording(
    motion: BvhMotion,
    bones: Mapping[str, Sequence[str]] | None = None,
    *,
    unit_m: float = 0.01,
) -> ChannelRecording:
    """002's suit channels (``CapRemoval-v0``'s action) of a Perception Neuron BVH motion.

    ``bones`` (default :data:`SUIT_BONES`) names, per link the channels come from, its BVH
    bone candidates (first found wins). The BVH's rest pose is Axis Neuron's T-pose: palms
    down, fingers and thumbs straight along ±x, the performer facing +z, y up. Per hand:

    * ``hand_pos``: the ``Hand`` bone (the wrist) in the world, ``unit_m`` metres per unit,
      turned from BVH's y up, facing +z to the env's z up, facing +x (:data:`BVH_TO_WORLD`);
      the suit's origin is the BVH's;
    * ``hand_quat``: the hand's rotation relative to the ``ForeArm`` bone, both in the link
      frame of ``_LINK_FRAME`` (x along the forearm, z out of the back of the hand), so that
      roll turns the hand about the forearm;
    * ``finger_distance``: each finger's tip (the End Site of ``<Side>Hand<Finger>3``) to the
      hand's centre link, ``InHandMiddle`` (Perception Neuron's middle metacarpal, in the
      palm; ``HandMiddle1``, the middle knuckle, where a skeleton has no metacarpals);
    * ``thumb_euler``: roll, pitch, yaw (Z-Y-X, as ``geometry.quat_wxyz_to_rpy``) of
      ``HandThumb3`` (its end link) relative to ``HandThumb1`` (its base link), in the thumb
      frame of ``_THUMB_FRAME``: the straight thumb is 0, folding it into the palm is negative
      pitch. The default trigger thresholds (``TriggerThresholds``: pitch >= 0.6 rad) do not
      read this thumb; calibrate them from a cued recording (``mocap_triggers.calibrate``,
      docs/inputs.md);

    then ``spine/quat``: the ``Spine2`` bone's orientation in the world (its yaw is the
    operator's heading, 002 eq. 2). Channels whose bones the skeleton lacks, and frames with
    ``nan`` in them, are NaN: the gloves' dropout handling (a hand lost: its triggers
    released; a spine lost: the last heading held).
    """
    if not (math.isfinite(unit_m) and unit_m > 0.0):
        raise ValueError(f"unit_m must be > 0, got {unit_m!r}")
    bones = SUIT_BONES if bones is None else bones
    world = joint_transforms(motion)
    layout = mocap_layout()
    n = motion.frames.shape[0]
    values = np.full((n, layout.size), np.nan)

    def bone(role: str) -> tuple[np.ndarray, np.ndarray] | None:
        found = _first(bones.get(role, ()), world)
        return None if found is None else world[found]

    def put(group: str, columns: np.ndarray) -> None:
        values[:, layout.slice(group)] = columns

    for hand in HANDS:
        link, thumb = _LINK_FRAME[hand], _THUMB_FRAME[hand]
        wrist, forearm = bone(f"{hand}/hand"), bone(f"{hand}/forearm")
        if wrist is not None:
            put(f"{hand}/hand_pos", unit_m * wrist[1] @ BVH_TO_WORLD.T)
            if forearm is not None:
                relative = link.T @ np.swapaxes(forearm[0], 1, 2) @ wrist[0] @ link
                put(f"{hand}/hand_quat", _quats(relative))
        centre = bone(f"{hand}/centre")
        if centre is not None:
            start = layout.slice(f"{hand}/finger_distance").start
            for i, finger in enumerate(FINGERS):
                tip = bone(f"{hand}/tip/{finger}")
                if tip is not None:
                    values[:, start + i] = unit_m * np.linalg.norm(tip[1] - centre[1], axis=1)
        base, end = bone(f"{hand}/thumb_base"), bone(f"{hand}/thumb_end")
        if base is not None and end is not None:
            relative = thumb.T @ np.swapaxes(base[0], 1, 2) @ end[0] @ thumb
            put(f"{hand}/thumb_euler", np.array([quat_wxyz_to_rpy(q) for q in _quats(relative)]))
    spine = bone("spine")
    if spine is not None:
        put("spine/quat", _quats(BVH_TO_WORLD @ spine[0] @ BVH_TO_WORLD.T))
    return ChannelRecording(np.arange(n) * motion.frame_time_s, values, layout.names)


class MissingBonesError(ValueError):
    """A BVH skeleton lacks bones the env's channels are computed from (the message names
    them and the names looked for)."""


@dataclass(frozen=True)
class BvhConverter:
    """One target of BVH conversion: the channels it writes (an env's action names), how, and
    the bones (roles in its bone map) it needs."""

    channels: str  # what they are, for messages
    names: tuple[str, ...]
    convert: Callable[[BvhMotion, float], ChannelRecording]  # (motion, unit_m)
    bones: Mapping[str, Sequence[str]]
    required: tuple[str, ...]

    def missing(self, motion: BvhMotion) -> list[str]:
        return _missing(self.required, self.bones, motion)


CONVERTERS = (
    BvhConverter(
        "Kinect v2 skeleton",
        kinect_layout().names,
        lambda motion, unit_m: kinect_recording(motion, unit_m=unit_m),
        DEFAULT_JOINT_MAP,
        tuple(dict.fromkeys((*GEOMETRY_JOINTS, *HAND_JOINTS))),
    ),
    BvhConverter(
        "Perception Neuron suit",
        mocap_layout().names,
        lambda motion, unit_m: suit_recording(motion, unit_m=unit_m),
        SUIT_BONES,
        tuple(SUIT_BONES),
    ),
)


def converter_for(action_names: Sequence[str]) -> BvhConverter | None:
    """The converter whose channels are ``action_names`` (any order); None: no converter."""
    wanted = set(action_names)
    return next((c for c in CONVERTERS if set(c.names) == wanted), None)


def bvh_recording(
    motion: BvhMotion, action_names: Sequence[str], *, unit_m: float = 0.01
) -> ChannelRecording:
    """The channels ``action_names`` (an env's) of ``motion``, by the converter that writes
    them; :class:`MissingBonesError` when the skeleton lacks bones it needs, ``ValueError``
    when no converter writes those channels."""
    converter = converter_for(action_names)
    if converter is None:
        known = "; ".join(c.channels for c in CONVERTERS)
        raise ValueError(f"no BVH converter writes these channels; converters: {known}")
    missing = converter.missing(motion)
    if missing:
        raise MissingBonesError(
            f"the BVH skeleton lacks the bones the {converter.channels} channels need: "
            + ", ".join(missing)
        )
    return converter.convert(motion, unit_m)


def main(argv: Sequence[str] | None = None) -> None:
    """``python -m bimanual_gym.inputs.bvh TAKE.bvh OUT.csv --env ID``; a bad env or file is
    one line on stderr (exit status 2), as for ``bimanual-gym``."""
    import gymnasium as gym

    import bimanual_gym

    parser = argparse.ArgumentParser(description="BVH → a channel recording (CSV / NPZ) of an env")
    parser.add_argument("bvh", type=Path)
    parser.add_argument("out", type=Path, help="the CSV (or NPZ) to write")
    parser.add_argument(
        "--env",
        default="bimanual_gym/ShelfBricks-v0",
        help="whose channels: bimanual_gym/ShelfBricks-v0 (Kinect skeleton) or "
        "bimanual_gym/CapRemoval-v0 (the suit); the bimanual_gym/ prefix may be left out",
    )
    parser.add_argument(
        "--bvh-unit", "--unit", type=float, default=0.01, help="metres per BVH unit (cm: 0.01)"
    )
    args = parser.parse_args(argv)
    env_id = args.env if "/" in args.env else f"bimanual_gym/{args.env}"
    if env_id not in bimanual_gym.env_ids():
        parser.error(f"unknown env {args.env!r}; available: {', '.join(bimanual_gym.env_ids())}")
    env = gym.make(env_id)
    names = env.unwrapped.action_names
    env.close()
    try:
        recording = bvh_recording(read_bvh(args.bvh), names, unit_m=args.bvh_unit)
    except (ValueError, OSError) as exc:
        parser.error(f"{args.bvh}: {exc}")
    print(f"wrote {write_channels(args.out, recording)} ({len(recording.time)} frames)")


if __name__ == "__main__":
    main()
