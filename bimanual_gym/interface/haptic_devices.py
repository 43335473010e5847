"""The two haptic devices of 003 §IV-C: a Novint Falcon for the left arm, a Phantom Omni for the
right arm, with the haptic assistance of 003 eq. 13 and the F/T force feedback.

**Falcon (left arm, whiteboard).** 3-D handle position + 4 buttons (003 §IV-C.1, Fig. 5a): a
*deadman* that must be held for the arm to move ("when released, the robotic arm stopped
immediately and kept still holding the tool's position and orientation"), a *position-mode* and
an *orientation-mode* button that select the control mode m, and a *gripper* button (unused in
003, passed through). In position mode the handle position p_f maps to the desired end-effector
position p_d = A p_f + b (003 eq. 9-10); in orientation mode it maps to the desired Z-Y-X Euler
angles o_d = C o_f + d (003 eq. 11-12). The offsets b and d are re-anchored whenever the map is
(re)engaged — deadman pressed, mode switched, handle position back after a dropout — so that
A p_f + b (or C o_f + d) equals the pose held at that instant: a switch never moves the arm.
This is the simulated counterpart of 003 §IV-C.1's handle servoing ("when switching between
modes ... the Falcon's handle moves ... to the last saved configuration ... to avoid undesired
shaking movements"): an operator model cannot be pushed to a configuration, so the map moves to
the handle instead. While one mode is active the other half of the pose is held (003 §V: "in pos
control mode e_o = 0").

**Haptic assistance (003 eq. 13, §V: K = 10 in position, 15 in orientation, D = 0).** Position
mode: the spring-damper of eq. 13 between the commanded position p_d and the arm's measured
position p^L, e_p = p_d − p^L; the force on the handle is the spring's restoring force
−(K e_p + D ė_p), i.e. it points from p_d towards p^L with |F| = K ‖e_p‖ (D = 0), so fast handle
motions the arm cannot follow are resisted (003: "the further and the faster the handle moves
away ... the higher the force"). Orientation mode: an intention prediction (below) picks the axis
the operator means to move along; then the two springs perpendicular to it are enabled and the
one along it is disconnected (003 Fig. 6-7), pulling the handle back onto the line through the
point where the axis was locked. Forces are saturated at the Falcon's peak force. (The body of
eq. 13 is lost from our text of 003; its terms are in the surrounding text: "K and D are diagonal
matrices ...; F_f the 3-element vector of force-feedback actions ...; e_p = p_d − p^L ... the
elongation from the resting position".)

**Intention prediction (003 §IV-C.1, "a multiple hypothesis method, as in [40]").** 003 gives
the idea, not the algorithm. Ours: three hypotheses, one per handle axis; each one's evidence is
the handle's net travel along its axis since the map was anchored; the leading hypothesis is
accepted once its travel reaches ``intention_min_travel_m`` and is ``intention_dominance`` times
the runner-up's. The lock lasts for one motion: until the handle rests (slower than
``rest_speed_m_s`` for ``rest_unlock_s``: the motion is over, the next may take another axis),
the deadman is released, the mode changes or the handle leaves the lock line by more than
``unlock_travel_m`` (the operator overpowers the field to choose another axis); prediction then
starts again from where the handle is. With ``lock_command`` the commanded orientation itself
moves only about the locked axis — the limit of an operator who yields to the field. The
default (False) is the purely haptic lock of
003: the command is eq. 12 unchanged and only the force constrains the hand.

**Omni (right arm, eraser).** 6 joint angles + 2 buttons (deadman, gripper; 003 §IV-C.2, Fig. 5b).
Joint map q_d = E q_p + f (003 eq. 14-15): E is 7×6 with one ±1 per column, the Omni's six
joints go to Baxter's s0, s1, e1, w0, w1, w2 in order, and the third row (Baxter's e0, q3 of 003
Fig. 2) is zero, so e0 is held at f_3. The map is absolute (003: the operator feels "as if the
haptic device was the robotic arm itself"), so it is not re-anchored. The contact force from the
eraser's F/T sensor is low-pass filtered, scaled and rendered on the Omni (003 §IV-C.2); the
Omni's gimbal is passive, so torques are not rendered.

**Bad input** (the channel names are returned as ``faults`` by ``update``, for
``info["sensor_faults"]``):

* ``falcon/pos/{x,y,z}`` [m]: a dropout when any component is non-finite or outside
  ±``FALCON_POS_LIMIT_M``; the whole position is held (a reading is one sample of the device), the
  arm holds its pose, and the first valid position after the dropout re-anchors the map (a glitch
  never makes the arm jump).
* ``falcon/button/*``, ``omni/button/*`` (0 released, 1 pressed; pressed when ≥ 0.5): a dropout
  when non-finite or outside [0, 1]. A deadman dropout reads as *released* (fail-safe: the arm
  holds); the other buttons keep their last valid value (released before any).
* ``omni/q/{0..5}`` [rad]: a dropout when non-finite or more than ``OMNI_JOINT_MARGIN_RAD``
  outside the joint's range; that joint keeps its last valid angle (before any: the middle of
  its range).
* F/T force fed to :class:`ForceFeedback` (not an operator channel): non-finite → the rendered
  force is held and the sample flagged.
* Wrong action shape: ``ValueError`` naming the expected shape.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from bimanual_gym.channels import ChannelGroup, ChannelLayout, scalar, vec3
from bimanual_gym.interface.emg import butterworth2
from bimanual_gym.robots.baxter import BAXTER_JOINTS, BAXTER_NEUTRAL_Q_RAD

FALCON_BUTTONS = ("deadman", "position_mode", "orientation_mode", "gripper")
OMNI_BUTTONS = ("deadman", "gripper")
OMNI_JOINTS = 6
BUTTON_PRESSED_AT = 0.5

# Novint Falcon datasheet: 4" x 4" x 4" workspace (±0.0508 m about its centre), peak force
# "> 2 lbs" (8.9 N). The channel bound adds 1 cm for the device's kinematic calibration.
FALCON_POS_LIMIT_M = 0.06
FALCON_WORKSPACE_M = 0.0508  # the 4" cube's half-width (datasheet)
FALCON_MAX_FORCE_N = 8.9
# Phantom Omni (SensAble) datasheet: maximum exertable force 3.3 N at the nominal position.
OMNI_MAX_FORCE_N = 3.3
# Omni joint ranges [rad] (waist, shoulder, elbow, gimbal yaw, pitch, roll) from the
# omni_description URDF of the ROS phantom_omni / geomagic packages; the gimbal yaw range
# [3.92, 8.83] of that URDF is written about its centre (±2.455).
OMNI_JOINT_RANGES_RAD = (
    (-0.98, 0.98),
    (0.0, 1.75),
    (-0.81, 1.25),
    (-2.455, 2.455),
    (-0.5, 1.75),
    (-2.58, 2.58),
)
OMNI_JOINT_MARGIN_RAD = 0.1
OMNI_CENTRE_RAD = tuple(0.5 * (lo + hi) for lo, hi in OMNI_JOINT_RANGES_RAD)
# Baxter joint (index into BAXTER_JOINTS) driven by each Omni joint (003 §IV-C.2): q3 = e0 is not
# driven. Both chains are then 6R with matching axes (003: "identical 6R configurations").
OMNI_TO_BAXTER = (0, 1, 3, 4, 5, 6)
BAXTER_HELD_JOINT = 2


def falcon_layout() -> ChannelLayout:
    """Falcon channels: ``falcon/pos/{x,y,z}`` [m], then ``falcon/button/<name>`` (7 channels).

    The handle position is in axes parallel to the robot's CS0 (x forward, y left, z up, as
    seen by an operator who looks through the robot's cameras, 003 §IV-D), about the centre of
    the workspace; :func:`falcon_sdk_to_cs0` converts the Novint SDK's frame.
    """
    return ChannelLayout(
        [
            vec3("falcon/pos", -FALCON_POS_LIMIT_M, FALCON_POS_LIMIT_M, unit="m, CS0 axes"),
            ChannelGroup("falcon/button", FALCON_BUTTONS, 0.0, 1.0, unit="1 pressed, 0 released"),
        ]
    )


def falcon_sdk_to_cs0(pos_sdk_m: np.ndarray) -> np.ndarray:
    """A handle position from the Novint Falcon SDK (x right, y up, z towards the user, metres
    about the workspace centre) in the CS0-parallel axes of ``falcon/pos``: forward = −z,
    left = −x, up = y (a right-handed rotation, so det(A) > 0 stays true, 003 §IV-C.1)."""
    x, y, z = np.asarray(pos_sdk_m, dtype=float)
    return np.array([-z, -x, y])


def omni_layout() -> ChannelLayout:
    """Omni channels: ``omni/q/{0..5}`` [rad], then ``omni/button/<name>`` (8 channels)."""
    joints = [
        scalar(f"omni/q/{i}", lo - OMNI_JOINT_MARGIN_RAD, hi + OMNI_JOINT_MARGIN_RAD, unit="rad")
        for i, (lo, hi) in enumerate(OMNI_JOINT_RANGES_RAD)
    ]
    buttons = ChannelGroup("omni/button", OMNI_BUTTONS, 0.0, 1.0, unit="1 pressed, 0 released")
    return ChannelLayout([*joints, buttons])


# --- Euler angles (003 §III-A: Z-Y-X) ----------------------------------------------------------
# TODO(geometry): these two belong in bimanual_gym/geometry.py; they are built from its primitives.


def rpy_to_quat_wxyz(rpy_rad: np.ndarray) -> np.ndarray:
    """Unit quaternion (wxyz, w >= 0) of Z-Y-X Euler angles o = [φ, θ, ψ] = [roll, pitch, yaw]
    [rad].

    R = R_z(ψ) R_y(θ) R_x(φ) (003 §III-A's Z-Y-X convention, ROS's roll-pitch-yaw). 003 §V writes
    the T1 target o_d = [φ_d θ_d ψ_d]; we read φ, θ, ψ as roll, pitch, yaw. The product
    q_z(ψ) ⊗ q_y(θ) ⊗ q_x(φ) written out (it runs every step).
    """
    roll, pitch, yaw = (0.5 * float(a) for a in rpy_rad)
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    q = np.array(
        [
            cy * cp * cr + sy * sp * sr,
            cy * cp * sr - sy * sp * cr,
            cy * sp * cr + sy * cp * sr,
            sy * cp * cr - cy * sp * sr,
        ]
    )
    return q if q[0] >= 0.0 else -q


def quat_wxyz_to_rpy(quat_wxyz: np.ndarray) -> np.ndarray:
    """[roll, pitch, yaw] [rad] of a unit quaternion (wxyz), pitch in [-π/2, π/2].

    At pitch = ±π/2 (gimbal lock) roll is set to 0 and yaw carries the whole rotation about z.
    The rotation matrix entries it needs, written out from the (normalised) quaternion.
    """
    w, x, y, z = (float(v) for v in quat_wxyz)
    s = 2.0 / (w * w + x * x + y * y + z * z)
    r20 = s * (x * z - w * y)
    pitch = math.asin(max(-1.0, min(1.0, -r20)))
    if abs(r20) < 1.0 - 1e-12:
        roll = math.atan2(s * (y * z + w * x), 1.0 - s * (x * x + y * y))
        yaw = math.atan2(s * (x * y + w * z), 1.0 - s * (y * y + z * z))
    else:
        roll = 0.0
        yaw = math.atan2(-s * (x * y - w * z), 1.0 - s * (x * x + z * z))
    return np.array([roll, pitch, yaw])


# --- Maps and fields (pure) --------------------------------------------------------------------


def affine_map(handle_pos_m: np.ndarray, scale: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """diag(scale) p_f + offset: 003 eq. 10 (p_d = A p_f + b) and eq. 12 (o_d = C o_f + d).

    Args:
        handle_pos_m: p_f, shape (3,), the Falcon handle position [m].
        scale: the diagonal of A [-] or C [rad/m] ("a scale in our case", 003 §IV-C.1), (3,).
        offset: b [m] or d [rad], (3,).
    """
    return np.asarray(scale, dtype=float) * np.asarray(handle_pos_m, dtype=float) + offset


def anchored_offset(handle_pos_m: np.ndarray, scale: np.ndarray, held: np.ndarray) -> np.ndarray:
    """The offset b (or d) for which :func:`affine_map` of ``handle_pos_m`` gives ``held``."""
    return np.asarray(held, dtype=float) - np.asarray(scale, dtype=float) * handle_pos_m


def attractive_force(
    point: np.ndarray,
    attractor: np.ndarray,
    stiffness: float,
    damping: float = 0.0,
    error_rate: np.ndarray | None = None,
) -> np.ndarray:
    """Attractive potential-field force K (x_a − x) + D d/dt(x_a − x) of 003 eq. 13.

    Points from ``point`` towards ``attractor`` with magnitude K ‖x_a − x‖ when D = 0 (the
    values of 003 §V). Units: N with K in N/m and positions in m (N/rad and rad in orientation).

    Args:
        point: x, where the spring is attached (the commanded pose), shape (n,).
        attractor: x_a, its rest point, shape (n,).
        stiffness: K ≥ 0.
        damping: D ≥ 0.
        error_rate: d/dt(x_a − x), needed when D > 0, shape (n,).
    """
    force = stiffness * (np.asarray(attractor, dtype=float) - np.asarray(point, dtype=float))
    if damping != 0.0:
        if error_rate is None:
            raise ValueError("damping > 0 needs error_rate")
        force = force + damping * np.asarray(error_rate, dtype=float)
    return force


def saturate(force: np.ndarray, max_norm: float) -> np.ndarray:
    """``force`` scaled down, direction kept, so that its norm is at most ``max_norm``."""
    norm = math.hypot(*force)
    return force * (max_norm / norm) if norm > max_norm else force


def predict_axis(displacement_m: np.ndarray, min_travel_m: float, dominance: float) -> int | None:
    """The handle axis (0, 1, 2) the operator means to move along, or None while undecided.

    Three hypotheses, one per axis, each with evidence |Δ_k|, the net travel along it since the
    map was anchored; the leader is accepted when |Δ_k| ≥ ``min_travel_m`` and |Δ_k| ≥
    ``dominance`` × the runner-up (see the module docstring; 003 §IV-C.1 names the method only).
    """
    evidence = [abs(float(d)) for d in displacement_m]
    if len(evidence) != 3:
        raise ValueError(f"displacement_m must have 3 components, got {len(evidence)}")
    order = sorted(range(3), key=evidence.__getitem__)  # stable: ties keep the lower axis first
    best, second = evidence[order[-1]], evidence[order[-2]]
    if best >= min_travel_m and best >= dominance * second:
        return order[-1]
    return None


def omni_map_matrix(signs: tuple[int, ...]) -> np.ndarray:
    """E of 003 eq. 15, shape (7, 6): E[OMNI_TO_BAXTER[j], j] = signs[j], row 3 (e0) zero."""
    E = np.zeros((len(BAXTER_JOINTS), OMNI_JOINTS))
    E[list(OMNI_TO_BAXTER), range(OMNI_JOINTS)] = signs
    return E


def omni_joint_map(q_omni_rad: np.ndarray, E: np.ndarray, f_rad: np.ndarray) -> np.ndarray:
    """q_d = E q_p + f, 003 eq. 15: 6 Omni joint angles [rad] → 7 Baxter joint targets [rad]."""
    return E @ np.asarray(q_omni_rad, dtype=float) + f_rad


# --- Falcon ------------------------------------------------------------------------------------


class FalconMode(enum.IntEnum):
    """Control mode m of 003 §IV-C.1."""

    POSITION = 0
    ORIENTATION = 1


def _check_vec3(name: str, value: tuple[float, ...], positive: bool) -> None:
    v = np.asarray(value, dtype=float)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or (positive and not np.all(v > 0.0)):
        kind = "positive " if positive else ""
        raise ValueError(f"{name} must be 3 finite {kind}numbers, got {value!r}")


def _check_nonneg(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value >= 0.0):
            raise ValueError(f"{name} must be finite and >= 0, got {value!r}")


def _check_positive(obj: object, names: tuple[str, ...]) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (math.isfinite(value) and value > 0.0):
            raise ValueError(f"{name} must be finite and > 0, got {value!r}")


@dataclass(frozen=True)
class FalconConfig:
    """Parameters of the Falcon map, assistance and intention prediction.

    From 003 §V: ``k_position`` = 10 [N/m], ``k_orientation`` = 15 [N/rad], both dampings 0
    ("K = diag({10, 10, 10}) ... D = 0_3,3; ... K = diag({15, 15, 15}) and D = 0_3,3").

    Ours (003 gives the form of eq. 10 and 12 but not A, b, C, d; b and d are re-anchored, see
    the module docstring):

    * ``position_scale`` (diagonal of A) = 10 [-]: the Falcon's 0.1 m workspace spans 1 m, about
      the width of Baxter's reachable workspace in front of it (003: the remote workspace "was
      bigger than the local one", so motions were magnified); the deadman clutches for more.
    * ``orientation_scale`` (diagonal of C) = 30 [rad/m]: one 0.1 m stroke spans 3 rad, more than
      the initial orientation error e_o(0) = 2.34 rad of 003 eq. 19. Handle x, y, z move roll,
      pitch and yaw.
    * intention prediction: ``intention_min_travel_m`` = 5 mm (≈ 80× the Falcon's 400 dpi
      resolution, 0.15 rad of rotation), ``intention_dominance`` = 2, ``unlock_travel_m`` = 2 cm
      (where the perpendicular field, K C = 450 N/m on the handle, saturates the Falcon's 8.9 N);
      a lock ends when the handle rests: slower than ``rest_speed_m_s`` = 2 cm/s (above the
      ≈ 1 cm/s of physiological tremor, below voluntary motion; speed low-passed over ~3
      samples) for ``rest_unlock_s`` = 0.3 s (longer than the pauses inside one motion).
    * ``max_force_n``: the Falcon's peak force (datasheet). ``sample_period_s``: the device
      sample period, used for ė in eq. 13 when D > 0 (the env's 20 ms operator step).
    """

    position_scale: tuple[float, float, float] = (10.0, 10.0, 10.0)
    orientation_scale: tuple[float, float, float] = (30.0, 30.0, 30.0)
    k_position: float = 10.0
    d_position: float = 0.0
    k_orientation: float = 15.0
    d_orientation: float = 0.0
    intention_min_travel_m: float = 0.005
    intention_dominance: float = 2.0
    unlock_travel_m: float = 0.02
    rest_speed_m_s: float = 0.02
    rest_unlock_s: float = 0.3
    lock_command: bool = False
    max_force_n: float = FALCON_MAX_FORCE_N
    sample_period_s: float = 0.02

    def __post_init__(self) -> None:
        # 003 §IV-C.1: "we define det(A) > 0"; positive scales also keep each handle axis on its
        # own remote axis, so forces are rendered along the same axes.
        _check_vec3("position_scale", self.position_scale, positive=True)
        _check_vec3("orientation_scale", self.orientation_scale, positive=True)
        _check_nonneg(self, ("k_position", "d_position", "k_orientation", "d_orientation"))
        _check_positive(
            self, ("intention_min_travel_m", "unlock_travel_m", "max_force_n", "sample_period_s")
        )
        _check_nonneg(self, ("rest_speed_m_s", "rest_unlock_s"))
        if not (math.isfinite(self.intention_dominance) and self.intention_dominance >= 1.0):
            raise ValueError(f"intention_dominance must be >= 1, got {self.intention_dominance!r}")


@dataclass(frozen=True)
class FalconCommand:
    """What the Falcon commands for the left end effector at one sample.

    ``pos_m`` [m] and ``rpy_rad`` [rad] (roll, pitch, yaw; see :func:`rpy_to_quat_wxyz`) in the
    robot base frame CS0, ``quat_wxyz`` the same orientation; ``engaged``: deadman held and the
    map valid (False: hold, no motion command); ``locked_axis``: the handle axis the
    orientation motion is locked to (None when unlocked or in position mode).
    """

    pos_m: np.ndarray
    rpy_rad: np.ndarray
    quat_wxyz: np.ndarray
    mode: FalconMode
    engaged: bool
    gripper: bool
    locked_axis: int | None


class FalconInterface:
    """Falcon channels → left end-effector pose command and the assistance force (003 §IV-C.1)."""

    def __init__(self, config: FalconConfig | None = None) -> None:
        self.config = config if config is not None else FalconConfig()
        self.layout = falcon_layout()
        self.action_names = self.layout.names
        self._pos_slice = self.layout.slice("falcon/pos")
        self._button_slice = self.layout.slice("falcon/button")
        self._A = np.array(self.config.position_scale)
        self._C = np.array(self.config.orientation_scale)
        self.reset(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]))

    def reset(self, ee_pos_m: np.ndarray, ee_quat_wxyz: np.ndarray) -> None:
        """Hold the arm's current pose; position mode, disengaged, nothing held from the device."""
        self._pos_cmd = np.array(ee_pos_m, dtype=float)
        self._rpy_cmd = quat_wxyz_to_rpy(ee_quat_wxyz)
        self._rpy_raw = self._rpy_cmd.copy()
        self._mode = FalconMode.POSITION
        self._engaged = False
        self._needs_anchor = True
        self._b = np.zeros(3)
        self._d = np.zeros(3)
        self._anchor_handle = np.zeros(3)
        self._clear_lock()
        self._held = np.zeros(self.layout.size)
        self._gripper = False
        self._prev_error: np.ndarray | None = None
        self._measured: tuple[np.ndarray, np.ndarray] | None = None

    def _clear_lock(self) -> None:
        self._last_handle: np.ndarray | None = None
        self._rest_s = 0.0
        self._speed = 0.0
        self._locked_axis: int | None = None
        self._lock_handle = np.zeros(3)
        self._rpy_lock = np.zeros(3)

    @property
    def mode(self) -> FalconMode:
        return self._mode

    def sanitize(self, channels: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Replace dropouts (module docstring); returns (clean channels, names of the faulty)."""
        # The handle position is held as a whole: a partly valid position is no position.
        clean, faults, self._held = _hold_dropouts(
            "falcon",
            channels,
            self.layout,
            self.action_names,
            self._held,
            self._button_slice.start,
            whole=self._pos_slice,
        )
        return clean, faults

    def update(self, channels: np.ndarray) -> tuple[FalconCommand, tuple[str, ...]]:
        """One device sample → (pose command, names of the channels that were dropouts)."""
        clean, faults = self.sanitize(channels)
        handle = clean[self._pos_slice]
        deadman, pos_button, ori_button, gripper = clean[self._button_slice] >= BUTTON_PRESSED_AT
        self._gripper = bool(gripper)
        if pos_button and not ori_button:
            self._set_mode(FalconMode.POSITION)
        elif ori_button and not pos_button:
            self._set_mode(FalconMode.ORIENTATION)
        pos_dropout = any(name.startswith("falcon/pos/") for name in faults)
        if not deadman or pos_dropout:
            self._engaged = False
            self._needs_anchor = True
            self._clear_lock()
        else:
            if self._needs_anchor:
                self._anchor(handle)
            self._engaged = True
            if self._mode is FalconMode.POSITION:
                self._pos_cmd = affine_map(handle, self._A, self._b)
            else:
                self._update_orientation(handle)
        return self.command(), faults

    def _set_mode(self, mode: FalconMode) -> None:
        if mode is not self._mode:
            self._mode = mode
            self._needs_anchor = True
            self._clear_lock()

    def _anchor(self, handle: np.ndarray) -> None:
        """Re-anchor the active map so that the current handle position gives the held pose
        (the active half taken from the measured pose when the env has told it)."""
        if self._measured is not None and self._needs_anchor:
            if self._mode is FalconMode.POSITION:
                self._pos_cmd = self._measured[0].copy()
            else:
                self._rpy_cmd = self._measured[1].copy()
        self._b = anchored_offset(handle, self._A, self._pos_cmd)
        self._d = anchored_offset(handle, self._C, self._rpy_cmd)
        self._rpy_raw = self._rpy_cmd.copy()
        self._anchor_handle = handle.copy()
        self._clear_lock()
        self._needs_anchor = False
        self._prev_error = None

    def _update_orientation(self, handle: np.ndarray) -> None:
        c = self.config
        prev, self._last_handle = self._last_handle, handle.copy()
        if (
            prev is not None
            and math.hypot(*(handle - prev).tolist()) < c.rest_speed_m_s * c.sample_period_s
        ):
            self._rest_s += c.sample_period_s
        else:
            self._rest_s = 0.0
        if self._locked_axis is not None:
            off_line = handle - self._lock_handle
            off_line[self._locked_axis] = 0.0
            broke_away = math.hypot(*off_line.tolist()) > c.unlock_travel_m
            if broke_away or self._rest_s >= c.rest_unlock_s:
                # The operator breaks away or the motion is over: hold, then predict again.
                self._anchor(handle)
                return
        self._rpy_raw = affine_map(handle, self._C, self._d)
        if self._locked_axis is None:
            axis = predict_axis(
                handle - self._anchor_handle, c.intention_min_travel_m, c.intention_dominance
            )
            if axis is not None:
                self._locked_axis = axis
                self._lock_handle = handle.copy()
                self._rpy_lock = self._rpy_raw.copy()
                self._prev_error = None
        if self._locked_axis is not None and c.lock_command:
            rpy = self._rpy_lock.copy()
            rpy[self._locked_axis] = self._rpy_raw[self._locked_axis]
            self._rpy_cmd = rpy
        else:
            self._rpy_cmd = self._rpy_raw.copy()

    def channels_for(
        self,
        pos_m: np.ndarray,
        quat_wxyz: np.ndarray,
        deadman: bool,
        mode: FalconMode,
        gripper: bool,
    ) -> np.ndarray:
        """The Falcon channels (7,) of a perfect operator who means the left end effector at
        (``pos_m``, ``quat_wxyz``) in CS0, given this map's state after its last update.

        With the deadman held in an unchanged, anchored mode, the handle goes where eq. 10
        (position mode: p_f = A⁻¹ (p_d − b)) or eq. 12 (orientation mode: o_f = C⁻¹ (o_d − d),
        o_d the Z-Y-X angles of ``quat_wxyz`` taken nearest to the current command) gives the
        meant pose; the other half of the pose is held by the map whatever is meant (the Falcon
        commands one half at a time). A step that (re)anchors the map — deadman pressed again,
        mode switched — commands no motion (the map re-anchors at the arm's measured pose), so
        the handle is put at the workspace centre there. When the meant pose needs the handle
        beyond the Falcon's workspace the operator clutches: this step releases the deadman with
        the handle at the centre, the next one presses it again (two steps without motion).
        """
        mode = FalconMode(mode)
        buttons = [
            float(deadman),
            float(mode is FalconMode.POSITION),
            float(mode is FalconMode.ORIENTATION),
            float(gripper),
        ]
        handle = np.zeros(3)
        if deadman and self._engaged and not self._needs_anchor and mode is self._mode:
            if mode is FalconMode.POSITION:
                handle = (np.asarray(pos_m, dtype=float) - self._b) / self._A
            else:
                rpy = quat_wxyz_to_rpy(quat_wxyz)
                rpy = self._rpy_raw + (rpy - self._rpy_raw + math.pi) % (2.0 * math.pi) - math.pi
                handle = (rpy - self._d) / self._C
            if np.max(np.abs(handle)) > FALCON_WORKSPACE_M:  # clutch
                handle = np.zeros(3)
                buttons[0] = 0.0
        return np.array([*handle, *buttons])

    def hold(self, ee_pos_m: np.ndarray, ee_quat_wxyz: np.ndarray) -> None:
        """Tell the map the arm's measured pose (after each physics step). While disengaged the
        command holds it (where the arm stopped when the deadman was released); when a mode is
        (re)engaged its half of the pose starts from it. Either way the arm does not jump."""
        self._measured = (np.array(ee_pos_m, dtype=float), quat_wxyz_to_rpy(ee_quat_wxyz))
        if not self._engaged:
            self._pos_cmd, self._rpy_cmd = self._measured[0].copy(), self._measured[1].copy()
            self._rpy_raw = self._rpy_cmd.copy()

    def command(self) -> FalconCommand:
        """The pose command after the last update."""
        return FalconCommand(
            pos_m=self._pos_cmd.copy(),
            rpy_rad=self._rpy_cmd.copy(),
            quat_wxyz=rpy_to_quat_wxyz(self._rpy_cmd),
            mode=self._mode,
            engaged=self._engaged,
            gripper=self._gripper,
            locked_axis=self._locked_axis if self._mode is FalconMode.ORIENTATION else None,
        )

    def haptic_force(self, ee_pos_m: np.ndarray) -> np.ndarray:
        """Force [N] for the Falcon to render after the last update, in the handle axes, (3,).

        Position mode: eq. 13's restoring force K (p^L − p_d) + D d/dt(p^L − p_d), towards the
        arm's measured position ``ee_pos_m`` = p^L [m]. Orientation mode: K_o P⊥ (o_lock − o),
        the two springs perpendicular to the locked axis pulling the handle back onto the lock
        line (zero until an axis is locked). Zero while disengaged (the handle is free to be
        repositioned). Saturated at ``max_force_n``.
        """
        c = self.config
        if not self._engaged:
            self._prev_error = None
            return np.zeros(3)
        if self._mode is FalconMode.POSITION:
            point, attractor = self._pos_cmd, np.asarray(ee_pos_m, dtype=float)
            k, d = c.k_position, c.d_position
        elif self._locked_axis is None:
            self._prev_error = None
            return np.zeros(3)
        else:
            perpendicular = np.ones(3)
            perpendicular[self._locked_axis] = 0.0
            point, attractor = perpendicular * self._rpy_raw, perpendicular * self._rpy_lock
            k, d = c.k_orientation, c.d_orientation
        error = attractor - point
        rate = None
        if d != 0.0:
            prev = self._prev_error
            rate = np.zeros(3) if prev is None else (error - prev) / c.sample_period_s
        self._prev_error = error
        return saturate(attractive_force(point, attractor, k, d, rate), c.max_force_n)


# --- Omni --------------------------------------------------------------------------------------


def _default_omni_offset() -> tuple[float, ...]:
    """f that maps the middle of the Omni's ranges to Baxter's neutral posture (signs +1)."""
    E = omni_map_matrix((1,) * OMNI_JOINTS)
    return tuple(float(v) for v in np.array(BAXTER_NEUTRAL_Q_RAD) - E @ OMNI_CENTRE_RAD)


@dataclass(frozen=True)
class OmniConfig:
    """Parameters of the Omni joint map (003 eq. 15) and of the force feedback.

    003 fixes the structure of E (±1 per joint pair, zero third row) but not its signs nor f.
    Ours: ``signs`` all +1 — the sign depends on how each device's joint angles are zeroed and
    oriented, which 003 does not give; flip one when a joint moves the wrong way for a given
    device driver. ``offset_rad`` (f, 7 values, f_3 the held e0 angle) maps the middle of the
    Omni's joint ranges to Baxter's neutral posture; :meth:`centred` rebuilds it for other signs.

    Force feedback (003 §IV-C.2: "filtered using a low-pass discrete filter ... only a
    negligible time delay ... After the filtering, the signal is scaled"; no numbers given). Ours:
    2nd-order Butterworth low-pass (:func:`~bimanual_gym.interface.emg.butterworth2`),
    ``force_cutoff_hz`` = 10 Hz at ``sample_rate_hz`` = 50 Hz (the env's operator rate): the
    group delay at DC, √2 / (2π f_c) ≈ 23 ms, is about one operator step, and the hand's
    voluntary force modulation lies below ≈ 5 Hz. ``force_scale`` = 0.2: the 15 N upper force
    bound of T2 renders as 3 N, just under the Omni's ``max_force_n`` = 3.3 N, where it saturates.
    """

    signs: tuple[int, ...] = (1, 1, 1, 1, 1, 1)
    offset_rad: tuple[float, ...] = _default_omni_offset()
    force_scale: float = 0.2
    force_cutoff_hz: float = 10.0
    sample_rate_hz: float = 50.0
    max_force_n: float = OMNI_MAX_FORCE_N

    def __post_init__(self) -> None:
        if len(self.signs) != OMNI_JOINTS or any(s not in (1, -1) for s in self.signs):
            raise ValueError(f"signs must be {OMNI_JOINTS} values of +1 or -1, got {self.signs!r}")
        f = np.asarray(self.offset_rad, dtype=float)
        if f.shape != (len(BAXTER_JOINTS),) or not np.all(np.isfinite(f)):
            raise ValueError(f"offset_rad must be 7 finite angles [rad], got {self.offset_rad!r}")
        _check_positive(self, ("force_cutoff_hz", "sample_rate_hz", "max_force_n"))
        _check_nonneg(self, ("force_scale",))
        if not self.force_cutoff_hz < 0.5 * self.sample_rate_hz:
            raise ValueError(
                f"force_cutoff_hz {self.force_cutoff_hz} must be below Nyquist "
                f"({0.5 * self.sample_rate_hz} Hz)"
            )

    @classmethod
    def centred(
        cls, signs: tuple[int, ...], held_e0_rad: float = 0.0, **kwargs: float
    ) -> OmniConfig:
        """Config whose f maps the middle of the Omni ranges to Baxter's neutral posture."""
        neutral = np.array(BAXTER_NEUTRAL_Q_RAD)
        neutral[BAXTER_HELD_JOINT] = held_e0_rad
        return cls.centred_at(tuple(neutral), signs, **kwargs)

    @classmethod
    def centred_at(
        cls, q_rad: tuple[float, ...], signs: tuple[int, ...] = (1,) * OMNI_JOINTS, **kwargs: float
    ) -> OmniConfig:
        """Config whose f maps the middle of the Omni ranges to the Baxter posture ``q_rad``
        (its e0 is the held joint's angle)."""
        f = np.asarray(q_rad, dtype=float) - omni_map_matrix(signs) @ OMNI_CENTRE_RAD
        return cls(signs=tuple(signs), offset_rad=tuple(float(v) for v in f), **kwargs)


class ForceFeedback:
    """F/T force → force rendered on the Omni: low-pass, scale, saturate (003 §IV-C.2).

    A :func:`butterworth2` low-pass per axis (direct form II transposed, starting from rest),
    then × ``scale`` and saturation of the norm at ``max_force_n``. Input: the contact force on
    the tool [N] (what the operator should feel), in the frame the device renders in (3,).
    """

    def __init__(
        self, cutoff_hz: float, sample_rate_hz: float, scale: float, max_force_n: float
    ) -> None:
        self._b, self._a = butterworth2("lowpass", cutoff_hz, sample_rate_hz)
        self.scale = scale
        self.max_force_n = max_force_n
        self.reset()

    def reset(self) -> None:
        self._z1 = np.zeros(3)
        self._z2 = np.zeros(3)
        self._rendered = np.zeros(3)

    def update(self, force_n: np.ndarray) -> tuple[np.ndarray, bool]:
        """One sample → (rendered force [N], (3,); True when the input was a dropout)."""
        x = np.asarray(force_n, dtype=float)
        if x.shape != (3,):
            raise ValueError(f"force_n must have shape (3,), got {x.shape}")
        if not np.all(np.isfinite(x)):
            return self._rendered.copy(), True
        b0, b1, b2 = self._b
        _, a1, a2 = self._a
        y = b0 * x + self._z1
        self._z1 = b1 * x - a1 * y + self._z2
        self._z2 = b2 * x - a2 * y
        self._rendered = saturate(self.scale * y, self.max_force_n)
        return self._rendered.copy(), False


@dataclass(frozen=True)
class OmniCommand:
    """Baxter right-arm joint targets ``q_rad`` (s0..w2) [rad], (7,); ``engaged``: deadman held."""

    q_rad: np.ndarray
    engaged: bool
    gripper: bool


class OmniInterface:
    """Omni channels → right-arm joint targets (003 eq. 14-15) and F/T force feedback."""

    def __init__(self, config: OmniConfig | None = None) -> None:
        self.config = config if config is not None else OmniConfig()
        c = self.config
        self.layout = omni_layout()
        self.action_names = self.layout.names
        self.E = omni_map_matrix(c.signs)
        self.f = np.array(c.offset_rad)
        self._q_slice = slice(0, OMNI_JOINTS)
        self._button_slice = self.layout.slice("omni/button")
        self.feedback = ForceFeedback(
            c.force_cutoff_hz, c.sample_rate_hz, c.force_scale, c.max_force_n
        )
        self.reset()

    def reset(self, q_baxter_rad: np.ndarray | None = None) -> None:
        """Hold ``q_baxter_rad`` (default: the map of the Omni's centre) until the deadman."""
        if q_baxter_rad is None:
            q_baxter_rad = omni_joint_map(np.array(OMNI_CENTRE_RAD), self.E, self.f)
        self._q_cmd = np.array(q_baxter_rad, dtype=float)
        if self._q_cmd.shape != (len(BAXTER_JOINTS),):
            raise ValueError(f"q_baxter_rad must have shape (7,), got {self._q_cmd.shape}")
        self._held = np.concatenate([OMNI_CENTRE_RAD, np.zeros(len(OMNI_BUTTONS))])
        self._engaged = False
        self._gripper = False
        self.feedback.reset()

    def sanitize(self, channels: np.ndarray) -> tuple[np.ndarray, tuple[str, ...]]:
        """Replace dropouts (module docstring); returns (clean channels, names of the faulty)."""
        clean, faults, self._held = _hold_dropouts(
            "omni",
            channels,
            self.layout,
            self.action_names,
            self._held,
            self._button_slice.start,
        )
        return clean, faults

    def update(self, channels: np.ndarray) -> tuple[OmniCommand, tuple[str, ...]]:
        """One device sample → (joint command, names of the channels that were dropouts)."""
        clean, faults = self.sanitize(channels)
        deadman, gripper = clean[self._button_slice] >= BUTTON_PRESSED_AT
        self._engaged = bool(deadman)
        self._gripper = bool(gripper)
        if self._engaged:
            self._q_cmd = omni_joint_map(clean[self._q_slice], self.E, self.f)
        return self.command(), faults

    def channels_for(self, q_baxter_rad: np.ndarray, deadman: bool, gripper: bool) -> np.ndarray:
        """The Omni channels (8,) of a perfect operator meaning the right arm at the joint
        targets ``q_baxter_rad`` (7,): eq. 15 inverted, q_p = Eᵀ (q_d − f) (E has one ±1 per
        column, so EᵀE = I; the held e0 drops out), clipped to the Omni's joint ranges."""
        q_p = self.E.T @ (np.asarray(q_baxter_rad, dtype=float) - self.f)
        lo, hi = np.array(OMNI_JOINT_RANGES_RAD).T
        return np.array([*np.clip(q_p, lo, hi), float(deadman), float(gripper)])

    def command(self) -> OmniCommand:
        """The joint command after the last update."""
        return OmniCommand(self._q_cmd.copy(), self._engaged, self._gripper)


def _hold_dropouts(
    device: str,
    channels: np.ndarray,
    layout: ChannelLayout,
    names: tuple[str, ...],
    held: np.ndarray,
    deadman: int,
    whole: slice | None = None,
) -> tuple[np.ndarray, tuple[str, ...], np.ndarray]:
    """The devices' bad-input rule: a non-finite or out-of-range channel keeps its last valid
    value (``whole``: a group dropped together), except the deadman, which reads *released*
    (fail-safe). Returns (clean channels, faulty channel names, the new held values)."""
    a = np.array(channels, dtype=np.float64)
    if a.shape != (layout.size,):
        raise ValueError(f"{device} channels must have shape ({layout.size},), got {a.shape}")
    ok = (a >= layout.low) & (a <= layout.high)  # False for NaN (every bound is finite)
    if ok.all():
        return a, (), a
    if whole is not None and not ok[whole].all():
        ok[whole] = False
    bad = ~ok
    a[bad] = held[bad]
    if bad[deadman]:
        a[deadman] = 0.0  # fail-safe: a lost deadman is a released deadman
    return a, tuple(names[i] for i in np.flatnonzero(bad)), a
