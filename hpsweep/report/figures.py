"""Figures that are not part of a results folder's report: the spring study and the ride-limiting speed.

Matplotlib is imported here only, with the Agg backend (no display needed).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def spring_figures(result, model, study, out: Path) -> list[Path]:
    """PNG figures of a spring characterisation (:func:`hpsweep.spring.characterise`): Figs. 4-7 and the strut curves."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    w = model.weight
    curves = result.curves
    for fig_no, column, scale, label, name in (
        (4, "gas_force", 1e-3, "gas-spring force [kN]", "fig4_force_deflection"),
        (5, "stiffness", 1e-3, "stiffness [kN/m]", "fig5_stiffness_deflection"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
        for pc, g in curves.groupby("charge_pressure"):
            ax.plot(g["deflection"] * 1e3, g[column] * scale, label=f"{pc / 1e6:g} MPa")
        top = (8 * w if column == "gas_force" else 8 * model.replace(charge_pressure=max(curves["charge_pressure"])).gas_stiffness)
        ax.set_ylim(0, min(np.nanmax(curves[column]), top) * scale)
        ax.axvline(0, color="0.7", lw=0.8)
        ax.set_xlabel("deflection x [mm] (compression +)")
        ax.set_ylabel(label)
        ax.set_title(f"Fig. {fig_no}: {label.split(' [')[0]} vs deflection (r = {model.polytropic_exponent:g})", fontsize=10)
        ax.legend(title="charge pressure", fontsize=8)
        ax.grid(alpha=0.3)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)

    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    fig, ax = plt.subplots(figsize=(7, 4.6), constrained_layout=True)
    for i, (pc, g) in enumerate(result.struts.groupby("charge_pressure")):
        color = colors[i % len(colors)]
        for kind, style in (("paper", ":"), ("physical", "-")):
            h = g[g["strut"] == kind]
            if h.empty:
                continue
            ax.plot(h["deflection"] * 1e3, h["force"] * 1e-3, style, color=color, lw=1.3,
                    label=f"{pc / 1e6:g} MPa, {kind}")
        if not (g["strut"] == "physical").any():
            continue
        h = g[g["strut"] == "physical"].iloc[0]
        ax.axvline(h["top_out"] * 1e3, color=color, ls="--", lw=0.8)
        ax.annotate("top-out", (h["top_out"] * 1e3, 0.2 * w * 1e-3), rotation=90, fontsize=7, color=color,
                    ha="right", va="bottom")
    first = result.struts[result.struts["strut"] == "physical"].iloc[0]
    for travel, name in ((first["bump_stop"], "bump stop"), (first["rebound_stop"], "rebound stop")):
        ax.axvspan(travel * 1e3, (travel + np.sign(travel) * 1.0) * 1e3, color="0.85", zorder=0)
        ax.annotate(name, (travel * 1e3, 3.0 * w * 1e-3), rotation=90, fontsize=7, ha="right")
    ax.set_ylim(0, 5 * w * 1e-3)
    ax.set_xlim(result.struts["deflection"].min() * 1e3, result.struts["deflection"].max() * 1e3)
    ax.axhline(w * 1e-3, color="0.6", lw=0.8)
    ax.set_xlabel("deflection x [mm] (compression +)")
    ax.set_ylabel("static rod force [kN]")
    ax.set_title("Paper strut (dotted, eq. 6 everywhere) vs physical strut (docs/model.md §4: top-out, end stops)", fontsize=9)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    path = out / "strut_force_deflection.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    paths.append(path)

    loops = result.loops
    for fig_no, column, scale, label, name in (
        (6, "deflection", 1e3, "deflection x [mm] (compression +)", "fig6_load_deflection"),
        (7, "velocity", 1.0, "velocity dx/dt [m/s] (compression +)", "fig7_load_velocity"),
    ):
        fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
        for i, (f, g) in enumerate(loops.groupby("frequency")):
            for oil, style in (("incompressible", "-"), ("compressible", "--")):
                h = g[g["oil"] == oil]
                ax.plot(h[column] * scale, h["force"] * 1e-3, style, color=colors[i % len(colors)],
                        label=f"{f:g} Hz" if oil == "incompressible" else None, lw=1.2)
        ax.set_xlabel(label)
        ax.set_ylabel("rod force [kN]")
        ax.set_title(f"Fig. {fig_no}: load loops, X = {study.amplitude * 1e3:g} mm, "
                     f"{model.charge_pressure / 1e6:g} MPa (dashed: compressible oil)", fontsize=9)
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        path = out / f"{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    if result.damper is not None:
        paths.append(_damper_figure(result.damper, model, out / "damper_force_velocity.png"))
    if getattr(result, "thermal", None) is not None:
        paths.append(_thermal_figure(result.thermal, model, out / "thermal_stiffness.png"))
    return paths


def _thermal_figure(d, model, path: Path) -> Path:
    """The thermal gas law's dynamic stiffness and loss angle against frequency (docs/model.md §11): the stroke through
    the kernel's laws (markers) on the closed form (line), the isothermal and adiabatic limits dotted."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True, constrained_layout=True)
    f = d["frequency"]
    k_iso = model.weight * model.area_ratio / model.gas_height
    a1.semilogx(f, d["closed_form_stiffness"] * 1e-3, "-", lw=1.4, label="k_iso (1 + jωγτ) / (1 + jωτ)")
    a1.semilogx(f, d["stiffness"] * 1e-3, "o", ms=3, mfc="none", label="stroke through the kernel's law, X = 1 mm")
    for value, name in ((k_iso, "isothermal"), (model.heat_capacity_ratio * k_iso, "adiabatic")):
        a1.axhline(value * 1e-3, color="0.5", ls=":", lw=0.9)
        a1.annotate(name, (f.iloc[0], value * 1e-3), fontsize=7, va="bottom")
    a1.set_ylabel("|k| [kN/m]")
    a1.set_title(f"Gas spring with heat transfer, τ = {model.thermal_time_constant:g} s, γ = "
                 f"{model.heat_capacity_ratio:g}, {model.charge_pressure / 1e6:g} MPa (docs/model.md §11)", fontsize=9)
    a1.legend(fontsize=8)
    a1.grid(alpha=0.3, which="both")
    a2.semilogx(f, d["closed_form_loss_angle"], "-", lw=1.4)
    a2.semilogx(f, d["loss_angle"], "o", ms=3, mfc="none")
    a2.set_xlabel("stroke frequency [Hz]")
    a2.set_ylabel("loss angle arg k [deg]")
    a2.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _damper_figure(d, model, path: Path) -> Path:
    """The strut's force against its speed (docs/model.md §11): the §1.2 law, the blow-off knees, the friction."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4), constrained_layout=True)
    v = d["velocity"]
    ax.plot(v, d["blasius"] * 1e-3, ":", color="0.4", lw=1.2, label="Blasius law (§1.2, no valves)")
    ax.plot(v, d["damper"] * 1e-3, "-", lw=1.4, label="damper with blow-off")
    if (d["friction"] != 0).any():
        ax.plot(v, d["friction"] * 1e-3, "--", lw=1.0, label=f"seal friction ±{model.seal_friction:g} N")
        ax.plot(v, d["total"] * 1e-3, "-", lw=1.8, label="damper + friction")
    for column, name in (("vb_rebound", "rebound"), ("vb_compression", "compression")):
        knee = d[column].iloc[0]
        if np.isfinite(knee):
            ax.axvline(knee, color="0.6", lw=0.8, ls="--")
            ax.annotate(f"{name} blow-off {abs(knee):g} m/s", (knee, 0.0), rotation=90, fontsize=7, ha="right",
                        va="bottom")
    ax.axhline(0, color="0.7", lw=0.8)
    ax.axvline(0, color="0.7", lw=0.8)
    ax.set_xlabel("strut speed v = ż_s - ż_u [m/s] (rebound +)")
    ax.set_ylabel("force resisting the stroke [kN]")
    ax.set_title("The strut's damping as built (docs/model.md §11)", fontsize=10)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


LIMIT_FIXED = ("configuration", "criterion", "criterion_value", "status", "limit_speed", "limit_speed_ci", "evaluations",
               "limit_speed_kmh", "limit_speed_ci_kmh", "rim_contact")  # limits.csv's columns that are no label


def plot_limits(limits: pd.DataFrame, evals: pd.DataFrame, criterion, path) -> None:
    """The criterion's metric against speed for every configuration, the criterion line and each limit with its CI:
    one panel per value of the first varying label where there are two or more (small multiples: at most 6 lines
    a panel), the legend outside."""
    from .tables import value_label

    labels = [c for c in limits.columns if c not in LIMIT_FIXED]
    varying = [c for c in labels if limits[c].nunique() > 1]
    facet = varying[0] if len(varying) >= 2 else None
    keys = list(dict.fromkeys(limits[facet])) if facet else [None]
    fig, axes = plt.subplots(1, len(keys), figsize=(5.2 * len(keys) + 2.4, 4.6), squeeze=False, sharey=True,
                             layout="constrained")
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    shown = [c for c in (varying if varying else labels) if c != facet]
    from ..metrics import metric_of

    for ax, key in zip(axes[0], keys):
        part = limits if facet is None else limits[limits[facet] == key]
        for i, (_, row) in enumerate(part.iterrows()):
            e = evals[evals["configuration"] == row["configuration"]]
            color = colors[i % len(colors)]
            name = ", ".join(value_label(c, row[c]) for c in shown) or "configuration"
            ax.errorbar(e["speed"] * 3.6, e["estimate"], yerr=e["half_width"], fmt="o-", ms=3, color=color,
                        label=name, capsize=2, lw=1)
            if row["status"] == "found":
                ax.axvline(row["limit_speed"] * 3.6, color=color, ls=":", lw=1)
                ax.axvspan((row["limit_speed"] - row["limit_speed_ci"]) * 3.6,
                           (row["limit_speed"] + row["limit_speed_ci"]) * 3.6, color=color, alpha=0.15)
        ax.axhline(criterion.value, color="k", ls="--", lw=1,
                   label=f"criterion {criterion.name} = {criterion.value:g} {criterion.unit}")
        ax.set_xlabel("speed [km/h]")
        ax.grid(alpha=0.3)
        if facet is not None:
            ax.set_title(value_label(facet, key), fontsize=9, loc="left")
    axes[0][0].set_ylabel(f"{metric_of(criterion.metric).label} [{criterion.unit}]")
    handles, names = axes[0][0].get_legend_handles_labels()
    fig.legend(handles, names, fontsize=8, loc="outside right center", frameon=False)
    kind = "Shock" if criterion.name == "peak-accel" else "Ride"
    fig.suptitle(f"{kind}-limiting speed (bisection with common random numbers; 95 % CI; dotted: the limits)",
                 fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _si_unit(column: str) -> str:
    """The SI unit of a swept column (a [model] or [road] key of the parameter registry), or "-"."""
    from ..sweep.spec import PARAMETER_INFO

    for info in PARAMETER_INFO.values():
        if column in info:
            return info[column]["unit"] if info[column]["unit"] not in ("", "1") else "-"
    return "-"


def plot_road_fit(fit, path, title: str) -> None:
    """Spatial PSD of a profile with its ISO 8608 fit and the A-H class bands (geometric means, w = 2)."""
    from ..physics.profile import CLASS_LETTERS
    from ..physics.road import ISO_8608_ROUGHNESS, REFERENCE_WAVENUMBER

    n = fit.wavenumber[1:]
    fig, ax = plt.subplots(figsize=(7, 4.6), constrained_layout=True)
    ax.loglog(n, fit.psd[1:], lw=0.8, color="k", label="profile (Welch)")
    if fit.band_centres is not None:
        ax.loglog(fit.band_centres, fit.band_psd, "o", color="tab:red", ms=4, label="third-octave band averages")
    band = np.geomspace(*fit.band, 50)
    ax.loglog(band, fit.roughness * (band / REFERENCE_WAVENUMBER) ** -fit.waviness, "r-", lw=2,
              label=f"fit: G_d(n0) = {fit.roughness:.3g} m³, w = {fit.waviness:.2f} -> class {fit.iso_class}")
    if fit.two_slope_roughness is not None:
        w = np.where(band < REFERENCE_WAVENUMBER, fit.waviness_low, fit.waviness_high)
        ax.loglog(band, fit.two_slope_roughness * (band / REFERENCE_WAVENUMBER) ** -w, "--", color="tab:blue", lw=1.6,
                  label=f"two lines: G_d(n0) = {fit.two_slope_roughness:.3g} m³, w1 = {fit.waviness_low:.2f}, "
                        f"w2 = {fit.waviness_high:.2f} -> class {fit.two_slope_class}")
    lines = np.geomspace(n.min(), n.max(), 50)
    for k, letter in enumerate(CLASS_LETTERS):
        upper = 32e-6 * 4.0**k  # band limits at the geometric mean between neighbouring classes
        ax.fill_between(lines, upper / 4 * (lines / REFERENCE_WAVENUMBER) ** -2, upper * (lines / REFERENCE_WAVENUMBER) ** -2,
                        color=plt.cm.viridis(k / 7), alpha=0.3, lw=0)
        ax.text(lines[-1], ISO_8608_ROUGHNESS[letter] * (lines[-1] / REFERENCE_WAVENUMBER) ** -2, f" {letter}", fontsize=8,
                va="center")
    ax.set_xlabel("spatial frequency n [cycles/m]")
    ax.set_ylabel("displacement PSD G_d(n) [m³]")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_limit_curve(limits: pd.DataFrame, column: str, criterion, path) -> None:
    """The limiting speed against one swept parameter (e.g. the shock curve: speed against obstacle height)."""
    from .tables import column_label

    found = limits[limits["status"] == "found"]
    fig, ax = plt.subplots(figsize=(6, 4.2), constrained_layout=True)
    scale = 1e-6 if column.endswith("pressure") else (3.6 if column == "speed" else 1.0)  # column_label's units
    ci = found["limit_speed_ci"].fillna(0.0) * 3.6  # deterministic roads have no Monte Carlo interval
    ax.errorbar(found[column] * scale, found["limit_speed"] * 3.6, yerr=ci, fmt="o-", capsize=3,
                label=f"{criterion.name} = {criterion.value:g} {criterion.unit} (95 % CI)")
    above = limits[limits["status"] == "above"]
    if len(above):
        ax.plot(above[column] * scale, np.zeros(len(above)), "^", color="0.5", label="not reached in the search range")
    ax.set_xlabel(column_label(column) if column_label(column) != column.replace("_", " ") else
                  f"{column.replace('_', ' ')} [{_si_unit(column)}]")
    ax.set_ylabel("limiting speed [km/h]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(f"Limiting speed against {column.replace('_', ' ')}", fontsize=10)
    fig.savefig(path, dpi=110)
    plt.close(fig)
