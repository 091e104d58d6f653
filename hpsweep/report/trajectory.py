"""One trajectory's time histories (the channels of the paper's Figures 9-12) and its body-acceleration PSD."""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import pyarrow as pa  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

from ..engine import QUARTER_CAR, kind_of, simulate_history  # noqa: E402
from ..physics.psd import welch_psd  # noqa: E402



def _psd_panel(ax, hist, column: str, warmup: float, ylabel: str, title: str) -> None:
    """Welch PSD of ``hist[column]`` after the warm-up [s], on log axes."""
    after = hist[hist.index >= warmup]
    dt = hist.index[1] - hist.index[0]
    f, p = welch_psd(after[column].to_numpy(), 1.0 / dt, nperseg=min(8192, len(after)))
    ax.loglog(f[1:], p[1:], lw=0.8)
    ax.set_xlim(0.1, 50)
    shown = p[1:][(f[1:] >= 0.1) & (f[1:] <= 50)]
    if shown.size and shown.max() > 0:  # seven decades below the peak: the axis ends where the data's content does
        ax.set_ylim(max(shown[shown > 0].min(), shown.max() * 1e-7), shown.max() * 3)
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel(ylabel)
    ax.set_title(title, loc="left", fontsize=9)
    ax.grid(alpha=0.3, which="both")


def plot_trajectory(hist, warmup: float, title: str, path: Path, window: float = 10.0, model=None) -> None:
    """The wheel and body accelerations, the deflection and the damper force (the channels of the paper's Figures
    9-12) for a ``window`` [s] after the warm-up [s], plus the BA PSD; with a physical strut's
    ``model``, its end stops and top-out are marked on the deflection."""
    part = hist[(hist.index >= warmup) & (hist.index <= warmup + window)]
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), constrained_layout=True)
    rows = [("a_u", 1.0, "unsprung acceleration [m/s²]"), ("a_s", 1.0, "sprung (body) acceleration [m/s²]"),
            ("x", 1e3, "suspension deflection x [mm]"), ("damper_force", 1e-3, "damper force [kN]")]
    for ax, (col, scale, label) in zip(axes, rows):
        ax.plot(part.index, part[col] * scale, lw=0.7)
        ax.set_ylabel(label)
        ax.set_title(label.split(' [')[0], loc="left", fontsize=9)
        ax.grid(alpha=0.3)
    axes[2].axhline(100, color="r", ls="--", lw=0.8)
    axes[2].axhline(-100, color="r", ls="--", lw=0.8, label="±100 mm design stroke")
    if model is not None and model.strut == "physical":
        axes[2].axhline(model.bump_stop_position * 1e3, color="k", lw=1.0, label="end stops")
        axes[2].axhline(-model.rebound_stop_position * 1e3, color="k", lw=1.0)
        if model.spring == "hydropneumatic":
            axes[2].axhline(model.top_out_deflection * 1e3, color="tab:purple", ls=":", lw=1.0, label="top-out")
    axes[2].legend(loc="upper right", fontsize=8)
    axes[3].set_xlabel("time [s]")
    _psd_panel(axes[4], hist, "a_s", warmup, "BA PSD [(m/s²)²/Hz]", "body-acceleration PSD (Welch, Hann)")
    fig.suptitle(title, fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_vehicle_trajectory(hist, warmup: float, title: str, path: Path, window: float = 10.0) -> None:
    """A vehicle's histories (the pitch plane's, the whole vehicle's with its roll and every wheel) for a ``window``
    after the warm-up, plus the seat's PSD."""
    part = hist[(hist.index >= warmup) & (hist.index <= warmup + window)]
    axles = [c for c in hist.columns if c.startswith("x_a")]
    fig, axes = plt.subplots(5, 1, figsize=(9, 12), constrained_layout=True)
    axes[0].plot(part.index, part.a_seat, lw=0.7)
    axes[0].set_ylabel("driver-seat acceleration [m/s²]")
    axes[1].plot(part.index, part.theta * 1e3, lw=0.7, label="pitch θ (nose up)")
    if "phi" in part:  # the whole vehicle (docs/model.md §9)
        axes[1].plot(part.index, part.phi * 1e3, lw=0.7, label="roll φ (left side up)")
        axes[1].legend(loc="upper right", fontsize=8)
    axes[1].set_ylabel("pitch θ, roll φ [mrad]" if "phi" in part else "pitch θ [mrad]")
    for column in axles:
        axle = column.split("_")[-1]
        axes[2].plot(part.index, part[column] * 1e3, lw=0.7, label=axle)
        axes[3].plot(part.index, part[f"strut_force_{axle}"] * 1e-3, lw=0.7, label=axle)
    axes[2].set_ylabel("strut deflection x [mm]")
    axes[3].set_ylabel("strut force - static [kN]")
    axes[2].legend(loc="upper right", fontsize=8, ncol=min(len(axles), 6))
    axes[3].set_xlabel("time [s]")
    for ax in axes[:4]:
        ax.grid(alpha=0.3)
    _psd_panel(axes[4], hist, "a_seat", warmup, "seat PSD [(m/s²)²/Hz]", "driver-seat acceleration PSD (Welch, Hann)")
    fig.suptitle("\n".join(textwrap.wrap(title, 110)), fontsize=10)  # a swept point's label can be long
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_trajectory(sweep, point: int, seed: int, folder: Path) -> tuple[Path, Path, str]:
    """Simulate one trajectory of a sweep; write its histories (Parquet) and figure (PNG)."""
    p = sweep.points[point]
    kind = kind_of(p.model)
    hist, status = simulate_history(p.model, p.road, p.run, seed=seed)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    stem = f"{sweep.name}-point{point}-seed{seed}"
    table = pa.Table.from_pandas(hist.reset_index(), preserve_index=False)
    units = {k: v for k, v in kind.trace_units().items() if k in table.column_names}
    table = table.replace_schema_metadata({"units": str(units), "status": status})
    parquet = folder / f"{stem}.parquet"
    tmp = folder / f".{stem}.tmp"
    pq.write_table(table, tmp)
    tmp.replace(parquet)
    from .tables import format_value

    label = ", ".join(f"{k.replace('_', ' ')} = {format_value(k, v)}" for k, v in p.values.items()) or "base configuration"
    png = folder / f"{stem}.png"
    title = f"{sweep.title}: point {point} ({label}), seed {seed} [{status}]"
    if kind is QUARTER_CAR:
        plot_trajectory(hist, p.run.warmup, title, png, model=p.model)
    else:
        plot_vehicle_trajectory(hist, p.run.warmup, title, png)
    return parquet, png, status
