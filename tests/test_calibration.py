"""``hpsweep calibrate`` (SPEC §10): synthetic recovery and the coverage of its intervals, unidentified and collinear
parameters, determinism across workers and a resume, bad input.

The linear quarter car is the test bed: its control-variate pooled metrics are its exact stationary RMS (the twin
is the model), so the misfit is a deterministic function of the parameters, and targets made from the Lyapunov
solution (:func:`hpsweep.physics.linear.stationary_rms`, continuous time) plus Gaussian measurement noise of the
stated sigma make a calibration whose 95 % intervals must cover the true parameters 95 % of the time."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from hpsweep import Model, Road
from hpsweep.calibration import CalibrationError, calibration_from_dict, load_calibration, run_calibration
from hpsweep.cli import app
from hpsweep.physics.linear import stationary_rms

runner = CliRunner()
SPEEDS = (30 / 3.6, 60 / 3.6)
TRUE = {"model.linear_stiffness": 150e3, "model.linear_damping": 9000.0}


def _exact(speed, k=TRUE["model.linear_stiffness"], c=TRUE["model.linear_damping"]):
    m, r = Model(), Road(iso_class="D", speed=speed)
    return stationary_rms(m.sprung_mass, m.unsprung_mass, m.tyre_stiffness, k, c, r.G0, r.speed, r.f0)


def _calibration(targets, space=None, extra_model=None, seeds=8, sigma="2 %"):
    """A calibration of the linear car's stiffness and damping to ``targets[i][metric]`` at the two speeds."""
    space = space or {"model.linear_stiffness": {"low": 60e3, "high": 400e3, "log": True},
                      "model.linear_damping": {"low": 3000.0, "high": 30000.0, "log": True}}
    return calibration_from_dict({
        "name": "synthetic", "model": {"spring": "linear", **(extra_model or {})}, "road": {"iso_class": "D"},
        "run": {"seeds": seeds, "duration": 6.0, "warmup": 2.0},
        "calibrate": {"seed": 5, "case": [{"road.speed": s, **t} for s, t in zip(SPEEDS, targets)],
                      "uncertainty": {m: sigma for m in ("ba_rms", "sws_rms", "dtd_rms")}, "space": space,
                      "predict": [{"road.speed": 45 / 3.6, "ba_rms": _exact(45 / 3.6)["ba_rms"]}]}})


def test_noise_free_targets_are_recovered_and_predicted(tmp_path):
    """Targets from the Lyapunov solution itself: the fit returns the true parameters to 5e-3, with χ² near 0, and
    predicts 45 km/h within 0.1 %. (The model is the sampled system: its road is the discrete AR(1) process, whose
    metrics differ from continuous time by up to 4e-4 (DTD, measured); that moves the damping by 0.3 %, a tenth of
    its standard error.)"""
    result = run_calibration(_calibration([_exact(s) for s in SPEEDS]), out=tmp_path, workers=1, landscape=False)
    fit = result.fit.set_index("parameter")
    for key, value in TRUE.items():
        assert fit.loc[key, "estimate"] == pytest.approx(value, rel=5e-3)
        assert fit.loc[key, "identified"] and fit.loc[key, "ci_low"] < value < fit.loc[key, "ci_high"]
    assert result.summary["chi2_dof"] < 1e-3
    assert abs(result.predictions.error.iloc[0] / result.predictions.measured.iloc[0]) < 1e-3


@pytest.mark.slow
def test_the_intervals_cover_the_true_parameters_95_percent_of_the_time(tmp_path):
    """40 calibrations, each on targets with independent 2 % Gaussian noise (the stated sigma): each parameter's 95 %
    interval covers its true value in 36-40 of 40 (measured: 38 and 39; below 34 has probability 0.9 % for a true 95 %
    interval, so the check fails a linearised interval that is too narrow, e.g. one without the measurement
    sigma)."""
    rng = np.random.default_rng(11)
    covered = {k: 0 for k in TRUE}
    repeats = 40
    for i in range(repeats):
        targets = [{m: v * (1 + 0.02 * rng.standard_normal()) for m, v in _exact(s).items()} for s in SPEEDS]
        fit = run_calibration(_calibration(targets), out=tmp_path / f"r{i}", workers=1,
                              landscape=False).fit.set_index("parameter")
        for key, value in TRUE.items():
            covered[key] += bool(fit.loc[key, "ci_low"] <= value <= fit.loc[key, "ci_high"])
    print("coverage of 40:", covered)
    assert all(c >= 34 for c in covered.values()), covered


def test_a_parameter_the_targets_cannot_see_is_unidentified(tmp_path):
    """``model.stroke_limit`` changes only stroke_exceedance: with BA, SWS and DTD targets it is reported not
    identified, with no interval, and the others are still fitted."""
    space = {"model.linear_stiffness": {"low": 60e3, "high": 400e3, "log": True},
             "model.linear_damping": {"low": 3000.0, "high": 30000.0, "log": True},
             "model.stroke_limit": [0.05, 0.2]}
    fit = run_calibration(_calibration([_exact(s) for s in SPEEDS], space), out=tmp_path, workers=1,
                          landscape=False).fit
    fit = fit.set_index("parameter")
    assert not fit.loc["model.stroke_limit", "identified"] and math.isnan(fit.loc["model.stroke_limit", "ci_low"])
    assert fit.loc["model.linear_stiffness", "identified"]
    assert fit.loc["model.linear_stiffness", "estimate"] == pytest.approx(150e3, rel=5e-3)


def test_two_collinear_parameters_are_reported_so(tmp_path):
    """The paper's strut: ``c_compression`` and ``compression_scale`` enter only as their product (docs/model.md
    §1.2), so in log coordinates their Jacobian columns are proportional: both collinear, neither identified."""
    data = {"name": "collinear", "road": {"iso_class": "D"}, "run": {"seeds": 8, "duration": 6.0, "warmup": 2.0},
            "calibrate": {"seed": 1, "case": [{"model.charge_pressure": p, "ba_rms": b, "sws_rms": s}
                                              for p, b, s in ((7e6, 1.6, 0.037), (3e6, 3.3, 0.038))],
                          "uncertainty": {"ba_rms": "2 %", "sws_rms": "2 %"},
                          "space": {"model.c_compression": {"low": 1000.0, "high": 8000.0, "log": True},
                                    "model.compression_scale": {"low": 0.5, "high": 4.0, "log": True}}}}
    fit = run_calibration(calibration_from_dict(data), out=tmp_path, workers=1, landscape=False).fit
    assert fit.collinear.all() and not fit.identified.any()


def test_a_folder_with_files_hpsweep_did_not_write_is_refused(tmp_path):
    """A user's fit.parquet in --out (no calibration's manifest beside it) is neither overwritten nor deleted."""
    (tmp_path / "fit.parquet").write_text("mine")
    with pytest.raises(CalibrationError, match="did not write"):
        run_calibration(_calibration([_exact(s) for s in SPEEDS]), out=tmp_path, workers=1)
    assert (tmp_path / "fit.parquet").read_text() == "mine"


def test_the_same_calibration_is_bit_identical_on_1_and_2_workers_and_after_an_interruption(tmp_path):
    targets = [{m: v * 1.03 for m, v in _exact(s).items()} for s in SPEEDS]
    one = run_calibration(_calibration(targets, seeds=32), out=tmp_path / "one", workers=1)
    two = run_calibration(_calibration(targets, seeds=32), out=tmp_path / "two", workers=2)
    pd.testing.assert_frame_equal(one.fit, two.fit)
    pd.testing.assert_frame_equal(one.cases, two.cases)
    seen = []
    again = run_calibration(_calibration(targets, seeds=32), out=tmp_path / "one", workers=1,
                            on_batch=lambda done, computed: seen.append(computed))
    assert seen and not any(seen)  # every batch kept: nothing recomputed
    pd.testing.assert_frame_equal(one.fit, again.fit)

    class Stop(Exception):
        pass

    def interrupt(done, computed):  # as a Ctrl-C would, after the third batch is kept
        calls.append(done)
        if len(calls) == 3:
            raise Stop

    calls = []
    with pytest.raises(Stop):
        run_calibration(_calibration(targets, seeds=32), out=tmp_path / "cut", workers=2, on_batch=interrupt)
    resumed = run_calibration(_calibration(targets, seeds=32), out=tmp_path / "cut", workers=1)
    pd.testing.assert_frame_equal(one.fit, resumed.fit)
    pd.testing.assert_frame_equal(one.predictions, resumed.predictions)


def test_the_calibrate_command_writes_its_tables_and_report(tmp_path):
    path = tmp_path / "cal.toml"
    cases = "".join(f'[[calibrate.case]]\n"road.speed" = "{v} km/h"\nba_rms = {_exact(v / 3.6)["ba_rms"]!r}\n'
                    f'sws_rms = "{_exact(v / 3.6)["sws_rms"] * 1e3!r} mm"\n' for v in (30, 60))
    path.write_text('name = "cal"\n[model]\nspring = "linear"\n[road]\niso_class = "D"\n[run]\nseeds = 8\n'
                    'duration = 6.0\nwarmup = 2.0\n[calibrate]\nseed = 2\n' + cases +
                    '[calibrate.uncertainty]\nba_rms = "2 %"\nsws_rms = "0.5 mm"\n[calibrate.space]\n'
                    '"model.linear_stiffness" = {low = "60 kN/m", high = "400 kN/m", log = true}\n'
                    '"model.linear_damping" = [3000.0, 30000.0]\n')
    result = runner.invoke(app, ["calibrate", str(path), "--out", str(tmp_path / "out"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    fit = pd.read_parquet(tmp_path / "out" / "fit.parquet")
    assert list(fit.columns[:7]) == ["parameter", "estimate", "se", "ci_low", "ci_high", "at_bound", "identified"]
    assert fit.estimate.iloc[0] == pytest.approx(150e3, rel=2e-3)
    cases_ = pd.read_parquet(tmp_path / "out" / "cases.parquet")
    assert {"case", "metric", "measured", "fitted", "residual"} <= set(cases_.columns) and len(cases_) == 4
    assert (tmp_path / "out" / "_report" / "measured_fitted.png").stat().st_size > 0
    land = pd.read_parquet(tmp_path / "out" / "landscape.parquet")  # 7 x 7 nodes, least near the fit
    assert len(land) == 49 and land.chi2.min() >= 0.99 * pd.read_json(tmp_path / "out" / "_calibration.json",
                                                                        typ="series")["chi2"] - 1e-12
    assert (tmp_path / "out" / "_report" / "chi2_landscape.png").stat().st_size > 0
    assert "model.linear_stiffness" in result.stdout and "95 % CI" in result.stdout
    report = runner.invoke(app, ["report", str(tmp_path / "out")])
    assert report.exit_code == 0 and "report.md" in report.stdout


BASE = ('[model]\nspring = "linear"\n[road]\niso_class = "D"\n[run]\nseeds = 4\nduration = 4.0\nwarmup = 1.0\n'
        '[calibrate]\n[[calibrate.case]]\n"road.speed" = 10.0\nba_rms = 1.0\n[calibrate.uncertainty]\nba_rms = "2 %"\n'
        '[calibrate.space]\n"model.linear_damping" = [3000.0, 30000.0]\n')


@pytest.mark.parametrize("change, words", [
    (('"road.speed" = 10.0', '"road.sped" = 10.0'), ["calibrate.case[0]", "road.sped"]),
    (("ba_rms = 1.0\n[calibrate.uncertainty]", "ba_rmz = 1.0\n[calibrate.uncertainty]"), ["ba_rmz", "no such metric"]),
    (("ba_rms = 1.0\n[calibrate.uncertainty]", 'sws_rms = "3 kg"\n[calibrate.uncertainty]'),
     ["calibrate.case[0].sws_rms", "a mass"]),
    (('spring = "linear"', 'spring = "linear"\nlinear_damping = 5000.0'), ["model.linear_damping", "one place only"]),
    (('ba_rms = "2 %"', 'dtd_rms = "2 %"'), ["calibrate.uncertainty.ba_rms", "required"]),
    (("[calibrate]\n", "[calibrate]\nsead = 1\n"), ["calibrate.sead", "unknown"]),
    (("[run]", '[grid]\n"road.speed" = [5.0, 10.0]\n[run]'), ["[grid]", "not allowed"]),
])
def test_bad_calibration_files_exit_2_naming_the_key(tmp_path, change, words):
    path = tmp_path / "bad.toml"
    path.write_text(BASE.replace(*change))
    with pytest.raises(CalibrationError):
        load_calibration(path)
    result = runner.invoke(app, ["calibrate", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    message = " ".join(result.stderr.split())
    assert "Traceback" not in result.output and all(w in message for w in words), message
    assert not (tmp_path / "out").exists()
