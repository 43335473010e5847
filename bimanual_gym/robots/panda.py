"""Arm models and mounting them in a scene.

An :class:`ArmModel` names what the rest of the package needs of an arm's MJCF (its root body,
joints, end-effector site, sensors); :func:`attach_arm` places one copy in a scene under a
``left/`` or ``right/`` prefix (Menagerie's convention).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from bimanual_gym.channels import SIDES

ASSETS = Path(__file__).parent / "assets"


@dataclass(frozen=True)
class ArmModel:
    """What an arm's MJCF file provides, by name (before prefixing)."""

    xml_path: Path
    root_body: str
    joints: tuple[str, ...]
    ee_site: str
    ft_force_sensor: str
    ft_torque_sensor: str
    touch_sensor: str | None  # a touch sensor on the contact pad, if the end effector has one
    pad_geom: str | None  # the end effector's contact pad geom, if it has one
    # Posture the nullspace term pulls towards [rad]: elbow up, wrist mid-range.
    posture: tuple[float, ...]

    @property
    def n_joints(self) -> int:
        return len(self.joints)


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


@dataclass(frozen=True)
class ArmMount:
    """Where an arm's base sits in the world: position [m] and orientation (wxyz)."""

    side: str
    pos: tuple[float, float, float]
    quat_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.side not in SIDES:
            raise ValueError(f"unknown side {self.side!r}; valid sides: {SIDES}")
        if not np.isclose(np.linalg.norm(self.quat_wxyz), 1.0):
            raise ValueError(f"mount quaternion must be unit, got {self.quat_wxyz}")

    @property
    def prefix(self) -> str:
        return f"{self.side}/"


def attach_arm(scene: mujoco.MjSpec, arm: ArmModel, mount: ArmMount) -> None:
    """Attach one copy of ``arm`` to ``scene``'s world body, names prefixed ``side/``."""
    arm_spec = mujoco.MjSpec.from_file(str(arm.xml_path))
    # An arm under impedance control must respond to every new target: never put it to sleep.
    # (The policy belongs to the first moving body, the root of the kinematic tree.)
    arm_spec.joint(arm.joints[0]).parent.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    frame = scene.worldbody.add_frame(pos=list(mount.pos), quat=list(mount.quat_wxyz))
    frame.attach_body(arm_spec.body(arm.root_body), mount.prefix, "")
