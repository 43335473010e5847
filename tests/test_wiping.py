"""The eraser's wear model (envs/whiteboard_cell/ink.py): ink comes off from pressure, contact
area and sliding (Preston's law), not from 003's 5-15 N band, so wiped surface and
bounded-force time can disagree."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.envs.whiteboard_cell import ink as ink_mod

WIPE = "bimanual_gym/WhiteboardWipe-v0"
BOARD_R = np.eye(3)
# Facing the board (z into it), the felt's long side (x) along the board's y: a sweep along
# the board's x slides each cell across the 5 cm of the felt's width.
FLAT_R = np.column_stack([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


@pytest.fixture(scope="module")
def ink_and_model():
    env = gym.make(WIPE)
    env.reset(seed=0)
    u = env.unwrapped
    yield u.task._ink, u.model
    env.close()


def tilted(theta: float) -> tuple[np.ndarray, float]:
    """FLAT_R tilted by ``theta`` about the felt's long side, and the lift [m] that puts its
    lowest edge on the board."""
    c, s = math.cos(theta), math.sin(theta)
    ex, ey, ez = FLAT_R.T
    return np.column_stack([ex, c * ey + s * ez, -s * ey + c * ez]), ink_mod.ERASER_HALF_M[1] * s


def sweep(ink, model, force_n, x0=-0.12, x1=0.12, y=0.0, R=FLAT_R, lift=0.0, step=0.002):
    ink._last = None  # a new stroke
    for x in np.arange(x0, x1 + 1e-9, step if x1 >= x0 else -step):
        ink.wipe(model, np.zeros(3), BOARD_R, np.array([x, y, lift]), R, force_n, True)


def middle(ink) -> np.ndarray:
    """Cells the felt covers all the way through a sweep at y = 0 (|x| < 9 cm, |y| < 5 cm)."""
    xy = ink.pattern_xy
    return (np.abs(xy[:, 0]) < 0.09) & (np.abs(xy[:, 1]) < 0.05)


def test_removal_per_pass_follows_preston(ink_and_model):
    ink, model = ink_and_model
    ink.reset(model)
    cells = middle(ink)
    sweep(ink, model, 6.0)  # 1000 Pa: 60 % of the ink per 5 cm of slide
    assert ink.contact_area_m2 == pytest.approx(ink_mod.FACE_AREA_M2)
    np.testing.assert_allclose(ink.amount[cells], 0.4, atol=0.03)
    assert not ink.wiped[cells].any()
    sweep(ink, model, 6.0, x0=0.12, x1=-0.12)  # the way back: the ink is gone
    assert ink.wiped[cells].all() and ink.wiped_pct > 0.0
    # The ink left shows as the geoms' alpha.
    geoms = ink._geoms[cells]
    assert np.all(model.geom_rgba[geoms, 3] == 0.0)


def test_a_press_without_sliding_wipes_nothing_even_within_the_bounds(ink_and_model):
    ink, model = ink_and_model
    ink.reset(model)
    for _ in range(200):
        ink.wipe(model, np.zeros(3), BOARD_R, np.zeros(3), FLAT_R, 10.0, True)
    assert ink.pressure_pa > ink_mod.MIN_PRESSURE_PA
    assert np.all(ink.amount == 1.0) and ink.wiped_pct == 0.0


def test_above_the_safety_bound_wipes_faster_below_the_minimum_pressure_not_at_all(ink_and_model):
    ink, model = ink_and_model
    cells = middle(ink)
    ink.reset(model)
    sweep(ink, model, 20.0)  # 003's 15 N is a safety bound, not where wear stops
    assert ink.wiped[cells].all()
    ink.reset(model)
    sweep(ink, model, 4.0)  # 667 Pa on the flat felt: below 833 Pa
    assert np.all(ink.amount == 1.0)
    sweep(ink, model, 4.0, lift=0.003)  # not touching: no contact area, no wear
    assert ink.contact_area_m2 == 0.0 and np.all(ink.amount == 1.0)


def test_a_tilted_eraser_presses_harder_on_its_strip(ink_and_model):
    ink, model = ink_and_model
    ink.reset(model)
    R, lift = tilted(0.2)
    sweep(ink, model, 4.0, R=R, lift=lift, step=0.0005)  # fine steps: the strip is 5 mm
    # Only a strip about 5 mm wide touches: the same 4 N gives ~10x the pressure.
    assert ink.contact_area_m2 < 0.25 * ink_mod.FACE_AREA_M2
    assert ink.pressure_pa > 4 * ink_mod.MIN_PRESSURE_PA
    # Flat, 4 N lifts nothing (test above); on the strip it is above the minimum pressure, and
    # crossing the 5 mm strip at 10x the pressure wears what crossing the flat felt at that
    # pressure would: 4 N / 10 N of the ink (Preston: pressure x slide = force / felt length).
    np.testing.assert_allclose(ink.amount[middle(ink)], 0.6, atol=0.05)
