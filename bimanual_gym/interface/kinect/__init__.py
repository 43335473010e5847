"""001's Kinect-skeleton interface (Baxter's left arm led by the operator's, stiffness set by
hand gestures): channels (:mod:`.skeleton`), the geometry vector method (:mod:`.geometry`),
the human arm's D-H model (:mod:`.human_arm`), postural and gesture stiffness
(:mod:`.stiffness`), the joint mapping (:mod:`.mapping`), a body in front of the sensor
(:mod:`.body`) and the interface itself (:mod:`.interface`)."""

from bimanual_gym.interface.kinect.body import Anthropometry, skeleton_points
from bimanual_gym.interface.kinect.interface import (
    KinectArmState,
    KinectConfig,
    KinectJointMapping,
    KinectSkeleton,
)
from bimanual_gym.interface.kinect.skeleton import (
    JOINTS,
    KINECT_SAMPLE_PERIOD_S,
    HandState,
    TrackingState,
)
from bimanual_gym.interface.kinect.stiffness import Gesture, GestureRule, StiffnessConfig

__all__ = [
    "JOINTS",
    "KINECT_SAMPLE_PERIOD_S",
    "Anthropometry",
    "Gesture",
    "GestureRule",
    "HandState",
    "KinectArmState",
    "KinectConfig",
    "KinectJointMapping",
    "KinectSkeleton",
    "StiffnessConfig",
    "TrackingState",
    "skeleton_points",
]
