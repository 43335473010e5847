"""003's haptic devices (§IV-C), one module per idea.

* :mod:`.channels` — the devices' channels and datasheet numbers;
* :mod:`.dropouts` — the bad-input rule of both devices;
* :mod:`.falcon` — the Falcon's map to the left end effector (eq. 9-12);
* :mod:`.omni` — the Omni's joint map to the right arm (eq. 14-15);
* :mod:`.field` — the Falcon's attractive field (eq. 13);
* :mod:`.intention` — the intention prediction and axis lock of orientation mode;
* :mod:`.filters` — the Omni's force feedback (low-pass, scale, saturate).

The interface (:class:`~bimanual_gym.interface.haptic_teleop.HapticDevices`) uses only the
device modules (channels, dropouts, falcon, omni); the field, the intention prediction and the
force feedback are the haptic assistance's
(:class:`~bimanual_gym.wrappers.haptic_assistance.HapticAssistance`): without it none of them
runs. Rotations (the Z-Y-X Euler angles of 003 §III-A) live in :mod:`bimanual_gym.geometry`.
"""

from bimanual_gym.interface.haptic.channels import *  # noqa: F403
from bimanual_gym.interface.haptic.channels import __all__ as _channels
from bimanual_gym.interface.haptic.dropouts import hold_dropouts
from bimanual_gym.interface.haptic.falcon import (
    FalconCommand,
    FalconConfig,
    FalconInterface,
    FalconMode,
    affine_map,
    anchored_offset,
)
from bimanual_gym.interface.haptic.field import (
    FalconField,
    FalconFieldConfig,
    attractive_force,
    saturate,
)
from bimanual_gym.interface.haptic.filters import ForceFeedback, OmniFeedbackConfig
from bimanual_gym.interface.haptic.intention import AxisLock, IntentionConfig, predict_axis
from bimanual_gym.interface.haptic.omni import (
    OmniCommand,
    OmniConfig,
    OmniInterface,
    omni_joint_map,
    omni_map_matrix,
)

__all__ = [
    *_channels,
    "AxisLock",
    "FalconCommand",
    "FalconConfig",
    "FalconField",
    "FalconFieldConfig",
    "FalconInterface",
    "FalconMode",
    "ForceFeedback",
    "IntentionConfig",
    "OmniCommand",
    "OmniConfig",
    "OmniFeedbackConfig",
    "OmniInterface",
    "affine_map",
    "anchored_offset",
    "attractive_force",
    "hold_dropouts",
    "omni_joint_map",
    "omni_map_matrix",
    "predict_axis",
    "saturate",
]
