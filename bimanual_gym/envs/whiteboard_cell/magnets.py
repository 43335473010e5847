"""The magnets holding the whiteboard on Baxter's left wrist (003 §IV-A: "a plate with 7
neodymium magnets") and their detachment.

The magnets are a weld between the board and the left hand (``add_tools``). ``detach_force_n``
= 32 N, **calibrated** (fitted to 003's outcomes, not measured; an outcome the simulated study
then reproduces is no evidence on its own — ``scripts/study_003.py --detach-force 25`` / ``40``
reruns it beside): the weld breaks when the force it carries along the board normal (push or pull)
exceeds it. 003 gives no figure but two outcomes that pin one: without assistance F_max =
29.09 ± 9.61 N and 7 of 21 subjects dropped the board, with it F_max = 16.91 ± 9.12 N and 1 of
21. If F_max is normal, the threshold exceeded by a third of the first group is 29.09 + 0.43 ·
9.61 = 33.2 N, by 1/21 of the second 16.91 + 1.67 · 9.12 = 32.1 N: both give ≈ 32 N. Checked
once per operator step (20 ms).

Detachment changes MuJoCo *state* only (``data.eq_active``, ``data.xfrc_applied``), never the
model: while held, the board's weight is carried for Baxter's controller (its payload is in its
gravity model, like the eraser's) by an applied force equal and opposite to it at its centre of
mass; when the magnets let go the weld is deactivated and that force removed, so the board
falls.
"""

from __future__ import annotations

import mujoco

DETACH_FORCE_N = 32.0  # calibrated on 003's F_max and drop counts (module docstring)
_EQUALITY = int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)


class Magnets:
    """The weld ``weld`` holding body ``board``: its load along the board normal, attach and
    release (module docstring). Ids resolved once, at construction."""

    def __init__(self, model: mujoco.MjModel, weld: str = "magnets", board: str = "board") -> None:
        self._weld = model.equality(weld).id
        self._board = model.body(board).id
        if model.body_gravcomp[self._board] != 0.0:
            raise ValueError(f"{board!r} must not use gravcomp: the magnets carry its weight")
        # The board's weight, carried while held (world axes, at its centre of mass).
        self._payload = -float(model.body_subtreemass[self._board]) * model.opt.gravity
        # MuJoCo puts equality rows first, in the order of their ids: the weld's force is rows
        # 0-2 if it is the scene's first active equality (checked when read).
        if self._weld != 0:
            raise ValueError("the magnets' weld must be the scene's first equality")

    def attach(self, data: mujoco.MjData) -> None:
        data.eq_active[self._weld] = 1
        data.xfrc_applied[self._board, :3] = self._payload

    def release(self, data: mujoco.MjData) -> None:
        """The magnets let go; the board falls."""
        data.eq_active[self._weld] = 0
        data.xfrc_applied[self._board, :3] = 0.0

    def attached(self, data: mujoco.MjData) -> bool:
        return bool(data.eq_active[self._weld])

    def normal_force(self, data: mujoco.MjData, normal: list[float]) -> float:
        """|f · n| [N]: the weld's constraint force (its first three rows: the force, world
        axes) along the board normal ``normal``; 0 once released."""
        if not data.eq_active[self._weld] or data.nefc < 3:
            return 0.0
        if data.efc_type[0] != _EQUALITY or data.efc_id[0] != self._weld:
            raise RuntimeError("the magnets' weld is not the first constraint")  # model changed
        f0, f1, f2 = data.efc_force[:3].tolist()
        return abs(f0 * normal[0] + f1 * normal[1] + f2 * normal[2])
