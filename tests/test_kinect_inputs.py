"""Recorded skeletons for 001's env: a BVH file's joints → the Kinect channels (forward
kinematics, frames, names), written as CSV and driving ShelfBricks-v0 through a recording."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.inputs.bvh import joint_positions, kinect_recording, main, read_bvh
from bimanual_gym.inputs.recording import RecordingSource, read_channels
from bimanual_gym.inputs.source import drive
from bimanual_gym.interface.kinect.geometry import arm_angles, base_frame

# A performer facing +z, y up (cm): hips (the hip joints below the shoulders), a spine, a left
# arm held out to the left (+x); frame 2 bends the elbow 90° forward.
BVH = """HIERARCHY
ROOT Hips
{
  OFFSET 0 0 0
  CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation
  JOINT LeftUpLeg
  {
    OFFSET 18 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
  JOINT RightUpLeg
  {
    OFFSET -18 -5 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    End Site
    {
      OFFSET 0 -40 0
    }
  }
  JOINT Spine
  {
    OFFSET 0 10 0
    CHANNELS 3 Zrotation Xrotation Yrotation
    JOINT LeftArm
    {
      OFFSET 18 40 0
      CHANNELS 3 Zrotation Xrotation Yrotation
      JOINT LeftForeArm
      {
        OFFSET 30 0 0
        CHANNELS 3 Zrotation Xrotation Yrotation
        JOINT LeftHand
        {
          OFFSET 25 0 0
          CHANNELS 3 Zrotation Xrotation Yrotation
          JOINT LeftHandMiddle1
          {
            OFFSET 8 0 0
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 8 0 0
            }
          }
          JOINT LeftHandThumb1
          {
            OFFSET 3 0 4
            CHANNELS 3 Zrotation Xrotation Yrotation
            End Site
            {
              OFFSET 3 0 3
            }
          }
        }
      }
    }
  }
}
MOTION
Frames: 2
Frame Time: 0.0333334
"""
N_CHANNELS = 6 + 3 * 8
ROWS = np.zeros((2, N_CHANNELS))
ROWS[:, 1] = 95.0  # hips 95 cm up
ROWS[1, 6 + 3 * 4 + 2] = -90.0  # frame 2: LeftForeArm Yrotation −90°: the forearm forward (+z)


def _write(tmp_path):
    path = tmp_path / "arm.bvh"
    path.write_text(BVH + "\n".join(" ".join(f"{v:g}" for v in row) for row in ROWS) + "\n")
    return path


def test_forward_kinematics_of_the_bvh_hierarchy(tmp_path):
    motion = read_bvh(_write(tmp_path))
    assert [j.name for j in motion.joints][:3] == ["Hips", "LeftUpLeg", "LeftUpLeg/end"]
    assert motion.frames.shape == (2, N_CHANNELS)
    p = joint_positions(motion)
    np.testing.assert_allclose(p["LeftArm"][0], [18.0, 145.0, 0.0])
    np.testing.assert_allclose(p["LeftHand"][0], [73.0, 145.0, 0.0])
    # Frame 2: the forearm turned −90° about y: from +x to +z (forward).
    np.testing.assert_allclose(p["LeftHand"][1], [48.0, 145.0, 25.0], atol=1e-9)


def test_bvh_joints_become_kinect_channels_the_geometry_reads(tmp_path):
    rec = kinect_recording(read_bvh(_write(tmp_path)), distance_m=2.0)
    names = rec.names
    row = dict(zip(names, rec.values[1], strict=True))
    assert row["kinect/tracking/ElbowLeft"] == 2.0 and row["kinect/tracking/Head"] == 0.0
    assert math.isnan(row["kinect/Head/x"])
    # The performer faces the sensor: their left is the sensor's −x, forward is −z.
    shoulder = np.array([row[f"kinect/ShoulderLeft/{a}"] for a in "xyz"])
    wrist = np.array([row[f"kinect/WristLeft/{a}"] for a in "xyz"])
    elbow = np.array([row[f"kinect/ElbowLeft/{a}"] for a in "xyz"])
    np.testing.assert_allclose(elbow - shoulder, [-0.30, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(wrist - elbow, [0.0, 0.0, -0.25], atol=1e-12)
    assert shoulder[2] == pytest.approx(2.0)
    joint = {n: np.array([row[f"kinect/{n}/{a}"] for a in "xyz"]) for n in ("HipRight", "HipLeft")}
    frame = base_frame(joint["HipRight"], joint["HipLeft"], shoulder)
    hand = np.array([row[f"kinect/HandLeft/{a}"] for a in "xyz"])
    thumb = np.array([row[f"kinect/ThumbLeft/{a}"] for a in "xyz"])
    angles = arm_angles(frame, shoulder, elbow, wrist, hand, thumb)
    assert angles.phi[3] == pytest.approx(math.pi / 2, abs=1e-9)  # the elbow at 90°
    assert angles.phi[1] == pytest.approx(math.pi / 2, abs=1e-9)  # the upper arm horizontal


def test_a_bvh_csv_drives_shelf_bricks(tmp_path):
    csv = tmp_path / "arm.csv"
    main([str(_write(tmp_path)), str(csv)])
    env = gym.make("bimanual_gym/ShelfBricks-v0")
    recording = read_channels(csv, env.unwrapped.action_names)
    result = drive(env, RecordingSource(recording, period_s=env.unwrapped.dt), seed=0)
    assert result.steps == 2 and not result.info["diverged"]
    assert not any(name.startswith("kinect/tracking/") for name in result.sensor_faults)
    # Frame 1's arm is straight (planes CDE and DEH do not exist: held and flagged); frame 2's
    # bent elbow defines every angle.
    kinect = env.unwrapped.interface
    kinect.reset()
    assert "kinect/ElbowLeft/x" in kinect.decode(recording.values[0])[1]
    assert kinect.decode(recording.values[1])[1] == ()
