"""000's family (Laghi et al., box tasks): three Myo armbands per arm, two Pandas under
Cartesian impedance (000 §IV-B). Its envs, simulated operator and dataset metadata."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.envs.box_pick_place import BoxPickPlace, BoxPickPlaceConfig
from bimanual_gym.envs.box_rotate import BoxRotate, BoxRotateConfig
from bimanual_gym.envs.box_tilt import BoxTilt, BoxTiltConfig
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.teleop_env import Task, TeleopEnv
from bimanual_gym.interface.myo_armbands import MyoArmbands, MyoConfig

FAMILY = "myo"  # the name the strategies (and the command line) know the family by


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


def scripted_operator(env: gym.Env, strategy: Strategy, seed: int, params: Any = None):
    """000's simulated subject executing the strategy's plan for the env's task."""
    from bimanual_gym.policies import ScriptedOperator

    return ScriptedOperator(params, seed=seed, planner=strategy.planner_for(env.unwrapped.task))


def env_kwargs(params: Any = None) -> dict[str, Any]:
    """The armbands calibrated for the simulated subject ``params``."""
    from bimanual_gym.policies import ScriptedOperator

    return {"operator": ScriptedOperator(params, seed=0).myo_config()}


register_family(
    TaskFamily(
        name=FAMILY,
        paper="000",
        robot_type="bimanual_panda",  # LeRobot's robot_type: two Franka Pandas
        envs=(
            EnvEntry(
                "BoxPickPlace",
                "bimanual_gym.envs:make_box_pick_place",
                "BoxPickPlace: pick the box up from the right area and place it in the left "
                "one over the obstacle",
            ),
            EnvEntry(
                "BoxRotate",
                "bimanual_gym.envs:make_box_rotate",
                "BoxRotate: pick the box up, rotate it 90 degrees about the axis through the "
                "end effectors and put it back on the table",
            ),
            EnvEntry(
                "BoxTilt",
                "bimanual_gym.envs:make_box_tilt",
                "BoxTilt: pick the box up, tilt it clockwise and counter-clockwise by more "
                "than 45 degrees and place it back in its start area",
            ),
        ),
        strategies=(  # 000 §III-A, then §III-B
            Strategy("dual-arm", FAMILY, None, "bimanual_gym.policies.plans:plan_for"),
            Strategy(
                "single-arm",
                FAMILY,
                "bimanual_gym.wrappers:SynergisticSingleArm",
                "bimanual_gym.policies.single_arm_plans:single_arm_plan_for",
            ),
        ),
        operator="bimanual_gym.envs.families.box:scripted_operator",
        env_kwargs="bimanual_gym.envs.families.box:env_kwargs",
    )
)
