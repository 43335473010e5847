"""Live input of 002's suit over Lab Streaming Layer: the streams of the gloves' channels.

One stream per hand, named ``<prefix><hand>/glove``, type ``MoCap``, 14 channels in the
action's order (``<hand>/hand_pos/{x,y,z}``, ``<hand>/hand_quat/{w,x,y,z}``,
``<hand>/finger_distance/{index,middle,ring,pinky}``, ``<hand>/thumb_euler/{x,y,z}``), and one
``<prefix>spine`` stream of the spine's quaternion (w, x, y, z): what a bridge from Axis
Neuron's broadcast (002 Fig. 3 sends it over ROS) would publish. Read them with
``LslSource(mocap_streams(), mocap_layout())``; a stream that stops is NaN after
``max_age_s``, which the gloves' law treats as lost tracking (the hand's triggers released).
"""

from __future__ import annotations

from bimanual_gym.inputs.lsl import IMU_STREAM_TYPE, LslStream
from bimanual_gym.interface.mocap_gloves import HANDS, hand_layout, mocap_layout


def mocap_streams(prefix: str = "") -> tuple[LslStream, ...]:
    """The suit's LSL streams (module docstring); ``prefix`` goes before every stream name."""
    spine = mocap_layout()
    streams = [
        LslStream(hand_layout(hand).names, name=f"{prefix}{hand}/glove", type=IMU_STREAM_TYPE)
        for hand in HANDS
    ]
    spine_names = spine.names[spine.slice("spine/quat")]
    streams.append(LslStream(spine_names, name=f"{prefix}spine", type=IMU_STREAM_TYPE))
    return tuple(streams)
