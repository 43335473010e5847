"""000's family (Laghi et al., box tasks): three Myo armbands per arm, two Pandas under
Cartesian impedance (000 §IV-B). Its envs, simulated operator and dataset metadata."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import gymnasium as gym

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.envs.box_pick_place import BoxPickPlace
from bimanual_gym.envs.box_rotate import BoxRotate
from bimanual_gym.envs.box_tilt import BoxTilt
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.teleop_env import Task, TeleopEnv
from bimanual_gym.interface.myo_armbands import MyoArmbands, MyoConfig

FAMILY = "myo"  # the name the strategies (and the command line) know the family by


C = TypeVar("C")  # a task's config class


def _armband_factory(
    name: str, task_class: Callable[[C | None], Task], section: str
) -> Callable[..., TeleopEnv]:
    """The gym entry point ``name`` of one 000 task: ``task_class`` made from its config (None:
    the defaults), three Myo armbands per arm and independent dual-arm tele-impedance. The three
    box tasks differ only in the task, so their entry points are made here, not written thrice."""

    def make(
        task: C | None = None,
        operator: MyoConfig | None = None,
        impedance: ImpedanceConfig | None = None,
        render_mode: str | None = None,
        width: int = 320,
        height: int = 240,
    ) -> TeleopEnv:
        return TeleopEnv(
            task_class(task),
            MyoArmbands(operator),
            controller=impedance,
            render_mode=render_mode,
            width=width,
            height=height,
        )

    # A module-level name (pickle and gym's "module:function" entry points find it by it).
    make.__name__ = make.__qualname__ = name
    make.__doc__ = (
        f"000 {section}: ``{task_class.__name__}`` with three Myo armbands per arm and "
        "independent dual-arm tele-impedance."
    )
    return make


make_box_pick_place = _armband_factory("make_box_pick_place", BoxPickPlace, "§IV-B.1")
make_box_rotate = _armband_factory("make_box_rotate", BoxRotate, "§IV-B.2")
make_box_tilt = _armband_factory("make_box_tilt", BoxTilt, "§IV-B.3")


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
