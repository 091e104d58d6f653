"""The published equations (docs/model.md §1.1-1.4) and the kernel's forces against them."""

import numpy as np
import pytest

from hpsweep import Model, Road, Run, simulate_history
from hpsweep.physics import (
    ISO_8608_ROUGHNESS,
    damper_force,
    gas_height,
    gas_spring_force,
    gas_spring_stiffness,
    linearised_stiffness,
    road_psd,
    road_sigma,
    static_pressure,
)

PAPER = Model()


def test_static_pressure_and_stiffness_match_spec():
    # docs/model.md §1.1: p0 = 9.22 MPa (the paper prints 9.21), k_s ~ 124 kN/m at 7 MPa; rounding of the printed values.
    assert static_pressure(3120.0, 0.003318) == pytest.approx(9.22e6, abs=0.005e6)
    assert PAPER.gas_stiffness == pytest.approx(124e3, rel=0.005)
    f_body = np.sqrt(PAPER.gas_stiffness / PAPER.sprung_mass) / (2 * np.pi)
    assert f_body == pytest.approx(1.0, abs=0.01)


def test_gas_height_is_isothermal_in_charge_pressure():
    # docs/model.md §1.1: H_c is defined so that H0 = 0.180 m at 7 MPa under 3120 kg (one rounding of H_c p_c / p0 at most).
    assert PAPER.charge_gas_height == pytest.approx(0.23720, abs=5e-6)
    assert PAPER.gas_height == pytest.approx(0.180, rel=1e-15)
    p0 = static_pressure(3120.0, 0.003318)
    assert gas_height(3.5e6, PAPER.charge_gas_height, p0) == pytest.approx(0.090, rel=1e-15)
    # Isothermal charging: p_c H_c = p0 H0.
    assert Model(charge_pressure=4e6).gas_height * p0 == pytest.approx(4e6 * PAPER.charge_gas_height, rel=1e-15)


@pytest.mark.parametrize("mass", [2000.0, 3120.0, 4500.0])
def test_gas_height_falls_with_the_load_and_body_frequency_rises_as_sqrt_mass(mass):
    # Same accumulator (H_c, p_c), heavier body: p0 = m g / A1 grows, so H0 = H_c p_c / p0 ~ 1/m and
    # k_s = m g r a / H0 ~ m²; the body frequency sqrt(k_s / m) ~ sqrt(m) (docs/model.md §1.1).
    ref = Model(charge_pressure=3e6)
    m = Model(charge_pressure=3e6, sprung_mass=mass)
    assert m.gas_height * mass == pytest.approx(ref.gas_height * 3120.0, rel=1e-14)
    assert m.gas_stiffness / ref.gas_stiffness == pytest.approx((mass / 3120.0) ** 2, rel=1e-14)
    f_body = np.sqrt(m.gas_stiffness / mass)
    assert f_body / np.sqrt(ref.gas_stiffness / 3120.0) == pytest.approx(np.sqrt(mass / 3120.0), rel=1e-14)


def test_compression_stiffens_the_spring():
    x = np.linspace(-0.15, 0.15, 301)  # rebound (x < 0) to compression
    k = gas_spring_stiffness(x, PAPER.weight, PAPER.area_ratio, PAPER.gas_height, 1.4)
    assert np.all(np.diff(k) > 0)
    f = gas_spring_force(x, PAPER.weight, PAPER.area_ratio, PAPER.gas_height, 1.4)
    assert np.all(np.diff(f) > 0)
    # Asymmetry: 100 mm of compression adds more force than 100 mm of rebound removes.
    f0 = PAPER.weight
    fc, fr = gas_spring_force(np.array([0.1, -0.1]), f0, PAPER.area_ratio, PAPER.gas_height, 1.4)
    assert fc - f0 > f0 - fr


def test_stiffness_is_the_derivative_of_force():
    x = np.linspace(-0.12, 0.12, 49)
    h = 1e-6
    args = (PAPER.weight, PAPER.area_ratio, PAPER.gas_height, 1.4)
    fd = (gas_spring_force(x + h, *args) - gas_spring_force(x - h, *args)) / (2 * h)
    # Central difference error ~ h² F''' / 6 ~ 1e-7 relative; round-off ~ 1e-16 F / h ~ 1e-9 relative.
    np.testing.assert_allclose(gas_spring_stiffness(x, *args), fd, rtol=1e-6)
    assert linearised_stiffness(*args) == pytest.approx(gas_spring_stiffness(0.0, *args), rel=1e-15)


def test_lower_charge_pressure_is_stiffer():
    ks = [Model(charge_pressure=p).gas_stiffness for p in (7e6, 5e6, 3e6)]
    assert ks[0] < ks[1] < ks[2]


def test_gas_volume_collapse_gives_infinite_force():
    x_collapse = PAPER.gas_height / PAPER.area_ratio
    assert gas_spring_force(x_collapse, PAPER.weight, PAPER.area_ratio, PAPER.gas_height, 1.4) == np.inf


def test_damper_is_asymmetric_blasius():
    v = np.array([-0.5, -0.1, 0.0, 0.1, 0.5])
    f = damper_force(v, 2533.4, 6781.6)
    np.testing.assert_allclose(f, [-2533.4 * 0.5**1.75, -2533.4 * 0.1**1.75, 0.0, 6781.6 * 0.1**1.75, 6781.6 * 0.5**1.75])


def test_iso_classes_and_road_sigma():
    assert ISO_8608_ROUGHNESS["D"] == pytest.approx(1024e-6)
    assert ISO_8608_ROUGHNESS["H"] == pytest.approx(262144e-6)
    # docs/model.md §1.4: class D, 45 km/h, f0 = 0.125 Hz: sigma = 40.1 mm (printed to 0.1 mm).
    assert road_sigma(1024e-6, 12.5, 0.125) == pytest.approx(0.0401, abs=0.00005)
    # The PSD integrates to the variance: int_0^inf G0 n0² v/(f²+f0²) df = pi G0 n0² v / (2 f0).
    from scipy.integrate import quad

    var, _ = quad(lambda f: road_psd(f, 1024e-6, 12.5, 0.125), 0, np.inf)
    assert var == pytest.approx(road_sigma(1024e-6, 12.5, 0.125) ** 2, rel=1e-8)


def test_kernel_forces_match_the_equations():
    # The kernel evaluates eq. (6) and the damper with its own vectorisable pow;
    # along a real trajectory it must agree with the numpy transcription to round-off.
    model = Model(charge_pressure=3e6)
    hist, status = simulate_history(model, Road(iso_class="E"), Run(duration=5.0, warmup=1.0), seed=1)
    assert status == "ok"
    # Eq. (6) and docs/model.md §1.2 transcribed here with numpy's power, independently of hpsweep.physics.strut.
    u = 1.0 - model.area_ratio * hist.x.to_numpy() / model.gas_height
    gas = model.weight * u**-1.4 - model.weight
    np.testing.assert_allclose(hist.spring_force, gas, rtol=1e-13, atol=1e-13 * model.weight)
    v = hist.v.to_numpy()
    damper = np.where(v >= 0, model.rebound_coefficient, -model.compression_coefficient) * np.abs(v) ** 1.75
    np.testing.assert_allclose(hist.damper_force, damper, rtol=1e-13, atol=1e-9)
    # Newton: m_s a_s = F_spring - F_d.
    np.testing.assert_allclose(model.sprung_mass * hist.a_s, hist.spring_force - hist.damper_force, rtol=1e-12, atol=1e-8)
