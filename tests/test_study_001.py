"""001's study in simulation (bimanual_gym.studies.kinect_001): one short run per test, the
table and the figure."""

from __future__ import annotations

import pytest

from bimanual_gym.studies import kinect_001 as study


def test_each_test_runs_and_the_table_compares_with_001(tmp_path):
    runs = [study.run_test(test, seed=1, duration_s=2.0) for test in study.TESTS]
    assert [r.test for r in runs] == ["I", "II"]
    first, second = runs
    assert len(first.traces["time_s"]) == 60  # 2 s at 30 Hz, stepped to the time limit
    assert first.metrics["stiffness_index_max"] == 1.0
    assert second.metrics["stiffness_index_max"] > 1.0  # 0.8 s into the fist
    table = study.table(runs)
    assert "| I | 1 | 0/1 |" in table and study.PAPER_OUTCOME["II"] in table
    pytest.importorskip("matplotlib")
    assert study.figure(runs, tmp_path / "fig.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="tests"):
        study.run_test("III", seed=0)
