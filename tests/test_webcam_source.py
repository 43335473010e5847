"""The live webcam source (bimanual_gym.inputs.webcam) without a webcam or MediaPipe: a fake
camera and a fake tracker drive the frame → landmarks → channels path, its timing (newest frame,
held, NaN when stale), the mirror, the background thread and its errors, ShelfBricks-v0 through
``drive`` and the command line's ``--source webcam``; MediaPipe's result objects are stood in
for by objects of the same shape; OpenCV reads a video file where it is installed."""

from __future__ import annotations

import argparse
import sys
import time
import types

import gymnasium as gym
import numpy as np
import pytest
from test_webcam_mapping import PHI, landmarks_for

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.cli import CliError, _open_source
from bimanual_gym.inputs import webcam
from bimanual_gym.inputs.mediapipe_pose import (
    POSE_INDEX,
    LandmarkFrame,
    kinect_channels,
)
from bimanual_gym.inputs.source import ChannelNameError, drive
from bimanual_gym.inputs.teleop import DeviceNotFoundError
from bimanual_gym.inputs.webcam import (
    HolisticTracker,
    OpenCvCamera,
    WebcamError,
    WebcamSource,
    landmark_frame,
)
from bimanual_gym.interface.kinect import Anthropometry, Gesture, skeleton_points
from bimanual_gym.interface.kinect.skeleton import kinect_layout

LAYOUT = kinect_layout()


def _frames(n):
    """n landmark frames of an arm moving (the simulated operator's skeleton's)."""
    out = []
    for k in range(n):
        points = skeleton_points(PHI + 0.01 * k, Anthropometry(), Gesture.NONE)
        out.append(landmarks_for(points)[0])
    return out


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


class FakeCamera:
    """Images whose first pixel numbers the frame; None where ``gaps`` says so."""

    def __init__(self, n, clock, period_s=1 / 30, gaps=()):
        self.n, self.clock, self.period_s, self.gaps = n, clock, period_s, set(gaps)
        self.k, self.opened, self.closed = 0, False, False

    def open(self):
        self.opened = True

    def read(self):
        k = self.k
        self.k += 1
        if k in self.gaps or k >= self.n:
            return None
        image = np.zeros((4, 6, 3), dtype=np.uint8)
        image[0, 0, 0] = k
        image[0, -1, 1] = 1  # marks the image's right edge (the mirror test)
        return image, self.clock()

    def close(self):
        self.closed = True


class FakeTracker:
    """Looks the frame up by its number (what a tracker would see in that image)."""

    def __init__(self, frames):
        self.frames, self.seen, self.opened, self.closed = frames, [], False, False

    def open(self):
        self.opened = True

    def process(self, rgb):
        self.seen.append(rgb.copy())
        return self.frames[int(rgb[0, 0, 0] if rgb[0, 0, 1] == 0 else rgb[0, -1, 0])]

    def close(self):
        self.closed = True


@pytest.fixture
def env():
    e = gym.make("bimanual_gym/ShelfBricks-v0")
    yield e
    e.close()


def test_each_image_is_tracked_mapped_and_served(env):
    frames, clock = _frames(5), FakeClock()
    camera, tracker = FakeCamera(5, clock), FakeTracker(frames)
    source = WebcamSource(camera, tracker, background=False, clock=clock)
    source.reset(env)
    assert camera.opened and tracker.opened
    for k in range(5):
        np.testing.assert_array_equal(source.read(k / 30), kinect_channels(frames[k]))
        clock.now += 1 / 30
    assert source.frames == 5 and np.isfinite(source.tracking_s)
    source.close()
    assert camera.closed and tracker.closed


def test_a_missing_image_holds_the_last_frame_then_goes_nan(env):
    frames, clock = _frames(3), FakeClock()
    camera = FakeCamera(3, clock, gaps={1, 2})  # images 1 and 2 never come
    source = WebcamSource(camera, FakeTracker(frames), background=False, clock=clock, max_age_s=0.1)
    source.reset(env)
    first = source.read(0.0)
    clock.now += 1 / 30  # no image: frame 0 (33 ms old) held
    np.testing.assert_array_equal(source.read(1 / 30), first)
    clock.now += 0.1  # 133 ms > max_age_s: missing, every channel NaN (the interface's dropout)
    stale = source.read(2 / 30)
    assert np.isnan(stale).all() and stale.shape == (LAYOUT.size,)
    state, faults = env.unwrapped.interface.decode(stale)
    assert not state["left"].tracked and "kinect/tracking/ShoulderLeft" in faults


def test_a_mirrored_camera_is_flipped_back_before_tracking(env):
    frames, clock = _frames(2), FakeClock()
    tracker = FakeTracker(frames)
    source = WebcamSource(FakeCamera(2, clock), tracker, mirror=True, background=False, clock=clock)
    source.reset(env)
    source.read(0.0)
    seen = tracker.seen[0]
    assert seen[0, 0, 1] == 1 and seen[0, -1, 1] == 0  # the right edge is now on the left
    assert seen.flags["C_CONTIGUOUS"]


def test_the_background_thread_serves_the_newest_frame_and_reports_failures(env):
    frames = _frames(3)
    tracker = FakeTracker(frames)
    source = WebcamSource(FakeCamera(3, time.monotonic), tracker, max_age_s=60.0)
    source.reset(env)
    deadline = time.monotonic() + 10.0
    while source.frames < 3 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert source.frames == 3
    np.testing.assert_array_equal(source.read(0.0), kinect_channels(frames[2]))
    source.close()

    class Broken(FakeTracker):
        def process(self, rgb):
            raise OSError("the model crashed")

    source = WebcamSource(FakeCamera(3, time.monotonic), Broken(frames))
    source.reset(env)
    deadline = time.monotonic() + 10.0
    with pytest.raises(
        WebcamError, match="webcam thread failed: OSError: the model crashed"
    ) as info:
        while time.monotonic() < deadline:
            source.read(0.0)
            time.sleep(0.01)
    assert isinstance(info.value.__cause__, OSError)
    source.close()


def test_an_odd_tracker_result_drops_its_image_not_the_session(env, monkeypatch):
    # Image 1: MediaPipe gives 20 pose landmarks; image 2: the mapping fails on its result.
    # Both are dropped (counted): frame 0 is held through max_age_s, then NaN; image 3 is served.
    frames, clock = _frames(4), FakeClock()
    mediapipe = [_pose_result(f) for f in frames]
    mediapipe[1].pose_world_landmarks.landmark.pop()

    class Holistic(FakeTracker):  # what HolisticTracker.process does with MediaPipe's result
        def process(self, rgb):
            return landmark_frame(mediapipe[int(rgb[0, 0, 0])], 640, 480)

    def mapping(frame, m):
        if frame.pose_m is not None and frame.pose_m[0, 0] == 1234.0:
            raise FloatingPointError("a result the mapping cannot place")
        return kinect_channels(frame, m)

    mediapipe[2].pose_world_landmarks.landmark[0].x = 1234.0
    monkeypatch.setattr(webcam, "kinect_channels", mapping)
    source = WebcamSource(
        FakeCamera(4, clock), Holistic(frames), background=False, clock=clock, max_age_s=0.05
    )
    source.reset(env)
    first = source.read(0.0)
    np.testing.assert_array_equal(first, kinect_channels(landmark_frame(mediapipe[0], 640, 480)))
    clock.now += 1 / 30
    np.testing.assert_array_equal(source.read(1 / 30), first)  # image 1 dropped: 0 held
    clock.now += 1 / 30
    assert np.isnan(source.read(2 / 30)).all()  # image 2 dropped, frame 0 67 ms old: NaN
    clock.now += 1 / 30
    assert np.isfinite(source.read(3 / 30)[: 3 * 25]).any()  # image 3: tracked again
    assert source.frames == 4 and source.dropped == 2
    source.close()


def test_the_source_drives_shelf_bricks(env):
    frames, clock = _frames(6), FakeClock()

    class Ticking(FakeCamera):  # the clock moves on by a camera period per image
        def read(self):
            self.clock.now += self.period_s
            return super().read()

    source = WebcamSource(Ticking(6, clock), FakeTracker(frames), background=False, clock=clock)
    result = drive(env, source, seconds=6 / 30, realtime=False)
    assert result.steps == 6 and not result.info["diverged"]
    expected = np.array([kinect_channels(f) for f in frames])
    np.testing.assert_array_equal(result.actions, expected)
    assert env.unwrapped.operator_state["left"].tracked
    source.close()


def test_other_envs_are_refused_with_what_the_source_gives():
    env = gym.make("bimanual_gym/BoxPickPlace-v0")
    source = WebcamSource(FakeCamera(1, time.monotonic), FakeTracker(_frames(1)))
    with pytest.raises(ChannelNameError, match="ShelfBricks"):
        source.reset(env)
    env.close()


def _pose_result(frame):
    """A MediaPipe Holistic result of the same shape as ``frame``'s pose, no hands."""
    points = np.hstack([frame.pose_m, frame.visibility[:, None]])
    return types.SimpleNamespace(
        pose_world_landmarks=_landmarks(points), left_hand_landmarks=None, right_hand_landmarks=None
    )


def _landmarks(points):
    return types.SimpleNamespace(
        landmark=[types.SimpleNamespace(x=x, y=y, z=z, visibility=v) for x, y, z, v in points]
    )


def test_mediapipe_results_become_landmark_frames():
    rng = np.random.default_rng(0)
    pose = rng.normal(size=(33, 4))
    hand = rng.uniform(size=(21, 4))
    result = types.SimpleNamespace(
        pose_world_landmarks=_landmarks(pose),
        left_hand_landmarks=None,
        right_hand_landmarks=_landmarks(hand),
    )
    frame = landmark_frame(result, width=640, height=480)
    np.testing.assert_array_equal(frame.pose_m, pose[:, :3])
    np.testing.assert_array_equal(frame.visibility, pose[:, 3])
    assert frame.hands["left"] is None
    # Normalised image coordinates → pixels; z is at x's scale.
    np.testing.assert_allclose(frame.hands["right"], hand[:, :3] * [640.0, 480.0, 640.0])
    none = types.SimpleNamespace(
        pose_world_landmarks=None, left_hand_landmarks=None, right_hand_landmarks=None
    )
    assert landmark_frame(none, 640, 480).pose_m is None
    assert POSE_INDEX["left_wrist"] == 15 and isinstance(frame, LandmarkFrame)


def test_without_the_extra_opening_names_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "mediapipe", None)  # import mediapipe fails
    with pytest.raises(ImportError, match=r"bimanual_gym\[webcam\]"):
        HolisticTracker().open()
    monkeypatch.setitem(sys.modules, "mediapipe", types.ModuleType("mediapipe"))  # 0.10.30+
    with pytest.raises(ImportError, match=r"0\.10\.21"):
        HolisticTracker().open()
    monkeypatch.setitem(sys.modules, "cv2", None)
    with pytest.raises(ImportError, match=r"bimanual_gym\[webcam\]"):
        OpenCvCamera(0).open()


def test_the_command_line_opens_a_webcam_source(env):
    args = argparse.Namespace(max_age=0.5)
    source = _open_source("webcam:2", args, env)
    assert isinstance(source, WebcamSource) and source.live and source.max_age_s == 0.5
    assert isinstance(source.camera, OpenCvCamera) and source.camera.device == 2
    assert isinstance(source.tracker, HolisticTracker)
    assert _open_source("webcam", None, env).camera.device == 0
    url = "rtsp://camera.local/stream"  # anything cv2.VideoCapture opens
    assert _open_source(f"webcam:{url}", None, env).camera.device == url
    with pytest.raises(CliError, match="max-age"):
        _open_source("webcam", argparse.Namespace(max_age=0.0), env)


def test_opencv_reads_rgb_images_and_names_a_missing_camera(tmp_path):
    cv2 = pytest.importorskip("cv2")
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (64, 48))
    if not writer.isOpened():
        pytest.skip("this OpenCV build writes no MJPG")
    bgr = np.zeros((48, 64, 3), dtype=np.uint8)
    bgr[..., 0] = 255  # blue in OpenCV's BGR
    for _ in range(3):
        writer.write(bgr)
    writer.release()
    camera = OpenCvCamera(str(path))
    camera.open()
    rgb, captured = camera.read()
    assert rgb.shape == (48, 64, 3) and rgb[..., 2].mean() > 200 and rgb[..., 0].mean() < 50
    assert abs(captured - time.monotonic()) < 5.0
    camera.close()
    with pytest.raises(DeviceNotFoundError, match="video"):
        OpenCvCamera(str(tmp_path / "no_such_camera.avi")).open()


def test_a_webcam_session_records_and_replays_bit_for_bit(tmp_path):
    from bimanual_gym.demos.recording import SessionRecorder, replay

    frames, clock = _frames(12), FakeClock()

    class Ticking(FakeCamera):
        def read(self):
            self.clock.now += 0.1  # 0.1 s between images: a third missing one is a dropout
            return super().read()

    camera = Ticking(12, clock, gaps={5, 6, 7})
    source = WebcamSource(camera, FakeTracker(frames), background=False, clock=clock)
    env = SessionRecorder(gym.make("bimanual_gym/ShelfBricks-v0"), tmp_path / "session")
    result = drive(env, source, seconds=12 / 30, seed=3, realtime=False)
    env.end_episode()
    env.close()
    source.close()
    # Images 5 and 6 missing: image 4 held (0.1, 0.2 s old); at 7 it is 0.3 s old: all NaN.
    assert np.isnan(result.actions).all(axis=1).tolist() == [k == 7 for k in range(12)]
    recorded, replayed = replay(tmp_path / "session", 0)
    np.testing.assert_array_equal(replayed["qpos"], recorded["qpos"])
    np.testing.assert_array_equal(replayed["observation"], recorded["observation"])


def test_a_video_file_becomes_a_recording_at_its_frame_rate(tmp_path):
    cv2 = pytest.importorskip("cv2")
    from bimanual_gym.inputs.webcam import video_recording

    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (64, 48))
    if not writer.isOpened():
        pytest.skip("this OpenCV build writes no MJPG")
    for _ in range(4):
        writer.write(np.zeros((48, 64, 3), dtype=np.uint8))
    writer.release()
    frames = _frames(4)

    class InOrder(FakeTracker):  # JPEG frames lose the fake's pixel numbering: count instead
        def process(self, rgb):
            self.seen.append(rgb.shape)
            return self.frames[len(self.seen) - 1]

    tracker = InOrder(frames)
    recording = video_recording(path, tracker)
    np.testing.assert_allclose(recording.time, np.arange(4) / 15.0)
    np.testing.assert_array_equal(recording.values, [kinect_channels(f) for f in frames])
    assert tracker.seen == [(48, 64, 3)] * 4 and tracker.closed
    with pytest.raises(FileNotFoundError, match="video"):
        video_recording(tmp_path / "none.avi", InOrder(frames))
