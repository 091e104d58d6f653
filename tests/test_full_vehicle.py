"""The whole vehicle on two tracks (docs/model.md §9): the five checks of SPEC §9 that this kernel answers, its input
checks, and the default coherence's source.

The references are written here, independently of the package: the pitch plane (its own kernel), the frequency-domain
response of the linear vehicle built from its energy (mass, stiffness and damping matrices), Welch spectra of the
generated tracks against the §1.4 PSD and ``c(n)``, and the isotropic road's coherence (scipy.special.k1).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from hpsweep import FullVehicle, PitchPlane, Road, Run, simulate
from hpsweep.errors import ParameterError
from hpsweep.full_vehicle import full_history, run_full
from hpsweep.physics.road import road_psd

G = 9.80665


def test_identical_tracks_reproduce_the_pitch_plane_with_no_roll():
    """Check (1): a symmetric vehicle on identical tracks (rho = 1, n_c = inf), the driver on the centre line, is the
    pitch plane with half the body per side: every trajectory's metrics to 1e-9 (the two kernels sum the same forces in
    another order), and no roll (it stays at rounding, far below the pitch)."""
    run = Run(duration=3.0, warmup=1.0, seeds=16)
    road = Road(iso_class="E", coherence_wavenumber="inf")
    half = PitchPlane(axle={"strut": "physical", "control": "skyhook"})
    whole = FullVehicle(body_mass=2 * half.body_mass, pitch_inertia=2 * half.pitch_inertia, driver_offset=0.0,
                        axle={"strut": "physical", "control": "skyhook"})
    a, b = simulate(whole, road, run), simulate(half, road, run)
    assert (a.status == "ok").all()
    for column in ("ba_rms", "wk_rms", "absorbed_power", "pitch_rms", "peak_accel", "sws_rms", "dtd_rms",
                   "valve_scale_mean"):
        np.testing.assert_allclose(a[column], b[column], rtol=1e-9, err_msg=column)
    np.testing.assert_allclose(a.damper_power, 2 * b.damper_power, rtol=1e-9)  # both sides' dampers
    for axle in (1, 2, 3):
        for side in "lr":
            np.testing.assert_allclose(a[f"sws_rms_a{axle}{side}"], b[f"sws_rms_a{axle}"], rtol=1e-9)
            np.testing.assert_allclose(a[f"dtd_rms_a{axle}{side}"], b[f"dtd_rms_a{axle}"], rtol=1e-9)
    assert (a.roll_rms < 1e-9 * a.pitch_rms).all()
    assert (a.seat_travel_rms == 0).all()


# --- check (2): the linear vehicle against its exact stationary RMS -------------------------------------------------
def _linear_reference(vehicle: FullVehicle, road: Road, k: float, c: float, kt: float, mu: float) -> dict:
    """The stationary RMS of the linear whole vehicle from the frequency domain, ``sqrt(∫ H S H* df)`` over the wheel
    inputs with the axles' delays and the tracks' cross-spectrum ``c(n) G(f)`` (one-sided), built here from the
    vehicle's energy: DOFs ``z, θ, φ, z_s, z_u,w``; each strut ``k (z_u - p_w)²/2``, each tyre ``K_t (z_u - z_r)²/2``,
    each bar ``k_arb (φ - (z_uL - z_uR)/B)²/2``, the seat ``k_s (z_s - p_d)²/2`` (and the same for the dampers)."""
    n_ax = vehicle.n_axles
    nw = 2 * n_ax
    x = np.repeat(vehicle.axle_positions, 2)
    y = np.tile([0.5, -0.5], n_ax) * np.repeat(vehicle.track_widths, 2)
    n = 4 + nw
    ms = vehicle.seat_mass or 0.0
    xd, yd = vehicle.driver_position, vehicle.driver_offset
    mass = np.diag([vehicle.body_mass - ms, vehicle.pitch_inertia - ms * xd**2, vehicle.roll_inertia - ms * yd**2,
                    ms if ms else 1.0, *([mu] * nw)])
    kk, cc = np.zeros((n, n)), np.zeros((n, n))

    def add(matrix, gain, vector):
        matrix += gain * np.outer(vector, vector)

    for w in range(nw):
        a = np.zeros(n)
        a[4 + w], a[:3] = 1.0, [-1.0, -x[w], -y[w]]
        add(kk, k, a)
        add(cc, c, a)
        e = np.zeros(n)
        e[4 + w] = 1.0
        add(kk, kt, e)
    for i, (karb, b) in enumerate(zip(vehicle.anti_roll_stiffnesses, vehicle.track_widths)):
        a = np.zeros(n)
        a[2], a[4 + 2 * i], a[5 + 2 * i] = 1.0, -1.0 / b, 1.0 / b
        add(kk, karb, a)
    seat = np.zeros(n)
    seat[3], seat[:3] = 1.0, [-1.0, -xd, -yd]
    if ms:
        add(kk, vehicle.seat_stiffness, seat)
        add(cc, vehicle.seat_damping, seat)
    else:  # a rigid seat: no DOF of its own (pinned by a unit spring, read at the driver's point)
        e = np.zeros(n)
        e[3] = 1.0
        add(kk, 1.0, e)
    f = np.concatenate([np.linspace(1e-3, 2.0, 4000), np.geomspace(2.0, 200.0, 6000)[1:]])
    v = road.speed
    tau = np.repeat((vehicle.axle_positions[0] - np.asarray(vehicle.axle_positions)) / v, 2)
    side = np.tile([0, 1], n_ax)
    g = road.G0 * 0.1**2 * v / (f**2 + road.f0**2)  # the §1.4 one-sided PSD in time frequency [m²/Hz]
    coh = road.track_correlation / (1.0 + (f / v / road.coherence_wavenumber) ** 2)
    outputs = {"seat_accel": None, "pitch_accel": None, "roll_accel": None, "sws_a1l": None, "sws_a2r": None,
               "dtd_a1l": None, "dtd_a3r": None}
    squares = {name: np.zeros(f.size) for name in outputs}
    for i, fi in enumerate(f):
        om = 2 * math.pi * fi
        b = np.zeros((n, nw), dtype=complex)
        for w in range(nw):
            b[4 + w, w] = kt * np.exp(-1j * om * tau[w])  # the wheel's input: its track, delayed
        h = np.linalg.solve(kk - om**2 * mass + 1j * om * cc, b)
        s = np.where(side[:, None] == side[None, :], 1.0, coh[i]) * g[i]  # the tracks' (real) cross-spectra
        rows = {"seat_accel": -om**2 * (h[3] if ms else h[0] + xd * h[1] + yd * h[2]),
                "pitch_accel": -om**2 * h[1], "roll_accel": -om**2 * h[2],
                "sws_a1l": h[4] - (h[0] + x[0] * h[1] + y[0] * h[2]),
                "sws_a2r": h[7] - (h[0] + x[3] * h[1] + y[3] * h[2])}
        e1 = np.zeros(nw, dtype=complex)
        e1[0] = np.exp(-1j * om * tau[0])
        e5 = np.zeros(nw, dtype=complex)
        e5[5] = np.exp(-1j * om * tau[5])
        rows["dtd_a1l"] = h[4] - e1
        rows["dtd_a3r"] = h[9] - e5
        for name, r in rows.items():
            squares[name][i] = np.real(r @ s @ r.conj())
    return {name: math.sqrt(np.trapezoid(sq, f)) for name, sq in squares.items()}


@pytest.mark.slow
@pytest.mark.parametrize("seated", [False, True])
def test_linear_vehicle_matches_its_frequency_domain_rms(seated):
    """Check (2): the linear vehicle (linear strut and tyre) on coherent tracks (rho = 0.8, n_c = 0.15 cycles/m) with
    a driver off the centre line: the Monte Carlo RMS (pooled mean squares of 32 trajectories of 22 s) within 4 standard
    errors of the exact stationary RMS; rigid seat and no bars, then a suspended seat with stops far out and an anti-roll
    bar on two axles. The SE of an RMS is ``se(mean square) / (2 RMS)`` over the independent trajectories."""
    k, c, kt, mu = 200e3, 8e3, 600e3, 615.0
    seat = dict(seat_mass=90.0, seat_stiffness=9e3, seat_damping=500.0, seat_travel=1.0) if seated else {}
    vehicle = FullVehicle(axle={"spring": "linear", "linear_stiffness": k, "linear_damping": c, "tyre_stiffness": kt,
                                "unsprung_mass": mu}, anti_roll_stiffness=[2e5, 0.0, 1e5] if seated else 0.0,
                          driver_offset=0.6, **seat)
    road = Road(iso_class="D", speed=15.0, track_correlation=0.8, coherence_wavenumber=0.15)
    run = Run(duration=24.0, warmup=2.0, seeds=32, comfort=False)
    frame = simulate(vehicle, road, run)
    assert (frame.status == "ok").all()
    ref = _linear_reference(vehicle, road, k, c, kt, mu)
    for column, name in (("ba_rms", "seat_accel"), ("pitch_rms", "pitch_accel"), ("roll_rms", "roll_accel"),
                         ("sws_rms_a1l", "sws_a1l"), ("sws_rms_a2r", "sws_a2r"), ("dtd_rms_a1l", "dtd_a1l"),
                         ("dtd_rms_a3r", "dtd_a3r")):
        ms = frame[column].to_numpy() ** 2
        rms = math.sqrt(ms.mean())
        se = ms.std(ddof=1) / math.sqrt(ms.size) / (2 * rms)
        assert abs(rms - ref[name]) < 4 * se, (column, rms, ref[name], se)
    if seated:
        assert frame.seat_travel_rms.mean() > 0 and (frame.seat_stop_contact == 0).all()


# --- check (3): the generated tracks --------------------------------------------------------------------------------
def _tracks(road: Road, seconds: float, dt: float) -> np.ndarray:
    """The left and right tracks under the front axle of 16 trajectories, ``[2, steps, 16]``: read from the kernel's
    ring buffers, which hold the last ``n_hist`` samples (a vehicle 50 m long keeps 4 s of them)."""
    vehicle = FullVehicle(axle_positions=[25.0, -25.0], body_mass=12480.0, pitch_inertia=2e6, driver_position=0.0,
                          driver_offset=0.0)
    run = Run(duration=seconds, warmup=dt, dt=dt, seeds=16, comfort=False)
    n = round(seconds / dt)
    out = np.empty((2, n, 16))
    block = round(4.0 / dt)

    def keep(step, accel, work, rings):
        steps = accel.shape[0]
        n_hist = rings.shape[1]
        for j in range(steps):  # slot (k mod n_hist) holds step k
            out[:, step + j] = rings[:, (step + j + 1) % n_hist]

    run_full(vehicle, road, run, 0, 16, record=keep, block=block)
    return out


@pytest.mark.slow
def test_the_tracks_have_the_road_psd_and_the_coherence():
    """Check (3): Welch spectra of 16 x 400 s of both tracks against the §1.4 PSD and their co-spectrum against
    ``c(n) S``. Averaged over bands of bins, the PSD's relative standard error is ``1/sqrt(segments x lanes x bins)``;
    the bounds are 5 of them, and 0.05 absolute on the coherence (its estimate's SE is below 0.01 here)."""
    from scipy import signal

    dt = 0.004
    road = Road(iso_class="D", speed=10.0, track_correlation=0.7, coherence_wavenumber=0.1)
    z = _tracks(road, 400.0, dt)
    nper = 4096
    f, pl = signal.welch(z[0], fs=1 / dt, nperseg=nper, axis=0)
    _, pr = signal.welch(z[1], fs=1 / dt, nperseg=nper, axis=0)
    _, plr = signal.csd(z[0], z[1], fs=1 / dt, nperseg=nper, axis=0)
    pl, pr, co = pl.mean(axis=1), pr.mean(axis=1), np.real(plr).mean(axis=1)
    g = road_psd(f, road.G0, road.speed, road.f0)
    n = f / road.speed
    k_eff = 16 * (2 * z.shape[1] / nper - 1)
    for lo, hi in ((0.2, 0.5), (0.5, 1.0), (1.0, 2.0), (2.0, 5.0)):  # Hz: 0.02-0.5 cycles/m at 10 m/s
        band = (f >= lo) & (f < hi)
        bins = band.sum()
        for p in (pl, pr):
            assert abs(p[band].mean() / g[band].mean() - 1) < 5 / math.sqrt(k_eff * bins), (lo, p[band].mean(), g[band].mean())
        expected = (road.track_correlation / (1 + (n[band] / road.coherence_wavenumber) ** 2) * g[band]).mean()
        assert abs(co[band].mean() / np.sqrt(pl[band].mean() * pr[band].mean())
                   - expected / g[band].mean()) < 0.05, (lo, co[band].mean(), expected)


def test_the_default_coherence_is_the_isotropic_roads_for_a_two_metre_track():
    """docs/model.md §9: the isotropic road of waviness 2 (Kamash & Robson 1978) has the coherence
    ``x K_1(x)``, ``x = 2 pi n B``; for B = 2 m it falls to one half at n_c = 0.1 cycles/m, the default's (within 1 %)."""
    from scipy.optimize import brentq
    from scipy.special import k1

    b = 2.0
    half = brentq(lambda n: 2 * math.pi * n * b * k1(2 * math.pi * n * b) - 0.5, 0.01, 1.0)
    assert abs(half / Road().coherence_wavenumber - 1) < 0.01, half


# --- check (4): a one-sided bump ------------------------------------------------------------------------------------
def test_a_left_side_bump_rolls_the_body_left_side_up_first():
    """Check (4): a 10 cm cosine bump under the left wheels only (no random road): the body's first roll is positive
    (left side up), and the right wheels' struts move far less than the left's."""
    road = Road(iso_class=None, obstacle="cosine_bump", obstacle_height=0.10, obstacle_length=0.5, obstacle_side="left",
                speed=5.0)
    run = Run(duration=3.0, warmup=0.5, seeds=1)
    frame, status = full_history(FullVehicle(anti_roll_stiffness=1e5), road, run)
    assert status == "ok"
    moved = frame.phi[frame.phi.abs() > 1e-5]
    assert moved.iloc[0] > 0, moved.head()
    assert frame.x_a1l.abs().max() > 3 * frame.x_a1r.abs().max()
    right = simulate(FullVehicle(), road.replace(obstacle_side="right"), run)
    left = simulate(FullVehicle(), road, run)
    assert left.sws_peak_a1l.iloc[0] == pytest.approx(right.sws_peak_a1r.iloc[0], rel=1e-6)  # the mirror image


def _two_track_csv(path, d, left, right):
    path.write_text("distance,left,right\n" + "".join(f"{a!r},{b!r},{c!r}\n" for a, b, c in zip(d.tolist(), left.tolist(), right.tolist())))
    return str(path)


def test_a_two_track_profile_drives_each_side_and_mirrors_the_roll(tmp_path):
    """A ``distance,left,right`` profile: equal columns are the one-column profile bit for bit (the right track reads
    its own table of the same numbers); a random left track beside a flat right one rolls the symmetric vehicle, and
    swapping the columns mirrors it: heave and pitch identical, roll negated, each wheel's stroke its mirror wheel's.
    A kernel that read the left column for both tracks (or swapped them) fails the second half."""
    rng = np.random.default_rng(5)
    d = 0.05 * np.arange(4001)
    bumpy = np.cumsum(rng.normal(0.0, 2e-3, d.size))
    bumpy -= np.linspace(bumpy[0], bumpy[-1], d.size)  # no drift across the 200 m
    flat = np.zeros_like(d)
    one = tmp_path / "one.csv"
    one.write_text("distance,elevation\n" + "".join(f"{a!r},{b!r}\n" for a, b in zip(d.tolist(), bumpy.tolist())))
    run = Run(duration=4.0, warmup=1.0, seeds=2)
    vehicle = FullVehicle(driver_offset=0.0, anti_roll_stiffness=5e4)
    same = dict(iso_class=None, speed=10.0, profile_offset=5.0)
    a, _ = full_history(vehicle, Road(profile=str(one), **same), run)
    b, _ = full_history(vehicle, Road(profile=_two_track_csv(tmp_path / "same.csv", d, bumpy, bumpy), **same), run)
    np.testing.assert_array_equal(a.to_numpy(), b.to_numpy())
    left, _ = full_history(vehicle, Road(profile=_two_track_csv(tmp_path / "l.csv", d, bumpy, flat), **same), run)
    right, _ = full_history(vehicle, Road(profile=_two_track_csv(tmp_path / "r.csv", d, flat, bumpy), **same), run)
    assert left.phi.abs().max() > 1e-3  # it rolls (rad)
    np.testing.assert_allclose(right.phi, -left.phi, atol=1e-9 * left.phi.abs().max())
    np.testing.assert_allclose(right.z, left.z, atol=1e-9 * left.z.abs().max())
    np.testing.assert_allclose(right.x_a2r, left.x_a2l, atol=1e-9 * left.x_a2l.abs().max())


def test_a_two_track_profile_is_refused_on_a_one_track_vehicle(tmp_path):
    d = 0.1 * np.arange(2001)
    path = _two_track_csv(tmp_path / "two.csv", d, np.zeros_like(d), np.zeros_like(d))
    for model in (PitchPlane(), None):
        with pytest.raises(ParameterError, match="road.profile"):
            simulate(model or __import__("hpsweep").Model(), Road(iso_class=None, profile=path, profile_offset=0.0),
                     Run(duration=2.0, warmup=0.5, seeds=1))
    sweep = tmp_path / "s.toml"
    sweep.write_text('[model]\nvehicle = "pitch_plane"\n[road]\nprofile = "two.csv"\nprofile_offset = 0.0\n'
                     '[run]\nduration = 2.0\nwarmup = 0.5\nseeds = 1\n')
    from hpsweep.cli import main
    with pytest.raises(SystemExit) as e:
        main(["grid", str(sweep), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    assert not (tmp_path / "out").exists()


# --- bad input ------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("section, key, value", [
    ("model", "track_width", 0.0), ("model", "track_width", -2.0), ("model", "axle_positions", [3, 2, 1, 0, -1, -2, -3]),
    ("road", "coherence_wavenumber", 0.0), ("road", "coherence_wavenumber", -0.1), ("road", "track_correlation", 1.2),
    ("road", "track_correlation", -0.1), ("model", "seat_stiffness", 8e3), ("model", "seat_damping", 400.0),
    ("model", "driver_offset", 1.5), ("model", "driver_position", 9.0), ("road", "obstacle_side", "middle"),
])
def test_bad_whole_vehicle_input_exits_2_naming_the_key(tmp_path, section, key, value):
    """SPEC §9's checks: one message naming the key and exit status 2 from the command line."""
    from hpsweep.cli import app
    from typer.testing import CliRunner

    model = {"vehicle": "full", key: value} if section == "model" else {"vehicle": "full"}
    lines = ["[model]", *(f"{k} = {v!r}".replace("'", '"') for k, v in model.items())]
    lines += ["[road]", 'iso_class = "D"'] + ([f"{key} = {value!r}".replace("'", '"')] if section == "road" else [])
    lines += ["[run]", "duration = 2.0", "warmup = 1.0", "seeds = 1"]
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n")
    result = CliRunner().invoke(app, ["grid", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    assert f"{section}.{key}" in result.output, result.output
    assert "Traceback" not in result.output


def test_two_track_keys_are_refused_on_one_track_vehicles():
    for model in (PitchPlane(), None):
        from hpsweep import Model

        with pytest.raises(ParameterError, match="road.obstacle_side"):
            simulate(model or Model(), Road(obstacle="step", obstacle_side="left"), Run(duration=1.0, warmup=0.5, seeds=1))


def test_a_stiff_seat_is_the_rigid_seat_and_the_seat_shares_the_body():
    """A suspended seat: the struts carry the same loads (the seat is part of the body mass), and a stiff one (40 Hz,
    damping ratio 0.3) rides as the rigid seat on the same seeds. Its transmissibility at a ratio r = f / 40 Hz is
    ``sqrt((1 + (0.6 r)²) / ((1 - r²)² + (0.6 r)²))``: below 0.5 % under 3 Hz, where BA, pitch, roll and SWS live
    (pooled within 2 %), and up to 6 % at the wheel hop's 10 Hz, which W_k weights (within 5 %)."""
    run = Run(duration=12.0, warmup=2.0, seeds=16)
    road = Road(iso_class="E", speed=15.0)
    rigid = FullVehicle()
    m = 100.0
    k = m * (2 * math.pi * 40.0) ** 2
    stiff = FullVehicle(seat_mass=m, seat_stiffness=k, seat_damping=2 * 0.3 * math.sqrt(k * m))
    assert [w.sprung_mass for w in stiff.axles] == [w.sprung_mass for w in rigid.axles]
    a, b = simulate(rigid, road, run), simulate(stiff, road, run)
    for column, bound in (("ba_rms", 0.02), ("pitch_rms", 0.02), ("roll_rms", 0.02), ("sws_rms", 0.02),
                          ("wk_rms", 0.05)):
        ratio = math.sqrt((b[column] ** 2).mean() / (a[column] ** 2).mean())
        assert abs(ratio - 1) < bound, (column, ratio)
    assert 0 < b.seat_travel_rms.mean() < 1e-3 and (b.seat_stop_contact == 0).all()  # (no stops: travel inf)
    with pytest.raises(ParameterError, match="model.seat_damping"):
        FullVehicle(seat_mass=100.0, seat_stiffness=1e4)


# --- check (5): the linear twin ---------------------------------------------------------------------------------------
def test_the_twins_exact_values_on_identical_tracks_are_the_pitch_planes():
    """The whole vehicle's exact twin values (the frequency domain of the sampled system, stationary) against the pitch
    plane's (exact over the sampled steps, in the time domain: hpsweep.twin.vehicle_sampled_mean_squares) on identical
    tracks with half the body per side: two independent computations of one quantity, within 1e-6 (the quadrature's
    error is about 2e-8, the transient's share after 20 s below 1e-9)."""
    from hpsweep.twin import twin_of

    run = Run(duration=60.0, warmup=20.0)
    road = Road(iso_class="E", coherence_wavenumber="inf")
    half = PitchPlane(axle={"strut": "physical"})
    whole = FullVehicle(body_mass=2 * half.body_mass, pitch_inertia=2 * half.pitch_inertia, driver_offset=0.0,
                        axle={"strut": "physical"})
    a, b = twin_of(whole, road, run).mean_squares, twin_of(half, road, run).mean_squares
    for name, value in b.items():
        assert a[name + "l" if name[-1].isdigit() else name] == pytest.approx(value, rel=1e-6), name
    assert "roll_rms" not in a  # nothing rolls it: rounding only (1e-17), which is no control (hpsweep.twin.twin_of)


@pytest.mark.slow
def test_the_kernels_twin_columns_match_the_twins_exact_values():
    """Check (5): on coherent tracks with a seat, anti-roll bars and the driver off the centre line, the pooled twin
    columns of 64 trajectories (the kernel's linear twin, RK4 on the model's roads) within 4 standard errors of the
    exact expectations, and the control-variate estimates they give lie within the plain ones' CIs, tighter. (With a
    warm-up of 5 s the start's transient would bias the stationary values by 1e-3: hpsweep.twin gives none then.)"""
    from hpsweep.stats import summarize
    from hpsweep.twin import twin_of

    assert twin_of(FullVehicle(), Road(), Run(duration=25.0, warmup=5.0)) is None
    vehicle = FullVehicle(axle={"strut": "physical"}, anti_roll_stiffness=[2e5, 0.0, 1e5], seat_mass=100.0,
                          seat_stiffness=8883.0, seat_damping=565.0)
    road = Road(iso_class="E", speed=15.0, track_correlation=0.9, coherence_wavenumber=0.1)
    run = Run(duration=40.0, warmup=20.0, seeds=64)  # the twin's roll decays at 0.4 /s: 20 s leave it a 1e-8 share
    frame = simulate(vehicle, road, run)
    exact = twin_of(vehicle, road, run).mean_squares
    for column, name in (("twin_ba_ms", "ba_rms"), ("twin_pitch_ms", "pitch_rms"), ("twin_roll_ms", "roll_rms"),
                         ("twin_wk_ms", "wk_rms"), ("twin_ap_ms", "absorbed_power"), ("twin_sws_ms_a1l", "sws_rms_a1l"),
                         ("twin_sws_ms_a3r", "sws_rms_a3r"), ("twin_dtd_ms_a2r", "dtd_rms_a2r")):
        values = frame[column].to_numpy()
        se = values.std(ddof=1) / math.sqrt(values.size)
        assert abs(values.mean() - exact[name]) < 4 * se, (column, values.mean(), exact[name], se)
    frame.insert(0, "point", 0)
    row = summarize(frame, ["point"], twins={0: exact}).iloc[0]
    for metric in ("ba_rms", "roll_rms", "absorbed_power"):
        assert row[f"{metric}_ci"] < row[f"{metric}_plain_ci"]
        assert abs(row[metric] - row[f"{metric}_plain"]) < row[f"{metric}_plain_ci"]


def test_limit_speed_runs_on_the_whole_vehicle():
    """``limit-speed`` through the vehicle contract: the seat's 6 W speed on class E is found inside the range with an
    interval, and on identical tracks with the driver on the centre line it is the pitch plane's, evaluation for
    evaluation (the same trajectories to 1e-9)."""
    from hpsweep.limit import Criterion, limit_speed

    run = Run(duration=8.0, warmup=2.0, seeds=8)
    road = Road(iso_class="E", cutoff_frequency=None, cutoff_wavenumber=0.01, coherence_wavenumber="inf")
    half = PitchPlane()
    whole = FullVehicle(body_mass=2 * half.body_mass, pitch_inertia=2 * half.pitch_inertia, driver_offset=0.0)
    criterion = Criterion.parse("absorbed-power=6")
    a = limit_speed(whole, road, run, criterion, 5.0, 40.0, tolerance=0.5)
    b = limit_speed(half, road, run, criterion, 5.0, 40.0, tolerance=0.5)
    assert a.status == "found" and 5.0 < a.speed < 40.0 and a.half_width > 0
    assert a.speed == pytest.approx(b.speed, rel=1e-9)


# --- the seat on every vehicle kind ---------------------------------------------------------------------------------
def test_a_rigid_seat_on_the_body_kernel_is_the_quarter_car_and_the_pitch_plane():
    """``seat_mass = 0`` (a rigid seat, so that a grid can compare both) runs the quarter car and the pitch plane on the
    body kernel, as its one-track case: their own kernels' metrics and twin columns per trajectory to 1e-9, and the
    seat's columns beside them (zero)."""
    from hpsweep import Model

    run = Run(duration=3.0, warmup=1.0, seeds=16)
    road = Road(iso_class="E")
    for plain, seated in ((Model(strut="physical"), Model(strut="physical", seat_mass=0.0)),
                          (PitchPlane(axle={"control": "skyhook"}), PitchPlane(axle={"control": "skyhook"}, seat_mass=0.0))):
        a, b = simulate(plain, road, run), simulate(seated, road, run)
        assert set(b.columns) == set(a.columns) | {"seat_travel_rms", "seat_stop_contact"}
        for column in a.columns:
            if column not in ("seed", "status"):
                np.testing.assert_allclose(b[column], a[column], rtol=1e-9, atol=1e-300, err_msg=column)
        assert (b.seat_travel_rms == 0).all()


@pytest.mark.slow
def test_the_seat_on_the_quarter_car_matches_its_frequency_domain_rms_and_its_twin():
    """The linear quarter car with a seat (linear strut and tyre, the seat 1.2 Hz, damping ratio 0.3) against its
    exact stationary RMS from the frequency domain, written here: the seat's acceleration, the suspension deflection
    and the seat's travel within 4 standard errors of 64 trajectories; and the twin's exact mean square of the seat's
    acceleration against the kernel's twin column, within 4 of theirs."""
    from hpsweep import Model
    from hpsweep.twin import twin_of

    k, c, kt, mu, ms_, m = 200e3, 8e3, 600e3, 615.0, 80.0, 3120.0
    ks = ms_ * (2 * math.pi * 1.2) ** 2
    cs = 2 * 0.3 * math.sqrt(ks * ms_)
    model = Model(spring="linear", linear_stiffness=k, linear_damping=c, seat_mass=ms_, seat_stiffness=ks, seat_damping=cs)
    road = Road(iso_class="D", speed=15.0)
    run = Run(duration=42.0, warmup=20.0, seeds=64, comfort=False)
    frame = simulate(model, road, run)
    f = np.concatenate([np.linspace(1e-3, 2.0, 4000), np.geomspace(2.0, 200.0, 6000)[1:]])
    g = road.G0 * 0.1**2 * road.speed / (f**2 + road.f0**2)
    # DOFs: the rigid body (m - m_s), the seat, the wheel: M q'' + C q' + K q = (0, 0, K_t) z_r
    mass = np.diag([m - ms_, ms_, mu])
    kk = np.array([[k + ks, -ks, -k], [-ks, ks, 0.0], [-k, 0.0, k + kt]])
    cc = np.array([[c + cs, -cs, -c], [-cs, cs, 0.0], [-c, 0.0, c]])
    seat, sws, travel = np.empty(f.size), np.empty(f.size), np.empty(f.size)
    for i, fi in enumerate(f):
        om = 2 * math.pi * fi
        h = np.linalg.solve(kk - om**2 * mass + 1j * om * cc, np.array([0.0, 0.0, kt]))
        seat[i] = abs(om**2 * h[1]) ** 2 * g[i]
        sws[i] = abs(h[2] - h[0]) ** 2 * g[i]
        travel[i] = abs(h[1] - h[0]) ** 2 * g[i]
    for column, density in (("ba_rms", seat), ("sws_rms", sws), ("seat_travel_rms", travel)):
        ms = frame[column].to_numpy() ** 2
        rms = math.sqrt(ms.mean())
        se = ms.std(ddof=1) / math.sqrt(ms.size) / (2 * rms)
        assert abs(rms - math.sqrt(np.trapezoid(density, f))) < 4 * se, (column, rms, math.sqrt(np.trapezoid(density, f)))
    exact = twin_of(model, road, run).mean_squares["ba_rms"]
    values = frame.twin_ba_ms.to_numpy()
    assert abs(values.mean() - exact) < 4 * values.std(ddof=1) / math.sqrt(values.size)
