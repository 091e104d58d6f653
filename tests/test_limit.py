"""Ride-limiting speed: bisection with common random numbers, `hpsweep limit-speed`."""

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpsweep.cli import app
from hpsweep.limit import Criterion, CriterionError, evaluate, limit_speed, limit_speeds
from hpsweep.params import Model, Road, Run

runner = CliRunner()
LINEAR = Model(spring="linear", linear_damping=8000.0)
RUN = Run(duration=20.0, warmup=5.0, seeds=32)
TERRAIN = Road(iso_class="D", cutoff_wavenumber=0.01, cutoff_frequency=None)


def test_bisection_agrees_with_a_dense_scan():
    crit0 = Criterion("wk-rms", 1.0)
    low, high = 2.0, 30.0
    m_low, m_high = (evaluate(LINEAR, TERRAIN, RUN, v, crit0).estimate for v in (low, high))
    target = 0.5 * (m_low + m_high)  # inside the range by construction
    crit = Criterion("wk-rms", target)
    found = limit_speed(LINEAR, TERRAIN, RUN, crit, low, high, tolerance=0.01)
    assert found.status == "found"
    # Dense scan with the same seeds (CRN), crossing by linear interpolation between neighbours.
    speeds = np.linspace(low, high, 41)
    values = np.array([evaluate(LINEAR, TERRAIN, RUN, v, crit).estimate for v in speeds])
    assert np.all(np.diff(values) > 0)  # monotonic for the fixed sample: what bisection relies on
    i = np.searchsorted(values, target)
    scan = speeds[i - 1] + (target - values[i - 1]) * (speeds[i] - speeds[i - 1]) / (values[i] - values[i - 1])
    # Both interpolate the same smooth curve: bisection within 0.01 m/s, the chord of the scan
    # (spacing 0.7 m/s, metric ~ sqrt(v)) within h^2 / (16 v) ~ 0.005 m/s at v ~ 10 m/s.
    assert found.speed == pytest.approx(scan, abs=0.03)
    # A linear spring and damper is its own linear twin (docs/model.md §1.6): the control-variate estimate is the
    # exact mean, so its CI vanishes to rounding.
    assert 0 <= found.half_width < 1e-6 * found.speed
    from hpsweep.twin import twin_of

    at = evaluate(LINEAR, TERRAIN, RUN, 11.0, crit)
    exact = twin_of(LINEAR, TERRAIN.replace(speed=11.0), RUN).mean_squares["wk_rms"] ** 0.5
    assert at.estimate == pytest.approx(exact, rel=1e-12) and at.half_width < 1e-8 * exact


def test_rougher_class_gives_a_lower_limit_speed():
    crit = Criterion("wk-rms", 0.8)
    configurations = [(LINEAR, TERRAIN.replace(iso_class=c), RUN) for c in ("C", "D", "E")]
    results = limit_speeds(configurations, crit, 0.5, 60.0, tolerance=0.05, workers=2)
    assert [r.status for r in results] == ["found"] * 3
    c, d, e = (r.speed for r in results)
    assert c > d > e
    # Each class step is 4x the roughness; the weighted response variance grows ~ G0 v, so the
    # limit falls roughly 4x per class (not exactly: f0 = n00 v and W_k shape both vary).
    assert 2.5 < c / d < 6 and 2.5 < d / e < 6


def test_criterion_parsing():
    assert Criterion.parse("absorbed-power=6") == Criterion("absorbed-power", 6.0)
    for bad in ("absorbed-power", "comfort=1", "wk-rms=fast", "sws-peak=-1"):
        with pytest.raises(CriterionError):
            Criterion.parse(bad)


def test_limit_speed_command(tmp_path):
    sweep = tmp_path / "terrain.toml"
    sweep.write_text('name = "terrain"\n[road]\ncutoff_wavenumber = 0.01\n[run]\nseeds = 16\nduration = 15.0\n'
                     'warmup = 5.0\n[grid]\n"road.speed" = [1.5, 20.0]\n"road.iso_class" = ["A", "E"]\n')
    out = tmp_path / "lim"
    result = runner.invoke(app, ["limit-speed", str(sweep), "--criterion", "wk-rms=1.0", "--out", str(out),
                                 "--workers", "1"])
    assert result.exit_code == 0, result.output
    limits = pd.read_csv(out / "limits.csv")
    assert list(limits["iso_class"]) == ["A", "E"]
    assert list(limits["status"]) == ["above", "found"]  # class A: 1 m/s^2 is not reached by 72 km/h
    assert 1.5 < limits["limit_speed"].iloc[1] < 20.0
    # the speeds also in km/h, named so (the SI column is m/s)
    assert limits["limit_speed_kmh"].iloc[1] == pytest.approx(3.6 * limits["limit_speed"].iloc[1], rel=1e-12)
    assert limits["limit_speed_ci_kmh"].iloc[1] == pytest.approx(3.6 * limits["limit_speed_ci"].iloc[1], rel=1e-12)
    evals = pd.read_parquet(out / "evaluations.parquet")
    assert set(evals["configuration"]) == {0, 1} and (evals["ok"] == 16).all()
    assert (out / "limit_speed.png").stat().st_size > 0
    assert "> 72.0" in result.output


@pytest.mark.parametrize("args,words", [
    (["--criterion", "comfort=2"], ["--criterion", "absorbed-power=VALUE"]),
    (["--criterion", "wk-rms=1", "--speeds", "10", "5"], ["--speeds", "LO < HI"]),
    (["--criterion", "wk-rms=1", "--tolerance", "0"], ["--tolerance"]),
])
def test_limit_speed_bad_input(tmp_path, args, words):
    sweep = tmp_path / "s.toml"
    sweep.write_text("[run]\nseeds = 4\nduration = 2.0\nwarmup = 1.0\n")
    result = runner.invoke(app, ["limit-speed", str(sweep), *args, "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    message = " ".join(result.stderr.split())
    for word in words:
        assert word in message, (word, message)
    assert not (tmp_path / "o").exists()


def test_failed_trajectories_are_reported(tmp_path, monkeypatch):
    # Trajectories that bottom out are excluded from the criterion metric; the user must be told.
    import hpsweep.limit as limit_module

    def fake(configurations, criterion, low, high, tolerance, workers):
        evals = (limit_module.Evaluation(low, 0.5, 0.01, 16, 0), limit_module.Evaluation(high, 2.0, 0.05, 13, 3))
        return [limit_module.LimitResult("found", 10.0, 0.2, evals) for _ in configurations]

    monkeypatch.setattr(limit_module, "limit_speeds", fake)
    sweep = tmp_path / "s.toml"
    sweep.write_text("[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n")
    result = runner.invoke(app, ["limit-speed", str(sweep), "--criterion", "wk-rms=1", "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    message = " ".join(result.stderr.split())
    assert "3 trajectories failed" in message and "144.0 km/h" in message


def test_seed_split_evaluations_are_bit_identical():
    # One configuration on 2 workers splits each evaluation's seeds; the bisection must not notice.
    crit = Criterion("wk-rms", 0.8)
    config = [(LINEAR, TERRAIN.replace(iso_class="E"), RUN)]
    serial = limit_speeds(config, crit, 0.5, 30.0, tolerance=0.05, workers=1)[0]
    split = limit_speeds(config, crit, 0.5, 30.0, tolerance=0.05, workers=2)[0]
    assert split == serial


def test_limit_evaluations_are_control_variate_estimates():
    # A quarter car on a random road: each trial speed's criterion is the control-variate estimate with the twin's
    # exact mean squares (docs/model.md §1.6), computed here from the same trajectories by the summary's estimator;
    # its CI is narrower than the plain one (measured: 14x less variance for absorbed power on class E at 40 km/h).
    from hpsweep import simulate
    from hpsweep.metrics import twin_column
    from hpsweep.stats import metric_estimate
    from hpsweep.twin import TWIN_METRICS, twin_of

    model, run = Model(), Run(seeds=64, duration=20.0, warmup=5.0)
    road = Road(iso_class="E", cutoff_frequency=None, cutoff_wavenumber=0.01)
    e = evaluate(model, road, run, 11.0, Criterion.parse("absorbed-power=6"))
    at = road.replace(speed=11.0)
    df = simulate(model, at, run)
    mu = twin_of(model, at, run).mean_squares
    cv = metric_estimate("absorbed_power", df.absorbed_power, df[[twin_column(m) for m in TWIN_METRICS]].to_numpy(),
                         [mu[m] for m in TWIN_METRICS])
    plain = metric_estimate("absorbed_power", df.absorbed_power)
    assert (e.estimate, e.half_width) == cv
    assert e.half_width < plain[1] / 2


def test_a_limit_reached_on_the_rim_is_marked(tmp_path):
    # A 0.3 m half-round under a tyre with a 0.1 m section (static deflection 61 mm): at the 2.5 g limit the tyre is
    # on its rim, and limits.csv, the console table and the report say so.
    sweep = tmp_path / "rim.toml"
    sweep.write_text('name = "rim"\n[model]\nstrut = "physical"\ntyre_section_height = 0.1\n[road]\nobstacle = '
                     '"half_round"\nobstacle_height = 0.3\ncontact_length = 0.2\n[run]\nduration = 6.0\nwarmup = 1.0\n'
                     'comfort = false\n')
    out = tmp_path / "lim"
    result = runner.invoke(app, ["limit-speed", str(sweep), "--criterion", "peak-accel=24.5", "--speeds", "0.5", "6",
                                 "--out", str(out)])
    assert result.exit_code == 0, result.output
    limits = pd.read_csv(out / "limits.csv")
    assert limits.status[0] == "found" and limits.rim_contact[0] > 0
    assert "on the rim [%]" in result.output
    report = runner.invoke(app, ["report", str(out)])
    assert report.exit_code == 0, report.output
    text = (out / "_report" / "report.md").read_text()
    assert "rim contact [%]" in text and "(on the rim)" in text
