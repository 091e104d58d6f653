"""Comfort metrics: ISO 2631-1 W_k, VDV, crest factor, absorbed power (filters and kernel columns)."""

import math

import numpy as np
import pytest

from hpsweep import Model, Road, Run, simulate, simulate_history
from hpsweep.core.filters import digital_response, discretise, filter_signal
from hpsweep.engine import comfort_filters
from hpsweep.physics.comfort import (absorbed_power_coefficient, absorbed_power_sections, wk_sections,
                                     wk_weighting)

# ISO 2631-1:1997 Table 3, W_k weighting factors (given there x 1000) at the nominal one-third-octave frequencies.
ISO_WK = {0.5: 0.418, 0.63: 0.459, 0.8: 0.477, 1.0: 0.482, 1.25: 0.484, 1.6: 0.494, 2.0: 0.531, 2.5: 0.631,
          3.15: 0.804, 4.0: 0.967, 5.0: 1.039, 6.3: 1.054, 8.0: 1.036, 10.0: 0.988, 12.5: 0.902, 16.0: 0.768,
          20.0: 0.636, 25.0: 0.513, 31.5: 0.405, 40.0: 0.314, 50.0: 0.246, 63.0: 0.186, 80.0: 0.132}
NOMINAL = np.array(list(ISO_WK))
TABLE = np.array(list(ISO_WK.values()))
# The table gives three decimals; the Annex A formulas evaluated at the nominal frequencies reproduce
# every entry to within one unit in that last place (e.g. 16 Hz: 0.7687 printed as 0.768).
TABLE_ATOL = 1e-3


def test_wk_analogue_matches_the_standard_table():
    np.testing.assert_allclose(wk_weighting(NOMINAL), TABLE, rtol=0, atol=TABLE_ATOL)


@pytest.mark.parametrize("dt", [1e-3, 5e-4])
def test_wk_digital_matches_the_standard_table(dt):
    # Bilinear transform, each section prewarped at its corner: the residual frequency warping grows
    # like (f dt)^2 and is 1.4 % at 80 Hz for dt = 1 ms (0.35 % for 0.5 ms); below 16 Hz, where body
    # acceleration lives, it is < 0.03 %. Tolerance: table rounding + that warping bound.
    h = np.abs(digital_response(comfort_filters(dt)[:4], NOMINAL, dt))
    warping = 1.4e-2 * (dt / 1e-3) ** 2 * (NOMINAL / 80.0) ** 2
    assert np.all(np.abs(h - TABLE) <= TABLE_ATOL + warping * TABLE)
    low = NOMINAL <= 16
    assert np.all(np.abs(h[low] / wk_weighting(NOMINAL[low]) - 1) < 3e-4 * (dt / 1e-3) ** 2)


def test_absorbed_power_filter():
    # H(s) = 14.5 s (s + 44) / ((s + 63)(s^2 + 24 s + 750)), acceleration in ft/s^2, output^2 in W.
    def by_hand(f):
        s = 2j * math.pi * f
        return abs(14.5 * s * (s + 44) / ((s + 63) * (s * s + 24 * s + 750))) ** 2 * (1 / 0.3048) ** 2

    for f in (0.5, 1.0, 2.0, 4.0, 5.0, 8.0, 16.0):
        assert absorbed_power_coefficient(f) == pytest.approx(by_hand(f), rel=1e-12)
    # Its sensitivity peaks between 4 and 8 Hz (the vertical resonance of the seated body).
    f = np.linspace(0.5, 30, 600)
    assert 4.0 <= f[np.argmax(absorbed_power_coefficient(f))] <= 8.0
    # The digital version at dt = 1 ms (plain bilinear): within 0.3 % up to 16 Hz.
    ap = comfort_filters(1e-3)[4:6]  # sections 4-5: absorbed power (6: the shock low-pass)
    digital = np.abs(digital_response(ap, f[f <= 16], 1e-3)) ** 2
    np.testing.assert_allclose(digital, absorbed_power_coefficient(f[f <= 16]), rtol=3e-3)


@pytest.mark.parametrize("freq", [1.0, 5.0, 12.5])
def test_weighted_rms_and_vdv_of_a_sinusoid(freq):
    dt, amplitude, settle, measure = 1e-3, 1.7, 30.0, 10.0
    t = np.arange(round((settle + measure) / dt)) * dt
    a = amplitude * np.sin(2 * np.pi * freq * t)
    coefficients = comfort_filters(dt)
    aw = np.empty_like(a)
    filter_signal(coefficients[:4], a, aw)
    tail = aw[round(settle / dt):]
    gain = abs(digital_response(coefficients[:4], freq, dt))
    # Steady state: a_w = gain * A sin(...); the filters' slowest transient (0.4 Hz high-pass,
    # decay rate 1.8 /s) has fallen by e^-53 after 30 s. Sums of sin^2 and sin^4 over whole periods
    # sampled at >= 80 points per period are exact: 1/2 and 3/8 per sample.
    assert np.sqrt(np.mean(tail**2)) == pytest.approx(gain * amplitude / math.sqrt(2), rel=1e-9)
    vdv = (np.sum(tail**4) * dt) ** 0.25
    assert vdv == pytest.approx(gain * amplitude * (3 * measure / 8) ** 0.25, rel=1e-9)
    # Crest factor sqrt(2), less what sampling misses of the peak: at most 1 - cos(pi f dt).
    crest = np.max(np.abs(tail)) / np.sqrt(np.mean(tail**2))
    assert math.sqrt(2) * math.cos(math.pi * freq * dt) - 1e-12 <= crest <= math.sqrt(2) + 1e-12


@pytest.mark.slow
def test_kernel_columns_equal_the_filters_on_the_body_acceleration():
    model, road, run = Model(), Road(iso_class="E"), Run(duration=40.0, warmup=10.0, seeds=3)
    rows = simulate(model, road, run)
    coefficients = comfort_filters(run.dt)
    for seed in range(3):
        history, status = simulate_history(model, road, run, seed=seed)
        a_s = history["a_s"].to_numpy()
        aw, ap = np.empty_like(a_s), np.empty_like(a_s)
        filter_signal(coefficients[:4], a_s, aw)
        filter_signal(coefficients[4:6], a_s, ap)
        sampled = slice(run.warmup_steps + 1, None)  # step ends after the warm-up
        row = rows.iloc[seed]
        wk = np.sqrt(np.mean(aw[sampled] ** 2))
        assert row["wk_rms"] == pytest.approx(wk, rel=1e-10)
        assert row["vdv"] == pytest.approx((np.sum(aw[sampled] ** 4) * run.dt) ** 0.25, rel=1e-10)
        assert row["crest_factor"] == pytest.approx(np.max(np.abs(aw[sampled])) / wk, rel=1e-10)
        assert row["absorbed_power"] == pytest.approx(np.mean(ap[sampled] ** 2), rel=1e-10)
        # W_k attenuates the ~1 Hz body mode by about half: a_w,rms lies well below the raw BA.
        assert 0.3 * row["ba_rms"] < row["wk_rms"] < row["ba_rms"]


def test_comfort_off_gives_nan_and_leaves_the_rest_bit_identical():
    on = simulate(run=Run(duration=6.0, warmup=1.0, seeds=20))
    off = simulate(run=Run(duration=6.0, warmup=1.0, seeds=20, comfort=False))
    for column in ("ba_rms", "sws_rms", "dtd_rms", "sws_peak", "stroke_exceedance", "lift_off"):
        np.testing.assert_array_equal(on[column], off[column])
    for column in ("wk_rms", "vdv", "crest_factor", "absorbed_power"):
        assert on[column].notna().all() and off[column].isna().all()


def test_coarse_steps_keep_the_filters_stable():
    # dt = 5 ms puts the 100 Hz band limit at the Nyquist frequency: its prewarp is capped there.
    c = discretise(wk_sections(), 5e-3)
    poles = [np.roots([1.0, a1, a2]) for _, _, _, a1, a2 in c]
    assert all(np.all(np.abs(p) < 1) for p in poles)
    assert np.all(np.isfinite(discretise(absorbed_power_sections(), 5e-3)))


def test_linear_model_weighted_metrics_match_lyapunov(pooled):
    # Exact stationary W_k RMS and absorbed power of the linear quarter car: the analogue filters are
    # appended to the state (road + vehicle + filter) and the Lyapunov equation gives their variance.
    from hpsweep.physics.linear import weighted_mean_square

    model, road = Model(spring="linear", linear_damping=8000.0), Road()
    args = (model.sprung_mass, model.unsprung_mass, model.tyre_stiffness, model.effective_linear_stiffness, 8000.0,
            road.G0, road.speed, road.f0)
    wk_exact = math.sqrt(weighted_mean_square(*args, wk_sections()))
    ap_exact = weighted_mean_square(*args, absorbed_power_sections())
    df = simulate(model, road, Run(seeds=128, duration=100.0, warmup=20.0))
    # 4 standard errors of the Monte Carlo estimate (false alarm ~6e-5 each). Biases are far smaller:
    # dt = 1 ms RK4 < 0.01 % (see test_kernel), the digital filters' warping < 0.03 % below 16 Hz
    # where the weighted spectrum lives (the wheel hop is near 10 Hz).
    rms, se = pooled(df["wk_rms"])
    assert abs(rms - wk_exact) < 4 * se, (rms, wk_exact, se)
    ap = df["absorbed_power"].to_numpy()
    assert abs(ap.mean() - ap_exact) < 4 * ap.std(ddof=1) / math.sqrt(ap.size), (ap.mean(), ap_exact)
