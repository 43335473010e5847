"""Task definitions and their registration as ``bimanual_gym/<Task>-v0``."""

from __future__ import annotations

import gymnasium as gym

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.control.kinematic import KinematicConfig
from bimanual_gym.envs.box_pick_place import BoxPickPlace, BoxPickPlaceConfig
from bimanual_gym.envs.box_rotate import BoxRotate, BoxRotateConfig
from bimanual_gym.envs.box_tilt import BoxTilt, BoxTiltConfig
from bimanual_gym.envs.teleop_env import Task, TeleopEnv
from bimanual_gym.envs.whiteboard import Whiteboard, WhiteboardConfig, right_start
from bimanual_gym.interface.haptic import FalconConfig, OmniConfig
from bimanual_gym.interface.haptic_teleop import HapticDevices
from bimanual_gym.interface.myo_armbands import MyoArmbands, MyoConfig

NAMESPACE = "bimanual_gym"
# The tasks driven by 003's haptic devices (the others by 000's armbands).
HAPTIC_ENVS = ("WhiteboardPose", "WhiteboardWipe", "WhiteboardClean")


def _myo_env(
    task: Task,
    operator: MyoConfig | None,
    impedance: ImpedanceConfig | None,
    render_mode: str | None,
    width: int,
    height: int,
) -> TeleopEnv:
    """A 000 task with three Myo armbands per arm and independent dual-arm tele-impedance."""
    return TeleopEnv(
        task,
        MyoArmbands(operator),
        controller=impedance,
        render_mode=render_mode,
        width=width,
        height=height,
    )


def make_box_pick_place(
    task: BoxPickPlaceConfig | None = None,
    operator: MyoConfig | None = None,
    impedance: ImpedanceConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """000 §IV-B.1 with three Myo armbands per arm and independent dual-arm tele-impedance."""
    return _myo_env(BoxPickPlace(task), operator, impedance, render_mode, width, height)


def make_box_rotate(
    task: BoxRotateConfig | None = None,
    operator: MyoConfig | None = None,
    impedance: ImpedanceConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """000 §IV-B.2 with three Myo armbands per arm and independent dual-arm tele-impedance."""
    return _myo_env(BoxRotate(task), operator, impedance, render_mode, width, height)


def make_box_tilt(
    task: BoxTiltConfig | None = None,
    operator: MyoConfig | None = None,
    impedance: ImpedanceConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """000 §IV-B.3 with three Myo armbands per arm and independent dual-arm tele-impedance."""
    return _myo_env(BoxTilt(task), operator, impedance, render_mode, width, height)


def whiteboard_omni_config(
    subtasks: tuple[str, ...] = ("wipe",), signs: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
) -> OmniConfig:
    """The Omni map of a whiteboard task: the middle of its ranges is the right arm's start
    posture (e0 held at its start angle, 003 §IV-C.2)."""
    return OmniConfig.centred_at(right_start(subtasks), signs)


def _whiteboard_env(
    subtasks: tuple[str, ...],
    task: WhiteboardConfig | None,
    falcon: FalconConfig | None,
    omni: OmniConfig | None,
    controller: KinematicConfig | None,
    render_mode: str | None,
    width: int,
    height: int,
) -> TeleopEnv:
    """A 003 task: Baxter under kinematic PID, the Falcon on the left arm, the Omni on the right."""
    if task is None:
        task = WhiteboardConfig(subtasks=subtasks)
    elif task.subtasks != subtasks:
        raise ValueError(f"this env's subtasks are {subtasks}, the config has {task.subtasks}")
    whiteboard = Whiteboard(task)
    omni = omni if omni is not None else whiteboard_omni_config(subtasks)
    return TeleopEnv(
        whiteboard,
        HapticDevices(falcon, omni, tool_force=whiteboard.tool_force_world),
        controller=controller,
        render_mode=render_mode,
        width=width,
        height=height,
    )


def make_whiteboard_pose(
    task: WhiteboardConfig | None = None,
    falcon: FalconConfig | None = None,
    omni: OmniConfig | None = None,
    controller: KinematicConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """003 T1: place the whiteboard at the reference pose with the Falcon."""
    return _whiteboard_env(("pose",), task, falcon, omni, controller, render_mode, width, height)


def make_whiteboard_wipe(
    task: WhiteboardConfig | None = None,
    falcon: FalconConfig | None = None,
    omni: OmniConfig | None = None,
    controller: KinematicConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """003 T2: wipe the pattern off the board (held at the reference pose) with the Omni."""
    return _whiteboard_env(("wipe",), task, falcon, omni, controller, render_mode, width, height)


def make_whiteboard_clean(
    task: WhiteboardConfig | None = None,
    falcon: FalconConfig | None = None,
    omni: OmniConfig | None = None,
    controller: KinematicConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """003 T1 then T2 with both devices: place the board, then wipe it."""
    return _whiteboard_env(
        ("pose", "wipe"), task, falcon, omni, controller, render_mode, width, height
    )


def _register(name: str, factory: str) -> None:
    """No ``max_episode_steps``: the env truncates at its task's ``time_limit_s`` itself
    (``TeleopEnv.max_episode_steps``), so a task config's limit is the one that holds."""
    env_id = f"{NAMESPACE}/{name}-v0"
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=f"bimanual_gym.envs:{factory}")


for _name, _factory in (
    ("BoxPickPlace", "make_box_pick_place"),
    ("BoxRotate", "make_box_rotate"),
    ("BoxTilt", "make_box_tilt"),
    ("WhiteboardPose", "make_whiteboard_pose"),
    ("WhiteboardWipe", "make_whiteboard_wipe"),
    ("WhiteboardClean", "make_whiteboard_clean"),
):
    _register(_name, _factory)

__all__ = [
    "BoxPickPlace",
    "BoxPickPlaceConfig",
    "BoxRotate",
    "BoxRotateConfig",
    "BoxTilt",
    "BoxTiltConfig",
    "TeleopEnv",
    "Whiteboard",
    "WhiteboardConfig",
    "make_box_pick_place",
    "make_box_rotate",
    "make_box_tilt",
    "make_whiteboard_clean",
    "make_whiteboard_pose",
    "make_whiteboard_wipe",
    "whiteboard_omni_config",
]
