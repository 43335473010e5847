"""Baxter MJCF (robots/assets/baxter/baxter.xml) against its published kinematics.

Expected frames are recomputed here with numpy from the baxter_description URDF joint origins
and, independently, from the D-H link lengths of Williams, "Baxter Humanoid Robot Kinematics"
(2017), not read from the MJCF.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np
import pytest

import bimanual_gym
from bimanual_gym.channels import SIDES

XML = Path(bimanual_gym.__file__).parent / "robots" / "assets" / "baxter" / "baxter.xml"
JOINTS = ("s0", "s1", "e0", "e1", "w0", "w1", "w2")
RANGES = {
    "s0": (-1.7016, 1.7016),
    "s1": (-2.147, 1.047),
    "e0": (-3.0541, 3.0541),
    "e1": (-0.05, 2.618),
    "w0": (-3.059, 3.059),
    "w1": (-1.5707, 2.094),
    "w2": (-3.059, 3.059),
}
TORQUE = {"s0": 50, "s1": 50, "e0": 50, "e1": 50, "w0": 15, "w1": 15, "w2": 15}
HP = np.pi / 2
# baxter_description URDF: (xyz, rpy) of arm_mount, s0 ... w2, hand (fixed).
URDF_CHAIN = [
    ((0.055695, 0, 0.011038), (0, 0, 0)),
    ((0.069, 0, 0.27035), (-HP, 0, 0)),
    ((0.102, 0, 0), (HP, 0, HP)),
    ((0.069, 0, 0.26242), (-HP, -HP, 0)),
    ((0.10359, 0, 0), (HP, 0, HP)),
    ((0.01, 0, 0.2707), (-HP, -HP, 0)),
    ((0.115975, 0, 0), (HP, 0, HP)),
]
HAND = (0, 0, 0.11355)


def _rot(axis: int, a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    i, j = [(1, 2), (2, 0), (0, 1)][axis]
    r = np.eye(3)
    r[i, i], r[i, j], r[j, i], r[j, j] = c, -s, s, c
    return r


def _tf(xyz, rpy, q: float = 0.0) -> np.ndarray:
    t = np.eye(4)
    r, p, y = rpy
    t[:3, :3] = _rot(2, y) @ _rot(1, p) @ _rot(0, r) @ _rot(2, q)
    t[:3, 3] = xyz
    return t


def urdf_flange(side: str, q) -> np.ndarray:
    """Hand (flange) frame in the torso frame, from the URDF joint origins."""
    sign = 1.0 if side == "left" else -1.0
    t = _tf((0.024645, sign * 0.219645, 0.118588), (0, 0, sign * 0.7854))
    for (xyz, rpy), qi in zip(URDF_CHAIN, q, strict=True):
        t = t @ _tf(xyz, rpy, qi)
    return t @ _tf(HAND, (0, 0, 0))


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_path(str(XML))


def _pose(model, qs: dict[str, np.ndarray]) -> mujoco.MjData:
    data = mujoco.MjData(model)
    for side, q in qs.items():
        for name, v in zip(JOINTS, q, strict=True):
            data.joint(f"{side}/{name}").qpos = v
    mujoco.mj_kinematics(model, data)
    return data


def test_fourteen_joints_with_documented_ranges_and_torques(model):
    assert model.njnt == 14 and model.nu == 0
    for side in SIDES:
        for name in JOINTS:
            j = model.joint(f"{side}/{name}")
            assert j.type[0] == mujoco.mjtJoint.mjJNT_HINGE
            assert j.limited[0]
            np.testing.assert_allclose(j.range, RANGES[name])
            np.testing.assert_allclose(model.jnt_actfrcrange[j.id], [-TORQUE[name], TORQUE[name]])
            assert model.jnt_actfrclimited[j.id]
    moving = [model.body(b).name for b in range(model.nbody) if model.body_weldid[b] != 0]
    assert len(moving) == 16
    for name in moving:
        assert model.body_gravcomp[model.body(name).id] == 1.0, name
    for side in SIDES:
        assert model.sensor(f"{side}/ft_force").type[0] == mujoco.mjtSensor.mjSENS_FORCE
        assert model.sensor(f"{side}/ft_torque").type[0] == mujoco.mjtSensor.mjSENS_TORQUE


@pytest.mark.parametrize("side", SIDES)
def test_zero_pose_flange_matches_published_kinematics(model, side):
    sign = 1.0 if side == "left" else -1.0
    data = _pose(model, {})
    expected = urdf_flange(side, np.zeros(7))
    for site in ("flange", "ee"):
        s = data.site(f"{side}/{site}")
        np.testing.assert_allclose(s.xpos, expected[:3, 3], atol=1e-6)
        np.testing.assert_allclose(s.xmat.reshape(3, 3), expected[:3, :3], atol=1e-6)
    # Williams (2017) D-H lengths: at q = 0 the arm is straight along the mount's 45 deg axis,
    # L1 + L2 + L4 + L6 out and L0 - L3 - L5 up from the s0 axis, z out of the flange along it.
    l0, l1, l2, l3, l4, l5, l6 = 0.27035, 0.069, 0.102 + 0.26242, 0.069, 0.37429, 0.010, 0.229525
    s0 = np.array([0.064027, sign * 0.259027, 0.129626])
    axis = np.array([np.cos(0.7854), sign * np.sin(0.7854), 0.0])
    dh = s0 + (l1 + l2 + l4 + l6) * axis + np.array([0, 0, l0 - l3 - l5])
    np.testing.assert_allclose(data.site(f"{side}/flange").xpos, dh, atol=1e-6)
    z_out = data.site(f"{side}/flange").xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(z_out, axis, atol=1e-6)
    np.testing.assert_allclose(data.body(f"{side}/upper_shoulder").xpos, s0, atol=1e-6)


@pytest.mark.parametrize("seed", range(5))
def test_random_pose_flange_matches_urdf_chain(model, seed):
    rng = np.random.default_rng(seed)
    qs = {s: np.array([rng.uniform(*RANGES[n]) for n in JOINTS]) for s in SIDES}
    data = _pose(model, qs)
    for side in SIDES:
        expected = urdf_flange(side, qs[side])
        np.testing.assert_allclose(data.site(f"{side}/flange").xpos, expected[:3, 3], atol=1e-6)
        np.testing.assert_allclose(
            data.site(f"{side}/flange").xmat.reshape(3, 3), expected[:3, :3], atol=1e-6
        )


@pytest.mark.parametrize("seed", range(5))
def test_arms_mirror_symmetric_about_torso_xz_plane(model, seed):
    rng = np.random.default_rng(seed)
    q_left = np.array([rng.uniform(*RANGES[n]) for n in JOINTS])
    # Reflection y -> -y flips the sense of the joints whose axis lies in the x-z plane
    # (s0, e0, w0, w2 at q = 0) and keeps s1, e1, w1.
    mirror = np.array([-1, 1, -1, 1, -1, 1, -1])
    data = _pose(model, {"left": q_left, "right": mirror * q_left})
    flip = np.array([1.0, -1.0, 1.0])
    for link in (
        "upper_shoulder",
        "lower_shoulder",
        "upper_elbow",
        "lower_elbow",
        "upper_forearm",
        "lower_forearm",
        "wrist",
        "hand",
    ):
        np.testing.assert_allclose(
            data.body(f"right/{link}").xpos, flip * data.body(f"left/{link}").xpos, atol=1e-9
        )
    np.testing.assert_allclose(
        data.site("right/flange").xmat.reshape(3, 3)[:, 2],
        flip * data.site("left/flange").xmat.reshape(3, 3)[:, 2],
        atol=1e-9,
    )


@pytest.mark.parametrize("timestep", [0.001, 0.002])
def test_gravity_compensated_arms_stay_still(model, timestep):
    model = mujoco.MjModel.from_xml_path(str(XML))
    model.opt.timestep = timestep
    data = mujoco.MjData(model)
    q0 = np.array([0.3, -0.5, 0.2, 1.2, -0.3, 0.9, 0.1] * 2)
    q0[7:] *= np.array([-1, 1, -1, 1, -1, 1, -1])
    data.qpos[:] = q0
    mujoco.mj_forward(model, data)
    assert data.ncon == 0
    mujoco.mj_step(model, data, nstep=round(2.0 / timestep))
    counts = {mujoco.mjtWarning(i).name: w.number for i, w in enumerate(data.warning) if w.number}
    assert not counts, counts
    np.testing.assert_allclose(data.qpos, q0, atol=1e-6)
    assert np.abs(data.qvel).max() < 1e-6
    # At rest the flange sensors read the hand's weight (gravcomp acts in joint space).
    hand = model.body("left/hand").mass[0]
    assert np.linalg.norm(data.sensor("left/ft_force").data) == pytest.approx(hand * 9.81, rel=1e-3)
