"""The report of a calibration folder (docs/model.md §12): the fit, measured against fitted, the predictions."""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import pandas as pd  # noqa: E402

from ..metrics import BY_NAME  # noqa: E402
from ..sweep.store import report_folder  # noqa: E402


def _display(metric: str):
    m = BY_NAME.get(metric)
    return (m.heading if m is not None else metric, m.display[1] if m is not None else 1.0)


def _fmt(value: float, digits: int = 4) -> str:
    return "-" if value != value else f"{value:.{digits}g}"


def calibration_summary(directory: Path) -> str:
    """A few lines for the console: each parameter's estimate and interval, the χ²."""
    directory = Path(directory)
    fit = pd.read_parquet(directory / "fit.parquet")
    info = json.loads((directory / "_calibration.json").read_text())
    lines = [f"calibration {directory}: chi2/dof = {info['chi2_dof']:.3g} ({info['dof']} degrees of freedom, "
             f"{info['evaluations']} evaluations of {info['seeds']} seeds)"]
    for r in fit.itertuples():
        if r.identified:
            interval = f"95 % CI {_fmt(r.ci_low)} .. {_fmt(r.ci_high)}"
        else:
            interval = "collinear with another parameter: not identified" if r.collinear else \
                "not identified: the measured metrics do not depend on it"
        bound = f" (at its {r.at_bound} bound: the best value may lie beyond)" if r.at_bound else ""
        lines.append(f"  {r.parameter} = {_fmt(r.estimate)}  {interval}{bound}")
    if info.get("ci_scaled"):
        lines.append("  the fit is worse than the stated uncertainty (chi2/dof > 1): the intervals are widened by "
                     "sqrt(chi2/dof)")
    return "\n".join(lines)


def calibration_report(directory: Path) -> str:
    """``DIR/_report/report.md`` of a calibration folder with its figures; returns the Markdown."""
    directory = Path(directory)
    out = report_folder(directory)
    fit = pd.read_parquet(directory / "fit.parquet")
    cases = pd.read_parquet(directory / "cases.parquet")
    predictions = pd.read_parquet(directory / "predictions.parquet")
    info = json.loads((directory / "_calibration.json").read_text())
    parts = [f"# Calibration `{directory.name}`\n",
             f"Weighted least squares on common random numbers ({info['seeds']} seeds, master seed {info['seed']}; "
             f"{info['evaluations']} evaluations): χ² = {info['chi2']:.4g} on {info['dof']} degrees of freedom, "
             f"χ²/dof = {info['chi2_dof']:.3g}" + (" (the intervals are widened by √(χ²/dof))." if info["ci_scaled"]
                                                    else ".") + "\n",
             "| parameter | estimate | 95 % CI | identified | at bound |", "|---|---|---|---|---|"]
    for r in fit.itertuples():
        ci = f"{_fmt(r.ci_low)} .. {_fmt(r.ci_high)}" if r.identified else "-"
        why = "yes" if r.identified else ("no (collinear)" if r.collinear else "no (no effect on the targets)")
        parts.append(f"| `{r.parameter}` | {_fmt(r.estimate)} | {ci} | {why} | {r.at_bound or '-'} |")
    parts += ["", "## Measured against fitted\n", "| case | metric | measured | fitted | residual [σ] |",
              "|---|---|---|---|---|"]
    for r in cases.itertuples():
        label, scale = _display(r.metric)
        parts.append(f"| {r.keys} | {label} | {_fmt(r.measured * scale)} | {_fmt(r.fitted * scale)} | "
                     f"{r.residual:+.2f} |")
    _figure(cases, out / "measured_fitted.png", "measured", "fitted", "Calibration: measured against fitted")
    parts += ["", "![measured against fitted](measured_fitted.png)", ""]
    if (directory / "landscape.parquet").is_file():
        land = pd.read_parquet(directory / "landscape.parquet")
        _landscape_figure(land, fit, out / "chi2_landscape.png")
        keys = [c for c in land.columns if c != "chi2"]
        parts += ["## The χ² landscape\n", f"χ² over the whole ranges of `{keys[0]}` and `{keys[1]}`, the other "
                  "parameters at their estimates (the fit marked):\n", "![chi2 landscape](chi2_landscape.png)", ""]
    if len(predictions):
        parts += ["## Predictions (out of sample)\n", "| case | metric | predicted (95 % CI) | measured | error |",
                  "|---|---|---|---|---|"]
        for r in predictions.itertuples():
            label, scale = _display(r.metric)
            err = "-" if r.measured != r.measured else f"{r.error * scale:+.4g} ({100 * r.error / r.measured:+.1f} %)"
            parts.append(f"| {r.keys} | {label} | {_fmt(r.predicted * scale)} ({_fmt(r.ci_low * scale)} .. "
                         f"{_fmt(r.ci_high * scale)}) | {_fmt(r.measured * scale)} | {err} |")
        if predictions["measured"].notna().any():
            _figure(predictions.dropna(subset=["measured"]), out / "predictions.png", "measured", "predicted",
                    "Predictions: measured against predicted (95 % CI)")
            parts += ["", "![predictions](predictions.png)", ""]
    text = "\n".join(parts) + "\n"
    (out / "report.md").write_text(text)
    return text


def _landscape_figure(land: pd.DataFrame, fit: pd.DataFrame, path: Path) -> None:
    import numpy as np

    kx, ky = [c for c in land.columns if c != "chi2"]
    xs, ys = np.unique(land[kx]), np.unique(land[ky])
    z = land.pivot_table(index=ky, columns=kx, values="chi2").reindex(index=ys, columns=xs).to_numpy()
    fig, ax = plt.subplots(figsize=(5.6, 4.4), constrained_layout=True)
    cs = ax.contourf(xs, ys, np.log10(np.maximum(z, 1e-3)), levels=12, cmap="viridis_r")
    fig.colorbar(cs, ax=ax, label="log10 χ²")
    est = fit.set_index("parameter")["estimate"]
    ax.plot(est[kx], est[ky], "r*", ms=12, label="fit")
    ax.set_xlabel(kx)
    ax.set_ylabel(ky)
    if (land[kx] > 0).all() and land[kx].max() / land[kx].min() > 5:
        ax.set_xscale("log")
    if (land[ky] > 0).all() and land[ky].max() / land[ky].min() > 5:
        ax.set_yscale("log")
    for axis in (ax.xaxis, ax.yaxis):  # no labels on the minor ticks of a log axis
        axis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_title("χ² of the calibration over two parameters", fontsize=10)
    ax.legend(fontsize=8)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _figure(frame: pd.DataFrame, path: Path, x: str, y: str, title: str) -> None:
    """Per metric, the model's value against the measurement, relative to the measurement [%]."""
    metrics = list(dict.fromkeys(frame["metric"]))
    fig, axes = plt.subplots(1, len(metrics), figsize=(3.2 * len(metrics) + 0.6, 3.4), constrained_layout=True,
                             squeeze=False)
    for ax, metric in zip(axes[0], metrics):
        g = frame[frame["metric"] == metric]
        label, scale = _display(metric)
        xs, ys = g[x] * scale, g[y] * scale
        if "ci_low" in g:
            err = [(g[y] - g["ci_low"]) * scale, (g["ci_high"] - g[y]) * scale]
        else:
            err = g["sigma"] * scale * 1.96
        ax.errorbar(xs, ys, yerr=err, fmt="o", ms=4, capsize=2)
        lo, hi = min(xs.min(), ys.min()), max(xs.max(), ys.max())
        pad = 0.05 * (hi - lo or abs(hi) or 1.0)
        ax.plot([lo - pad, hi + pad], [lo - pad, hi + pad], color="0.6", lw=0.8, ls="--")
        ax.set_xlabel(f"{x} {label}")
        ax.set_ylabel(f"{y} {label}")
        ax.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def is_calibration_folder(directory: Path) -> bool:
    return (Path(directory) / "_calibration.json").is_file() and (Path(directory) / "fit.parquet").is_file()

