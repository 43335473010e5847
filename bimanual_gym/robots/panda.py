"""Franka Emika Panda (``assets/panda/panda.xml``): the arm of 000's workcell."""

from __future__ import annotations

from bimanual_gym.robots.parts import ASSETS, ArmModel

PANDA = ArmModel(
    xml_path=ASSETS / "panda" / "panda.xml",
    root_body="link0",
    joints=tuple(f"joint{i}" for i in range(1, 8)),
    ee_site="ee",
    ft_force_sensor="ft_force",
    ft_torque_sensor="ft_torque",
    touch_sensor="pad_touch",
    pad_geom="pad",
    # Middle of the joint ranges for q1, q3, q5, q7; q2, q4, q6 at Franka's "ready" pose.
    posture=(0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.785),
)
