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
