"""Task definitions and their registration as ``bimanual_gym/<Task>-v0``.

Each task family declares its envs in a module of :mod:`bimanual_gym.envs.families`
(:mod:`bimanual_gym.envs.registry`); importing this package imports them all, which registers
their gym ids. The factories are re-exported here.
"""

from __future__ import annotations

from bimanual_gym.envs.box_pick_place import BoxPickPlace, BoxPickPlaceConfig
from bimanual_gym.envs.box_rotate import BoxRotate, BoxRotateConfig
from bimanual_gym.envs.box_tilt import BoxTilt, BoxTiltConfig
from bimanual_gym.envs.families import import_all as _import_families
from bimanual_gym.envs.families.box import make_box_pick_place, make_box_rotate, make_box_tilt
from bimanual_gym.envs.families.shelf import make_shelf_bricks
from bimanual_gym.envs.families.whiteboard import (
    make_whiteboard_clean,
    make_whiteboard_pose,
    make_whiteboard_wipe,
    whiteboard_omni_config,
)
from bimanual_gym.envs.registry import NAMESPACE, families, family_of
from bimanual_gym.envs.shelf_bricks import ShelfBricks, ShelfBricksConfig
from bimanual_gym.envs.teleop_env import TeleopEnv
from bimanual_gym.envs.whiteboard import Whiteboard, WhiteboardConfig

_import_families()

__all__ = [
    "NAMESPACE",
    "BoxPickPlace",
    "BoxPickPlaceConfig",
    "BoxRotate",
    "BoxRotateConfig",
    "BoxTilt",
    "BoxTiltConfig",
    "ShelfBricks",
    "ShelfBricksConfig",
    "TeleopEnv",
    "Whiteboard",
    "WhiteboardConfig",
    "families",
    "family_of",
    "make_box_pick_place",
    "make_box_rotate",
    "make_box_tilt",
    "make_shelf_bricks",
    "make_whiteboard_clean",
    "make_whiteboard_pose",
    "make_whiteboard_wipe",
    "whiteboard_omni_config",
]
