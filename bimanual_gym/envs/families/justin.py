"""004's family (DLR Justin): the 000 armbands plus a chest IMU driving Justin's two-arm
Cartesian compliance with a coupling spring (004 §V). Its env, simulated operator and dataset
metadata."""

from __future__ import annotations

import dataclasses
from typing import Any

import gymnasium as gym

from bimanual_gym.control.impedance import ImpedanceConfig
from bimanual_gym.control.two_arm_compliance import JustinRobots
from bimanual_gym.envs.bin_carry import BinCarry, BinCarryConfig
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.teleop_env import TeleopEnv
from bimanual_gym.interface.chest_imu import (
    JUSTIN_OPERATOR_SHOULDERS,
    ArmbandsAndChestImu,
    SpringRanges,
)
from bimanual_gym.interface.myo_armbands import MyoConfig
from bimanual_gym.robots.justin import JustinConfig

FAMILY = "justin"


def make_bin_carry(
    task: BinCarryConfig | None = None,
    operator: MyoConfig | None = None,
    impedance: ImpedanceConfig | None = None,
    robot: JustinConfig | None = None,
    springs: SpringRanges | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """004 §V-D's bin with Justin (rigid joints by default, ``robot=JustinConfig(flexible=True)``
    for eq. 1-2), the armbands and a chest IMU; the operator's shoulders placed at Justin's."""
    config = operator or MyoConfig()
    placed = dataclasses.replace(
        config,
        anthropometry=dataclasses.replace(
            config.anthropometry, shoulder_center_world=JUSTIN_OPERATOR_SHOULDERS
        ),
    )
    return TeleopEnv(
        BinCarry(task, JustinRobots(robot or JustinConfig())),
        ArmbandsAndChestImu(placed, springs),
        controller=impedance,
        render_mode=render_mode,
        width=width,
        height=height,
    )


def scripted_operator(env: gym.Env, strategy: Strategy, seed: int, params: Any = None):
    """000's simulated subject with a chest IMU, executing the bin plan."""
    from bimanual_gym.policies.bin_operator import BinCarryOperator

    return BinCarryOperator(params, seed=seed)


def env_kwargs(params: Any = None) -> dict[str, Any]:
    """The armbands calibrated for the simulated subject ``params``."""
    from bimanual_gym.policies.bin_operator import BinCarryOperator

    return {"operator": BinCarryOperator(params, seed=0).myo_config()}


register_family(
    TaskFamily(
        name=FAMILY,
        paper="004",
        robot_type="dlr_justin",  # LeRobot's robot_type
        envs=(
            EnvEntry(
                "BinCarry",
                "bimanual_gym.envs.families.justin:make_bin_carry",
                "BinCarry: grasp the bin between the hands, lift it, carry it to the target "
                "area and set it down upright",
            ),
        ),
        strategies=(
            Strategy("two-arm-compliance", FAMILY, None, None),
            # 004 §VI's bin pose aligning the grasp (issue 17 point 5)
            Strategy(
                "vision-assisted", FAMILY, "bimanual_gym.wrappers.bin_grasp_assist:BinGraspAssist"
            ),
        ),
        operator="bimanual_gym.envs.families.justin:scripted_operator",
        env_kwargs="bimanual_gym.envs.families.justin:env_kwargs",
    )
)
