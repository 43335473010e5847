"""Rethink Baxter (``assets/baxter/baxter.xml``, both arms in one file) and mounting it.

The file already names every arm element ``left/...`` / ``right/...``, so a scene starts from it
(:func:`baxter_spec`) instead of attaching it under a prefix; :data:`BAXTER` lists the per-arm
names (before the side prefix) the rest of the package needs, as
:data:`~bimanual_gym.robots.panda.PANDA` does; :func:`baxter_parts` gives the arms as robot parts.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from bimanual_gym.robots.parts import ASSETS, ArmModel, RobotPart

# Baxter's pedestal: the floor is 0.93 m below the torso frame (baxter.xml).
BAXTER_FLOOR_Z_M = -0.93
BAXTER_JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
# Rethink's baxter_interface Limb.move_to_neutral: "the center of their joint ranges".
BAXTER_NEUTRAL_Q_RAD = (0.0, -0.55, 0.0, 0.75, 0.0, 1.26, 0.0)
# Rethink's published joint limits [rad], s0..w2 (the ranges of assets/baxter/baxter.xml; a test
# checks the two agree): what 001's joint mapping (eq. 14-15) is clipped to.
BAXTER_JOINT_RANGES_RAD = (
    (-1.7016, 1.7016),
    (-2.147, 1.047),
    (-3.0541, 3.0541),
    (-0.05, 2.618),
    (-3.059, 3.059),
    (-1.5707, 2.094),
    (-3.059, 3.059),
)
# baxter_description URDF <limit velocity=...> [rad/s]: 2.0 for s0 s1 e0 e1, 4.0 for w0 w1 w2.
BAXTER_VELOCITY_LIMITS_RAD_S = (2.0, 2.0, 2.0, 2.0, 4.0, 4.0, 4.0)

BAXTER = ArmModel(
    xml_path=ASSETS / "baxter" / "baxter.xml",
    root_body="base",
    joints=BAXTER_JOINTS,
    ee_site="ee",
    ft_force_sensor="ft_force",
    ft_torque_sensor="ft_torque",
    touch_sensor=None,
    pad_geom=None,
    posture=BAXTER_NEUTRAL_Q_RAD,
)


def baxter_parts(sides: tuple[str, ...] = ("left", "right")) -> tuple[RobotPart, ...]:
    """Baxter's arms ``sides`` (one alone, as 001 leads it, or both) as robot parts."""
    return tuple(BAXTER.part(side) for side in sides)


def baxter_spec() -> mujoco.MjSpec:
    """Baxter's file as the spec a scene starts from: its torso frame is the world origin, 003's
    robot base frame CS0 (Fig. 2), so world coordinates are CS0 coordinates, as 003 §V gives its
    T1 target. (The file already names both arms' parts ``left/...``, ``right/...``.)"""
    spec = mujoco.MjSpec.from_file(str(BAXTER.xml_path))
    for side in ("left", "right"):
        # Arms under control never sleep (the policy belongs to the root of each moving tree).
        spec.joint(f"{side}/{BAXTER_JOINTS[0]}").parent.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    return spec


@dataclass(frozen=True)
class BaxterRobots:
    """Baxter's arms ``sides`` in Baxter's own scene: what the ``Robots`` of 001's and 003's
    tasks share (:class:`~bimanual_gym.control.biomimetic.BaxterBiomimetic`,
    :class:`~bimanual_gym.envs.whiteboard.BaxterArms`); each adds ``floor_z``, the actuators of
    its controller (``build``) and the controller."""

    arm = BAXTER
    sides: tuple[str, ...] = ("left", "right")

    @property
    def parts(self) -> tuple[RobotPart, ...]:
        return baxter_parts(self.sides)

    def new_spec(self) -> mujoco.MjSpec:
        return baxter_spec()
