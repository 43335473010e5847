"""Scene assembly: an empty world, the robots with their controllers, then the task's props."""

from __future__ import annotations

from collections.abc import Callable

import mujoco

# Physics at 1 kHz: the Panda's (and Justin's) torque control loop rate (DESIGN.md "Timing").
PHYSICS_TIMESTEP_S = 0.001


def build_scene(
    add_robots: Callable[[mujoco.MjSpec], None],
    add_props: Callable[[mujoco.MjSpec], None],
    name: str,
    floor_z: float = -0.75,
) -> mujoco.MjModel:
    """Compile a scene: floor (at ``floor_z`` [m]) and lights, ``add_robots``, ``add_props``."""
    spec = mujoco.MjSpec()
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
    add_robots(spec)
    add_props(spec)
    return spec.compile()
