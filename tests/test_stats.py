"""The intervals of the pooled estimates (docs/model.md §1.5, §1.6): Student's t on the right degrees of freedom, the
third moment merged block by block, and the warning where per-trajectory values are too skewed for their count."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats as sps

from hpsweep.stats import BLOCK_ROWS, GroupSummary, _ColumnMoments, control_variate, mean_ci, pooled_rms, t95


@pytest.mark.parametrize("df", [1, 2, 3, 4, 5, 9, 30, 31, 100, 255, 400, 401, 1000, 4095, 10**6])
def test_t95_is_students_quantile(df):
    assert t95(df) == pytest.approx(sps.t.ppf(0.975, df), rel=1e-12)


def test_plain_and_control_variate_intervals_use_t_on_their_degrees_of_freedom():
    """A mean of 32 values: ``t(31) s / sqrt(n)`` (2.04, not 1.96); the regression on two controls: the intercept's
    standard error times ``t(n - 3)``, written out here from the least-squares fit."""
    rng = np.random.default_rng(1)
    y = rng.normal(3.0, 1.0, 32)
    mean, ci = mean_ci(y)
    assert ci == pytest.approx(sps.t.ppf(0.975, 31) * y.std(ddof=1) / math.sqrt(32), rel=1e-12)
    x = rng.normal(0.0, 1.0, (32, 2))
    y2 = y + x @ np.array([0.5, -0.3])
    est, half = control_variate(y2, x, np.zeros(2))
    design = np.column_stack([np.ones(32), x])
    coef, residual, *_ = np.linalg.lstsq(design, y2, rcond=None)
    se = math.sqrt(residual[0] / (32 - 3) * np.linalg.inv(design.T @ design)[0, 0])
    assert est == pytest.approx(coef[0], rel=1e-12)
    assert half == pytest.approx(sps.t.ppf(0.975, 29) * se, rel=1e-10)
    rms, rms_ci = pooled_rms(np.sqrt(np.abs(y)))
    assert rms_ci == pytest.approx(sps.t.ppf(0.975, 31) * np.abs(y).std(ddof=1) / math.sqrt(32) / (2 * rms), rel=1e-12)


def test_the_skewness_merged_over_blocks_is_the_whole_samples():
    """Pébay's update of the third moment: blocks of 4096 rows and a short last one give scipy's skewness of all."""
    x = np.random.default_rng(2).lognormal(0.0, 1.0, 3 * BLOCK_ROWS + 123)
    m = _ColumnMoments(1)
    for a in range(0, x.size, BLOCK_ROWS):
        m.add_block(x[a:a + BLOCK_ROWS, None])
    assert m.skewness(0) == pytest.approx(sps.skew(x), rel=1e-10)


def test_a_summary_warns_where_the_values_are_too_skewed_for_their_number():
    """Cochran's rule (n >= 25 g1²): 64 lognormal(0, 1.5) mean squares (skewness ~6 or more) get a warning naming the
    metric; 64 normal ones do not."""
    rng = np.random.default_rng(3)
    skewed = np.sqrt(rng.lognormal(0.0, 1.5, 64))
    calm = np.sqrt(np.abs(rng.normal(10.0, 1.0, 64)))
    row = GroupSummary().add({"dtd_rms": skewed, "ba_rms": calm}).row()
    assert row["ci_warning"].startswith("95 % CI may cover less: dtd_rms (skewness")
    assert "ba_rms" not in row["ci_warning"]
    assert GroupSummary().add({"dtd_rms": calm}).row()["ci_warning"] == ""
