"""Sweep files, the results store and `hpsweep grid` (docs/model.md §3)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from typer.testing import CliRunner

from hpsweep.cli import app
from hpsweep.sweep import load_sweep, run_sweep
from sample_sweeps import SMALL

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def write(tmp_path, text, name="sweep.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


BAD_INPUTS = [
    # (sweep text, words the message must contain)
    ("[model\nsprung_mass = 1", ["line 1", "TOML"]),
    ("[modle]\n", ["modle", "did you mean 'model'"]),
    ("[model]\nsprung_mas = 3000.0\n", ["model.sprung_mas", "did you mean 'sprung_mass'"]),
    ("[model]\nsprung_mass = \"heavy\"\n", ["model.sprung_mass", "number"]),
    ("[model]\nsprung_mass = -3.0\n", ["model.sprung_mass", "> 0"]),
    ("[model]\npiston_area = 0.0\n", ["model.piston_area", "> 0"]),
    ("[model]\ntyre_stiffness = 0\n", ["model.tyre_stiffness", "> 0"]),
    ("[run]\ndt = 0.0007\n", ["run.duration", "whole number of steps"]),
    ("[run]\nwarmup = 130.0\n", ["run.warmup", "shorter than run.duration"]),
    ("[model]\ncharge_pressure = 9.5e6\n", ["model.charge_pressure", "9.2", "MPa"]),
    ("[model]\ncharge_pressure = 0.0\n", ["model.charge_pressure", "(0, p0)"]),
    ("[road]\niso_class = \"Z\"\n", ["road.iso_class", "'Z'", "A, B, C"]),
    ("[road]\niso_class = \"D\"\nroughness = 1e-3\n", ["road.roughness", "not both"]),
    ("[road]\ncutoff_frequency = 0.1\ncutoff_wavenumber = 0.01\n", ["cutoff", "exactly one"]),
    ("[grid]\n\"model.charge_pressure\" = []\n", ["grid.model.charge_pressure", "non-empty list"]),
    ("[grid]\n\"model.charge_pressure\" = 7e6\n", ["grid.model.charge_pressure", "list"]),
    ("[grid]\n\"model.charge_presure\" = [7e6]\n", ["model.charge_presure", "did you mean 'model.charge_pressure'"]),
    ("[grid]\n\"model.charge_pressure\" = [7e6, 12e6]\n", ["grid.model.charge_pressure", "12000000.0", "p0"]),
    ("[grid]\n\"road.iso_class\" = [\"D\", \"Q\"]\n", ["grid.road.iso_class", "'Q'"]),
    ("[run]\nseeds = 0\n", ["run.seeds", "from 1"]),
    ("[run]\nseeds = 2.5\n", ["run.seeds", "integer"]),
    ("[grid]\n\"run.seeds\" = [1, 2]\n", ["run.seeds", "cannot be swept"]),
    ("[run]\nprecision = \"float16\"\n", ["run.precision", "'float16'", "'float32'"]),
    ("[grid]\n\"run.precision\" = [\"float32\"]\n", ["run.precision", "cannot be swept"]),
    ("[model]\nvehicle = \"pitch_plane\"\n[run]\nprecision = \"float32\"\n", ["run.precision", "pitch-plane", "float64 only"]),
    ("[model]\nspring = \"linear\"\n", ["model.linear_damping", "required"]),
    ("colour = \"red\"\n", ["colour", "unknown"]),
]


@pytest.mark.parametrize("text,words", BAD_INPUTS, ids=[w[0] for _, w in BAD_INPUTS])
def test_bad_input_exits_2_with_one_clear_message(tmp_path, text, words, exits_2):
    exits_2(write(tmp_path, text), words)


def test_missing_file_and_bad_overrides(tmp_path):
    result = runner.invoke(app, ["grid", str(tmp_path / "nope.toml")])
    assert result.exit_code == 2 and "no such sweep file" in result.stderr
    path = write(tmp_path, SMALL)
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--seeds", "0"])
    assert result.exit_code == 2 and "run.seeds" in result.stderr
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--dt", "0.0003"])
    assert result.exit_code == 2 and "whole number of steps" in result.stderr
    assert not (tmp_path / "o").exists()


def test_set_changes_one_key_with_units_and_fixes_a_swept_one(tmp_path):
    """``--set SECTION.KEY=VALUE``: a value with units, a bare word, a TOML number; a swept key becomes that one value
    (its grid axis goes); the sweep is the file's with those keys written in it (the same hash)."""
    path = write(tmp_path, 'name = "s"\n[run]\nseeds = 2\nduration = 3.0\nwarmup = 1.0\n[grid]\n'
                           '"road.speed" = ["30 km/h", "60 km/h"]\n"model.charge_pressure" = ["5 MPa", "7 MPa"]\n')
    sweep = load_sweep(path, settings=["road.speed=50 km/h", "model.gas_law=thermal", "run.seeds=3"])
    assert len(sweep.points) == 2 and sweep.swept_columns == ["charge_pressure"] and sweep.seeds == 3
    assert sweep.points[0].road.speed == pytest.approx(50 / 3.6) and sweep.points[0].model.gas_law == "thermal"
    same = write(tmp_path, 'name = "s"\n[model]\ngas_law = "thermal"\n[road]\nspeed = "50 km/h"\n[run]\nseeds = 3\nduration = 3.0\n'
                           'warmup = 1.0\n[grid]\n"model.charge_pressure" = ["5 MPa", "7 MPa"]\n', "same.toml")
    assert load_sweep(same).hash == sweep.hash
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o"), "--set", "road.speed='45 km/h'",
                                 "--set", "model.charge_pressure=7e6"])
    assert result.exit_code == 0, result.output
    frame = pd.read_parquet(tmp_path / "o")  # one point (no axis left): the file's run at 45 km/h and 7 MPa
    from hpsweep import Model, Road, Run, simulate

    alone = simulate(Model(charge_pressure=7e6), Road(speed=45 / 3.6), Run(seeds=2, duration=3.0, warmup=1.0))
    np.testing.assert_array_equal(frame.sort_values("seed").ba_rms.to_numpy(), alone.ba_rms.to_numpy())


@pytest.mark.parametrize("setting, words", [("road.speed", ["SECTION.KEY=VALUE"]), ("wheel.x=1", ["'wheel'", "allowed"]),
                                            ("model.charge_presure=5e6", ["model.charge_presure", "did you mean"]),
                                            ("road.speed=50 kmh", ["road.speed", "kmh"])])
def test_a_bad_set_exits_2_naming_it(tmp_path, setting, words):
    path = write(tmp_path, SMALL)
    for command in (["grid", str(path), "--out", str(tmp_path / "o")], ["limit-speed", str(path), "--criterion",
                                                                        "ba-rms=1", "--out", str(tmp_path / "o")]):
        result = runner.invoke(app, [*command, "--set", setting])
        assert result.exit_code == 2, result.output
        assert all(w in result.stderr for w in words), result.stderr
    assert not (tmp_path / "o").exists()


def test_real_entry_point_has_no_traceback(tmp_path):
    path = write(tmp_path, "[model]\nsprung_mass = -1.0\n")
    proc = subprocess.run([sys.executable, "-m", "hpsweep", "grid", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, cwd=tmp_path)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr + proc.stdout
    assert "model.sprung_mass" in proc.stderr
    helped = subprocess.run([sys.executable, "-m", "hpsweep", "grid", "--help"], capture_output=True, text=True)
    assert helped.returncode == 0
    for option in ("--out", "--seeds", "--duration", "--dt", "--workers", "--executor", "--scheduler", "--force"):
        assert option in helped.stdout


def test_parquet_round_trip(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    run_sweep(sweep, tmp_path / "out", workers=1)
    df = pd.read_parquet(tmp_path / "out")
    assert len(df) == 4 * 40
    assert list(df.columns) == ["point", "charge_pressure", "iso_class", "seed", "ba_rms", "sws_rms", "dtd_rms",
                                "sws_peak", "stroke_exceedance", "lift_off", "stop_contact", "top_out", "tyre_load_rms",
                                "rim_contact", "peak_accel",
                                "wk_rms", "vdv", "crest_factor",
                                "absorbed_power", "valve_scale_mean", "damper_power", "actuator_power",
                                "actuator_force_rms", "twin_ba_ms", "twin_sws_ms", "twin_dtd_ms", "twin_wk_ms", "twin_ap_ms",
                                "status"]
    assert df.point.dtype == np.int64 and df.seed.dtype == np.int64
    assert df.charge_pressure.dtype == np.float64 and df.ba_rms.dtype == np.float64
    assert set(df.iso_class) == {"C", "E"} and set(df.status) == {"ok"}
    assert not df.duplicated(["point", "seed"]).any()
    assert sorted(df.groupby("point").size()) == [40] * 4
    schema = pq.read_schema(next((tmp_path / "out").glob("part-*.parquet")))
    assert schema.field("ba_rms").metadata[b"unit"] == b"m/s^2"
    assert schema.field("charge_pressure").metadata[b"unit"] == b"Pa"
    meta = json.loads(schema.metadata[b"hpsweep"])
    assert meta["sweep_hash"] == sweep.hash and meta["units"]["sws_rms"] == "m"
    assert "numba" in meta["versions"] and "[grid]" in meta["sweep_toml"]
    manifest = json.loads((tmp_path / "out" / "_manifest.json").read_text())
    assert manifest["sweep_hash"] == sweep.hash


def test_one_and_two_workers_are_bit_identical(tmp_path):
    sweep = load_sweep(write(tmp_path, SMALL))
    a = run_sweep(sweep, tmp_path / "w1", workers=1)
    b = run_sweep(sweep, tmp_path / "w2", workers=2)
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def test_resume_and_refusal(tmp_path):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert runner.invoke(app, ["grid", str(path), "--out", str(out), "--workers", "1"]).exit_code == 0
    seen = {}
    run_sweep(load_sweep(path), out, workers=1, on_start=lambda total, done: seen.update(total=total, done=done))
    assert seen["done"] == seen["total"] == 160  # nothing recomputed
    other = write(tmp_path, SMALL.replace("seeds = 40", "seeds = 8"), "other.toml")
    result = runner.invoke(app, ["grid", str(other), "--out", str(out)])
    assert result.exit_code == 2 and "different sweep" in result.stderr and "--force" in result.stderr
    assert len(pd.read_parquet(out)) == 160  # untouched
    result = runner.invoke(app, ["grid", str(other), "--out", str(out), "--force", "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert len(pd.read_parquet(out)) == 32
    before = {p.name: p.stat().st_mtime_ns for p in out.glob("part-*.parquet")}
    time.sleep(0.01)
    assert runner.invoke(app, ["grid", str(other), "--out", str(out), "--force", "--workers", "1"]).exit_code == 0
    after = {p.name: p.stat().st_mtime_ns for p in out.glob("part-*.parquet")}
    assert before.keys() == after.keys() and all(after[k] > before[k] for k in before)  # recomputed


@pytest.mark.slow
def test_sigkill_then_resume_gives_the_uninterrupted_rows(tmp_path):
    text = SMALL.replace("duration = 2.0", "duration = 12.0").replace("seeds = 40", "seeds = 256")
    path = write(tmp_path, text)  # 4 points x 256 seeds: 8 chunks of 4 x 32
    killed = tmp_path / "killed"
    cmd = [sys.executable, "-m", "hpsweep", "grid", str(path), "--out", str(killed), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and len(list(killed.glob("part-*.parquet"))) < 2:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_parts = len(list(killed.glob("part-*.parquet")))
    assert 2 <= n_parts < 8, n_parts  # killed in the middle
    subprocess.run(cmd, check=True, capture_output=True)
    assert not list(killed.glob(".*.tmp"))
    resumed = pd.read_parquet(killed).sort_values(["point", "seed"]).reset_index(drop=True)
    fresh = run_sweep(load_sweep(path), tmp_path / "fresh", workers=2)
    assert not resumed.duplicated(["point", "seed"]).any()
    pd.testing.assert_frame_equal(resumed, fresh, check_exact=True)


def test_shipped_sweeps_are_the_papers_tables():
    p = load_sweep(ROOT / "sweeps" / "pressure.toml")
    d = load_sweep(ROOT / "sweeps" / "damping.toml")
    assert p.grid == {"model.charge_pressure": [7e6, 5e6, 3e6]}
    assert d.grid == {"model.damping_scale": [1.0, 2.0, 4.0, 6.0]}
    for s in (p, d):
        run = s.points[0].run
        assert (run.seeds, run.duration, run.warmup, run.dt) == (256, 120.0, 20.0, 1e-3)
        assert s.points[0].road.iso_class == "D" and s.points[0].road.speed == 12.5


def test_every_command_line_in_the_readme_names_a_real_command_options_and_files():
    # Issue 42: the README promised `hpsweep road tracks/course.csv` (no tracks/) and a sweep that did not exist.
    # Every `hpsweep ...` line of its code blocks must name a command of the CLI, only that command's options, and
    # files that are in the repository.
    import re
    import shlex

    import typer.main

    root = Path(__file__).resolve().parents[1]
    text = (root / "README.md").read_text()
    commands = typer.main.get_command(app).commands
    lines = [line for block in re.findall(r"```bash\n(.*?)```", text, re.S) for line in block.splitlines()]
    lines = [line.split("#")[0].strip() for line in lines if re.search(r"(^|\s)hpsweep ", line)]
    assert len(lines) >= 10, lines
    for line in lines:
        words = shlex.split(line[line.index("hpsweep "):])
        name = words[1]
        assert name in commands, line
        options = {o for p in commands[name].params for o in (*p.opts, *p.secondary_opts)}
        for word in words[2:]:
            if word.startswith("--"):
                assert word.split("=")[0] in options, (line, word)
            elif re.fullmatch(r"[\w./-]+\.(toml|csv|parquet)", word):
                assert (root / word).is_file(), (line, word)
