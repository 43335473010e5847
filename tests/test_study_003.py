"""The 003 study machinery on one subject (the full study is scripts/study_003.py)."""

from __future__ import annotations

import math

import pytest

from bimanual_gym.studies import assistance_003 as study
from bimanual_gym.studies.stats import betai


def test_anova_matches_a_hand_computed_case():
    # Means 2 and 5, pooled variance 1: F(1, 4) = 13.5, p = 0.0213 (two-sided t = 3.674, df 4).
    assert study.anova_p([[1, 2, 3], [4, 5, 6]]) == pytest.approx(0.021312, abs=1e-5)
    assert study.anova_p([[1, 2, 3], [1, 2, 3]]) == pytest.approx(1.0)
    assert math.isnan(study.anova_p([[1.0], []]))
    # The F tail at tabulated critical values: F_0.05(2, 10) = 4.103, F_0.01(1, 20) = 8.096.
    assert betai(5.0, 1.0, 10 / (10 + 2 * 4.103)) == pytest.approx(0.05, abs=2e-4)
    assert betai(10.0, 0.5, 20 / (20 + 8.096)) == pytest.approx(0.01, abs=1e-4)


@pytest.fixture(scope="module")
def one_subject():
    return study.run_study(1, ["WhiteboardWipe"], seed=5, workers=1, progress=False)


def test_trials_cover_both_conditions(one_subject):
    subjects, trials = one_subject
    assert len(subjects) == 1
    assert [(t.task, t.condition) for t in trials] == [
        ("WhiteboardWipe", "off"),
        ("WhiteboardWipe", "on"),
    ]
    for t in trials:
        assert t.outcome in ("success", "board_dropped", "stopped", "t_max")
        assert 0.0 < t.metrics["duration_s"] <= 150.0
        assert t.trace and len(t.trace[0]) == 2  # subject 0 keeps its F_z trace
    on = trials[1]
    assert on.success and on.metrics["bounded_force_pct"] > 50.0


def test_summary_and_outputs(one_subject, tmp_path):
    pytest.importorskip("matplotlib")
    subjects, trials = one_subject
    rows = study.summary_rows(trials)
    assert {r["metric"] for r in rows} == set(study.PAPER["WhiteboardWipe"])
    text = study.summary_markdown(subjects, trials)
    assert "| WhiteboardWipe | max_force_n |" in text and "29.1 ± 9.61" in text
    paths = study.write_outputs(subjects, trials, tmp_path)
    for name in ("summary", "trials", "subjects", "fig11_t2_metrics", "fig12_t2_force"):
        assert paths[name].exists() and paths[name].stat().st_size > 0
    assert paths["fig12_t2_force"].read_bytes()[:4] == b"\x89PNG"
