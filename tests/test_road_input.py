"""Measured profiles, discrete obstacles and peak_accel (docs/model.md §6); `hpsweep road`."""

import math
import re

import numpy as np
import pandas as pd
import pytest
from scipy import linalg
from typer.testing import CliRunner

from hpsweep import Model, Road, Run, simulate, simulate_history
from hpsweep.cli import app

runner = CliRunner()
N0 = 0.1  # ISO 8608 reference wavenumber [cycles/m]


def ar1_profile(g0: float, cutoff: float, spacing: float, length: float, seed: int):
    """Exact AR(1) sampling of dz = -2 pi n00 z ds + 2 pi n0 sqrt(G0 / 2) dW in distance (written here, not hpsweep's).

    Its one-sided PSD is G0 n0² / (n² + n00²) [m³] (docs/model.md §1.4 with v = 1), i.e. ISO 8608's G0 (n/n0)^-2 for n >> n00.
    """
    rng = np.random.default_rng(seed)
    count = int(round(length / spacing)) + 1
    sigma = math.sqrt(math.pi * g0 * N0**2 / (2 * cutoff))
    phi = math.exp(-2 * math.pi * cutoff * spacing)
    q = sigma * math.sqrt(1 - phi**2)
    from scipy.signal import lfilter

    xi = rng.standard_normal(count)
    xi[0] *= sigma / q  # stationary start
    z = lfilter([q], [1.0, -phi], xi)
    return spacing * np.arange(count), z


def write_csv(path, d, z):
    pd.DataFrame({"distance": d, "elevation": z}).to_csv(path, index=False)
    return path


@pytest.mark.slow
def test_hpsweep_road_recovers_a_known_psd(tmp_path):
    # Class D roughness, n00 = 0.001 cycles/m (far below the fit band, so the PSD is G0 (n/n0)^-2 there within 1 %),
    # 0.02 m spacing (aliasing near the band's top, 2.83 cycles/m, is < 0.5 %), 20 km.
    g0 = 1024e-6
    d, z = ar1_profile(g0, 0.001, 0.02, 20_000.0, seed=3)
    path = write_csv(tmp_path / "course.csv", d, z)
    result = runner.invoke(app, ["road", str(path), "--out", str(tmp_path / "fig")])
    assert result.exit_code == 0, result.output
    out = result.output
    g_fit = float(re.search(r"G_d\(n0\) = ([\d.eE+-]+) m³", out).group(1))
    w_fit = float(re.search(r"waviness w = ([\d.]+)", out).group(1))
    assert re.search(r"^ISO 8608 class: D$", out, re.M)
    assert "length: 20000.00 m" in out and "spacing: 0.02 m" in out
    assert (tmp_path / "fig" / "course_psd.png").exists()
    # Tolerance from the Welch estimate's variance: 200 m Hann segments at 50 % overlap give K = 199 segments,
    # a relative SE per bin of sqrt((1 + 2 * 0.167) / K) = 0.082 (the log-scatter of the bins); adjacent Hann bins are
    # correlated, so half of the ~560 bins in the band count as independent. The regression's standard errors of
    # intercept and slope in log-log follow from that scatter and the spread of log n.
    from hpsweep.physics.profile import fit_iso_8608

    fit = fit_iso_8608(d, z)
    band = (fit.wavenumber >= fit.band[0]) & (fit.wavenumber <= fit.band[1])
    x = np.log(fit.wavenumber[band] / N0)
    scatter = math.sqrt((1 + 2 * 0.167) / 199)
    n_eff = band.sum() / 2
    se_slope = scatter / math.sqrt(n_eff * x.var())
    se_intercept = scatter * math.sqrt(1 / n_eff + x.mean() ** 2 / (n_eff * x.var()))
    assert abs(math.log(g_fit / g0)) < 4 * se_intercept + 0.01, (g_fit, se_intercept)
    assert abs(w_fit - 2.0) < 4 * se_slope + 0.01, (w_fit, se_slope)


def test_hpsweep_road_classifies_a_synthetic_road(tmp_path):
    for letter in ("C", "E"):
        result = runner.invoke(app, ["road", "--iso-class", letter, "--length", "2000", "--out", str(tmp_path)])
        assert result.exit_code == 0 and f"ISO 8608 class: {letter}" in result.output


def test_linear_quarter_car_on_a_long_profile_matches_lyapunov(tmp_path, pooled):
    from test_kernel import lyapunov_rms

    v, n00 = 12.5, 0.01
    d, z = ar1_profile(1024e-6, n00, 0.05, 100_000.0, seed=11)
    path = tmp_path / "long.parquet"
    pd.DataFrame({"distance": d, "elevation": z}).to_parquet(path)
    model = Model(spring="linear", linear_damping=8000.0)
    road = Road(iso_class=None, profile=str(path), speed=v)
    df = simulate(model, road, Run(seeds=16, duration=100.0, warmup=10.0))
    # The same process in time at speed v: f0 = n00 v.
    exact = lyapunov_rms(model, Road(roughness=1024e-6, iso_class=None, speed=v, cutoff_frequency=n00 * v))
    for c in ("ba_rms", "sws_rms", "dtd_rms"):
        rms, se = pooled(df[c])
        # 4 standard errors (16 trajectories of 1250 m on 100 km overlap little, so they are nearly independent),
        # plus the interpolation bias: the 0.05 m samples are joined linearly, which removes the profile's content
        # above 1/(2 ds) = 10 cycles/m (125 Hz at 12.5 m/s, 40 dB above the wheel-hop mode): allowed 1.5 %.
        assert abs(rms - exact[c]) < 4 * se + 0.015 * exact[c], (c, rms, exact[c], se)


def test_profile_offsets_are_common_random_numbers(tmp_path):
    d, z = ar1_profile(4096e-6, 0.01, 0.05, 5_000.0, seed=1)
    path = str(write_csv(tmp_path / "p.csv", d, z))
    run = Run(duration=5.0, warmup=1.0, seeds=4)
    a = simulate_history(Model(), Road(iso_class=None, profile=path), run, seed=2)[0].z_r
    b = simulate_history(Model(damping_scale=3.0), Road(iso_class=None, profile=path), run, seed=2)[0].z_r
    c = simulate_history(Model(), Road(iso_class=None, profile=path), run, seed=3)[0].z_r
    assert np.array_equal(a.to_numpy(), b.to_numpy())  # the same seed starts at the same place at every grid point
    assert not np.allclose(a.to_numpy(), c.to_numpy())
    # ... and the batch kernel places the trajectory where the trace does.
    batch = simulate(Model(), Road(iso_class=None, profile=path), run)
    hist, _ = simulate_history(Model(), Road(iso_class=None, profile=path), run, seed=2)
    after = hist.iloc[run.warmup_steps + 1:]
    assert math.sqrt((after.a_s ** 2).mean()) == pytest.approx(batch.ba_rms[2], rel=1e-9)


# --- obstacles -----------------------------------------------------------------------------------------------


def test_peak_accel_grows_with_obstacle_height():
    peaks = [simulate(Model(strut="physical"), Road(iso_class=None, obstacle="half_round", obstacle_height=h, speed=5.0),
                      Run(seeds=8, duration=6.0, warmup=2.0)) for h in (0.05, 0.10, 0.20)]
    assert all(len(p) == 8 for p in peaks)  # the API keeps its seeds; a sweep file would run one per point
    values = [p.peak_accel.iloc[0] for p in peaks]
    assert all((p.peak_accel == p.peak_accel.iloc[0]).all() for p in peaks)  # deterministic: every seed the same
    assert values[0] < values[1] < values[2], values


def test_peak_accel_vanishes_at_a_crawl():
    # Quasi-static crossing of a cosine bump: the body follows the road, whose acceleration is ~ h (2 pi v / L)² / 2,
    # so the peak falls as v² (the step in road acceleration at the bump's foot overshoots by up to 2x at any speed).
    def peak(v):
        road = Road(iso_class=None, obstacle="cosine_bump", obstacle_height=0.1, obstacle_length=0.5, speed=v,
                    obstacle_position=2.0 * v + 0.1)
        return simulate(Model(strut="physical"), road, Run(seeds=1, duration=round(5.0 + 0.6 / v), warmup=2.0)).peak_accel[0]

    p1, p2, p3 = peak(0.05), peak(0.1), peak(0.2)
    assert p1 < p2 < p3 and p1 < 0.1
    assert 3.2 < p2 / p1 < 4.8 and 3.2 < p3 / p2 < 4.8, (p1, p2, p3)


def test_step_response_of_the_linear_quarter_car_matches_its_closed_form():
    model = Model(spring="linear", linear_damping=8000.0)
    h, v, dt = 0.05, 2.0, 1e-4
    road = Road(iso_class=None, obstacle="step", obstacle_height=h, speed=v, obstacle_position=1.0)
    hist, status = simulate_history(model, road, Run(dt=dt, duration=3.0, warmup=0.1))
    assert status == "ok"
    ms, mu, kt, ks, cs = 3120.0, 615.0, 600e3, model.effective_linear_stiffness, 8000.0
    a = np.array([[0, 1, 0, 0], [-ks / ms, -cs / ms, ks / ms, cs / ms], [0, 0, 0, 1],
                  [ks / mu, cs / mu, -(ks + kt) / mu, -cs / mu]])
    t0 = 1.0 / v
    t = hist.index.to_numpy()
    exact = np.zeros((t.size, 4))
    after = t >= t0
    x_end = np.array([h, 0.0, h, 0.0])  # the new equilibrium, on top of the step
    for i in np.flatnonzero(after):
        exact[i] = x_end + linalg.expm(a * (t[i] - t0)) @ (-x_end)
    # The step is a ramp over one table interval inside one time step: the input's timing is known to about 2 dt,
    # so the states may differ by at most (their largest rate) x 2 dt.
    for col, j in (("z_s", 0), ("z_u", 2)):
        rate = np.abs(np.gradient(exact[:, j], t)).max()
        err = np.abs(hist[col].to_numpy() - exact[:, j]).max()
        assert err < rate * 2 * dt, (col, err, rate * 2 * dt)


def test_contact_length_softens_the_shock():
    point = simulate(Model(strut="physical"), Road(iso_class=None, obstacle="half_round", obstacle_height=0.1, speed=3.0),
                     Run(seeds=1, duration=5.0, warmup=1.0)).peak_accel[0]
    tyre = simulate(Model(strut="physical"), Road(iso_class=None, obstacle="half_round", obstacle_height=0.1, speed=3.0,
                                                 contact_length=0.3), Run(seeds=1, duration=5.0, warmup=1.0)).peak_accel[0]
    assert tyre < point


# --- sweep files ---------------------------------------------------------------------------------------------


def test_an_obstacle_sweep_is_one_trajectory_per_point(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('[road]\nobstacle = "half_round"\nspeed = 5.0\n[run]\nduration = 5.0\nwarmup = 1.0\nseeds = 64\n'
                     '[grid]\n"road.obstacle_height" = [0.05, 0.1]\n')
    result = runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "one trajectory per point" in " ".join(result.stderr.split())
    df = pd.read_parquet(tmp_path / "o")
    assert len(df) == 2 and (df.peak_accel > 0).all()


def test_an_obstacle_on_a_random_road_is_superposed():
    run = Run(seeds=4, duration=6.0, warmup=2.0)
    plain = simulate(Model(), Road(iso_class="D", speed=5.0), run)
    both = simulate(Model(), Road(iso_class="D", speed=5.0, obstacle="half_round", obstacle_height=0.15), run)
    assert (both.peak_accel > plain.peak_accel).all()


@pytest.mark.parametrize("content, words", [
    ("dist,elev\n0,0\n1,0\n", ["lacks column", "distance"]),
    ("distance,elevation\n0,0\n1,0\n1,0.1\n", ["row 3", "does not increase"]),
    ("distance,elevation\n0,0\n1,nan\n2,0\n", ["row 2", "not a finite number"]),
    ("distance,elevation\n0,0\n1,abc\n", ["row 2", "not two numbers"]),
])
def test_bad_profiles_exit_2_and_write_nothing(tmp_path, content, words):
    (tmp_path / "p.csv").write_text(content)
    sweep = tmp_path / "s.toml"
    sweep.write_text('[road]\nprofile = "p.csv"\n[run]\nduration = 2.0\nwarmup = 1.0\n')
    result = runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    assert "p.csv" in result.stderr and "Traceback" not in result.output
    for w in words:
        assert w in result.stderr, (w, result.stderr)
    assert not (tmp_path / "o").exists()
    assert runner.invoke(app, ["road", str(tmp_path / "p.csv")]).exit_code == 2


def test_a_profile_too_short_or_not_a_table_is_bad_input(tmp_path):
    d, z = ar1_profile(1024e-6, 0.01, 0.05, 100.0, seed=0)
    write_csv(tmp_path / "short.csv", d, z)
    (tmp_path / "junk.parquet").write_bytes(b"\x00\x01 not parquet")
    for name, needle in (("short.csv", "the run needs 1500.0 m"), ("junk.parquet", "not a readable profile table")):
        sweep = tmp_path / "s.toml"
        sweep.write_text(f'[road]\nprofile = "{name}"\n[run]\nduration = 120.0\n')
        result = runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o")])
        assert result.exit_code == 2 and needle in " ".join(result.stderr.split()), result.stderr
        assert not (tmp_path / "o").exists()


def test_a_changed_profile_is_not_resumed(tmp_path):
    d, z = ar1_profile(1024e-6, 0.01, 0.05, 2_000.0, seed=0)
    write_csv(tmp_path / "p.csv", d, z)
    sweep = tmp_path / "s.toml"
    sweep.write_text('[road]\nprofile = "p.csv"\n[run]\nduration = 4.0\nwarmup = 1.0\nseeds = 8\n')
    assert runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o"), "--workers", "1"]).exit_code == 0
    write_csv(tmp_path / "p.csv", d, 1.5 * z)
    result = runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o"), "--workers", "1"])
    assert result.exit_code == 2 and "different sweep" in result.stderr


def _knee_profile(g0, knee, w_above, spacing, length, seed):
    """A profile by spectral synthesis (random phases) whose one-sided PSD is ISO 8608's G0 (n/n0)^-2 up to the
    ``knee`` [cycles/m] and falls as n^-w_above beyond it: G_d(n0) = G0 exactly."""
    m = int(round(length / spacing))
    n = np.fft.rfftfreq(m, spacing)
    n_pos = np.maximum(n, n[1])  # the mean (n = 0) is set to zero below
    g = np.where(n <= knee, g0 * (n_pos / N0) ** -2.0, g0 * (knee / N0) ** -2.0 * (n_pos / knee) ** -w_above)
    g[0] = 0.0
    rng = np.random.default_rng(seed)
    # irfft of X_j = m A_j (a + i b), a, b ~ N(0, 1), has variance sum 4 A_j^2: A_j^2 = G_j dn / 4 gives sum G dn.
    amplitude = np.sqrt(g * (n[1] - n[0]) / 4.0) * m
    z = np.fft.irfft(amplitude * (rng.standard_normal(n.size) + 1j * rng.standard_normal(n.size)), m)
    return spacing * np.arange(m), z


def test_the_iso_fit_in_third_octave_bands_recovers_the_roughness_of_a_profile_with_a_knee():
    # True G_d(n0) = 1.02e-3 m³, w = 2 below 0.5 cycles/m and 3.5 above. Fitted in third-octave bands (one weight per
    # band, as ISO 8608 does) the line stays within 2 standard errors of its intercept (from the bands' own scatter
    # about it, which the knee enlarges) of the truth; a fit over the linearly spaced Welch bins, most of them above
    # the knee, misses by far more than that (shown too, so that the test tells the two apart).
    from hpsweep.physics.profile import fit_iso_8608

    d, z = _knee_profile(1.02e-3, 0.5, 3.5, 0.02, 20_000.0, seed=1)
    fit = fit_iso_8608(d, z)
    x, y = np.log(fit.band_centres / N0), np.log(fit.band_psd)
    design = np.column_stack([np.ones_like(x), x])
    coef, residual, *_ = np.linalg.lstsq(design, y, rcond=None)
    se_intercept = math.sqrt(residual[0] / (x.size - 2) * np.linalg.inv(design.T @ design)[0, 0])
    assert abs(math.log(fit.roughness / 1.02e-3)) < 2 * se_intercept
    band = (fit.wavenumber >= fit.band[0]) & (fit.wavenumber <= fit.band[1])
    slope, intercept = np.polyfit(np.log(fit.wavenumber[band] / N0), np.log(fit.psd[band]), 1)
    assert abs(intercept - math.log(1.02e-3)) > 2 * se_intercept
    # Without a knee the band fit is unbiased: G_d(n0) within 5 %, w within 0.05 (20 km of profile).
    d, z = _knee_profile(1.02e-3, 100.0, 2.0, 0.02, 20_000.0, seed=2)
    plain = fit_iso_8608(d, z)
    assert plain.roughness == pytest.approx(1.02e-3, rel=0.05) and plain.waviness == pytest.approx(2.0, abs=0.05)


def test_the_two_line_fit_recovers_a_road_whose_waviness_changes_at_n0(tmp_path):
    """The physics review's case: w = 2.5 below n0 and 1.5 above, true G_d(n0) = 1.024e-3 m³ (the D/E boundary's
    class D). One straight line through the bands misfits it (the review measured +83 %; here +88 %); ISO
    8608's two lines meeting at n0 recover G_d(n0) and w2 within 3 standard errors (from the bands' scatter about the
    two lines), w1 within 0.15, and `hpsweep road` prints the two-line class D."""
    from hpsweep.physics.profile import fit_iso_8608

    m, spacing, g0 = 1_000_000, 0.02, 1.024e-3
    n = np.fft.rfftfreq(m, spacing)
    n_pos = np.maximum(n, n[1])
    g = np.where(n_pos < N0, g0 * (n_pos / N0) ** -2.5, g0 * (n_pos / N0) ** -1.5)
    g[0] = 0.0
    rng = np.random.default_rng(4)
    z = np.fft.irfft(np.sqrt(g * (n[1] - n[0]) / 4.0) * m * (rng.standard_normal(n.size) + 1j * rng.standard_normal(n.size)), m)
    d = spacing * np.arange(m)
    fit = fit_iso_8608(d, z)
    assert fit.roughness > 1.4 * g0  # 1.92e-3 here: the top of class D, at the D/E boundary
    u, y = np.log(fit.band_centres / N0), np.log(fit.band_psd)
    design = np.column_stack([np.ones_like(u), np.minimum(u, 0), np.maximum(u, 0)])
    coef, residual, *_ = np.linalg.lstsq(design, y, rcond=None)
    se = np.sqrt(residual[0] / (u.size - 3) * np.diag(np.linalg.inv(design.T @ design)))  # intercept, w1, w2
    assert abs(math.log(fit.two_slope_roughness / g0)) < 3 * se[0] + 0.02, (fit.two_slope_roughness, se)
    # The long-wave bands (0.011-0.1 cycles/m) hold 1-3 Welch bins each (0.005 cycles/m apart) and lean the slope
    # there steeper: w1 came out 2.52-2.63 over seeds 0-4 (mean 2.58), beyond its scatter's 3 SE (0.09): 0.15 allowed.
    assert abs(fit.waviness_low - 2.5) < 0.15, (fit.waviness_low, se)
    assert abs(fit.waviness_high - 1.5) < 3 * se[2] + 0.02, (fit.waviness_high, se)
    assert fit.two_slope_class == "D"
    path = write_csv(tmp_path / "knee.csv", d, z)
    result = runner.invoke(app, ["road", str(path), "--out", str(tmp_path / "fig")])
    assert result.exit_code == 0, result.output
    assert re.search(r"two-line fit .* class D$", result.output, re.M), result.output


# --- enveloping (docs/model.md §6) ---------------------------------------------------------------------------------


def _table_value(table, s):
    """The kernel's lookup of a ``(values, s0, 1/ds)`` table at ``s`` [m]: linear, end values held."""
    values, s0, inv_ds = table
    return np.interp(s, s0 + np.arange(values.size) / inv_ds, values)


def test_enveloping_near_an_obstacles_foot_is_the_full_window_average():
    # A 0.3 m half-round under a 0.3 m contact length: the enveloped road at every distance from L before the
    # obstacle to L after it is the mean of the true elevation over the whole window (numerical quadrature of the
    # half-circle, independent of hpsweep's tables); the table's sampling costs ~1e-5 m at the vertical tangents.
    # Before: the window was cut at the table's ends, 36.3 mm instead of 28.2 mm 50 mm before the foot.
    from scipy.integrate import quad

    from hpsweep.road_input import obstacle_start, road_tables

    r, length = 0.3, 0.3
    road, run = Road(iso_class=None, obstacle="half_round", obstacle_height=r, contact_length=length, speed=5.0), Run()
    table = road_tables(road, run)[1]
    start = obstacle_start(road, run)

    def height(s):
        u = s - start
        return math.sqrt(max(r * r - (u - r) ** 2, 0.0)) if 0.0 <= u <= 2 * r else 0.0

    for s in np.linspace(start - length, start + 2 * r + length, 61):
        a, b = s - length / 2, s + length / 2
        exact = quad(height, a, b, points=[p for p in (start, start + r, start + 2 * r) if a < p < b], limit=200)[0] / length
        assert abs(_table_value(table, s) - exact) < 5e-5, (s - start, _table_value(table, s), exact)
    assert abs(_table_value(table, start - 0.05) - quad(height, start - 0.2, start + 0.1)[0] / length) < 5e-5


def test_a_profiles_enveloped_table_keeps_whole_windows_at_its_ends():
    # A ramp z = s: the mean of a linear profile over a centred window is its centre value, so every sample of the
    # table is the ramp itself, the first and last included (a window cut at an end would pull them inwards); the
    # table starts where the first whole window is centred, and a trajectory's wheel starts there.
    from hpsweep.physics.profile import enveloped, envelope_margin

    spacing, length = 0.05, 0.3
    z = 0.01 * np.arange(2001) * spacing
    m = envelope_margin(spacing, length)
    out = enveloped(z, spacing, length)
    assert m == 3 and out.size == z.size - 2 * m
    np.testing.assert_allclose(out, z[m:-m], rtol=0, atol=1e-12)  # the cumulative integral rounds
    hub = enveloped(z, spacing, tyre_radius=0.55)  # a rigid wheel on a 1 % slope: the hub path is the slope too,
    m = envelope_margin(spacing, tyre_radius=0.55)  # lifted by R (1/cos - 1) = 5e-5 R, sampled to within
    np.testing.assert_allclose(hub, z[m:-m] + 0.55 * (1 / math.cos(math.atan(0.01)) - 1), rtol=0, atol=3e-5)


@pytest.mark.parametrize("r,radius", [(0.3, 0.55), (0.1, 0.55), (0.2, 0.3)])
def test_the_hub_path_over_a_half_round_is_its_closed_form(r, radius):
    # A rigid wheel of radius R over a half-round of radius r: its hub follows the circle of radius R + r about the
    # obstacle's centre where that is above R, so the road it feels peaks at r and is raised over 2 sqrt(r² + 2 R r)
    # (1.30 m for r = 0.3, R = 0.55 where a 0.2 m moving average gives 0.80 m); sampled at 1 mm.
    from hpsweep.physics.profile import enveloped, envelope_margin, obstacle_elevation

    ds = 1e-3
    s = np.arange(-2.0, 2.0 + 2 * r, ds)
    z = obstacle_elevation(s, "half_round", r, 0.0)
    out = enveloped(z, ds, tyre_radius=radius)
    centre = s[envelope_margin(ds, tyre_radius=radius):][: out.size]
    exact = np.maximum(np.sqrt(np.maximum((radius + r) ** 2 - (centre - r) ** 2, 0.0)) - radius, 0.0)
    assert abs(out.max() - r) < 1e-6
    np.testing.assert_allclose(out, exact, rtol=0, atol=2e-4)  # the circle's sampled top misses by <= ds²/(8R)-ish
    raised = (out > 1e-9).sum() * ds
    assert raised == pytest.approx(2 * math.sqrt(r * r + 2 * radius * r), abs=4 * ds)


def test_tyre_radius_and_contact_length_together_are_refused(tmp_path):
    sweep = tmp_path / "s.toml"
    sweep.write_text('[model]\nstrut = "physical"\ntyre_radius = 0.55\n[road]\nobstacle = "half_round"\n'
                     'contact_length = 0.2\n[run]\nduration = 3.0\nwarmup = 1.0\n')
    result = runner.invoke(app, ["grid", str(sweep), "--out", str(tmp_path / "o")])
    message = " ".join(result.stderr.split())
    assert result.exit_code == 2 and "road.contact_length = 0.2" in message and "model.tyre_radius" in message, message
    assert not (tmp_path / "o").exists()



def test_hpsweep_road_fits_each_track_of_a_two_track_profile(tmp_path):
    """A ``distance,left,right`` profile: one fit and one figure per track, the right track four times rougher in
    G_d(n0) than the left (amplitude x2), as the two fits say."""
    d, z = ar1_profile(1024e-6, 0.001, 0.05, 4_000.0, seed=7)
    path = tmp_path / "two.csv"
    path.write_text("distance,left,right\n" + "".join(f"{a!r},{b!r},{2 * b!r}\n" for a, b in zip(d.tolist(), z.tolist())))
    result = runner.invoke(app, ["road", str(path), "--out", str(tmp_path / "fig")])
    assert result.exit_code == 0, result.output
    g = [float(v) for v in re.findall(r"^G_d\(n0\) = ([\d.eE+-]+) m³", result.output, re.M)]
    assert len(g) == 2 and g[1] / g[0] == pytest.approx(4.0, rel=1e-9)
    assert "left track" in result.output and "right track" in result.output
    assert (tmp_path / "fig" / "two_left_psd.png").exists() and (tmp_path / "fig" / "two_right_psd.png").exists()
