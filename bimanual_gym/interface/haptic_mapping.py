"""003 §IV-C's direct mapping: what each haptic device's decoded command makes its arm do.

The first layer of the haptic interface's autonomy chain (:mod:`bimanual_gym.autonomy`). Which
reference a device's command becomes follows from the command's type, through a table (the
Falcon's :class:`FalconCommand` → a task-space :class:`PoseReference`, the Omni's
:class:`OmniCommand` → a joint-space :class:`JointReference`); which robot part it drives is a
declared correspondence from the interface's parts to the robot's (by default each to the part
of the same name: 003's Falcon on the left arm, Omni on the right).
"""

from __future__ import annotations

from collections.abc import Mapping

from bimanual_gym.control.references import Dispatch, JointReference, PoseReference
from bimanual_gym.interface.haptic_devices import FalconCommand, FalconMode, OmniCommand


class DirectDeviceMapping:
    """003 §IV-C: the Falcon's pose command drives its arm's end effector in task space, the
    Omni's joint command its arm in joint space; a released deadman holds the arm.

    ``correspondence``: interface part → robot part (None: the same names). 003 §V: "in pos
    control mode e_o = 0" (and e_p = 0 in orientation mode). Our reading (``hold_inactive``
    True, the default): no motion of the inactive half is commanded — its reference is the pose
    the Falcon map holds (the measured one at the mode switch) — but it is still tracked, so
    kinematic integration errors do not drift it: with the error literally zeroed
    (``hold_inactive`` False), turning the board by 0.6 rad moved it by up to 8 cm and a 10 cm
    move turned it by 0.06 rad in our tests.
    """

    name = "direct_device_mapping"

    def __init__(
        self, hold_inactive: bool = True, correspondence: Mapping[str, str] | None = None
    ) -> None:
        self.hold_inactive = hold_inactive
        self.correspondence = None if correspondence is None else dict(correspondence)
        self._reference = Dispatch({FalconCommand: self._falcon, OmniCommand: self._omni})

    def reset(self) -> None:
        pass

    def __call__(
        self, operator: Mapping[str, object], targets: Mapping[str, object]
    ) -> dict[str, object]:
        parts = self.correspondence
        if parts is None:
            return {name: self._reference(name, state) for name, state in operator.items()}
        missing = [name for name in operator if name not in parts]
        if missing:
            raise KeyError(f"no robot part for the interface's {missing}; mapped: {tuple(parts)}")
        return {parts[name]: self._reference(name, state) for name, state in operator.items()}

    def _falcon(self, name: str, state: FalconCommand) -> PoseReference:
        return PoseReference(
            pos=state.pos_m,
            quat_wxyz=state.quat_wxyz,
            engaged=state.engaged,
            track_position=self.hold_inactive or state.mode is FalconMode.POSITION,
            track_orientation=self.hold_inactive or state.mode is FalconMode.ORIENTATION,
        )

    def _omni(self, name: str, state: OmniCommand) -> JointReference:
        return JointReference(q_rad=state.q_rad, engaged=state.engaged)
