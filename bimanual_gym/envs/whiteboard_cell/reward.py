"""The whiteboard tasks' reward terms (ours: 003 reports metrics, not a reward), shaped on
003's own normalised quantities so they share one scale: T1's combined pose error of eq. 19
(normalised by e_p(0), e_o(0)), T2's wiped percentage and the 5-15 N force band of §IV-A.2;
success and failure from the workcell's outcome terms."""

from __future__ import annotations


def pose_terms(e_p_m: float, e_o_rad: float, ep0_m: float, eo0_rad: float) -> dict[str, float]:
    """T1: −0.02 × the normalised combined error (0.5 e_p / e_p(0) + 0.5 e_o / e_o(0))."""
    return {"pose_error": -0.02 * (0.5 * e_p_m / ep0_m + 0.5 * e_o_rad / eo0_rad)}


def wipe_terms(
    wiped_pct: float,
    last_wiped_pct: float,
    axial_force_n: float,
    contact: bool,
    force_bounds_n: tuple[float, float],
) -> dict[str, float]:
    """T2: 0.1 per percent newly wiped, 0.01 per step pressing within the bounds, −0.002 per N
    above the upper bound (``axial_force_n``: compression positive)."""
    lo, hi = force_bounds_n
    return {
        "wiped": 0.1 * (wiped_pct - last_wiped_pct),
        "force_in_bounds": 0.01 if contact and lo <= axial_force_n <= hi else 0.0,
        "excess_force": -0.002 * max(0.0, axial_force_n - hi),
    }
