"""The bin's pose from Justin's head camera (004 §VI-B): a depth point cloud, pose hypotheses
from sampled point triples (eq. 6) and mean-shift clustering of the hypotheses (eq. 7-9).

Stand-ins and simplifications (ours), each for a reason:

* **Range data**: MuJoCo's rendered depth from the head camera (robots/justin.py, camera
  ``head``), with Gaussian noise of a stated standard deviation, back-projected through the
  camera's intrinsics: it stands in for 004 §VI-A's MWMF stereo matching, whose output is the
  same kind of data (range points). The robot's own pixels are dropped (self-filtering: the
  robot knows where its links are; MuJoCo's segmentation image stands in for projecting its
  model into the view), and so are points at or below the table top (+1 cm) or off the table
  (a known support plane: 004 matches models against the whole scene).
* **Model**: points on the bin's outer wall and top face (the geom is a closed cylinder),
  uniform by area.
* **Eq. 6**: model triples are tabulated once by their three side lengths (a hash grid of
  cell ``congruence_m``); each sampled data triple is paired with every tabulated model triple
  whose sides all lie within ``congruence_m`` of its own ("nearly congruent"), and each pair
  gives the least-squares rigid transform (Arun, Huang & Blostein 1987: the SVD solution of
  eq. 6, the problem 004's [30] solves).
* **Parameter space**: the bin is symmetric about its axis, so there is no yaw to find; a
  hypothesis becomes its centre t (translation) and its axis' horizontal components
  a = (R e_z)_{x,y} (rotation; |a| = sin(tilt)), where yaw-turned hypotheses coincide: not
  004's Haar-uniform SE(3) parameters, which need a yaw.
* **Prior**: hypotheses tilted more than ``max_tilt_rad`` (45°: a bin tilted further has
  tipped, a failure of the task) are dropped.
* **Eq. 7-9**: mean-shift with the unit-step kernel u and fixed radii ``r_trans``, ``r_rot``
  (004 adapts them to the local density), started from the hypothesis with the most
  neighbours among ``seeds`` random ones (004's "coarse density estimate").

Accuracy (tests/test_bin_vision.py), 2 mm of depth noise, 96 x 72 pixels: over 15 placements
(at rest at either end of the table, tilted up to 15° and lifted) the centre's error has a
median of 0.7 cm and the axis' 0.75°, but the worst were 4.0 cm and 12.6° (a cluster of few
hypotheses: 13-15 against 25-35 where it is right); about 1.5 s per estimate on one core. Used
by wrappers/bin_grasp_assist.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from bimanual_gym.envs.bin_carry import (
    BIN_HEIGHT_M,
    BIN_RADIUS_M,
    TABLE_CENTER_X,
    TABLE_HALF,
    TABLE_TOP_Z,
)

HEAD_CAMERA = "head"
_OFFSETS = [(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)]


@dataclass(frozen=True)
class BinVisionConfig:
    """The estimator's parameters [m, rad, pixels] (ours, module docstring)."""

    width: int = 96
    height: int = 72
    depth_noise_m: float = 0.002  # std of the rendered depth's noise
    model_points: int = 3000
    model_triples: int = 300000
    data_triples: int = 3000
    min_span_m: float = 0.08  # every side of a sampled triple at least this (well posed)
    congruence_m: float = 0.005
    r_trans: float = 0.02  # eq. 8's r_trans
    r_rot: float = 0.08  # eq. 8's r_rot, on |Δa| (about 4.6° of tilt)
    # Hypotheses tilted further are dropped: a bin tilted past 45° has tipped (a failure of the
    # task, envs/bin_carry.py), so the bin to be grasped is within it (a prior, ours).
    max_tilt_rad: float = math.radians(45.0)
    seeds: int = 500
    iterations: int = 30

    def __post_init__(self) -> None:
        if not self.depth_noise_m >= 0.0:
            raise ValueError("BinVisionConfig.depth_noise_m must be >= 0")
        for name in ("min_span_m", "congruence_m", "r_trans", "r_rot"):
            if not getattr(self, name) > 0.0:
                raise ValueError(f"BinVisionConfig.{name} must be > 0")
        for name in ("width", "height", "model_points", "model_triples", "data_triples", "seeds"):
            if not getattr(self, name) >= 1:
                raise ValueError(f"BinVisionConfig.{name} must be >= 1")


@dataclass(frozen=True)
class BinPose:
    """An estimate: the bin's centre [m] (world), its axis (unit, world), and how many
    hypotheses the final cluster holds."""

    center: np.ndarray
    axis: np.ndarray
    support: int

    @property
    def tilt_rad(self) -> float:
        return math.acos(max(-1.0, min(1.0, float(self.axis[2]))))


def depth_point_cloud(
    renderer: mujoco.Renderer,
    model: mujoco.MjModel,
    data: mujoco.MjData,
    noise_m: float,
    rng: np.random.Generator,
    camera: str = HEAD_CAMERA,
    robot_root: str = "torso/base",
) -> np.ndarray:
    """World points (n, 3) of ``camera``'s depth image with Gaussian depth noise [m], the
    robot's own pixels (the tree under ``robot_root``) left out."""
    renderer.update_scene(data, camera=camera)
    renderer.enable_depth_rendering()
    depth = renderer.render().astype(float)
    renderer.disable_depth_rendering()
    renderer.enable_segmentation_rendering()
    seg = renderer.render()[..., 0]
    renderer.disable_segmentation_rendering()
    robot = model.body(robot_root).id
    depth[np.isin(seg, np.flatnonzero(model.body_rootid[model.geom_bodyid] == robot))] = np.inf
    h, w = depth.shape
    cam = model.camera(camera).id
    f = 0.5 * h / math.tan(0.5 * math.radians(model.cam_fovy[cam]))
    v, u = np.mgrid[0:h, 0:w]
    valid = depth < 0.99 * model.stat.extent * model.vis.map.zfar  # False for inf (the robot)
    z = depth[valid] + rng.normal(0.0, noise_m, int(valid.sum()))
    # Camera frame: x right, y up, looking along -z (MuJoCo's); depth is along the axis.
    rays = np.stack(
        [(u[valid] + 0.5 - 0.5 * w) / f, -(v[valid] + 0.5 - 0.5 * h) / f, -np.ones(z.size)],
        axis=1,
    )
    return data.cam_xpos[cam] + (rays * z[:, None]) @ data.cam_xmat[cam].reshape(3, 3).T


def bin_candidates(points: np.ndarray) -> np.ndarray:
    """The points above the table top and over it (the support plane removed)."""
    keep = (
        (points[:, 2] > TABLE_TOP_Z + 0.01)
        & (np.abs(points[:, 0] - TABLE_CENTER_X) < TABLE_HALF[0])
        & (np.abs(points[:, 1]) < TABLE_HALF[1])
    )
    return points[keep]


def bin_model_points(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` points on the bin's wall and top face, uniform by area, in the bin's frame [m]."""
    r, h = BIN_RADIUS_M, BIN_HEIGHT_M
    wall, top = 2 * math.pi * r * h, math.pi * r * r
    n_wall = round(n * wall / (wall + top))
    phi = rng.uniform(0.0, 2 * math.pi, n_wall)
    wall_pts = np.stack([r * np.cos(phi), r * np.sin(phi), rng.uniform(-h / 2, h / 2, n_wall)], 1)
    rho = r * np.sqrt(rng.uniform(0.0, 1.0, n - n_wall))
    psi = rng.uniform(0.0, 2 * math.pi, n - n_wall)
    top_pts = np.stack([rho * np.cos(psi), rho * np.sin(psi), np.full(n - n_wall, h / 2)], 1)
    return np.vstack([wall_pts, top_pts])


def rigid_fit(model_pts: np.ndarray, data_pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """004 eq. 6 for a batch of triples (n, 3, 3): the (R, t) minimising Σ_i |R m_i + t -
    d_i|² (Arun et al.'s SVD solution, a reflection turned into a rotation)."""
    mc, dc = model_pts.mean(axis=1, keepdims=True), data_pts.mean(axis=1, keepdims=True)
    cov = np.einsum("nij,nik->njk", model_pts - mc, data_pts - dc)
    u, _, vt = np.linalg.svd(cov)
    v = np.transpose(vt, (0, 2, 1))
    sign = np.sign(np.linalg.det(v @ np.transpose(u, (0, 2, 1))))
    fix = np.broadcast_to(np.eye(3), (len(sign), 3, 3)).copy()
    fix[:, 2, 2] = np.where(sign == 0.0, 1.0, sign)
    rot = v @ fix @ np.transpose(u, (0, 2, 1))
    return rot, dc[:, 0] - np.einsum("nij,nj->ni", rot, mc[:, 0])


def _triples(points: np.ndarray, count: int, min_span: float, rng: np.random.Generator):
    """Up to ``count`` random point triples (n, 3, 3) with every side above ``min_span``,
    and their sides (|p0 p1|, |p1 p2|, |p2 p0|)."""
    p = points[rng.integers(0, len(points), (4 * count, 3))]
    sides = np.stack(
        [np.linalg.norm(p[:, a] - p[:, b], axis=1) for a, b in ((0, 1), (1, 2), (2, 0))], 1
    )
    ok = sides.min(axis=1) > min_span
    return p[ok][:count], sides[ok][:count]


def mean_shift(
    params: np.ndarray, r_trans: float, r_rot: float, seeds: int, iterations: int, rng
) -> tuple[np.ndarray, int]:
    """004 eq. 7-9 on parameters (n, 5) = (t, a): from the densest of ``seeds`` random
    hypotheses, the mean of those within r_trans and r_rot of the estimate (u of eq. 9 on
    each subspace, eq. 8's product), until it stops moving. Returns (estimate, support)."""
    trans, rot = params[:, :3], params[:, 3:]

    def within(p: np.ndarray) -> np.ndarray:
        return (np.linalg.norm(trans - p[:3], axis=1) < r_trans) & (
            np.linalg.norm(rot - p[3:], axis=1) < r_rot
        )

    starts = params[rng.choice(len(params), min(seeds, len(params)), replace=False)]
    estimate = starts[int(np.argmax([within(p).sum() for p in starts]))]
    for _ in range(iterations):
        members = within(estimate)
        new = params[members].mean(axis=0)  # eq. 7
        if np.allclose(new, estimate, atol=1e-7):
            break
        estimate = new
    return estimate, int(within(estimate).sum())


class BinPoseEstimator:
    """The estimator of the module docstring; the model triples are tabulated once here."""

    def __init__(self, config: BinVisionConfig | None = None, seed: int = 0) -> None:
        self.config = c = config or BinVisionConfig()
        rng = np.random.default_rng(seed)
        model = bin_model_points(c.model_points, rng)
        self._model_triples, self._model_sides = _triples(model, c.model_triples, c.min_span_m, rng)
        table: dict[tuple[int, int, int], list[int]] = {}
        cells = np.floor(self._model_sides / c.congruence_m).astype(np.int64).tolist()
        for i, key in enumerate(cells):
            table.setdefault(tuple(key), []).append(i)
        self._table = {k: np.array(v) for k, v in table.items()}

    def hypotheses(self, points: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Eq. 6's pose hypotheses (n, 5) = (centre, axis_x, axis_y) from scene points."""
        c = self.config
        data = bin_candidates(points)
        if len(data) < 20:
            raise ValueError(f"only {len(data)} points over the table: the bin is not in view")
        d_trip, d_sides = _triples(data, c.data_triples, c.min_span_m, rng)
        pairs_d, pairs_m = [], []
        for i, (sides, cell) in enumerate(
            zip(d_sides, np.floor(d_sides / c.congruence_m).astype(np.int64).tolist(), strict=True)
        ):
            near = [
                self._table[key]
                for key in ((cell[0] + a, cell[1] + b, cell[2] + d) for a, b, d in _OFFSETS)
                if key in self._table
            ]
            if not near:
                continue
            cand = np.concatenate(near)
            close = cand[np.abs(self._model_sides[cand] - sides).max(axis=1) < c.congruence_m]
            pairs_d += [i] * len(close)
            pairs_m += close.tolist()
        if len(pairs_d) < 5:
            raise ValueError("too few pose hypotheses: no nearly congruent triples")
        rot, t = rigid_fit(self._model_triples[pairs_m], d_trip[pairs_d])
        upright = rot[:, 2, 2] > math.cos(c.max_tilt_rad)  # axis up, within the prior
        return np.concatenate([t[upright], rot[upright][:, :2, 2]], axis=1)

    def estimate(self, points: np.ndarray, rng: np.random.Generator) -> BinPose:
        c = self.config
        params = self.hypotheses(points, rng)
        best, support = mean_shift(params, c.r_trans, c.r_rot, c.seeds, c.iterations, rng)
        a = best[3:5]
        axis = np.array([a[0], a[1], math.sqrt(max(0.0, 1.0 - float(a @ a)))])
        return BinPose(center=best[:3].copy(), axis=axis, support=support)
