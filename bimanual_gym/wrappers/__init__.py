"""Shared-autonomy layers as Gymnasium wrappers, and learning-friendly wrappers."""

from bimanual_gym.wrappers.autonomy_wrapper import AutonomyWrapper
from bimanual_gym.wrappers.force_gui import ForceGraphGui
from bimanual_gym.wrappers.haptic_assistance import HapticAssistance
from bimanual_gym.wrappers.normalize import NormalizeChannels
from bimanual_gym.wrappers.pixels import PixelObservation
from bimanual_gym.wrappers.robot_policy import RobotPolicy, RobotPolicyLayer
from bimanual_gym.wrappers.synergistic import SynergisticSingleArm
from bimanual_gym.wrappers.task_space import TaskSpaceAction

__all__ = [
    "AutonomyWrapper",
    "ForceGraphGui",
    "HapticAssistance",
    "NormalizeChannels",
    "PixelObservation",
    "RobotPolicy",
    "RobotPolicyLayer",
    "SynergisticSingleArm",
    "TaskSpaceAction",
]
