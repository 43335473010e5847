"""Robot models (MJCF written from published kinematics), robots as named parts, mounting."""

from bimanual_gym.robots.panda import PANDA
from bimanual_gym.robots.parts import ArmModel, ArmMount, PartKind, RobotPart, attach_arm

__all__ = ["PANDA", "ArmModel", "ArmMount", "PartKind", "RobotPart", "attach_arm"]
