"""Scene assembly: an empty world, the robots with their controllers, then the task's props."""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import mujoco


class RobotsBuilder(Protocol):
    floor_z: float

    def new_spec(self) -> mujoco.MjSpec:
        """The spec the scene starts from (empty, or a robot file that names its own parts)."""
        ...

    def build(self, spec: mujoco.MjSpec) -> None: ...


# Physics at 1 kHz: the Panda's (and Justin's) torque control loop rate (docs/architecture.md).
PHYSICS_TIMESTEP_S = 0.001


def build_scene(
    robots: RobotsBuilder,
    add_props: Callable[[mujoco.MjSpec], None],
    name: str,
) -> mujoco.MjModel:
    """Compile a scene: the robots' spec, floor (at ``robots.floor_z`` [m]) and lights, the
    robots' own additions (``robots.build``: arms, controller actuators), then ``add_props``."""
    spec = robots.new_spec()
    floor_z = robots.floor_z
    spec.modelname = name
    spec.option.timestep = PHYSICS_TIMESTEP_S
    # Props at rest sleep (their contacts cost nothing until something awake touches them);
    # the arms never do (attach_arm). Pure speed: a sleeping body is one that would not move.
    spec.option.enableflags |= mujoco.mjtEnableBit.mjENBL_SLEEP
    # Elliptic friction cones: the Coulomb cone itself rather than its pyramid approximation;
    # a box squeezed between two pads slips (and twists) where the real one would, and no
    # sooner. (Measured: no slower than the pyramid here, fewer constraint rows.)
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.visual.global_.offwidth = 1280
    spec.visual.global_.offheight = 960
    spec.visual.quality.shadowsize = 1024  # 4096 (the default) costs 3x more on CPU rendering
    spec.stat.center = [0.4, 0.0, 0.1]
    spec.stat.extent = 1.2
    world = spec.worldbody
    world.add_light(pos=[0.3, 0.0, 2.5], dir=[0.0, 0.0, -1.0], diffuse=[0.8, 0.8, 0.8])
    world.add_light(pos=[-1.0, 1.0, 2.0], dir=[0.5, -0.5, -1.0], diffuse=[0.3, 0.3, 0.3])
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3.0, 3.0, 0.05],
        pos=[0.0, 0.0, floor_z],
        rgba=[0.35, 0.38, 0.42, 1.0],
    )
    robots.build(spec)
    add_props(spec)
    return spec.compile()
