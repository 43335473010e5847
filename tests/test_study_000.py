"""Study 000: the statistics against tables (and scipy where installed), the committed results
against a re-computation of some of their rows, and the machinery on a short budget (the full
study is scripts/study_000.py)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bimanual_gym.demos.scripted import make_env
from bimanual_gym.policies.human_model import OperatorParams, scaled
from bimanual_gym.studies import stats
from bimanual_gym.studies import strategies_000 as study

RESULTS = Path(__file__).resolve().parents[1] / "docs" / "results" / "study_000"
SEED = 0  # the committed study: scripts/study_000.py --subjects 5 --seed 0


# --- statistics -------------------------------------------------------------------------------

# Student's t quantiles from the usual printed tables (e.g. Fisher & Yates), 3 decimals.
T_TABLE = {
    (0.975, 1): 12.706,
    (0.975, 2): 4.303,
    (0.975, 4): 2.776,
    (0.975, 10): 2.228,
    (0.975, 30): 2.042,
    (0.95, 4): 2.132,
    (0.995, 4): 4.604,
    (0.9995, 4): 8.610,
}


@pytest.mark.parametrize(("p", "df"), list(T_TABLE))
def test_t_quantiles_match_the_tables(p, df):
    assert stats.t_quantile(p, df) == pytest.approx(T_TABLE[p, df], abs=6e-4)
    assert stats.t_cdf(T_TABLE[p, df], df) == pytest.approx(p, abs=2e-4)
    assert stats.t_quantile(1 - p, df) == pytest.approx(-stats.t_quantile(p, df), abs=1e-8)


def test_paired_t_by_hand():
    # d = [2, 1, 2, 1, 1]: mean 1.4, s = sqrt(0.3), t = 1.4 / (s / sqrt 5) = 5.715;
    # CI 1.4 ± 2.776 s / sqrt 5 = [0.720, 2.080]; 4.604 < t < 8.610: 0.001 < p < 0.01.
    r = stats.paired_t([8, 7, 9, 6, 8], [6, 6, 7, 5, 7])
    assert r.t == pytest.approx(1.4 / math.sqrt(0.3 / 5), rel=1e-12)
    assert (r.difference.low, r.difference.high) == pytest.approx((0.720, 2.080), abs=1e-3)
    assert 0.001 < r.p < 0.01
    same = stats.paired_t([3, 3, 3], [1, 1, 1])  # every difference 2: certain
    assert same.p == 0.0 and same.t == math.inf
    assert math.isnan(stats.paired_t([1], [2]).p)
    with pytest.raises(ValueError, match="same shape"):
        stats.paired_t([1, 2], [1])


def test_statistics_agree_with_scipy():
    sp = pytest.importorskip("scipy.stats")
    rng = np.random.default_rng(0)
    for df in (1, 3, 4, 9, 25):
        for t in (-3.1, -0.4, 0.0, 0.7, 2.5, 9.0):
            assert stats.t_cdf(t, df) == pytest.approx(sp.t.cdf(t, df), abs=1e-10)
        assert stats.t_quantile(0.975, df) == pytest.approx(sp.t.ppf(0.975, df), abs=1e-8)
    a, b = rng.normal(5, 1, 7), rng.normal(4, 1, 7)
    ours, theirs = stats.paired_t(a, b), sp.ttest_rel(a, b)
    assert (ours.t, ours.p) == pytest.approx((theirs.statistic, theirs.pvalue), rel=1e-9)


# --- the committed results ----------------------------------------------------------------------


def test_committed_repetitions_are_recomputed():
    """The first repetition of subject 0 with each strategy, re-run, gives its committed row
    (the same seeds, subjects and code as scripts/study_000.py)."""
    committed = study.read_repetitions(RESULTS / "repetitions.csv")
    params = study.sample_population(5, np.random.default_rng(SEED))[0]
    for name in study.STRATEGY_NAMES:
        row = next(r for r in committed if r.subject == 0 and r.strategy == name)
        env = make_env(study.env_id(row.task), params, name)
        again = study.run_repetition(env, 0, params, name, row.seed)
        env.close()
        assert (again.success, again.failure) == (row.success, row.failure)
        assert again.cycle_s == pytest.approx(row.cycle_s, abs=1e-9)
        for side, value in row.force_var.items():
            assert again.force_mean[side] == pytest.approx(row.force_mean[side], rel=1e-6)
            assert again.force_var[side] == pytest.approx(value, rel=1e-6)


def test_committed_blocks_are_their_repetitions():
    blocks = study.read_blocks(RESULTS / "blocks.csv")
    reps = study.read_repetitions(RESULTS / "repetitions.csv")
    assert len(blocks) == 5 * len(study.TASKS) * len(study.STRATEGY_NAMES)
    for b in blocks:
        mine = [
            r for r in reps if (r.subject, r.task, r.strategy) == (b.subject, b.task, b.strategy)
        ]
        assert b.attempts == len(mine) and b.n_s == sum(r.success for r in mine)
        assert sum(r.cycle_s for r in mine) <= study.BUDGET_S
        held = [r for r in mine if r.success]
        for side in b.force_var:
            expected = np.mean([r.force_var[side] for r in held]) if held else 0.0
            assert b.force_var[side] == pytest.approx(expected, rel=1e-9)


def test_committed_summary_is_computed_from_the_committed_blocks():
    blocks = study.read_blocks(RESULTS / "blocks.csv")
    text = study.comparison_markdown(study.summary(blocks), study.strategy_differences(blocks))
    assert (RESULTS / "summary.md").read_text() == text + "\n"


# --- the machinery --------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def short_study():
    return study.run_study(1, ["BoxPickPlace"], seed=3, progress=False, budget_s=20.0)


def test_blocks_cover_every_strategy(short_study):
    _, blocks = short_study
    assert [b.strategy for b in blocks] == list(study.STRATEGY_NAMES)
    for b in blocks:
        assert 0 <= b.n_s <= b.attempts == len(b.repetitions)
        assert b.n_s + sum(b.failures.values()) == b.attempts
        if b.n_s:
            assert b.force_mean["left"] > 0.0 and b.force_var["left"] >= 0.0


def test_outputs_are_written_and_read_back(short_study, tmp_path):
    pytest.importorskip("matplotlib")
    subjects, blocks = short_study
    paths = study.write_outputs(subjects, blocks, tmp_path, "BoxPickPlace")
    for path in paths.values():
        assert path.exists() and path.stat().st_size > 0
    assert paths["bars"].read_bytes()[:4] == b"\x89PNG"
    assert study.read_blocks(paths["blocks"]) == list(blocks)
    reps = [r for b in blocks for r in b.repetitions]
    assert study.read_repetitions(paths["repetitions"]) == reps
    assert "| BoxPickPlace | single-arm |" in paths["summary"].read_text()  # 000's finding


def test_sensitivity_effects_by_hand():
    def rep(strategy, success, cycle, var=4.0):
        return study.Repetition(0, "BoxTilt", strategy, 0, success, "", cycle, {}, {"l": var})

    reps = [rep("dual-arm", True, 10.0, 6.0), rep("dual-arm", False, 20.0)]
    reps += [rep("single-arm", True, 15.0), rep("single-arm", True, 15.0, 2.0)]
    e = study.sensitivity_effects(reps)
    assert e["BoxTilt/dual-arm/n_s"] == pytest.approx(120.0 * 1 / 30.0)
    assert e["BoxTilt/single-arm/n_s"] == pytest.approx(120.0 * 2 / 30.0)
    assert e["BoxTilt/dn_s"] == pytest.approx(-4.0)
    assert e["BoxTilt/dual-arm/force_var"] == 6.0 and e["BoxTilt/single-arm/force_var"] == 3.0
    table = study.sensitivity_markdown([{"parameter": "tremor_m", "factor": 1.5, **e}], ["BoxTilt"])
    assert "| tremor_m | literature | 1.5 | -4.0 | 6.0 / 3.0 |" in table


def test_scaled_parameters():
    base = OperatorParams()
    assert scaled(base, "tremor_m", 1.5).tremor_m == pytest.approx(1.5 * base.tremor_m)
    assert scaled(base, "vision.delay_s", 0.5).vision.delay_s == pytest.approx(0.05)
    assert scaled(base, "grasp_cocontraction", 3.0).grasp_cocontraction == 1.0
    assert scaled(base, "mvc_envelope", 1.5).mvc_envelope == pytest.approx(0.5 - base.emg_rest)
    with pytest.raises(KeyError, match=r"have: .*tremor_m"):
        scaled(base, "courage", 2.0)


def test_bad_arguments():
    with pytest.raises(ValueError, match="n_subjects"):
        study.run_study(0, ["BoxPickPlace"], progress=False)
    with pytest.raises(KeyError, match="strategies"):
        study.run_block("BoxPickPlace", "telepathy", 0, OperatorParams(), 0)
