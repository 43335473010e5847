"""Live and recorded input (bimanual_gym.inputs): recordings, device mappings, LSL on loopback.

The device libraries are optional: tests that need pylsl or pygame skip without them; the
mappings are pure and tested without any device. LSL traffic stays on the loopback: the module's
LSL fixture points LSLAPICFG at a loopback-only configuration before liblsl is first used.
"""

from __future__ import annotations

import sys
import time
import uuid

import gymnasium as gym
import numpy as np
import pytest

import bimanual_gym  # noqa: F401  (registers the envs)
from bimanual_gym.demos.recording import SessionRecorder, episode_paths, load_episode
from bimanual_gym.geometry import quat_angle, quat_mul, rotvec_to_quat
from bimanual_gym.inputs import (
    GAMEPAD_AXES,
    GAMEPAD_BUTTONS,
    SPACEMOUSE_AXES,
    SPACEMOUSE_BUTTONS,
    AxisBinding,
    ButtonBinding,
    ChannelNameError,
    ChannelRecording,
    ChannelSource,
    DeviceMapping,
    DeviceNotFoundError,
    DeviceSource,
    LslSource,
    LslStream,
    LslStreamNotFound,
    PygameGamepad,
    PySpaceMouse,
    RecordingSource,
    drive,
    episode_channels,
    gamepad_mapping,
    myo_streams,
    read_channels,
    spacemouse_mapping,
    write_channels,
)
from bimanual_gym.inputs import docs as input_docs
from bimanual_gym.interface.emg import EmgFrontEnd, synthesize_raw_emg
from bimanual_gym.interface.gestures import Gesture
from bimanual_gym.policies.scripted_operator import ScriptedOperator

ENV_ID = "bimanual_gym/BoxPickPlace-v0"
DT = 0.02
POS_TOL_M = 1e-9  # the arm IK / FK round trip of MyoArmbands is exact to ~1e-15 m


@pytest.fixture(scope="module")
def env():
    env = gym.make(ENV_ID)
    env.reset(seed=0)
    yield env
    env.close()


def _pad(**axes_buttons) -> tuple[np.ndarray, np.ndarray]:
    axes = np.zeros(len(GAMEPAD_AXES))
    buttons = np.zeros(len(GAMEPAD_BUTTONS), dtype=bool)
    for name, value in axes_buttons.items():
        if name in GAMEPAD_AXES:
            axes[GAMEPAD_AXES.index(name)] = value
        else:
            buttons[GAMEPAD_BUTTONS.index(name)] = bool(value)
    return axes, buttons


def _decode(env, action):
    """What the env's interface decodes from one sample on its own (no engage blend)."""
    from dataclasses import replace

    from bimanual_gym.interface.myo_armbands import MyoArmbands

    interface = MyoArmbands(replace(env.unwrapped.interface.config, engage=False))
    states, faults = interface.decode(action)
    assert faults == ()
    return states


# -- recordings ------------------------------------------------------------------------------
def _random_recording(names, n=37, seed=0) -> ChannelRecording:
    rng = np.random.default_rng(seed)
    time_s = np.cumsum(rng.uniform(0.001, 0.05, n)) + 3.7
    values = rng.standard_normal((n, len(names))) * 10.0 ** rng.integers(-8, 8, (n, len(names)))
    values[3, 5] = np.nan
    return ChannelRecording(time_s, values, tuple(names))


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_recording_round_trip_is_bit_exact(env, tmp_path, suffix):
    names = env.unwrapped.action_names
    rec = _random_recording(names)
    back = read_channels(write_channels(tmp_path / f"rec{suffix}", rec), names)
    assert back.names == names
    np.testing.assert_array_equal(back.time, rec.time)
    np.testing.assert_array_equal(back.values, rec.values)  # NaN == NaN here


def test_npz_with_one_array_per_name_and_csv_empty_cells(env, tmp_path):
    names = env.unwrapped.action_names
    rec = _random_recording(names, n=5)
    path = tmp_path / "per_name.npz"
    # Reversed order on disk: reading returns the env's order.
    per_name = {n: rec.values[:, i] for i, n in reversed(list(enumerate(names)))}
    np.savez(path, time=rec.time, **per_name)
    back = read_channels(path, names)
    np.testing.assert_array_equal(back.values, rec.values)

    csv_path = tmp_path / "gaps.csv"
    csv_path.write_text("time,a,b\n0.0,1.5,\n0.1,nan,2\n")
    gaps = read_channels(csv_path)
    assert gaps.names == ("a", "b")
    np.testing.assert_array_equal(gaps.values, [[1.5, np.nan], [np.nan, 2.0]])


def test_recording_names_are_checked_against_the_env(env, tmp_path):
    names = list(env.unwrapped.action_names)
    bad = [*names[:-2], "left/elbow_imu/w", names[-2]]  # one missing, one unknown
    rec = ChannelRecording(np.arange(3) * DT, np.zeros((3, len(bad))), tuple(bad))
    path = write_channels(tmp_path / "bad.csv", rec)
    with pytest.raises(ChannelNameError) as err:
        read_channels(path, names)
    message = str(err.value)
    assert f"missing (1): {names[-1]}" in message
    assert "unknown (1): left/elbow_imu/w" in message
    with pytest.raises(ChannelNameError):
        RecordingSource(path).reset(env)
    assert len(message) < 400  # lists what is wrong, not all 56 names

    # A lab's log with other columns: refused, or dropped when asked to.
    home = env.unwrapped.home_action()
    extra = ChannelRecording(
        np.arange(3) * DT,
        np.hstack([np.tile(home, (3, 1)), np.ones((3, 2))]),
        (*names, "battery", "marker"),
    )
    path = write_channels(tmp_path / "log.csv", extra)
    with pytest.raises(ChannelNameError, match=r"unknown \(2\): battery, marker"):
        read_channels(path, names)
    assert read_channels(path, names, ignore_unknown=True).names == tuple(names)
    source = RecordingSource(path, ignore_unknown=True)
    source.reset(env)
    np.testing.assert_array_equal(next(iter(source)), home)
    with pytest.raises(ValueError, match="strictly increasing: row 2"):
        ChannelRecording(np.array([0.0, 0.1, 0.1]), np.zeros((3, 1)), ("a",))
    with pytest.raises(ValueError, match="no 'time' column"):
        (tmp_path / "no_time.csv").write_text("t,a\n0,1\n")
        read_channels(tmp_path / "no_time.csv")


def test_resampling_holds_the_last_sample():
    # 3 channels sampled at irregular instants starting at 10 s; value = sample index.
    time_s = 10.0 + np.array([0.0, 0.013, 0.02, 0.031, 0.07, 0.0801])
    rec = ChannelRecording(time_s, np.repeat(np.arange(6.0)[:, None], 3, axis=1), ("a", "b", "c"))
    source = RecordingSource(rec, period_s=DT)
    assert len(source) == 5  # floor(0.0801 / 0.02) + 1
    # Step k at 10 + 0.02 k: last sample at or before it (0.02 exactly on time → sample 2).
    assert [row[0] for row in source] == [0.0, 2.0, 3.0, 3.0, 4.0]
    np.testing.assert_array_equal(source.read(0.045), [3.0] * 3)
    np.testing.assert_array_equal(source.read(99.0), [4.0] * 3)  # held past the end


def test_driving_from_an_exported_session_reproduces_it(env, tmp_path):
    """Scripted operator → SessionRecorder → CSV export → RecordingSource → identical run."""
    operator = ScriptedOperator(seed=3)
    recorded_env = SessionRecorder(gym.make(ENV_ID), tmp_path / "session")
    recorded_env.reset(seed=5)
    operator.reset(recorded_env.unwrapped)
    for _ in range(40):
        recorded_env.step(operator.act())
    recorded_env.close()  # saves the episode

    exported = episode_channels(tmp_path / "session", 0)
    path = write_channels(tmp_path / "episode.csv", exported)
    replay_env = gym.make(ENV_ID)
    result = drive(replay_env, RecordingSource(path), seed=5)
    assert result.steps == 40 and not result.terminated
    np.testing.assert_array_equal(result.actions, exported.values)
    recorded = load_episode(episode_paths(tmp_path / "session")[0])
    np.testing.assert_array_equal(replay_env.unwrapped.data.qpos, recorded["qpos"][-1])
    np.testing.assert_array_equal(replay_env.unwrapped.data.qvel, recorded["qvel"][-1])
    replay_env.close()


def test_a_recording_with_a_dropout_drives_the_env_through_its_fault_handling(env, tmp_path):
    u = env.unwrapped
    home = u.home_action()
    values = np.tile(home, (40, 1))
    values[4:7, u.action_names.index("right/hand_imu/w")] = np.nan  # 3 steps, 60 ms
    values[10:30, u.action_names.index("left/forearm_emg/3")] = np.nan  # 20 steps, 0.4 s
    rec = ChannelRecording(np.arange(40) * DT, values, u.action_names)
    # max_age_s = 0: every missing cell is the env's dropout (a quaternion as a whole).
    result = drive(env, RecordingSource(rec, max_age_s=0.0), seed=0)
    assert result.steps == 40
    assert result.sensor_faults == {
        **{f"right/hand_imu/{a}": 3 for a in "wxyz"},
        "left/forearm_emg/3": 20,
    }
    # Default (0.25 s): a sample is held while at most 0.25 s old, then the channel is missing:
    # steps 10..21 hold step 9's sample (ages 20..240 ms), steps 22..29 are 8 dropouts.
    result = drive(env, RecordingSource(rec), seed=0)
    assert result.sensor_faults == {"left/forearm_emg/3": 8}


def test_streams_at_different_rates_in_one_table_are_held_per_channel(env):
    """IMU rows at 50 Hz and EMG rows at 200 Hz, each row holding only what arrived then."""
    u = env.unwrapped
    names = u.action_names
    home = u.home_action()
    emg = np.array([n.rpartition("/")[0].endswith("_emg") for n in names])
    t_imu, t_emg = np.arange(25) * 0.02 + 0.003, np.arange(100) * 0.005  # 0.5 s of each
    time_s = np.concatenate([t_imu, t_emg])
    values = np.full((time_s.size, len(names)), np.nan)
    values[: t_imu.size, ~emg] = home[~emg]
    values[t_imu.size :, emg] = 0.1 + 0.001 * np.arange(t_emg.size)[:, None]
    order = np.argsort(time_s)
    source = RecordingSource(ChannelRecording(time_s[order], values[order], names))
    source.reset(env)
    actions = np.array(list(source))
    assert len(actions) == 25 and not np.isnan(actions[1:]).any()
    # Step k (at 0.02 k) takes the newest EMG sample at or before it, sample 4 k.
    np.testing.assert_allclose(actions[1:, emg][:, 0], 0.1 + 0.004 * np.arange(1, 25))
    # Step 0 is before the first IMU sample (3 ms later): missing, a dropout for the env.
    assert np.isnan(actions[0, ~emg]).all() and not np.isnan(actions[0, emg]).any()


def test_unix_epoch_timestamps_keep_every_step(env):
    n = 468
    time_s = 1.7e9 + np.arange(n) * DT  # rounded to the ~0.2 µs ulp of epoch seconds
    source = RecordingSource(
        ChannelRecording(
            time_s, np.tile(env.unwrapped.home_action(), (n, 1)), env.unwrapped.action_names
        )
    )
    assert len(source) == n and not np.isnan(np.array(list(source))).any()


def test_a_partly_missing_quaternion_is_missing_as_a_whole():
    rec = ChannelRecording(
        np.array([0.0, 0.02]),
        np.array([[1.0, 0.0, 0.0, 0.0, 0.5], [np.nan, 0.6, 0.0, 0.8, 0.7]]),
        ("hand/w", "hand/x", "hand/y", "hand/z", "emg/0"),
    )
    held, missing = (RecordingSource(rec, max_age_s=a, period_s=DT) for a in (1.0, 0.0))
    np.testing.assert_array_equal(list(held)[1], [1.0, 0.0, 0.0, 0.0, 0.7])
    np.testing.assert_array_equal(list(missing)[1][:4], [np.nan] * 4)


def test_raw_emg_recordings_go_through_the_front_end(env):
    from bimanual_gym.interface.emg import envelope, synthesize_raw_emg

    u = env.unwrapped
    names = u.action_names
    emg = [i for i, n in enumerate(names) if n.rpartition("/")[0].endswith("_emg")]
    n = 400  # 2 s at 200 Hz, IMU repeated on every row
    rng = np.random.default_rng(0)
    raw = synthesize_raw_emg(np.full((n, len(emg)), 0.4), rng=rng)
    values = np.tile(u.home_action(), (n, 1))
    values[:, emg] = raw
    rec = ChannelRecording(np.arange(n) / 200.0, values, names)
    with pytest.raises(ValueError, match="raw_emg=True"):
        RecordingSource(rec)
    quiet = values.copy()
    quiet[:, emg] = np.round(rng.normal(0.0, 0.7, (n, len(emg))))  # counts at rest: -1, 0, 1
    with pytest.raises(ValueError, match="all integers"):
        RecordingSource(ChannelRecording(rec.time, quiet, names))
    with pytest.raises(ValueError, match="sampled at 100 Hz"):
        RecordingSource(ChannelRecording(rec.time * 2.0, values, names), raw_emg=True)
    source = RecordingSource(rec, raw_emg=True)
    source.reset(env)
    actions = np.array(list(source))
    # Each armband through its own front end: the envelope of its 8 columns, decimated.
    first = emg[:8]
    expected = envelope(raw[:, :8])[::4]
    np.testing.assert_allclose(actions[:, first], expected[: len(actions)], atol=1e-12)
    assert 0.3 < actions[-1, emg].mean() < 0.5  # settles near the activation


# -- gamepad and SpaceMouse mappings (pure, no device) ----------------------------------------
def test_sources_satisfy_the_protocol():
    for source in (
        RecordingSource(ChannelRecording(np.zeros(1), np.zeros((1, 1)), ("a",))),
        DeviceSource(None, gamepad_mapping()),
        LslSource(allow_unmapped=True),
    ):
        assert isinstance(source, ChannelSource)


def test_gamepad_sticks_and_triggers_move_the_decoded_hands(env):
    u = env.unwrapped
    source = DeviceSource(None, gamepad_mapping(speed_m_s=0.2, lift_speed_m_s=0.1, deadzone=0.1))
    env.reset(seed=0)
    source.reset(env)
    home = {s: u.task.home_hand_poses[s] for s in u.sides}
    # At rest the channels are the env's own home action (IMU part) and decode to home.
    rest = source.update(*_pad())
    np.testing.assert_array_equal(rest[:12], u.home_action()[:12])
    # Left stick fully up (SDL -y) for 10 periods: left hand +x by 10 · 0.02 · 0.2 = 0.04 m.
    for _ in range(10):
        action = source.update(*_pad(left_y=-1.0))
    states = _decode(env, action)
    np.testing.assert_allclose(
        states["left"].hand_pos, home["left"][0] + [0.04, 0, 0], atol=POS_TOL_M
    )
    np.testing.assert_allclose(states["right"].hand_pos, home["right"][0], atol=POS_TOL_M)
    assert quat_angle(states["left"].hand_quat_wxyz, home["left"][1]) < 1e-6
    # Half deflection right (0.55 = deadzone + half the rest of the travel): -y at half speed.
    for _ in range(10):
        action = source.update(*_pad(right_x=0.55, trigger_right=1.0))
    states = _decode(env, action)
    expected_right = home["right"][0] + [0.0, -0.02, 0.02]
    np.testing.assert_allclose(states["right"].hand_pos, expected_right, atol=POS_TOL_M)
    np.testing.assert_allclose(
        states["left"].hand_pos, home["left"][0] + [0.04, 0, 0.02], atol=POS_TOL_M
    )
    # Inside the deadzone, or a glitching (NaN) axis: nothing moves.
    before = source.update(*_pad())
    after = source.update(*_pad(left_x=0.09, left_y=np.nan, trigger_left=0.05))
    np.testing.assert_array_equal(before, after)
    # START brings both hands home.
    states = _decode(env, source.update(*_pad(start=1)))
    for side in u.sides:
        np.testing.assert_allclose(states[side].hand_pos, home[side][0], atol=POS_TOL_M)


def test_gamepad_buttons_give_the_decoded_stiffness_and_gestures(env):
    u = env.unwrapped
    mapping = gamepad_mapping(relaxed_level=0.1, stiff_level=0.7)
    source = DeviceSource(None, mapping)
    env.reset(seed=0)
    source.reset(env)
    _, _, _, _, info = env.step(source.update(*_pad(left_shoulder=1, x=1)))
    state = u.operator_state
    assert state["left"].stiffness_index == pytest.approx(0.7, abs=1e-12)
    assert state["right"].stiffness_index == pytest.approx(0.1, abs=1e-12)
    assert (state["left"].gesture, state["right"].gesture) == (Gesture.FIST, Gesture.REST)
    assert info["sensor_faults"] == ()
    env.step(source.update(*_pad(y=1, b=1)))  # right fist wins over the spread on both
    state = u.operator_state
    assert (state["left"].gesture, state["right"].gesture) == (Gesture.SPREAD, Gesture.FIST)
    assert state["left"].stiffness_index == pytest.approx(0.1, abs=1e-12)
    env.step(source.update(*_pad()))
    assert u.operator_state["left"].gesture == Gesture.REST


def test_held_stick_stays_in_the_workspace(env):
    u = env.unwrapped
    source = DeviceSource(None, gamepad_mapping())
    source.reset(env)
    for _ in range(500):  # 10 s at full speed: far beyond the 0.3 m reach
        action = source.update(*_pad(left_y=-1.0, trigger_left=1.0))
    teleop = source.teleop.teleop
    np.testing.assert_allclose(
        teleop.pos["left"], u.task.home_hand_poses["left"][0] + [0.3, 0.0, -0.3], atol=1e-12
    )
    assert np.all(np.isfinite(action))


def test_spacemouse_moves_and_turns_the_active_hands(env):
    u = env.unwrapped
    source = DeviceSource(None, spacemouse_mapping(speed_m_s=0.2, rate_rad_s=1.0, deadzone=0.0))
    source.reset(env)
    teleop = source.teleop.teleop
    home = {s: u.task.home_hand_poses[s] for s in u.sides}

    def mouse(buttons=(), **axes):
        a = np.array([axes.get(n, 0.0) for n in SPACEMOUSE_AXES])
        b = np.array([n in buttons for n in SPACEMOUSE_BUTTONS])
        return source.update(a, b)

    # Cap pushed away (device +y) → both hands +x (world, away from the operator).
    for _ in range(5):
        mouse(y=1.0)
    for side in u.sides:
        np.testing.assert_allclose(teleop.pos[side], home[side][0] + [0.02, 0, 0], atol=1e-12)
    # Yaw (device z up = world z) by 0.2 rad: the pair turns rigidly about its midpoint.
    center = 0.5 * (teleop.pos["left"] + teleop.pos["right"])
    offset = teleop.pos["left"] - center
    for _ in range(10):
        action = mouse(yaw=1.0)
    c, s = np.cos(0.2), np.sin(0.2)
    expected = center + np.array(
        [c * offset[0] - s * offset[1], s * offset[0] + c * offset[1], offset[2]]
    )
    np.testing.assert_allclose(teleop.pos["left"], expected, atol=1e-12)
    turned = quat_mul(rotvec_to_quat([0.0, 0.0, 0.2]), home["left"][1])
    assert quat_angle(teleop.quat_wxyz["left"], turned) < 1e-7
    states = _decode(env, action)  # what the env decodes is the held pose
    np.testing.assert_allclose(states["left"].hand_pos, teleop.pos["left"], atol=1e-6)
    # Button 1 cycles both → left: only the left hand moves now; button 0 stiffens it.
    mouse(buttons=("button_1",))
    left, right = teleop.pos["left"].copy(), teleop.pos["right"].copy()
    action = mouse(buttons=("button_0",), z=1.0)
    np.testing.assert_allclose(teleop.pos["left"], left + np.array([0, 0, 0.004]), atol=1e-12)
    np.testing.assert_array_equal(teleop.pos["right"], right)
    states = _decode(env, action)
    assert states["left"].stiffness_index == pytest.approx(0.8, abs=1e-12)
    assert states["right"].stiffness_index == pytest.approx(0.1, abs=1e-12)


class _FakePad:
    """A device reader whose left stick is held fully up."""

    axis_names, button_names = GAMEPAD_AXES, GAMEPAD_BUTTONS

    def __init__(self) -> None:
        self.opened = self.closed = False

    def open(self) -> None:
        self.opened = True

    def poll(self):
        return _pad(left_y=-1.0)

    def close(self) -> None:
        self.closed = True


def test_drive_paces_a_device_source_to_the_wall_clock(env):
    reader = _FakePad()
    source = DeviceSource(reader, gamepad_mapping(speed_m_s=0.2))
    start = time.perf_counter()
    result = drive(env, source, seconds=0.2, seed=0)  # live: paced by default
    elapsed = time.perf_counter() - start
    assert reader.opened and result.steps == 10 and elapsed >= 9 * DT
    home = env.unwrapped.task.home_hand_poses["left"][0]
    np.testing.assert_allclose(
        env.unwrapped.operator_state["left"].hand_pos, home + np.array([0.04, 0, 0]), atol=1e-9
    )
    source.close()
    assert reader.closed


def test_bindings_are_validated_with_the_valid_names():
    with pytest.raises(ValueError, match=r"unknown axis 'left_z'.*left_x"):
        DeviceMapping(GAMEPAD_AXES, GAMEPAD_BUTTONS, (AxisBinding("left_z", "left", "x", 1.0),), ())
    with pytest.raises(ValueError, match=r"unknown effect 'grab'.*stiffen"):
        ButtonBinding("a", "left", "grab")
    with pytest.raises(ValueError, match="unknown target 'middle'"):
        AxisBinding("left_x", "middle", "x", 1.0)
    with pytest.raises(ValueError, match="shape"):
        source = DeviceSource(None, gamepad_mapping())
        source.reset(gym.make(ENV_ID))
        source.update(np.zeros(3), np.zeros(15))


def test_docs_tables_are_generated_from_the_code():
    text = input_docs.DOC_PATH.read_text()
    assert input_docs.blocks(text) == set(input_docs.GENERATED)
    assert text == input_docs.render(text), (
        "docs/inputs.md is stale: run python -m bimanual_gym.inputs.docs"
    )


# -- device paths: missing extras, missing devices ---------------------------------------------
@pytest.mark.parametrize(
    ("module", "extra", "open_device"),
    [
        ("pygame", "gamepad", lambda: PygameGamepad().open()),
        ("pyspacemouse", "spacemouse", lambda: PySpaceMouse().open()),
        ("pylsl", "lsl", lambda: LslSource(allow_unmapped=True).open()),
    ],
)
def test_a_missing_extra_names_itself(monkeypatch, module, extra, open_device):
    monkeypatch.setitem(sys.modules, module, None)  # import now raises ImportError
    with pytest.raises(ImportError, match=rf"pip install 'bimanual_gym\[{extra}\]'"):
        open_device()


def test_no_gamepad_is_a_clear_error(monkeypatch):
    pytest.importorskip("pygame")
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    monkeypatch.setenv("SDL_AUDIODRIVER", "dummy")
    reader = PygameGamepad(index=3)
    with pytest.raises(DeviceNotFoundError, match="no gamepad at index 3: SDL sees"):
        reader.open()
    source = DeviceSource(PygameGamepad(index=3), gamepad_mapping())
    with pytest.raises(DeviceNotFoundError):
        source.reset(gym.make(ENV_ID))


class _FakeSpaceMouseModule:
    """Stands in for pyspacemouse: open() fails like the library does, or gives a fake device."""

    class AxisConvention:
        HID_Z_UP = "hid_z_up"

    def __init__(self, error: str | None) -> None:
        self.error = error

    def open(self, device=None, device_index=0, axis_convention=None):
        assert axis_convention == "hid_z_up"
        if self.error:
            raise RuntimeError(self.error)

        class State:
            x, y, z, roll, pitch, yaw = 0.1, -0.2, 0.3, 0.0, 0.5, -1.0
            buttons = (0, 1)  # a two-button model

        class Device:
            def read(self):
                return State()

            def close(self):
                pass

        return Device()


def test_spacemouse_reader_errors_and_state(monkeypatch):
    for error, match in (
        ("HID API is probably not installed.", "libhidapi-hidraw0"),
        ("No connected or supported devices found.", "no SpaceMouse found"),
    ):
        monkeypatch.setitem(sys.modules, "pyspacemouse", _FakeSpaceMouseModule(error))
        with pytest.raises(DeviceNotFoundError, match=match):
            PySpaceMouse().open()
    monkeypatch.setitem(sys.modules, "pyspacemouse", _FakeSpaceMouseModule(None))
    reader = PySpaceMouse()
    reader.open()
    axes, buttons = reader.poll()
    np.testing.assert_array_equal(axes, [0.1, -0.2, 0.3, 0.0, 0.5, -1.0])
    np.testing.assert_array_equal(buttons, [False, True, False, False])
    reader.close()


# -- Lab Streaming Layer on the loopback --------------------------------------------------------
def _outlets(pylsl, streams):
    outlets = {}
    for s in streams:
        fmt = pylsl.cf_int8 if s.raw_emg else pylsl.cf_float32
        rate = 200.0 if s.raw_emg else 50.0
        info = pylsl.StreamInfo(s.name, s.type, len(s.channels), rate, fmt, f"{s.name}-src")
        outlets[s.name] = pylsl.StreamOutlet(info)
    return outlets


class _PushThenRead:
    """Wraps a live source: each read first pushes one operator period of samples to the outlets.

    Pushing from the reading thread keeps the test free of thread scheduling: a sample pushed
    just before a read may or may not have arrived (then the last one is held, as designed).
    """

    live = True
    n_steps = None

    def __init__(self, source: LslSource, push) -> None:
        self.source, self.push = source, push
        self.action_names = source.action_names

    def reset(self, env) -> None:
        self.source.reset(env)

    def read(self, t: float) -> np.ndarray:
        self.push(round(t / DT))
        return self.source.read(t)

    def close(self) -> None:
        self.source.close()


def test_lsl_source_assembles_imu_and_raw_emg_and_flags_a_dropped_stream(pylsl, env):
    u = env.unwrapped
    prefix = f"{uuid.uuid4().hex[:8]}/"
    streams = myo_streams(emg="raw", prefix=prefix)
    outlets = _outlets(pylsl, streams)
    # A non-home pose, so every segment's quaternion differs: a swapped stream would show.
    poses = {
        s: (p + np.array([0.05, 0.03, -0.04]), q) for s, (p, q) in u.task.home_hand_poses.items()
    }
    imu_action = u.interface.action_for(poses)
    index = {n: i for i, n in enumerate(u.action_names)}
    activation = {"left/upper_arm_emg": 0.25, "left/forearm_emg": 0.05}
    activation |= {"right/upper_arm_emg": 0.15, "right/forearm_emg": 0.10}
    max_age_s, drop_step, run_s = 0.3, 45, 1.6  # the stream stops after 0.9 s
    dropped = f"{prefix}right/forearm_imu"
    raw_sent: dict[str, list[np.ndarray]] = {s.name: [] for s in streams if s.raw_emg}
    rng = np.random.default_rng(0)

    def push(k: int) -> None:  # one period at 50 Hz: 1 IMU sample, 4 raw EMG samples (200 Hz)
        for s in streams:
            if s.raw_emg:
                raw = synthesize_raw_emg(np.full((4, 8), activation[s.name[len(prefix) :]]), rng)
                raw_sent[s.name].append(raw)
                outlets[s.name].push_chunk(raw)
            elif s.name != dropped or k < drop_step:
                sample = imu_action[[index[c] for c in s.channels]].astype(np.float32)
                outlets[s.name].push_sample(sample.tolist())

    source = LslSource(streams, max_age_s=max_age_s, resolve_timeout_s=10.0)
    try:
        result = drive(env, _PushThenRead(source, push), seconds=run_s, seed=0)
    finally:
        source.close()
    actions = result.actions
    assert result.steps == round(run_s / DT)
    t = np.arange(result.steps) * DT
    steady = (t >= 0.2) & (t < drop_step * DT)
    imu = u.interface.layout.indices("quat")
    # IMU channels: exactly the float32 samples sent, each to its own action channel.
    np.testing.assert_array_equal(
        actions[steady][:, imu], np.tile(imu_action[imu].astype(np.float32), (steady.sum(), 1))
    )
    # Raw EMG: the assembled envelopes are those a front end gives on the samples sent, from the
    # first one after the source's reset (which drops what arrived before it).
    for s in (s for s in streams if s.raw_emg):
        sent = np.concatenate(raw_sent[s.name])
        cols = [index[c] for c in s.channels]
        rows = actions[steady][:, cols]
        assert any(
            all(np.min(np.abs(offline - row).max(axis=1)) < 1e-12 for row in rows)
            for offline in (EmgFrontEnd().process(sent[first:]) for first in range(0, 40))
        ), f"{s.name}: envelopes are not the front end's on the samples sent"
        # Plausible level: the envelope of white samples reads ≈ 6 % under the activation.
        level = activation[s.name[len(prefix) :]]
        assert rows.mean() == pytest.approx(0.94 * level, rel=0.2)
    # The dropped stream: NaN once max_age_s has passed; every other channel still live.
    gone = t >= drop_step * DT + max_age_s + 0.1
    dropped_channels = next(s for s in streams if s.name == dropped).channels
    dropped_cols = [index[c] for c in dropped_channels]
    assert gone.sum() >= 10
    assert np.isnan(actions[gone][:, dropped_cols]).all()
    others = np.setdiff1d(np.arange(len(u.action_names)), dropped_cols)
    assert np.isfinite(actions[t >= 0.2][:, others]).all()
    # ... and the env holds over it, flagging those channels.
    for c in dropped_channels:
        assert result.sensor_faults[c] >= gone.sum()
    assert not result.terminated


def test_lsl_combined_imu_and_envelope_streams_pass_through(pylsl, env):
    u = env.unwrapped
    prefix = f"{uuid.uuid4().hex[:8]}/"
    streams = myo_streams(emg="envelope", imu="combined", prefix=prefix)
    outlets = _outlets(pylsl, streams)
    source = LslSource(streams, resolve_timeout_s=10.0)
    source.reset(env)
    assert np.isnan(source.read()).all()  # nothing sent since reset: all missing
    rng = np.random.default_rng(1)
    action = u.home_action()
    action[u.interface.layout.indices("emg")] = rng.uniform(0.0, 1.0, 32)
    index = {n: i for i, n in enumerate(u.action_names)}
    for s in streams:
        outlets[s.name].push_sample(action[[index[c] for c in s.channels]].tolist())
    deadline = time.monotonic() + 2.0
    while np.isnan(read := source.read()).any() and time.monotonic() < deadline:
        time.sleep(0.005)
    np.testing.assert_array_equal(read, action.astype(np.float32))
    source.close()


def test_lsl_stream_mappings_are_checked_before_connecting():
    with pytest.raises(ValueError, match="no stream feeds 8 channels: left/forearm_emg/0"):
        LslSource([s for s in myo_streams() if s.name != "left/forearm_emg"])
    with pytest.raises(ValueError, match="must feed EMG channels only"):
        LslSource([LslStream(("left/hand_imu/w",), name="x", raw_emg=True)], allow_unmapped=True)
    with pytest.raises(ValueError, match="are fed by both"):
        LslSource([*myo_streams(), LslStream(("left/hand_imu/w",), name="x")])
    with pytest.raises(ValueError, match="feeds unknown channels"):
        LslSource([LslStream(("left/elbow_imu/w",), name="x")], allow_unmapped=True)
    with pytest.raises(ValueError, match="at least one of name, type, source_id"):
        LslStream(("left/hand_imu/w",))


def test_lsl_raw_emg_front_end_restarts_after_a_gap_in_the_samples(pylsl):
    prefix = f"{uuid.uuid4().hex[:8]}/"
    channels = tuple(f"left/upper_arm_emg/{i}" for i in range(8))
    spec = LslStream(channels, name=f"{prefix}emg", raw_emg=True)
    info = pylsl.StreamInfo(spec.name, "EMG", 8, 200.0, pylsl.cf_int8, f"{prefix}emg-src")
    outlet = pylsl.StreamOutlet(info)
    source = LslSource([spec], allow_unmapped=True, max_age_s=0.3, resolve_timeout_s=10.0)
    source.reset()
    cols = slice(12, 20)  # left/upper_arm_emg in the Myo layout
    rng = np.random.default_rng(2)
    batches = [synthesize_raw_emg(np.full((40, 8), 0.2), rng) for _ in range(3)]
    # Stamped on the stream's own clock: batch 1 starts 1 s after batch 0 (a gap), batch 2
    # follows batch 1 without one. They are sent back to back, so receive times show no gap.
    starts = [100.0, 101.2, 101.4]
    envelopes, total = [], 0
    for batch, start in zip(batches, starts, strict=True):
        for i, sample in enumerate(batch):
            outlet.push_sample(sample.tolist(), start + i / 200.0)
        total += len(batch)
        deadline = time.monotonic() + 2.0
        while time.monotonic() < deadline:
            read = source.read()
            if next(iter(source.status().values()))["received"] == total:
                break
            time.sleep(0.002)
        envelopes.append(read[cols])
    fresh = EmgFrontEnd()
    np.testing.assert_array_equal(envelopes[0], fresh.process(batches[0])[-1])
    restarted = EmgFrontEnd()  # the gap: a new front end on batch 1, continued over batch 2
    np.testing.assert_array_equal(envelopes[1], restarted.process(batches[1])[-1])
    np.testing.assert_array_equal(envelopes[2], restarted.process(batches[2])[-1])
    source.close()


def test_lsl_missing_stream_and_wrong_channel_count_are_clear_errors(pylsl):
    prefix = f"{uuid.uuid4().hex[:8]}/"
    emg = tuple(f"left/forearm_emg/{i}" for i in range(8))
    with pytest.raises(LslStreamNotFound, match=rf"name='{prefix}nowhere'.*Visible streams"):
        LslSource(
            [LslStream(emg, name=f"{prefix}nowhere")], allow_unmapped=True, resolve_timeout_s=0.3
        ).open()
    info = pylsl.StreamInfo(f"{prefix}four", "EMG", 4, 200.0, pylsl.cf_float32, "four")
    outlet = pylsl.StreamOutlet(info)  # noqa: F841  (kept alive while resolving)
    with pytest.raises(ValueError, match="has 4 channels, the mapping expects 8"):
        LslSource(
            [LslStream(emg, name=f"{prefix}four")], allow_unmapped=True, resolve_timeout_s=5.0
        ).open()
