"""The metric registry: one row per per-trajectory metric column (SPEC §1.5, §4).

Engine, store, report, limit-speed and CLI read this table; adding a metric is
one row here plus its accumulator row in :mod:`hpsweep.core.kernel`.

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

from .core import kernel


@dataclass(frozen=True)
class Metric:
    name: str  # column name
    unit: str  # SI unit of the column
    label: str  # short label for tables and figures
    row: int  # accumulator row of the kernel's work array
    reduce: str  # per-trajectory reduction (module docstring)
    pooling: str  # "rms" or "mean" across trajectories
    doc: str
    comfort: bool = False  # NaN when run.comfort is false
    criterion: str | None = None  # `hpsweep limit-speed --criterion NAME=VALUE`
    display: tuple[str, float, int] = ("", 1.0, 3)  # (unit printed, scale from SI, decimals)

    def __post_init__(self):
        if self.reduce not in ("rms", "fraction", "mean", "max", "vdv", "crest"):
            raise ValueError(f"metric {self.name}: unknown reduction {self.reduce!r}")
        if self.pooling not in ("rms", "mean"):
            raise ValueError(f"metric {self.name}: unknown pooling {self.pooling!r}")


METRICS: tuple[Metric, ...] = (
    Metric("ba_rms", "m/s^2", "BA", kernel.W_BA2, "rms", "rms", "RMS body acceleration (paper: BA)",
           criterion="ba-rms", display=("m/s²", 1.0, 3)),
    Metric("sws_rms", "m", "SWS", kernel.W_X2, "rms", "rms", "RMS suspension deflection x = z_u - z_s (paper: SWS)",
           display=("mm", 1e3, 2)),
    Metric("dtd_rms", "m", "DTD", kernel.W_DTD2, "rms", "rms", "RMS dynamic tyre deflection z_u - z_r (paper: DTD)",
           display=("mm", 1e3, 2)),
    Metric("sws_peak", "m", "peak |x|", kernel.W_PEAK, "max", "mean", "max |x|", criterion="sws-peak",
           display=("mm", 1e3, 1)),
    Metric("stroke_exceedance", "1", "|x| > stroke", kernel.W_EXCEED, "fraction", "mean",
           "fraction of samples with |x| > stroke_limit", display=("%", 100.0, 3)),
    Metric("lift_off", "1", "lift-off", kernel.W_LIFT, "fraction", "mean",
           "fraction of samples with the wheel off the ground (K_t (z_u - z_r) > (m_s + m_u) g)", display=("%", 100.0, 4)),
    Metric("stop_contact", "1", "on a stop", kernel.W_STOP, "fraction", "mean",
           "fraction of samples with an end stop engaged (0 for the paper's strut)", display=("%", 100.0, 4)),
    Metric("top_out", "1", "top-out", kernel.W_TOP, "fraction", "mean",
           "fraction of samples with x < x_top (paper strut: eq. 6 extrapolated past the piston stop)",
           display=("%", 100.0, 4)),
    Metric("tyre_load_rms", "1", "DLC", kernel.W_TYRE2, "rms", "rms",
           "RMS dynamic tyre force / static tyre force (dynamic load coefficient)", criterion="tyre-load",
           display=("", 1.0, 4)),
    Metric("peak_accel", "m/s^2", "peak accel", kernel.W_SHOCKPEAK, "max", "mean",
           "max |body acceleration| after a 2nd-order low-pass at run.shock_cutoff (obstacle shock, SPEC §6)",
           criterion="peak-accel", display=("m/s²", 1.0, 2)),
    Metric("wk_rms", "m/s^2", "W_k RMS", kernel.W_WK2, "rms", "rms", "ISO 2631-1 W_k-weighted RMS body acceleration",
           comfort=True, criterion="wk-rms", display=("m/s²", 1.0, 3)),
    Metric("vdv", "m/s^1.75", "VDV", kernel.W_WK4, "vdv", "mean", "vibration dose value over the sampled period",
           comfort=True, display=("m/s^1.75", 1.0, 2)),
    Metric("crest_factor", "1", "crest factor", kernel.W_WKPEAK, "crest", "mean", "max |a_w| / wk_rms",
           comfort=True, display=("", 1.0, 2)),
    Metric("absorbed_power", "W", "absorbed power", kernel.W_AP2, "mean", "mean",
           "vertical absorbed power (Pradko & Lee), mean over the sampled period", comfort=True,
           criterion="absorbed-power", display=("W", 1.0, 3)),
)

BY_NAME: dict[str, Metric] = {m.name: m for m in METRICS}
METRIC_NAMES: tuple[str, ...] = tuple(m.name for m in METRICS)
METRIC_UNITS: dict[str, str] = {m.name: m.unit for m in METRICS}
COMFORT_METRICS: tuple[str, ...] = tuple(m.name for m in METRICS if m.comfort)
CRITERIA: dict[str, Metric] = {m.criterion: m for m in METRICS if m.criterion}
