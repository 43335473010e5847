"""The whiteboard workcell of 003 §IV-A-B as MuJoCo parts: the board on its magnet plate, the
eraser after its F/T housing, the ink, the target's ghost and the cameras; the start postures.

Geometry and frames (our readings, 003 gives no sizes): the board frame CSw sits at the centre
of the board's front (wiped) face, z (B_w) its outward normal, x along the board's long side;
the eraser frame CSe at the centre of the eraser's felt face, z (B_e) out of the tool. The left
end-effector site ``left/ee`` is where the board's frame is while the magnets hold it;
``right/ee`` is CSe.
"""

from __future__ import annotations

import mujoco
import numpy as np

from bimanual_gym.envs.contact_sensors import add_contact_sensor
from bimanual_gym.geometry import quat_to_mat
from bimanual_gym.robots.baxter import BAXTER_FLOOR_Z_M

# --- the workcell ------------------------------------------------------------------------------
BOARD_HALF_M = (0.15, 0.11)  # a 30 x 22 cm board (003 does not give its size)
BOARD_THICKNESS_M = 0.008
BOARD_MASS_KG = 0.4
PLATE_HALF_M = (0.045, 0.045, 0.005)  # the magnet plate on the left hand, 1 cm thick
BOARD_FACE_Z_M = 2 * PLATE_HALF_M[2] + BOARD_THICKNESS_M  # CSw in the left hand frame
FT_BODY = (0.035, 0.015)  # F/T sensor housing on the right hand: radius, half length [m]
ERASER_HALF_M = (0.06, 0.025, 0.0175)  # felt face 12 x 5 cm
ERASER_FACE_Z_M = 2 * FT_BODY[1] + 2 * ERASER_HALF_M[2]  # CSe in the right hand frame
ERASER_MASS_KG = 0.15
FT_BODY_MASS_KG = 0.2
CELL_M = 0.01
WIPE_GAP_M = 0.001
FLOOR_Z_M = BAXTER_FLOOR_Z_M  # Baxter's pedestal

# Start postures [rad] (s0 s1 e0 e1 w0 w1 w2), found offline by IK and checked in the tests:
# the board at e_p(0) = 0.66 m, e_o(0) = 2.34 rad from the T1 target (near Rethink's neutral);
# the board at the target (T2); the eraser 18 cm off the board centre, facing it, e0 = 1.0 rad
# held (003 §IV-C.2 freezes Baxter's e0; 1.0 rad keeps the whole board within reach).
LEFT_Q_START = (-0.2985, -0.6625, -0.1711, 0.6868, 0.0039, 1.191, 0.2087)
LEFT_Q_TARGET = (-0.426725, -0.768932, -0.75039, 1.744057, -0.421179, 0.731091, -2.158723)
RIGHT_Q_HOME = (-0.025007, 0.693867, 1.0, 0.833786, 0.565207, 1.865996, -0.0688)
# Where the right arm waits while the board is being placed (T1, Clean): swung 0.8 rad out on
# s0, clear of the board's sweep (e0 the same: it is the joint the Omni map holds).
RIGHT_Q_PARK = (-0.825007, *RIGHT_Q_HOME[1:])


def right_start(subtasks: tuple[str, ...]) -> tuple[float, ...]:
    """The right arm's start: facing the board for T2 alone, parked when the board moves."""
    return RIGHT_Q_PARK if "pose" in subtasks else RIGHT_Q_HOME


ERASER_STANDOFF_M = 0.18


def ink_pattern() -> tuple[np.ndarray, np.ndarray]:
    """The painted pattern: (cell centres in the board frame [m], (n, 2); the full grid's
    mask (nx, ny)). A sine wave of amplitude 5 cm and one period across the board, 4 cm thick."""
    hx, hy = BOARD_HALF_M
    xs = np.arange(-hx + CELL_M / 2, hx, CELL_M)
    ys = np.arange(-hy + CELL_M / 2, hy, CELL_M)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    span = 2 * (hx - 0.02)
    wave = 0.05 * np.sin(2 * np.pi * (gx + hx - 0.02) / span)
    mask = (np.abs(gy - wave) <= 0.02) & (np.abs(gx) <= hx - 0.02)
    return np.column_stack([gx[mask], gy[mask]]), mask


def add_tools(spec: mujoco.MjSpec, pattern_xy: np.ndarray) -> None:
    """Magnet plate + whiteboard (free body welded to the plate, with its ink) and eraser."""
    hand = spec.body("left/hand")
    hand.add_geom(
        name="left/plate",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(PLATE_HALF_M),
        pos=[0.0, 0.0, PLATE_HALF_M[2]],
        rgba=[0.5, 0.5, 0.55, 1.0],
        mass=0.3,
    )
    spec.site("left/ee").pos = [0.0, 0.0, BOARD_FACE_Z_M]
    # No gravcomp: while the magnets hold it the board's weight is carried by an applied force
    # (Baxter's controller is told its payload), removed when they let go (magnets.py).
    board = spec.worldbody.add_body(name="board", pos=[0.0, 0.0, 1.0])
    board.sleep = mujoco.mjtSleepPolicy.mjSLEEP_NEVER
    board.add_freejoint(name="board")
    hx, hy = BOARD_HALF_M
    board.add_geom(
        name="board",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[hx, hy, BOARD_THICKNESS_M / 2],
        pos=[0.0, 0.0, -BOARD_THICKNESS_M / 2],
        rgba=[0.95, 0.95, 0.95, 1.0],
        mass=BOARD_MASS_KG,
        friction=[0.3, 0.005, 0.0001],
    )
    board.add_site(name="board", group=4)
    for k, (x, y) in enumerate(pattern_xy):
        board.add_geom(
            name=f"ink{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[CELL_M / 2, CELL_M / 2, 0.0002],
            pos=[float(x), float(y), 0.0002],
            contype=0,
            conaffinity=0,
            mass=0.0,
            group=1,
            rgba=[0.1, 0.2, 0.7, 1.0],
        )
    spec.add_exclude(bodyname1="board", bodyname2="left/hand")
    weld = spec.add_equality(
        name="magnets",
        type=mujoco.mjtEq.mjEQ_WELD,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        name1="board",
        name2="left/hand",
        solref=[0.004, 1.0],
    )
    # data: anchor (3), relpose = body2's pose in body1's frame (pos 3, quat 4), torquescale.
    weld.data = [0.0, 0.0, 0.0, 0.0, 0.0, -BOARD_FACE_Z_M, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0]

    rhand = spec.body("right/hand")
    tool = rhand.add_body(name="right/eraser", pos=[0.0, 0.0, 0.0], gravcomp=1.0)
    tool.add_geom(
        name="right/ft_housing",
        type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[FT_BODY[0], FT_BODY[1]],
        pos=[0.0, 0.0, FT_BODY[1]],
        rgba=[0.3, 0.3, 0.3, 1.0],
        mass=FT_BODY_MASS_KG,
    )
    ex, ey, ez = ERASER_HALF_M
    tool.add_geom(
        name="right/eraser",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[ex, ey, ez],
        pos=[0.0, 0.0, 2 * FT_BODY[1] + ez],
        rgba=[0.15, 0.15, 0.15, 1.0],
        mass=ERASER_MASS_KG,
        friction=[0.4, 0.005, 0.0001],
        # Felt: a softer contact than the default (≈ 5 mm of compression at 15 N).
        solref=[0.01, 1.0],
    )
    spec.site("right/ee").pos = [0.0, 0.0, ERASER_FACE_Z_M]
    add_contact_sensor(spec, "eraser_board", "right/eraser", "board")
    # 003 §IV-D: "Baxter's right hand camera ... facing longitudinally with the eraser", beside
    # it and looking along the eraser's axis (a camera looks along its -z).
    rhand.add_camera(
        name="right/hand_camera", pos=[0.0, 0.07, -0.06], xyaxes=[1, 0, 0, 0, -1, 0], fovy=70.0
    )


def add_target_and_cameras(
    spec: mujoco.MjSpec, target_pos: np.ndarray, target_quat_wxyz: np.ndarray
) -> None:
    """The reference pose as a ghost outline (003 §IV-D: "a virtual model of the whiteboard
    was placed in the target configuration, as a visual aid"; an outline, so it never hides the
    board's face), the overview camera and Baxter's front (chest) camera (003 §IV-D)."""
    world = spec.worldbody
    hx, hy = BOARD_HALF_M
    R = quat_to_mat(target_quat_wxyz)
    for k, (cx, cy, sx, sy) in enumerate(
        ((0, hy, hx, 0.003), (0, -hy, hx, 0.003), (hx, 0, 0.003, hy), (-hx, 0, 0.003, hy))
    ):
        world.add_geom(
            name=f"target_board{k}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[sx, sy, 0.002],
            pos=list(target_pos + R @ np.array([cx, cy, 0.0])),
            quat=list(target_quat_wxyz),
            contype=0,
            conaffinity=0,
            group=2,
            rgba=[0.2, 0.8, 0.3, 0.6],
        )
    world.add_camera(name="overview", pos=[2.0, 0.0, 0.9], xyaxes=[0.0, 1.0, 0.0, -0.35, 0.0, 0.94])
    world.add_camera(  # 003 §IV-D: Baxter's front (chest) camera
        name="front", pos=[0.25, 0.0, 0.55], xyaxes=[0.0, -1.0, 0.0, 0.6, 0.0, 0.8]
    )
