"""What a simulated operator perceives: vision of the scene through a noise model, and
proprioception of its own hands.

A person at the workcell does not read ``data.xpos``. They look at the scene; each fixation
returns a position estimate whose error grows with viewing distance (along the line of sight)
and with the point's eccentricity from the gaze (across it), and what they know lags the world
by the visuomotor delay and is refreshed once per fixation. Simulated operators get every fact
about the scene through this module, so the perception is the same code whatever the
condition (assistance on or off, dual- or single-arm strategy).

The scene itself is read once, by name, from the task's public observation
(:func:`scene_truth`: ``box/pos``, ``goal/pos``, ... as listed in
``env.task.observation_layout``): that is the world in front of the operator's eyes. Only a
:class:`Vision` turns it into what the operator knows.

Sources of the default values (:class:`VisionParams`):

* depth (along the line of sight): standard deviation 2 % of the viewing distance. Cutting &
  Vishton 1995 (*Perceiving layout and knowing distances*, in Epstein & Rogers (eds.),
  Perception of Space and Motion, Fig. 1) put the depth-discrimination thresholds of the cues
  available within arm's reach to a few metres (binocular disparity, convergence, height in
  the visual field, relative size, occlusion) between about 0.1 % and 10 % of the distance;
  2 % is our choice within that range for absolute distance with all cues combined.
* direction (across the line of sight): standard deviation 0.1° at the fovea plus 2 % of the
  point's eccentricity from the gaze. Positional uncertainty grows about linearly with
  eccentricity (Levi, Klein & Aitsebaomo 1985, *Vernier acuity, crowding and cortical
  magnification*, Vision Res. 25:963; White, Levi & Aitsebaomo 1992, *Spatial localization
  without visual references*, Vision Res. 32:513, where the localisation error is a few
  percent of the eccentricity).
* things resting on a known surface (the box on the table, the areas drawn on it): their
  distance is judged from the angular declination of the line of sight below the horizon
  (Ooi, Wu & He 2001, *Distance determined by the angular declination below the horizon*,
  Nature 414:197), so :meth:`Vision.see_on_plane` intersects the seen direction with the
  surface instead of using the depth estimate.
* visuomotor delay 0.1 s: the latency of on-line corrections to a displaced target in reaching
  (Saunders & Knill 2003, *Humans use continuous visual feedback from the hand to control fast
  reaching movements*, Exp. Brain Res. 152:341: 100-150 ms).
* one new estimate per fixation, every 0.3 s: mean fixation duration in real-world scene
  viewing (Henderson 2003, *Human gaze control during real-world scene perception*, Trends
  Cogn. Sci. 7:498: about 300 ms).
* the eye: standing behind the robots' base line and looking over them, as the user in 000
  Fig. 5, 0.6 m behind the bases and 0.8 m above the table top (our choice; 000 gives no
  distances).

Proprioception (:func:`own_hand_poses`): the operator's hands start the session in the posture
the interface maps onto the robots' home (000 §IV-A: the operator starts in that posture).
That is where the hands physically are, so a plan starting from it starts from the truth; the
errors of executing a plan are the motor noise and the hands' separation drift of
:mod:`bimanual_gym.policies.human_model`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

# Our choice (module docstring): the operator's eyes in the box tasks' world frame [m].
EYE_POS_M = (-0.6, 0.0, 0.8)


@dataclass(frozen=True)
class VisionParams:
    """How precisely and how often a person sees positions. Distances [m], angles [rad],
    times [s]; sources in the module docstring."""

    eye_pos: tuple[float, float, float] = EYE_POS_M
    depth_fraction: float = 0.02  # depth std / viewing distance
    direction_floor_rad: float = math.radians(0.1)  # direction std at the fovea
    eccentricity_fraction: float = 0.02  # direction std added per rad of eccentricity
    delay_s: float = 0.1
    fixation_s: float = 0.3

    def __post_init__(self) -> None:
        if len(self.eye_pos) != 3 or not all(math.isfinite(v) for v in self.eye_pos):
            raise ValueError(f"VisionParams.eye_pos must be 3 finite numbers, got {self.eye_pos}")
        for name in ("depth_fraction", "direction_floor_rad", "eccentricity_fraction", "delay_s"):
            if not getattr(self, name) >= 0.0:
                raise ValueError(f"VisionParams.{name} must be >= 0, got {getattr(self, name)}")
        if not self.fixation_s > 0.0:
            raise ValueError(f"VisionParams.fixation_s must be > 0, got {self.fixation_s}")


class Vision:
    """One observer's eyes: noisy position estimates of points in the world frame."""

    def __init__(self, params: VisionParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.eye = np.asarray(params.eye_pos, dtype=float)

    def std(self, point: np.ndarray, gaze: np.ndarray | None = None) -> tuple[float, float]:
        """(depth std [m], direction std [rad]) of seeing ``point`` while fixating ``gaze``
        (``point`` itself when None: eccentricity 0)."""
        p = self.params
        ray = np.asarray(point, float) - self.eye
        distance = float(np.linalg.norm(ray))
        eccentricity = 0.0
        if gaze is not None:
            g = np.asarray(gaze, float) - self.eye
            cos = float(np.dot(ray, g) / max(distance * np.linalg.norm(g), 1e-12))
            eccentricity = math.acos(min(1.0, max(-1.0, cos)))
        return (
            p.depth_fraction * distance,
            p.direction_floor_rad + p.eccentricity_fraction * eccentricity,
        )

    def see(self, point: np.ndarray, gaze: np.ndarray | None = None) -> np.ndarray:
        """One fixation's estimate of ``point`` [m]: an error along the line of sight with the
        depth std, and one across it with the direction std times the distance."""
        return self._seen(np.asarray(point, float), gaze, depth=True)

    def see_on_plane(
        self, point: np.ndarray, plane_z: float, gaze: np.ndarray | None = None
    ) -> np.ndarray:
        """One fixation's estimate of a ``point`` known to lie at height ``plane_z`` [m]: the
        seen direction (direction noise only) intersected with that horizontal plane."""
        point = np.asarray(point, float)
        seen = self.see_direction(point, gaze)
        ray = seen - self.eye
        if abs(ray[2]) < 1e-9 or (plane_z - self.eye[2]) / ray[2] <= 0.0:
            return self.see(point, gaze)  # the plane is not below (or above) the line of sight
        return self.eye + ray * (plane_z - self.eye[2]) / ray[2]

    def see_direction(self, point: np.ndarray, gaze: np.ndarray | None = None) -> np.ndarray:
        """``point`` seen with the direction error only (at its true distance)."""
        return self._seen(np.asarray(point, float), gaze, depth=False)

    def _seen(self, point: np.ndarray, gaze: np.ndarray | None, depth: bool) -> np.ndarray:
        ray = point - self.eye
        distance = float(np.linalg.norm(ray))
        if distance < 1e-9:
            return point.copy()
        depth_std, direction_std = self.std(point, gaze)
        u = ray / distance
        # Two unit vectors across the line of sight.
        helper = np.array([0.0, 0.0, 1.0]) if abs(u[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
        a = np.cross(u, helper)
        a /= np.linalg.norm(a)
        b = np.cross(u, a)
        e = self.rng.standard_normal(3)
        across = distance * math.tan(direction_std)
        along = depth_std * e[0] if depth else 0.0
        return point + along * u + across * (e[1] * a + e[2] * b)


class VisualTracker:
    """A point watched over time: a new fixation every ``fixation_s``, each one seeing the
    world as it was ``delay_s`` earlier; between fixations the last estimate is held.

    Feed it the true position each step (``update(t, point)``); it keeps the history it needs
    for the delay and returns what the operator knows at ``t``.
    """

    def __init__(self, vision: Vision) -> None:
        self.vision = vision
        self._history: list[tuple[float, np.ndarray]] = []
        self._next_fixation = 0.0
        self.estimate: np.ndarray | None = None

    def update(self, t: float, point: np.ndarray, gaze: np.ndarray | None = None) -> np.ndarray:
        p = self.vision.params
        self._history.append((t, np.asarray(point, float).copy()))
        # Keep only what the delay can still reach back to (plus one sample before it).
        while len(self._history) > 1 and self._history[1][0] <= t - p.delay_s:
            self._history.pop(0)
        if self.estimate is None or t >= self._next_fixation - 1e-9:
            seen = self._history[0][1]
            for when, past in self._history:
                if when <= t - p.delay_s + 1e-9:
                    seen = past
            self.estimate = self.vision.see(seen, gaze)
            self._next_fixation = t + p.fixation_s
        return self.estimate


def scene_truth(env, names: Sequence[str]) -> dict[str, np.ndarray]:
    """The named groups of the task's observation (``box/pos``, ``goal/pos``, ...): the scene
    in front of the operator, before any perception. Unknown names fail with the list."""
    layout = env.task.observation_layout
    have = [g.name for g in layout.groups]
    missing = [n for n in names if n not in have]
    if missing:
        raise KeyError(f"task {env.task.name!r} shows no {missing}; it shows: {have}")
    values = env.task.observe(env.data)
    return {n: np.array(values[layout.slice(n)], dtype=float) for n in names}


def glance(
    env, vision: Vision, names: Sequence[str], resting_z: Mapping[str, float] | None = None
) -> dict[str, np.ndarray]:
    """Look at each named point of the scene in turn (each fixated: eccentricity 0) and
    return what was seen; a point named in ``resting_z`` is known to rest at that height
    (:meth:`Vision.see_on_plane`). The scene is at rest when the operator plans, so the delay
    does not matter here; :class:`VisualTracker` models it for moving things."""
    truth = scene_truth(env, names)
    resting_z = resting_z or {}
    return {
        n: vision.see_on_plane(v, resting_z[n]) if n in resting_z else vision.see(v)
        for n, v in truth.items()
    }


def own_hand_poses(env) -> Mapping[str, tuple[np.ndarray, np.ndarray]]:
    """Where the operator's hands are at the start: the posture mapped onto the robots' home
    (module docstring), positions [m] and orientations (quaternions wxyz)."""
    return env.task.home_hand_poses
