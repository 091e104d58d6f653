"""Reporting: pooled statistics, the paper's layout, trends, and the report/simulate commands."""

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpsweep import Model, Road, Run
from hpsweep.cli import app
from hpsweep.engine import run_batch
from hpsweep.report.build import paper_layout
from hpsweep.stats import summarize

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]


def test_pivot_of_a_synthetic_table():
    frame = pd.DataFrame({
        "point": [0, 0, 0, 1, 1, 1],
        "charge_pressure": [7e6, 7e6, 7e6, 3e6, 3e6, 3e6],
        "seed": [0, 1, 2, 0, 1, 2],
        "ba_rms": [1.0, 2.0, np.nan, 3.0, 3.0, 4.0],
        "sws_rms": [0.01, 0.03, np.nan, 0.02, 0.02, 0.02],
        "dtd_rms": [0.01, 0.01, np.nan, 0.02, 0.02, 0.02],
        "sws_peak": [0.05, 0.06, np.nan, 0.1, 0.1, 0.1],
        "stroke_exceedance": [0.0, 0.5, np.nan, 0.0, 0.0, 0.3],
        "lift_off": [0.0] * 2 + [np.nan] + [0.0] * 3,
        "status": ["ok", "ok", "bottomed_out", "ok", "ok", "ok"],
    })
    s = summarize(frame, ["point", "charge_pressure"]).set_index("point")
    # Point 0 by hand: mean squares 1 and 4 (the bottomed-out row is excluded), pooled RMS sqrt(2.5);
    # SE of the mean square = std([1, 4], ddof=1)/sqrt(2) = 1.5; CI = t(1) * 1.5 / (2 sqrt(2.5)), Student's t on
    # n - 1 = 1 degree of freedom: 12.7062 (tables), not 1.96.
    assert s.loc[0, "ba_rms"] == pytest.approx(math.sqrt(2.5))
    assert s.loc[0, "ba_rms_ci"] == pytest.approx(12.7062047361747 * 1.5 / (2 * math.sqrt(2.5)), rel=1e-12)
    assert (s.loc[0, "ok"], s.loc[0, "bottomed_out"], s.loc[0, "n"]) == (2, 1, 3)
    assert s.loc[0, "sws_rms"] == pytest.approx(math.sqrt((1e-4 + 9e-4) / 2))
    assert s.loc[0, "stroke_exceedance"] == pytest.approx(0.25)
    # Point 1: mean squares 9, 9, 16 -> sqrt(34/3); SE = std([9, 9, 16])/sqrt(3).
    se = np.std([9, 9, 16], ddof=1) / math.sqrt(3)
    assert s.loc[1, "ba_rms"] == pytest.approx(math.sqrt(34 / 3))
    assert s.loc[1, "ba_rms_ci"] == pytest.approx(4.30265272974946 * se / (2 * math.sqrt(34 / 3)), rel=1e-12)  # t(2)
    assert s.loc[1, "sws_rms_ci"] == 0.0  # identical values
    # The paper's layout: each cell with the published value and the relative deviation.
    table = paper_layout(s.reset_index(), "Table 1", "charge_pressure",
                         {7e6: (1.357, 31.36, 13.39), 3e6: (2.6727, 29.51, 16.54)})
    ba_row = next(line for line in table.splitlines() if line.startswith("| BA"))
    assert f"{math.sqrt(2.5):.3f} ± {12.7062047361747 * 1.5 / (2 * math.sqrt(2.5)):.3f} | 1.357 | {100 * (math.sqrt(2.5) / 1.357 - 1):+.1f} %" in ba_row
    assert "| 7 MPa |" in table.splitlines()[2] or "7 MPa" in table.splitlines()[2]


def _paired(ms_a, ms_b):
    d = ms_a - ms_b  # common random numbers: seed s sees the same road at both points
    return d.mean(), d.std(ddof=1) / math.sqrt(d.size)


def test_papers_trends_are_reproduced():
    run = Run(seeds=64, duration=60.0, warmup=10.0)
    p = run_batch([(Model(charge_pressure=c), Road()) for c in (7e6, 5e6, 3e6)], run, 0, run.seeds)
    d = run_batch([(Model(damping_scale=s), Road()) for s in (1.0, 2.0, 4.0, 6.0)], run, 0, run.seeds)
    for r in (p, d):
        assert (r["status"] == 0).all()
    # Each comparison is a paired difference of per-seed mean squares; 3 paired SE (one-sided p ~ 1e-3).
    ba = p["ba_rms"] ** 2
    for hi, lo in ((1, 0), (2, 1)):  # BA rises as the charge pressure falls
        mean, se = _paired(ba[hi], ba[lo])
        assert mean > 3 * se
    for metric in ("sws_rms", "dtd_rms"):  # SWS and DTD fall as damping grows
        ms = d[metric] ** 2
        for i in range(3):
            mean, se = _paired(ms[i], ms[i + 1])
            assert mean > 3 * se, (metric, i)
    ba = d["ba_rms"] ** 2  # BA is lowest at damping scale 4
    for other in (0, 1, 3):
        mean, se = _paired(ba[other], ba[2])
        assert mean > 3 * se, other


SMALL = """
name = "tiny"
[run]
duration = 6.0
warmup = 2.0
seeds = 8
[grid]
"model.damping_scale" = [1.0, 2.0]
"""


def test_report_and_simulate_commands(tmp_path):
    sweep = tmp_path / "tiny.toml"
    sweep.write_text(SMALL)
    out = tmp_path / "res"
    assert runner.invoke(app, ["grid", str(sweep), "--out", str(out), "--workers", "1"]).exit_code == 0
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 0, result.output
    report = (out / "_report" / "report.md").read_text()
    assert "Table 2" in report  # damping scales 1 and 2 on the paper's configuration
    for name in ("metrics.png", "trajectory.png", "summary.csv"):
        assert (out / "_report" / name).stat().st_size > 0
    assert len(pd.read_parquet(out)) == 16  # the report does not break the dataset
    result = runner.invoke(app, ["simulate", str(sweep), "--point", "1", "--seed", "3", "--out", str(tmp_path / "tr")])
    assert result.exit_code == 0, result.output
    hist = pd.read_parquet(tmp_path / "tr" / "tiny-point1-seed3.parquet")
    assert len(hist) == 6001 and {"t", "a_s", "a_u", "x", "damper_force"} <= set(hist.columns)
    assert (tmp_path / "tr" / "tiny-point1-seed3.png").exists()
    bad = runner.invoke(app, ["simulate", str(sweep), "--point", "5"])
    assert bad.exit_code == 2 and "--point" in bad.stderr


def test_report_on_a_folder_that_is_not_results(tmp_path):
    (tmp_path / "notes.txt").write_text("hello")
    for target in (tmp_path, tmp_path / "missing"):
        result = runner.invoke(app, ["report", str(target)])
        assert result.exit_code == 2
        assert "Traceback" not in result.output
        assert "results folder" in " ".join(result.stderr.split())


def _table_widths(markdown: str) -> list[list[int]]:
    """Cell counts of each line of each Markdown table (escaped pipes are not separators)."""
    import re

    tables, current = [], []
    for line in markdown.splitlines() + [""]:
        if line.startswith("|"):
            current.append(len(re.split(r"(?<!\\)\|", line.strip())) - 2)
        elif current:
            tables.append(current)
            current = []
    return tables


def test_every_committed_report_renders():
    # Each Markdown table's header, separator and rows must have the same number of cells, or it does not render.
    reports = sorted((ROOT / "results").glob("*/_report/report.md"))
    assert len(reports) >= 4
    for path in reports:
        tables = _table_widths(path.read_text())
        assert tables, path
        for widths in tables:
            assert len(set(widths)) == 1 and len(widths) >= 3, (path, widths)


def test_report_of_a_sweep_without_grid_renders(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('name = "plain"\n[run]\nseeds = 4\nduration = 2.0\nwarmup = 1.0\n')
    assert runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "r"), "--workers", "1"]).exit_code == 0
    result = runner.invoke(app, ["report", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    for widths in _table_widths((tmp_path / "r" / "_report" / "report.md").read_text()):
        assert len(set(widths)) == 1, widths


@pytest.mark.slow
def test_the_report_of_a_long_grid_shows_its_head_and_keeps_every_point_in_the_csv(tmp_path):
    # 260 speeds: each per-point table of report.md stops at REPORT_ROWS rows and says where the rest is (the Markdown
    # of a 10^5-point grid was 53 MB); summary.csv has every point; the metrics figure draws a line with a CI band.
    from hpsweep.report.build import REPORT_ROWS

    speeds = ", ".join(f"{5.0 + 0.05 * i:.2f}" for i in range(260))
    sweep = tmp_path / "s.toml"
    sweep.write_text(f'name = "long"\n[run]\nseeds = 2\nduration = 0.2\nwarmup = 0.1\n[grid]\n"road.speed" = [{speeds}]\n')
    assert runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "r"), "--workers", "1"]).exit_code == 0
    result = runner.invoke(app, ["report", str(tmp_path / "r")])
    assert result.exit_code == 0, result.output
    text = (tmp_path / "r" / "_report" / "report.md").read_text()
    assert text.count(f"... and {260 - REPORT_ROWS} more grid points") == 4  # points, CV, status, comfort
    assert "| 199 |" in text and "| 200 |" not in text
    assert len(pd.read_csv(tmp_path / "r" / "_report" / "summary.csv")) == 260
    assert (tmp_path / "r" / "_report" / "metrics.png").stat().st_size > 0


# --- the decision (hpsweep.report.decision) ---------------------------------------------------------------------------
def _decision_summary(values, cis, pressures=(5e6, 7e6), dampings=(1.0, 2.0, 4.0), speeds=(12.5,)):
    """A grid's summary built by hand: BA = ``values[(p, d, v)]`` with CI ``cis`` (one for all), SWS rising with d."""
    rows = []
    for v in speeds:
        for p in pressures:
            for d in dampings:
                rows.append({"point": len(rows), "charge_pressure": p, "damping_scale": d, "speed": v,
                             "ba_rms": values[(p, d, v)], "ba_rms_ci": cis, "sws_rms": 0.03 / d, "sws_rms_ci": 1e-4})
    return pd.DataFrame(rows)


KEYS = {"charge_pressure": "model.charge_pressure", "damping_scale": "model.damping_scale", "speed": "road.speed"}


def test_the_decision_names_the_best_setting_its_ties_and_the_edge_to_extend():
    from hpsweep.report.decision import choices, decision_section, sentence

    # Interior optimum in damping at 7 MPa (d = 2), and 5 MPa x2 within the CIs of it: a tie, no damping edge, but
    # the pressure's largest value is the best one, so the pressure is to be extended. SWS falls with damping: its
    # best is the largest damping, an edge.
    ba = {(5e6, 1.0, 12.5): 1.60, (5e6, 2.0, 12.5): 1.384, (5e6, 4.0, 12.5): 1.45,
          (7e6, 1.0, 12.5): 1.55, (7e6, 2.0, 12.5): 1.380, (7e6, 4.0, 12.5): 1.42}
    found = {c.metric: c for c in choices(_decision_summary(ba, 0.003), KEYS)}
    best = found["ba_rms"]
    assert best.point == 4 and dict(best.setting) == {"charge_pressure": 7e6, "damping_scale": 2.0}
    assert dict(best.condition) == {"speed": 12.5}
    assert best.ties == (1,)  # |1.384 - 1.380| = 0.004 < sqrt(2) 0.003; nothing else is within 0.0042
    assert best.edges == ("extend model.charge_pressure above 7 MPa",)
    assert "extend model.damping_scale above 4" in found["sws_rms"].edges
    line = sentence(best)
    assert "lowest BA at speed 45 km/h: charge pressure 7 MPa, damping scale 2 (point 4, 1.380 ± 0.003 m/s²)" in line
    assert "not told apart at 95 % from point 1" in line and "extend model.charge_pressure above 7 MPa" in line
    section = decision_section(_decision_summary(ba, 0.003), KEYS)
    assert section.startswith("## Decision") and "optimum may lie beyond" in section
    for widths in _table_widths(section):
        assert len(set(widths)) == 1, widths
    # Tighter CIs: no tie any more.
    assert {c.metric: c for c in choices(_decision_summary(ba, 0.001), KEYS)}["ba_rms"].ties == ()


def test_the_decision_is_made_per_condition_and_is_absent_without_a_setting():
    from hpsweep.report.decision import choices, decision_section

    speeds = (5.0, 20.0)
    ba = {(p, d, v): (1.0 + v / 10) * (1.2 if d == 2.0 else 1.0 + 0.01 * d) + (0.0 if p == 5e6 else 0.1)
          for p in (5e6, 7e6) for d in (1.0, 2.0, 4.0) for v in speeds}
    found = [c for c in choices(_decision_summary(ba, 1e-3, speeds=speeds), KEYS) if c.metric == "ba_rms"]
    assert [dict(c.condition)["speed"] for c in found] == list(speeds)
    assert all(dict(c.setting) == {"charge_pressure": 5e6, "damping_scale": 1.0} for c in found)
    assert all(c.edges == ("extend model.charge_pressure below 5 MPa", "extend model.damping_scale below 1")
               for c in found)
    only_speed = _decision_summary(ba, 1e-3, pressures=(5e6,), dampings=(1.0,), speeds=speeds)
    assert decision_section(only_speed, {"speed": "road.speed"}) is None


def test_a_controlled_best_is_set_against_the_best_passive_setting():
    from hpsweep.report.decision import choices

    rows = [{"point": i, "control": c, "damping_scale": d, "ba_rms": ba, "ba_rms_ci": 0.001}
            for i, (c, d, ba) in enumerate([("passive", 1.0, 1.6), ("passive", 2.0, 1.4), ("skyhook", 1.0, 1.05),
                                            ("skyhook", 2.0, 1.12)])]
    keys = {"control": "model.control", "damping_scale": "model.damping_scale"}
    (best,) = choices(pd.DataFrame(rows), keys)
    assert best.point == 2 and best.passive == (1, 1.4)
    assert best.edges == ("extend model.damping_scale below 1",)  # the controlled best is at damping x1


def test_the_report_draws_the_trajectory_of_the_chosen_point_on_its_own_kernel(tmp_path):
    # The trajectory figure shows the lowest BA's point; where that point runs on the body kernel (a gas temperature)
    # and point 0 on the quarter car's, the figure must follow the chosen point (on the first try it drew point 0's
    # kind and failed with KeyError 'a_u' on results/strut-as-built).
    sweep = tmp_path / "mixed.toml"
    sweep.write_text('name = "mixed"\n[model]\nstrut = "physical"\n[run]\nseeds = 8\nduration = 2.0\nwarmup = 0.5\n'
                     '[grid]\n"model.gas_law" = ["polytropic", "thermal"]\n')
    out = tmp_path / "res"
    assert runner.invoke(app, ["grid", str(sweep), "--out", str(out), "--workers", "1"]).exit_code == 0
    summary = summarize(pd.read_parquet(out), ["point"])
    best = int(summary.loc[summary["ba_rms"].idxmin(), "point"])
    assert best == 1  # heat exchange softens the spring at the body's frequency (docs/model.md §11)
    result = runner.invoke(app, ["report", str(out)])
    assert result.exit_code == 0, result.output
    assert f"A trajectory of point {best} (the lowest BA)" in (out / "_report" / "report.md").read_text()
    result = runner.invoke(app, ["report", str(out), "--point", "0", "--seed", "2"])
    assert result.exit_code == 0 and "A trajectory of point 0, seed 2" in (out / "_report" / "report.md").read_text()
    assert runner.invoke(app, ["report", str(out), "--point", "5"]).exit_code == 2
