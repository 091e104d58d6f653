"""Rough-terrain physics (docs/model.md §1.1, §1.5, §4): equilibrium start, the physical strut, the dt guard.

The closed forms below (potentials, force at top-out) are written out here from the
the model's equations (docs/model.md), independently of :mod:`hpsweep.physics.strut`.
"""

import math

import numpy as np
import pytest
from typer.testing import CliRunner

from hpsweep import Model, Road, Run, simulate, simulate_history
from hpsweep.cli import app
from hpsweep.core import kernel
from hpsweep.engine import equilibrium_state, pack_point
from hpsweep.params import ParameterError
from hpsweep.physics.gas_spring import GRAVITY
from hpsweep.physics.strut import strut_force_curve

FLAT = Road(iso_class=None, roughness=0.0)
CHANNEL = {c: i for i, c in enumerate(kernel.TRACE_CHANNELS)}
runner = CliRunner()


def trace(model: Model, y0, road_height: float, dt: float, duration: float) -> np.ndarray:
    """Integrate one trajectory over a road frozen at ``road_height`` [m]; rows of TRACE_CHANNELS."""
    prm = pack_point(model, FLAT, dt)
    n = round(duration / dt)
    out = np.empty((n + 1, kernel.N_TRACE))
    code = kernel.trace(np.asarray(y0, dtype=float), np.full(n + 1, road_height), np.full(n, road_height), prm, dt, out)
    assert code == kernel.OK
    return out


# --- equilibrium start ---------------------------------------------------------------------------------------


@pytest.mark.parametrize("model", [Model(), Model(charge_pressure=3e6), Model(strut="physical"),
                                   Model(spring="linear", linear_damping=8000.0, strut="physical"),
                                   # the static load beyond the section height: the tyre stands on its rim
                                   Model(strut="physical", tyre_section_height=0.04)])
@pytest.mark.parametrize("road_height", [0.37, -0.21])
def test_frozen_road_stays_at_equilibrium(model, road_height):
    # Zero innovations and any z_r(0): the vehicle starts at z_s = z_u = z_r(0) at rest (docs/model.md §1.5), where the
    # suspension and tyre force deviations vanish, so nothing moves; the only error allowed is rounding of z_r(0).
    out = trace(model, equilibrium_state(road_height), road_height, 1e-3, 5.0)
    np.testing.assert_allclose(out[:, CHANNEL["z_s"]], road_height, rtol=0, atol=1e-15)
    np.testing.assert_allclose(out[:, CHANNEL["z_u"]], road_height, rtol=0, atol=1e-15)
    for c in ("v_s", "v_u", "a_s", "a_u", "x"):
        assert np.abs(out[:, CHANNEL[c]]).max() <= 1e-12, c


def test_batch_starts_at_equilibrium_over_the_initial_road():
    # Class F at 15 m/s: sigma ~ 0.2 m, so a start at 0 would deflect the tyre by up to ~0.5 m at t = 0.
    hist, status = simulate_history(Model(strut="physical"), Road(iso_class="F", speed=15.0), Run(duration=2.0, warmup=1.0), seed=4)
    first = hist.iloc[0]
    assert first.z_r != 0.0
    assert first.z_s == first.z_u == first.z_r
    assert first.a_s == 0.0 and first.a_u == 0.0 and first.tyre_force == 0.0


# --- energy --------------------------------------------------------------------------------------------------


def strut_potential(model: Model, x):
    """Potential of the suspension force deviation F_gas - W + F_stop [J], zero at x = 0 (closed form)."""
    x = np.asarray(x, dtype=float)
    w, a, h0, r = model.weight, model.area_ratio, model.gas_height, model.polytropic_exponent

    def gas(xx):  # ∫_0^x (W u^-r - W) dx', u = 1 - a x / H0
        u = 1.0 - a * xx / h0
        return w * (h0 / (a * (r - 1.0)) * (u ** (1.0 - r) - 1.0) - xx)

    v = gas(x)
    if model.strut == "physical":
        h_c = model.charge_gas_height
        x_top = -(h_c - h0) / a
        f_top = w * (h0 / h_c) ** r  # gas at its charge height: p0 (H0/H_c)^r A1
        k_oil = model.oil_bulk_modulus * model.piston_area**2 / model.oil_volume
        x_zero = x_top - f_top / k_oil  # the oil column has fully decompressed: no rod force
        s = np.clip(x, x_zero, x_top) - x_top  # ≤ 0 in top-out
        top = gas(x_top) + f_top * s + 0.5 * k_oil * s**2 - w * (np.minimum(x, x_top) - x_top)
        v = np.where(x < x_top, top, v)
        sc, sr, ks = model.bump_stop_travel, model.rebound_stop_travel, model.stop_stiffness
        v = v + 0.5 * ks * (np.maximum(0.0, x - sc) ** 2 + np.minimum(0.0, x + sr) ** 2)
    return v


def tyre_potential(model: Model, d):
    """Potential of the tyre force deviation [J]: K_t d²/2, linear in d beyond lift-off for the physical tyre."""
    d = np.asarray(d, dtype=float)
    kt = model.tyre_stiffness
    if model.strut != "physical":
        return 0.5 * kt * d**2
    wt = (model.sprung_mass + model.unsprung_mass) * GRAVITY
    dl = wt / kt
    return np.where(d <= dl, 0.5 * kt * d**2, 0.5 * kt * dl**2 + wt * (d - dl))


def rim_tyre_potential(model: Model, d):
    """Potential of the tyre force deviation [J] of a tyre that bottoms on its rim (written here from the law, not
    from hpsweep's): with the deflection delta = delta0 - d and the tyre force T(delta) = K_t delta + K_rim
    (delta - h)+ (0 for delta < 0: lifted off), V(d) = Q(delta0 - d) - Q(delta0) + W d, Q the integral of T."""
    d = np.asarray(d, dtype=float)
    kt, h = model.tyre_stiffness, model.tyre_section_height
    k_rim = (model.rim_stiffness_ratio - 1.0) * kt
    w = (model.sprung_mass + model.unsprung_mass) * GRAVITY
    delta0 = w / kt if w / kt <= h else h + (w - kt * h) / (kt + k_rim)

    def q(delta):
        delta = np.maximum(delta, 0.0)
        return 0.5 * kt * delta**2 + 0.5 * k_rim * np.maximum(delta - h, 0.0) ** 2

    return q(delta0 - d) - q(delta0) + w * d


def energy(model: Model, out: np.ndarray, road_height: float) -> np.ndarray:
    c = CHANNEL
    kinetic = 0.5 * model.sprung_mass * out[:, c["v_s"]] ** 2 + 0.5 * model.unsprung_mass * out[:, c["v_u"]] ** 2
    tyre = rim_tyre_potential if model.tyre_section_height is not None else tyre_potential
    return kinetic + strut_potential(model, out[:, c["x"]]) + tyre(model, out[:, c["z_u"]] - road_height)


UNDAMPED = dict(c_compression=0.0, c_rebound=0.0)


def energy_drift(model, y0, dt, duration=100.0):
    out = trace(model, y0, 0.0, dt, duration)
    e = energy(model, out, 0.0)
    return np.abs(e - e[0]).max() / e[0], out


def test_energy_is_conserved_to_fourth_order():
    # Undamped paper strut at 5 MPa, body lifted 60 mm and the wheel thrown down at 0.5 m/s: a smooth
    # conservative system (no stop or top-out reached), so RK4's energy error over 100 s falls at least as dt^4.
    model = Model(charge_pressure=5e6, **UNDAMPED)
    y0 = [0.06, 0.0, 0.0, -0.5]
    dts = np.array([4e-3, 2e-3, 1e-3])
    drifts = []
    for dt in dts:
        drift, out = energy_drift(model, y0, dt)
        assert np.abs(out[:, CHANNEL["x"]]).max() < abs(model.top_out_deflection)
        drifts.append(drift)
    slope = np.polyfit(np.log(dts), np.log(drifts), 1)[0]
    assert slope > 3.8, (slope, drifts)  # measured 5.0: the near-linear oscillation loses energy as dt^5
    assert drifts[-1] < 1e-5, drifts  # relative to the initial energy, at the default dt = 1 ms


def test_physical_strut_conserves_energy_through_stops_top_out_and_flight():
    # Undamped physical strut released from 250 mm of extension (past top-out at -110 mm and the rebound stop at
    # -150 mm) with the wheel thrown up at 3 m/s (it leaves the ground). Every piece of the force law is
    # conservative, so only RK4's error remains; at the kinks of the piecewise law the method drops to low
    # order, so here the test asks for a small drift that shrinks with dt, not for dt^4.
    model = Model(strut="physical", **UNDAMPED)
    y0 = [0.25, 0.0, 0.0, 3.0]
    drift_coarse, out = energy_drift(model, y0, 1e-3, 20.0)
    drift_fine, _ = energy_drift(model, y0, 2.5e-4, 20.0)
    x = out[:, CHANNEL["x"]]
    d = out[:, CHANNEL["z_u"]]
    assert x.min() < -model.rebound_stop_travel and x.min() < model.top_out_deflection
    assert x.max() > model.bump_stop_travel  # it swings onto the bump stop as well
    assert (d > (model.sprung_mass + model.unsprung_mass) * GRAVITY / model.tyre_stiffness).any()  # airborne
    # Measured: 0.75 % at 1 ms, 0.03 % at 0.25 ms (2 ms: 2.6 %, 0.125 ms: 0.02 %): first order or better
    # through the kinks, converging to the closed-form energy.
    assert drift_coarse < 1e-2, drift_coarse
    assert drift_fine < drift_coarse / 4, (drift_fine, drift_coarse)


def test_energy_holds_through_rim_contact():
    # Undamped physical strut, the wheel thrown down at 4 m/s onto a tyre with a 90 mm section (static deflection
    # 61 mm): the tyre bottoms on its rim (10 K_t beyond), the strut hits its bump stop, the wheel bounces off the
    # ground. Conservative throughout: the drift is RK4's, small and shrinking with dt, as through the stops.
    model = Model(strut="physical", tyre_section_height=0.09, **UNDAMPED)
    y0 = [0.0, 0.0, 0.0, -4.0]
    drift_coarse, out = energy_drift(model, y0, 1e-3, 10.0)
    drift_fine, _ = energy_drift(model, y0, 2.5e-4, 10.0)
    deflection = model.static_tyre_deflection - out[:, CHANNEL["z_u"]]
    assert deflection.max() > model.tyre_section_height + 0.005  # well onto the rim
    assert deflection.min() < 0.0  # and off the ground
    # Measured: 0.82 % at 1 ms, 0.045 % at 0.25 ms (the stops alone: 0.75 % and 0.03 %, the test above).
    assert drift_coarse < 1e-2, drift_coarse
    assert drift_fine < drift_coarse / 4, (drift_fine, drift_coarse)


@pytest.mark.parametrize("section", [0.09, 0.04])  # the rim touches beyond the static deflection (61 mm), or below it
def test_the_tyre_law_with_a_rim_is_continuous_and_its_closed_form(section):
    from hpsweep.physics.strut import tyre_force_deviation

    model = Model(strut="physical", tyre_section_height=section)
    kt, k_rim = model.tyre_stiffness, 9.0 * model.tyre_stiffness
    w = (model.sprung_mass + model.unsprung_mass) * GRAVITY
    delta0 = model.static_tyre_deflection
    assert kt * delta0 + k_rim * max(delta0 - section, 0.0) == pytest.approx(w, rel=1e-12)  # statics
    law = model.tyre_law(True)
    for d in np.linspace(-0.2, 0.1, 301):
        delta = delta0 - d
        total = 0.0 if delta < 0 else kt * delta + k_rim * max(delta - section, 0.0)
        assert tyre_force_deviation(d, kt, law) == pytest.approx(total - w, rel=1e-12, abs=1e-6)
    d_rim, eps = delta0 - section, 1e-9
    jump = abs(tyre_force_deviation(d_rim + eps, kt, law) - tyre_force_deviation(d_rim - eps, kt, law))
    assert jump < 10 * kt * 2 * eps * 1.01  # continuous: no more than the stiffer slope across 2 eps
    assert tyre_force_deviation(0.0, kt, law) == 0.0


def test_rim_contact_is_counted_and_a_tyre_without_a_section_never_bottoms():
    # Class F at 15 m/s on the physical strut: DTD ~ 50 mm RMS against a 61 mm static deflection, so a 75 mm section
    # is often exceeded; without a section height nothing is counted and the numbers are the plain tyre's, bit for bit.
    road, run = Road(iso_class="F", speed=15.0), Run(seeds=16, duration=6.0, warmup=1.0)
    plain = simulate(Model(strut="physical"), road, run)
    rim = simulate(Model(strut="physical", tyre_section_height=0.075), road, run)
    assert (plain.rim_contact == 0).all()
    assert (rim.rim_contact > 0.001).all()
    same = simulate(Model(strut="physical", rim_stiffness_ratio=30.0), road, run)  # no section: the ratio is unused
    pd_cols = [c for c in plain.columns if c not in ("status",)]
    np.testing.assert_array_equal(plain[pd_cols].to_numpy(float), same[pd_cols].to_numpy(float))


# --- the force law -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("pressure", [7e6, 5e6])
def test_force_law_is_continuous_at_top_out_and_stops(pressure):
    model = Model(strut="physical", charge_pressure=pressure)
    w = model.weight
    x_top, k_oil = model.top_out_deflection, model.oil_stiffness
    # x_top from docs/model.md §4.1: -(H_c - H0)/a; -110 mm at 7 MPa, -208 mm at 5 MPa as docs/model.md gives them.
    assert x_top == pytest.approx({7e6: -0.110, 5e6: -0.208}[pressure], abs=0.0005)
    f_top = w * (model.gas_height / model.charge_gas_height) ** model.polytropic_exponent
    eps = 1e-9
    # Local slope bound: oil column + stop + gas tangent (< 1 MN/m over this range).
    slope = k_oil + model.stop_stiffness + 1e6
    for x0 in (x_top, model.bump_stop_travel, -model.rebound_stop_travel):
        spring, _, _ = strut_force_curve(model, np.array([x0 - eps, x0, x0 + eps]))
        # Continuous: a jump would show as more than (local slope) x eps between neighbours.
        assert np.abs(np.diff(spring)).max() < slope * eps * 1.01, x0

    def gas_and_oil(x):  # rod force without the rebound stop (-150 mm), engaged at these deflections too
        spring, _, _ = strut_force_curve(model, x)
        return w + spring - model.stop_stiffness * np.minimum(0.0, x + model.rebound_stop_travel)

    assert float(gas_and_oil(x_top)) == pytest.approx(f_top, rel=1e-12)
    # Top-out: the force falls linearly with k_oil and is exactly 0 from F_gas(x_top)/k_oil beyond x_top on.
    gone = x_top - f_top / k_oil
    force = gas_and_oil(np.array([x_top - 0.5 * f_top / k_oil, gone - 1e-6, gone - 0.05]))
    assert force[0] == pytest.approx(0.5 * f_top, rel=1e-9)
    assert force[1] == pytest.approx(0.0, abs=1e-6) and force[2] == pytest.approx(0.0, abs=1e-6)


def test_paper_strut_is_eq_6_everywhere():
    # strut = "paper" keeps the published law: no top-out, no stops (the gas is extrapolated past x_top).
    paper, physical = Model(), Model(strut="physical")
    x = np.linspace(-0.3, 0.3, 61)
    spring, _, _ = strut_force_curve(paper, x)
    u = 1 - paper.area_ratio * x / paper.gas_height
    np.testing.assert_allclose(paper.weight + spring, paper.weight * u ** -1.4, rtol=1e-13)
    inside = (x > physical.top_out_deflection) & (np.abs(x) < 0.15)
    np.testing.assert_array_equal(strut_force_curve(physical, x[inside])[0], spring[inside])


# --- tyre lift-off and the new metrics -----------------------------------------------------------------------


def test_class_f_physical_strut_flies_and_uses_its_stops_without_failing():
    road, run = Road(iso_class="F", speed=15.0), Run(seeds=16, duration=20.0, warmup=5.0)
    df = simulate(Model(strut="physical"), road, run)
    assert (df.status == "ok").all()
    assert (df.lift_off > 0).any() and (df.stop_contact > 0).any() and (df.top_out > 0).any()
    hist, status = simulate_history(Model(strut="physical"), road, run, seed=2)
    wt = (3120.0 + 615.0) * GRAVITY
    # The tyre pushes, never pulls: total tyre force = static + deviation >= 0 (to rounding).
    assert status == "ok" and (wt + hist.tyre_force).min() >= -1e-9 * wt
    assert ((wt + hist.tyre_force) == 0.0).any()  # and it is in the air at times


def test_new_metric_columns_agree_with_the_trace():
    model, road, run = Model(strut="physical", charge_pressure=5e6), Road(iso_class="E", speed=15.0), Run(seeds=3, duration=15.0, warmup=3.0)
    batch = simulate(model, road, run)
    wt = (model.sprung_mass + model.unsprung_mass) * GRAVITY
    for s in range(3):
        hist, status = simulate_history(model, road, run, seed=s)
        after = hist.iloc[run.warmup_steps + 1:]
        on_stop = (after.x > model.bump_stop_travel) | (after.x < -model.rebound_stop_travel)
        assert on_stop.mean() == pytest.approx(batch.stop_contact[s], abs=1e-12)
        assert (after.x < model.top_out_deflection).mean() == pytest.approx(batch.top_out[s], abs=1e-12)
        assert math.sqrt(((after.tyre_force / wt) ** 2).mean()) == pytest.approx(batch.tyre_load_rms[s], rel=1e-9)
        assert (after.tyre_force == -wt).mean() == pytest.approx(batch.lift_off[s], abs=1e-12)


def test_paper_strut_counts_extrapolation_but_no_stops():
    df = simulate(Model(), Road(iso_class="E"), Run(seeds=8, duration=20.0, warmup=5.0))
    assert (df.stop_contact == 0).all()
    assert (df.top_out > 0).any()  # class E at 45 km/h: eq. (6) is used past the piston stop


# --- the dt guard and renamed keys ---------------------------------------------------------------------------


@pytest.mark.filterwarnings("ignore::hpsweep.errors.ParameterWarning")  # coarse steps on purpose
def test_time_step_guard():
    # Paper strut: the wheel-hop mode is the stiffest, omega ~ sqrt((k_s + K_t)/m_u) ~ 34 rad/s.
    limit, name, omega = Model().max_stable_dt()
    assert "wheel hop" in name and omega == pytest.approx(34.4, abs=0.1) and limit == pytest.approx(0.5 / omega)
    # Physical: the oil column at top-out, k_oil = beta A1² / V = 11 MN/m, is far stiffer.
    limit, name, omega = Model(strut="physical").max_stable_dt()
    assert "oil" in name and 1e-3 < limit < 5e-3
    with pytest.raises(ParameterError, match="largest accepted dt"):
        simulate(Model(), Road(), Run(dt=0.05, duration=10.0, warmup=5.0, seeds=1))


SWEEP = 'name = "t"\n[run]\nseeds = 4\nduration = 2.0\nwarmup = 1.0\n'


def test_coarse_dt_exits_2_and_writes_nothing(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    out = tmp_path / "o"
    result = runner.invoke(app, ["grid", str(path), "--dt", "0.05", "--out", str(out)])
    assert result.exit_code == 2, result.output
    assert "run.dt" in result.stderr and "largest accepted dt is 0.01453 s" in result.stderr
    assert "grid point" not in result.stderr
    assert not out.exists()


def test_comfort_dt_warning(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP)
    result = runner.invoke(app, ["grid", str(path), "--dt", "0.005", "--out", str(tmp_path / "o"), "--workers", "1"])
    assert result.exit_code == 0, result.output
    assert "warning" in result.stderr and "W_k" in result.stderr


@pytest.mark.parametrize("key", ["reference_gas_height", "reference_charge_pressure"])
def test_old_reference_keys_name_their_replacement(tmp_path, key):
    path = tmp_path / "s.toml"
    path.write_text(f"[model]\n{key} = 0.18\n")
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2 and "charge_gas_height" in result.stderr and key in result.stderr


def test_bump_stop_beyond_gas_collapse_is_rejected_at_its_grid_point(tmp_path):
    path = tmp_path / "s.toml"
    # At 3 MPa, H0/a = 0.148 m < the default bump-stop travel 0.150 m; at 7 MPa it is 0.345 m.
    path.write_text('[model]\nstrut = "physical"\n[grid]\n"model.charge_pressure" = [7e6, 3e6]\n')
    result = runner.invoke(app, ["grid", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 2
    assert "bump_stop_travel" in result.stderr and "H0/a" in result.stderr and "grid point 1" in result.stderr
