"""003's family (Girbés-Juan et al., whiteboard tasks): a Novint Falcon and a Phantom Omni,
Baxter under kinematic PID (003 §IV-V). Its envs, simulated operator and dataset metadata."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from bimanual_gym.control.kinematic import KinematicConfig
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.teleop_env import TeleopEnv
from bimanual_gym.envs.whiteboard import Whiteboard, WhiteboardConfig, right_start
from bimanual_gym.interface.haptic import FalconConfig, OmniConfig
from bimanual_gym.interface.haptic_teleop import HAPTIC_SAMPLE_PERIOD_S, HapticDevices

FAMILY = "haptic"  # the name the strategies (and the command line) know the family by


def whiteboard_omni_config(
    subtasks: tuple[str, ...] = ("wipe",), signs: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
) -> OmniConfig:
    """The Omni map of a whiteboard task: the middle of its ranges is the right arm's start
    posture (e0 held at its start angle, 003 §IV-C.2)."""
    return OmniConfig.centred_at(right_start(subtasks), signs)


def _whiteboard_factory(
    name: str, subtasks: tuple[str, ...], summary: str
) -> Callable[..., TeleopEnv]:
    """The gym entry point ``name`` of the 003 task of ``subtasks``: Baxter under kinematic
    PID, the Falcon on the left arm, the Omni on the right (its map centred on the task's start
    posture unless given). The three whiteboard tasks differ only in their subtasks, so their
    entry points are made here, not written thrice."""

    def make(
        task: WhiteboardConfig | None = None,
        falcon: FalconConfig | None = None,
        omni: OmniConfig | None = None,
        controller: KinematicConfig | None = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
        sample_period_s: float = HAPTIC_SAMPLE_PERIOD_S,
    ) -> TeleopEnv:
        if task is None:
            task = WhiteboardConfig(subtasks=subtasks)
        elif task.subtasks != subtasks:
            raise ValueError(f"this env's subtasks are {subtasks}, the config has {task.subtasks}")
        whiteboard = Whiteboard(task)
        omni = omni if omni is not None else whiteboard_omni_config(subtasks)
        return TeleopEnv(
            whiteboard,
            HapticDevices(
                falcon,
                omni,
                tool_force=whiteboard.tool_force_world,
                sample_period_s=sample_period_s,
            ),
            controller=controller,
            render_mode=render_mode,
            width=width,
            height=height,
        )

    # A module-level name (pickle and gym's "module:function" entry points find it by it).
    make.__name__ = make.__qualname__ = name
    make.__doc__ = summary
    return make


make_whiteboard_pose = _whiteboard_factory(
    "make_whiteboard_pose",
    ("pose",),
    "003 T1: place the whiteboard at the reference pose with the Falcon.",
)
make_whiteboard_wipe = _whiteboard_factory(
    "make_whiteboard_wipe",
    ("wipe",),
    "003 T2: wipe the pattern off the board (held at the reference pose) with the Omni.",
)
make_whiteboard_clean = _whiteboard_factory(
    "make_whiteboard_clean",
    ("pose", "wipe"),
    "003 T1 then T2 with both devices: place the board, then wipe it.",
)


def scripted_operator(env: gym.Env, strategy: Strategy, seed: int, params: Any = None):
    """003's simulated subject on the haptic devices (the same whatever the assistance)."""
    from bimanual_gym.policies.haptic_operator import HapticOperator, HapticOperatorParams

    return HapticOperator(params or HapticOperatorParams(seed=seed))


register_family(
    TaskFamily(
        name=FAMILY,
        paper="003",
        robot_type="bimanual_baxter",  # LeRobot's robot_type: one Baxter
        envs=(
            EnvEntry(
                "WhiteboardPose",
                "bimanual_gym.envs:make_whiteboard_pose",
                "WhiteboardPose: move the whiteboard held by the left arm to the reference "
                "pose with the Falcon",
            ),
            EnvEntry(
                "WhiteboardWipe",
                "bimanual_gym.envs:make_whiteboard_wipe",
                "WhiteboardWipe: wipe the ink off the whiteboard with the eraser on the right "
                "arm, through the Omni, pressing 5 to 15 N without pulling the board off its "
                "magnets",
            ),
            EnvEntry(
                "WhiteboardClean",
                "bimanual_gym.envs:make_whiteboard_clean",
                "WhiteboardClean: place the whiteboard at the reference pose with the Falcon, "
                "then wipe it with the Omni",
            ),
        ),
        # 003 §IV-C: assistance on, then off; 003 §IV-D's GUI (camera + force graph) in both,
        # the only force the unassisted operator perceives (policies/haptic_operator.py).
        strategies=(
            Strategy(
                "assisted",
                FAMILY,
                ("bimanual_gym.wrappers:HapticAssistance", "bimanual_gym.wrappers:ForceGraphGui"),
            ),
            Strategy("unassisted", FAMILY, "bimanual_gym.wrappers:ForceGraphGui"),
        ),
        operator="bimanual_gym.envs.families.whiteboard:scripted_operator",
    )
)
