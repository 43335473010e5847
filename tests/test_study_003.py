"""The 003 study machinery on one subject (the full study is scripts/study_003.py)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from bimanual_gym.policies.haptic_operator import CALIBRATED, sample_haptic_population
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


# --- the committed results ----------------------------------------------------------------------

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "study_003"


def test_committed_trials_are_recomputed():
    """Subject 0's T1 trials of the committed study (scripts/study_003.py --subjects 22
    --seed 0), re-run, give their committed rows of trials.csv."""
    with (RESULTS / "trials.csv").open() as f:
        rows = [r for r in csv.DictReader(f) if r["subject"] == "0"]
    subject = sample_haptic_population(1, np.random.default_rng(0))[0]
    for condition in study.CONDITIONS:
        row = next(r for r in rows if r["task"] == "WhiteboardPose" and r["condition"] == condition)
        trial = study.run_trial("WhiteboardPose", condition, 0, subject)
        assert (trial.failure or "") == row["failure"]  # (success is among the metrics)
        for key, value in trial.metrics.items():
            assert value == pytest.approx(float(row[key]), rel=1e-6, abs=1e-9), (condition, key)


# --- sensitivity ---------------------------------------------------------------------------------


def test_scaling_a_parameter_scales_the_whole_population():
    base = study.HapticOperatorParams()
    for name in ("reaction_delay_s", "hand_stiffness_omni_n_m", "target_force_n", "aim_noise"):
        ref = sample_haptic_population(4, np.random.default_rng(3), base)
        up = sample_haptic_population(4, np.random.default_rng(3), study.scaled(base, name, 1.5))
        for a, b in zip(ref, up, strict=True):
            assert getattr(b, name) == pytest.approx(1.5 * getattr(a, name), rel=1e-12), name
            assert b.seed == a.seed and b.submovement_s == a.submovement_s
    seen = study.scaled(base, "vision.depth_fraction", 0.5)
    assert seen.vision.depth_fraction == 0.5 * base.vision.depth_fraction
    assert study.scaled(base, "satisfied_wiped_pct", 1.5).satisfied_wiped_pct == 100.0
    with pytest.raises(KeyError, match="have"):
        study.scaled(base, "seed", 2.0)
    names = study.human_parameters()
    assert "vision.fixation_s" in names and "seed" not in names and "vision" not in names
    assert all(study.parameter_kind(n) == "calibrated" for n in CALIBRATED)


def test_sensitivity_rows_follow_the_scaled_subjects(monkeypatch, tmp_path):
    """The sensitivity's plumbing, on a stand-in trial whose metrics are the subject's
    parameters: each row is computed from its own cell's subjects."""

    def stand_in(task, condition, subject, params, trace=False, detach_force_n=32.0):
        on = condition == "on"
        return study.Trial(
            subject=subject,
            task=task,
            condition=condition,
            success=True,
            failure=None,
            operator_done=True,
            metrics={
                "bounded_force_pct": 50.0 + 40.0 * on,
                "max_force_n": params.target_force_n * (1.0 if on else 2.0),
                "wiped_surface_pct": 90.0,
                "duration_s": 100.0 * params.reaction_delay_s,
                "board_dropped": float(not on),
            },
        )

    monkeypatch.setattr(study, "run_trial", stand_in)
    rows = study.sensitivity(["target_force_n"], (0.5, 1.5), n_subjects=2, progress=False)
    assert [(r["parameter"], r["factor"], r["trials"]) for r in rows] == [
        ("(none)", 1.0, 4),
        ("target_force_n", 0.5, 4),
        ("target_force_n", 1.5, 4),
    ]
    f0 = rows[0]["max_force_n/on"]
    assert rows[1]["max_force_n/on"] == pytest.approx(0.5 * f0)
    assert rows[2]["max_force_n/off"] == pytest.approx(3.0 * f0)
    assert rows[2]["max_force_n/on-off"] == pytest.approx(-1.5 * f0)
    assert rows[0]["board_dropped/off"] == 2.0 and rows[0]["board_dropped/on"] == 0.0
    assert rows[1]["duration_s/on"] == rows[0]["duration_s/on"]  # an unscaled trait is unmoved
    path = study.write_sensitivity(rows, tmp_path)
    text = path.read_text()
    assert "| target_force_n | literature / ours | 1.5 | 50.0 → 90.0 |" in text
    assert (tmp_path / "sensitivity.csv").read_text().count("\n") == 4
