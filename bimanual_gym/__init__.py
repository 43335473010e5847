"""bimanual_gym: MuJoCo bimanual teleoperation tasks driven by the operator's own channels.

``import bimanual_gym`` registers the environments: ``gym.make("bimanual_gym/BoxPickPlace-v0")``.
It first picks an OpenGL backend for off-screen rendering when none is set and there is no
display (``bimanual_gym.rendering``): MuJoCo reads ``MUJOCO_GL`` when it is imported.
"""

from bimanual_gym.rendering import configure as _configure_gl

GL = _configure_gl()  # the backend in force (rendering.GlChoice), chosen before mujoco loads

import gymnasium as gym  # noqa: E402

from bimanual_gym import envs  # noqa: E402

__version__ = "0.1.0"


def env_ids() -> tuple[str, ...]:
    """Every registered ``bimanual_gym/<Task>-v0`` id."""
    return tuple(sorted(k for k in gym.registry if k.startswith(f"{envs.NAMESPACE}/")))


__all__ = ["GL", "env_ids", "envs"]
