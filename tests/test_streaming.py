"""Pooled estimates made of block moments (docs/model.md §1.5): the textbook formulas, the same bits however the rows
arrive, and `grid` / `report` whose memory does not grow with the number of trajectories."""

import math
import subprocess
import sys

import numpy as np
import pytest

from hpsweep import read_results
from hpsweep.metrics import TWIN_CONTROLS
from hpsweep.stats import (BLOCK_ROWS, GroupSummary, PointSummaries, control_variate, control_variate_rms, mean_ci,
                           pooled_rms, summarize)
from hpsweep.sweep import compute_summaries, compute_sweep, load_sweep
from hpsweep.twin import point_twins
from sample_sweeps import SMALL

from scipy.stats import t as student_t  # noqa: E402


def T95(df):  # Student's 97.5 % quantile: the intervals' factor on df degrees of freedom
    return float(student_t.ppf(0.975, df))



def _values(n, seed=3):
    rng = np.random.default_rng(seed)
    x = rng.normal(1.0, 0.3, (n, 3))
    y = x @ np.array([1.0, 2.0, 0.5]) + x[:, 0] ** 2 + rng.normal(0.0, 0.2, n)
    y[[5, 4100, 9000]] = np.nan  # failed trajectories
    x[77, 1] = np.nan
    return x, y


def test_pooled_estimates_are_the_textbook_formulas():
    # Block moments merged in order against numpy's one-pass formulas over all finite values (3 blocks and a bit):
    # the same to rounding (1e-12 relative; they sum in different orders).
    x, y = _values(3 * BLOCK_ROWS + 17)
    ms = y[np.isfinite(y)] ** 2
    rms = math.sqrt(ms.mean())
    t = T95(ms.size - 1)
    assert pooled_rms(y) == pytest.approx((rms, t * ms.std(ddof=1) / math.sqrt(ms.size) / (2 * rms)), rel=1e-12)
    v = y[np.isfinite(y)]
    assert mean_ci(y) == pytest.approx((v.mean(), T95(v.size - 1) * v.std(ddof=1) / math.sqrt(v.size)), rel=1e-12)
    # The control variate: the intercept of the least-squares fit of y on [1, x - mu] and its standard error, from
    # the design matrix (numpy's lstsq and the inverse of Z'Z), against the fit from the moments.
    mu = np.array([1.0, 1.0, 1.0])
    keep = np.isfinite(y) & np.isfinite(x).all(axis=1)
    z = np.column_stack([np.ones(keep.sum()), x[keep] - mu])
    coef, *_ = np.linalg.lstsq(z, y[keep], rcond=None)
    residual = y[keep] - z @ coef
    var0 = residual @ residual / (len(z) - 4) * np.linalg.inv(z.T @ z)[0, 0]
    assert control_variate(y, x, mu) == pytest.approx((coef[0], T95(len(z) - 4) * math.sqrt(var0)), rel=1e-9)
    assert control_variate(y, x, mu)[1] < mean_ci(y)[1] / 3  # the controls explain most of y's variance
    # Fewer rows than controls + 3, or a control without variance: the plain mean of the rows kept.
    assert control_variate(y[:5], x[:5], mu) == pytest.approx(mean_ci(y[:5]), rel=1e-12)
    flat = x.copy()
    flat[:, 2] = 1.5
    kept = np.isfinite(y) & np.isfinite(flat).all(axis=1)
    assert control_variate(y, flat, mu) == pytest.approx(mean_ci(y[kept]), rel=1e-12)
    assert all(math.isnan(v) for v in (*pooled_rms([np.nan, np.nan]), *pooled_rms([]), *mean_ci([]),
                                       *control_variate([], np.empty((0, 2)), [0.0, 0.0])))


def _group(n, seed=5):
    rng = np.random.default_rng(seed)
    x, y = _values(n, seed)
    status = np.array(["ok"] * n, dtype=object)
    status[[5, 4100, 9000]] = "non_finite"
    twin = {"twin_ba_ms": x[:, 0] ** 2, "twin_sws_ms": x[:, 1] ** 2, "twin_dtd_ms": x[:, 2] ** 2,
            "twin_wk_ms": np.where(np.arange(n) < BLOCK_ROWS + 100, np.nan, x[:, 0] * x[:, 1]),  # none in block 0
            "twin_ap_ms": np.full(n, np.nan)}  # a twin column without any value (no comfort filters)
    return {"point": np.zeros(n, np.int64), "seed": np.arange(n), "status": status, "ba_rms": np.abs(y),
            "sws_rms": np.abs(x[:, 1]) * 1e-3, "dtd_rms": np.abs(x[:, 2]) * 1e-3 + rng.normal(0, 1e-5, n),
            "wk_rms": np.abs(x[:, 0] * x[:, 1]), "sws_peak": np.abs(y) * 1e-2, **twin}


def test_a_group_summarised_in_any_pieces_is_the_same_bits():
    # One block boundary rule for every path: the rows at once, in pieces of 1 to 3 blocks, one row at a time at a
    # boundary; and each control-variate estimate is control_variate() of the used controls to the bit. The W_k
    # twin column has no value in the first block: that block's rows leave every joint fit (as rows with a NaN
    # control do), and the absorbed-power twin column, never with a value, is not a control at all.
    n = 3 * BLOCK_ROWS + 123
    group = _group(n)
    twin = {"ba_rms": 1.2, "sws_rms": 1.1e0, "dtd_rms": 1.05, "wk_rms": 0.9, "absorbed_power": 1.0}
    whole = GroupSummary(True, twin).add(group).row()
    rng = np.random.default_rng(11)
    for sizes in (lambda: int(rng.integers(1, 3 * BLOCK_ROWS)), lambda: int(rng.integers(1, 50))):
        pieces = GroupSummary(True, twin)
        at = 0
        while at < n:
            stop = min(n, at + sizes())
            pieces.add({c: v[at:stop] for c, v in group.items()})
            at = stop
        row = pieces.row()
        assert row.pop("ci_warning") == whole["ci_warning"]  # the one text column (empty, or which metrics are skewed)
        np.testing.assert_array_equal(np.array(list(row.values()), float),
                                      np.array([v for k, v in whole.items() if k != "ci_warning"], float))
    used = ["ba_rms", "sws_rms", "dtd_rms", "wk_rms"]
    controls = np.column_stack([group[TWIN_CONTROLS[m]] for m in used])
    for m in ("ba_rms", "sws_rms", "dtd_rms", "wk_rms"):
        assert (whole[m], whole[m + "_ci"]) == control_variate_rms(group[m], controls, [twin[u] for u in used])
        assert (whole[m + "_plain"], whole[m + "_plain_ci"]) == pooled_rms(group[m])
    assert whole["n"] == n and whole["ok"] == n - 3 and whole["non_finite"] == 3
    assert (whole["sws_peak"], whole["sws_peak_ci"]) == mean_ci(group["sws_peak"])
    # Without a twin: the plain estimates, and the _plain columns equal to them.
    plain = GroupSummary(True, None).add(group).row()
    assert plain["ba_rms"] == plain["ba_rms_plain"] == whole["ba_rms_plain"]


def test_grid_and_report_summaries_stream_the_parts_to_the_bits_of_the_whole_table(tmp_path):
    # 2 x 2 points x 80 seeds: three chunks per point (32, 32, 16 seeds). The summary streamed part by part (and row
    # group by row group) is summarize() of every row read at once, bit for bit; so is the report's.
    from hpsweep.report.build import load_summary

    path = tmp_path / "s.toml"
    path.write_text(SMALL.replace("seeds = 40", "seeds = 80"))
    sweep = load_sweep(path)
    rows, n, twins = compute_summaries(sweep, tmp_path / "o", workers=2)
    assert n == sweep.trajectories == 320 and len(rows) == 4 and set(twins) == {0, 1, 2, 3}
    frame = read_results(tmp_path / "o")
    reference = summarize(frame, ["point", *sweep.swept_columns], twins=point_twins(sweep.points))
    for mine, theirs in zip(rows, reference.to_dict("records"), strict=True):
        assert list(mine) == list(theirs)
        np.testing.assert_array_equal(np.array([v for v in mine.values() if not isinstance(v, str)], float),
                                      np.array([v for v in theirs.values() if not isinstance(v, str)], float))
    _, report, trajectories, _, _ = load_summary(tmp_path / "o")
    assert trajectories == 320
    np.testing.assert_array_equal(report.select_dtypes("number").to_numpy(), reference.select_dtypes("number").to_numpy())
    # Resumed with one part gone: the rows computed now and read back give the same summary.
    next(iter(sorted((tmp_path / "o").glob("part-*.parquet")))).unlink()
    again, _, _ = compute_summaries(sweep, tmp_path / "o", workers=1)
    assert again == rows or all(np.array_equal(np.array([v for v in a.values() if not isinstance(v, str)], float),
                                               np.array([v for v in b.values() if not isinstance(v, str)], float),
                                               equal_nan=True) for a, b in zip(again, rows, strict=True))
    # The point streamer lets a point go once its last seed has come.
    stream = PointSummaries(sweep.swept_columns, None, seeds=sweep.seeds)
    stream.add({c: v[:80] for c, v in compute_sweep(sweep, tmp_path / "o").items()})
    assert not stream._open and stream._done_points == [0]


_PEAK = ("import resource, sys\nfrom hpsweep._entry import main\n"
         "try: main(sys.argv[1:])\nexcept SystemExit as e: assert not e.code, e.code\n"
         "print('peak', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")


def _grid_peak_kb(tmp_path, seeds: int) -> int:
    """Peak RSS [kB] of the `hpsweep grid` process (its workers apart: their memory is bounded by one part)."""
    path = tmp_path / f"m{seeds}.toml"
    path.write_text('name = "m"\n[run]\nduration = 0.2\nwarmup = 0.1\n')
    run = subprocess.run([sys.executable, "-c", _PEAK, "grid", str(path), "--out", str(tmp_path / f"o{seeds}"),
                          "--seeds", str(seeds), "--workers", "2"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    return int(run.stdout.split("peak")[-1])


@pytest.mark.slow
def test_the_grid_process_memory_does_not_grow_with_the_number_of_trajectories(tmp_path):
    # 1,000, 131,072 and 655,360 trajectories of 0.2 s; the last two in parts of 65,536 seeds (MAX_PART_ROWS), 2
    # against 10 of them. The grid process summarises each part as it reads it back, so its peak is that of one
    # part in flight: measured 221 / 278 / 285 MB (Intel Xeon model 167). Before, it held the loaded columns of
    # every row, the new parts in memory and the least-squares design matrix (632 / 516 MB for the last two, parts
    # of 100,000 seeds): the 15 MB bound is a quarter of 5 x 131,072 rows x 13 columns x 8 B, the 100 MB bound
    # twice what one part in flight (65,536 rows x 25 columns x 8 B, received, built and written) was measured to
    # take.
    from hpsweep.sweep.spec import MAX_PART_ROWS

    assert MAX_PART_ROWS == 65_536
    small = _grid_peak_kb(tmp_path, 1_000)
    medium, large = _grid_peak_kb(tmp_path, 2 * MAX_PART_ROWS), _grid_peak_kb(tmp_path, 10 * MAX_PART_ROWS)
    assert large - medium < 15_000, (medium, large)  # ru_maxrss is in kB on Linux
    assert large - small < 100_000, (small, large)
    # The report of those folders: what it holds is its libraries (about 300 MB with SciPy installed, which numba
    # imports; 290 MB without), not the trajectories: measured 301 / 304 MB for 64 / 10^6 trajectories. Before it
    # streamed the parts, 780 MB at 10^6 (every row loaded). 20 MB is a third of 655,360 rows x one float column.
    reports = []
    for seeds in (1_000, 10 * MAX_PART_ROWS):
        run = subprocess.run([sys.executable, "-c", _PEAK, "report", str(tmp_path / f"o{seeds}")], capture_output=True,
                             text=True, timeout=600)
        assert run.returncode == 0, run.stderr
        reports.append(int(run.stdout.split("peak")[-1]))
    assert reports[1] - reports[0] < 20_000, reports
