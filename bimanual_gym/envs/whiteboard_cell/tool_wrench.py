"""The eraser's F/T reading after gravity compensation (003 eq. 24-27's force and torque).

MuJoCo's force/torque sensors give what the wrist exerts on hand + tool, in the sensor frame; at
rest that is the weight held up, −m g, and its moment c × (−m g) about the sensor (c: the
centre of mass of what hangs past the sensor, constant in the sensor frame: the hand and tool
are rigid). The environment's force on the tool is the rest of it with the sign flipped,
F_ext = −(F − F_rest), so compression against the board is F_z < 0, as in 003.
"""

from __future__ import annotations

import mujoco
import numpy as np


class ToolWrench:
    """Gravity compensation of the F/T sensors ``force``/``torque`` at site ``site``, for the
    subtree of body ``body`` (what hangs past the sensor). Constants computed once."""

    def __init__(
        self,
        model: mujoco.MjModel,
        body: str = "right/hand",
        site: str = "right/flange",
        force: str = "right/ft_force",
        torque: str = "right/ft_torque",
    ) -> None:
        hand = model.body(body).id
        self._site = model.site(site).id
        f, t = model.sensor(force), model.sensor(torque)
        self._force = slice(f.adr[0], f.adr[0] + 3)
        self._torque = slice(t.adr[0], t.adr[0] + 3)
        scratch = mujoco.MjData(model)
        mujoco.mj_forward(model, scratch)
        self.mass = float(model.body_subtreemass[hand])
        R = scratch.site_xmat[self._site].reshape(3, 3)
        self.com = R.T @ (scratch.subtree_com[hand] - scratch.site_xpos[self._site])
        self._c = self.com.tolist()
        self._gravity = model.opt.gravity.copy()

    def read(self, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(force [N], torque [N m], both the environment's on the tool in the sensor frame;
        R_ws, the sensor frame's rotation in the world, 3x3)."""
        R_ft = data.site_xmat[self._site].reshape(3, 3)
        hold = -self.mass * (R_ft.T @ self._gravity)
        force = -(data.sensordata[self._force] - hold)
        c = self._c  # c x hold, written out (np.cross costs 30x more here)
        h0, h1, h2 = hold.tolist()
        lever = np.array([c[1] * h2 - c[2] * h1, c[2] * h0 - c[0] * h2, c[0] * h1 - c[1] * h0])
        torque = -(data.sensordata[self._torque] - lever)
        return force, torque, R_ft
