"""The strut as built (docs/model.md §11): seal friction, blow-off valves, fixed stops (levelling), and the hybrid
law whose components each act under their own condition.

The references are written here from the formulas of SPEC §11: the friction's energy per cycle ``4 F_c X``, the
blow-off knee ``F_d(v_b) + r_b F_d'(v_b) (|v| - v_b)``, a quarter car on a bump integrated by scipy's ``solve_ivp``
from its own equations, the statics of a strut at two loads from ``p_c H_c = p0 H0``, and the hybrid demand spelled
out per sample.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from hpsweep import Model, PitchPlane, Road, Run, simulate
from hpsweep.engine import simulate_history
from hpsweep.errors import ParameterError
from hpsweep.physics.strut import strut_force_curve

G = 9.81  # [m/s²] the paper's and the package's g (SPEC §1)


def test_the_friction_dissipates_four_fc_x_per_cycle():
    """A sinusoidal stroke ``X sin ωt`` with ``ωX = 0.5 m/s ≫ v_eps = 1 mm/s``: the strut's force minus the same
    strut's without friction does the work ``4 F_c X`` per cycle. tanh's knee costs ``~(v_eps / ωX)²`` of it (4e-6);
    the rectangle rule over 200,000 samples of a smooth integrand is exact far below that."""
    x_amp, omega, f_c = 0.05, 10.0, 750.0
    t = np.linspace(0.0, 2 * math.pi / omega, 200_001)[:-1]
    x, v = x_amp * np.sin(omega * t), x_amp * omega * np.cos(omega * t)
    work = []
    for friction in (f_c, 0.0):
        spring, damper, _ = strut_force_curve(Model(seal_friction=friction, friction_velocity=1e-3), x, -v)
        force_on_body = spring - damper  # x compression positive, v = ż_s - ż_u = -ẋ: the strut resists ẋ
        work.append(np.sum(force_on_body * v) * (t[1] - t[0]))  # the stroke's work on the strut per cycle: F_body ẋ
    assert work[0] - work[1] == pytest.approx(4 * f_c * x_amp, rel=1e-4)
    assert work[1] > 0  # the damper's share, dissipated as well


@pytest.mark.parametrize("side", ["rebound", "compression"])
def test_the_blowoff_curve_has_its_knee_and_the_blasius_law_below(side):
    """Below ``v_b`` the damper is the §1.2 law to the bit (the knee's min() changes nothing); beyond it the force is
    ``F_d(v_b) + r_b 1.75 C v_b^0.75 (|v| - v_b)``: continuous at the knee, linear beyond."""
    vb, rb = 0.25, 0.15
    model = Model(**{f"blowoff_velocity_{side}": vb}, blowoff_slope_ratio=rb)
    sign = 1.0 if side == "rebound" else -1.0
    c = model.rebound_coefficient if side == "rebound" else model.compression_coefficient
    speed = np.linspace(0.0, 2.0, 801)
    _, damper, _ = strut_force_curve(model, np.zeros_like(speed), sign * speed)
    _, plain, _ = strut_force_curve(Model(), np.zeros_like(speed), sign * speed)
    below = speed <= vb
    np.testing.assert_array_equal(damper[below], plain[below])
    expected = c * vb**1.75 + rb * 1.75 * c * vb**0.75 * (speed - vb)
    np.testing.assert_allclose(sign * damper[~below], expected[~below], rtol=1e-12)
    _, other_side, _ = strut_force_curve(model, np.zeros_like(speed), -sign * speed)
    _, other_plain, _ = strut_force_curve(Model(), np.zeros_like(speed), -sign * speed)
    np.testing.assert_array_equal(other_side, other_plain)  # the other side's valve is closed: no knee there


def _reference_quarter_car(model: Model, height: float, length: float, start: float, speed: float, t_end: float,
                           f_c: float, v_eps: float, vb_reb: float, vb_com: float, rb: float):
    """The paper's quarter car (eq. 6 gas spring, Blasius damper with blow-off knees, tanh seal friction, a linear
    tyre) over a cosine bump, from rest, by scipy's DOP853 at 1e-11: written from SPEC §1 and §11, not the package."""
    ms, mu, kt = model.sprung_mass, model.unsprung_mass, model.tyre_stiffness
    w, a, h0, r = ms * G, model.area_ratio, model.gas_height, model.polytropic_exponent
    c_reb, c_com = model.rebound_coefficient, model.compression_coefficient

    def damper(v):
        c, vb = (c_reb, vb_reb) if v >= 0 else (c_com, vb_com)
        s = abs(v)
        f = c * s**1.75 if s <= vb else c * vb**1.75 + rb * 1.75 * c * vb**0.75 * (s - vb)
        return math.copysign(f, v)

    def bump(t):
        s = speed * t - start
        return 0.5 * height * (1.0 - math.cos(2 * math.pi * s / length)) if 0.0 <= s <= length else 0.0

    # The kernel's road between step ends is linear in time (its midpoint stage reads the ends' mean, docs/model.md
    # §1.5): the reference rides the same input, so that what is compared is the strut law and the integration.
    ends = np.array([bump(k * 1e-3) for k in range(int(round(t_end / 1e-3)) + 1)])

    def road(t):
        return float(np.interp(t, 1e-3 * np.arange(ends.size), ends))

    def rates(t, y):
        zs, vs, zu, vu = y
        x, v = zu - zs, vs - vu
        f = w * ((1.0 - a * x / h0) ** (-r) - 1.0) - damper(v) - f_c * math.tanh(v / v_eps)
        return [vs, f / ms, vu, (kt * (road(t) - zu) - f) / mu]

    t_eval = np.linspace(0.0, t_end, int(round(t_end / 1e-3)) + 1)
    sol = solve_ivp(rates, (0.0, t_end), [0.0] * 4, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=t_eval,
                    max_step=2e-4)
    return sol.y[0], sol.y[2]


def test_the_kernel_runs_friction_and_blowoff_as_an_independent_integration():
    """The quarter car with seal friction and both blow-off valves over a 8 cm, 1 m cosine bump at 5 m/s: the kernel's
    trace (RK4 at 1 ms) against the reference integration.
    Both ride the same road (linear in time between step ends, as the kernel's). Without friction and valves the two
    agree to 1.2e-6 of the peak; the friction's tanh knee (``v_eps`` = 2 cm/s) and the valves' kinks cost RK4 at 1 ms
    up to 1.3e-4 (measured), so 5e-4 is allowed; a kernel without the friction and the knees misses by over 2 %."""
    f_c, v_eps, vb_reb, vb_com, rb = 900.0, 0.02, 0.15, 0.25, 0.1
    model = Model(seal_friction=f_c, friction_velocity=v_eps, blowoff_velocity_rebound=vb_reb,
                  blowoff_velocity_compression=vb_com, blowoff_slope_ratio=rb)
    road = Road(iso_class=None, obstacle="cosine_bump", obstacle_height=0.08, obstacle_length=1.0, speed=5.0)
    run = Run(duration=3.0, warmup=1.0, seeds=1)
    trace, status = simulate_history(model, road, run)
    assert status == "ok"
    start = road.speed * run.warmup + 1.0  # the obstacle's default position (docs/model.md §6)
    zs, zu = _reference_quarter_car(model, 0.08, 1.0, start, road.speed, run.duration, f_c, v_eps, vb_reb, vb_com, rb)
    peak = np.abs(zs).max()
    assert peak > 0.02
    np.testing.assert_allclose(trace.z_s.to_numpy(), zs, rtol=0, atol=5e-4 * peak)
    np.testing.assert_allclose(trace.z_u.to_numpy(), zu, rtol=0, atol=5e-4 * np.abs(zu).max())
    ideal, _ = simulate_history(Model(), road, run)
    assert np.abs(ideal.z_s.to_numpy() - zs).max() > 0.02 * peak  # the reference tells the ideal strut apart


def test_fixed_stops_move_with_the_load_and_levelling_keeps_them():
    """Statics at two loads (docs/model.md §11): the stops are placed for 3120 kg; at 4000 kg on the same charge the
    equilibrium sits ``(H0(3120 kg) - H0(4000 kg)) / a`` deeper, ``H0 = H_c p_c / p0``, so the bump stop is that much
    nearer (and the rebound stop farther) than with levelling; the strut's force at the absolute stop positions is
    the same at both loads' stop engagements. A levelling strut keeps its travels at every load."""
    heavy = Model(strut="physical", sprung_mass=4000.0, levelling=False)
    p0 = lambda m: m * G / heavy.piston_area  # noqa: E731
    h0 = lambda m: heavy.charge_gas_height * heavy.charge_pressure / p0(m)  # noqa: E731
    shift = (h0(3120.0) - h0(4000.0)) / heavy.area_ratio
    assert shift > 0.02  # a laden truck sits about 4 cm nearer its bump stop
    assert heavy.equilibrium_shift == pytest.approx(shift, rel=1e-12)
    assert heavy.bump_stop_position == pytest.approx(heavy.bump_stop_travel - shift, rel=1e-12)
    assert heavy.rebound_stop_position == pytest.approx(heavy.rebound_stop_travel + shift, rel=1e-12)
    levelled = Model(strut="physical", sprung_mass=4000.0)
    assert levelled.bump_stop_position == levelled.bump_stop_travel
    nominal = Model(strut="physical", levelling=False)
    assert nominal.equilibrium_shift == 0.0  # built for its own load
    # The bump stop engages where the kernel's law says: no stop force just before, the stop's slope just after.
    x = heavy.bump_stop_position + np.array([-1e-4, 1e-4])
    stiff, _, _ = strut_force_curve(heavy, x)
    soft, _, _ = strut_force_curve(heavy.replace(stop_stiffness=1e4), x)
    assert stiff[0] == pytest.approx(soft[0], rel=1e-12)
    assert stiff[1] - soft[1] == pytest.approx((heavy.stop_stiffness - 1e4) * 1e-4, rel=1e-6)
    # ... and in the kernel's stop_contact metric: the laden truck on fixed stops touches them more often
    run = Run(duration=10.0, warmup=2.0, seeds=4)
    loaded = simulate(heavy, Road(iso_class="E", speed=15.0), run)
    level = simulate(levelled, Road(iso_class="E", speed=15.0), run)
    assert loaded.stop_contact.mean() > level.stop_contact.mean()


def test_a_load_that_puts_the_equilibrium_beyond_a_stop_is_refused():
    """6000 kg on the stops placed for 3120 kg: the equilibrium would sit 16.6 cm deeper, beyond the 15 cm bump stop;
    stops placed for 80 kN put a 3120 kg body's equilibrium beyond the rebound stop. 5500 kg (14.9 cm) still rides."""
    with pytest.raises(ParameterError, match="model.design_load.*bump stop"):
        Model(strut="physical", sprung_mass=6000.0, levelling=False)
    with pytest.raises(ParameterError, match="model.design_load.*rebound stop"):
        Model(strut="physical", design_load=80e3, levelling=False)
    assert Model(strut="physical", sprung_mass=5500.0, levelling=False).bump_stop_position > 0
    assert Model(strut="physical", design_load=80e3).bump_stop_position == 0.150  # a levelling strut ignores it


@pytest.mark.parametrize("key, value", [("seal_friction", -1.0), ("friction_velocity", 0.0),
                                        ("blowoff_velocity_rebound", 0.0), ("blowoff_slope_ratio", 1.5),
                                        ("blowoff_slope_ratio", 0.0), ("levelling", "yes"),
                                        ("gas_law", "adiabatic"), ("heat_capacity_ratio", 0.9),
                                        ("heat_capacity_ratio", 1.8), ("thermal_time_constant", 0.0)])
def test_bad_as_built_values_exit_2_naming_the_key(tmp_path, key, value):
    from hpsweep.cli import main

    sweep = tmp_path / "s.toml"
    text = f'"{value}"' if isinstance(value, str) else repr(value)
    sweep.write_text(f"[model]\n{key} = {text}\n[run]\nduration = 2.0\nwarmup = 1.0\nseeds = 1\n")
    with pytest.raises(SystemExit) as e:
        main(["grid", str(sweep), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    assert not (tmp_path / "out").exists()


def test_a_stiff_friction_is_caught_by_the_time_step_guard():
    """``F_c / v_eps`` is a damper's slope at rest: 2e4 N over 1 mm/s on a 615 kg wheel decays at ~4e4/s, unstable for
    RK4 at 1 ms (bound 2.785)."""
    with pytest.raises(ParameterError, match="model.seal_friction"):
        simulate(Model(seal_friction=2e4, friction_velocity=1e-3), Road(), Run(duration=2.0, warmup=1.0, seeds=1))


def _hybrid_reference(vs, vu, damper_sign, c, alpha):
    """The literature's hybrid demand (SPEC §11): each component only where the damper can produce it."""
    v = vs - vu
    sky = -c * vs if vs * v > 0 else 0.0
    ground = c * vu if vu * v < 0 else 0.0
    return alpha * sky + (1 - alpha) * ground


def test_the_hybrid_demands_each_component_under_its_own_condition():
    """Samples of (ż_s, ż_u) on a grid: the package's semi-active demand equals the reference spelled out above, and
    differs from the old sum-then-clip: at alpha = 0.5 the sum is ``-(c/2) v`` (a passive linear damper) on every
    sample, the conditional hybrid is not."""
    from hpsweep.physics.control import demanded_force, semi_active_demand
    from hpsweep.physics.strut import blasius_damper_force

    c, alpha = 20e3, 0.5
    speeds = np.linspace(-1.0, 1.0, 21)
    differs = 0
    for vs in speeds:
        for vu in speeds:
            v = vs - vu
            fd = blasius_damper_force(v, 6781.6, 2533.4, math.inf, math.inf, 0.0, 0.0)
            got = semi_active_demand(vs, vu, fd, c, alpha)
            assert got == pytest.approx(_hybrid_reference(vs, vu, np.sign(fd), c, alpha), abs=1e-9)
            assert demanded_force(vs, vu, c, alpha) == pytest.approx(-0.5 * c * v, abs=1e-9)  # sum-then-clip
            differs += abs(got - demanded_force(vs, vu, c, alpha)) > 1.0
    assert differs > 100  # of the 441 samples, the conditional law departs from the linear damper on most


def test_the_kernels_hybrid_valve_follows_the_conditional_law_not_sum_then_clip():
    """In the kernel (an ideal valve, class D at 45 km/h): the scale held over each step is the one the conditional
    demand asks for at the step's start (the reference above with ``clip(|F_dem| / |F_d|, s_min, s_max)``, SPEC §7),
    on every step; sum-then-clip (``|c v / 2| / |F_d|``) would differ on many. Skyhook (alpha = 1) is unchanged bit
    for bit (its condition is the valve's own)."""
    model = Model(control="hybrid", valve_time_constant=0.0)
    road, run = Road(iso_class="D", speed=12.5), Run(duration=4.0, warmup=1.0, seeds=1)
    trace, status = simulate_history(model, road, run)
    assert status == "ok"
    vs, vu = trace.v_s.to_numpy()[:-1], trace.v_u.to_numpy()[:-1]  # the state at each step's start
    v = vs - vu
    fd = np.where(v >= 0, model.rebound_coefficient, -model.compression_coefficient) * np.abs(v) ** 1.75
    demand = np.array([_hybrid_reference(a, b, 0, model.control_gain, 0.5) for a, b in zip(vs, vu)])
    ratio = np.abs(demand) / np.maximum(np.abs(fd), 1e-300)
    wanted = np.where(demand * fd < 0, np.clip(ratio, model.scale_min, model.scale_max), model.scale_min)
    np.testing.assert_allclose(trace.valve_scale.to_numpy()[1:], wanted, rtol=1e-9)
    old = np.clip(np.abs(0.5 * model.control_gain * v) / np.maximum(np.abs(fd), 1e-300), model.scale_min,
                  model.scale_max)
    assert np.mean(np.abs(old - wanted) > 1e-3) > 0.05  # 13 % of the steps here
    sky = simulate(Model(control="skyhook"), road, run)
    weighted = simulate(Model(control="hybrid", hybrid_weight=1.0), road, run)
    np.testing.assert_array_equal(sky.ba_rms, weighted.ba_rms)


def test_as_built_keys_sweep_per_axle_and_at_their_defaults_change_nothing():
    """Every new key is a strut key: per axle on a vehicle; at its default (no friction, no valve, levelling) a
    vehicle's trajectories are bit for bit those without the key."""
    run = Run(duration=3.0, warmup=1.0, seeds=2)
    base = simulate(PitchPlane(), Road(iso_class="E"), run)
    same = simulate(PitchPlane(axle={"seal_friction": 0.0, "levelling": True, "blowoff_slope_ratio": 0.1}),
                    Road(iso_class="E"), run)
    np.testing.assert_array_equal(base.drop(columns="status").to_numpy(float), same.drop(columns="status").to_numpy(float))
    rough = simulate(PitchPlane(axle={"seal_friction": [0.0, 0.0, 1500.0]}), Road(iso_class="E"), run)
    assert (rough.sws_rms_a3 < base.sws_rms_a3).all() and (rough.sws_rms_a1 != base.sws_rms_a1).any()


def test_the_pitch_planes_kernel_without_friction_gives_the_friction_kernels_bits(monkeypatch):
    """A pitch-plane batch with F_c = 0 on every axle runs the kernel without the friction's exponential; the kernel
    with it gives the same trajectories bit for bit there (``spring - 0 tanh(.)`` is ``spring``)."""
    from hpsweep.core import pitch_kernel as pk
    from hpsweep.vehicle import run_vehicle

    vehicle, road, run = PitchPlane(axle={"strut": "physical"}), Road(iso_class="E"), Run(duration=2.0, warmup=0.5,
                                                                                        seeds=16)
    fast = run_vehicle(vehicle, road, run, 0, 16)
    monkeypatch.setattr(pk, "advance_pitch_block_no_friction", pk.advance_pitch_block)
    slow = run_vehicle(vehicle, road, run, 0, 16)
    assert fast.keys() == slow.keys()
    for name in fast:
        np.testing.assert_array_equal(fast[name], slow[name], err_msg=name)


# --- the thermal gas law (docs/model.md §11) ------------------------------------------------------------------------

def _thermal_k(omega, k_iso, gamma, tau):
    """SPEC §11's small-amplitude dynamic stiffness, written here: k_iso (1 + j w gamma tau) / (1 + j w tau)."""
    return k_iso * (1 + 1j * omega * gamma * tau) / (1 + 1j * omega * tau)


@pytest.mark.parametrize("tau", [0.3, 2.0])
def test_the_thermal_stiffness_of_a_stroke_is_the_closed_form(tau):
    """A 1 mm stroke through the kernel's laws (the temperature by RK4, the force of the strut law) against SPEC §11's
    ``k(ω)``, its loss angle and the energy per cycle ``π X² Im k``. The stroke's own nonlinearity is of order
    ``(a X / H0)² ≈ 1e-5`` (measured: 1e-5 in |k|, 2e-5 deg): 1e-4 and 1e-3 deg allowed; a law without the heat
    exchange (polytropic) misses the loss angle by degrees."""
    from hpsweep.spring import thermal_stiffness

    model = Model(gas_law="thermal", thermal_time_constant=tau)
    f = np.array([0.02, 0.1, 0.5, 2.0, 8.0])
    d = thermal_stiffness(model, frequencies=f)
    k_iso = model.sprung_mass * G * model.area_ratio / model.gas_height
    k = _thermal_k(2 * np.pi * f, k_iso, 1.4, tau)
    np.testing.assert_allclose(d.stiffness, np.abs(k), rtol=1e-4)
    np.testing.assert_allclose(d.loss_angle, np.degrees(np.angle(k)), rtol=0, atol=1e-3)
    np.testing.assert_allclose(d.energy_per_cycle, np.pi * 1e-6 * k.imag, rtol=1e-3)
    # the loss angle peaks at w tau = 1 / sqrt(gamma) with tan = (gamma - 1) / (2 sqrt(gamma)) (9.6 deg for gamma 1.4)
    peak = thermal_stiffness(model, frequencies=[1 / (2 * np.pi * tau * math.sqrt(1.4))])
    assert peak.loss_angle[0] == pytest.approx(math.degrees(math.atan(0.4 / (2 * math.sqrt(1.4)))), abs=1e-3)


def test_the_thermal_law_has_its_isothermal_and_adiabatic_limits():
    """tau -> 0 (here w tau = 6e-4) is the isothermal spring ``W a / H0``; tau = inf the adiabatic ``gamma W a / H0``,
    the polytropic spring with r = gamma, without loss."""
    from hpsweep.spring import thermal_stiffness

    model = Model()
    k_iso = model.sprung_mass * G * model.area_ratio / model.gas_height
    slow = thermal_stiffness(model.replace(thermal_time_constant=1e-3), frequencies=[0.1])
    assert slow.stiffness[0] == pytest.approx(k_iso, rel=1e-4) and abs(slow.loss_angle[0]) < 0.02
    fast = thermal_stiffness(model.replace(thermal_time_constant=math.inf, heat_capacity_ratio=1.3), frequencies=[0.1, 5])
    np.testing.assert_allclose(fast.stiffness, 1.3 * k_iso, rtol=1e-4)
    np.testing.assert_allclose(fast.loss_angle, 0.0, atol=1e-9)


def _thermal_reference(model: Model, height, length, start, speed, t_end):
    """The paper's quarter car with SPEC §11's thermal gas (``p = p0 theta / u``, ``theta' = (1 - theta)/tau - (gamma -
    1) theta u'/u``) over a cosine bump from rest, by DOP853 at 1e-11: written from SPEC §1 and §11."""
    ms, mu, kt = model.sprung_mass, model.unsprung_mass, model.tyre_stiffness
    w, a, h0 = ms * G, model.area_ratio, model.gas_height
    tau, gamma = model.thermal_time_constant, model.heat_capacity_ratio
    c_reb, c_com = model.rebound_coefficient, model.compression_coefficient
    dt = 1e-3

    def bump(t):
        s = speed * t - start
        return 0.5 * height * (1.0 - math.cos(2 * math.pi * s / length)) if 0.0 <= s <= length else 0.0

    ends = np.array([bump(k * dt) for k in range(int(round(t_end / dt)) + 1)])

    def rates(t, y):
        zs, vs, zu, vu, theta = y
        x, v = zu - zs, vs - vu
        u = 1.0 - a * x / h0
        damper = c_reb * v**1.75 if v >= 0 else -c_com * (-v) ** 1.75
        f = w * (theta / u - 1.0) - damper
        du = -(a / h0) * (vu - vs)
        road = float(np.interp(t, dt * np.arange(ends.size), ends))
        return [vs, f / ms, vu, (kt * (road - zu) - f) / mu, (1.0 - theta) / tau - (gamma - 1.0) * theta * du / u]

    sol = solve_ivp(rates, (0.0, t_end), [0.0, 0.0, 0.0, 0.0, 1.0], method="DOP853", rtol=1e-11, atol=1e-13,
                    t_eval=np.linspace(0.0, t_end, ends.size), max_step=2e-4)
    return sol.y[0], sol.y[2]


def test_the_kernel_runs_the_thermal_gas_as_an_independent_integration():
    """The quarter car with the thermal gas (tau 0.3 s, so that the heat exchange acts at the body's frequency) over an
    8 cm, 1 m cosine bump at 5 m/s: the body kernel's trace (RK4 at 1 ms) against the reference, which also shows it
    at rest before the bump (statics: the gas at its wall temperature holds the load). Allowed 1e-5 of the peak
    (RK4's error at 1 ms on this smooth law, measured 4.3e-7); the polytropic gas (r = 1.4) misses by over 2 %."""
    model = Model(gas_law="thermal", thermal_time_constant=0.3)
    road = Road(iso_class=None, obstacle="cosine_bump", obstacle_height=0.08, obstacle_length=1.0, speed=5.0)
    run = Run(duration=4.0, warmup=1.0, seeds=1)
    trace, status = simulate_history(model, road, run)
    assert status == "ok"
    start = road.speed * run.warmup + 1.0
    zs, zu = _thermal_reference(model, 0.08, 1.0, start, road.speed, run.duration)
    peak = np.abs(zs).max()
    assert peak > 0.02
    # the body kernel's trace starts at the first step's end (t = dt)
    np.testing.assert_allclose(trace.z.to_numpy(), zs[1:], rtol=0, atol=1e-5 * peak)
    np.testing.assert_allclose(trace.z_u_a1.to_numpy(), zu[1:], rtol=0, atol=1e-5 * np.abs(zu).max())
    assert np.all(trace.z.to_numpy()[trace.index < 1.1] == 0.0)  # at rest before the bump, exactly
    polytropic, _ = simulate_history(Model(), road, run)
    assert np.abs(polytropic.z_s.to_numpy() - zs).max() > 0.02 * peak


def test_an_adiabatic_thermal_gas_rides_as_the_polytropic_gas_with_r_gamma():
    """tau = inf: ``theta = u^(1 - gamma)`` solves the temperature's equation, so the thermal gas is the polytropic one
    with r = gamma; the two discretisations differ by RK4's error on the temperature only (measured 5e-5 of the BA on
    16 seeds of class D): 1e-3 per trajectory."""
    run = Run(duration=12.0, warmup=2.0, seeds=8)
    a = simulate(Model(strut="physical", gas_law="thermal", thermal_time_constant=math.inf), Road(), run)
    b = simulate(Model(strut="physical", polytropic_exponent=1.4, seat_mass=0.0), Road(), run)
    for c in ("ba_rms", "sws_rms", "dtd_rms"):
        np.testing.assert_allclose(a[c], b[c], rtol=1e-3)
    iso = simulate(Model(strut="physical", gas_law="thermal", thermal_time_constant=0.3), Road(), run)
    assert (np.abs(iso.ba_rms / a.ba_rms - 1) > 0.02).all()  # the heat exchange is not a rounding


def test_thermal_points_run_on_the_body_kernel_and_leave_the_others_bit_for_bit():
    """A batch mixing the polytropic and the thermal gas runs each point on its kernel: the polytropic point's
    trajectories are those of a batch without the thermal one, bit for bit, and carry the kind's own columns."""
    from hpsweep.engine import run_batch

    run = Run(duration=3.0, warmup=1.0, seeds=4)
    road = Road()
    alone = run_batch([(Model(), road)], run, 0, 4)
    mixed = run_batch([(Model(gas_law="thermal"), road), (Model(), road)], run, 0, 4)
    assert set(alone) == set(mixed)
    for name in alone:
        np.testing.assert_array_equal(alone[name][0], mixed[name][1])
    assert np.isfinite(mixed["ba_rms"][0]).all() and (mixed["ba_rms"][0] != mixed["ba_rms"][1]).all()


def test_the_thermal_twin_is_what_the_kernel_integrates():
    """The thermal strut's linear twin (its spring and heat-loss damper at the body's frequency) runs in the body
    kernel; its exact mean squares (:func:`hpsweep.twin.twin_of`) are its pooled mean within 4 SE (a false alarm ~6e-5
    per metric), so the control-variate estimates stay unbiased."""
    from hpsweep.twin import twin_of

    model, road, run = Model(gas_law="thermal", thermal_time_constant=0.5), Road(), Run(seeds=64, duration=40.0,
                                                                                         warmup=10.0)
    twin = twin_of(model, road, run)
    df = simulate(model, road, run)
    for name, column in (("ba_rms", "twin_ba_ms"), ("sws_rms", "twin_sws_ms"), ("dtd_rms", "twin_dtd_ms")):
        x = df[column].to_numpy()
        se = x.std(ddof=1) / math.sqrt(x.size)
        assert abs(x.mean() - twin.mean_squares[name]) < 4 * se, (name, x.mean(), twin.mean_squares[name], se)
