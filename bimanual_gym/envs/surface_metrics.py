"""Operator-performance metrics of the whiteboard tasks, 003 §V-A (eq. 16-29).

Batch functions of recorded trajectories, and :class:`SurfaceMetrics`, a streaming accumulator
an env updates every step and reads ``info["metrics"]`` from; both give the same numbers.

Inputs, per sample k (times t_k [s], strictly increasing): the tool's position [m] and unit
quaternion (wxyz) in the robot base frame CS0 — the whiteboard in T1, the eraser in T2 — and for
T2 the F/T force [N] and torque [Nm] in the sensor frame after gravity compensation, the
whiteboard's quaternion, and which cells of the painted pattern are wiped.

Readings of 003 where it is ambiguous or silent (each tested):

* **Trial window.** t_i is the first sample (003: the test starts when the user first presses the
  deadman, so the env starts feeding samples then); Δt = min(t_f − t_i, t_max) (eq. 16), and
  every other metric uses only the trial up to t_i + Δt: later samples are ignored, and an
  interval crossing t_i + t_max is cut there.
* **Velocity** (eq. 20-21): finite differences of the recorded poses — the chord velocity
  (p_k − p_{k−1}) / (t_k − t_{k−1}) and the angular velocity rotvec(q_k ⊗ q_{k−1}*) / (t_k −
  t_{k−1}) (world frame), each at the interval's midpoint. **Jerk** (eq. 22-23: j = d²v/dt²):
  the second divided difference of those velocities over three consecutive midpoints, ×2. A
  constant velocity gives zero jerk exactly; on a uniform grid a cubic position gives its jerk
  exactly.
* **Mean normalized combined error** (eq. 19): the sample mean over the N samples, normalised by
  003's constants e_p(0) = 0.66 m and e_o(0) = 2.34 rad (not the trial's own initial errors), so
  that numbers compare with 003 Fig. 9d.
* **Orientation error** (eq. 18): arccos(2⟨q_d, q_w⟩² − 1), in [0, π], the angle of the rotation
  between the two (q and −q agree).
* **Contact** (eq. 24-26 are "only computed when both surfaces are in contact"): the env's mask
  when it gives one, else F_z < 0 (003 §VI-B: "0 > F_z ... means there is contact"; 003's force
  convention: compression negative along the sensor's z axis). Mean force and torque average
  ‖F‖ and ‖T‖ over contact samples; **max force** (eq. 26, "F_z the magnitude of the force ...
  along the F/T sensor's local z axis") is max |F_z| over contact samples. 0 without contact.
* **Time of bounded force** (eq. 27): the time with F_z ∈ [−15, −5] N (compression of 5 to 15
  N), the signal taken piecewise linear between samples (threshold crossings interpolated), so a
  ramp gives its exact time in bounds; likewise **bounded alignment** (eq. 28-29) with a(t) =
  B_w · B_e < −0.99 (003 writes p(t) there; the text defines a). Both as % of Δt.
* **Wiped surface** (003 §V-A has no equation: the experimenter graded it by eye): 100 × the
  fraction of the pattern's cells wiped at any sample of the trial (a wiped cell stays clean).
* A metric whose inputs were never given (force in T1, say) reads 0.0, like
  :class:`~bimanual_gym.envs.metrics.RunningStats`: NaN would make equal episodes compare unequal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.geometry import quat_dot_angle, quat_z_axis, rotvec_between, rpy_to_quat_wxyz

# 003 §V: "the maximum time to carry out any task trial was set to t_max = 150 s".
T_MAX_S = 150.0
# 003 eq. 19: "e_p(0) = 0.66 m is the initial position error, and e_o(0) = 2.34 rad".
EP0_M = 0.66
EO0_RAD = 2.34
# 003 §IV-A.2 / eq. 27: absolute force above 5 N to wipe, below 15 N not to detach the board.
FORCE_BOUNDS_N = (5.0, 15.0)
# 003 eq. 29: surfaces parallel when a(t) < -0.99.
ALIGNMENT_THRESHOLD = -0.99
# 003 §V: T1 target p_d = [0.613 -0.022 0.201] m, o_d = [2.5 -0.5 -0.7] rad (read as roll,
# pitch, yaw: geometry.rpy_to_quat_wxyz).
T1_TARGET_POS_M = (0.613, -0.022, 0.201)
T1_TARGET_RPY_RAD = (2.5, -0.5, -0.7)

METRIC_KEYS = (
    "duration_s",
    "final_position_error_m",
    "final_orientation_error_rad",
    "mean_normalized_error",
    "max_linear_velocity_m_s",
    "max_angular_velocity_rad_s",
    "max_linear_jerk_m_s3",
    "max_angular_jerk_rad_s3",
    "wiped_surface_pct",
    "mean_force_n",
    "mean_torque_nm",
    "max_force_n",
    "bounded_force_pct",
    "bounded_alignment_pct",
)


# Which metrics 003 computes in which task (§V-A: "only in T1" / "only in T2"; Figs. 9, 11, 13).
T1_METRIC_KEYS = METRIC_KEYS[:8]
T2_METRIC_KEYS = (
    "duration_s",
    "max_linear_jerk_m_s3",
    "max_angular_jerk_rad_s3",
    *METRIC_KEYS[8:],
)


def _t1_target_quat() -> tuple[float, ...]:
    return tuple(float(v) for v in rpy_to_quat_wxyz(np.array(T1_TARGET_RPY_RAD)))


@dataclass(frozen=True)
class SurfaceMetricsConfig:
    """Constants of the metrics, defaults from 003 §V (see the module constants).

    ``t_max_s`` [s]; ``ep0_m`` [m] and ``eo0_rad`` [rad] normalise eq. 19; ``force_bounds_n``
    (low, high) [N], compression magnitudes of eq. 27; ``alignment_threshold`` of eq. 29 [-];
    ``target_pos_m`` [m] and ``target_quat_wxyz`` the T1 target pose in CS0.
    """

    t_max_s: float = T_MAX_S
    ep0_m: float = EP0_M
    eo0_rad: float = EO0_RAD
    force_bounds_n: tuple[float, float] = FORCE_BOUNDS_N
    alignment_threshold: float = ALIGNMENT_THRESHOLD
    target_pos_m: tuple[float, float, float] = T1_TARGET_POS_M
    target_quat_wxyz: tuple[float, float, float, float] = _t1_target_quat()

    def __post_init__(self) -> None:
        for name in ("t_max_s", "ep0_m", "eo0_rad"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        lo, hi = self.force_bounds_n
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 <= lo < hi):
            raise ValueError(f"force_bounds_n must satisfy 0 <= low < high, got {(lo, hi)!r}")
        if not -1.0 <= self.alignment_threshold <= 1.0:
            raise ValueError(
                f"alignment_threshold must lie in [-1, 1], got {self.alignment_threshold}"
            )
        pos = np.asarray(self.target_pos_m, dtype=float)
        if pos.shape != (3,) or not np.all(np.isfinite(pos)):
            raise ValueError(f"target_pos_m must be 3 finite numbers, got {self.target_pos_m!r}")
        quat = np.asarray(self.target_quat_wxyz, dtype=float)
        if quat.shape != (4,) or not abs(float(np.linalg.norm(quat)) - 1.0) < 1e-6:
            raise ValueError(f"target_quat_wxyz must be a unit quaternion, got {quat!r}")


# --- Per-metric functions (003 eq. 16-29) ------------------------------------------------------


def duration(t: np.ndarray, t_max_s: float = T_MAX_S) -> float:
    """Δt = min(t_f − t_i, t_max) [s], 003 eq. 16."""
    t = np.asarray(t, dtype=float)
    return float(min(t[-1] - t[0], t_max_s))


def position_error(pos_m: np.ndarray, target_pos_m: np.ndarray) -> np.ndarray:
    """e_p(t) = ‖p_d − p_w(t)‖ [m], 003 eq. 17; ``pos_m`` (N, 3) → (N,)."""
    return np.linalg.norm(np.asarray(target_pos_m, dtype=float) - pos_m, axis=-1)


def orientation_error(quat_wxyz: np.ndarray, target_quat_wxyz: np.ndarray) -> np.ndarray:
    """e_o(t) = arccos(2⟨q_d, q_w⟩² − 1) [rad], 003 eq. 18; ``quat_wxyz`` (N, 4) → (N,)."""
    q = np.asarray(quat_wxyz, dtype=float)
    angle = quat_dot_angle(q, target_quat_wxyz)
    return angle if q.ndim > 1 else np.float64(angle)


def mean_normalized_error(
    e_p: np.ndarray, e_o: np.ndarray, ep0_m: float = EP0_M, eo0_rad: float = EO0_RAD
) -> float:
    """(1/N) Σ (0.5 e_p/e_p(0) + 0.5 e_o/e_o(0)) [-], 003 eq. 19; 0.0 for no samples."""
    e = 0.5 * np.asarray(e_p) / ep0_m + 0.5 * np.asarray(e_o) / eo0_rad
    return float(np.mean(e)) if e.size else 0.0


def linear_velocity(t: np.ndarray, pos_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(interval midpoints [s], (N−1,); chord velocities [m/s], (N−1, 3))."""
    t = np.asarray(t, dtype=float)
    dt = t[1:] - t[:-1]
    return 0.5 * (t[1:] + t[:-1]), (pos_m[1:] - pos_m[:-1]) / dt[:, None]


def angular_velocity(t: np.ndarray, quat_wxyz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(interval midpoints [s], (N−1,); world-frame angular velocities [rad/s], (N−1, 3)).

    ω_k = rotvec(q_k ⊗ q_{k−1}*) / (t_k − t_{k−1}): exact for a constant angular velocity whose
    rotation per sample is below π.
    """
    t = np.asarray(t, dtype=float)
    dt = t[1:] - t[:-1]
    w = np.array([rotvec_between(quat_wxyz[k], quat_wxyz[k - 1]) for k in range(1, len(t))])
    return 0.5 * (t[1:] + t[:-1]), w.reshape(-1, 3) / dt[:, None]


def second_derivative(t_mid: np.ndarray, v: np.ndarray) -> np.ndarray:
    """d²v/dt² by 2 × the second divided difference over consecutive samples, (M−2, 3).

    The jerk of 003 eq. 22-23 from the velocities of :func:`linear_velocity` and
    :func:`angular_velocity`.
    """
    m = np.asarray(t_mid, dtype=float)
    if len(m) < 3:
        return np.zeros((0, 3))
    d = (v[1:] - v[:-1]) / (m[1:] - m[:-1])[:, None]
    return 2.0 * (d[1:] - d[:-1]) / (m[2:] - m[:-2])[:, None]


def max_norm(x: np.ndarray) -> float:
    """max_t ‖x(t)‖ of 003 eq. 20-23; 0.0 for no samples."""
    x = np.asarray(x, dtype=float)
    return float(np.max(np.linalg.norm(x, axis=-1))) if len(x) else 0.0


def wiped_surface_pct(wiped: np.ndarray, pattern: np.ndarray | None = None) -> float:
    """Percentage of the pattern's cells that are wiped, S ∈ [0, 100] (003 §V-A).

    Args:
        wiped: bool mask of wiped cells, any shape.
        pattern: bool mask of the painted cells, same shape (default: every cell).
    """
    wiped = np.asarray(wiped, dtype=bool)
    pattern = np.ones_like(wiped) if pattern is None else np.asarray(pattern, dtype=bool)
    if pattern.shape != wiped.shape:
        raise ValueError(f"pattern shape {pattern.shape} != wiped shape {wiped.shape}")
    total = int(np.count_nonzero(pattern))
    return 100.0 * int(np.count_nonzero(wiped & pattern)) / total if total else 0.0


def contact_from_force(force_n: np.ndarray) -> np.ndarray:
    """Contact when F_z < 0 (compression, 003 §VI-B); ``force_n`` (N, 3) → bool (N,)."""
    return np.asarray(force_n, dtype=float)[..., 2] < 0.0


def mean_norm_in_contact(x: np.ndarray, contact: np.ndarray) -> float:
    """Mean of ‖x(t)‖ over contact samples: F_mean (003 eq. 24), T_mean (eq. 25); 0.0 if none."""
    x = np.asarray(x, dtype=float)[np.asarray(contact, dtype=bool)]
    return float(np.mean(np.linalg.norm(x, axis=-1))) if len(x) else 0.0


def max_force(force_n: np.ndarray, contact: np.ndarray) -> float:
    """F_max = max |F_z(t)| over contact samples [N], 003 eq. 26; 0.0 if none."""
    fz = np.asarray(force_n, dtype=float)[np.asarray(contact, dtype=bool), 2]
    return float(np.max(np.abs(fz))) if len(fz) else 0.0


def alignment(board_quat_wxyz: np.ndarray, tool_quat_wxyz: np.ndarray) -> np.ndarray:
    """a(t) = B_w(t) · B_e(t), the dot product of the two frames' z axes, 003 eq. 28, (N,)."""
    return np.array(
        [_alignment(qw, qe) for qw, qe in zip(board_quat_wxyz, tool_quat_wxyz, strict=True)]
    )


def _alignment(board_quat_wxyz: np.ndarray, tool_quat_wxyz: np.ndarray) -> float:
    """z_board · z_tool (003 eq. 28), each z its quaternion's frame z axis."""
    b, t = quat_z_axis(board_quat_wxyz), quat_z_axis(tool_quat_wxyz)
    return b[0] * t[0] + b[1] * t[1] + b[2] * t[2]


def _interval_time_within(
    t0: np.ndarray, t1: np.ndarray, x0: np.ndarray, x1: np.ndarray, lo: float, hi: float, t_end
) -> np.ndarray:
    """Time [s] of each interval [t0, t1] (cut at t_end) during which the linear interpolation
    of x from x0 to x1 lies in [lo, hi]. Vectorised; scalars work too."""
    # numpy scalars, not Python floats: a flat interval (dx = 0) must give inf, not raise.
    t0, t1, x0, x1 = (np.asarray(v, dtype=np.float64) for v in (t0, t1, x0, x1))
    dx = x1 - x0
    span = t1 - t0
    s_end = np.clip((t_end - t0) / span, 0.0, 1.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        s_lo, s_hi = (lo - x0) / dx, (hi - x0) / dx
    inside_flat = (x0 >= lo) & (x0 <= hi)
    s_a = np.where(dx == 0.0, np.where(inside_flat, 0.0, 1.0), np.minimum(s_lo, s_hi))
    s_b = np.where(dx == 0.0, np.where(inside_flat, 1.0, 0.0), np.maximum(s_lo, s_hi))
    frac = np.clip(s_b, 0.0, s_end) - np.clip(s_a, 0.0, s_end)
    return np.maximum(frac, 0.0) * span


def _interval_time_within_scalar(
    t0: float, t1: float, x0: float, x1: float, lo: float, hi: float, t_end: float
) -> float:
    """:func:`_interval_time_within` for one interval, on Python floats (the streaming path:
    numpy's per-call overhead is 50x the arithmetic here)."""
    span = t1 - t0
    s_end = min(max((t_end - t0) / span, 0.0), 1.0)
    dx = x1 - x0
    if dx == 0.0:
        s_a, s_b = (0.0, 1.0) if lo <= x0 <= hi else (1.0, 0.0)
    else:
        s_lo, s_hi = (lo - x0) / dx, (hi - x0) / dx
        s_a, s_b = min(s_lo, s_hi), max(s_lo, s_hi)
    frac = min(max(s_b, 0.0), s_end) - min(max(s_a, 0.0), s_end)
    return max(frac, 0.0) * span


def time_within(
    t: np.ndarray, x: np.ndarray, lo: float, hi: float, t_max_s: float = math.inf
) -> float:
    """Time [s] during which x(t), linear between samples, lies in [lo, hi], up to t_0 + t_max."""
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(t) < 2:
        return 0.0
    times = _interval_time_within(t[:-1], t[1:], x[:-1], x[1:], lo, hi, t[0] + t_max_s)
    return float(np.sum(times))


def bounded_force_pct(
    t: np.ndarray,
    force_n: np.ndarray,
    bounds_n: tuple[float, float] = FORCE_BOUNDS_N,
    t_max_s: float = T_MAX_S,
) -> float:
    """t_b% = 100 t_b / Δt with t_b the time with F_z ∈ [−high, −low], 003 eq. 27."""
    lo, hi = bounds_n
    fz = np.asarray(force_n, dtype=float)[:, 2]
    return _pct(time_within(t, fz, -hi, -lo, t_max_s), duration(t, t_max_s))


def bounded_alignment_pct(
    t: np.ndarray,
    board_quat_wxyz: np.ndarray,
    tool_quat_wxyz: np.ndarray,
    threshold: float = ALIGNMENT_THRESHOLD,
    t_max_s: float = T_MAX_S,
) -> float:
    """t_a% = 100 t_a / Δt with t_a the time with a(t) < threshold, 003 eq. 28-29."""
    a = alignment(board_quat_wxyz, tool_quat_wxyz)
    return _pct(time_within(t, a, -math.inf, threshold, t_max_s), duration(t, t_max_s))


def _pct(part_s: float, whole_s: float) -> float:
    return 100.0 * part_s / whole_s if whole_s > 0.0 else 0.0


# --- All metrics of a trajectory ---------------------------------------------------------------


def _check_samples(name: str, x: np.ndarray | None, n: int, tail: tuple[int, ...]) -> None:
    if x is not None and (x.shape[0] != n or (tail and x.shape[1:] != tail)):
        raise ValueError(f"{name} must have shape {(n, *tail)}, got {x.shape}")


def trajectory_metrics(
    t: np.ndarray,
    pos_m: np.ndarray,
    quat_wxyz: np.ndarray,
    *,
    force_n: np.ndarray | None = None,
    torque_nm: np.ndarray | None = None,
    contact: np.ndarray | None = None,
    board_quat_wxyz: np.ndarray | None = None,
    wiped: np.ndarray | None = None,
    pattern: np.ndarray | None = None,
    config: SurfaceMetricsConfig | None = None,
) -> dict[str, float]:
    """Every metric of 003 §V-A for one trial, keyed by :data:`METRIC_KEYS`.

    Args:
        t: sample times [s], (N,), strictly increasing; t[0] is t_i.
        pos_m, quat_wxyz: tool pose in CS0, (N, 3) [m] and (N, 4) unit quaternions.
        force_n, torque_nm: F/T readings in the sensor frame [N], [Nm], (N, 3).
        contact: bool (N,); default F_z < 0 (module docstring).
        board_quat_wxyz: whiteboard orientation, (N, 4), for the alignment of eq. 28.
        wiped: wiped-cell masks, (N, *cells), bool; a cell counts once wiped at any sample.
        pattern: bool mask of the painted cells, shape ``cells`` (default: every cell).
        config: constants (default: 003's).
    """
    c = config if config is not None else SurfaceMetricsConfig()
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or len(t) == 0 or not np.all(np.isfinite(t)):
        raise ValueError(f"t must be a non-empty 1-D array of finite times, got shape {t.shape}")
    if np.any(np.diff(t) <= 0.0):
        raise ValueError("t must be strictly increasing")
    n_all = len(t)
    arrays = {
        "pos_m": (pos_m, (3,)),
        "quat_wxyz": (quat_wxyz, (4,)),
        "force_n": (force_n, (3,)),
        "torque_nm": (torque_nm, (3,)),
        "contact": (contact, ()),
        "board_quat_wxyz": (board_quat_wxyz, (4,)),
        "wiped": (wiped, ()),
    }
    arr = {}
    for name, (x, tail) in arrays.items():
        arr[name] = None if x is None else np.asarray(x)
        _check_samples(name, arr[name], n_all, tail)
    n = int(np.count_nonzero(t - t[0] <= c.t_max_s))  # samples of the trial window
    out = dict.fromkeys(METRIC_KEYS, 0.0)
    out["duration_s"] = duration(t, c.t_max_s)
    tw = t[:n]
    pos = np.asarray(arr["pos_m"], dtype=float)[:n]
    quat = np.asarray(arr["quat_wxyz"], dtype=float)[:n]

    e_p = position_error(pos, c.target_pos_m)
    e_o = orientation_error(quat, c.target_quat_wxyz)
    out["final_position_error_m"] = float(e_p[-1])
    out["final_orientation_error_rad"] = float(e_o[-1])
    out["mean_normalized_error"] = mean_normalized_error(e_p, e_o, c.ep0_m, c.eo0_rad)
    t_mid, v = linear_velocity(tw, pos)
    _, w = angular_velocity(tw, quat)
    out["max_linear_velocity_m_s"] = max_norm(v)
    out["max_angular_velocity_rad_s"] = max_norm(w)
    out["max_linear_jerk_m_s3"] = max_norm(second_derivative(t_mid, v))
    out["max_angular_jerk_rad_s3"] = max_norm(second_derivative(t_mid, w))

    delta_t = out["duration_s"]
    force = arr["force_n"]
    if force is not None:
        force = force.astype(float)
        in_contact = (
            contact_from_force(force) if arr["contact"] is None else arr["contact"].astype(bool)
        )
        out["mean_force_n"] = mean_norm_in_contact(force[:n], in_contact[:n])
        out["max_force_n"] = max_force(force[:n], in_contact[:n])
        lo, hi = c.force_bounds_n
        out["bounded_force_pct"] = _pct(time_within(t, force[:, 2], -hi, -lo, c.t_max_s), delta_t)
        if torque_nm is not None:
            out["mean_torque_nm"] = mean_norm_in_contact(arr["torque_nm"][:n], in_contact[:n])
    if board_quat_wxyz is not None:
        a = alignment(np.asarray(board_quat_wxyz, dtype=float), np.asarray(quat_wxyz, float))
        below = time_within(t, a, -math.inf, c.alignment_threshold, c.t_max_s)
        out["bounded_alignment_pct"] = _pct(below, delta_t)
    if wiped is not None:
        out["wiped_surface_pct"] = wiped_surface_pct(
            np.any(arr["wiped"][:n].astype(bool), axis=0), pattern
        )
    return out


# --- Streaming -------------------------------------------------------------------------------


class SurfaceMetrics:
    """Streaming form of :func:`trajectory_metrics`: :meth:`update` once per env step, read
    :meth:`metrics` (same keys and numbers) at any time. O(1) per step except the wiped mask."""

    def __init__(
        self, config: SurfaceMetricsConfig | None = None, pattern: np.ndarray | None = None
    ) -> None:
        self.config = config if config is not None else SurfaceMetricsConfig()
        self._target_pos = np.array(self.config.target_pos_m)
        self._target_pos_list = [float(v) for v in self.config.target_pos_m]
        self._target_quat = np.array(self.config.target_quat_wxyz)
        self.pattern = None if pattern is None else np.asarray(pattern, dtype=bool)
        self.reset()

    def reset(self) -> None:
        """Forget the trial; the next :meth:`update` is t_i."""
        self.count = 0  # samples inside the trial window
        self._started = False
        self._t0 = 0.0
        self._t_last = 0.0
        self._prev: tuple[float, np.ndarray, np.ndarray] | None = None  # t, pos, quat
        self._err_sum = 0.0
        self._e_p = 0.0
        self._e_o = 0.0
        self._v_hist: list[tuple[float, np.ndarray, np.ndarray]] = []  # (t_mid, v, w), last 2
        self._max = dict.fromkeys(("v", "w", "jv", "jw"), 0.0)
        self._contact_n = 0
        self._force_sum = 0.0
        self._torque_sum = 0.0
        self._max_force = 0.0
        self._has_force = False
        self._has_torque = False
        self._prev_fz: float | None = None
        self._t_bounded_force = 0.0
        self._prev_alignment: float | None = None
        self._has_alignment = False
        self._t_aligned = 0.0
        self._wiped: np.ndarray | None = None
        self._wiped_n = -1  # cells in _wiped
        self._wiped_pct: float | None = None  # of _wiped, found when metrics() asks

    def update(
        self,
        t: float,
        pos_m: np.ndarray,
        quat_wxyz: np.ndarray,
        *,
        force_n: np.ndarray | None = None,
        torque_nm: np.ndarray | None = None,
        contact: bool | None = None,
        board_quat_wxyz: np.ndarray | None = None,
        wiped: np.ndarray | None = None,
    ) -> None:
        """Add one sample (arguments as one row of :func:`trajectory_metrics`'s)."""
        c = self.config
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"t must be finite, got {t!r}")
        fz = None if force_n is None else float(force_n[2])
        a = None if board_quat_wxyz is None else _alignment(board_quat_wxyz, quat_wxyz)
        if not self._started:
            self._started = True
            self._t0 = t
        elif t <= self._t_last:
            raise ValueError(f"t must increase: got {t} after {self._t_last}")
        elif self._t_last - self._t0 < c.t_max_s:
            # The interval [t_last, t] starts inside the trial: its time within bounds counts,
            # cut at t_i + t_max.
            t_end = self._t0 + c.t_max_s
            if fz is not None and self._prev_fz is not None:
                lo, hi = c.force_bounds_n
                self._t_bounded_force += _interval_time_within_scalar(
                    self._t_last, t, self._prev_fz, fz, -hi, -lo, t_end
                )
            if a is not None and self._prev_alignment is not None:
                self._t_aligned += _interval_time_within_scalar(
                    self._t_last,
                    t,
                    self._prev_alignment,
                    a,
                    -math.inf,
                    c.alignment_threshold,
                    t_end,
                )
        self._t_last = t
        self._prev_fz, self._prev_alignment = fz, a
        self._has_alignment |= a is not None
        if t - self._t0 > c.t_max_s:
            return  # past the trial window: only the duration and the cut interval count
        self.count += 1
        # Plain floats below: this runs every env step, on 3- and 4-vectors.
        pos = np.asarray(pos_m, dtype=float).tolist()
        quat = np.array(quat_wxyz, dtype=float)
        self._e_p = math.dist(pos, self._target_pos_list)
        self._e_o = quat_dot_angle(quat, self._target_quat)
        self._err_sum += 0.5 * self._e_p / c.ep0_m + 0.5 * self._e_o / c.eo0_rad
        if self._prev is not None:
            self._kinematics(t, pos, quat)
        self._prev = (t, pos, quat)
        if force_n is not None:
            self._forces(np.asarray(force_n, dtype=float), torque_nm, contact)
        if wiped is not None:
            w = np.asarray(wiped, dtype=bool)
            self._wiped = w.copy() if self._wiped is None else (self._wiped | w)
            # The union only grows: the same count is the same cells, and the same percentage.
            n = int(np.count_nonzero(self._wiped))
            if n != self._wiped_n:
                self._wiped_n, self._wiped_pct = n, None

    def _kinematics(self, t: float, pos: list[float], quat: np.ndarray) -> None:
        t0, pos0, quat0 = self._prev
        dt = t - t0
        t_mid = 0.5 * (t + t0)
        v = [(p - p0) / dt for p, p0 in zip(pos, pos0, strict=True)]
        w = rotvec_between(quat, quat0, dt=dt).tolist()  # ω = rotvec(q ⊗ q0⁻¹) / dt
        m = self._max
        m["v"] = max(m["v"], math.hypot(*v))
        m["w"] = max(m["w"], math.hypot(*w))
        self._v_hist.append((t_mid, v, w))
        if len(self._v_hist) == 3:
            (m0, v0, w0), (m1, v1, w1), (m2, v2, w2) = self._v_hist
            for key, x0, x1, x2 in (("jv", v0, v1, v2), ("jw", w0, w1, w2)):
                j = [
                    2.0 * ((c - b) / (m2 - m1) - (b - a) / (m1 - m0)) / (m2 - m0)
                    for a, b, c in zip(x0, x1, x2, strict=True)
                ]
                m[key] = max(m[key], math.hypot(*j))
            self._v_hist.pop(0)

    def _forces(
        self, force: np.ndarray, torque_nm: np.ndarray | None, contact: bool | None
    ) -> None:
        self._has_force = True
        self._has_torque |= torque_nm is not None
        in_contact = force[2] < 0.0 if contact is None else bool(contact)
        if not in_contact:
            return
        self._contact_n += 1
        self._force_sum += math.hypot(*force.tolist())
        if torque_nm is not None:
            self._torque_sum += math.hypot(*np.asarray(torque_nm, dtype=float).tolist())
        self._max_force = max(self._max_force, abs(float(force[2])))

    def metrics(self) -> dict[str, float]:
        """The metrics of the samples so far, keyed by :data:`METRIC_KEYS` (0.0 before any)."""
        out = dict.fromkeys(METRIC_KEYS, 0.0)
        if not self.count:
            return out
        delta_t = min(self._t_last - self._t0, self.config.t_max_s)
        m = self._max
        out.update(
            duration_s=delta_t,
            final_position_error_m=self._e_p,
            final_orientation_error_rad=self._e_o,
            mean_normalized_error=self._err_sum / self.count,
            max_linear_velocity_m_s=m["v"],
            max_angular_velocity_rad_s=m["w"],
            max_linear_jerk_m_s3=m["jv"],
            max_angular_jerk_rad_s3=m["jw"],
        )
        if self._has_force:
            n = self._contact_n
            out["mean_force_n"] = self._force_sum / n if n else 0.0
            out["max_force_n"] = self._max_force
            out["bounded_force_pct"] = _pct(self._t_bounded_force, delta_t)
            if self._has_torque:
                out["mean_torque_nm"] = self._torque_sum / n if n else 0.0
        if self._has_alignment:
            out["bounded_alignment_pct"] = _pct(self._t_aligned, delta_t)
        if self._wiped is not None:
            if self._wiped_pct is None:
                self._wiped_pct = wiped_surface_pct(self._wiped, self.pattern)
            out["wiped_surface_pct"] = self._wiped_pct
        return out
