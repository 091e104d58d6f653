"""The linear twin and the control-variate estimates (docs/model.md §1.6)."""

import math

import numpy as np
import pytest

from hpsweep import Model, Road, Run, simulate
from hpsweep.core import kernel
from hpsweep.core.filters import comfort_filters, digital_response, digital_state_space
from hpsweep.metrics import BY_NAME, TWIN_CONTROLS
from hpsweep.physics.comfort import absorbed_power_sections, wk_sections
from hpsweep.physics.linear import stationary_rms, weighted_mean_square
from hpsweep.stats import control_variate, metric_estimate
from hpsweep.twin import TWIN_METRICS, equivalent_damping, rk4_linear_map, sampled_mean_squares, twin_of

CONTROLS = [TWIN_CONTROLS[m] for m in TWIN_METRICS]


def mean_square(df, name):
    """The per-trajectory mean square a metric column stands for (RMS metrics squared; absorbed power is one)."""
    return df[name] ** 2 if BY_NAME[name].pooling == "rms" else df[name]


def test_the_linear_map_is_the_kernels_twin_step():
    # The exact mean squares rest on the RK4 step being this linear map: the kernel's arithmetic agrees to rounding.
    ms, mu, kt, k, c, dt = 3120.0, 615.0, 6e5, 1.2e5, 3.6e3, 1e-3
    a = np.array([[0, 1, 0, 0], [-k / ms, -c / ms, k / ms, c / ms], [0, 0, 0, 1], [k / mu, c / mu, -(k + kt) / mu, -c / mu]])
    m, n0, n1 = rk4_linear_map(a, np.array([0, 0, 0, kt / mu]), dt)
    rng = np.random.default_rng(1)
    for _ in range(20):
        x, (r0, r1) = rng.normal(size=4) * (0.05, 0.5, 0.05, 0.5), rng.normal(size=2) * 0.05
        step = kernel.twin_step(*x, r0, 0.5 * (r0 + r1), r1, dt, 1 / ms, 1 / mu, kt, k, c)
        np.testing.assert_allclose(step, m @ x + n0 * r0 + n1 * r1, rtol=1e-12, atol=1e-15)


def test_the_kernels_twin_map_is_the_rk4_linear_map():
    # The kernels step the twin through twin_map's 24 numbers (M - I, N0, N1): they are the map that the exact mean
    # squares use, to float64 rounding (entries of M - I are O(dt): an absolute 1e-16 on M is 1e-13 of them), and
    # a step through them is the RK4 step to rounding; in float32 each number is the float64 one rounded.
    ms, mu, kt, k, c, dt = 3120.0, 615.0, 6e5, 1.2e5, 3.6e3, 1e-3
    a = np.array([[0, 1, 0, 0], [-k / ms, -c / ms, k / ms, c / ms], [0, 0, 0, 1], [k / mu, c / mu, -(k + kt) / mu, -c / mu]])
    m, n0, n1 = rk4_linear_map(a, np.array([0, 0, 0, kt / mu]), dt)
    t = np.array(kernel.twin_map(dt, 1 / ms, 1 / mu, kt, k, c))
    np.testing.assert_allclose(t[:16].reshape(4, 4), m - np.eye(4), rtol=1e-11, atol=1e-17)
    np.testing.assert_allclose(t[16:20], n0, rtol=1e-11, atol=1e-17)
    np.testing.assert_allclose(t[20:], n1, rtol=1e-11, atol=1e-17)
    t32 = np.array(kernel.twin_map_f32(dt, 1 / ms, 1 / mu, kt, k, c))
    assert (t32 == t.astype(np.float32)).all()  # (boxed as Python floats: each the float32 rounding, exactly)
    rng = np.random.default_rng(2)
    for _ in range(20):
        x, (r0, r1) = rng.normal(size=4) * (0.05, 0.5, 0.05, 0.5), rng.normal(size=2) * 0.05
        np.testing.assert_allclose(kernel.twin_map_step(*x, r0, r1, tuple(t)),
                                   kernel.twin_step(*x, r0, 0.5 * (r0 + r1), r1, dt, 1 / ms, 1 / mu, kt, k, c),
                                   rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model,road,run", [
    (Model(), Road(), Run(seeds=256, duration=60.0, warmup=10.0)),
    # A short warm-up: the start's transient (the equilibrium over z_r(0) is not the stationary state) is in the mean.
    (Model(charge_pressure=3e6), Road(iso_class="E"), Run(seeds=512, duration=2.0, warmup=0.1)),
])
def test_the_twins_exact_mean_squares_are_what_the_kernel_integrates(model, road, run):
    twin = twin_of(model, road, run)
    df = simulate(model, road, run)
    for name, column in zip(TWIN_METRICS, CONTROLS):
        x = df[column].to_numpy()
        se = x.std(ddof=1) / math.sqrt(x.size)
        # 4 standard errors of the twin's own pooled mean square (a false alarm ~6e-5 per metric).
        assert abs(x.mean() - twin.mean_squares[name]) < 4 * se, (name, x.mean(), twin.mean_squares[name], se)
    if run.warmup < 1.0:  # the transient matters here: the stationary value would be off by many SE
        k, c = twin.stiffness, twin.damping
        stationary = stationary_rms(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, k, c, road.G0,
                                    road.speed, road.f0)
        x = df["twin_dtd_ms"].to_numpy()
        assert abs(x.mean() - stationary["dtd_rms"] ** 2) > 6 * x.std(ddof=1) / math.sqrt(x.size)


def test_the_float32_twin_is_the_float64_one_to_a_millionth():
    # The float32 kernel integrates the twin in float32 against the float64 map's exact value: the rounding must stay
    # a bias far below any CI. Pooled over 256 seeds the float32 columns are within 5e-6 relative of the float64 ones
    # (measured 1e-7 to 1e-6; the seeds' CI of each is ~1e-2), and the float32 estimates are control-variate ones.
    run = Run(seeds=256, duration=20.0, warmup=5.0)
    f64 = simulate(Model(), Road(), run)
    f32 = simulate(Model(), Road(), Run(seeds=256, duration=20.0, warmup=5.0, precision="float32"))
    for column in CONTROLS:
        assert f32[column].notna().all()
        assert f32[column].mean() == pytest.approx(f64[column].mean(), rel=5e-6), column
    from hpsweep.stats import summarize

    twins = {0: twin_of(Model(), Road(), run).mean_squares}
    row = summarize(f32.assign(point=0), ["point"], twins=twins).iloc[0]
    assert row["ba_rms_ci"] < row["ba_rms_plain_ci"] / 2


def test_the_linear_models_twin_is_the_model():
    # spring = "linear" (paper strut): the twin has the model's K_s and C_s and its linear tyre, so it is the model.
    model = Model(spring="linear", linear_damping=8000.0)
    df = simulate(model, Road(), Run(seeds=32, duration=10.0, warmup=2.0))
    for name, column in zip(TWIN_METRICS, CONTROLS):
        np.testing.assert_allclose(df[column], mean_square(df, name), rtol=1e-9)


def test_equivalent_damping_is_a_fixed_point_of_statistical_linearisation():
    model, road = Model(), Road()
    c = equivalent_damping(model, road)
    # At the fixed point, C_mean 2^1.375 Gamma(1.875)/sqrt(pi) sigma_v^0.75 = c with sigma_v of the twin itself.
    from hpsweep.physics.linear import state_space, stationary_covariance

    a, b = state_space(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, model.gas_stiffness, c, road.G0,
                       road.speed, road.f0)
    v = np.array([0, 1, 0, -1, 0.0])
    sigma = math.sqrt(v @ stationary_covariance(a, b) @ v)
    c_mean = 0.5 * (model.rebound_coefficient + model.compression_coefficient)
    assert c == pytest.approx(c_mean * 2**1.375 * math.gamma(1.875) / math.sqrt(math.pi) * sigma**0.75, rel=1e-9)
    assert 1e3 < c < 1e4


def test_control_variate_covers_the_truth_and_beats_the_plain_mean():
    # y = x² + x + noise with x ~ N(1, 1): E[y] = 3, E[x] = 1 known. 400 replications of 200 draws: the 95 % CI
    # covers 3 in 95 % of them (binomial SE 1.1 %: 91-99 % is 3.6 SE), and the CI is narrower than the plain one.
    rng = np.random.default_rng(7)
    covered, narrower = 0, 0
    for _ in range(400):
        x = rng.normal(1.0, 1.0, 200)
        y = x**2 + x + rng.normal(0, 0.3, 200)
        est, ci = control_variate(y, x[:, None], [1.0])
        covered += abs(est - 3.0) <= ci
        narrower += ci < 1.96 * y.std(ddof=1) / math.sqrt(200)
    assert 0.91 <= covered / 400 <= 0.99
    assert narrower == 400


@pytest.mark.slow
def test_control_variate_estimates_are_unbiased_and_cheaper_on_table_1():
    # Each Table 1 cell: the control-variate estimate on 256 seeds lies within the combined 95 % CI of the plain
    # estimate on 2048 seeds (independent seeds 256..2303 against 0..255: their difference has variance the sum),
    # and needs fewer seeds for the same CI: at least 2x in every cell and metric, 4x in the median (measured at
    # 120 s: 4.0x at 3 MPa, 21.9x for BA at 7 MPa; 30 s here).
    run = Run(seeds=256, duration=30.0, warmup=5.0)
    ratios = []
    for pressure in (3e6, 5e6, 7e6):
        model, road = Model(charge_pressure=pressure), Road()
        twin = twin_of(model, road, run)
        small = simulate(model, road, run)
        big = simulate(model, road, run, seeds=range(256, 256 + 2048))
        controls = small[CONTROLS].to_numpy()
        mu = [twin.mean_squares[m] for m in TWIN_METRICS]
        for name in TWIN_METRICS:
            cv, cv_ci = metric_estimate(name, small[name], controls, mu)
            plain, plain_ci = metric_estimate(name, small[name])
            truth, truth_ci = metric_estimate(name, big[name])
            assert abs(cv - truth) < math.hypot(cv_ci, truth_ci), (pressure, name, cv, truth)
            ratios.append((plain_ci / cv_ci) ** 2)
            assert ratios[-1] > 2.0, (pressure, name, plain_ci, cv_ci)
    assert np.median(ratios) > 4.0, ratios


def test_the_filters_state_space_is_their_transfer_function():
    # digital_state_space probes the kernel's section step; its C (zI - A)^-1 B + D must be the cascade's response.
    dt = 1e-3
    sections = comfort_filters(dt)
    f = np.array([0.1, 0.5, 1.0, 4.0, 8.0, 16.0, 80.0])
    for part in (sections[:4], sections[4:6]):
        a, b, c, d = digital_state_space(part)
        z = np.exp(2j * np.pi * f * dt)
        h = np.array([c @ np.linalg.solve(zk * np.eye(a.shape[0]) - a, b) + d for zk in z])
        np.testing.assert_allclose(h, digital_response(part, f, dt), rtol=1e-9)


def test_every_comfort_filter_mode_decays():
    # A first-order analogue section, bilinear-transformed as a second-order one, gets a pole and a zero at z = -1
    # that cancel only in exact arithmetic: a mode that never decays, and a singular Lyapunov equation for the twin.
    for dt in (1e-3, 2.5e-4):
        for part in (comfort_filters(dt)[:4], comfort_filters(dt)[4:6], comfort_filters(dt)[6:]):
            a = digital_state_space(part)[0]
            assert np.abs(np.linalg.eigvals(a)).max() < 0.9999, (dt, part)


@pytest.mark.parametrize("name,sections", [("wk_rms", wk_sections()), ("absorbed_power", absorbed_power_sections())])
def test_the_twins_weighted_mean_squares_tend_to_the_continuous_ones(name, sections):
    # The twin's exact sampled W_k and absorbed-power mean squares (RK4, discrete road, bilinear filters) against an
    # independent continuous-time Lyapunov solve of the same linear car through the analogue filters: the
    # discretisation error is second order in dt (measured 5.2e-5 / 1.6e-4 at 1 ms, 1.3e-5 / 3.9e-5 at 0.5 ms).
    model, road = Model(), Road()
    k, c = model.gas_stiffness, equivalent_damping(model, road)
    exact = weighted_mean_square(model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, k, c, road.G0,
                                 road.speed, road.f0, sections)
    errors = []
    for dt in (1e-3, 5e-4):
        run = Run(seeds=1, duration=400.0, warmup=100.0, dt=dt)
        errors.append(abs(sampled_mean_squares(model, road, run, k, c)[name] / exact - 1.0))
    assert errors[0] < 1e-3
    assert 3.0 < errors[0] / errors[1] < 5.0, errors  # second order: 4x for half the step


def test_the_twins_of_many_points_computed_on_workers_are_the_serial_ones(tmp_path):
    # A grid of more than TWIN_POOL_POINTS points gets its twins from forked workers, in slices: the same dicts, bit
    # for bit, as point_twins in this process (and in the grid's order).
    from hpsweep.sweep import load_sweep
    from hpsweep.sweep.executors import TWIN_POOL_POINTS, parallel_point_twins
    from hpsweep.twin import point_twins

    speeds = ", ".join(f"{5.0 + 0.01 * i:.2f}" for i in range(TWIN_POOL_POINTS + 44))
    path = tmp_path / "s.toml"
    path.write_text(f'[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n[grid]\n"road.speed" = [{speeds}]\n')
    points = load_sweep(path).points
    serial, parallel = point_twins(points), parallel_point_twins(points, 2)
    assert list(parallel) == list(serial) == list(range(len(points)))
    assert parallel == serial
    # ... with the twins' stiffness and damping beside them, as the kernel integrates them.
    assert all(parallel.parameters(p.index) == (twin_of(p.model, p.road, p.run).stiffness,
                                                twin_of(p.model, p.road, p.run).damping) for p in points[::37])


def test_rows_made_with_the_twins_handed_to_the_tasks_are_the_rows_made_without(tmp_path):
    # `hpsweep grid` makes the twins first and hands each task its points' twin damping; `run_sweep` lets each
    # worker solve for it. Every per-trajectory number, the twin columns included, is the same bit for bit.
    import pandas as pd

    from hpsweep.sweep import load_sweep, run_sweep
    from hpsweep.sweep.runner import compute_summaries

    path = tmp_path / "s.toml"
    path.write_text('[run]\nseeds = 20\nduration = 2.0\nwarmup = 1.0\n[grid]\n"road.speed" = [8.0, 12.5, 20.0]\n'
                    '"model.charge_pressure" = [5e6, 7e6]\n')
    sweep = load_sweep(path)
    plain = run_sweep(sweep, tmp_path / "a", workers=2)
    summary = compute_summaries(sweep, tmp_path / "b", workers=2)
    assert sorted(summary.twins) == list(range(6))
    from hpsweep import read_results

    pd.testing.assert_frame_equal(read_results(tmp_path / "b").reset_index(drop=True), plain.reset_index(drop=True),
                                  check_exact=True)
