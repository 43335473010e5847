"""A Kinect v2 body frame as env channels (001 §2.2, Fig. 4): 25 joints, their tracking
states, and the state Kinect reports for each hand, at the sensor's 30 Hz.

Joint names and order are the Kinect for Windows SDK 2.0 ``JointType`` enumeration; positions
are in the camera frame [m] ("CameraSpace": x to the sensor's left, y up, z out of the sensor
towards the person), tracking states ``TrackingState`` (0 not tracked, 1 inferred, 2 tracked),
hand states ``HandState`` (0 unknown, 1 not tracked, 2 open, 3 closed, 4 lasso).
"""

from __future__ import annotations

from enum import IntEnum

from bimanual_gym.channels import ChannelGroup, ChannelLayout, scalar, vec3

KINECT_SAMPLE_PERIOD_S = 1.0 / 30.0  # Kinect v2 body frames: 30 Hz

# Kinect SDK 2.0 JointType, in its order (index = the SDK's enum value).
JOINTS = (
    "SpineBase",
    "SpineMid",
    "Neck",
    "Head",
    "ShoulderLeft",
    "ElbowLeft",
    "WristLeft",
    "HandLeft",
    "ShoulderRight",
    "ElbowRight",
    "WristRight",
    "HandRight",
    "HipLeft",
    "KneeLeft",
    "AnkleLeft",
    "FootLeft",
    "HipRight",
    "KneeRight",
    "AnkleRight",
    "FootRight",
    "SpineShoulder",
    "HandTipLeft",
    "ThumbLeft",
    "HandTipRight",
    "ThumbRight",
)
JOINT_INDEX = {name: i for i, name in enumerate(JOINTS)}

# Camera-space bounds of a position channel [m]: Kinect v2 tracks bodies 0.5-4.5 m away within
# its 70° x 60° field of view; wider bounds keep a bad value in the space (it is then a dropout).
POSITION_LOW_M = (-5.0, -5.0, 0.0)
POSITION_HIGH_M = (5.0, 5.0, 8.0)


class TrackingState(IntEnum):
    """Kinect SDK 2.0 ``TrackingState``."""

    NOT_TRACKED = 0
    INFERRED = 1
    TRACKED = 2


class HandState(IntEnum):
    """Kinect SDK 2.0 ``HandState``."""

    UNKNOWN = 0
    NOT_TRACKED = 1
    OPEN = 2
    CLOSED = 3
    LASSO = 4


def joint_group(name: str) -> str:
    return f"kinect/{name}"


def kinect_layout() -> ChannelLayout:
    """The action: 25 joint positions (``kinect/<Joint>/{x,y,z}``), 25 tracking states
    (``kinect/tracking/<Joint>``), the two hand states (``kinect/hand_state/{left,right}``)."""
    groups: list[ChannelGroup] = []
    for name in JOINTS:
        g = vec3(joint_group(name), unit="m, camera frame")
        groups.append(
            ChannelGroup(g.name, g.labels, min(POSITION_LOW_M), max(POSITION_HIGH_M), unit=g.unit)
        )
    groups.append(
        ChannelGroup(
            "kinect/tracking",
            JOINTS,
            0.0,
            2.0,
            unit="0 not tracked, 1 inferred, 2 tracked",
        )
    )
    for side in ("left", "right"):
        groups.append(
            scalar(
                f"kinect/hand_state/{side}",
                0.0,
                4.0,
                unit="0 unknown, 1 not tracked, 2 open, 3 closed, 4 lasso",
            )
        )
    return ChannelLayout(groups)
