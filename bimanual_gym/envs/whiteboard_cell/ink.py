"""The ink of 003 §IV-A.2's pattern and how the eraser wipes it: contact mechanics, not the
force bounds.

The ink (ours: 003 painted "a pattern" and graded the wiped surface by eye) is a wave 4 cm
thick across the board on a cell grid of 1 cm (:func:`~.scene.ink_pattern`); each cell holds
an ink fraction, 1 when painted. 003's 5-15 N band is its operators' instruction (5 N "to start
cleaning", 15 N a safety bound "to avoid risk of pulling the magnetic whiteboard apart"), so
the wiping itself is modelled from the contact and the bound stays a metric
(``bounded_force_pct``); the two can now disagree (a press above 15 N wipes, faster; a
stationary press within the bounds wipes nothing). Per operator step:

* **Contact area** A: the felt face sampled every ``FELT_SAMPLE_M`` (2.5 mm); the samples within
  ``WIPE_GAP_M`` (1 mm) of the board plane and on the board touch it. A tilted eraser touches
  on a strip, so the same force gives a higher pressure there.
* **Pressure** P = F_axial / A (the F/T's compression along the eraser axis, spread uniformly
  over the touching felt: our choice; the felt is soft, so no edge peaks are modelled).
* **Removal** (Preston's law of abrasive wear, Preston 1927, *The theory and design of plate
  glass polishing*, J. Soc. Glass Technol. 11:214: removed depth ∝ pressure × sliding
  distance): a cell under the touching felt loses ``PRESTON_PER_PA_M`` · P · s of its ink,
  s its sliding distance relative to the felt since the last step (each cell's own, so a
  rotation of the eraser slides the cells far from its centre more), when P ≥
  ``MIN_PRESSURE_PA``; below, the felt slides over the dry-erase ink without lifting it.
* **Numbers** (003 gives none; dry-erase wear coefficients are not published):
  ``MIN_PRESSURE_PA`` = 5 N over the whole 12 x 5 cm face (833 Pa) — 003's "above 5 N to start
  cleaning" read as the pressure it means for an eraser flat on the board; ``PRESTON_PER_PA_M``
  (our choice) makes one pass at 10 N over the full face (the middle of 003's band: a cell
  slides the 5 cm of the felt's width) lift all the ink; a 6 N pass lifts 60 %. A cell counts
  as wiped (and for ``wiped_surface_pct``) when less than ``CLEAN_BELOW`` (5 %, our choice: what
  the eye no longer sees on a white board) of its ink is left.

The ink left is shown through ``model.geom_rgba`` (alpha ∝ ink left): the one model change
during an episode, kept because MuJoCo has no per-state colour (``mjData`` holds none) and it
affects rendering only, never the physics.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bimanual_gym.envs.whiteboard_cell.scene import BOARD_HALF_M, ERASER_HALF_M, WIPE_GAP_M

FELT_SAMPLE_M = 0.0025
FACE_AREA_M2 = 4.0 * ERASER_HALF_M[0] * ERASER_HALF_M[1]  # 60 cm²
MIN_PRESSURE_PA = 5.0 / FACE_AREA_M2  # 003's 5 N over the flat face (module docstring)
FULL_PASS_PRESSURE_PA = 10.0 / FACE_AREA_M2  # our choice: one pass at 10 N lifts all the ink
PRESTON_PER_PA_M = 1.0 / (FULL_PASS_PRESSURE_PA * 2.0 * ERASER_HALF_M[1])
CLEAN_BELOW = 0.05


def _felt_samples() -> np.ndarray:
    """Points of the felt face in the eraser frame (z = 0: the face plane), (n, 3)."""
    ex, ey, _ = ERASER_HALF_M
    xs = np.arange(-ex + FELT_SAMPLE_M / 2, ex, FELT_SAMPLE_M)
    ys = np.arange(-ey + FELT_SAMPLE_M / 2, ey, FELT_SAMPLE_M)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])


class Ink:
    """The pattern's cells (board frame [m], (n, 2)), the ink left on each, and their geoms."""

    def __init__(self, model: mujoco.MjModel, pattern_xy: np.ndarray) -> None:
        self.pattern_xy = pattern_xy
        self._cells3 = np.column_stack([pattern_xy, np.zeros(len(pattern_xy))])
        self._geoms = np.array([model.geom(f"ink{k}").id for k in range(len(pattern_xy))])
        self._rgba = model.geom_rgba[self._geoms].copy()
        self._felt = _felt_samples()
        self.reset(model)

    def reset(self, model: mujoco.MjModel) -> None:
        model.geom_rgba[self._geoms] = self._rgba
        self.amount = np.ones(len(self.pattern_xy))  # ink left per cell, 1 painted
        self.wiped = np.zeros(len(self.pattern_xy), dtype=bool)
        self.wiped_pct = 0.0
        self._last_local: np.ndarray | None = None  # cells in the eraser frame, last step
        self.pressure_pa = 0.0
        self.contact_area_m2 = 0.0

    def contact_area(
        self,
        board_pos: np.ndarray,
        board_R: np.ndarray,
        eraser_pos: np.ndarray,
        eraser_R: np.ndarray,
    ) -> float:
        """The felt's area touching the board [m²] (module docstring; R: 3x3 rotations)."""
        felt = eraser_pos + self._felt @ eraser_R.T
        local = (felt - board_pos) @ board_R  # in the board frame
        touching = (
            (local[:, 2] <= WIPE_GAP_M)
            & (np.abs(local[:, 0]) <= BOARD_HALF_M[0])
            & (np.abs(local[:, 1]) <= BOARD_HALF_M[1])
        )
        return float(touching.sum()) * FELT_SAMPLE_M**2

    def _local(self, board_pos, board_R, eraser_pos, eraser_R) -> np.ndarray:
        cells = board_pos + self._cells3 @ board_R.T
        return (cells - eraser_pos) @ eraser_R

    def under_eraser(
        self,
        board_pos: np.ndarray,
        board_R: np.ndarray,
        eraser_pos: np.ndarray,
        eraser_R: np.ndarray,
    ) -> np.ndarray:
        """Mask of the cells under the touching felt (poses in the world; R: 3x3 rotations)."""
        return self._under(self._local(board_pos, board_R, eraser_pos, eraser_R))

    @staticmethod
    def _under(local: np.ndarray) -> np.ndarray:
        ex, ey, _ = ERASER_HALF_M
        return (
            (np.abs(local[:, 0]) <= ex)
            & (np.abs(local[:, 1]) <= ey)
            & (local[:, 2] <= WIPE_GAP_M)
            & (local[:, 2] >= -0.02)
        )

    def wipe(
        self,
        model: mujoco.MjModel,
        board_pos: np.ndarray,
        board_R: np.ndarray,
        eraser_pos: np.ndarray,
        eraser_R: np.ndarray,
        axial_force_n: float,
        contact: bool,
    ) -> None:
        """One step of wear (module docstring): ``axial_force_n`` compression positive,
        ``contact`` the eraser's contact sensor. Call every operator step (the sliding
        distance is measured between calls)."""
        local = self._local(board_pos, board_R, eraser_pos, eraser_R)
        last, self._last_local = self._last_local, local
        area = self.contact_area(board_pos, board_R, eraser_pos, eraser_R) if contact else 0.0
        self.contact_area_m2 = area
        self.pressure_pa = max(0.0, axial_force_n) / area if area > 0.0 else 0.0
        if last is None or self.pressure_pa < MIN_PRESSURE_PA:
            return
        # A cell under the felt at one of the two steps slid under it for about half the step
        # (the trapezoid rule: no bias from the step size at the felt's edges).
        share = 0.5 * (self._under(local).astype(float) + self._under(last))
        under = (share > 0.0) & (self.amount > 0.0)
        if not under.any():
            return
        slide = share[under] * np.linalg.norm(local[under, :2] - last[under, :2], axis=1)
        self.amount[under] = np.maximum(
            0.0, self.amount[under] - PRESTON_PER_PA_M * self.pressure_pa * slide
        )
        self.wiped = self.amount < CLEAN_BELOW
        self.wiped_pct = 100.0 * float(self.wiped.mean())
        rgba = model.geom_rgba[self._geoms[under]]
        rgba[:, 3] = self._rgba[under, 3] * np.where(self.wiped[under], 0.0, self.amount[under])
        model.geom_rgba[self._geoms[under]] = rgba

    def left(self) -> np.ndarray:
        """Board-frame centres [m] of the cells not wiped yet, (n, 2)."""
        return self.pattern_xy[~self.wiped]
