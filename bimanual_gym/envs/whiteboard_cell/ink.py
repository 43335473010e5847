"""The ink of 003 §IV-A.2's pattern and how the eraser wipes it.

The ink (ours: 003 painted "a pattern" and graded the wiped surface by eye) is a wave 4 cm
thick across the board on a cell grid of 1 cm (:func:`~.scene.ink_pattern`). A cell is wiped
when, at an operator step, it lies under the eraser face (within ``WIPE_GAP_M`` = 1 mm of the
face plane, so a tilted eraser wipes only the strip it touches) and the eraser presses on the
board with an axial force within 003's bounds (5 to 15 N: "absolute force above 5 N to start
cleaning ... below 15 N to avoid risk of pulling the magnetic whiteboard apart").

Wiped cells are made invisible through ``model.geom_rgba``: the one model change during an
episode, kept because MuJoCo has no per-state colour (``mjData`` holds none) and it affects
rendering only, never the physics.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bimanual_gym.envs.whiteboard_cell.scene import ERASER_HALF_M, WIPE_GAP_M


class Ink:
    """The pattern's cells (board frame [m], (n, 2)), which are wiped, and their geoms."""

    def __init__(self, model: mujoco.MjModel, pattern_xy: np.ndarray) -> None:
        self.pattern_xy = pattern_xy
        self._cells3 = np.column_stack([pattern_xy, np.zeros(len(pattern_xy))])
        self._geoms = np.array([model.geom(f"ink{k}").id for k in range(len(pattern_xy))])
        self._rgba = model.geom_rgba[self._geoms].copy()
        self.wiped = np.zeros(len(pattern_xy), dtype=bool)
        self.wiped_pct = 0.0

    def reset(self, model: mujoco.MjModel) -> None:
        model.geom_rgba[self._geoms] = self._rgba
        self.wiped = np.zeros(len(self.pattern_xy), dtype=bool)
        self.wiped_pct = 0.0

    def under_eraser(
        self,
        board_pos: np.ndarray,
        board_R: np.ndarray,
        eraser_pos: np.ndarray,
        eraser_R: np.ndarray,
    ) -> np.ndarray:
        """Mask of the cells under the eraser face (poses in the world; R: 3x3 rotations)."""
        cells = board_pos + self._cells3 @ board_R.T
        local = (cells - eraser_pos) @ eraser_R
        ex, ey, _ = ERASER_HALF_M
        return (
            (np.abs(local[:, 0]) <= ex)
            & (np.abs(local[:, 1]) <= ey)
            & (local[:, 2] <= WIPE_GAP_M)
            & (local[:, 2] >= -0.02)
        )

    def wipe(self, model: mujoco.MjModel, cells: np.ndarray) -> None:
        """Mark ``cells`` (mask) wiped and hide their ink."""
        newly = cells & ~self.wiped
        if not newly.any():
            return
        self.wiped |= newly
        self.wiped_pct = 100.0 * float(self.wiped.mean())
        rgba = model.geom_rgba[self._geoms[newly]]
        rgba[:, 3] = 0.0
        model.geom_rgba[self._geoms[newly]] = rgba

    def left(self) -> np.ndarray:
        """Board-frame centres [m] of the cells not wiped yet, (n, 2)."""
        return self.pattern_xy[~self.wiped]
