"""The report section of a pitch-plane sweep (docs/model.md §5): the driver's seat, each axle, the 6 W speed, wheelbase filtering."""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ..engine import simulate, simulate_history  # noqa: E402
from ..metrics import BY_NAME, METRIC_SETS  # noqa: E402
from ..params import PitchPlane  # noqa: E402
from ..physics.comfort import ABSORBED_POWER_LIMIT  # noqa: E402
from ..physics.psd import welch_psd  # noqa: E402
from ..stats import mean_ci  # noqa: E402
from ..sweep.spec import Sweep  # noqa: E402
from ..vehicle import seat_acceleration  # noqa: E402
from .tables import format_value, markdown_table, metric_cell  # noqa: E402

SEAT_METRICS = METRIC_SETS["seat"]
AXLE_METRICS = METRIC_SETS["axle"]
PSD_SEEDS = 8  # trajectories averaged in each PSD of the wheelbase-filtering figure


def _header(name: str, axle: int | None = None) -> str:
    """The metric's heading (:attr:`hpsweep.metrics.Metric.heading`), with the axle after its label."""
    m = BY_NAME[name]
    return m.heading if axle is None else m.heading.replace(m.label, f"{m.label} a{axle}", 1)


def seat_layout(summary: pd.DataFrame, columns: list[str]) -> str:

    header = ["point", *columns, *(_header(m) for m in SEAT_METRICS)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns), *(metric_cell(r, m) for m in SEAT_METRICS)]
            for _, r in summary.iterrows()]
    return markdown_table(header, rows)


def axle_layout(summary: pd.DataFrame, columns: list[str], n_axles: int) -> str:

    names = [(m, a) for m in AXLE_METRICS for a in range(1, n_axles + 1)]
    header = ["point", *columns, *(_header(m, a) for m, a in names)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns),
             *(metric_cell(r, f"{m}_a{a}") for m, a in names)]
            for _, r in summary.iterrows()]
    return markdown_table(header, rows)


def crossing_speed(speeds, values, limit: float) -> str:
    """Speed [km/h] where ``values`` first reach ``limit``, linearly interpolated on the grid's speeds [m/s]."""
    order = np.argsort(speeds)
    v, y = np.asarray(speeds, float)[order], np.asarray(values, float)[order]
    if not np.isfinite(y).all():
        return "-"
    if y[0] >= limit:
        return f"< {v[0] * 3.6:.0f}"
    above = np.nonzero(y >= limit)[0]
    if above.size == 0:
        return f"> {v[-1] * 3.6:.0f}"
    i = above[0]
    s = v[i - 1] + (limit - y[i - 1]) * (v[i] - v[i - 1]) / (y[i] - y[i - 1])
    return f"{s * 3.6:.1f}"


def quarter_car_power(sweep: Sweep) -> list[tuple[float, float]]:
    """Absorbed power [W] (mean, 95 % CI) of the front axle's quarter car at every point, same seeds and road."""
    out = []
    for p in sweep.points:
        df = simulate(p.model.axles[0], p.road, p.run)
        out.append(mean_ci(df["absorbed_power"]))
    return out


def limit_layout(sweep: Sweep, summary: pd.DataFrame, quarter: list[tuple[float, float]]) -> str:

    others = [c for c in sweep.swept_columns if c != "speed"]
    table = summary.assign(qc=[q[0] for q in quarter])
    groups = table.groupby(others, sort=False) if others else [((), table)]
    rows = []
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        rows.append([*(format_value(c, v) for c, v in zip(others, key)),
                     crossing_speed(g["speed"], g["absorbed_power"], ABSORBED_POWER_LIMIT),
                     crossing_speed(g["speed"], g["qc"], ABSORBED_POWER_LIMIT)])
    return markdown_table([*others, "vehicle, driver's seat [km/h]", "quarter car (axle 1) [km/h]"], rows)


def plot_seat_psd(sweep: Sweep, path: Path) -> tuple[float, float]:
    """Driver-seat acceleration PSD at a low and a high grid speed, beside the quarter car's body acceleration.

    Uses the first configuration's road (the first value of every other swept key). Returns the two speeds [m/s].
    """
    first = sweep.points[0]
    same = [p for p in sweep.points
            if all(p.values[c] == first.values[c] for c in sweep.swept_columns if c != "speed")]
    speeds = sorted({p.road.speed for p in same})
    chosen = [speeds[1] if len(speeds) > 2 else speeds[0], speeds[-1]]  # the second lowest (of 3 or more), the highest
    fig, axes = plt.subplots(1, len(chosen), figsize=(11, 3.8), constrained_layout=True, squeeze=False)
    for ax, speed in zip(axes[0], chosen):
        p = next(q for q in same if q.road.speed == speed)
        vehicle: PitchPlane = p.model
        run = p.run
        n0 = run.warmup_steps
        seat = seat_acceleration(vehicle, p.road, run, range(PSD_SEEDS))[n0:]
        nperseg = min(8192, seat.shape[0])
        psds = [welch_psd(seat[:, k], 1.0 / run.dt, nperseg) for k in range(PSD_SEEDS)]
        f, g = psds[0][0], np.mean([p for _, p in psds], axis=0)
        qc = []
        for seed in range(PSD_SEEDS):
            hist, _ = simulate_history(vehicle.axles[0], p.road, run, seed=seed)
            qc.append(welch_psd(hist.a_s.to_numpy()[n0 + 1:], 1.0 / run.dt, nperseg)[1])
        ax.loglog(f[1:], np.mean(qc, axis=0)[1:], color="0.6", lw=1, label="quarter car (axle 1), body")
        ax.loglog(f[1:], g[1:], color="tab:blue", lw=1.2, label="vehicle, driver's seat")
        # Heave notches of three equally spaced axles: the inputs cancel where e^{-j w tau} is a cube root of 1.
        x = np.asarray(vehicle.axle_positions)
        span = x[0] - x[-1]
        if len(x) == 3 and np.isclose(x[0] - x[1], x[1] - x[2]) and span > 0:
            for k in (1, 2, 4, 5):
                fk = k * speed / (1.5 * span)
                if fk < 20:
                    ax.axvline(fk, color="tab:red", ls=":", lw=1)
        ax.set_xlim(0.2, 50)
        ax.set_ylim(g.max() * 1e-7, g.max() * 5)
        ax.set_xlabel("frequency [Hz]")
        ax.set_ylabel("acceleration PSD [(m/s²)²/Hz]")
        label = ", ".join(f"{c} {format_value(c, v)}" for c, v in p.values.items())
        ax.set_title(label, fontsize=9)
        ax.grid(alpha=0.3, which="both")
    axes[0][0].legend(fontsize=8)
    fig.suptitle(f"{sweep.title}: wheelbase filtering (dotted: heave notches k v / (1.5 span), k = 1, 2, 4, 5)",
                 fontsize=9)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return chosen[0], chosen[1]


def vehicle_section(sweep: Sweep, summary: pd.DataFrame, out: Path) -> list[str]:
    """Markdown parts of the vehicle section; writes ``seat_psd.png`` into ``out``."""
    columns = sweep.swept_columns
    vehicle = sweep.points[0].model
    parts = [f"## The vehicle at the driver's seat\n\n{vehicle.n_axles} axles at "
             f"{', '.join(f'{x:+g}' for x in vehicle.axle_positions)} m from the CG (loads "
             f"{', '.join(f'{w:,.0f}' for w in vehicle.loads)} N), body {vehicle.body_mass:g} kg, pitch inertia "
             f"{vehicle.pitch_inertia:g} kg m², driver's seat at {vehicle.driver_position:+g} m. Metrics at the seat "
             "(acceleration z̈ + x_d θ̈; mean ± 95 % CI, RMS pooled), and the body's pitch acceleration:\n",
             seat_layout(summary, columns),
             "Each axle (a1 = front; the unsuffixed columns of the tables above are the worst axle):\n",
             axle_layout(summary, columns, vehicle.n_axles)]
    if "speed" in columns and summary["speed"].nunique() > 1:
        quarter = quarter_car_power(sweep)
        parts += [f"Ride-limiting speed ({ABSORBED_POWER_LIMIT:g} W absorbed power), interpolated between the grid's "
                  "speeds: at the vehicle's driver's seat and for the quarter car of axle 1 (its strut, wheel and load; "
                  "same seeds and road). `hpsweep limit-speed` bisects it with a confidence interval.\n",
                  limit_layout(sweep, summary, quarter)]
    if "speed" in columns and summary["speed"].nunique() > 1 and vehicle.seat_mass is None:  # (the pitch kernel's PSD)
        low, high = plot_seat_psd(sweep, out / "seat_psd.png")
        span = vehicle.axle_positions[0] - vehicle.axle_positions[-1]
        parts.append(
            "**Wheelbase filtering.** Every axle rolls over the front axle's road, later by τ_i = (x_1 − x_i)/v. "
            "The body's heave sees the sum of the axles' inputs, its pitch their moment; at a frequency where the "
            "delayed inputs cancel, the road does not reach the body. For three equally spaced axles the heave "
            f"input vanishes where e^(−jωτ) is a cube root of one, f = k v / (1.5 × {span:g} m), k = 1, 2, 4, 5, …, "
            f"and the pitch input (front minus rear) where f = k v / {span:g} m. These notches move up with speed: "
            f"at {low * 3.6:.0f} km/h they lie in the body modes' range and cut the seat's response there, at "
            f"{high * 3.6:.0f} km/h they lie above it (the quarter car, with no wheelbase, has none). Driver's-seat "
            f"PSD ({PSD_SEEDS} trajectories, Welch) at both speeds, beside the quarter car of axle 1:\n\n"
            "![seat PSD](seat_psd.png)\n\n"
            "One perfectly coherent track overstates this filtering: every axle meets exactly the front axle's road, "
            "so the notches are complete; a real vehicle's wheels run in slightly different ruts, its tyres envelop "
            "and its speed varies, which fill them in. The limits above are the upper end of what the layout allows, "
            "and they move with the driver's position, the pitch inertia and the strut law (docs/validation.md of the "
            "hpsweep repository: the vehicle's sensitivity table).\n")
    return parts


FULL_SEAT_METRICS = METRIC_SETS["full_seat"]
WHEEL_METRICS = METRIC_SETS["wheel"]


def wheel_layout(summary: pd.DataFrame, columns: list[str], labels: tuple[str, ...]) -> str:
    """Each wheel's SWS and DTD (``_a1l``, ``_a1r``, …) at every point."""
    names = [(m, w) for m in WHEEL_METRICS for w in labels]
    header = ["point", *columns, *(BY_NAME[m].heading.replace(BY_NAME[m].label, f"{BY_NAME[m].label} {w}", 1)
                                   for m, w in names)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns), *(metric_cell(r, f"{m}_{w}") for m, w in names)]
            for _, r in summary.iterrows()]
    return markdown_table(header, rows)


def full_section(sweep: Sweep, summary: pd.DataFrame, out: Path) -> list[str]:
    """Markdown parts of the whole vehicle's section (docs/model.md §9)."""
    from ..metrics import wheel_labels

    columns = sweep.swept_columns
    shown = [c for c in columns if not c.startswith("anti_roll_stiffness_a") or summary[c].nunique() > 1]
    vehicle = sweep.points[0].model
    road = sweep.points[0].road
    seat = (f"a suspended seat of {vehicle.seat_mass:g} kg on {vehicle.seat_stiffness:g} N/m and {vehicle.seat_damping:g} "
            f"N s/m" + (f" with stops at ±{vehicle.seat_travel * 1e3:g} mm" if vehicle.seat_travel else "")
            if vehicle.seated else "a rigid seat")
    coherence = ("identical tracks" if road.coherence_wavenumber == float("inf") and road.track_correlation == 1.0
                 else f"tracks of correlation ρ = {road.track_correlation:g} and coherence wavenumber "
                      f"n_c = {road.coherence_wavenumber:g} cycles/m")
    coherence = f"; {coherence}" if road.G0 > 0 else (f"; the obstacle under the {road.obstacle_side} wheels"
                                                       if road.obstacle else "")
    parts = [f"## The whole vehicle on two tracks\n\n{vehicle.n_axles} axles at "
             f"{', '.join(f'{x:+g}' for x in vehicle.axle_positions)} m from the CG, track "
             f"{', '.join(f'{b:g}' for b in sorted(set(vehicle.track_widths)))} m (axle loads "
             f"{', '.join(f'{w:,.0f}' for w in vehicle.loads)} N, half on each wheel), body {vehicle.body_mass:g} kg, "
             f"pitch and roll inertia {vehicle.pitch_inertia:g} and {vehicle.roll_inertia:g} kg m², the driver at "
             f"x = {vehicle.driver_position:+g} m, y = {vehicle.driver_offset:+g} m on {seat} (at point 0"
             f"{coherence}; every swept value is in the tables). Metrics at the seat (mean ± 95 % CI, RMS "
             "pooled), the body's pitch and roll acceleration and the seat's travel:\n",
             seat_layout_of(summary, shown, FULL_SEAT_METRICS),
             "Each wheel (a1 = front, l/r = left/right; the unsuffixed columns above are the worst wheel):\n",
             wheel_layout(summary, shown, wheel_labels(vehicle.n_axles))]
    if "speed" in columns and summary["speed"].nunique() > 1 and not road.deterministic_input:
        quarter = [mean_ci(simulate(p.model.axles[0], p.road.replace(track_correlation=1.0), p.run)["absorbed_power"])
                   for p in sweep.points]
        parts += [f"Ride-limiting speed ({ABSORBED_POWER_LIMIT:g} W absorbed power), interpolated between the grid's "
                  "speeds: at the vehicle's seat and for the quarter car of axle 1 (its strut, wheel and a wheel's "
                  "load; same seeds, its one track). `hpsweep limit-speed` bisects it with a confidence interval.\n",
                  limit_layout(sweep, summary, quarter)]
    return parts


def seat_layout_of(summary: pd.DataFrame, columns: list[str], metrics) -> str:
    """:func:`seat_layout` with the metrics ``metrics``."""
    header = ["point", *columns, *(_header(m) for m in metrics)]
    rows = [[str(int(r["point"])), *(format_value(c, r[c]) for c in columns), *(metric_cell(r, m) for m in metrics)]
            for _, r in summary.iterrows()]
    return markdown_table(header, rows)
