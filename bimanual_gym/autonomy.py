"""The autonomy hook: what turns the decoded operator state into robot references.

The env holds an ordered chain of autonomy layers. The first is the interface's direct mapping
(:class:`IndependentDualArm`, 000 §III-A eq. 4-7, for the armbands;
:class:`~bimanual_gym.interface.haptic_mapping.DirectDeviceMapping`, 003 §IV-C, for the haptic
devices); every later layer receives the operator state and the
references produced so far and returns new ones. Shared-autonomy schemes are Gymnasium wrappers
that install a layer here (``env.unwrapped.install_autonomy(layer)``), so they stack and appear
in ``env.spec``.

A layer may also shape what the operator's devices render: an optional method
``render_feedback(raw, rendered) -> rendered`` receives the interface's feedback of this step
(``interface.feedback_layout``) and what earlier layers render, and returns what is rendered
(the haptic assistance of 003 is such a layer; without one, devices render nothing).

A layer that supplies some arms' references *in place of* the operator (a robot policy,
:class:`~bimanual_gym.wrappers.RobotPolicy`) names those arms in an attribute ``drives``; the
env tells the task (its optional ``policy_drives(sides)``), so a task whose trial starts when
the operator first commands an arm (003 §V-A: at the first deadman press) starts it for those
arms at the first step, when the policy does.

References are the typed ones of :mod:`bimanual_gym.control.references`, keyed by robot part;
this module knows no concrete controller or device: a direct mapping maps the interface's parts
to the robot's parts by a declared correspondence.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Protocol

import numpy as np

from bimanual_gym.control.references import PoseReference
from bimanual_gym.interface.stiffness import StiffnessRange

if TYPE_CHECKING:
    from bimanual_gym.interface.myo_state import MyoArmState


class AutonomyLayer(Protocol):
    """One stage of the autonomy chain."""

    name: str

    def reset(self) -> None:
        """Called by the env at every reset, before the first step."""

    def __call__(
        self, operator: Mapping[str, object], targets: Mapping[str, object]
    ) -> dict[str, object]:
        """Map the operator state (and the previous layer's references) to references per
        robot part (:mod:`bimanual_gym.control.references`)."""
        ...


class IndependentDualArm:
    """Independent dual-arm tele-impedance, 000 §III-A.

    Each robot end effector follows the operator's corresponding hand (``correspondence``:
    interface part → robot part; None: the same names, 000's same-side arms): eq. 4-5 with the
    world frame Ψ0 where the scene puts it, so the desired end-effector pose in the world is the
    hand pose of eq. 1 (the base transforms of eq. 5 are applied by the robots' placement in
    the scene). Stiffness from the same arm's index: eq. 6, as the diagonal K of eq. 7.
    """

    name = "independent_dual_arm"

    def __init__(
        self,
        stiffness_range: StiffnessRange | None = None,
        correspondence: Mapping[str, str] | None = None,
    ) -> None:
        self.stiffness_range = stiffness_range or StiffnessRange()
        self.correspondence = None if correspondence is None else dict(correspondence)

    def reset(self) -> None:
        pass

    def __call__(
        self, operator: Mapping[str, MyoArmState], targets: Mapping[str, PoseReference]
    ) -> dict[str, PoseReference]:
        parts = self.correspondence
        if parts is not None and any(side not in parts for side in operator):
            missing = [side for side in operator if side not in parts]
            raise KeyError(f"no robot part for the operator's {missing}; mapped: {tuple(parts)}")
        return {
            side if parts is None else parts[side]: PoseReference(
                pos=state.hand_pos,
                quat_wxyz=state.hand_quat_wxyz,
                stiffness=self.stiffness_range.diagonal(state.stiffness_index),
            )
            for side, state in operator.items()
        }


def stiffness_matrix(targets: PoseReference) -> np.ndarray:
    """The full 6x6 K of a reference, whichever form it was given in."""
    k = targets.stiffness
    return np.diag(k) if k.ndim == 1 else k
