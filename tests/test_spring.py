"""The spring itself (paper §2, Figs. 4-7): Blasius orifice laws, loops, energy, stiffness, `hpsweep spring`."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import integrate
from typer.testing import CliRunner

from hpsweep.cli import app
from hpsweep.params import Model
from hpsweep.physics import orifice as O
from hpsweep.physics.damper import damper_force
from hpsweep.physics.gas_spring import gas_spring_force, gas_spring_stiffness
from hpsweep.spring import (damping_energy_per_cycle, loop_compressible, loop_energy,
                            loop_incompressible)
from hpsweep.sweep import load_sweep

ROOT = __import__("pathlib").Path(__file__).resolve().parents[1]
runner = CliRunner()
positive = st.floats(1e-4, 1e2)


@settings(max_examples=300, deadline=None)
@given(st.floats(1e-6, 1e-1), st.floats(1e-3, 1.0), st.floats(5e-4, 3e-2), positive, st.floats(500, 1200),
       st.floats(1e-6, 1e-3), st.booleans())
def test_eq9_is_eq7_with_eq8_substituted(flow, length, diameter, area_factor, density, viscosity, negative):
    # Eq. (9) is eq. (7) after substituting Re of eq. (8): the two must agree to rounding
    # (a handful of operations on each side: 1e-12 relative).
    area = math.pi * diameter**2 / 4 * area_factor**0.1  # areas near the circular one
    q = -flow if negative else flow
    darcy = O.pressure_drop_darcy(q, length, diameter, area, density, viscosity)
    blasius = O.pressure_drop(q, O.flow_resistance(length, diameter, area), density, viscosity)
    assert blasius == pytest.approx(darcy, rel=1e-12)
    assert np.sign(blasius) == np.sign(q)


def test_reynolds_number_of_a_round_orifice():
    # Re = v D / nu with v = Q / A; for a circle that is 4 Q / (pi D nu).
    q, d, nu = 2e-3, 3e-3, 20e-6
    assert O.reynolds_number(q, d, math.pi * d**2 / 4, nu) == pytest.approx(4 * q / (math.pi * d * nu), rel=1e-14)


@pytest.mark.parametrize("n", [1, 2, 3, 7])
def test_parallel_orifices_divide_the_drop_by_n_to_the_1_75(n):
    one = O.Orifice(diameter=2.5e-3, length=4e-3)
    group = O.Orifice(diameter=2.5e-3, length=4e-3, count=n)
    q = 1.5e-3
    single = O.pressure_drop(q, one.resistance, 870.0, 20e-6)
    assert O.pressure_drop(q, group.resistance, 870.0, 20e-6) == pytest.approx(single / n**1.75, rel=1e-13)
    # Eq. (10) with n separate entries is the same as one entry with count = n.
    assert O.parallel_resistance([one.resistance] * n) == pytest.approx(group.resistance, rel=1e-13)


def test_parallel_groups_share_the_pressure_drop_and_add_flows():
    a, b = O.Orifice(2e-3, 4e-3, 2), O.Orifice(3e-3, 6e-3, 1)
    dp = 5e5
    # Flow of each group at this drop, inverted from eq. (9): Q = (dp / (0.1582 rho nu^.25 R))^(1/1.75).
    flows = [(dp / (0.1582 * 870 * (20e-6) ** 0.25 * o.resistance)) ** (1 / 1.75) for o in (a, b)]
    combined = O.parallel_resistance([a.resistance, b.resistance])
    assert O.pressure_drop(sum(flows), combined, 870.0, 20e-6) == pytest.approx(dp, rel=1e-12)


def test_series_elements_add_their_drops():
    valves, tube = O.Orifice(2.5e-3, 4e-3, 4), O.Orifice(12e-3, 0.3)
    q = 8e-4
    total = O.pressure_drop(q, O.series_resistance([valves.resistance, tube.resistance]), 870.0, 20e-6)
    parts = O.pressure_drop(q, valves.resistance, 870.0, 20e-6) + O.pressure_drop(q, tube.resistance, 870.0, 20e-6)
    assert total == pytest.approx(parts, rel=1e-13)


def test_damping_coefficient_reproduces_eq13_and_the_force_law():
    geometry = O.DampingGeometry(compression=(O.Orifice(2.52e-3, 4e-3, 4),), rebound=(O.Orifice(2.14e-3, 4e-3, 3),),
                                 tube=O.Orifice(12e-3, 0.30), oil_density=870.0, oil_viscosity=20e-6)
    a1 = 0.003318
    c_com, c_reb = geometry.coefficients(a1)
    for stroke, c in (("compression", c_com), ("rebound", c_reb)):
        cd = geometry.flow_resistance(stroke)
        assert c == pytest.approx(0.1582 * a1**2.75 * 870.0 * (20e-6) ** 0.25 * cd, rel=1e-12)  # eq. (13) as printed
    # Force law of docs/model.md §1.2: the rod force A1 * dp(Q = A1 |v|) is C |v|^1.75, with the sign of damper_force.
    for v in (0.01, 0.3, 1.7):
        for stroke, c, signed_v in (("compression", c_com, -v), ("rebound", c_reb, v)):
            rod_force = a1 * O.pressure_drop(a1 * v, geometry.flow_resistance(stroke), 870.0, 20e-6)
            assert rod_force == pytest.approx(c * v**1.75, rel=1e-12)
            assert abs(damper_force(signed_v, c_com, c_reb)) == pytest.approx(rod_force, rel=1e-12)


def test_blasius_range_warning():
    geometry = O.DampingGeometry(compression=(O.Orifice(2.52e-3, 4e-3, 4),), rebound=(O.Orifice(2.14e-3, 4e-3, 3),))
    assert geometry.blasius_range_problems(0.003318, (0.3, 1.0)) == []
    slow = geometry.blasius_range_problems(0.003318, (0.01,))  # laminar: Re ~ 200
    assert slow and all("outside the Blasius range" in p for p in slow)
    fast = geometry.blasius_range_problems(0.003318, (10.0,))  # Re ~ 3e5
    assert any("compression[0]" in p for p in fast)


def test_sweep_with_orifice_geometry_feeds_the_kernel(tmp_path):
    sweep = load_sweep(ROOT / "sweeps" / "spring.toml")
    c_com, c_reb = sweep.orifices.coefficients(0.003318)
    for p in sweep.points:
        assert (p.model.c_compression, p.model.c_rebound) == (c_com, c_reb)
    assert sweep.warnings == ()
    assert "[model.orifices]" in sweep.resolved_toml()
    # The resolved TOML parses back to the same sweep (it is what the results store keeps).
    again = tmp_path / "again.toml"
    again.write_text(sweep.resolved_toml())
    assert load_sweep(again).points[0].model == sweep.points[0].model


def test_energy_per_cycle_matches_the_closed_form():
    model = Model()
    for f in (0.5, 2.0, 4.0):
        closed = damping_energy_per_cycle(model.compression_coefficient, model.rebound_coefficient, 0.05, f)
        # Independent check of the Gamma-function integral by adaptive quadrature.
        w = 2 * math.pi * f
        quad = integrate.quad(lambda t: (model.compression_coefficient if math.cos(w * t) > 0 else model.rebound_coefficient)
                              * abs(0.05 * w * math.cos(w * t)) ** 2.75, 0, 1 / f, points=[0.25 / f, 0.75 / f],
                              epsabs=0, epsrel=1e-12)[0]
        assert closed == pytest.approx(quad, rel=1e-9)
        # The sampled loop (gas spring included): the trapezoid rule on a periodic integrand
        # whose roughest part is |cos|^2.75 at the reversals converges like h^3.75; 2000 samples -> < 1e-8.
        assert loop_energy(loop_incompressible(model, 0.05, f)) == pytest.approx(closed, rel=1e-7)


def test_compressible_loop_tends_to_the_incompressible_one():
    model = Model()
    rigid = loop_incompressible(model, 0.05, 4.0)
    gaps, energies = [], []
    for beta in (1.5e9, 1.5e10, 1.5e11):
        loop = loop_compressible(model, 0.05, 4.0, beta, 1e-3, 0.5e-3, cycles=3)
        gaps.append(float(np.max(np.abs(loop["force"] - rigid["force"]))))
        energies.append(loop_energy(loop))
    # The oil's compliance is in series with the gas: the force error scales like 1/beta.
    assert gaps[0] < 0.02 * model.weight
    assert gaps[1] == pytest.approx(gaps[0] / 10, rel=0.15) and gaps[2] == pytest.approx(gaps[1] / 10, rel=0.15)
    closed = damping_energy_per_cycle(model.compression_coefficient, model.rebound_coefficient, 0.05, 4.0)
    assert abs(energies[2] / closed - 1) < 1e-3 < abs(energies[0] / closed - 1)
    # Compliant oil lets some of the stroke bypass the valves: less dissipation, never more.
    assert energies[0] < energies[1] < energies[2] < closed * (1 + 1e-6)


def test_compressible_loop_is_converged_in_the_step(monkeypatch):
    import hpsweep.spring as S

    model = Model()
    coarse = loop_energy(loop_compressible(model, 0.05, 2.0, 1.5e9, 1e-3, 0.5e-3))
    monkeypatch.setattr(S, "MAX_LOOP_STEP", S.MAX_LOOP_STEP / 4)
    fine = loop_energy(loop_compressible(model, 0.05, 2.0, 1.5e9, 1e-3, 0.5e-3))
    assert fine == pytest.approx(coarse, rel=1e-3)


def test_stiffness_curves():
    model = Model()
    x = np.linspace(-0.12, 0.12, 49)
    curves = {}
    for pc in (3e6, 5e6, 7e6):
        m = model.replace(charge_pressure=pc)
        args = (m.weight, m.area_ratio, m.gas_height, m.polytropic_exponent)
        k = gas_spring_stiffness(x, *args)
        h = 1e-6  # central differences: truncation ~ h^2 F''' / 6, relative ~1e-10 here
        fd = (gas_spring_force(x + h, *args) - gas_spring_force(x - h, *args)) / (2 * h)
        np.testing.assert_allclose(k, fd, rtol=1e-6)
        curves[pc] = k
        # Asymmetric: stiffer in compression (x > 0) than at the same rebound deflection.
        assert np.all(k[x > 0] > k[x < 0][::-1])
    # Lower charge pressure -> smaller gas height -> stiffer, at every deflection.
    assert np.all(curves[3e6] > curves[5e6]) and np.all(curves[5e6] > curves[7e6])


def test_spring_command_writes_curves_figures_and_energy(tmp_path):
    out = tmp_path / "sp"
    result = runner.invoke(app, ["spring", str(ROOT / "sweeps" / "spring.toml"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    for name in ("force_deflection.parquet", "loops.parquet", "energy.parquet", "fig4_force_deflection.png",
                 "fig5_stiffness_deflection.png", "fig6_load_deflection.png", "fig7_load_velocity.png"):
        assert (out / name).stat().st_size > 0, name
    curves = pd.read_parquet(out / "force_deflection.parquet")
    assert sorted(curves["charge_pressure"].unique()) == [3e6, 5e6, 7e6]  # from the sweep's [spring] table
    energy = pd.read_parquet(out / "energy.parquet")
    inc = energy[energy["oil"] == "incompressible"]
    np.testing.assert_allclose(inc["energy_per_cycle"], inc["closed_form_damper"], rtol=1e-7)
    assert "Energy dissipated per cycle" in result.output
    assert (out / "damper_force_velocity.png").stat().st_size > 0
    damper = pd.read_parquet(out / "damper_force_velocity.parquet")  # the ideal strut: no knee, no friction
    np.testing.assert_array_equal(damper["damper"], damper["blasius"])
    assert (damper["friction"] == 0).all()
    from hpsweep.spring import SPRING_OUTPUTS  # what it claims before writing: everything it wrote, and only that

    assert {p.name for p in out.iterdir()} - {"_spring.json"} <= set(SPRING_OUTPUTS)
    # the thermal gas's dynamic stiffness at the model's tau (default 1 s): the stroke on the closed form (the closed
    # form's own check is tests/test_as_built.py)
    assert (out / "thermal_stiffness.png").stat().st_size > 0
    thermal = pd.read_parquet(out / "thermal_stiffness.parquet")
    np.testing.assert_allclose(thermal["stiffness"], thermal["closed_form_stiffness"], rtol=1e-4)


def test_the_spring_study_draws_the_strut_as_built(tmp_path):
    """With seal friction and a rebound valve (docs/model.md §11): the damper curve bends at the knee and the total
    carries ±F_c; the incompressible loop's energy per cycle gains the friction's 4 F_c X (beside a damper that the
    valve softens, so the loop is compared with the valve's own strut without friction)."""
    from hpsweep.spring import damper_curve

    model = Model(seal_friction=500.0, friction_velocity=1e-3, blowoff_velocity_rebound=0.2)
    d = damper_curve(model)
    fast = d["velocity"] > 0.5
    assert (d.loc[fast, "damper"] < d.loc[fast, "blasius"]).all() and d["vb_rebound"].iloc[0] == 0.2
    np.testing.assert_allclose(d.loc[fast, "friction"], 500.0, rtol=1e-9)
    with_friction = loop_energy(loop_incompressible(model, 0.05, 2.0))
    without = loop_energy(loop_incompressible(model.replace(seal_friction=0.0), 0.05, 2.0))
    assert with_friction - without == pytest.approx(4 * 500.0 * 0.05, rel=1e-3)


@pytest.mark.parametrize("text,words", [
    ("[spring]\namplitud = 0.05\n", ["spring.amplitud", "did you mean 'amplitude'"]),
    ("[spring]\namplitude = 0.4\n", ["spring.amplitude", "gas-collapse"]),
    ("[spring]\nfrequencies = []\n", ["spring.frequencies", "non-empty"]),
    ("[spring]\ndeflection_min = 0.1\n", ["deflection", "contain 0"]),
    ("[model]\nc_compression = 2000.0\n[model.orifices]\ncompression = [{diameter = 2e-3, length = 4e-3}]\n"
     "rebound = [{diameter = 2e-3, length = 4e-3}]\n", ["model.c_compression", "not both"]),
    ("[model.orifices]\ncompression = [{diameter = 2e-3}]\nrebound = [{diameter = 2e-3, length = 4e-3}]\n",
     ["model.orifices.compression[0].length", "missing"]),
    ("[model.orifices]\ncompression = [{diameter = -2e-3, length = 4e-3}]\nrebound = [{diameter = 2e-3, length = 4e-3}]\n",
     ["model.orifices.compression[0].diameter", "positive"]),
    ("[model.orifices]\ncompresion = []\n", ["model.orifices.compresion", "did you mean 'compression'"]),
    ("[model]\nspring = \"linear\"\nlinear_damping = 8000.0\n", ["model.spring", "hydropneumatic"]),
])
def test_spring_bad_input_exits_2(tmp_path, text, words, exits_2):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    exits_2(path, words, ["spring", str(path), "--out", str(tmp_path / "out")])


def test_reynolds_warning_reaches_the_user(tmp_path):
    path = tmp_path / "lam.toml"
    path.write_text("[model.orifices]\noil_viscosity = 2e-3\ncompression = [{diameter = 2e-3, length = 4e-3, count = 4}]\n"
                    "rebound = [{diameter = 2e-3, length = 4e-3, count = 3}]\n[spring]\nfrequencies = [1.0]\n")
    result = runner.invoke(app, ["spring", str(path), "--out", str(tmp_path / "o")])
    assert result.exit_code == 0, result.output
    assert "warning" in result.stderr and "Blasius range" in result.stderr


def test_orifice_warnings_keep_the_deterministic_road_warning(tmp_path):
    # Both remarks reach the user: the orifice check once replaced the tuple of warnings instead of adding to it.
    path = tmp_path / "w.toml"
    path.write_text('name = "w"\n[model.orifices]\ncompression = [{diameter = 8e-3, length = 4e-3, count = 8}]\n'
                    'rebound = [{diameter = 8e-3, length = 4e-3, count = 8}]\n'
                    '[road]\nobstacle = "half_round"\nspeed = 5.0\n[run]\nduration = 5.0\nwarmup = 1.0\nseeds = 64\n')
    warnings = load_sweep(path).warnings
    assert any("the road is deterministic" in w for w in warnings)
    assert any("outside the Blasius range" in w for w in warnings)
