"""The user's language: quantities with units in sweep files, plausibility warnings, messages that name the cause,
one name per metric, one output layout, the notebook API."""

import math
import time

import numpy as np
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from hpsweep.cli import app
from hpsweep.sweep import load_sweep, make_sweep, run_sweep, sweep_from_dict

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[1]

SI = """name = "u"
[model]
charge_pressure = 5.0e6
bump_stop_travel = 0.15
[road]
speed = 12.5
[run]
duration = 4.0
warmup = 1.0
seeds = 16
[grid]
"model.damping_scale" = [1.0, 2.0]
"road.cutoff_wavenumber" = [0.01]
"""
WITH_UNITS = """name = "u"
[model]
charge_pressure = "5 MPa"
bump_stop_travel = "150 mm"
[road]
speed = "45 km/h"
[run]
duration = "4 s"
warmup = "1000 ms"
seeds = 16
[grid]
"model.damping_scale" = [1, 2]
"road.cutoff_wavenumber" = ["0.01 cycles/m"]
"""


def write(tmp_path, text, name="u.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_quantities_with_units_are_the_same_sweep_as_si_numbers(tmp_path):
    # Converted values are rounded to 15 significant digits: "150 mm" is exactly 0.15, "45 km/h" exactly 12.5, so
    # the sweep (and its hash, and so its results folder) is the one written in SI.
    si, units = load_sweep(write(tmp_path, SI, "si.toml")), load_sweep(write(tmp_path, WITH_UNITS))
    assert units.hash == si.hash
    assert [p.model for p in units.points] == [p.model for p in si.points]
    assert units.points[0].road.speed == 12.5 and units.points[0].model.bump_stop_travel == 0.15
    assert units.points[0].run.warmup == 1.0


@pytest.mark.parametrize("key, value, words", [
    ("charge_pressure", '"7 kg"', ["model.charge_pressure", "kg", "a mass", "a pressure", "Pa"]),
    ("bump_stop_travel", '"150 s"', ["model.bump_stop_travel", "a time", "a length"]),
    ("charge_pressure", '"7 blorps"', ["model.charge_pressure", "neither a number nor"]),
    # a misspelt unit gets the key's unit it most likely means (case, spaces and slashes aside)
    ("charge_pressure", '"7 Mpa"', ["model.charge_pressure", 'did you mean "7 MPa"?']),
    ("bump_stop_travel", '"150 MM"', ["model.bump_stop_travel", 'did you mean "150 mm"?']),
    ("tyre_stiffness", '"600 kn/m"', ["model.tyre_stiffness", 'did you mean "600 kN/m"?']),
])
def test_a_unit_of_the_wrong_dimension_is_bad_input_naming_the_key(tmp_path, exits_2, key, value, words):
    text = WITH_UNITS.replace('charge_pressure = "5 MPa"', "").replace('bump_stop_travel = "150 mm"', "")
    path = write(tmp_path, text.replace("[model]\n", f"[model]\n{key} = {value}\n"))
    exits_2(path, words)


def test_units_in_grid_values_and_their_dimension_checked_there(tmp_path, exits_2):
    path = write(tmp_path, SI.replace('"model.damping_scale" = [1.0, 2.0]', '"road.speed" = ["30 km/h", "50 km/h"]')
                 .replace("speed = 12.5\n", ""))
    assert [p.road.speed for p in load_sweep(path).points] == [float(f"{30 / 3.6:.15g}"), float(f"{50 / 3.6:.15g}")]
    bad = write(tmp_path, SI.replace('"model.damping_scale" = [1.0, 2.0]', '"road.speed" = ["30 km"]')
                .replace("speed = 12.5\n", ""), "bad.toml")
    exits_2(bad, ["grid.road.speed[0]", "a length", "a speed"])


def test_a_bare_number_far_outside_its_range_gets_a_warning_naming_the_unit_meant(tmp_path):
    sweep = load_sweep(write(tmp_path, SI.replace("speed = 12.5", "speed = 45")))
    assert any('road.speed = 45 m/s (162 km/h)' in w and 'did you mean "45 km/h"' in w for w in sweep.warnings)
    assert not load_sweep(write(tmp_path, SI, "fine.toml")).warnings


def test_the_dt_guard_names_the_parameter_that_made_the_mode_stiff(tmp_path, exits_2):
    # 7 Pa instead of 7 MPa: a gas column of a few micrometres, a mode at 2.5 kHz. The message names the cause and
    # the unit the user probably meant, not only run.dt.
    path = write(tmp_path, SI.replace("charge_pressure = 5.0e6", "charge_pressure = 7.0"))
    message = exits_2(path, ["run.dt", "too coarse", "model.charge_pressure = 7.0 makes it stiff", 'did you mean "7 MPa"'])
    assert "the largest accepted dt would be 0.01" in message


def test_iso_classes_in_any_case(tmp_path):
    lower = load_sweep(write(tmp_path, SI.replace("[road]\n", '[road]\niso_class = "e"\n')))
    upper = load_sweep(write(tmp_path, SI.replace("[road]\n", '[road]\niso_class = "E"\n'), "upper.toml"))
    assert lower.hash == upper.hash and lower.points[0].road.iso_class == "E"
    from hpsweep import Road

    assert Road(iso_class="e") == Road(iso_class="E")


def test_a_sweep_from_a_dict_or_keywords_is_the_sweep_of_the_same_file(tmp_path):
    import tomllib

    path = write(tmp_path, WITH_UNITS)
    from_file = load_sweep(path)
    from_dict = sweep_from_dict(tomllib.loads(WITH_UNITS))
    from_keywords = make_sweep("u", model={"charge_pressure": "5 MPa", "bump_stop_travel": "150 mm"},
                               road={"speed": "45 km/h"}, run={"duration": "4 s", "warmup": "1000 ms", "seeds": 16},
                               grid={"model.damping_scale": [1, 2], "road.cutoff_wavenumber": ["0.01 cycles/m"]})
    assert from_file.hash == from_dict.hash == from_keywords.hash
    assert from_keywords.points == from_file.points


def test_read_results_carries_the_units_into_the_frame(tmp_path):
    from hpsweep import read_results

    sweep = load_sweep(write(tmp_path, SI))
    run_sweep(sweep, tmp_path / "o", workers=1)
    frame = read_results(tmp_path / "o")
    assert frame.attrs["units"]["ba_rms"] == "m/s^2" and frame.attrs["units"]["sws_rms"] == "m"
    assert frame.attrs["sweep_hash"] == sweep.hash


def test_criteria_by_their_column_name_or_short_name_with_units():
    from hpsweep.limit import Criterion, CriterionError
    from hpsweep.metrics import CRITERIA

    assert Criterion.parse("absorbed_power=6") == Criterion.parse("absorbed-power=6") == Criterion("absorbed-power", 6.0)
    assert Criterion.parse("sws-peak=100 mm") == Criterion("sws-peak", 0.1)
    assert Criterion.parse("tyre_load_rms=0.3").name == "tyre-load"
    with pytest.raises(CriterionError, match="an acceleration"):
        Criterion.parse("peak_accel=2 m")
    # --help lists every criterion of the registry
    from hpsweep.cli import CRITERION_HELP

    assert all(f"{name}=" in CRITERION_HELP for name in CRITERIA)


def test_hpsweep_writes_nothing_it_later_warns_about(tmp_path, monkeypatch):
    # `simulate` writes into results/<name>/_trajectories; the next `grid` there neither warns about it nor, with
    # --force, refuses the folder.
    monkeypatch.chdir(tmp_path)
    path = write(tmp_path, SI)
    sim = runner.invoke(app, ["simulate", str(path), "--duration", "2", "--warmup", "1"])
    assert sim.exit_code == 0, sim.output
    assert (tmp_path / "results" / "u" / "_trajectories").is_dir()
    for args in ([], ["--force"]):
        result = runner.invoke(app, ["grid", str(path), "--workers", "1", *args])
        assert result.exit_code == 0, result.output
        assert "ignoring" not in result.stderr and "warning" not in result.stderr
    assert len(pd.read_parquet(tmp_path / "results" / "u")) == 32


def test_report_renders_a_limit_speed_folder_and_prints_its_path(tmp_path):
    path = write(tmp_path, SI.replace("duration = 4.0", "duration = 3.0").replace("seeds = 16", "seeds = 16")
                 .replace('"model.damping_scale" = [1.0, 2.0]\n', ""))
    out = tmp_path / "lim"
    result = runner.invoke(app, ["limit-speed", str(path), "--criterion", "ba_rms=1.5", "--speeds", "2", "30",
                                 "--tolerance", "1", "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0, result.output
    report = runner.invoke(app, ["report", str(out)])
    assert report.exit_code == 0, report.output
    assert str(out / "_report" / "report.md") in report.stdout and "# " not in report.stdout
    text = (out / "_report" / "report.md").read_text()
    assert "limit [km/h]" in text and "ba-rms = 1.5" in text and "limit_speed.png" in text
    printed = runner.invoke(app, ["report", str(out), "--print"])
    assert "limit [km/h]" in printed.stdout


def test_a_finished_run_into_a_pipe_prints_its_rate_and_time(tmp_path):
    path = write(tmp_path, SI)
    run = subprocess.run([sys.executable, "-m", "hpsweep", "grid", str(path), "--out", str(tmp_path / "o"),
                          "--workers", "1"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    bar = next(line for line in run.stderr.splitlines() if "trajectories" in line)
    assert "32/32" in bar and "- traj/s" not in bar and "traj/s" in bar


@pytest.mark.parametrize("script", ["table1.py", "limit_speed.py", "vehicle.py"])
def test_the_examples_run(tmp_path, script):
    # Each example at a small size (16 seeds x 6 s): it runs end to end and prints its table.
    env = {**__import__("os").environ, "EXAMPLE_SEEDS": "16", "EXAMPLE_DURATION": "6"}
    run = subprocess.run([sys.executable, str(ROOT / "examples" / script), str(tmp_path / "out")], capture_output=True,
                         text=True, timeout=600, env=env, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    expected = {"table1.py": "charge_pressure", "limit_speed.py": "strut:", "vehicle.py": "driver's seat"}[script]
    assert expected in run.stdout


def test_the_example_sweep_file_with_units_runs(tmp_path):
    result = runner.invoke(app, ["grid", str(ROOT / "examples" / "units.toml"), "--out", str(tmp_path / "o"),
                                 "--seeds", "8", "--duration", "3", "--warmup", "1", "--workers", "1"])
    assert result.exit_code == 0, result.output
    rows = pd.read_parquet(tmp_path / "o")
    assert sorted(set(rows.speed.round(6))) == [round(30 / 3.6, 6), round(50 / 3.6, 6)]
    assert sorted(set(rows.charge_pressure)) == [5e6, 7e6]


def test_grid_says_when_it_is_compiling(tmp_path):
    # A first run on a CPU (here: an empty numba cache folder) compiles for tens of seconds; the user is told.
    import os
    import signal

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    proc = subprocess.Popen([sys.executable, "-m", "hpsweep", "grid", str(write(tmp_path, SI)), "--out",
                             str(tmp_path / "o"), "--workers", "1"], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL,
                            text=True, env=env, start_new_session=True)
    try:
        line = proc.stderr.readline()
        while line and "compiling" not in line:
            line = proc.stderr.readline()
        assert "compiling the kernels for this CPU" in line
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()


def test_simulate_takes_the_vehicle_and_returns_the_quarter_cars_kind_of_table():
    from hpsweep import Model, PitchPlane, Road, Run, simulate
    from hpsweep.vehicle import run_vehicle

    run = Run(seeds=16, duration=2.0, warmup=1.0)
    car, truck = simulate(Model(), Road(), run), simulate(PitchPlane(), Road(), run)
    # The seat's columns, in order, the linear twin's included (docs/model.md §1.6; the vehicle's unsuffixed SWS and
    # DTD are the worst axle's, its unsuffixed twin columns the axles' mean).
    assert list(car.columns) == [c for c in truck.columns if c in car.columns]
    assert {"pitch_rms", "sws_rms_a1", "dtd_rms_a3"} <= set(truck.columns) and len(truck) == 16
    assert str(truck.status.dtype) == str(car.status.dtype) == "category" and (truck.status == "ok").all()
    arrays = run_vehicle(PitchPlane(), Road(), run, 0, 16)  # the low-level driver: the same numbers
    np.testing.assert_array_equal(truck["ba_rms"].to_numpy(), arrays["ba_rms"])
    assert truck.attrs["units"]["ba_rms"] == "m/s^2"


def test_a_summary_longer_than_a_screen_goes_to_a_file(tmp_path):
    grid = ", ".join(f"{1.0 + 0.02 * i:.2f}" for i in range(50))
    path = write(tmp_path, SI.replace('"model.damping_scale" = [1.0, 2.0]', f'"model.damping_scale" = [{grid}]')
                 .replace("seeds = 16", "seeds = 4").replace("duration = 4.0", "duration = 1.5").replace("warmup = 1.0", "warmup = 0.5"))
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "10 more grid points" in result.stdout and "summary.csv" in result.stdout
    table = pd.read_csv(tmp_path / "o" / "_report" / "summary.csv")
    assert len(table) == 50 and {"point", "damping_scale", "ba_rms", "ba_rms_ci"} <= set(table.columns)
    assert sum(1 for line in result.stdout.splitlines() if line.startswith("│")) == 40


@pytest.mark.parametrize("text, unit, si", [
    ("0.01 rad/m", "cycles/m", 0.01 / (2 * math.pi)),  # ISO 8608's angular wavenumber
    ("60 rpm", "Hz", 1.0), ("1 rad/s", "Hz", 1 / (2 * math.pi)), ("360 deg/s", "Hz", 1.0),
    ("0.1 cycles/m", "cycles/m", 0.1), ("0.5 1/m", "cycles/m", 0.5), ("2 Hz", "Hz", 2.0),
    ("4000 N*(s/m)^1.75", "N (s/m)^1.75", 4000.0), ("45km/h", "m/s", 12.5), ("-5 mm", "m", -0.005),
])
def test_angles_on_a_key_counted_in_cycles_are_a_part_of_a_turn(text, unit, si):
    # pint's radian is dimensionless: on 0fe447d "0.01 rad/m" on a cycles/m key read as 0.01 cycles/m (2 pi off),
    # "60 rpm" on a Hz key as 6.28 Hz.
    from hpsweep.units import to_si

    assert to_si(text, unit) == pytest.approx(si, rel=1e-14)


@pytest.mark.parametrize("text, words", [
    ("4,5 km/h", ["','", "decimal comma"]), ("7 MPa; 3", ["';'", "one value per key"]),
    ("12.5 m/s 2", ["'2'", "one number, then its unit"]), ("9**9**9 Pa", ["power"]), ("10**10**10 Pa", ["power"]),
    ("2**10000 Pa", ["power"]), ("1/0 m", ["'0'"]), ("0/0 Pa", ["'0'"]), ("(-1)**0.5 Pa", ["start with the number"]),
    ("1e999 Pa", ["not a finite value"]), ("1 m**2**3", ["power"]),
])
def test_a_quantity_is_one_number_and_a_unit_refused_before_pint_evaluates_it(text, words):
    # On 0fe447d "4,5 km/h" ran as 45 km/h, "7 MPa; 3" as 21 MPa, "12.5 m/s 2" as 25 m/s (pint multiplies), the power
    # towers hung, and "1/0 m", "2**10000 Pa", "(-1)**0.5 Pa" ended in a traceback naming no key.
    from hpsweep.units import UnitError, to_si

    unit = "Pa" if "Pa" in text else "m/s" if "km" in text else "m"
    started = time.perf_counter()
    with pytest.raises(UnitError) as e:
        to_si(text, unit)
    assert time.perf_counter() - started < 5.0  # bounded: no power tower is evaluated
    assert all(w in str(e.value) for w in words), str(e.value)


def test_a_bad_quantity_in_a_sweep_file_exits_2_naming_the_key(tmp_path, exits_2):
    path = write(tmp_path, WITH_UNITS.replace('speed = "45 km/h"', 'speed = "4,5 km/h"'))
    exits_2(path, ["road.speed", "decimal comma"])


@pytest.mark.parametrize("keys, named", [
    ('control = "skyhook"\nscale_max = 1e6\n', ["model.scale_max", "valve's largest scale", "unstable"]),
    ('control = "active"\ncontrol_gain = 1e300\n', ["model.control_gain", "active force", "unstable"]),
    ("rebound_scale = 1e4\n", ["model.rebound_scale", "strut damping", "largest accepted dt"]),
])
def test_the_dt_guard_covers_the_damping_and_the_controller(tmp_path, exits_2, keys, named):
    # On 0fe447d scale_max = 1e6 or an active control_gain = 1e300 ran, blew up numerically and labelled 12 of 16
    # trajectories bottomed_out: the guard looked at the stiff modes only.
    text = SI.replace("[model]\n", "[model]\n" + keys)
    exits_2(write(tmp_path, text), named)


def test_the_python_api_says_when_it_is_compiling(tmp_path):
    # The CLI said so; a first simulate() in a notebook compiled for tens of seconds in silence.
    import os

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache")}
    code = ("from hpsweep import Model, Road, Run, simulate\n"
            "simulate(Model(), Road(), Run(seeds=16, duration=0.2, warmup=0.1, comfort=False))\n")
    proc = subprocess.Popen([sys.executable, "-c", code], stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True,
                            env=env, start_new_session=True)
    try:
        line = proc.stderr.readline()
        while line and "compiling" not in line:
            line = proc.stderr.readline()
        assert line.startswith("hpsweep: compiling the kernels for this CPU"), line
    finally:
        os.killpg(proc.pid, __import__("signal").SIGKILL)
        proc.wait()


def test_the_python_api_takes_the_sweep_files_unit_strings():
    # On 0fe447d Model(charge_pressure="7 MPa") failed with a false message ("must lie in (0, p0) ...").
    from hpsweep import Model, PitchPlane, Road, Run
    from hpsweep.params import ParameterError

    assert Model(charge_pressure="7 MPa", bump_stop_travel="150 mm") == Model(charge_pressure=7e6, bump_stop_travel=0.15)
    assert Road(speed="45 km/h", cutoff_wavenumber="0.01 cycles/m", cutoff_frequency=None).speed == 12.5
    assert Run(duration="2 s", warmup="500 ms", dt="1 ms") == Run(duration=2.0, warmup=0.5, dt=1e-3)
    assert PitchPlane(body_mass="9.36 t", axle={"charge_pressure": "6 MPa"}).axles[0].charge_pressure == 6e6
    with pytest.raises(ParameterError, match=r"model.charge_pressure = '7 kg': kg is a mass .* a pressure"):
        Model(charge_pressure="7 kg")
    with pytest.raises(ParameterError, match=r"road.speed = '4,5 km/h': .*decimal comma"):
        Road(speed="4,5 km/h")


def test_the_python_api_gives_the_clis_warnings():
    # On 0fe447d Road(speed=45) and Model(control_gain=3e4) on a passive strut passed silently in Python, where the
    # CLI warns about the speed (162 km/h) and refuses the controller key; the API warns about both (a Model may be
    # a passive point of a sweep that also has controlled ones, so it warns rather than refuses).
    import warnings

    from hpsweep import Model, Road
    from hpsweep.errors import ParameterWarning

    with pytest.warns(ParameterWarning, match=r'road.speed = 45 m/s \(162 km/h\).*did you mean "45 km/h"'):
        Road(speed=45)
    with pytest.warns(ParameterWarning, match=r"model.control_gain = 30000.0 is only used by a controlled strut"):
        Model(control_gain=3e4)
    with pytest.warns(ParameterWarning, match=r'model.charge_pressure = 7 Pa .*did you mean "7 MPa"'):
        Model(charge_pressure=7)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the plausible and the meant: silent
        Road(speed="45 km/h"), Road(speed=12.5), Model(control="skyhook", control_gain=3e4), Model(charge_pressure=7e6)


def test_summarize_gives_the_clis_control_variate_estimates_without_extra_arguments(tmp_path):
    # On 0fe447d summarize(results, ...) gave the plain 1.6166 ± 0.0127 where the CLI showed the control-variate
    # 1.614 ± 0.003: the twins= argument was needed and documented nowhere.
    from hpsweep import Model, Road, Run, make_sweep, read_results, run_sweep, simulate, summarize
    from hpsweep.stats import summarize as summarize_rows
    from hpsweep.twin import point_twins, twin_of

    sweep = make_sweep("cv", run={"seeds": 16, "duration": 2.0, "warmup": 0.5},
                       grid={"model.charge_pressure": ["5 MPa", "7 MPa"]})
    rows = run_sweep(sweep, tmp_path / "cv", workers=1)
    expected = summarize_rows(rows, ["point"], twins=point_twins(sweep.points))  # what the CLI's summary computes
    plain = summarize_rows(rows, ["point"])
    for frame in (rows, read_results(tmp_path / "cv")):
        got = summarize(frame, ["point", "charge_pressure"])
        np.testing.assert_array_equal(got["ba_rms"], expected["ba_rms"])
        np.testing.assert_array_equal(got["ba_rms_plain"], plain["ba_rms"])
        assert (got["ba_rms_ci"] < plain["ba_rms_ci"] / 2).all()  # the twin removes most of the noise here
    np.testing.assert_array_equal(summarize(rows, ["point"], twins=False)["ba_rms"], plain["ba_rms"])
    model, road, run = Model(), Road(), Run(seeds=16, duration=2.0, warmup=0.5)
    one = simulate(model, road, run)
    np.testing.assert_array_equal(summarize(one, [])["ba_rms"],
                                  summarize_rows(one.assign(point=0), ["point"],
                                                 twins={0: twin_of(model, road, run).mean_squares})["ba_rms"])
