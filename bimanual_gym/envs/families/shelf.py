"""001's family (Kinect-skeleton teleoperation of Baxter, stiffness by hand gestures): its env,
simulated operator and dataset metadata."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from bimanual_gym.control.biomimetic import BiomimeticConfig
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.shelf_bricks import LEFT_Q_START, ShelfBricks, ShelfBricksConfig
from bimanual_gym.envs.teleop_env import TeleopEnv
from bimanual_gym.interface.kinect import KinectConfig, KinectSkeleton

FAMILY = "kinect"


def make_shelf_bricks(
    task: ShelfBricksConfig | None = None,
    kinect: KinectConfig | None = None,
    controller: BiomimeticConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """001 §3: push the four bricks along the shelf with Baxter's left arm, led through a
    Kinect (the interface's rest posture is the task's start posture)."""
    kinect = kinect if kinect is not None else KinectConfig(rest_q=LEFT_Q_START)
    return TeleopEnv(
        ShelfBricks(task),
        KinectSkeleton(kinect),
        controller=controller,
        render_mode=render_mode,
        width=width,
        height=height,
    )


def scripted_operator(env: gym.Env, strategy: Strategy, seed: int, params: Any = None):
    """001's simulated operator in front of the Kinect."""
    from bimanual_gym.policies.kinect_operator import KinectOperator, KinectOperatorParams

    return KinectOperator(params or KinectOperatorParams(seed=seed))


register_family(
    TaskFamily(
        name=FAMILY,
        paper="001",
        robot_type="baxter_left_arm",
        envs=(
            EnvEntry(
                "ShelfBricks",
                "bimanual_gym.envs:make_shelf_bricks",
                "ShelfBricks: push the four bricks along the shelf with Baxter's left arm, "
                "raising its stiffness with a fist",
            ),
        ),
        strategies=(Strategy("gesture_stiffness", FAMILY),),
        operator="bimanual_gym.envs.families.shelf:scripted_operator",
    )
)
