"""The command line's errors say which file and what was expected; its help shows defaults."""

from __future__ import annotations

import argparse

import pytest

from bimanual_gym.cli import build_parser, main


def _error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("bimanual-gym: error: ") and "\n" not in err, err
    return err.removeprefix("bimanual-gym: error: ")


def test_a_missing_source_file_is_named_with_what_was_expected(tmp_path, capsys):
    missing = tmp_path / "take.csv"
    out = tmp_path / "s"
    assert main(["collect", "--source", f"csv:{missing}", "--out", str(out)]) == 1
    err = _error(capsys)
    assert str(missing) in err and "does not exist" in err and "CSV channel recording" in err
    assert err != "2" and not out.exists()


def test_a_missing_env_kwargs_file_is_named_with_what_was_expected(tmp_path, capsys):
    missing = tmp_path / "subject.json"
    assert main(["collect", "--env-kwargs", str(missing), "--out", str(tmp_path / "s")]) == 1
    err = _error(capsys)
    assert err.startswith(f"--env-kwargs: {missing} does not exist")
    assert "JSON file of gym.make keyword arguments" in err


def test_a_missing_session_is_named(tmp_path, capsys):
    for command in ("replay", "inspect"):
        assert main([command, str(tmp_path / "nope")]) == 1
        assert "nope does not exist; expected a session folder" in _error(capsys)
    assert main(["export", str(tmp_path / "nope"), "--root", str(tmp_path / "d")]) == 1
    assert "expected a session folder" in _error(capsys)


def test_an_os_error_names_its_file():
    from bimanual_gym.cli import _message

    assert _message(FileNotFoundError(2, "No such file or directory", "x.csv")) == (
        "x.csv: No such file or directory"
    )


def test_export_onto_an_existing_dataset_names_the_cli_flag(tmp_path, capsys):
    pytest.importorskip("lerobot")
    session, root = tmp_path / "s", tmp_path / "d"
    assert main(["collect", "--episodes", "1", "--out", str(session)]) == 0
    root.mkdir()
    (root / "keep").write_text("")
    capsys.readouterr()
    assert main(["export", str(session), "--root", str(root)]) == 1
    err = _error(capsys)
    assert "pass --overwrite to replace it" in err and "overwrite=True" not in err


def _subparsers(parser: argparse.ArgumentParser) -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_every_option_has_a_help_text_and_shows_its_default():
    for name, sub in _subparsers(build_parser()).items():
        text = sub.format_help()
        for action in sub._actions:
            if isinstance(action, argparse._HelpAction):
                continue
            assert action.help, f"{name} {action.dest} has no help text"
            if action.option_strings and not action.required:
                default = "none" if action.default is None else action.default
                assert f"(default: {default})" in " ".join(text.split()), (
                    f"{name} {action.option_strings[0]} does not show its default"
                )
            elif action.required:
                assert "(default:" not in action.help, f"{name} {action.dest}: required"


def test_collect_from_lsl_opens_the_streams_of_the_envs_interface(
    pylsl, tmp_path, monkeypatch, capsys
):
    """CapRemoval's ``--source lsl`` is the suit's streams (on the loopback: each read first
    pushes a sample, no threads), which drive the A1; an env no stream set covers is refused
    naming those that have one."""
    import gymnasium as gym
    import numpy as np

    from bimanual_gym import inputs
    from bimanual_gym.demos.recording import episode_paths, load_episode
    from bimanual_gym.inputs.mocap import mocap_streams

    cap = "bimanual_gym/CapRemoval-v0"
    u = gym.make(cap).unwrapped
    streams = mocap_streams()
    outlets = {
        s.name: pylsl.StreamOutlet(
            pylsl.StreamInfo(s.name, s.type, len(s.channels), 60.0, pylsl.cf_double64, s.name)
        )
        for s in streams
    }
    index = {n: i for i, n in enumerate(u.action_names)}
    identity = np.array([1.0, 0.0, 0.0, 0.0])

    def push(t: float) -> None:  # the left hand closed, moving forward: the A1 walks
        poses = {"left": (np.array([0.25 + min(0.1, 0.2 * t), 0.2, 1.0]), identity)}
        poses["right"] = (np.array([0.25, -0.2, 1.0]), identity)
        triggers = {"left": (True, False, True), "right": (False, False, False)}
        action = u.interface.channels(poses, triggers, identity)
        for s in streams:
            outlets[s.name].push_sample(action[[index[c] for c in s.channels]].tolist())

    read = inputs.LslSource.read
    monkeypatch.setattr(inputs.LslSource, "read", lambda self, t=0.0: (push(t), read(self, t))[1])
    out = tmp_path / "live"
    argv = ["collect", "--env", cap, "--source", "lsl", "--seconds", "1.5", "--out", str(out)]
    assert main([*argv, "--episodes", "1"]) == 0
    obs = load_episode(episode_paths(out)[0])["observation"][1:]
    names = list(u.observation_names)
    assert (obs[-30:, names.index("operator/left/mode")] == 1).all()  # linear base
    x = obs[:, names.index("a1/pose/x")]
    assert x[-1] - x[0] > 0.05
    capsys.readouterr()
    bad = ["collect", "--env", "bimanual_gym/BinCarry-v0", "--source", "lsl", "--out", str(out)]
    assert main(bad) == 1
    envs = ", ".join(f"bimanual_gym/{e}-v0" for e in ("BoxPickPlace", "BoxRotate", "BoxTilt"))
    expected = f"no LSL streams for bimanual_gym/BinCarry-v0; envs with one: {envs}, {cap}"
    assert expected in _error(capsys)
    assert main(["collect", "--env", cap, "--source", "lsl:raw", "--out", str(out)]) == 1
    assert "the Perception Neuron suit streams take no option" in _error(capsys)


def test_collect_closes_its_env_when_the_source_fails_to_open(tmp_path, capsys, monkeypatch):
    from bimanual_gym.demos import scripted

    closed = []

    def make_env(*args, **kwargs):
        env = real(*args, **kwargs)
        close = env.close
        env.close = lambda: (closed.append(args[0]), close())
        return env

    real = scripted.make_env
    monkeypatch.setattr(scripted, "make_env", make_env)
    out = tmp_path / "s"
    assert main(["collect", "--source", "webcam:0", "--max-age", "0", "--out", str(out)]) == 1
    assert "--max-age must be > 0" in _error(capsys)
    assert closed == ["bimanual_gym/BoxPickPlace-v0"] and not out.exists()
