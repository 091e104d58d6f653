"""The controlled strut (docs/model.md §7): identities with the passive strut, closed forms of the linear active
strut, the semi-active valve's constraints and lag, the per-axle controller of the vehicle, and bad input."""

import math

import numpy as np
import pandas as pd
import pytest
from scipy import linalg

from hpsweep import Model, Road, Run, simulate, simulate_history
from hpsweep.engine import run_batch
from hpsweep.params import ParameterError, PitchPlane
from hpsweep.coefficients import ControlCoefficients
from hpsweep.physics.control import controller_update, first_order_lag, semi_active_scale
from hpsweep.vehicle import run_vehicle

RUN = Run(seeds=20, duration=4.0, warmup=1.0)
ROUGH = Road(iso_class="E")
NEW = ("valve_scale_mean", "damper_power", "actuator_power", "actuator_force_rms")


def _same(a: pd.DataFrame, b: pd.DataFrame):
    """Bit-identical frames (NaN where the other is NaN)."""
    assert list(a.columns) == list(b.columns)
    for c in a.columns:
        if c == "status":
            assert (a[c].astype(str) == b[c].astype(str)).all()
        else:
            np.testing.assert_array_equal(a[c].to_numpy(), b[c].to_numpy(), err_msg=c)


@pytest.mark.parametrize("precision", ["float64", "float32"])
@pytest.mark.parametrize("base", [Model(), Model(strut="physical"), Model(spring="linear", linear_damping=8000.0)],
                         ids=["paper", "physical", "linear"])
def test_a_controller_that_cannot_act_is_the_passive_strut_bit_for_bit(base, precision):
    # scale_min = scale_max = 1 pins the valve at 1, and an active strut with no gain adds F_a = 0: both run the
    # controlled kernel, whose force is spring - s damper + F_a; 1 x and x + 0 are exact, so every number is the
    # passive kernel's, in every column, the new ones included (valve 1, no actuator).
    run = RUN.replace(precision=precision)
    passive = simulate(base, ROUGH, run)
    assert (passive.valve_scale_mean == 1.0).all() and (passive.actuator_power == 0.0).all()
    assert (passive.damper_power > 0.0).all()
    for controlled in (base.replace(control="skyhook", scale_min=1.0, scale_max=1.0),
                       base.replace(control="active", control_gain=0.0)):
        _same(simulate(controlled, ROUGH, run), passive)


def test_a_passive_point_in_a_controlled_batch_is_the_passive_point():
    # A batch with a controlled point runs the controlled kernel for all its points (common random numbers).
    run = RUN
    alone = run_batch([(Model(), ROUGH)], run, 0, run.seeds)
    mixed = run_batch([(Model(control="skyhook"), ROUGH), (Model(), ROUGH)], run, 0, run.seeds)
    for name, values in alone.items():
        np.testing.assert_array_equal(mixed[name][1], values[0], err_msg=name)
    assert not np.array_equal(mixed["ba_rms"][0], alone["ba_rms"][0])


def _linear_active_exact(model: Model, road: Road, alpha: float) -> dict[str, float]:
    """Stationary RMS and means of the linear quarter car with an ideal active force
    F_a = -alpha c ż_s + (1 - alpha) c ż_u on the body (-F_a on the wheel), by a Lyapunov solve written out here."""
    ms, mu, kt = model.sprung_mass, model.unsprung_mass, model.tyre_stiffness
    ks, cs, c = model.effective_linear_stiffness, model.linear_damping, model.control_gain
    lam = 2 * math.pi * road.f0
    fa = np.array([0.0, -alpha * c, 0.0, (1 - alpha) * c, 0.0])  # F_a as a row over X = (z_s, v_s, z_u, v_u, z_r)
    strut = np.array([-ks, -cs, ks, cs, 0.0])  # the passive strut's force on the body
    a = np.array([
        [0, 1, 0, 0, 0],
        (strut + fa) / ms,
        [0, 0, 0, 1, 0],
        (-(strut + fa) + np.array([0, 0, -kt, 0, kt])) / mu,
        [0, 0, 0, 0, -lam],
    ], dtype=float)
    b = np.zeros((5, 1))
    b[4, 0] = 2 * math.pi * 0.1 * math.sqrt(road.G0 * road.speed / 2)
    p = linalg.solve_continuous_lyapunov(a, -b @ b.T)
    v = np.array([0, 1, 0, -1, 0.0])  # strut velocity v_s - v_u
    rows = {"ba_rms": (strut + fa) / ms, "sws_rms": np.array([-1, 0, 1, 0, 0.0]), "dtd_rms": np.array([0, 0, 1, 0, -1.0]),
            "actuator_force_rms": fa}
    out = {k: math.sqrt(r @ p @ r) for k, r in rows.items()}
    out["actuator_power"] = float(fa @ p @ v)  # E[F_a v]
    out["damper_power"] = float(cs * (v @ p @ v))  # E[C_s v²]
    return out


# Active groundhook pushes the body with the wheel's velocity: beyond c = 1.87e4 N s/m it destabilises this car
# (an eigenvalue of the linear system crosses zero), so it is checked at 5e3.
@pytest.mark.parametrize("alpha,gain", [(1.0, 2e4), (0.0, 5e3)], ids=["skyhook", "groundhook"])
def test_the_linear_car_with_an_ideal_active_force_matches_lyapunov(alpha, gain, pooled):
    model = Model(spring="linear", linear_damping=4000.0, control="active", hybrid_weight=alpha, control_gain=gain,
                  valve_time_constant=0.0)
    road = Road()
    exact = _linear_active_exact(model, road, alpha)
    # The force is held over each 1 ms step (half a step behind the state on average: a phase of 0.003-0.03 rad at
    # these 1-10 Hz modes). The actuator's power is the held force's work over each step; sampled as F_a v at the
    # step ends instead, skyhook's was 2.7 % (5 SE) off. Measured at dt = 1 ms and 0.25 ms: every column within 2.4 SE.
    df = simulate(model, road, Run(seeds=128, duration=100.0, warmup=20.0))
    assert (df.status == "ok").all()
    for c in ("ba_rms", "sws_rms", "dtd_rms", "actuator_force_rms"):
        rms, se = pooled(df[c])
        # 4 standard errors: a false alarm has probability ~6e-5 per metric.
        assert abs(rms - exact[c]) < 4 * se, (c, rms, exact[c], se)
    for c in ("actuator_power", "damper_power"):
        values = df[c].to_numpy()
        se = values.std(ddof=1) / math.sqrt(values.size)
        assert abs(values.mean() - exact[c]) < 4 * se, (c, values.mean(), exact[c], se)
    # Skyhook takes energy out of the body: its actuator absorbs power on average; groundhook too, from the wheel.
    assert exact["actuator_power"] < 0


@pytest.mark.parametrize("law", ["skyhook", "groundhook", "hybrid"])
@pytest.mark.parametrize("base", [Model(), Model(spring="linear", linear_damping=8000.0)], ids=["gas", "linear"])
def test_a_semi_active_valve_only_dissipates_and_stays_in_its_range(base, law):
    model = base.replace(control=law, scale_min=0.2, scale_max=4.0, control_gain=5e4)
    df = simulate(model, ROUGH, RUN)
    assert (df.status == "ok").all()
    assert (df.damper_power >= 0.0).all() and (df.actuator_power == 0.0).all() and (df.actuator_force_rms == 0).all()
    assert ((df.valve_scale_mean >= 0.2) & (df.valve_scale_mean <= 4.0)).all()
    assert df.valve_scale_mean.std() > 0  # the valve moves
    hist, status = simulate_history(model, ROUGH, RUN, seed=3)
    assert status == "ok"
    # The damper's force on the body is -damper_force: it never has the sign of +v, and the scale stays in range.
    assert (hist.damper_force * hist.v >= 0.0).all()
    assert hist.valve_scale.between(0.2, 4.0).all() and hist.valve_scale.nunique() > 10
    assert (hist.actuator_force == 0.0).all()


def test_the_semi_active_law():
    # Same sign of F_dem and -F_d: as much of F_dem as the valve's range gives; opposite sign or v = 0: s_min.
    assert semi_active_scale(-300.0, 100.0, 0.5, 6.0) == 3.0
    assert semi_active_scale(-3000.0, 100.0, 0.5, 6.0) == 6.0
    assert semi_active_scale(-10.0, 100.0, 0.5, 6.0) == 0.5
    assert semi_active_scale(300.0, 100.0, 0.5, 6.0) == 0.5
    assert semi_active_scale(300.0, 0.0, 0.5, 6.0) == 0.5
    assert first_order_lag(1.0, 3.0, 0.0) == 3.0 and first_order_lag(1.0, 3.0, math.exp(-1.0)) == pytest.approx(
        3.0 - 2.0 * math.exp(-1.0), rel=1e-15)
    # The controller: skyhook on a body moving up at 0.1 m/s with a rebounding damper asks for s = c 0.1 / F_d.
    cp = ControlCoefficients(semi=1.0, gain=2e4, alpha=1.0, s_min=0.3, s_max=6.0, force_limit=math.inf, decay=0.0)
    assert controller_update(1.0, 0.0, 0.1, -0.1, 1000.0, cp) == (2.0, 0.0)


def test_the_valve_reaches_63_percent_of_a_step_after_one_time_constant():
    # Start at rest with the body rising and the wheel falling: skyhook with a huge gain demands s_max at once, and
    # keeps demanding it while v and ż_s stay positive (checked). The valve starts at clip(1, s_min, s_max) = 1.
    from hpsweep.core import kernel
    from hpsweep.engine import pack_point

    tau, dt = 0.010, 1e-4
    model = Model(control="skyhook", control_gain=1e9, scale_min=1.0, scale_max=3.0, valve_time_constant=tau)
    prm = pack_point(model, Road(iso_class=None, roughness=0.0), dt)
    n = 200
    out = np.empty((n + 1, kernel.N_TRACE))
    assert kernel.trace(np.array([0.0, 0.1, 0.0, -0.1]), np.zeros(n + 1), np.zeros(n), prm, dt, out) == kernel.OK
    channel = {c: i for i, c in enumerate(kernel.TRACE_CHANNELS)}
    s, v, vs = out[:, channel["valve_scale"]], out[:, channel["v"]], out[:, channel["v_s"]]
    assert (v[:n] > 0).all() and (vs[:n] > 0).all()
    k = round(tau / dt)  # after one time constant
    assert s[0] == 1.0
    assert (s[k] - 1.0) / (3.0 - 1.0) == pytest.approx(1 - math.exp(-1), rel=1e-12)
    assert (s[2 * k] - 1.0) / 2.0 == pytest.approx(1 - math.exp(-2), rel=1e-12)


def test_the_active_force_limit_and_lag():
    model = Model(control="active", control_gain=1e5, actuator_force_limit=2e3, valve_time_constant=0.0)
    hist, status = simulate_history(model, ROUGH, RUN, seed=1)
    assert status == "ok" and hist.actuator_force.abs().max() == 2e3  # saturates, never beyond
    assert (hist.valve_scale == 1.0).all()
    df = simulate(model, ROUGH, RUN)
    assert (df.actuator_force_rms <= 2e3).all() and (df.actuator_force_rms > 1e3).all()


@pytest.mark.parametrize("control", [dict(control="skyhook"), dict(control="groundhook", valve_time_constant=0.0),
                                     dict(control="hybrid", strut="physical"),
                                     dict(control="active", actuator_force_limit=5e3)],
                         ids=["skyhook", "groundhook", "hybrid-physical", "active"])
def test_the_vehicle_with_one_axle_at_the_cg_has_the_quarter_cars_controller(control):
    run = Run(seeds=16, duration=6.0, warmup=2.0)
    one = run_vehicle(PitchPlane(body_mass=3120.0, axle_positions=(0.0,), driver_position=0.0, axle=control), ROUGH,
                      run, 0, 16)
    quarter = simulate(Model(**control), ROUGH, run)
    for name in ("ba_rms", "sws_rms", "dtd_rms", *NEW):
        # The same seeds, the same road, the same strut and controller laws on the body point above the axle.
        np.testing.assert_allclose(one[name], quarter[name].to_numpy(), rtol=1e-12, atol=1e-12, err_msg=name)
        np.testing.assert_allclose(one[f"{name}_a1"] if f"{name}_a1" in one else one[name], one[name], rtol=0)


def test_the_vehicle_controls_each_axle_and_sums_their_powers():
    run = Run(seeds=16, duration=4.0, warmup=1.0)
    truck = PitchPlane(axle={"control": ("skyhook", "passive", "active"), "actuator_force_limit": 4e3})
    out = run_vehicle(truck, ROUGH, run, 0, 16)
    assert (out["valve_scale_mean_a2"] == 1.0).all() and (out["actuator_force_rms_a2"] == 0.0).all()
    assert (out["actuator_force_rms_a1"] == 0.0).all() and (out["valve_scale_mean_a3"] == 1.0).all()
    assert (out["valve_scale_mean_a1"] != 1.0).all() and (out["actuator_force_rms_a3"] > 0).all()
    np.testing.assert_allclose(out["damper_power"], out["damper_power_a1"] + out["damper_power_a2"]
                               + out["damper_power_a3"], rtol=1e-12)
    np.testing.assert_allclose(out["actuator_power"], out["actuator_power_a3"], rtol=1e-12)
    np.testing.assert_allclose(out["actuator_force_rms"], out["actuator_force_rms_a3"], rtol=0)
    # The passive vehicle's numbers do not depend on whether the controlled kernel ran them.
    passive = run_vehicle(PitchPlane(), ROUGH, run, 0, 16)
    same = run_vehicle(PitchPlane(axle={"control": "active", "control_gain": 0.0}), ROUGH, run, 0, 16)
    for name, values in passive.items():
        np.testing.assert_array_equal(same[name], values, err_msg=name)


@pytest.mark.parametrize("kwargs,key", [
    (dict(control="semi"), "model.control"),
    (dict(control="skyhook", scale_min=2.0, scale_max=1.0), "model.scale_min"),
    (dict(control_gain=-1.0), "model.control_gain"),
    (dict(valve_time_constant=-0.01), "model.valve_time_constant"),
    (dict(hybrid_weight=1.5), "model.hybrid_weight"),
    (dict(scale_min=0.0), "model.scale_min"),
    (dict(actuator_force_limit=0.0), "model.actuator_force_limit"),
])
def test_bad_control_parameters_name_the_key(kwargs, key):
    with pytest.raises(ParameterError) as e:
        Model(**kwargs)
    assert e.value.key == key


def _write(tmp_path, text):
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\n[run]\nseeds = 16\nduration = 2.0\nwarmup = 1.0\n' + text)
    return path


@pytest.mark.parametrize("text,words", [
    ("[model]\ncontrol_gain = 3e4\n", ["model.control_gain", "model.control", "controlled strut"]),
    ('[model]\ncontrol = "passive"\n[grid]\n"model.scale_max" = [4.0, 6.0]\n',
     ["grid.model.scale_max", "model.control"]),
    ('[model]\ncontrol = "skyhook"\nscale_min = 2.0\nscale_max = 1.0\n', ["model.scale_min", "model.scale_max"]),
    ('[model]\ncontrol = "skyhook"\ncontrol_gain = -5.0\n', ["model.control_gain", ">= 0"]),
    ('[model]\ncontrol = "hybrid"\nvalve_time_constant = "-5 ms"\n', ["model.valve_time_constant", ">= 0"]),
    ('[model]\ncontrol = "sky"\n', ["model.control", "skyhook"]),
])
def test_bad_control_input_exits_2_naming_the_key(tmp_path, text, words, exits_2):
    exits_2(_write(tmp_path, text), words)


def test_control_can_be_swept_on_common_seeds(tmp_path):
    from hpsweep.sweep import make_sweep, run_sweep

    sweep = make_sweep("c", model={"control_gain": "30 kN s/m"}, run={"seeds": 16, "duration": 3.0, "warmup": 1.0},
                       grid={"model.control": ["passive", "skyhook", "groundhook"]})
    frame = run_sweep(sweep, tmp_path / "c")
    assert set(frame.control) == {"passive", "skyhook", "groundhook"} and (frame.status == "ok").all()
    by = frame.groupby("control")
    assert by.valve_scale_mean.mean()["passive"] == 1.0
    assert by.ba_rms.mean()["skyhook"] < by.ba_rms.mean()["passive"]
    # The passive points are what a passive sweep gives, bit for bit (their chunks ran the controlled kernel).
    alone = simulate(Model(), Road(), Run(seeds=16, duration=3.0, warmup=1.0))
    np.testing.assert_array_equal(frame[frame.control == "passive"].sort_values("seed").ba_rms.to_numpy(),
                                  alone.ba_rms.to_numpy())


def test_a_sweep_compiles_both_kernels_before_its_workers_fork(tmp_path, monkeypatch):
    # The first chunk of this sweep is passive; the controlled kernel must still be compiled (or loaded) before the
    # fork, so that workers inherit it instead of each compiling it.
    from hpsweep.sweep import executors, make_sweep, run_sweep

    warmed = []
    real = executors.warm_up
    monkeypatch.setattr(executors, "warm_up", lambda model, road, run, on_slow=None: (warmed.append(model.control),
                                                                                    real(model, road, run, on_slow)))
    grid = {"model.control": ["passive", "skyhook"], "model.damping_scale": [1.0, 2.0, 3.0, 4.0, 5.0]}
    run_sweep(make_sweep("w", run={"seeds": 16, "duration": 1.0, "warmup": 0.5}, grid=grid), tmp_path / "w", workers=2)
    assert warmed == ["passive", "skyhook"]
