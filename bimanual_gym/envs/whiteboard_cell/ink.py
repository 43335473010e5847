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
# The cells under the felt, in the eraser frame: within its face, from 2 cm behind the face
# plane (the felt's thickness and more) to the wiping gap in front of it.
_UNDER_HIGH = np.array([ERASER_HALF_M[0], ERASER_HALF_M[1], WIPE_GAP_M])
_UNDER_LOW = np.array([-ERASER_HALF_M[0], -ERASER_HALF_M[1], -0.02])


def _felt_grid() -> tuple[np.ndarray, np.ndarray]:
    """The felt face's sample grid in the eraser frame: its x and its y coordinates [m] (the
    samples are every (x_i, y_j) on the face plane z = 0)."""
    ex, ey, _ = ERASER_HALF_M
    xs = np.arange(-ex + FELT_SAMPLE_M / 2, ex, FELT_SAMPLE_M)
    ys = np.arange(-ey + FELT_SAMPLE_M / 2, ey, FELT_SAMPLE_M)
    return xs, ys


class Ink:
    """The pattern's cells (board frame [m], (n, 2)), the ink left on each, and their geoms."""

    def __init__(self, model: mujoco.MjModel, pattern_xy: np.ndarray) -> None:
        self.pattern_xy = pattern_xy
        self._cells3 = np.column_stack([pattern_xy, np.zeros(len(pattern_xy))])
        self._geoms = np.array([model.geom(f"ink{k}").id for k in range(len(pattern_xy))])
        self._rgba = model.geom_rgba[self._geoms].copy()
        self._felt_x, self._felt_y = _felt_grid()
        self.reset(model)

    def reset(self, model: mujoco.MjModel) -> None:
        model.geom_rgba[self._geoms] = self._rgba
        self.amount = np.ones(len(self.pattern_xy))  # ink left per cell, 1 painted
        self.wiped = np.zeros(len(self.pattern_xy), dtype=bool)
        self.wiped_pct = 0.0
        self._last: _Sample | None = None  # the last step's poses (cells in its frame, lazily)
        self.pressure_pa = 0.0
        self._contact = False
        self._area: float | None = 0.0  # None: not found yet (see contact_area_m2)

    def contact_area(
        self,
        board_pos: np.ndarray,
        board_R: np.ndarray,
        eraser_pos: np.ndarray,
        eraser_R: np.ndarray,
    ) -> float:
        """The felt's area touching the board [m²] (module docstring; R: 3x3 rotations).

        In the board frame the sample (x_i, y_j) is at c + x_i u + y_j w (c: the face's centre,
        u, w: the felt's x and y axes), so the grid costs two outer sums, not a rotation per
        sample; where the whole face lies within the board's edges (the usual case) only the
        gap to the plane is tested. (Rounding differs from rotating each sample by ~1e-17 m:
        the count differs only for a sample that close to the 1 mm gap or an edge.)"""
        c = ((eraser_pos - board_pos) @ board_R).tolist()
        u, w = (eraser_R[:, :2].T @ board_R).tolist()  # the felt's x and y axes, board frame
        xs, ys = self._felt_x, self._felt_y
        ex, ey, _ = ERASER_HALF_M
        # Heights of the samples over the face's centre, against the gap left below it.
        touching = (xs * u[2])[:, None] + ys * w[2] <= WIPE_GAP_M - c[2]
        if not all(
            abs(c[k]) + ex * abs(u[k]) + ey * abs(w[k]) < BOARD_HALF_M[k] - 1e-9 for k in (0, 1)
        ):  # the face reaches past an edge of the board: the samples past it do not touch
            for k in (0, 1):
                touching &= np.abs((xs * u[k])[:, None] + (ys * w[k] + c[k])) <= BOARD_HALF_M[k]
        touching = np.count_nonzero(touching)
        return float(touching) * FELT_SAMPLE_M**2

    @property
    def contact_area_m2(self) -> float:
        """The felt's area touching the board at the last :meth:`wipe` [m²] (0 without contact)."""
        if self._area is None:
            self._area = self.contact_area(*self._last.pose) if self._contact else 0.0
        return self._area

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
        # |x| <= e_x, |y| <= e_y, -2 cm <= z <= the gap: one box test on all three columns
        inside = (local >= _UNDER_LOW) & (local <= _UNDER_HIGH)
        return inside[:, 0] & inside[:, 1] & inside[:, 2]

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
        sample = _Sample(self, board_pos, board_R, eraser_pos, eraser_R)
        last, self._last = self._last, sample
        # P = F / A; without compression P = 0 whatever A, so A is then found only if asked for
        # (contact_area_m2): the felt's samples cost as much as the cells.
        self._area = None
        self.pressure_pa = 0.0
        if contact and axial_force_n > 0.0:
            self._area = self.contact_area(board_pos, board_R, eraser_pos, eraser_R)
            self.pressure_pa = axial_force_n / self._area if self._area > 0.0 else 0.0
        self._contact = contact
        if last is None or self.pressure_pa < MIN_PRESSURE_PA:
            return
        # A cell under the felt at one of the two steps slid under it for about half the step
        # (the trapezoid rule: no bias from the step size at the felt's edges).
        local, previous = sample.local(), last.local()
        share = 0.5 * (sample.under().astype(float) + last.under())
        under = np.flatnonzero((share > 0.0) & (self.amount > 0.0))  # indices: gathered once
        if not under.size:
            return
        slide = share[under] * np.linalg.norm(local[under, :2] - previous[under, :2], axis=1)
        ink_left = np.maximum(0.0, self.amount[under] - PRESTON_PER_PA_M * self.pressure_pa * slide)
        self.amount[under] = ink_left
        self.wiped = self.amount < CLEAN_BELOW
        self.wiped_pct = 100.0 * float(self.wiped.mean())
        alpha = self._rgba[under, 3] * np.where(self.wiped[under], 0.0, ink_left)
        model.geom_rgba[self._geoms[under], 3] = alpha

    def left(self) -> np.ndarray:
        """Board-frame centres [m] of the cells not wiped yet, (n, 2)."""
        return self.pattern_xy[~self.wiped]

    def nearest_left(self, xy: np.ndarray) -> np.ndarray:
        """Offset [m] from the board-frame point ``xy`` to the nearest cell not wiped yet, (2,);
        (0, 0) when every cell is wiped."""
        left = self.left()
        if not len(left):
            return np.zeros(2)
        offsets = left - xy
        return offsets[np.argmin(np.einsum("ij,ij->i", offsets, offsets))]


class _Sample:
    """One step's poses (copied: the env passes views into ``mjData``), and the pattern's cells
    in its eraser frame with the mask of those under the felt, computed only when a step wears
    the ink (it needs this step's and the last step's), once: many steps do not press hard
    enough to wear, and a step that does reuses the last step's mask (issue 10 point 7)."""

    __slots__ = ("_ink", "_local", "_under", "pose")

    def __init__(self, ink: Ink, *pose: np.ndarray) -> None:
        self._ink = ink
        self.pose = tuple(np.array(x, dtype=float) for x in pose)
        self._local: np.ndarray | None = None
        self._under: np.ndarray | None = None

    def local(self) -> np.ndarray:
        if self._local is None:
            self._local = self._ink._local(*self.pose)
        return self._local

    def under(self) -> np.ndarray:
        if self._under is None:
            self._under = self._ink._under(self.local())
        return self._under
