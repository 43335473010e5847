"""The autonomy hook: what turns the decoded operator state into robot references.

The env holds an ordered chain of autonomy layers. The first is the interface's direct mapping
(:class:`IndependentDualArm`, 000 §III-A eq. 4-7, for the armbands; :class:`DirectDeviceMapping`,
003 §IV-C, for the haptic devices); every later layer receives the operator state and the
references produced so far and returns new ones. Shared-autonomy schemes are Gymnasium wrappers
that install a layer here (``env.unwrapped.install_autonomy(layer)``), so they stack and appear
in ``env.spec``.

A layer may also shape what the operator's devices render: an optional method
``render_feedback(raw, rendered) -> rendered`` receives the interface's feedback of this step
(``interface.feedback_layout``) and what earlier layers render, and returns what is rendered
(the haptic assistance of 003 is such a layer; without one, devices render nothing).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import numpy as np

from bimanual_gym.control.impedance import ArmTargets
from bimanual_gym.control.kinematic import JointReference, PoseReference
from bimanual_gym.interface.haptic_devices import FalconMode
from bimanual_gym.interface.operator_state import OperatorState
from bimanual_gym.interface.stiffness import StiffnessRange


class AutonomyLayer(Protocol):
    """One stage of the autonomy chain."""

    name: str

    def reset(self) -> None:
        """Called by the env at every reset, before the first step."""

    def __call__(
        self, operator: Mapping[str, OperatorState], targets: Mapping[str, ArmTargets]
    ) -> dict[str, ArmTargets]:
        """Map the operator state (and the previous layer's references) to references per arm."""
        ...


class IndependentDualArm:
    """Independent dual-arm tele-impedance, 000 §III-A.

    Each robot end effector follows the same-side hand: eq. 4-5 with the world frame Ψ0 where
    the scene puts it, so the desired end-effector pose in the world is the hand pose of eq. 1
    (the base transforms of eq. 5 are applied by the robots' placement in the scene). Stiffness
    from the same arm's index: eq. 6, as the diagonal K of eq. 7.
    """

    name = "independent_dual_arm"

    def __init__(self, stiffness_range: StiffnessRange | None = None) -> None:
        self.stiffness_range = stiffness_range or StiffnessRange()

    def reset(self) -> None:
        pass

    def __call__(
        self, operator: Mapping[str, OperatorState], targets: Mapping[str, ArmTargets]
    ) -> dict[str, ArmTargets]:
        return {
            side: ArmTargets(
                pos=state.hand_pos,
                quat_wxyz=state.hand_quat_wxyz,
                stiffness=self.stiffness_range.diagonal(state.stiffness_index),
            )
            for side, state in operator.items()
        }


class DirectDeviceMapping:
    """003 §IV-C: the Falcon's pose command drives the left end effector in task space, the
    Omni's joint command the right arm in joint space; a released deadman holds the arm.

    003 §V: "in pos control mode e_o = 0" (and e_p = 0 in orientation mode). Our reading
    (``hold_inactive`` True, the default): no motion of the inactive half is commanded — its
    reference is the pose the Falcon map holds (the measured one at the mode switch) — but it is
    still tracked, so kinematic integration errors do not drift it: with the error literally
    zeroed (``hold_inactive`` False), turning the board by 0.6 rad moved it by up to 8 cm and a
    10 cm move turned it by 0.06 rad in our tests.
    """

    name = "direct_device_mapping"

    def __init__(self, hold_inactive: bool = True) -> None:
        self.hold_inactive = hold_inactive

    def reset(self) -> None:
        pass

    def __call__(
        self, operator: Mapping[str, object], targets: Mapping[str, object]
    ) -> dict[str, object]:
        left, right = operator["left"], operator["right"]
        return {
            "left": PoseReference(
                pos=left.pos_m,
                quat_wxyz=left.quat_wxyz,
                engaged=left.engaged,
                track_position=self.hold_inactive or left.mode is FalconMode.POSITION,
                track_orientation=self.hold_inactive or left.mode is FalconMode.ORIENTATION,
            ),
            "right": JointReference(q_rad=right.q_rad, engaged=right.engaged),
        }


def stiffness_matrix(targets: ArmTargets) -> np.ndarray:
    """The full 6x6 K of a reference, whichever form it was given in."""
    k = targets.stiffness
    return np.diag(k) if k.ndim == 1 else k
