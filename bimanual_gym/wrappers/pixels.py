"""Camera observations in LeRobot's and gym-aloha's key conventions, for image-based policies.

The observation becomes a Dict: ``pixels`` a Dict of camera name → uint8 RGB frame (H, W, 3)
(gym-aloha's ``pixels_agent_pos`` form; LeRobot's ``preprocess_observation`` turns it into
``observation.images.<camera>``), and ``agent_pos`` the inner env's flat observation unchanged
(LeRobot's ``observation.state``; wrap in :class:`NormalizeChannels` first for its float32,
normalised form). ``observation_names`` stays the names of ``agent_pos``.

Small frames by default (96 × 96: the size of diffusion-policy / gym-pusht images); cameras are
the scene's by name (every task has ``overview``; the whiteboard tasks also ``front`` and
``right/hand_camera``). Frames render off screen (``MUJOCO_GL=egl`` without a display) without
shadows and reflections, as the session recorder's: on CPU rendering that is ~25× cheaper.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

DEFAULT_SIZE = (96, 96)  # (height, width) [px]


class PixelObservation(gym.ObservationWrapper, gym.utils.RecordConstructorArgs):
    """``{"pixels": {camera: frame}, "agent_pos": observation}`` (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        cameras: tuple[str, ...] = ("overview",),
        height: int = DEFAULT_SIZE[0],
        width: int = DEFAULT_SIZE[1],
    ) -> None:
        model = env.unwrapped.model
        known = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_CAMERA, i) for i in range(model.ncam)]
        cameras = tuple(cameras)
        if not cameras or any(c not in known for c in cameras):
            raise ValueError(f"cameras must be some of this scene's {known}, got {cameras}")
        if len(set(cameras)) != len(cameras):
            raise ValueError(f"cameras repeat: {cameras}")
        for name, value in (("height", height), ("width", width)):
            if not (isinstance(value, int | np.integer) and 8 <= value <= 4096):
                raise ValueError(f"{name} must be an int in [8, 4096] px, got {value!r}")
        if width > model.vis.global_.offwidth or height > model.vis.global_.offheight:
            raise ValueError(
                f"{width} x {height} exceeds the model's off-screen buffer "
                f"{model.vis.global_.offwidth} x {model.vis.global_.offheight}"
            )
        gym.utils.RecordConstructorArgs.__init__(self, cameras=cameras, height=height, width=width)
        gym.ObservationWrapper.__init__(self, env)
        self.cameras = cameras
        self._size = (int(height), int(width))
        self.observation_names: tuple[str, ...] = tuple(env.get_wrapper_attr("observation_names"))
        frame = gym.spaces.Box(0, 255, (*self._size, 3), dtype=np.uint8)
        self.observation_space = gym.spaces.Dict(
            {
                "pixels": gym.spaces.Dict({c: frame for c in cameras}),
                "agent_pos": env.observation_space,
            }
        )
        self._renderer: mujoco.Renderer | None = None

    def observation(self, observation: np.ndarray) -> dict[str, Any]:
        u = self.env.unwrapped
        if self._renderer is None:
            self._renderer = mujoco.Renderer(u.model, height=self._size[0], width=self._size[1])
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        pixels = {}
        for camera in self.cameras:
            self._renderer.update_scene(u.data, camera=camera)
            pixels[camera] = self._renderer.render().copy()
        return {"pixels": pixels, "agent_pos": observation}

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
