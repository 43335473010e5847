"""The haptic devices of 003 §IV-C, kept as an import path: the code is in
:mod:`bimanual_gym.interface.haptic` (one module per idea) and the Euler conversions in
:mod:`bimanual_gym.geometry`."""

from bimanual_gym.geometry import quat_wxyz_to_rpy, rpy_to_quat_wxyz
from bimanual_gym.interface.haptic import *  # noqa: F403
from bimanual_gym.interface.haptic import __all__ as _haptic

__all__ = [*_haptic, "quat_wxyz_to_rpy", "rpy_to_quat_wxyz"]
