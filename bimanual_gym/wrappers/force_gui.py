"""003 §IV-D's visual feedback as an ``rgb_array`` frame: a camera view beside the force graph.

003's GUI showed, among other panes, Baxter's front camera and "a graph showing the
longitudinal force applied by the eraser ... two horizontal lines ... represent the bounds of the
applied force (negative values implied compression)": the 5 N line where the eraser starts to
wipe, the 15 N line of the maximum safe force. :class:`ForceGraphGui` renders that pair: the
camera (default ``right/hand_camera``, 003's right-hand camera along the eraser, which "helped
the user to see where the eraser was pointing to"; ``front`` is the chest camera) on the left,
the last ``history_s`` of the eraser's F_z (red) with the −5 N (cyan) and −15 N (blue) lines on
the right. It changes nothing else: observation, action and reward pass through.
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np

from bimanual_gym.envs.surface_metrics import FORCE_BOUNDS_N
from bimanual_gym.rendering import make_renderer

RED, CYAN, BLUE, GREY = (220, 30, 30), (0, 190, 210), (30, 60, 220), (215, 215, 215)


class ForceGraphGui(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Camera view + eraser force graph as one frame (module docstring)."""

    def __init__(
        self,
        env: gym.Env,
        camera: str = "right/hand_camera",
        width: int = 320,
        height: int = 240,
        history_s: float = 10.0,
        force_range_n: tuple[float, float] = (-25.0, 5.0),
    ) -> None:
        # Its arguments go into env.spec, so gym.make(env.spec) (replay, checkers) rebuilds it.
        gym.utils.RecordConstructorArgs.__init__(
            self,
            camera=camera,
            width=width,
            height=height,
            history_s=history_s,
            force_range_n=force_range_n,
        )
        super().__init__(env)
        names = env.get_wrapper_attr("observation_names")
        if "eraser/force/z" not in names:
            raise ValueError("ForceGraphGui needs an env with an eraser F/T (the whiteboard tasks)")
        u = env.unwrapped
        if camera not in [u.model.camera(i).name for i in range(u.model.ncam)]:
            raise ValueError(f"no camera {camera!r} in {u.spec.id if u.spec else 'the env'}")
        self._fz = names.index("eraser/force/z")
        self._dt = float(u.dt)
        self.camera, self.size = camera, (height, width)
        self.force_range_n = force_range_n
        self._history: deque[tuple[float, float]] = deque(maxlen=max(2, round(history_s / u.dt)))
        self._renderer: mujoco.Renderer | None = None

    @property
    def render_mode(self) -> str:
        return "rgb_array"

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._history.clear()
        self._history.append((float(self.env.unwrapped.data.time), float(obs[self._fz])))
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._history.append((float(self.env.unwrapped.data.time), float(obs[self._fz])))
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray:
        u = self.env.unwrapped
        height, width = self.size
        if self._renderer is None:
            self._renderer = make_renderer(u.model, height, width)
        self._renderer.update_scene(u.data, camera=self.camera)
        return np.concatenate([self._renderer.render(), self.graph()], axis=1)

    def graph(self) -> np.ndarray:
        """The force graph alone, (height, width, 3) uint8."""
        height, width = self.size
        img = np.full((height, width, 3), 255, dtype=np.uint8)
        lo, hi = self.force_range_n

        def row(f: float) -> int:
            return round((hi - f) / (hi - lo) * (height - 1))

        img[row(0.0), :] = GREY
        for bound, color in zip(FORCE_BOUNDS_N, (CYAN, BLUE), strict=True):
            img[max(0, row(-bound) - 1) : row(-bound) + 1, :] = color
        if len(self._history) >= 2:
            t = np.array([h[0] for h in self._history])
            f = np.clip([h[1] for h in self._history], lo, hi)
            span = max(t[-1] - t[0], 1e-9)
            span = max(span, (self._history.maxlen - 1) * self._dt)
            x = (width - 1) * (1.0 - (t[-1] - t) / span)
            y = (hi - f) / (hi - lo) * (height - 1)
            for k in range(len(x) - 1):
                x0, y0, x1, y1 = x[k], y[k], x[k + 1], y[k + 1]
                n = int(max(abs(x1 - x0), abs(y1 - y0))) + 2
                xs = np.linspace(x0, x1, n).round().astype(int)
                ys = np.linspace(y0, y1, n).round().astype(int)
                img[ys, xs] = RED
        return img

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()
