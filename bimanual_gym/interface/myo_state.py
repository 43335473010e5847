"""What the armband interface (000) decodes from the operator's channels, per arm: the hand pose
of eq. 1, the stiffness index of eq. 2 and the gesture of §II-C (the haptic interface of 003
decodes its own commands, :mod:`bimanual_gym.interface.haptic_devices`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from bimanual_gym.channels import ChannelLayout, quat, scalar, vec3
from bimanual_gym.interface.gestures import Gesture


@dataclass(frozen=True)
class MyoArmState:
    """One arm of the armband operator at one sample, in the world frame Ψ0.

    ``hand_pos`` [m] and ``hand_quat_wxyz`` are the hand frame of 000 eq. 1 (x along the
    fingers, z out of the palm); ``stiffness_index`` is s_a of 000 eq. 2, in [0, 1];
    ``gesture`` is the hand gesture recognised from the forearm (000 §II-C).
    """

    hand_pos: np.ndarray
    hand_quat_wxyz: np.ndarray
    stiffness_index: float
    gesture: Gesture


def myo_state_layout(side: str) -> ChannelLayout:
    """One arm's :class:`MyoArmState` as observation channels (``operator/<side>/...``)."""
    return ChannelLayout(
        [
            vec3(f"operator/{side}/hand_pos", unit="m (world)"),
            quat(f"operator/{side}/hand_quat"),
            scalar(f"operator/{side}/stiffness_index", 0.0, 1.0, unit="s_a, 000 eq. 2"),
            scalar(f"operator/{side}/gesture", 0.0, 3.0, unit="0 rest, 1 fist, 2 spread, 3 other"),
        ]
    )


def myo_state_row(state: MyoArmState) -> list[float]:
    """``state`` as the numbers of :func:`myo_state_layout`."""
    return [
        *state.hand_pos.tolist(),
        *state.hand_quat_wxyz.tolist(),
        state.stiffness_index,
        float(state.gesture),
    ]
