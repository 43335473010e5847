"""The operator's arm as a three-link chain: forward kinematics (000 eq. 1), a human-like inverse
kinematics for the simulated operator, and the IMU-to-segment mounting of real armbands.

Conventions (world frame Ψ0 of 000 §IV-A): x forward (away from the user, towards the robots),
y to the user's left, z up. The user's torso is "virtually centred" in Ψ0, midway between the two
robot bases (000 §IV-A), so the shoulders are symmetric about the x-z plane.

Segment frames: each segment's x axis points along the segment distally (shoulder→elbow,
elbow→wrist, wrist→knuckles), as in 000 eq. 1 where ``u_l_u = [l_u, 0, 0]``. The hand frame has
x along the fingers, z the palm normal pointing *out of* the palm (the robot end-effector pad
normal) and y = z × x. The upper arm and forearm frames built by :func:`arm_segments_from_hand`
share their y axis, the elbow flexion axis (the elbow is a 1-DoF hinge, 000 §II-A), and a positive
rotation about it flexes the elbow.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from bimanual_gym.channels import SIDES
from bimanual_gym.geometry import mat_to_quat, quat_conj, quat_mul, quat_to_mat, rotvec_between

SEGMENTS = ("upper_arm", "forearm", "hand")

# Default elbow direction of the inverse kinematics: straight down, tilted this far outward
# (away from the body midline). A relaxed arm reaching forward keeps the elbow low and slightly
# out; 20° is our choice, not a measured value.
_ELBOW_OUTWARD_TILT_RAD = math.radians(20.0)
# Shoulder-to-wrist distances are clipped into [|l_u - l_f| + margin, 0.999 (l_u + l_f)]: at either
# end the elbow angle, and with it the arm plane, stops being defined.
_REACH_CLIP_FRACTION = 0.999
_NEAR_CLIP_MARGIN_FRACTION = 0.001
_UNIT_NORM_TOL = 1e-6


def _side_sign(side: str) -> float:
    """+1 for the left arm (+y), -1 for the right arm (-y)."""
    if side == "left":
        return 1.0
    if side == "right":
        return -1.0
    raise ValueError(f"unknown side {side!r}; valid sides: {', '.join(SIDES)}")


@dataclass(frozen=True)
class Anthropometry:
    """Segment lengths [m] and shoulder placement [m] of the operator.

    ``upper_arm_m``, ``forearm_m`` and ``hand_m`` are l_u, l_f, l_h of 000 eq. 1 and Fig. 2; l_h is
    the palm (wrist to knuckles), not wrist to fingertip. The defaults are a typical adult of
    stature H ≈ 1.75 m: Winter, *Biomechanics and Motor Control of Human Movement* (4th ed. 2009,
    Fig. 4.1, after Drillis & Contini) gives shoulder–elbow 0.186 H ≈ 0.33 m, elbow–wrist
    0.146 H ≈ 0.26 m and wrist–fingertip 0.108 H ≈ 0.19 m (the palm is about half of that); the
    defaults sit within the few-centimetre spread between adults of that stature.
    ``shoulder_width_m`` is the distance between the two shoulder joint centres, narrower than the
    biacromial breadth (0.259 H ≈ 0.45 m) because the joints lie inside the acromia.

    ``shoulder_center_world`` [m] is the midpoint between the shoulders in the world frame Ψ0. x and
    y are 0 because the torso is virtually centred in Ψ0 (000 §IV-A); the height z = 0.35 m above
    the robot bases is our choice, so that the hands' natural workspace (upper arm hanging, forearm
    forward: hand ≈ 0.05 m above the bases, 0.36 m in front) lands on the table in front of the
    robots, and a hand can still reach a box side 0.14 m across the body midline (000 §IV-B.1's
    grasp in the right area with the left hand) with the elbow bent.
    """

    upper_arm_m: float = 0.30
    forearm_m: float = 0.27
    hand_m: float = 0.09
    shoulder_width_m: float = 0.38
    shoulder_center_world: tuple[float, float, float] = (0.0, 0.0, 0.35)

    def __post_init__(self) -> None:
        for name in ("upper_arm_m", "forearm_m", "hand_m", "shoulder_width_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f"{name} must be a positive finite length [m], got {value!r}")
        center = self.shoulder_center_world
        if len(center) != 3 or not all(math.isfinite(c) for c in center):
            raise ValueError(f"shoulder_center_world must be 3 finite numbers [m], got {center!r}")

    @property
    def reach_m(self) -> float:
        """Full reach l_u + l_f + l_h [m], shoulder to knuckles with the arm straight."""
        return self.upper_arm_m + self.forearm_m + self.hand_m

    def shoulder_pos(self, side: str) -> np.ndarray:
        """Shoulder joint centre l_s of 000 eq. 1 [m] in Ψ0, shape (3,); left is +y, right -y."""
        pos = np.array(self.shoulder_center_world, dtype=float)
        pos[1] += _side_sign(side) * 0.5 * self.shoulder_width_m
        return pos


def hand_pose(
    shoulder_pos: np.ndarray,
    upper_arm_quat_wxyz: np.ndarray,
    forearm_quat_wxyz: np.ndarray,
    hand_quat_wxyz: np.ndarray,
    anthropometry: Anthropometry,
) -> tuple[np.ndarray, np.ndarray]:
    """Hand pose in Ψ0 from the segment orientations, 000 eq. 1.

    ``l_h = l_s + R_u [l_u,0,0] + R_f [l_f,0,0] + R_h [l_h,0,0]`` with ``R_*`` the world
    orientations of the upper arm, forearm and hand (wxyz quaternions; need not be exactly unit).

    Returns:
        (hand position [m] in Ψ0, shape (3,); hand orientation, the hand segment's own, as a unit
        wxyz quaternion, shape (4,)).
    """
    segments = np.array([upper_arm_quat_wxyz, forearm_quat_wxyz, hand_quat_wxyz], dtype=float)
    return hand_pose_from_segments(shoulder_pos, segments, anthropometry)


def hand_pose_from_segments(
    shoulder_pos: np.ndarray, segment_quats_wxyz: np.ndarray, anthropometry: Anthropometry
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hand_pose` with the three segment quaternions as rows of one (3, 4) array."""
    pos, quat = hand_pose_floats(
        np.asarray(shoulder_pos, dtype=float).tolist(),
        np.asarray(segment_quats_wxyz, dtype=float).reshape(-1).tolist(),
        anthropometry,
    )
    return np.array(pos), np.array(quat)


def hand_pose_floats(
    shoulder_xyz: list[float], quats_wxyz: list[float], anthropometry: Anthropometry
) -> tuple[list[float], list[float]]:
    """Eq. 1 on plain floats: ``quats_wxyz`` is the 12 numbers of the upper-arm, forearm and
    hand quaternions; returns (hand position, unit hand quaternion) as lists.

    Eq. 1 only needs each segment's x axis (the first column of its rotation matrix), so the
    rest of the matrix is not built; the homogeneous form (divided by |q|²) is exact for
    quaternions that drifted off unit norm. Plain floats: this runs for two arms every step.
    """
    lengths = (anthropometry.upper_arm_m, anthropometry.forearm_m, anthropometry.hand_m)
    px, py, pz = shoulder_xyz
    for k, length in enumerate(lengths):
        w, x, y, z = quats_wxyz[4 * k : 4 * k + 4]
        scale = length / (w * w + x * x + y * y + z * z)
        px += scale * (w * w + x * x - y * y - z * z)
        py += scale * 2.0 * (x * y + w * z)
        pz += scale * 2.0 * (x * z - w * y)
    w, x, y, z = quats_wxyz[8:12]
    norm = math.sqrt(w * w + x * x + y * y + z * z)
    return [px, py, pz], [w / norm, x / norm, y / norm, z / norm]


# Small-vector helpers: np.cross and np.linalg.norm cost tens of µs on 3-vectors, and the
# simulated operator runs the inverse kinematics for two arms every env step.
def _norm(v: np.ndarray) -> float:
    return math.sqrt(float(v @ v))


def _unit(v: np.ndarray) -> np.ndarray:
    return v / _norm(v)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def arm_segments_from_hand(
    hand_pos: np.ndarray,
    hand_quat_wxyz: np.ndarray,
    shoulder_pos: np.ndarray,
    anthropometry: Anthropometry,
    side: str,
    swivel_rad: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Human-like segment orientations that put the hand at a target pose (inverse of 000 eq. 1).

    The wrist is ``hand_pos - R_h [l_h,0,0]``. The elbow follows from the law of cosines on the
    shoulder–wrist distance; its remaining freedom, the swivel about the shoulder→wrist axis, is
    set to a natural posture: the elbow points down, tilted 20° outward (away from the midline, +y
    for the left arm, -y for the right) as far as the axis allows. ``swivel_rad`` [rad] turns the
    elbow away from that default about the shoulder→wrist axis; positive lifts it outward on
    either side (mirror-symmetric).

    Wrist targets farther than 0.999 (l_u + l_f) from the shoulder (or closer than
    |l_u - l_f| + 0.001 (l_u + l_f)) are moved onto that distance along the shoulder→wrist
    direction: the hand then lands short of (beyond) the target, with the target orientation.

    The upper arm and forearm frames share their y axis, the elbow flexion axis; x runs along the
    segment and z = x × y, so both are proper rotations, continuous in the target for targets in
    front of the shoulder (the default elbow direction is never parallel to the shoulder→wrist axis
    there). The upper-arm and forearm quaternions come out canonical (w ≥ 0); the hand's is the
    target's, normalised.

    Returns:
        (upper-arm, forearm, hand) world orientations as unit wxyz quaternions, each shape (4,).
        For reachable targets ``hand_pose`` of them reproduces the target pose.
    """
    sign = _side_sign(side)
    hand_quat = np.asarray(hand_quat_wxyz, dtype=float)
    hand_quat = hand_quat / _norm(hand_quat)
    lu, lf, lh = anthropometry.upper_arm_m, anthropometry.forearm_m, anthropometry.hand_m
    shoulder = np.asarray(shoulder_pos, dtype=float)
    wrist = np.asarray(hand_pos, dtype=float) - lh * quat_to_mat(hand_quat)[:, 0]

    to_wrist = wrist - shoulder
    dist = _norm(to_wrist)
    axis = to_wrist / dist if dist > 1e-12 else np.array([1.0, 0.0, 0.0])
    d_min = abs(lu - lf) + _NEAR_CLIP_MARGIN_FRACTION * (lu + lf)
    dist = min(max(dist, d_min), _REACH_CLIP_FRACTION * (lu + lf))

    # Law of cosines: angle between the upper arm and the shoulder→wrist axis.
    cos_a = (lu * lu + dist * dist - lf * lf) / (2.0 * lu * dist)
    sin_a = math.sqrt(max(0.0, 1.0 - cos_a * cos_a))

    reference = np.array(
        [0.0, sign * math.sin(_ELBOW_OUTWARD_TILT_RAD), -math.cos(_ELBOW_OUTWARD_TILT_RAD)]
    )
    down = reference - np.dot(reference, axis) * axis
    if _norm(down) < 1e-9:  # axis along the reference: only behind/below, never in front
        backward = np.array([-1.0, 0.0, 0.0])
        down = backward - np.dot(backward, axis) * axis
    down = _unit(down)
    # Mirror the swivel so that positive lifts the elbow outward on both sides.
    swivel = sign * float(swivel_rad)
    elbow_dir = math.cos(swivel) * down + math.sin(swivel) * _cross(axis, down)

    x_upper = cos_a * axis + sin_a * elbow_dir
    elbow = shoulder + lu * x_upper
    x_fore = _unit(shoulder + dist * axis - elbow)
    # The arm plane holds axis and elbow_dir; its normal elbow_dir × axis equals the direction of
    # x_upper × x_fore (positive flexion) and stays defined with the arm straight.
    y_hinge = _cross(elbow_dir, axis)

    R_upper = np.array((x_upper, y_hinge, _cross(x_upper, y_hinge))).T
    R_fore = np.array((x_fore, y_hinge, _cross(x_fore, y_hinge))).T
    return mat_to_quat(R_upper), mat_to_quat(R_fore), hand_quat


def _as_unit_quat_tuple(name: str, quat_wxyz: object) -> tuple[float, float, float, float]:
    q = np.asarray(quat_wxyz, dtype=float)
    if q.shape != (4,) or not np.all(np.isfinite(q)):
        raise ValueError(f"{name} must be 4 finite numbers (wxyz), got {quat_wxyz!r}")
    if abs(float(np.linalg.norm(q)) - 1.0) > _UNIT_NORM_TOL:
        raise ValueError(f"{name} must be a unit quaternion, |q| = {np.linalg.norm(q)}")
    return (float(q[0]), float(q[1]), float(q[2]), float(q[3]))


_IDENTITY = (1.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class ImuMounting:
    """How each armband IMU sits on its segment, and how its reference frame sits in Ψ0.

    A segment's world orientation from its sensor's reading is

        R_world_segment = R_align · R_z(ψ_segment) · R_sensor · R_mount(segment)⁻¹

    with ``R_sensor`` the reading (the sensor's orientation in the IMU's own fixed reference frame),
    ``R_z(ψ_segment)`` = ``<segment>_heading_rad``, the heading of that IMU's reference frame
    about the vertical (an armband's sensor fusion is gravity-aligned, but its heading is its
    own, different for every armband), ``R_align`` = ``world_align_quat_wxyz`` (the arm's common
    reference frame in Ψ0) and ``R_mount(segment)`` = ``<segment>_mount_quat_wxyz`` (the sensor
    frame's orientation in the segment frame). Quaternions wxyz, unit norm. With identities and
    zero headings the reading is the segment orientation, as for the simulated operator; real
    Myo armbands never sit aligned with the segment, and :func:`calibrate_mounting` measures the
    offsets (the headings too, from two reference poses).
    """

    upper_arm_mount_quat_wxyz: tuple[float, float, float, float] = _IDENTITY
    forearm_mount_quat_wxyz: tuple[float, float, float, float] = _IDENTITY
    hand_mount_quat_wxyz: tuple[float, float, float, float] = _IDENTITY
    world_align_quat_wxyz: tuple[float, float, float, float] = _IDENTITY
    upper_arm_heading_rad: float = 0.0
    forearm_heading_rad: float = 0.0
    hand_heading_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in (*(f"{s}_mount_quat_wxyz" for s in SEGMENTS), "world_align_quat_wxyz"):
            _as_unit_quat_tuple(name, getattr(self, name))
        for segment in SEGMENTS:
            if not math.isfinite(getattr(self, f"{segment}_heading_rad")):
                raise ValueError(f"{segment}_heading_rad must be finite")

    def mount_quat_wxyz(self, segment: str) -> np.ndarray:
        """R_mount(segment): the sensor frame's orientation in the segment frame, wxyz (4,)."""
        if segment not in SEGMENTS:
            raise ValueError(f"unknown segment {segment!r}; valid segments: {', '.join(SEGMENTS)}")
        return np.array(getattr(self, f"{segment}_mount_quat_wxyz"))

    def segment_quat(self, sensor_quat_wxyz: np.ndarray, segment: str) -> np.ndarray:
        """World orientation of ``segment`` (unit wxyz (4,)) from its sensor's reading (wxyz)."""
        sensor = np.asarray(sensor_quat_wxyz, dtype=float)
        mount = self.mount_quat_wxyz(segment)
        reference = quat_mul(
            np.array(self.world_align_quat_wxyz),
            _heading_quat(getattr(self, f"{segment}_heading_rad")),
        )
        out = quat_mul(quat_mul(reference, sensor / _norm(sensor)), quat_conj(mount))
        return out / _norm(out)

    def sensor_quat(self, segment_quat_wxyz: np.ndarray, segment: str) -> np.ndarray:
        """The reading (unit wxyz (4,)) of ``segment``'s sensor when the segment has the world
        orientation ``segment_quat_wxyz`` (wxyz): the inverse of :meth:`segment_quat`,
        ``R_sensor = (R_align R_z(ψ))⁻¹ R_world_segment R_mount``."""
        seg = np.asarray(segment_quat_wxyz, dtype=float)
        mount = self.mount_quat_wxyz(segment)
        reference = quat_mul(
            np.array(self.world_align_quat_wxyz),
            _heading_quat(getattr(self, f"{segment}_heading_rad")),
        )
        out = quat_mul(quat_mul(quat_conj(reference), seg / _norm(seg)), mount)
        out = out / _norm(out)
        return out if out[0] >= 0.0 else -out


def _heading_quat(psi_rad: float) -> np.ndarray:
    """R_z(ψ) as a wxyz quaternion."""
    return np.array([math.cos(0.5 * psi_rad), 0.0, 0.0, math.sin(0.5 * psi_rad)])


# The two reference poses must differ by at least this rotation about a horizontal axis, or
# the heading of an IMU's frame is not observable (a turn about the vertical looks the same in
# every heading).
_MIN_HORIZONTAL_TURN_RAD = 0.5
# A turn this close to a half turn has an ambiguous axis direction, and a half turn is the same
# for ψ and ψ + π: the heading is then not determined.
_MAX_TURN_RAD = math.pi - 0.3
# Rotation between the poses seen by the sensor and stated for the segment may differ by this
# much (angle and vertical part) before the recording is refused as inconsistent.
_POSE_CONSISTENCY_TOL_RAD = 0.15


def calibrate_mounting(
    sensor_quats_in_reference_pose: Mapping[str, np.ndarray],
    reference_segment_quats: Mapping[str, np.ndarray],
    second_pose: tuple[Mapping[str, np.ndarray], Mapping[str, np.ndarray]] | None = None,
) -> ImuMounting:
    """Mount offsets (and, from two poses, the IMUs' headings) from known reference poses.

    Each mapping is keyed by segment name (``upper_arm``, ``forearm``, ``hand``) and holds wxyz
    quaternions: the sensors' readings while the user holds the pose, and the segments' known world
    orientations in it.

    One pose (e.g. arms stretched forward): the IMU references are taken as aligned with Ψ0
    (headings 0), so ``R_mount = R_world_segment⁻¹ · R_sensor``. That holds only if every
    armband's heading was reset facing +x.

    Two poses (``second_pose`` = (sensor readings, segment orientations) of a pose that differs
    from the first by a turn about a horizontal axis, e.g. arms forward, then hanging down): per
    segment the heading ψ and the mount both follow. The turn between the poses is
    ``D_w = R_w2 R_w1⁻¹`` in the world and ``D_s = R_s2 R_s1⁻¹`` in the IMU's frame, and
    ``D_w = R_z(ψ) D_s R_z(ψ)⁻¹``: ψ turns D_s's axis onto D_w's about the vertical; then
    ``R_mount = R_w⁻¹ R_z(ψ) R_s``, averaged over the two poses. Raises ValueError when a
    segment turned less than 0.5 rad about a horizontal axis between the poses (ψ is then not
    observable) or more than π - 0.3 rad in all (near a half turn ψ and ψ + π fit alike), or
    when the sensor's turn and the stated one disagree by more than 0.15 rad in angle or
    vertical part (not the stated poses, or an IMU frame not gravity-aligned).
    """
    poses = [(sensor_quats_in_reference_pose, reference_segment_quats)]
    if second_pose is not None:
        poses.append(second_pose)
    readings: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {s: [] for s in SEGMENTS}
    for k, (sensors, references) in enumerate(poses):
        for name, quats in (("sensor quaternions", sensors), ("segment quaternions", references)):
            for segment in SEGMENTS:
                if segment not in quats:
                    raise ValueError(
                        f"pose {k + 1}: the {name} (wxyz) lack segment {segment!r}; needed: "
                        f"{', '.join(SEGMENTS)}, given: {', '.join(map(str, quats))}"
                    )
        for segment in SEGMENTS:
            sensor = np.asarray(sensors[segment], dtype=float)
            seg = np.asarray(references[segment], dtype=float)
            readings[segment].append((sensor / _norm(sensor), seg / _norm(seg)))

    fields: dict[str, object] = {}
    for segment in SEGMENTS:
        psi = 0.0 if len(poses) == 1 else _heading_from_two_poses(segment, readings[segment])
        heading = _heading_quat(psi)
        mounts = [
            quat_mul(quat_conj(seg), quat_mul(heading, sensor)) for sensor, seg in readings[segment]
        ]
        mount = mounts[0] if len(mounts) == 1 else _mean_quat(mounts)
        fields[f"{segment}_mount_quat_wxyz"] = _as_unit_quat_tuple(segment, mount)
        fields[f"{segment}_heading_rad"] = psi
    return ImuMounting(**fields)


def _heading_from_two_poses(segment: str, readings: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """ψ with D_w = R_z(ψ) D_s R_z(ψ)⁻¹ (see :func:`calibrate_mounting`)."""
    (s1, w1), (s2, w2) = readings
    r_w = rotvec_between(w2, w1)
    r_s = rotvec_between(s2, s1)
    horizontal = math.hypot(r_w[0], r_w[1])
    if horizontal < _MIN_HORIZONTAL_TURN_RAD:
        raise ValueError(
            f"{segment}: the reference poses differ by {horizontal:.2f} rad about a horizontal "
            f"axis (need >= {_MIN_HORIZONTAL_TURN_RAD}); the IMU's heading is not observable — "
            "use e.g. arms stretched forward, then hanging down (quaternions read as wxyz)"
        )
    if _norm(r_w) > _MAX_TURN_RAD:
        raise ValueError(
            f"{segment}: the reference poses are {_norm(r_w):.2f} rad apart, too close to a half "
            "turn (the heading is then ambiguous by π); use poses about 90° apart, e.g. arms "
            "stretched forward, then hanging down (quaternions read as wxyz)"
        )
    if _pose_gap(r_w, r_s) > _POSE_CONSISTENCY_TOL_RAD:
        # A stream in xyzw order (scipy's, ROS's) read as wxyz turns by other angles; say so
        # when the readings reordered would agree.
        xyzw = [q[[3, 0, 1, 2]] for q in (s1, s2)]
        as_xyzw = _pose_gap(r_w, rotvec_between(xyzw[1], xyzw[0])) <= _POSE_CONSISTENCY_TOL_RAD
        raise ValueError(
            f"{segment}: the sensor turned {_norm(r_s):.2f} rad (vertical part {r_s[2]:.2f}) "
            f"between the poses, the stated segment orientations {_norm(r_w):.2f} rad "
            f"({r_w[2]:.2f}), reading every quaternion as wxyz (MuJoCo's order, this package's): "
            + (
                "the sensor quaternions agree when read as xyzw (scipy's and ROS's order): "
                "reorder them to wxyz, q_wxyz = q_xyzw[[3, 0, 1, 2]]"
                if as_xyzw
                else "not the stated poses, quaternions in another order, or an IMU frame "
                "that is not gravity-aligned"
            )
        )
    return math.atan2(r_s[0] * r_w[1] - r_s[1] * r_w[0], r_s[0] * r_w[0] + r_s[1] * r_w[1])


def _pose_gap(r_w: np.ndarray, r_s: np.ndarray) -> float:
    """How far the sensor's turn between the poses is from the stated one [rad]: the larger of
    the angle gap and the vertical-part gap (both invariant to the IMU's heading)."""
    return max(abs(_norm(r_w) - _norm(r_s)), abs(float(r_w[2] - r_s[2])))


def _mean_quat(quats: list[np.ndarray]) -> np.ndarray:
    """Normalised sum, each in the first one's hemisphere (close rotations)."""
    total = np.zeros(4)
    for q in quats:
        total += q if q @ quats[0] >= 0.0 else -q
    return total / _norm(total)
