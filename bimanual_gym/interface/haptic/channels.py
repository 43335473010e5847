"""The haptic devices' channels and the datasheet numbers behind their bounds (003 §IV-C).

**Falcon** (Novint, left arm): 3-D handle position + 4 buttons (003 §IV-C.1, Fig. 5a): a
*deadman*, a *position-mode* and an *orientation-mode* button and a *gripper* button.
**Omni** (SensAble Phantom, right arm): 6 joint angles + 2 buttons (deadman, gripper; 003
§IV-C.2, Fig. 5b). Bad input on these channels: :mod:`~bimanual_gym.interface.haptic.dropouts`.
"""

from __future__ import annotations

import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, scalar, vec3
from bimanual_gym.robots.baxter import BAXTER_JOINTS, BAXTER_NEUTRAL_Q_RAD

FALCON_BUTTONS = ("deadman", "position_mode", "orientation_mode", "gripper")
OMNI_BUTTONS = ("deadman", "gripper")
OMNI_JOINTS = 6
BUTTON_PRESSED_AT = 0.5

# Novint Falcon datasheet: 4" x 4" x 4" workspace (±0.0508 m about its centre), peak force
# "> 2 lbs" (8.9 N). The channel bound adds 1 cm for the device's kinematic calibration.
FALCON_POS_LIMIT_M = 0.06
FALCON_WORKSPACE_M = 0.0508  # the 4" cube's half-width (datasheet)
FALCON_MAX_FORCE_N = 8.9
# Phantom Omni (SensAble) datasheet: maximum exertable force 3.3 N at the nominal position.
OMNI_MAX_FORCE_N = 3.3
# Omni joint ranges [rad] (waist, shoulder, elbow, gimbal yaw, pitch, roll) from the
# omni_description URDF of the ROS phantom_omni / geomagic packages; the gimbal yaw range
# [3.92, 8.83] of that URDF is written about its centre (±2.455).
OMNI_JOINT_RANGES_RAD = (
    (-0.98, 0.98),
    (0.0, 1.75),
    (-0.81, 1.25),
    (-2.455, 2.455),
    (-0.5, 1.75),
    (-2.58, 2.58),
)
OMNI_JOINT_MARGIN_RAD = 0.1
OMNI_CENTRE_RAD = tuple(0.5 * (lo + hi) for lo, hi in OMNI_JOINT_RANGES_RAD)
# Baxter joint (index into BAXTER_JOINTS) driven by each Omni joint (003 §IV-C.2): q3 = e0 is not
# driven. Both chains are then 6R with matching axes (003: "identical 6R configurations").
OMNI_TO_BAXTER = (0, 1, 3, 4, 5, 6)
BAXTER_HELD_JOINT = 2

__all__ = [
    "BAXTER_HELD_JOINT",
    "BAXTER_JOINTS",
    "BAXTER_NEUTRAL_Q_RAD",
    "BUTTON_PRESSED_AT",
    "FALCON_BUTTONS",
    "FALCON_MAX_FORCE_N",
    "FALCON_POS_LIMIT_M",
    "FALCON_WORKSPACE_M",
    "OMNI_BUTTONS",
    "OMNI_CENTRE_RAD",
    "OMNI_JOINTS",
    "OMNI_JOINT_MARGIN_RAD",
    "OMNI_JOINT_RANGES_RAD",
    "OMNI_MAX_FORCE_N",
    "OMNI_TO_BAXTER",
    "falcon_layout",
    "falcon_sdk_to_cs0",
    "omni_layout",
]


def falcon_layout() -> ChannelLayout:
    """Falcon channels: ``falcon/pos/{x,y,z}`` [m], then ``falcon/button/<name>`` (7 channels).

    The handle position is in axes parallel to the robot's CS0 (x forward, y left, z up, as
    seen by an operator who looks through the robot's cameras, 003 §IV-D), about the centre of
    the workspace; :func:`falcon_sdk_to_cs0` converts the Novint SDK's frame.
    """
    return ChannelLayout(
        [
            vec3("falcon/pos", -FALCON_POS_LIMIT_M, FALCON_POS_LIMIT_M, unit="m, CS0 axes"),
            ChannelGroup("falcon/button", FALCON_BUTTONS, 0.0, 1.0, unit="1 pressed, 0 released"),
        ]
    )


def falcon_sdk_to_cs0(pos_sdk_m: np.ndarray) -> np.ndarray:
    """A handle position from the Novint Falcon SDK (x right, y up, z towards the user, metres
    about the workspace centre) in the CS0-parallel axes of ``falcon/pos``: forward = −z,
    left = −x, up = y (a right-handed rotation, so det(A) > 0 stays true, 003 §IV-C.1)."""
    x, y, z = np.asarray(pos_sdk_m, dtype=float)
    return np.array([-z, -x, y])


def omni_layout() -> ChannelLayout:
    """Omni channels: ``omni/q/{0..5}`` [rad], then ``omni/button/<name>`` (8 channels)."""
    joints = [
        scalar(f"omni/q/{i}", lo - OMNI_JOINT_MARGIN_RAD, hi + OMNI_JOINT_MARGIN_RAD, unit="rad")
        for i, (lo, hi) in enumerate(OMNI_JOINT_RANGES_RAD)
    ]
    buttons = ChannelGroup("omni/button", OMNI_BUTTONS, 0.0, 1.0, unit="1 pressed, 0 released")
    return ChannelLayout([*joints, buttons])
