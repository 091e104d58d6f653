"""Aggregates over trajectories (SPEC §1.5): pooled RMS with a 95 % confidence interval."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from .metrics import METRICS, metric_of

if TYPE_CHECKING:  # pandas is imported where a table is made
    import pandas as pd

Z95 = 1.959963984540054


def pooled_rms(rms_values) -> tuple[float, float]:
    """Pooled RMS ``sqrt(mean(rms_i²))`` and the half-width of its 95 % CI.

    Trajectories have independent road noise, so the per-trajectory mean
    squares are i.i.d.; the CI of their mean (normal approximation) is carried
    to the RMS by the delta method: half-width = 1.96 SE(mean square) / (2 RMS).
    NaN values (failed trajectories) are excluded; NaN when fewer than 2 remain.
    """
    ms = np.asarray(rms_values, dtype=float) ** 2
    ms = ms[np.isfinite(ms)]
    if ms.size == 0:
        return float("nan"), float("nan")
    rms = float(np.sqrt(ms.mean()))
    if ms.size < 2 or rms == 0.0:
        return rms, float("nan") if ms.size < 2 else 0.0
    return rms, float(Z95 * ms.std(ddof=1) / np.sqrt(ms.size) / (2.0 * rms))


def mean_ci(values) -> tuple[float, float]:
    """Mean and 95 % CI half-width of per-trajectory values (fractions, peaks)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size == 0:
        return float("nan"), float("nan")
    return float(v.mean()), float(Z95 * v.std(ddof=1) / np.sqrt(v.size)) if v.size > 1 else float("nan")


def summarize(frame: pd.DataFrame, by: list[str]) -> pd.DataFrame:
    """One row per group: counts by status, pooled RMS ± CI, mean fractions."""
    import pandas as pd

    rows = []
    # Every metric of the registry (NaN where the frame lacks it), then a vehicle's pitch and per-axle columns.
    extra = [c for c in frame.columns if metric_of(c) is not None and c not in {m.name for m in METRICS}]
    metrics = [(m.name, m) for m in METRICS if m.row is not None or m.name in frame] + [(c, metric_of(c)) for c in extra]
    groups = frame.groupby(by, sort=False, dropna=False) if by else [((), frame)]
    for key, g in groups:
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(by, key))
        status = g["status"].astype(str)
        row.update(n=len(g), ok=int((status == "ok").sum()), bottomed_out=int((status == "bottomed_out").sum()),
                   non_finite=int((status == "non_finite").sum()))
        for name, m in metrics:
            pool = pooled_rms if m.pooling == "rms" else mean_ci
            row[name], row[name + "_ci"] = pool(g[name]) if name in g else (float("nan"), float("nan"))
        rows.append(row)
    return pd.DataFrame(rows)
