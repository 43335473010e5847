"""002's suit as live input: its LSL streams cover the action, and drive CapRemoval over the
loopback; a glove stream that stops releases its hand."""

from __future__ import annotations

import uuid

import gymnasium as gym
import numpy as np

import bimanual_gym  # noqa: F401
from bimanual_gym.inputs import LslSource, drive
from bimanual_gym.inputs.mocap import mocap_streams

ENV_ID = "bimanual_gym/CapRemoval-v0"


def test_the_streams_feed_every_action_channel_once():
    env = gym.make(ENV_ID).unwrapped
    channels = [c for s in mocap_streams() for c in s.channels]
    assert sorted(channels) == sorted(env.action_names)
    assert [s.name for s in mocap_streams("x/")] == ["x/left/glove", "x/right/glove", "x/spine"]


class _PushThenRead:
    """Each read first pushes one sample per stream (no threads: see tests/test_inputs.py)."""

    live = True
    n_steps = None

    def __init__(self, source, push) -> None:
        self.source, self.push = source, push
        self.action_names = source.action_names

    def reset(self, env) -> None:
        self.source.reset(env)

    def read(self, t: float) -> np.ndarray:
        self.push(t)
        return self.source.read(t)

    def close(self) -> None:
        self.source.close()


def test_the_suit_over_lsl_drives_the_a1_and_a_lost_glove_stops_it(pylsl):
    env = gym.make(ENV_ID)
    u = env.unwrapped
    prefix = f"{uuid.uuid4().hex[:8]}/"
    streams = mocap_streams(prefix)
    outlets = {
        s.name: pylsl.StreamOutlet(
            pylsl.StreamInfo(s.name, s.type, len(s.channels), 60.0, pylsl.cf_double64, s.name)
        )
        for s in streams
    }
    index = {n: i for i, n in enumerate(u.action_names)}
    stop_s, max_age_s = 1.5, 0.3
    identity = np.array([1.0, 0.0, 0.0, 0.0])

    def push(t: float) -> None:
        forward = min(0.1, 0.2 * t)  # the left hand closed, moving forward: the A1 walks
        poses = {
            h: (np.array([0.25 + (forward if h == "left" else 0.0), 0.2, 1.0]), identity)
            for h in ("left", "right")
        }
        triggers = {"left": (True, False, True), "right": (False, False, False)}
        action = u.interface.channels(poses, triggers, identity)
        for s in streams:
            if s.name == f"{prefix}left/glove" and t >= stop_s:
                continue  # the left glove's stream stops
            outlets[s.name].push_sample(action[[index[c] for c in s.channels]].tolist())

    source = LslSource(streams, u.interface.layout, max_age_s=max_age_s, resolve_timeout_s=10.0)
    x0 = None
    try:
        env.reset(seed=0)
        x0 = float(u.data.joint("a1/x").qpos[0])
        result = drive(env, _PushThenRead(source, push), seconds=3.0, seed=0)
    finally:
        source.close()
    assert result.steps == round(3.0 / u.dt)
    assert float(u.data.joint("a1/x").qpos[0]) - x0 > 0.05  # it walked while the glove streamed
    assert abs(u.data.joint("a1/x").qvel[0]) < 0.01  # and stopped once it was lost
    assert result.sensor_faults["left/hand_pos/x"] > 0
    assert u.operator_state["left"].mode == 0
