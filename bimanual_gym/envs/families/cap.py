"""002's family (Peers et al., two legged manipulators): one operator in a Perception Neuron
suit with gloves, the left hand on the Unitree A1 + PhantomX Pincher, the right on the Unitree
Aliengo + ViperX 300 (002 §II-III). Its env, simulated operator and dataset metadata."""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from bimanual_gym.envs.cap_removal import CapRemoval, CapRemovalConfig
from bimanual_gym.envs.registry import EnvEntry, Strategy, TaskFamily, register_family
from bimanual_gym.envs.teleop_env import TeleopEnv
from bimanual_gym.interface.mocap_gloves import MocapConfig, MocapGloves
from bimanual_gym.robots.legged_control import LeggedServoConfig

FAMILY = "mocap"  # the name the strategies (and the command line) know the family by


def make_cap_removal(
    task: CapRemovalConfig | None = None,
    operator: MocapConfig | None = None,
    controller: LeggedServoConfig | None = None,
    render_mode: str | None = None,
    width: int = 320,
    height: int = 240,
) -> TeleopEnv:
    """002 §III-IV: the suit's two hands on the two legged manipulators."""
    cap = CapRemoval(task)
    env = TeleopEnv(
        cap,
        MocapGloves(operator),
        controller=controller,
        render_mode=render_mode,
        width=width,
        height=height,
    )
    # The task's tracking metrics (002 Fig. 7, 9) compare the arms' targets with the arms.
    cap.controller = env.controller
    return env


def scripted_operator(env: gym.Env, strategy: Strategy, seed: int, params: Any = None):
    """002's simulated operator in the suit (policies/mocap_operator.py)."""
    from bimanual_gym.policies.mocap_operator import MocapOperator, MocapOperatorParams

    return MocapOperator(params or MocapOperatorParams(seed=seed))


register_family(
    TaskFamily(
        name=FAMILY,
        paper="002",
        robot_type="legged_manipulators_a1_aliengo",  # LeRobot's robot_type
        envs=(
            EnvEntry(
                "CapRemoval",
                "bimanual_gym.envs.families.cap:make_cap_removal",
                "CapRemoval: with the left hand drive the A1 to pick the spray can and carry it "
                "clear, with the right hand drive the Aliengo to pull its cap off",
            ),
        ),
        strategies=(Strategy("triggers", FAMILY),),
        operator="bimanual_gym.envs.families.cap:scripted_operator",
    )
)
