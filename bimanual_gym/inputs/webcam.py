"""A webcam and MediaPipe Holistic in place of 001's Kinect (``ShelfBricks-v0``; extra ``webcam``).

:class:`WebcamSource` reads a camera through OpenCV (:class:`OpenCvCamera`), runs MediaPipe
Holistic on every image (:class:`HolisticTracker`: Pose's world landmarks and both hands'
landmarks, from the models inside the mediapipe 0.10.21 wheel; nothing is downloaded), maps each
result to the env's Kinect channels (:mod:`bimanual_gym.inputs.mediapipe_pose`, where the
frames, joints, tracking and hand states are documented) and serves the newest at every env step.

**Timing.** Capture and tracking run in a background thread at the camera's own rate (OpenCV's
``read`` waits for the next image); each mapped frame carries the time its image was captured
(``time.monotonic`` just after OpenCV returned it). :meth:`WebcamSource.read` returns the newest
frame captured at most ``max_age_s`` (0.25 s) ago, so a 30 fps camera gives a new body frame at
each of the env's 30 Hz steps and a slower one (or a slower tracker) is held over the steps
between (the zero-order hold recordings get); no frame that recent — a camera that stopped or
was unplugged, tracking stalled — gives NaN on every channel: the interface's dropout (README
"Bad input"). An image whose tracker result maps to no frame (:class:`OddResultError`: a wrong
landmark count, a mapping that fails on it) is dropped the same way and counted
(:attr:`WebcamSource.dropped`); only the camera or the tracker raising ends the capture thread,
and the next :meth:`~WebcamSource.read` raises :class:`WebcamError`. ``background=False``
captures and tracks one image inside each ``read`` instead
(the env loop then runs late by what that costs: for tests and slow machines).

**Mirrored cameras.** MediaPipe's left is the person's own left in an unmirrored image (the
hands are Holistic's from the pose's wrists of the same side). A camera or driver that mirrors
its image would swap the arms: ``mirror=True`` flips each image back before tracking.

Which camera: ``OpenCvCamera(device)`` takes OpenCV's index (``/dev/video<N>`` on Linux) or
anything ``cv2.VideoCapture`` opens (an IP camera's URL). On the command line:
``bimanual-gym collect --env bimanual_gym/ShelfBricks-v0 --source webcam[:INDEX|URL]``. A video
filmed earlier: :func:`video_recording`, or ``python -m bimanual_gym.inputs.webcam VIDEO
OUT.csv``, then ``--source csv:OUT.csv``.
"""

from __future__ import annotations

import argparse
import math
import os
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Protocol

import gymnasium as gym
import numpy as np

from bimanual_gym._extras import require
from bimanual_gym.channels import SIDES
from bimanual_gym.inputs.mediapipe_pose import (
    HAND_LANDMARKS,
    POSE_LANDMARKS,
    LandmarkFrame,
    PoseMapping,
    kinect_channels,
    kinect_recording,
)
from bimanual_gym.inputs.recording import ChannelRecording, write_channels
from bimanual_gym.inputs.source import DEFAULT_MAX_AGE_S, ChannelNameError
from bimanual_gym.inputs.teleop import DeviceNotFoundError
from bimanual_gym.interface.kinect.skeleton import kinect_layout


class OddResultError(ValueError):
    """One image's tracker result that maps to no frame (a wrong landmark count): that image is
    dropped (module docstring), the session goes on."""


class WebcamError(OSError):
    """The camera or the tracker failed in the capture thread: the session cannot go on."""


class Camera(Protocol):
    """Where images come from (:class:`OpenCvCamera`, or a fake in tests)."""

    def open(self) -> None: ...

    def read(self) -> tuple[np.ndarray, float] | None:
        """The next image, RGB uint8 (H, W, 3), and its capture time [s, ``time.monotonic``];
        None when the camera gave none."""
        ...

    def close(self) -> None: ...


class Tracker(Protocol):
    """Image → landmarks (:class:`HolisticTracker`, or a fake in tests)."""

    def open(self) -> None: ...

    def process(self, rgb: np.ndarray) -> LandmarkFrame: ...

    def close(self) -> None: ...


class OpenCvCamera:
    """A camera read through OpenCV (``cv2``, which the ``webcam`` extra brings with
    mediapipe). ``width``, ``height`` and ``fps`` are requested from the device, which may
    give others (OpenCV does not fail then; the tracker works at any size)."""

    def __init__(
        self, device: int | str = 0, width: int = 640, height: int = 480, fps: float = 30.0
    ) -> None:
        if isinstance(device, int) and device < 0:
            raise ValueError(f"device must be an index >= 0 or a path / URL, got {device!r}")
        if width <= 0 or height <= 0 or not fps > 0.0:
            raise ValueError("OpenCvCamera: width, height and fps must be > 0")
        self.device, self.width, self.height, self.fps = device, width, height, fps
        self._cv2: Any = None
        self._capture: Any = None

    def open(self) -> None:
        cv2 = require("cv2", "webcam")
        capture = cv2.VideoCapture(self.device)
        if not capture.isOpened():
            capture.release()
            raise DeviceNotFoundError(
                f"OpenCV could not open camera {self.device!r}. Check that it is connected "
                "(Linux: ls /dev/video*; the index is the N of /dev/videoN), that this user may "
                "read it (Linux: the video group) and that no other program holds it"
            )
        if isinstance(self.device, int):
            capture.set(cv2.CAP_PROP_FRAME_WIDTH, self.width)
            capture.set(cv2.CAP_PROP_FRAME_HEIGHT, self.height)
            capture.set(cv2.CAP_PROP_FPS, self.fps)
        self._cv2, self._capture = cv2, capture

    def read(self) -> tuple[np.ndarray, float] | None:
        if self._capture is None:
            raise RuntimeError("call open() first")
        ok, bgr = self._capture.read()
        captured = time.monotonic()
        if not ok or bgr is None:
            return None
        return self._cv2.cvtColor(bgr, self._cv2.COLOR_BGR2RGB), captured

    def close(self) -> None:
        if self._capture is not None:
            self._capture.release()
        self._capture = None


def landmark_frame(result: Any, width: int, height: int) -> LandmarkFrame:
    """MediaPipe Holistic's result (``pose_world_landmarks``, ``left_hand_landmarks``,
    ``right_hand_landmarks``: protobuf lists of ``landmark`` with x, y, z, visibility) of an
    image ``width`` x ``height`` pixels as a :class:`LandmarkFrame`: hand landmarks from
    MediaPipe's normalised image coordinates (x / width, y / height, z at x's scale) to
    pixels. A result of another shape raises :class:`OddResultError`."""
    world = result.pose_world_landmarks
    if world is None:
        return LandmarkFrame(None)
    points = world.landmark
    if len(points) != len(POSE_LANDMARKS):
        raise OddResultError(f"MediaPipe gave {len(points)} pose landmarks, expected 33")
    pose = np.array([(p.x, p.y, p.z) for p in points], dtype=float)
    visibility = np.array([p.visibility for p in points], dtype=float)
    hands: dict[str, np.ndarray | None] = {}
    scale = np.array([width, height, width], dtype=float)
    for side in SIDES:
        found = getattr(result, f"{side}_hand_landmarks")
        if found is None or len(found.landmark) != len(HAND_LANDMARKS):
            hands[side] = None
        else:
            hands[side] = np.array([(p.x, p.y, p.z) for p in found.landmark]) * scale
    return LandmarkFrame(pose, visibility, hands)


class HolisticTracker:
    """MediaPipe Holistic (the ``solutions`` API of mediapipe 0.10.21, extra ``webcam``) in
    video mode with its landmark smoothing: Pose's full model (``model_complexity=1``, the one
    the wheel ships; MediaPipe downloads the lite and heavy ones at run time, which this
    source must not) and its hands from the pose's wrists."""

    def __init__(
        self, min_detection_confidence: float = 0.5, min_tracking_confidence: float = 0.5
    ) -> None:
        for name, v in (
            ("min_detection_confidence", min_detection_confidence),
            ("min_tracking_confidence", min_tracking_confidence),
        ):
            if not 0.0 <= v <= 1.0:
                raise ValueError(f"HolisticTracker.{name} must be in [0, 1], got {v!r}")
        self.min_detection_confidence = min_detection_confidence
        self.min_tracking_confidence = min_tracking_confidence
        self._model: Any = None

    def open(self) -> None:
        mp = require("mediapipe", "webcam")
        holistic = getattr(getattr(mp, "solutions", None), "holistic", None)
        if holistic is None:
            raise ImportError(
                f"mediapipe {getattr(mp, '__version__', '?')} has no Holistic solution and "
                "ships no landmark models (both ended with 0.10.21); install "
                "'bimanual_gym[webcam]', which pins mediapipe==0.10.21"
            )
        self._model = holistic.Holistic(
            static_image_mode=False,
            model_complexity=1,
            smooth_landmarks=True,
            enable_segmentation=False,
            refine_face_landmarks=False,
            min_detection_confidence=self.min_detection_confidence,
            min_tracking_confidence=self.min_tracking_confidence,
        )

    def process(self, rgb: np.ndarray) -> LandmarkFrame:
        if self._model is None:
            raise RuntimeError("call open() first")
        height, width = rgb.shape[:2]
        return landmark_frame(self._model.process(rgb), width, height)

    def close(self) -> None:
        if self._model is not None:
            self._model.close()
        self._model = None


class WebcamSource:
    """The env's Kinect channels from a camera and a landmark tracker (module docstring)."""

    live = True
    n_steps = None

    def __init__(
        self,
        camera: Camera | None = None,
        tracker: Tracker | None = None,
        mapping: PoseMapping | None = None,
        *,
        max_age_s: float = DEFAULT_MAX_AGE_S,
        mirror: bool = False,
        background: bool = True,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (np.isfinite(max_age_s) and max_age_s > 0.0):
            raise ValueError(f"max_age_s must be finite and > 0, got {max_age_s!r}")
        self.camera = camera if camera is not None else OpenCvCamera()
        self.tracker = tracker if tracker is not None else HolisticTracker()
        self.mapping = mapping if mapping is not None else PoseMapping()
        self.max_age_s = max_age_s
        self.mirror = mirror
        self.background = background
        self._clock = clock
        self.action_names = kinect_layout().names
        self._missing = np.full(len(self.action_names), np.nan)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._latest: tuple[float, np.ndarray] | None = None
        self._error: BaseException | None = None
        self._opened = False
        self.frames = 0  # images tracked since the source was opened
        self.dropped = 0  # of those, the ones whose result mapped to no frame (OddResultError)
        self.tracking_s = float("nan")  # how long the last image's tracking took [s]

    def reset(self, env: gym.Env) -> None:
        names = tuple(env.unwrapped.action_names)
        if sorted(names) != sorted(self.action_names):
            raise ChannelNameError(
                "WebcamSource gives the Kinect v2 channels of 001's env "
                f"(bimanual_gym/ShelfBricks-v0); this env's {len(names)} action channels are "
                "others (docs/channels.md)"
            )
        if not self._opened:
            self._latest, self._error = None, None
            self.camera.open()
            try:
                self.tracker.open()
            except BaseException:
                self.camera.close()
                raise
            self._opened = True
        if self.background and self._thread is None:
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="webcam", daemon=True)
            self._thread.start()

    def _poll(self) -> bool:
        """Capture, track and map one image; False when the camera gave none."""
        got = self.camera.read()
        if got is None:
            return False
        rgb, captured = got
        if self.mirror:
            rgb = np.ascontiguousarray(rgb[:, ::-1])
        start = time.perf_counter()
        channels = self._channels(rgb)
        self.tracking_s = time.perf_counter() - start
        with self._lock:
            if channels is None:
                self.dropped += 1
            else:
                self._latest = (captured, channels)
            self.frames += 1
        return True

    def _channels(self, rgb: np.ndarray) -> np.ndarray | None:
        """The image's channels; None (the image dropped) where its result maps to no frame.
        What the tracker raises otherwise is the tracker failing: it ends the thread."""
        try:
            frame = self.tracker.process(rgb)
        except OddResultError:
            return None
        try:
            return kinect_channels(frame, self.mapping)
        except (ValueError, KeyError, ArithmeticError):  # a result the mapping cannot place
            return None

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                if not self._poll():
                    self._stop.wait(0.005)  # no image: try again soon, without spinning
            except Exception as exc:  # the camera or tracker: handed to the env loop by read()
                self._error = exc
                return

    def read(self, t: float) -> np.ndarray:
        if not self._opened:
            raise RuntimeError("call reset(env) first")
        if self._error is not None:
            error = self._error
            raise WebcamError(
                f"the webcam thread failed: {type(error).__name__}: {error}"
            ) from error
        if not self.background:
            self._poll()
        with self._lock:
            latest = self._latest
        if latest is None or self._clock() - latest[0] > self.max_age_s:
            return self._missing.copy()
        return latest[1].copy()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        if self._opened:
            self.tracker.close()
            self.camera.close()
            self._opened = False


def webcam_source(device: int | str = 0, **kwargs: Any) -> WebcamSource:
    """The camera ``device`` (OpenCV's index, or a path / URL) through MediaPipe Holistic as a
    channel source (opened at the first reset); ``kwargs`` go to :class:`WebcamSource`."""
    return WebcamSource(OpenCvCamera(device), HolisticTracker(), **kwargs)


def video_recording(
    path: str | os.PathLike,
    tracker: Tracker | None = None,
    mapping: PoseMapping | None = None,
    *,
    mirror: bool = False,
) -> ChannelRecording:
    """A video file through the tracker (default :class:`HolisticTracker`) as a recording of
    the env's Kinect channels, each frame at its index / the video's frame rate [s] (30 when
    the file gives none): a session filmed now, driven through the env later."""
    cv2 = require("cv2", "webcam")
    capture = cv2.VideoCapture(str(path))
    if not capture.isOpened():
        capture.release()
        raise FileNotFoundError(f"OpenCV could not open the video {str(path)!r}")
    fps = capture.get(cv2.CAP_PROP_FPS)
    fps = fps if math.isfinite(fps) and fps > 0.0 else 30.0
    tracker = tracker if tracker is not None else HolisticTracker()
    tracker.open()
    frames: list[LandmarkFrame] = []
    try:
        while True:
            ok, bgr = capture.read()
            if not ok or bgr is None:
                break
            rgb = cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)
            frames.append(tracker.process(np.ascontiguousarray(rgb[:, ::-1]) if mirror else rgb))
    finally:
        tracker.close()
        capture.release()
    if not frames:
        raise ValueError(f"{str(path)!r} holds no frame OpenCV could read")
    return kinect_recording(np.arange(len(frames)) / fps, frames, mapping)


def main(argv: Sequence[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description="a video → a Kinect-channel CSV for ShelfBricks")
    parser.add_argument("video", type=Path)
    parser.add_argument("out", type=Path, help="the CSV (or NPZ) to write")
    parser.add_argument("--mirror", action="store_true", help="the video is mirrored")
    args = parser.parse_args(argv)
    recording = video_recording(args.video, mirror=args.mirror)
    print(f"wrote {write_channels(args.out, recording)} ({len(recording.time)} frames)")


__all__ = [
    "Camera",
    "HolisticTracker",
    "OddResultError",
    "OpenCvCamera",
    "Tracker",
    "WebcamError",
    "WebcamSource",
    "landmark_frame",
    "main",
    "video_recording",
    "webcam_source",
]


if __name__ == "__main__":
    main()
