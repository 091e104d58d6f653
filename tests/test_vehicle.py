"""The bounce-and-pitch vehicle (docs/model.md §5): kernel and Python API against closed forms."""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from hpsweep import Model, ParameterError, Road, Run, simulate
from hpsweep.physics.gas_spring import GRAVITY
from hpsweep.vehicle import PitchPlane, default_axle_loads, run_vehicle

LINEAR = {"spring": "linear", "linear_damping": 8000.0}


def exact_pitch_plane(v: PitchPlane, road: Road) -> dict[str, float]:
    """Stationary RMS of the linear pitch-plane vehicle in the frequency domain, written out here.

    With Y_i = K_i + j w C_i and q = (Z, Theta, U_1..U_n): body, pitch and wheel equations
    -w² M Z = sum Y_i (U_i - Z - x_i Theta), -w² I Theta = sum x_i Y_i (...), -w² m_i U_i = -Y_i (...) - K_t (U_i - R_i),
    each axle's road R_i = exp(-j w tau_i) R_1 (tau_i = (x_1 - x_i)/v); mean squares integrate |H|² against the
    one-sided road PSD G(f) = G0 n0² v / (f² + f0²) of docs/model.md §1.4 (trapezoid on 0..200 Hz, 40,000 points: < 1e-4).
    """
    x = np.asarray(v.axle_positions, dtype=float)
    n = x.size
    f = np.concatenate([np.linspace(1e-4, 3.0, 20000), np.linspace(3.0, 200.0, 20001)[1:]])
    w = 2 * np.pi * f
    g = road.G0 * 0.1**2 * road.speed / (f**2 + road.f0**2)
    tau = (x[0] - x) / road.speed
    a = np.zeros((f.size, n + 2, n + 2), complex)
    b = np.zeros((f.size, n + 2), complex)
    a[:, 0, 0] = -w**2 * v.body_mass
    a[:, 1, 1] = -w**2 * v.pitch_inertia
    for i, m in enumerate(v.axles):
        y = m.effective_linear_stiffness + 1j * w * m.linear_damping
        a[:, 0, 0] += y
        a[:, 0, 1] += y * x[i]
        a[:, 0, 2 + i] -= y
        a[:, 1, 0] += x[i] * y
        a[:, 1, 1] += x[i] ** 2 * y
        a[:, 1, 2 + i] -= x[i] * y
        a[:, 2 + i, 2 + i] = -w**2 * m.unsprung_mass + y + m.tyre_stiffness
        a[:, 2 + i, 0] = -y
        a[:, 2 + i, 1] = -y * x[i]
        b[:, 2 + i] = m.tyre_stiffness * np.exp(-1j * w * tau[i])
    q = np.linalg.solve(a, b[..., None])[..., 0]
    zb, th, u = q[:, 0], q[:, 1], q[:, 2:]
    h = {"ba_rms": -w**2 * (zb + v.driver_position * th), "pitch_rms": -w**2 * th}
    for i in range(n):
        h[f"sws_rms_a{i + 1}"] = u[:, i] - zb - x[i] * th
        h[f"dtd_rms_a{i + 1}"] = u[:, i] - np.exp(-1j * w * tau[i])
    return {k: math.sqrt(np.trapezoid(np.abs(v_) ** 2 * g, f)) for k, v_ in h.items()}


@pytest.mark.parametrize("vehicle", [
    # two axles, unequal: 1.9 m ahead and 1.3 m behind the CG (lever-rule loads), heavier rear wheel
    PitchPlane(body_mass=6000.0, pitch_inertia=9000.0, axle_positions=(1.9, -1.3), driver_position=1.5,
               axle=dict(LINEAR, unsprung_mass=(500.0, 700.0))),
    # three axles with loads given (sum M g, zero moment), unequal wheels
    PitchPlane(body_mass=9360.0, pitch_inertia=2.4e4, axle_positions=(1.6, 0.0, -1.6), driver_position=1.2,
               axle_loads=(30607.2 * 0.9, 30607.2 * 1.2, 30607.2 * 0.9), axle=dict(LINEAR, unsprung_mass=(615.0, 615.0, 700.0))),
])
def test_linear_vehicle_matches_its_exact_frequency_response(vehicle, pooled):
    road = Road()
    exact = exact_pitch_plane(vehicle, road)
    out = run_vehicle(vehicle, road, Run(seeds=64, duration=80.0, warmup=10.0), 0, 64)
    for name, value in exact.items():
        rms, se = pooled(out[name])
        # 4 standard errors, plus 0.5 % for the rear axles' road, which is the front road's dt-spaced samples joined
        # linearly (it loses the content near the 500 Hz Nyquist frequency, far above every mode here).
        assert abs(rms - value) < 4 * se + 0.005 * value, (name, rms, value, se)


def test_one_axle_at_the_cg_is_the_quarter_car():
    run = Run(seeds=40, duration=20.0, warmup=5.0)
    one = run_vehicle(PitchPlane(body_mass=3120.0, axle_positions=(0.0,), driver_position=0.0), Road(), run, 0, 40)
    quarter = simulate(Model(), Road(), run)
    for name in ("ba_rms", "sws_rms", "dtd_rms", "sws_peak"):
        # The same seeds drive the same road through the same strut law: equal to rounding.
        np.testing.assert_allclose(one[name], quarter[name].to_numpy(), rtol=1e-12)
    assert (one["pitch_rms"] == 0.0).all()


def test_two_identical_axles_at_zero_wheelbase():
    run = Run(seeds=24, duration=15.0, warmup=5.0)
    twin = run_vehicle(PitchPlane(body_mass=2 * 3120.0, axle_positions=(0.0, 0.0), driver_position=0.5), Road(), run, 0, 24)
    quarter = simulate(Model(), Road(), run)
    assert (twin["pitch_rms"] == 0.0).all()
    for name in ("sws_rms", "dtd_rms"):
        for axle in ("a1", "a2"):
            np.testing.assert_allclose(twin[f"{name}_{axle}"], quarter[name].to_numpy(), rtol=1e-9)


def test_a_symmetric_vehicle_on_one_road_does_not_pitch():
    run = Run(seeds=16, duration=15.0, warmup=5.0)
    vehicle = PitchPlane(axle_positions=(1.6, 0.0, -1.6), driver_position=1.2)
    out = run_vehicle(vehicle, Road(iso_class="E"), run, 0, 16, zero_delays=True)
    assert np.nanmax(out["pitch_rms"]) < 1e-12
    for name in ("sws_rms", "dtd_rms", "sws_peak"):
        np.testing.assert_allclose(out[f"{name}_a1"], out[f"{name}_a3"], rtol=1e-12)


def test_statics():
    # Default loads: least squares to equal loads with sum M g and zero moment (two axles: the lever rule).
    loads = default_axle_loads(6000.0, (1.9, -1.3))
    assert loads.sum() == pytest.approx(6000.0 * GRAVITY, rel=1e-14)
    assert loads @ np.array([1.9, -1.3]) == pytest.approx(0.0, abs=1e-9)
    assert loads[0] == pytest.approx(6000.0 * GRAVITY * 1.3 / 3.2, rel=1e-14)
    three = PitchPlane().loads
    assert three.sum() == pytest.approx(9360.0 * GRAVITY, rel=1e-14) and three @ np.array([1.6, 0, -1.6]) == pytest.approx(0, abs=1e-9)
    with pytest.raises(ParameterError, match="model.axle_loads.*sum to M g"):
        PitchPlane(axle_loads=(30000.0, 30000.0, 30000.0))
    with pytest.raises(ParameterError, match="model.axle_loads.*zero moment"):
        PitchPlane(axle_loads=(35607.2, 30607.2, 25607.2))
    # Each axle carries its load: p0,i = W_i / A1, so H0,i = H_c p_c / p0,i (docs/model.md §1.1, §5).
    v = PitchPlane(axle_loads=(30607.2 * 0.9, 30607.2 * 1.2, 30607.2 * 0.9))
    assert v.axles[1].gas_height == pytest.approx(0.180 / 1.2, rel=1e-14)


def test_chunking_is_bit_identical():
    run = Run(seeds=40, duration=4.0, warmup=1.0)
    vehicle = PitchPlane(axle={"strut": "physical"})
    whole = run_vehicle(vehicle, Road(iso_class="E"), run, 0, 40)
    parts = [run_vehicle(vehicle, Road(iso_class="E"), run, a, b) for a, b in ((0, 7), (7, 33), (33, 40))]
    for name, values in whole.items():
        np.testing.assert_array_equal(values, np.concatenate([p[name] for p in parts]))


def test_driver_seat_comfort_and_shock_of_one_axle_at_the_cg_are_the_quarter_cars():
    # The seat filters are the quarter car's sections run on the driver-seat acceleration: with one axle at the CG
    # and the driver there, W_k, VDV, crest factor, absorbed power and peak_accel equal the quarter car's.
    run = Run(seeds=24, duration=15.0, warmup=5.0)
    one = run_vehicle(PitchPlane(body_mass=3120.0, axle_positions=(0.0,), driver_position=0.0), Road(iso_class="E"), run, 0, 24)
    quarter = simulate(Model(), Road(iso_class="E"), run)
    for name in ("wk_rms", "vdv", "crest_factor", "absorbed_power", "peak_accel"):
        np.testing.assert_allclose(one[name], quarter[name].to_numpy(), rtol=1e-12)
    off = run_vehicle(PitchPlane(), Road(), Run(seeds=16, duration=4.0, warmup=1.0, comfort=False), 0, 16)
    assert np.isnan(off["wk_rms"]).all() and (off["peak_accel"] > 0).all()


# --- the vehicle in sweep files (docs/model.md §5, §3) --------------------------------------------------------------------

VEHICLE_SWEEP = """
name = "vsmall"
[model]
vehicle = "pitch_plane"
body_mass = 9360.0
axle_positions = [1.6, 0.0, -1.6]
unsprung_mass = [615.0, 615.0, 700.0]
[road]
iso_class = "E"
[run]
duration = 3.0
warmup = 1.0
seeds = 40
[grid]
"road.speed" = [10.0, 15.0]
"model.c_compression" = [2533.4, [2533.4, 2533.4, 3000.0]]
"""


def _write(tmp_path, text):
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    return path


VEHICLE_BAD_INPUTS = [
    # statics: loads that violate the sum or the moment name the key and what they must satisfy
    ('axle_loads = [30000.0, 30000.0, 30000.0]', ["model.axle_loads", "sum to M g = 91821.6 N"]),
    ('axle_loads = [35607.2, 30607.2, 25607.2]', ["model.axle_loads", "zero moment"]),
    ('axle_loads = [45910.8, 45910.8]', ["model.axle_loads", "must list 3 loads"]),
    ('axle_positions = [-1.6, 0.0, 1.6]', ["model.axle_positions", "front first"]),
    ('axle_positions = [2.0, 1.6, 1.0]', ["model.axle_positions", "load > 0 at every axle"]),
    ('axle_positions = [1.0, 0.5, 0.0, -0.5]', ["model.axle_positions", "1 to 3 positions"]),
    ('tyre_stiffness = [6e5, 6e5]', ["model.tyre_stiffness", "list of 3"]),
    ('sprung_mass = 3120.0', ["model.sprung_mass", "model.body_mass"]),
    ('pitch_inertia = -1.0', ["model.pitch_inertia", "> 0"]),
    ('charge_pressure = [7e6, 7e6, 9.5e6]', ["model.charge_pressure", "(0, p0)", "axle 3"]),
    ('vehicle = "tank"', ["model.vehicle", "pitch_plane"]),
]


@pytest.mark.parametrize("line,words", VEHICLE_BAD_INPUTS, ids=[w[0] for w in VEHICLE_BAD_INPUTS])
def test_bad_vehicle_input_exits_2_naming_the_key(tmp_path, line, words, exits_2):
    key = line.split(" =")[0]
    text = "\n".join(row for row in VEHICLE_SWEEP.splitlines() if not row.startswith(key + " ="))
    exits_2(_write(tmp_path, text.replace('vehicle = "pitch_plane"', 'vehicle = "pitch_plane"\n' + line)
                   if key != "vehicle" else text.replace('vehicle = "pitch_plane"', line)), words)


@pytest.mark.parametrize("text,words", [
    ("[model]\nunsprung_mass = [615.0, 700.0]\n", ["model.unsprung_mass", 'vehicle = "pitch_plane"']),
    ("[model]\nbody_mass = 9000.0\n", ["model.body_mass", 'only used with model.vehicle = "pitch_plane"']),
    ('[model]\nvehicle = "pitch_plane"\n[grid]\n"model.vehicle" = ["pitch_plane"]\n', ["model.vehicle", "cannot be swept"]),
    ('[model]\nvehicle = "pitch_plane"\n[grid]\n"model.axle_positions" = [[1.6, -1.6], [1.6, 0.0, -1.6]]\n',
     ["model.axle_positions", "same number of axles"]),
])
def test_vehicle_keys_out_of_place_exit_2(tmp_path, text, words, exits_2):
    exits_2(_write(tmp_path, text), words)


def test_vehicle_sweep_columns_units_and_determinism(tmp_path):
    import pyarrow.parquet as pq

    from hpsweep.sweep import load_sweep, run_sweep

    sweep = load_sweep(_write(tmp_path, VEHICLE_SWEEP))
    one = run_sweep(sweep, tmp_path / "w1", workers=1)
    two = run_sweep(sweep, tmp_path / "w2", workers=2)
    pd.testing.assert_frame_equal(one, two, check_exact=True)  # workers and chunks (2 seed chunks) change nothing
    df = pd.read_parquet(tmp_path / "w1")
    # A grid key with a per-axle value is one column per axle; a scalar value repeats on every axle.
    assert list(df.columns[:5]) == ["point", "speed", "c_compression_a1", "c_compression_a2", "c_compression_a3"]
    assert sorted(set(df.c_compression_a3)) == [2533.4, 3000.0] and set(df.c_compression_a1) == {2533.4}
    for column in ("pitch_rms", "sws_rms_a1", "dtd_rms_a3", "sws_peak_a2", "tyre_load_rms_a1", "absorbed_power"):
        assert df[column].notna().all(), column
    # The unsuffixed stroke columns are the worst axle.
    np.testing.assert_array_equal(df.sws_rms, df[["sws_rms_a1", "sws_rms_a2", "sws_rms_a3"]].max(axis=1))
    schema = pq.read_schema(next((tmp_path / "w1").glob("part-*.parquet")))
    assert schema.field("c_compression_a2").metadata[b"unit"] == b"N (s/m)^1.75"
    assert schema.field("pitch_rms").metadata[b"unit"] == b"rad/s^2"
    assert schema.field("sws_rms_a3").metadata[b"unit"] == b"m"
    # Every row is what the Python API gives for that point and seed range, bit for bit.
    p = sweep.points[3]
    direct = run_vehicle(p.model, p.road, p.run, 0, 40)
    rows = df[df.point == 3].sort_values("seed")
    for name in ("ba_rms", "pitch_rms", "sws_rms_a3", "absorbed_power"):
        np.testing.assert_array_equal(rows[name].to_numpy(), direct[name])
    assert p.model.axle_value("c_compression", 2) == 3000.0 and p.model.axle_value("c_compression", 0) == 2533.4


def test_limit_speed_of_a_vehicle_is_judged_at_the_drivers_seat(tmp_path):
    from hpsweep.limit import Criterion, limit_study
    from hpsweep.sweep import load_sweep

    text = VEHICLE_SWEEP.replace('"model.c_compression" = [2533.4, [2533.4, 2533.4, 3000.0]]\n', "")
    sweep = load_sweep(_write(tmp_path, text), seeds=16)
    study = limit_study(sweep, Criterion("wk-rms", 1.0), speeds=(2.0, 30.0))
    limits, evals = study.frames()
    assert limits.status[0] == "found"
    # Each evaluation is the vehicle's driver-seat W_k RMS at that speed (not a quarter car's), pooled over the seeds
    # with the vehicle's linear twin as control variates (docs/model.md §1.6): the regression estimate on every twin
    # column, with the twin's exact mean squares at that speed.
    from hpsweep.metrics import twin_column
    from hpsweep.stats import control_variate_rms
    from hpsweep.twin import twin_of

    p = sweep.points[0]
    for e in evals.itertuples():
        road = p.road.replace(speed=e.speed)
        out = run_vehicle(p.model, road, p.run, 0, 16)
        mu = twin_of(p.model, road, p.run).mean_squares
        controls = np.column_stack([out[twin_column(m)] for m in mu])
        estimate, _ = control_variate_rms(out["wk_rms"], controls, list(mu.values()))
        assert e.estimate == pytest.approx(estimate, rel=1e-9)
        assert e.estimate != pytest.approx(float(np.sqrt(np.mean(out["wk_rms"] ** 2))), rel=1e-6)  # not the plain one
    lo = evals[evals.estimate < 1.0].speed.max()
    hi = evals[evals.estimate > 1.0].speed.min()
    assert lo < limits.limit_speed[0] < hi


def test_vehicle_history_is_the_batch_trajectory(tmp_path):
    # The history runs the batch kernel one step per call: its seat acceleration is the batch's bit for bit, and
    # the metrics recomputed from its columns are the batch's per-trajectory values (to summation rounding).
    from hpsweep.vehicle import seat_acceleration, vehicle_history

    vehicle = PitchPlane(axle={"strut": "physical", "unsprung_mass": (615.0, 615.0, 700.0)})
    road, run = Road(iso_class="E", speed=15.0), Run(seeds=4, duration=4.0, warmup=1.0)
    hist, status = vehicle_history(vehicle, road, run, seed=2)
    assert status == "ok" and len(hist) == run.n_steps
    np.testing.assert_array_equal(hist.a_seat.to_numpy(), seat_acceleration(vehicle, road, run, range(4))[:, 2])
    batch = run_vehicle(vehicle, road, run, 0, 4)
    sampled = hist.iloc[run.warmup_steps:]  # rows are t = dt .. T; the sampled steps end after the warm-up
    assert float(np.sqrt(np.mean(sampled.a_seat**2))) == pytest.approx(batch["ba_rms"][2], rel=1e-12)
    for a in (1, 2, 3):
        x = sampled[f"x_a{a}"].to_numpy()
        assert float(np.sqrt(np.mean(x**2))) == pytest.approx(batch[f"sws_rms_a{a}"][2], rel=1e-12)
        assert float(np.abs(x).max()) == batch[f"sws_peak_a{a}"][2]
    # The pitch is the difference of the front and rear body points over the wheelbase (rigid body).
    front = hist.z_u_a1 - hist.x_a1
    rear = hist.z_u_a3 - hist.x_a3
    np.testing.assert_allclose((front - rear) / 3.2, hist.theta, atol=1e-12)
    from typer.testing import CliRunner

    from hpsweep.cli import app

    sweep = _write(tmp_path, VEHICLE_SWEEP)
    result = CliRunner().invoke(app, ["simulate", str(sweep), "--point", "1", "--seed", "3", "--out", str(tmp_path / "t")])
    assert result.exit_code == 0, result.output
    saved = pd.read_parquet(tmp_path / "t" / "vsmall-point1-seed3.parquet")
    assert {"t", "a_seat", "theta", "z_r_a2", "x_a3", "strut_force_a1"} <= set(saved.columns)


# --- measured profiles and obstacles under the vehicle (docs/model.md §6) -------------------------------------------------


def _profile_file(tmp_path, length=400.0, spacing=0.05, seed=3):
    rng = np.random.default_rng(seed)
    x = np.arange(0.0, length, spacing)
    z = np.cumsum(rng.standard_normal(x.size)) * 2e-3
    z -= np.convolve(z, np.ones(401) / 401, mode="same")  # keep it a road: no drift
    path = tmp_path / "profile.csv"
    pd.DataFrame({"distance": x, "elevation": z}).to_csv(path, index=False)
    return str(path)


@pytest.mark.parametrize("road_kind", ["obstacle", "profile"])
def test_one_axle_at_the_cg_is_the_quarter_car_on_a_deterministic_road(tmp_path, road_kind):
    # The front road in the ring buffer is the quarter car's random + deterministic road, step for step:
    # every column, the shock column included, equals the quarter car's.
    if road_kind == "obstacle":
        road = Road(iso_class="D", obstacle="half_round", obstacle_height=0.08, speed=5.0)
    else:
        road = Road(iso_class=None, profile=_profile_file(tmp_path), speed=10.0, contact_length=0.3)
    run = Run(seeds=20, duration=8.0, warmup=2.0)
    one = run_vehicle(PitchPlane(body_mass=3120.0, axle_positions=(0.0,), driver_position=0.0), road, run, 0, 20)
    quarter = simulate(Model(), road, run)
    for name in ("ba_rms", "sws_rms", "dtd_rms", "sws_peak", "peak_accel", "wk_rms", "tyre_load_rms"):
        np.testing.assert_allclose(one[name], quarter[name].to_numpy(), rtol=1e-12, err_msg=name)


def test_the_rear_axles_meet_the_obstacle_later_by_their_delay():
    # Three axles over a step without random road: the road under axle i reaches half the step tau_i = (x_1 - x_i)/v
    # after the front's (the front's road is sampled every dt, each axle's read from it by linear interpolation,
    # so the crossings agree to a step), and each wheel climbs once its road has.
    from hpsweep.vehicle import vehicle_history

    vehicle = PitchPlane(axle_positions=(1.6, 0.0, -1.6), driver_position=1.2)
    road = Road(iso_class=None, obstacle="step", obstacle_height=0.05, obstacle_position=3.0, speed=4.0)
    hist, status = vehicle_history(vehicle, road, Run(seeds=1, duration=12.0, warmup=0.5), seed=0)
    assert status == "ok"
    t = hist.index.to_numpy()
    crossed = [t[np.argmax(hist[f"z_r_a{a}"].to_numpy() > 0.025)] for a in (1, 2, 3)]
    assert crossed[0] == pytest.approx(3.0 / 4.0, abs=1e-3)  # the front reaches the step at 3 m / 4 m/s
    for a, tau in ((1, 1.6 / 4.0), (2, 3.2 / 4.0)):
        assert crossed[a] - crossed[0] == pytest.approx(tau, abs=1.5e-3), (a, crossed)
        climbed = t[np.argmax(hist[f"z_u_a{a + 1}"].to_numpy() > 0.025)]
        assert crossed[a] < climbed < crossed[a] + 0.1
    # Before the front's step the body is at rest; 10 s after the last wheel climbed it, the heave has settled
    # 50 mm up (the pitch still rocks by ~0.01 rad: the |v|^1.75 damper has no damping left at small speeds).
    assert np.abs(hist.theta.to_numpy()[t < 0.74]).max() < 1e-12
    assert hist.z.iloc[-1] == pytest.approx(0.05, abs=3e-3)


def test_a_vehicle_sweep_on_a_measured_profile(tmp_path, exits_2):
    # The profile must be long enough for the run plus the front-to-rear distance (9.5 s x 4 m/s = 38 m would fit the
    # quarter car on this 40 m profile, + 3.2 m does not); the sweep then runs and
    # its seeds start at different offsets (different rows).
    from hpsweep.sweep import load_sweep, run_sweep

    profile = _profile_file(tmp_path, length=40.0)
    text = (f'name = "vprof"\n[model]\nvehicle = "pitch_plane"\n[road]\nprofile = "{profile}"\nspeed = 4.0\n'
            '[run]\nduration = 9.5\nwarmup = 1.0\nseeds = 4\n')
    exits_2(_write(tmp_path, text), ["road.profile", "front to rear axle 3.2 m"])
    path = _write(tmp_path, text.replace("duration = 9.5", "duration = 5.0"))
    frame = run_sweep(load_sweep(path), tmp_path / "o", workers=1)
    assert len(frame) == 4 and frame.status.eq("ok").all() and frame.ba_rms.nunique() == 4


def test_strut_kinds_and_springs_per_axle():
    # Each axle takes its own strut kind and spring law (docs/model.md §4 per axle): on class F the physical struts reach
    # their stops and the tyres leave the ground; the paper strut (no stops, a tyre that can pull) never reports a
    # stop; the linear spring has no top-out. The per-axle Models carry exactly what was asked.
    vehicle = PitchPlane(axle={"strut": ("physical", "paper", "physical"),
                               "spring": ("hydropneumatic", "hydropneumatic", "linear"),
                               "linear_damping": (None, None, 8000.0)})
    kinds = [(m.strut, m.spring) for m in vehicle.axles]
    assert kinds == [("physical", "hydropneumatic"), ("paper", "hydropneumatic"), ("physical", "linear")]
    out = run_vehicle(vehicle, Road(iso_class="F", speed=15.0), Run(seeds=16, duration=10.0, warmup=2.0), 0, 16)
    assert (out["status"] == 0).all()
    assert np.nanmean(out["stop_contact_a1"]) > 0 and (out["stop_contact_a2"] == 0).all()
    assert (out["top_out_a3"] == 0).all()  # the linear spring has no x_top (-inf)
    assert np.nanmean(out["lift_off_a1"]) > 0


@settings(max_examples=500, deadline=None, derandomize=True)  # fixed examples: the same cases in every run
@given(st.floats(500.0, 5e4), st.lists(st.floats(-4.0, 4.0), min_size=2, max_size=3, unique=True))
def test_default_loads_satisfy_the_statics_for_any_layout(mass, positions):
    # Sum M g and zero moment about the CG to rounding, for any axle layout (the least-squares construction must not
    # trade one condition against the other); two axles: the lever rule, W_1 = M g (-x_2) / (x_1 - x_2).
    x = np.array(sorted(positions, reverse=True))
    assume(x[0] > 0.05 and x[-1] < -0.05)  # the CG between the front and the rear axle (else a load turns negative)
    loads = default_axle_loads(mass, x)
    total = mass * GRAVITY
    assert loads.sum() == pytest.approx(total, rel=1e-12)
    assert abs(loads @ x) <= 1e-10 * total * np.abs(x).max()
    if x.size == 2:
        assert loads[0] == pytest.approx(total * -x[1] / (x[0] - x[1]), rel=1e-10, abs=1e-9 * total)


def test_the_committed_vehicle_limits_lie_inside_the_swept_speed_range():
    from hpsweep.sweep import load_sweep

    # The headline of the vehicle study: its limit searches run over the grid's own speeds, so a limit found lies
    # inside what was simulated, and the flagship study is on the physical strut.
    import tomllib
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    sweep = load_sweep(root / "sweeps" / "vehicle.toml")
    speeds = sweep.grid["road.speed"]
    assert all(p.model.axles[0].strut == "physical" for p in sweep.points)
    limits = pd.read_csv(root / "results" / "vehicle-limit" / "limits.csv")
    found = limits[limits.status == "found"]
    assert not found.empty and found.limit_speed.between(min(speeds), max(speeds)).all()
    assert set(limits.status) <= {"found", "above"}  # none exceeds the criterion at the lowest speed
    manifest = tomllib.loads(__import__("json").loads((root / "results" / "vehicle" / "_manifest.json").read_text())["sweep_toml"])
    assert manifest["model"]["strut"] == "physical"
