"""The README's main job end to end: record, export to LeRobot, read back, summarise."""

from __future__ import annotations

import pytest

from bimanual_gym.cli import main

pytest.importorskip("lerobot")


def test_main_job_records_exports_and_reads_back(tmp_path):
    from bimanual_gym.demos.main_job import describe, run_main_job

    summary = run_main_job("bimanual_gym/BoxPickPlace-v0", 1, tmp_path, camera="overview")
    assert summary.episodes == 1 and summary.frames > 100 and summary.fps == 50
    assert summary.successes == 1
    assert "observation.images.overview" in summary.features
    assert "next.operator_state" in summary.features
    text = describe(summary)
    assert "success rate     1/1" in text and str(tmp_path / "lerobot") in text


def test_cli_export_and_existing_output(tmp_path, capsys):
    session, root = tmp_path / "s", tmp_path / "ds"
    assert main(["collect", "--episodes", "1", "--out", str(session)]) == 0
    assert main(["export", str(session), "--root", str(root)]) == 0
    assert "LeRobot dataset written" in capsys.readouterr().out
    assert main(["export", str(session), "--root", str(root)]) == 1  # refuses to overwrite
    assert "overwrite" in capsys.readouterr().err
    assert main(["export", str(session), "--root", str(root), "--overwrite"]) == 0
    capsys.readouterr()
    assert main(["replay", str(root)]) == 0  # from the dataset alone (float32 + exact actions)
    assert "bit-exact" in capsys.readouterr().out
