"""The per-step shortcuts of issue 10 point 7 give what the direct computations give, and the
stage profiler (``scripts/benchmark.py --profile``) accounts for a step's parts."""

from __future__ import annotations

import numpy as np

from bimanual_gym.envs.surface_metrics import SurfaceMetrics, wiped_surface_pct
from bimanual_gym.envs.whiteboard_cell import ink as ink_mod
from bimanual_gym.envs.whiteboard_cell.scene import BOARD_HALF_M, WIPE_GAP_M


def _rotation(rng: np.random.Generator, scale: float = np.pi) -> np.ndarray:
    """A random rotation matrix (Rodrigues of a random rotation vector of up to ``scale``)."""
    v = rng.normal(size=3)
    v *= rng.uniform(0.0, scale) / np.linalg.norm(v)
    angle = np.linalg.norm(v)
    k = np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]]) / angle
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * k @ k


def _area_per_sample(board_pos, board_R, eraser_pos, eraser_R) -> float:
    """The felt's touching area by rotating every sample into the board frame (the direct
    form of :meth:`Ink.contact_area`)."""
    xs, ys = ink_mod._felt_grid()
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    felt = np.column_stack([gx.ravel(), gy.ravel(), np.zeros(gx.size)])
    local = (eraser_pos + felt @ eraser_R.T - board_pos) @ board_R
    touching = (
        (local[:, 2] <= WIPE_GAP_M)
        & (np.abs(local[:, 0]) <= BOARD_HALF_M[0])
        & (np.abs(local[:, 1]) <= BOARD_HALF_M[1])
    )
    return float(touching.sum()) * ink_mod.FELT_SAMPLE_M**2


def test_contact_area_from_the_grid_equals_rotating_every_sample():
    """Flat, tilted, partly lifted and past the board's edges: the same count of samples."""
    rng = np.random.default_rng(7)
    ink = object.__new__(ink_mod.Ink)  # contact_area needs only the felt grid
    ink._felt_x, ink._felt_y = ink_mod._felt_grid()
    touching = partial = past_edge = 0
    for _ in range(3000):
        board_R = _rotation(rng)
        # The felt facing the board (its z against the board's), tilted a little.
        eraser_R = board_R @ np.diag([1.0, -1.0, -1.0]) @ _rotation(rng, 0.1)
        offset = rng.uniform([-0.2, -0.15, -0.003], [0.2, 0.15, 0.004])
        board_pos = rng.normal(size=3)
        eraser_pos = board_pos + board_R @ offset
        expected = _area_per_sample(board_pos, board_R, eraser_pos, eraser_R)
        area = ink.contact_area(board_pos, board_R, eraser_pos, eraser_R)
        assert area == expected
        touching += expected > 0.0
        partial += 0.0 < expected < ink_mod.FACE_AREA_M2
        past_edge += bool(np.any(np.abs(offset[:2]) + 0.06 > BOARD_HALF_M))
    # Both paths of contact_area were taken, with partial contact among them.
    assert touching > 1000 and partial > 500 and past_edge > 1000


def test_streamed_wiped_percentage_follows_the_union_at_every_sample():
    rng = np.random.default_rng(3)
    pattern = rng.random(40) < 0.7
    acc = SurfaceMetrics(pattern=pattern)
    union = np.zeros(40, dtype=bool)
    seen = set()
    for k in range(300):
        wiped = rng.random(40) < 0.004 * (k % 7)  # some samples wipe nothing new
        union |= wiped
        acc.update(0.02 * k, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), wiped=wiped)
        pct = acc.metrics()["wiped_surface_pct"]
        assert pct == wiped_surface_pct(union, pattern)
        seen.add(pct)
    assert len(seen) > 5  # the percentage did change along the way
    acc.reset()
    acc.update(0.0, np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), wiped=np.zeros(40, bool))
    assert acc.metrics()["wiped_surface_pct"] == 0.0


def test_profile_accounts_for_the_step():
    from bimanual_gym.benchmark import profile

    result = profile("bimanual_gym/BoxPickPlace-v0", seed=0, repeats=1)
    names = ("decode", "autonomy", "command", "evaluate", "feedback", "observe", "info")
    assert tuple(result.stages) == names
    assert all(t > 0.0 for t in result.stages.values())
    # The stages are parts of the step; the physics is most of the rest.
    assert sum(result.stages.values()) < result.env_step_s
    assert result.env_step_s - sum(result.stages.values()) > 0.5 * result.raw_step_s
    assert "Python per step" in result.table()
