"""Damped least-squares inverse kinematics, for initial configurations (not for control)."""

from __future__ import annotations

import mujoco
import numpy as np

from bimanual_gym.geometry import rotvec_between


def solve_ik(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    site_id: int,
    qpos_ids: np.ndarray,
    dof_ids: np.ndarray,
    pos: np.ndarray,
    quat_wxyz: np.ndarray,
    q_init: np.ndarray,
    iterations: int = 300,
    damping: float = 1e-3,
    tol: float = 1e-6,
) -> tuple[np.ndarray, float]:
    """Joint positions putting ``site_id`` at (pos, quat); returns (q, residual norm).

    ``data`` is used as scratch: its qpos entries ``qpos_ids`` are overwritten. Joint limits are
    respected by clipping every iterate.
    """
    jac = np.zeros((6, model.nv))
    err = np.zeros(6)
    site_quat = np.zeros(4)
    lo = model.jnt_range[model.dof_jntid[dof_ids], 0]
    hi = model.jnt_range[model.dof_jntid[dof_ids], 1]
    q = np.clip(np.asarray(q_init, dtype=float), lo, hi)
    residual = np.inf
    for _ in range(iterations):
        data.qpos[qpos_ids] = q
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        err[:3] = pos - data.site_xpos[site_id]
        mujoco.mju_mat2Quat(site_quat, data.site_xmat[site_id])
        # Rotation error as the world-frame rotation vector taking the site to the target.
        rotvec_between(quat_wxyz, site_quat, out=err[3:])
        residual = float(np.linalg.norm(err))
        if residual < tol:
            break
        mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
        j = jac[:, dof_ids]
        step = j.T @ np.linalg.solve(j @ j.T + damping * np.eye(6), err)
        q = np.clip(q + step, lo, hi)
    return q, residual
