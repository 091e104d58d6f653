"""``run.precision = "float32"``: the quarter car integrated in float32 with float64 accumulators (issue 13).

Both precisions draw the same normals (float64, rounded to float32 in the float32 path), so every
comparison below is paired: the difference is the float32 arithmetic alone, not Monte Carlo noise.
"""

import math

import numpy as np
import pytest

from hpsweep import Model, Road, Run, simulate
from hpsweep.params import ParameterError, PitchPlane
from hpsweep.sweep import load_sweep

RMS_COLUMNS = ("ba_rms", "sws_rms", "dtd_rms")


def both(model, road, run, seeds=None):
    return (simulate(model, road, run, seeds), simulate(model, road, run.replace(precision="float32"), seeds))


def pooled(frame, column):
    return math.sqrt(float((frame[column] ** 2).mean()))


@pytest.mark.parametrize("sweep", ["pressure", "damping"])
def test_tables_1_and_2_pooled_metrics_stay_within_a_tenth_of_a_percent(sweep):
    # Every point of the paper's Tables 1-2 (same model, road and seeds; 64 seeds x 40 s instead of 256 x 120 s).
    # The bound is 1e-3. The rounding of float32 (eps 6e-8) enters every step, but the suspension is
    # damped, so step errors do not accumulate: a random walk over all 40 000 steps would still stay below
    # sqrt(4e4) * 6e-8 = 1.2e-5 relative. Measured: a few 1e-7. 1e-4 leaves room and would catch a float32
    # bug (a coefficient rounded to the wrong constant moves these by > 1e-3).
    spec = load_sweep(f"sweeps/{sweep}.toml", seeds=64, duration=40.0, warmup=10.0)
    for point in spec.points:
        r64, r32 = both(point.model, point.road, point.run)
        assert (r32.status == "ok").all() and (r64.status == "ok").all()
        for column in RMS_COLUMNS:
            relative = pooled(r32, column) / pooled(r64, column) - 1
            assert abs(relative) < 1e-4, (point.values, column, relative)


@pytest.mark.parametrize("model,road", [
    (Model(strut="physical"), Road(iso_class="E")),  # stops, top-out and lift-off engaged
    (Model(strut="physical"), Road(iso_class=None, obstacle="half_round", obstacle_height=0.15, speed=5.0)),
], ids=["physical-E", "obstacle"])
def test_every_metric_of_a_harsh_run_agrees_with_float64(model, road):
    # Peaks and the comfort metrics (W_k, VDV, absorbed power; filtered in float64 from float32 accelerations)
    # follow float64 to float32 accuracy per trajectory. Threshold counts (samples over the stroke, on a stop, in
    # top-out, airborne) may flip a sample where a float32 state sits within rounding of the threshold: each
    # count may move by a couple of samples out of the sampled steps.
    run = Run(seeds=24, duration=12.0, warmup=2.0)
    r64, r32 = both(model, road, run)
    assert (r64.status == r32.status).all()
    ok = r64.status == "ok"
    counts = ("stroke_exceedance", "lift_off", "stop_contact", "top_out")  # fractions of the sampled steps
    steps = run.n_steps - run.warmup_steps
    assert r32[[c for c in r32.columns if c.startswith("twin_")]].notna().all().all()  # the twin runs in float32 too
    for column in r64.columns.drop(["seed", "status"]):
        a, b = r64.loc[ok, column].to_numpy(), r32.loc[ok, column].to_numpy()
        assert np.isnan(a).tolist() == np.isnan(b).tolist(), column
        a, b = a[~np.isnan(a)], b[~np.isnan(b)]
        if column in counts:
            assert np.all(np.abs(a - b) <= 3.0 / steps), column
        else:
            assert np.allclose(b, a, rtol=1e-4, atol=1e-12), (column, np.max(np.abs(b / a - 1)))


def test_float32_results_do_not_depend_on_how_seeds_are_grouped():
    # The float32 lane loop runs two 16-lane groups side by side (an odd last group with itself): a trajectory's
    # result must not depend on its neighbour group, its position, or the chunking.
    run = Run(seeds=48, duration=3.0, warmup=1.0, precision="float32")
    model, road = Model(strut="physical"), Road(iso_class="E")
    whole = simulate(model, road, run).set_index("seed")
    shifted = simulate(model, road, run, seeds=range(16, 48)).set_index("seed")  # other pairs, no odd group
    odd = simulate(model, road, run, seeds=range(5, 22)).set_index("seed")  # two groups, partial
    for part in (shifted, odd):
        np.testing.assert_array_equal(part.drop(columns="status").to_numpy(),
                                      whole.loc[part.index].drop(columns="status").to_numpy())


def test_float32_and_float64_differ_and_each_is_reproducible():
    # The float32 path really runs in float32 (results differ from float64 in low digits), and is bit-stable.
    run = Run(seeds=16, duration=2.0, warmup=0.5, precision="float32")
    a, b = simulate(Model(), Road(), run), simulate(Model(), Road(), run)
    np.testing.assert_array_equal(a.ba_rms.to_numpy(), b.ba_rms.to_numpy())
    c = simulate(Model(), Road(), run.replace(precision="float64"))
    assert not np.array_equal(a.ba_rms.to_numpy(), c.ba_rms.to_numpy())
    assert np.allclose(a.ba_rms, c.ba_rms, rtol=1e-4)


def test_a_collapsing_strut_fails_the_same_way_in_float32():
    # Class H at 90 km/h on a 3 MPa charge (tests/test_kernel.py): most struts bottom out; the status says so.
    run = Run(seeds=24, duration=10.0, warmup=2.0)
    r64, r32 = both(Model(charge_pressure=3e6), Road(iso_class="H", speed=25.0), run)
    assert (r64.status == "bottomed_out").any()
    assert (r64.status == r32.status).all()
    assert r32.loc[r32.status != "ok", "ba_rms"].isna().all()


def test_precision_is_validated_and_the_vehicle_refuses_float32():
    with pytest.raises(ParameterError, match="run.precision"):
        Run(precision="float16")
    from hpsweep.vehicle import run_vehicle

    with pytest.raises(ParameterError, match="float64 only"):
        run_vehicle(PitchPlane(), Road(), Run(seeds=16, duration=1.0, warmup=0.5, precision="float32"), 0, 16)


def test_the_store_records_the_precision_and_refuses_to_mix_them(tmp_path):
    import json

    import pyarrow.parquet as pq
    from typer.testing import CliRunner

    from hpsweep.cli import app

    text = 'name = "p"\n[run]\nduration = 2.0\nwarmup = 1.0\nseeds = 16\n'
    f64, f32 = tmp_path / "f64.toml", tmp_path / "f32.toml"
    f64.write_text(text)
    f32.write_text(text + 'precision = "float32"\n')
    out, runner = tmp_path / "out", CliRunner()
    result = runner.invoke(app, ["grid", str(f32), "--out", str(out), "--workers", "1"])
    assert result.exit_code == 0 and "float32" in result.stdout  # the summary's title says so
    assert json.loads((out / "_manifest.json").read_text())["precision"] == "float32"
    assert runner.invoke(app, ["report", str(out)]).exit_code == 0
    assert "Integrated in **float32**" in (out / "_report" / "report.md").read_text()
    part = next(p for p in out.rglob("*.parquet"))
    assert json.loads(pq.read_schema(part).metadata[b"hpsweep"])["precision"] == "float32"
    result = runner.invoke(app, ["grid", str(f64), "--out", str(out), "--workers", "1"])  # float64 into float32 results
    assert result.exit_code == 2 and "different sweep" in result.stderr
