"""Robot-side control: what the robots' parts do with the references the autonomy layers send."""

from bimanual_gym.control.impedance import (
    CartesianImpedance,
    ImpedanceArms,
    ImpedanceConfig,
    add_cartesian_impedance,
)
from bimanual_gym.control.references import (
    BaseVelocityReference,
    Controller,
    JointReference,
    PoseReference,
    SpringReference,
)

__all__ = [
    "BaseVelocityReference",
    "CartesianImpedance",
    "Controller",
    "ImpedanceArms",
    "ImpedanceConfig",
    "JointReference",
    "PoseReference",
    "SpringReference",
    "add_cartesian_impedance",
]
