"""The integrator and the Monte Carlo engine against closed forms (docs/model.md §1.4-1.5, §3.4)."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import linalg, signal

from hpsweep import Model, Road, Run, simulate, simulate_history
from hpsweep.core import kernel
from hpsweep.engine import batch_frame, pack_point, run_batch
from hpsweep.physics.strut import strut_coefficients
from hpsweep.physics.road import road_psd

METRICS3 = ("ba_rms", "sws_rms", "dtd_rms")


def test_flat_road_stays_at_static_equilibrium():
    # Zero roughness: the road is identically zero and F(0) == 0 exactly, so every state stays exactly 0.
    df = simulate(Model(), Road(iso_class=None, roughness=0.0), Run(seeds=20, duration=2.0, warmup=1.0))
    assert (df.status == "ok").all()
    for c in ("ba_rms", "sws_rms", "dtd_rms", "sws_peak"):
        assert (df[c] == 0.0).all()
    hist, _ = simulate_history(Model(charge_pressure=3e6), Road(iso_class=None, roughness=0.0), Run(duration=2.0, warmup=1.0))
    assert np.abs(hist.drop(columns="valve_scale").to_numpy()).max() == 0.0 and (hist.valve_scale == 1.0).all()


def lyapunov_rms(model: Model, road: Road) -> dict[str, float]:
    """Exact stationary RMS of the linear model, written out independently of hpsweep.physics.linear."""
    ms, mu, kt = model.sprung_mass, model.unsprung_mass, model.tyre_stiffness
    ks, cs = model.effective_linear_stiffness, model.linear_damping
    lam = 2 * math.pi * road.f0
    # X = (z_s, v_s, z_u, v_u, z_r); road: dz = -lam z dt + 2 pi n0 sqrt(G0 v / 2) dW (docs/model.md §1.4).
    a = np.array([
        [0, 1, 0, 0, 0],
        [-ks / ms, -cs / ms, ks / ms, cs / ms, 0],
        [0, 0, 0, 1, 0],
        [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu, kt / mu],
        [0, 0, 0, 0, -lam],
    ])
    b = np.zeros((5, 1))
    b[4, 0] = 2 * math.pi * 0.1 * math.sqrt(road.G0 * road.speed / 2)
    p = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    c = {
        "ba_rms": np.array([-ks, -cs, ks, cs, 0]) / ms,
        "sws_rms": np.array([-1, 0, 1, 0, 0.0]),
        "dtd_rms": np.array([0, 0, 1, 0, -1.0]),
    }
    return {k: math.sqrt(v @ p @ v) for k, v in c.items()}


@pytest.mark.parametrize("road", [Road(), Road(iso_class="C", speed=20.0, cutoff_frequency=None, cutoff_wavenumber=0.01)])
def test_linear_model_matches_lyapunov(road, pooled):
    model = Model(spring="linear", linear_damping=8000.0)
    exact = lyapunov_rms(model, road)
    from hpsweep.physics.linear import stationary_rms

    lib = stationary_rms(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, model.effective_linear_stiffness,
                         8000.0, road.G0, road.speed, road.f0)
    for c in METRICS3:
        assert lib[c] == pytest.approx(exact[c], rel=1e-10)
    df = simulate(model, road, Run(seeds=128, duration=100.0, warmup=20.0))
    for c in METRICS3:
        rms, se = pooled(df[c])
        # 4 standard errors: a false alarm has probability ~6e-5 per metric. The
        # time-discretisation bias at dt = 1 ms (linear road interpolation) was
        # measured at < 0.01 % (0.3 SE at 256 seeds), far inside this.
        assert abs(rms - exact[c]) < 4 * se, (c, rms, exact[c], se)


@pytest.mark.slow
def test_road_variance_and_psd():
    road, run = Road(), Run(duration=200.0, warmup=10.0)
    sigma = road.sigma
    # Variance: z_r at t = 0 and t = 100 s across 400 seeds are independent N(0, sigma²) draws
    # (the exact update keeps the stationary law). SE of a sample variance: sigma² sqrt(2/(n-1)).
    short = Run(duration=100.0, warmup=10.0)
    ends = np.array([[h.z_r.iloc[0], h.z_r.iloc[-1]] for h in
                     (simulate_history(Model(), road, short, seed=s)[0] for s in range(200))]).ravel()
    var = ends.var(ddof=1)
    assert abs(var - sigma**2) < 4 * sigma**2 * math.sqrt(2 / (ends.size - 1))
    # PSD: Welch estimate (Hann, 50 % overlap) averaged over 8 seeds against the one-sided G(f)
    # of docs/model.md §1.4, in 0.5-20 Hz (>> f0, and << the 500 Hz Nyquist frequency where sampling aliases).
    fs, nperseg = 1 / run.dt, 8192
    psds = []
    for s in range(8):
        z = simulate_history(Model(), road, run, seed=s)[0].z_r.to_numpy()
        f, pxx = signal.welch(z, fs=fs, nperseg=nperseg, detrend=False)
        psds.append(pxx)
    pxx = np.mean(psds, axis=0)
    band = (f >= 0.5) & (f <= 20.0)
    ratio = pxx[band] / road_psd(f[band], road.G0, road.speed, road.f0)
    # Welch with Hann at 50 % overlap: relative variance per bin (1 + 2 * 0.167) / n_segments.
    n_segments = 8 * ((z.size - nperseg) // (nperseg // 2) + 1)
    se_bin = math.sqrt((1 + 2 * 0.167) / n_segments)
    # Adjacent Hann bins are correlated; counting half the bins as independent is conservative.
    se_band = se_bin / math.sqrt(band.sum() / 2)
    assert abs(ratio.mean() - 1) < 4 * se_band, (ratio.mean(), se_band)
    assert np.all(np.abs(ratio - 1) < 5 * se_bin)  # no single bin beyond 5 of its SE


def _smooth_trace(dt: float) -> np.ndarray:
    """z_s over 2 s on a smooth two-tone road, gas spring at 3 MPa (the most nonlinear of Table 1)."""
    model = Model(charge_pressure=3e6)
    prm = pack_point(model, Road(), dt)
    # Smooth damper for the order test: |v|^1.75 has an unbounded second
    # derivative at v = 0, which limits any fixed-step method below order 4.
    kernel.PARAMS.pack(prm, strut=strut_coefficients(model)._replace(c_reb=0.0, c_com=0.0, c_lin=6000.0))
    n = round(2.0 / dt)
    t = np.arange(n + 1) * dt
    road = lambda tt: 0.04 * np.sin(2 * np.pi * 1.3 * tt) + 0.02 * np.sin(2 * np.pi * 4.1 * tt + 0.3)
    out = np.empty((n + 1, kernel.N_TRACE))
    # The road is given exactly at the stage times (no interpolation), so only RK4's own error remains.
    assert kernel.trace(np.zeros(4), road(t), road(t[:-1] + dt / 2), prm, dt, out) == kernel.OK
    return out[:, 0]


def test_rk4_is_fourth_order():
    dt_ref = 1e-3 / 16
    ref = _smooth_trace(dt_ref)
    dts = np.array([8e-3, 4e-3, 2e-3, 1e-3])
    errors = np.array([np.max(np.abs(_smooth_trace(dt) - ref[:: round(dt / dt_ref)])) for dt in dts])
    slope = np.polyfit(np.log(dts), np.log(errors), 1)[0]
    # Classical RK4: error ~ dt^4. The reference (dt/16 of the finest) adds < 1e-5 of the finest error.
    assert 3.8 < slope < 4.2, (slope, errors)


def test_metrics_do_not_depend_on_dt(pooled):
    model, road = Model(), Road()
    results = {}
    for dt in (0.5e-3, 1e-3, 2e-3):
        df = simulate(model, road, Run(dt=dt, seeds=96, duration=60.0, warmup=10.0))
        results[dt] = {c: pooled(df[c]) for c in METRICS3}
    for c in METRICS3:
        for dt in (0.5e-3, 2e-3):
            (a, sa), (b, sb) = results[dt][c], results[1e-3][c]
            # Different dt draw different noise sequences: the estimates are independent,
            # so their difference has SE sqrt(sa² + sb²); 4 SE as elsewhere.
            assert abs(a - b) < 4 * math.hypot(sa, sb), (c, dt, a, b)


def test_batching_is_bit_identical():
    run = Run(seeds=37, duration=3.0, warmup=1.0)
    model, road = Model(charge_pressure=5e6), Road(iso_class="E")
    whole = simulate(model, road, run)
    parts = pd.concat([simulate(model, road, run, seeds=range(a, b)) for a, b in ((0, 5), (5, 21), (21, 37))],
                      ignore_index=True)
    pd.testing.assert_frame_equal(whole, parts, check_exact=True)
    # Several points in one batch: each point's rows equal its own single-point run.
    points = [(Model(), road), (model, road), (Model(damping_scale=4.0), Road(iso_class="C"))]
    together = batch_frame(run_batch(points, run, 3, 30), 3)
    for i, (m, r) in enumerate(points):
        alone = simulate(m, r, run, seeds=range(3, 30)).reset_index(drop=True)
        pd.testing.assert_frame_equal(together[together.point == i].drop(columns="point").reset_index(drop=True),
                                      alone, check_exact=True)


def test_trace_agrees_with_batch():
    model, road, run = Model(charge_pressure=5e6), Road(), Run(duration=20.0, warmup=5.0, seeds=3)
    batch = simulate(model, road, run)
    for s in range(3):
        hist, status = simulate_history(model, road, run, seed=s)
        after = hist.iloc[run.warmup_steps + 1:]
        assert status == "ok"
        assert math.sqrt((after.a_s**2).mean()) == pytest.approx(batch.ba_rms[s], rel=1e-9)
        assert math.sqrt((after.x**2).mean()) == pytest.approx(batch.sws_rms[s], rel=1e-9)
        assert math.sqrt(((after.z_u - after.z_r) ** 2).mean()) == pytest.approx(batch.dtd_rms[s], rel=1e-9)
        assert after.x.abs().max() == pytest.approx(batch.sws_peak[s], rel=1e-9)


def test_gas_collapse_is_reported_not_averaged():
    # Class H at 90 km/h on a 3 MPa charge: the strut bottoms out on most trajectories.
    df = simulate(Model(charge_pressure=3e6), Road(iso_class="H", speed=25.0), Run(seeds=24, duration=10.0, warmup=2.0))
    assert (df.status == "bottomed_out").sum() > 0
    ok = df[df.status == "ok"]
    assert ok[list(METRICS3)].notna().all().all()
    assert df[df.status != "ok"][list(METRICS3)].isna().all().all()


def test_a_failed_trajectory_keeps_the_status_its_own_trace_gives():
    # The lane loop lets a failed trajectory run on, unused (no select freezes it): its status must stay the one it
    # failed with, and each trajectory's status in a batch where most fail is the one the scalar trace of that seed
    # alone reaches (another code path: it stops at the failure). Class H at 36 km/h on 1.5 MPa: a mix of both.
    model, road, run = Model(charge_pressure=1.5e6), Road(iso_class="H", speed=10.0), Run(seeds=16, duration=10.0,
                                                                                          warmup=1.0)
    df = simulate(model, road, run)
    assert 0 < (df.status == "bottomed_out").sum() < len(df)
    for s in range(run.seeds):
        assert simulate_history(model, road, run, seed=s)[1] == df.status[s], s


def test_stroke_and_lift_off_fractions():
    # Class E at 45 km/h with the paper's strut: SWS ~ 2x class D, so |x| > 100 mm happens but rarely.
    df = simulate(Model(), Road(iso_class="E"), Run(seeds=16, duration=30.0, warmup=5.0))
    ok = df[df.status == "ok"]
    assert ((ok.stroke_exceedance >= 0) & (ok.stroke_exceedance <= 1)).all()
    assert ((ok.sws_peak > 0.1) == (ok.stroke_exceedance > 0)).all()
    assert ((ok.lift_off >= 0) & (ok.lift_off <= 1)).all()
