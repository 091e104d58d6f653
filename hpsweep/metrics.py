"""The metric registry: one row per per-trajectory metric column (docs/model.md §1.5, §4).

Engine, store, report, limit-speed and CLI read this table; adding a metric is
one row here plus its accumulator slot in :mod:`hpsweep.core.layout` and its update in
:mod:`hpsweep.core.kernel` (and in :mod:`hpsweep.core.pitch_kernel` for the pitch-plane vehicle).
It imports no numba: the command line's help reads it without loading a kernel.

Beside the rows: which twin column controls a metric (``twin``, the control-variate estimates of
docs/model.md §1.6), the status codes a summary counts (:data:`STATUS_COUNTS`), the ``limit-speed``
criteria and their help (:data:`CRITERIA`, :func:`criterion_help`), and the metric sets the reports
show (:data:`METRIC_SETS`).

The pitch-plane vehicle (docs/model.md §5) has the same columns at the driver's seat,
``pitch_rms``, and for each ``per_axle`` metric one column per axle
(``sws_rms_a1`` = front) plus the unsuffixed worst axle.

For the controlled strut's per-axle columns the unsuffixed one is the sum over the axles (powers), their
mean (valve scale) or the worst axle (actuator force): the registry's ``axles``.

Per-trajectory reductions of an accumulator ``acc`` over the ``n`` sampled steps:

- ``rms``: ``sqrt(acc / n)`` (``acc`` a sum of squares)
- ``fraction`` / ``mean``: ``acc / n`` (a count of samples / a sum)
- ``max``: ``acc`` (a running maximum)
- ``vdv``: ``(acc dt)^(1/4)`` (``acc`` a sum of fourth powers)
- ``crest``: ``acc / wk_rms`` (a running maximum over the W_k RMS)

Pooling over trajectories: ``rms`` metrics pool as ``sqrt(mean of mean squares)``
(what the linear model's stationary RMS predicts), the others as a plain mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import re

import numpy as np

from .core.layout import FULL_WORK, PITCH_WORK, STATUS_NAMES, WORK


@dataclass(frozen=True)
class Metric:
    name: str  # column name
    unit: str  # SI unit of the column
    label: str  # short label for tables and figures
    row: int | None  # accumulator row of the quarter car's work array (None: the vehicle only)
    reduce: str  # per-trajectory reduction (module docstring)
    pooling: str  # "rms" or "mean" across trajectories
    doc: str
    comfort: bool = False  # NaN when run.comfort is false
    criterion: str | None = None  # `hpsweep limit-speed --criterion NAME=VALUE`
    display: tuple[str, float, int] = ("", 1.0, 3)  # (unit printed, scale from SI, decimals)
    pitch_row: int | None = None  # ... of the pitch-plane vehicle's (per axle: the front axle's; axle a at + a)
    per_axle: bool = False  # the vehicle has one column per axle and reports the worst axle unsuffixed
    axles: str = "max"  # the unsuffixed column of a per-axle metric: the worst ("max") axle, the "sum" or the "mean"
    twin: str | None = None  # the linear twin's column that controls it (docs/model.md §1.6; per axle: that axle's)
    full_row: int | None = None  # ... of the whole vehicle's (docs/model.md §9; per wheel: the first wheel's, wheel w at + w)

    @property
    def heading(self) -> str:
        """Its label with the display unit, ``"SWS [mm]"``: the head of a table column or a figure axis."""
        return self.label + (f" [{self.display[0]}]" if self.display[0] else "")

    def __post_init__(self):
        if self.reduce not in ("rms", "fraction", "mean", "max", "vdv", "crest"):
            raise ValueError(f"metric {self.name}: unknown reduction {self.reduce!r}")
        if self.pooling not in ("rms", "mean"):
            raise ValueError(f"metric {self.name}: unknown pooling {self.pooling!r}")
        if self.axles not in ("max", "sum", "mean"):
            raise ValueError(f"metric {self.name}: unknown axle summary {self.axles!r}")


METRICS: tuple[Metric, ...] = (
    Metric("ba_rms", "m/s^2", "BA", WORK.ba2, "rms", "rms", "RMS body acceleration (paper: BA)",
           criterion="ba-rms", display=("m/s²", 1.0, 3), pitch_row=PITCH_WORK.ba2, twin="twin_ba_ms", full_row=FULL_WORK.ba2),
    Metric("sws_rms", "m", "SWS", WORK.x2, "rms", "rms", "RMS suspension deflection x = z_u - z_s (paper: SWS)",
           display=("mm", 1e3, 2), pitch_row=PITCH_WORK.x2, per_axle=True, twin="twin_sws_ms", full_row=FULL_WORK.x2),
    Metric("dtd_rms", "m", "DTD", WORK.dtd2, "rms", "rms", "RMS dynamic tyre deflection z_u - z_r (paper: DTD)",
           display=("mm", 1e3, 2), pitch_row=PITCH_WORK.dtd2, per_axle=True, twin="twin_dtd_ms", full_row=FULL_WORK.dtd2),
    Metric("sws_peak", "m", "peak |x|", WORK.peak, "max", "mean", "max |x|", criterion="sws-peak",
           display=("mm", 1e3, 1), pitch_row=PITCH_WORK.peak, per_axle=True, full_row=FULL_WORK.peak),
    Metric("stroke_exceedance", "1", "|x| > stroke", WORK.exceed, "fraction", "mean",
           "fraction of samples with |x| > stroke_limit", display=("%", 100.0, 3), pitch_row=PITCH_WORK.exceed,
           per_axle=True, full_row=FULL_WORK.exceed),
    Metric("lift_off", "1", "lift-off", WORK.lift, "fraction", "mean",
           "fraction of samples with the wheel off the ground (K_t (z_u - z_r) > (m_s + m_u) g)", display=("%", 100.0, 4),
           pitch_row=PITCH_WORK.lift, per_axle=True, full_row=FULL_WORK.lift),
    Metric("stop_contact", "1", "on a stop", WORK.stop, "fraction", "mean",
           "fraction of samples with an end stop engaged (0 for the paper's strut)", display=("%", 100.0, 4),
           pitch_row=PITCH_WORK.stop, per_axle=True, full_row=FULL_WORK.stop),
    Metric("top_out", "1", "top-out", WORK.top, "fraction", "mean",
           "fraction of samples with x < x_top (paper strut: eq. 6 extrapolated past the piston stop)",
           display=("%", 100.0, 4), pitch_row=PITCH_WORK.top, per_axle=True, full_row=FULL_WORK.top),
    Metric("tyre_load_rms", "1", "DLC", WORK.tyre2, "rms", "rms",
           "RMS dynamic tyre force / static tyre force (dynamic load coefficient)", criterion="tyre-load",
           display=("", 1.0, 4), pitch_row=PITCH_WORK.tyre2, per_axle=True, full_row=FULL_WORK.tyre2),
    Metric("rim_contact", "1", "on the rim", WORK.rim, "fraction", "mean",
           "fraction of samples with the tyre compressed beyond model.tyre_section_height (0 without one)",
           display=("%", 100.0, 4), pitch_row=PITCH_WORK.rim, per_axle=True, full_row=FULL_WORK.rim),
    Metric("peak_accel", "m/s^2", "peak accel", WORK.shockpeak, "max", "mean",
           "max |body acceleration| after a 2nd-order low-pass at run.shock_cutoff (obstacle shock, docs/model.md §6)",
           criterion="peak-accel", display=("m/s²", 1.0, 2), pitch_row=PITCH_WORK.shockpeak, full_row=FULL_WORK.shockpeak),
    Metric("wk_rms", "m/s^2", "W_k RMS", WORK.wk2, "rms", "rms", "ISO 2631-1 W_k-weighted RMS body acceleration",
           comfort=True, criterion="wk-rms", display=("m/s²", 1.0, 3), pitch_row=PITCH_WORK.wk2, twin="twin_wk_ms", full_row=FULL_WORK.wk2),
    Metric("vdv", "m/s^1.75", "VDV", WORK.wk4, "vdv", "mean", "vibration dose value over the sampled period",
           comfort=True, display=("m/s^1.75", 1.0, 2), pitch_row=PITCH_WORK.wk4, full_row=FULL_WORK.wk4),
    Metric("crest_factor", "1", "crest factor", WORK.wkpeak, "crest", "mean", "max |a_w| / wk_rms",
           comfort=True, display=("", 1.0, 2), pitch_row=PITCH_WORK.wkpeak, full_row=FULL_WORK.wkpeak),
    Metric("absorbed_power", "W", "absorbed power", WORK.ap2, "mean", "mean",
           "vertical absorbed power (Pradko & Lee), mean over the sampled period", comfort=True,
           criterion="absorbed-power", display=("W", 1.0, 3), pitch_row=PITCH_WORK.ap2, twin="twin_ap_ms", full_row=FULL_WORK.ap2),
    # The controlled strut (docs/model.md §7); a passive strut has s = 1 and no actuator.
    Metric("valve_scale_mean", "1", "valve scale", WORK.scale_sum, "mean", "mean",
           "mean valve scale s on the damping coefficients (1 for a passive or active strut)", display=("", 1.0, 3),
           pitch_row=PITCH_WORK.scale_sum, per_axle=True, axles="mean", full_row=FULL_WORK.scale_sum),
    Metric("damper_power", "W", "damper power", WORK.dpower, "mean", "mean",
           "mean power the damper dissipates, s F_d(v) v >= 0", display=("W", 1.0, 1), pitch_row=PITCH_WORK.dpower,
           per_axle=True, axles="sum", full_row=FULL_WORK.dpower),
    Metric("actuator_power", "W", "actuator power", WORK.apower, "mean", "mean",
           "mean mechanical power the actuator delivers, F_a (v_s - v_u) (0 unless control = \"active\")",
           display=("W", 1.0, 1), pitch_row=PITCH_WORK.apower, per_axle=True, axles="sum", full_row=FULL_WORK.apower),
    Metric("actuator_force_rms", "N", "actuator force", WORK.force2, "rms", "rms",
           "RMS actuator force F_a (0 unless control = \"active\")", display=("kN", 1e-3, 3), pitch_row=PITCH_WORK.force2,
           per_axle=True, full_row=FULL_WORK.force2),
    # The linear twin's mean squares (docs/model.md §1.6): the controls of the control-variate estimates of BA, SWS,
    # DTD, W_k, absorbed power and pitch (TWIN_CONTROLS); the estimators use them, the rows keep them. The vehicle's
    # per-axle twin columns are unsuffixed as their mean over the axles (whose exact value is the mean of theirs).
    Metric("twin_ba_ms", "m^2/s^4", "twin BA²", WORK.twin_ba2, "mean", "mean",
           "the linear twin's mean square body acceleration (control variate of ba_rms)", display=("m²/s⁴", 1.0, 4),
           pitch_row=PITCH_WORK.twin_ba2, full_row=FULL_WORK.twin_ba2),
    Metric("twin_sws_ms", "m^2", "twin SWS²", WORK.twin_x2, "mean", "mean",
           "the linear twin's mean square suspension deflection (control variate of sws_rms)", display=("mm²", 1e6, 2),
           pitch_row=PITCH_WORK.twin_x2, per_axle=True, axles="mean", full_row=FULL_WORK.twin_x2),
    Metric("twin_dtd_ms", "m^2", "twin DTD²", WORK.twin_dtd2, "mean", "mean",
           "the linear twin's mean square dynamic tyre deflection (control variate of dtd_rms)",
           display=("mm²", 1e6, 2), pitch_row=PITCH_WORK.twin_dtd2, per_axle=True, axles="mean", full_row=FULL_WORK.twin_dtd2),
    Metric("twin_wk_ms", "m^2/s^4", "twin W_k²", WORK.twin_wk2, "mean", "mean",
           "the linear twin's mean square W_k-weighted acceleration (control variate of wk_rms)", comfort=True,
           display=("m²/s⁴", 1.0, 4), pitch_row=PITCH_WORK.twin_wk2, full_row=FULL_WORK.twin_wk2),
    Metric("twin_ap_ms", "W", "twin AP", WORK.twin_ap2, "mean", "mean",
           "the linear twin's absorbed power (control variate of absorbed_power)", comfort=True, display=("W", 1.0, 3),
           pitch_row=PITCH_WORK.twin_ap2, full_row=FULL_WORK.twin_ap2),
    Metric("pitch_rms", "rad/s^2", "pitch", None, "rms", "rms", "RMS pitch acceleration of the body (pitch-plane vehicle)",
           display=("rad/s²", 1.0, 3), pitch_row=PITCH_WORK.pitch2, twin="twin_pitch_ms", full_row=FULL_WORK.pitch2),
    Metric("roll_rms", "rad/s^2", "roll", None, "rms", "rms", "RMS roll acceleration of the body (full vehicle)",
           display=("rad/s²", 1.0, 3), full_row=FULL_WORK.roll2, twin="twin_roll_ms"),
    Metric("twin_roll_ms", "rad^2/s^4", "twin roll²", None, "mean", "mean",
           "the linear twin's mean square roll acceleration (control variate of roll_rms; full vehicle)",
           display=("rad²/s⁴", 1.0, 5), full_row=FULL_WORK.twin_roll2),
    Metric("seat_travel_rms", "m", "seat travel", None, "rms", "rms",
           "RMS travel of the suspended seat on its suspension (full vehicle with model.seat_mass; 0 without)",
           display=("mm", 1e3, 2), full_row=FULL_WORK.seat_x2),
    Metric("seat_stop_contact", "1", "seat on a stop", None, "fraction", "mean",
           "fraction of samples with the seat beyond model.seat_travel, on its stops (full vehicle)",
           display=("%", 100.0, 4), full_row=FULL_WORK.seat_stop),
    Metric("twin_pitch_ms", "rad^2/s^4", "twin pitch²", None, "mean", "mean",
           "the linear twin's mean square pitch acceleration (control variate of pitch_rms; pitch-plane vehicle)",
           display=("rad²/s⁴", 1.0, 5), pitch_row=PITCH_WORK.twin_pitch2, full_row=FULL_WORK.twin_pitch2),
)

BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}
QUARTER_CAR_METRICS: tuple[Metric, ...] = tuple(m for m in METRICS if m.row is not None)
METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in QUARTER_CAR_METRICS)  # the columns of every sweep
# metric -> the twin's column that controls it (the summary uses every control present jointly); a vehicle's
# per-axle metric has its axle's (twin_column)
TWIN_CONTROLS: dict[str, str] = {m.name: m.twin for m in METRICS if m.twin}
TWIN_METRICS: tuple[str, ...] = tuple(m.name for m in QUARTER_CAR_METRICS if m.twin)  # the quarter car's twin's
VEHICLE_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in QUARTER_CAR_METRICS if m.pitch_row is not None)
VEHICLE_ONLY_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS if m.row is None and m.pitch_row is not None)
FULL_METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS if m.full_row is not None)  # the whole vehicle's
METRIC_UNITS: dict[str, str] = {m.name: m.unit for m in METRICS}
COMFORT_METRICS: tuple[str, ...] = tuple(m.name for m in METRICS if m.comfort)
CRITERIA: dict[str, Metric] = {m.criterion: m for m in METRICS if m.criterion}
_AXLE_SUFFIX = re.compile(r"(.+)_a([1-9][0-9]*[lr]?)")  # a per-axle (a2) or, on the whole vehicle, per-wheel (a2l) column
STATUS_COUNTS: tuple[str, ...] = STATUS_NAMES  # a summary row counts each status (docs/model.md §1.5)
METRIC_SETS: dict[str, tuple[str, ...]] = {  # the metrics each report table or figure shows, in its order
    "paper": ("ba_rms", "sws_rms", "dtd_rms"),  # the paper's Tables 1-2
    "summary": ("ba_rms", "sws_rms", "dtd_rms", "sws_peak", "stroke_exceedance", "lift_off", "stop_contact",
                "top_out"),  # what the console's summary of a grid reads
    "stroke": ("stroke_exceedance", "lift_off", "stop_contact", "top_out", "sws_peak", "tyre_load_rms"),
    "comfort": ("wk_rms", "vdv", "crest_factor", "absorbed_power"),
    "seat": ("ba_rms", "wk_rms", "vdv", "absorbed_power", "peak_accel", "pitch_rms"),  # a vehicle's driver's seat
    "axle": ("sws_rms", "dtd_rms", "sws_peak", "tyre_load_rms"),  # a vehicle's per-axle table
    "full_seat": ("ba_rms", "wk_rms", "absorbed_power", "peak_accel", "pitch_rms", "roll_rms", "seat_travel_rms"),
    "wheel": ("sws_rms", "dtd_rms"),  # the whole vehicle's per-wheel table
    "control": ("ba_rms", "dtd_rms", "sws_rms", "absorbed_power", "valve_scale_mean", "damper_power"),
    "control_changes": ("ba_rms", "dtd_rms", "sws_rms", "absorbed_power"),  # as % against the passive reference
    "design": ("ba_rms", "sws_rms", "dtd_rms", "absorbed_power"),  # a design's headline
    "decision": ("ba_rms", "wk_rms", "absorbed_power", "sws_rms", "dtd_rms"),  # a grid's objectives (less is better)
}


SEAT_METRIC_NAMES: tuple[str, ...] = ("seat_travel_rms", "seat_stop_contact")  # a suspended seat's (docs/model.md §9)


def metric_columns(wheels: int | tuple[str, ...] | None = None, seat: bool = False) -> tuple[str, ...]:
    """Metric column names of a quarter-car sweep (``None``), of a pitch-plane vehicle with ``wheels`` axles, or of the
    whole vehicle with the wheel labels ``wheels`` (``("a1l", "a1r", ...)``, :func:`wheel_labels`), in order.
    ``seat``: a quarter car's or pitch plane's with ``model.seat_mass`` given, which adds the seat's columns (the
    whole vehicle has them always)."""
    extra = SEAT_METRIC_NAMES if seat else ()
    if wheels is None:
        return (*METRIC_NAMES, *extra)
    if isinstance(wheels, tuple):
        per_wheel = tuple(f"{m.name}_{w}" for m in METRICS if m.per_axle and m.full_row is not None for w in wheels)
        return (*FULL_METRIC_NAMES, *per_wheel)
    axle = tuple(f"{m.name}_a{a + 1}" for m in METRICS if m.per_axle and m.pitch_row is not None for a in range(wheels))
    return (*VEHICLE_METRIC_NAMES, *VEHICLE_ONLY_NAMES, *extra, *axle)


def wheel_labels(n_axles: int) -> tuple[str, ...]:
    """The whole vehicle's wheel suffixes, axle by axle, left first: ``a1l, a1r, a2l, ...`` (docs/model.md §9)."""
    return tuple(f"a{a + 1}{side}" for a in range(n_axles) for side in "lr")


def twin_column(column: str) -> str | None:
    """The linear twin's column that controls metric ``column`` (``"sws_rms_a2"`` -> ``"twin_sws_ms_a2"``), or None."""
    if column in TWIN_CONTROLS:
        return TWIN_CONTROLS[column]
    m = _AXLE_SUFFIX.fullmatch(column)
    if m and m.group(1) in TWIN_CONTROLS and metric_of(column) is not None:
        return f"{TWIN_CONTROLS[m.group(1)]}_a{m.group(2)}"
    return None


def twin_columns(wheels: int | tuple[str, ...] | None = None, seat: bool = False) -> tuple[str, ...]:
    """The twin's columns of a quarter-car sweep (``None``) or of a vehicle (``wheels``, ``seat``: :func:`metric_columns`)."""
    twins = set(TWIN_CONTROLS.values())
    return tuple(c for c in metric_columns(wheels, seat) if c in twins or _AXLE_SUFFIX.fullmatch(c) and
                 _AXLE_SUFFIX.fullmatch(c).group(1) in twins)


def metric_of(column: str) -> Metric | None:
    """The registry row of a metric column, per-axle columns (``sws_rms_a2``) included; None for other columns."""
    if column in BY_NAME:
        return BY_NAME[column]
    m = _AXLE_SUFFIX.fullmatch(column)
    base = BY_NAME.get(m.group(1)) if m else None
    return base if base is not None and base.per_axle else None


def reduce_metric(metric: Metric, acc, n: int, dt: float):
    """Per-trajectory value of ``metric`` from its accumulator ``acc`` over ``n`` sampled steps of ``dt`` [s].

    ``crest`` needs the W_k RMS too and is reduced by the caller (``acc / wk_rms``).
    """
    if metric.reduce == "rms":
        return np.sqrt(acc / n)
    if metric.reduce in ("fraction", "mean"):
        return acc / n
    if metric.reduce == "max":
        return acc.copy()
    if metric.reduce == "vdv":
        return (acc * dt) ** 0.25
    raise ValueError(f"metric {metric.name}: reduce {metric.reduce!r} by hand")


def reduce_accumulators(accumulators: dict, n: int, dt: float, comfort: bool = True) -> dict:
    """Per-trajectory values of metric columns (``metric_of`` names) from their accumulators.

    ``n`` sampled steps of ``dt`` [s]; the crest factor is reduced after ``wk_rms``; with
    ``comfort`` off the comfort columns are NaN. Keeps the order of ``accumulators``.
    """
    out = {}
    for name, acc in accumulators.items():
        if metric_of(name).reduce != "crest":
            out[name] = reduce_metric(metric_of(name), acc, n, dt)
    for name, acc in accumulators.items():
        if metric_of(name).reduce == "crest":
            with np.errstate(invalid="ignore", divide="ignore"):
                out[name] = acc / out["wk_rms"]
    if not comfort:
        for name in COMFORT_METRICS:
            if name in out:  # (a column this layout has)
                out[name] = np.full_like(out[name], np.nan)
    return {name: out[name] for name in accumulators}


def criterion_help() -> str:
    """The ``limit-speed --criterion`` help, from :data:`CRITERIA` (each criterion with its SI unit)."""
    def unit(m: Metric) -> str:
        return m.label if m.unit == "1" else m.unit.replace("^", "").upper()

    return ("The criterion, by its name or its column's: " + ", ".join(f"{c}={unit(m)}" for c, m in CRITERIA.items())
            + " (a bare VALUE is SI; a unit may follow: sws-peak='100 mm').")
