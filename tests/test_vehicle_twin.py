"""The pitch-plane vehicle's linear twin and its control-variate estimates (docs/model.md §1.6, §5)."""

import math

import numpy as np
import pytest

from hpsweep import Model, Road, Run
from hpsweep.core.filters import comfort_filters, digital_state_space
from hpsweep.core.kernel import N_AP_SECTIONS, N_WK_SECTIONS
from hpsweep.metrics import BY_NAME, metric_of, twin_column
from hpsweep.params import PitchPlane
from hpsweep.physics.road import road_update_coefficients
from hpsweep.stats import GroupSummary
from hpsweep.bodies import body_structure
from hpsweep.twin import rk4_stage_map, sampled_mean_squares, twin_of, vehicle_sampled_mean_squares
from hpsweep.vehicle import run_vehicle


def _read(position, size):
    """Weights on the window ``v_k = (u_{k+1}, u_k, …, u_{k+1-size+1})`` of reading the front road at step ``k`` plus
    ``position`` (linear between samples, the kernel's interpolation)."""
    i0 = math.floor(position)
    w = position - i0
    out = np.zeros(size)
    out[1 - i0] += 1.0 - w
    if w:
        out[1 - (i0 + 1)] += w
    return out


def covariance_by_propagation(vehicle, road, run, stiffness, damping):
    """The twin's expected mean squares over the sampled steps by brute force: the joint state of the twin, its filters
    and a window of road samples ``Z_k = (x_k, s_k, v_k)`` is propagated one step at a time, ``P ← T P Tᵀ + G Gᵀ``,
    from the rest pose over the initial roads, with every output read off ``Z_k`` (an independent construction of
    what :func:`vehicle_sampled_mean_squares` computes in closed form). Only for short runs and short delays."""
    a, b, rows, _ = body_structure(vehicle, stiffness, damping).linear_system("interleaved")
    nx, n_axles = b.shape
    m, n_start, n_mid, n_end = rk4_stage_map(a, b, run.dt)
    delays = vehicle.delays(road.speed) / run.dt
    phi, q = road_update_coefficients(road.sigma, road.f0, run.dt)
    size = int(math.ceil(delays.max())) + 7
    sections = comfort_filters(run.dt, run.shock_cutoff)
    wk = digital_state_space(sections[:N_WK_SECTIONS])
    ap = digital_state_space(sections[N_WK_SECTIONS:N_WK_SECTIONS + N_AP_SECTIONS])
    nw, na = wk[0].shape[0], ap[0].shape[0]
    o = nx + nw + na
    n = o + size
    reads = [np.array([_read(node - d, size) for d in delays]) for node in (0.0, 0.5, 1.0)]
    inputs = n_start @ reads[0] + n_mid @ reads[1] + n_end @ reads[2]
    acc = rows["ba_rms"]
    t = np.zeros((n, n))
    t[:nx, :nx], t[:nx, o:] = m, inputs
    for (fa, fb, _, _), lo, hi in ((wk, nx, nx + nw), (ap, nx + nw, o)):  # each filter is fed a(x_{k+1})
        t[lo:hi, :nx], t[lo:hi, o:], t[lo:hi, lo:hi] = np.outer(fb, acc @ m), np.outer(fb, acc @ inputs), fa
    t[o, o] = phi
    for j in range(1, size):
        t[o + j, o + j - 1] = 1.0
    g = np.zeros(n)
    g[o] = q
    after = np.hstack([m, np.zeros((nx, nw + na)), inputs])  # x_{k+1} as rows of Z_k
    out = {"ba_rms": acc @ after, "pitch_rms": rows["pitch_rms"] @ after}
    for name, (_, _, fc, fd), lo, hi in (("wk_rms", wk, nx, nx + nw), ("absorbed_power", ap, nx + nw, o)):
        r = fd * (acc @ after)
        r[lo:hi] += fc
        out[name] = r
    for i in range(n_axles):
        out[f"sws_rms_a{i + 1}"] = rows[f"sws_rms_a{i + 1}"] @ after
        r = rows[f"zu_a{i + 1}"] @ after
        r[o:] -= _read(1.0 - delays[i], size)
        out[f"dtd_rms_a{i + 1}"] = r
    c = np.array(list(out.values()))
    lag = np.arange(size)
    roads = road.sigma**2 * phi ** np.abs(lag[:, None] - lag[None, :])
    start = np.array([_read(-d, size) for d in delays])
    x = np.asarray(vehicle.axle_positions)
    fit = np.linalg.pinv(np.vstack([np.ones_like(x), x]).T)
    k = np.zeros((n, size))
    k[0], k[2] = fit[0] @ start, fit[1] @ start
    for i in range(n_axles):
        k[4 + 2 * i] = start[i]
    k[o:] = np.eye(size)
    p = k @ roads @ k.T
    total = np.zeros(len(c))
    for step in range(run.n_steps):
        if step >= run.warmup_steps:
            total += np.einsum("ij,jk,ik->i", c, p, c)
        p = t @ p @ t.T + np.outer(g, g)
    return dict(zip(out, total / (run.n_steps - run.warmup_steps)))


@pytest.mark.parametrize("axles,speed,dt,duration,warmup", [
    ((1.6, 0.0, -1.6), 25.0, 2e-3, 4.0, 0.5),  # delays of 64 and 128 steps, a fractional one at each stage
    ((1.6, -1.6), 15.0, 1e-3, 2.0, 0.0),  # no warm-up: the transient from the rest pose is in the mean
    ((1.5, 0.2, -1.7), 11.0, 1e-3, 1.5, 0.3),
])
@pytest.mark.slow
def test_the_vehicle_twins_closed_form_is_the_step_by_step_covariance(axles, speed, dt, duration, warmup):
    vehicle = PitchPlane(axle_positions=axles)
    road = Road(iso_class="D", speed=speed, cutoff_frequency=None, cutoff_wavenumber=0.01)
    run = Run(dt=dt, duration=duration, warmup=warmup)
    k = [m.gas_stiffness for m in vehicle.axles]
    c = [4000.0 + 700.0 * i for i in range(vehicle.n_axles)]
    exact = vehicle_sampled_mean_squares(vehicle, road, run, k, c)
    reference = covariance_by_propagation(vehicle, road, run, k, c)
    assert set(exact) == set(reference)
    for name in reference:
        # Two constructions of one number, both in float64: measured within 1e-13 relative for the body and the struts,
        # 5e-12 for absorbed power and 6e-10 for W_k, whose filters have poles 1e-3 inside the unit circle (the
        # step-by-step sum of thousands of terms rounds): a wrong weight or delay moves them by 1e-3 or more.
        assert exact[name] == pytest.approx(reference[name], rel=1e-10 if name != "wk_rms" else 1e-8), name


def test_a_vehicle_on_one_axle_at_the_cg_has_the_quarter_cars_twin():
    vehicle = PitchPlane(axle_positions=(0.0,), body_mass=3120.0)
    model, road, run = Model(), Road(), Run(duration=30.0, warmup=5.0)
    assert vehicle.axles[0].sprung_mass == pytest.approx(model.sprung_mass)
    k, c = model.gas_stiffness, 4200.0
    car = sampled_mean_squares(model, road, run, k, c)
    body = vehicle_sampled_mean_squares(vehicle, road, run, [k], [c])
    for name, column in (("ba_rms", "ba_rms"), ("sws_rms", "sws_rms_a1"), ("dtd_rms", "dtd_rms_a1"),
                         ("wk_rms", "wk_rms"), ("absorbed_power", "absorbed_power")):
        # The same system by two constructions (measured 1e-13, W_k 3e-10: its nearly undamped filter pole).
        assert body[column] == pytest.approx(car[name], rel=1e-10 if name != "wk_rms" else 1e-8), name
    assert body["pitch_rms"] == 0.0


@pytest.mark.parametrize("vehicle,road,run", [
    (PitchPlane(), Road(), Run(seeds=256, duration=20.0, warmup=5.0)),
    # A short warm-up on a rough road at speed with two axles: the start's transient is in the exact mean.
    (PitchPlane(axle_positions=(1.6, -1.6), axle=(("strut", "physical"),)),
     Road(iso_class="E", speed=20.0, cutoff_frequency=None, cutoff_wavenumber=0.01),
     Run(seeds=256, duration=2.0, warmup=0.1)),
])
def test_the_vehicle_twins_columns_average_to_their_exact_values(vehicle, road, run):
    twin = twin_of(vehicle, road, run)
    out = run_vehicle(vehicle, road, run, 0, run.seeds)
    assert (out["status"] == 0).all()
    for name, exact in twin.mean_squares.items():
        x = out[twin_column(name)]
        se = x.std(ddof=1) / math.sqrt(x.size)
        # 4 standard errors of the twin's own pooled mean square (a false alarm ~6e-5 for each of the ten columns).
        assert abs(x.mean() - exact) < 4 * se, (name, x.mean(), exact, se)
    # The unsuffixed twin columns are the axles' mean, so their exact value is the mean of the axles'.
    for base in ("sws", "dtd"):
        axles = [out[f"twin_{base}_ms_a{i + 1}"] for i in range(vehicle.n_axles)]
        np.testing.assert_allclose(out[f"twin_{base}_ms"], np.mean(axles, axis=0), rtol=1e-15)


def test_the_linear_vehicles_twin_is_the_vehicle():
    # spring = "linear" on every axle: each twin strut has the axle's K_s and C_s, its tyre the model's (which never
    # leaves the ground on this road: checked), so the twin integrates the model's own equations on the same roads.
    vehicle = PitchPlane(axle=(("spring", "linear"), ("linear_damping", 8000.0)))
    out = run_vehicle(vehicle, Road(), Run(duration=10.0, warmup=2.0), 0, 32)
    assert (out["lift_off"] == 0).all()
    pairs = [("ba_rms", "twin_ba_ms"), ("pitch_rms", "twin_pitch_ms"), ("wk_rms", "twin_wk_ms"),
             ("absorbed_power", "twin_ap_ms"), *((f"{b}_rms_a{i}", f"twin_{b}_ms_a{i}") for b in ("sws", "dtd")
                                                  for i in (1, 2, 3))]
    for name, column in pairs:
        model = out[name] ** 2 if metric_of(name).pooling == "rms" else out[name]
        np.testing.assert_allclose(out[column], model, rtol=1e-9, err_msg=name)


def test_vehicle_control_variates_narrow_the_ci_and_agree_with_the_plain_estimate():
    # The paper's strut on class D: the vehicle's twin correlates at 0.95-0.98 with it, so the CV's CI is several times
    # narrower (measured: variance 13-20x smaller at 64 seeds); both estimate the same number, so they differ by less
    # than the two CIs together (each a 95 % interval: a false alarm well under 5 % per metric, the CV's being tight).
    vehicle, road, run = PitchPlane(), Road(), Run(seeds=64, duration=30.0, warmup=5.0)
    out = run_vehicle(vehicle, road, run, 0, run.seeds)
    row = GroupSummary(True, twin_of(vehicle, road, run).mean_squares).add(out).row()
    for name in ("ba_rms", "wk_rms", "absorbed_power", "pitch_rms", "sws_rms", "sws_rms_a1", "dtd_rms_a3"):
        assert row[name + "_ci"] < row[name + "_plain_ci"] / 2, name
        assert abs(row[name] - row[name + "_plain"]) < row[name + "_ci"] + row[name + "_plain_ci"], name
    assert BY_NAME["twin_pitch_ms"].row is None  # vehicle-only column


def test_a_vehicle_grids_summary_is_the_control_variate_one(tmp_path):
    # `hpsweep grid`'s summary of a vehicle sweep: every point's row is the control-variate one on all of its twin's
    # columns (the same bits as GroupSummary over the Parquet rows read at once), and the CLI loads them.
    import pandas as pd

    from hpsweep.metrics import twin_columns
    from hpsweep.report.tables import SUMMARY_COLUMNS
    from hpsweep.sweep import compute_summaries, load_sweep

    path = tmp_path / "truck.toml"
    path.write_text('name = "truck"\n[model]\nvehicle = "pitch_plane"\naxle_positions = [1.6, -1.6]\n'
                    '[run]\nseeds = 32\nduration = 6.0\nwarmup = 1.0\n[grid]\n"road.speed" = [8.0, 16.0]\n')
    sweep = load_sweep(path)
    out = tmp_path / "out"
    columns = [*SUMMARY_COLUMNS, *twin_columns(sweep.n_axles)]  # what `hpsweep grid` loads
    assert {"twin_sws_ms_a1", "twin_dtd_ms_a2", "twin_pitch_ms", "twin_wk_ms"} <= set(columns)
    rows, _, twins = compute_summaries(sweep, out, columns=columns, workers=1)
    every = pd.read_parquet(out)
    for p in sweep.points:
        mine = every[every.point == p.index]
        mu = twin_of(p.model, p.road, p.run).mean_squares
        assert twins[p.index] == mu
        expected = GroupSummary(True, mu).add({c: mine[c].to_numpy() for c in mine.columns if c != "point"}).row()
        row = rows[p.index]
        for name in ("ba_rms", "sws_rms", "dtd_rms"):
            assert row[name] == pytest.approx(expected[name], rel=1e-12), name
            assert row[name + "_ci"] < row[name + "_plain_ci"], name
