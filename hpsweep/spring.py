"""Characteristics of the hydropneumatic spring itself (paper §2, Figures 4-7).

What a designer looks at before the car: gas-spring force and stiffness
against deflection for several charge pressures (Figs. 4-5), and load loops
under a sinusoidal stroke at several frequencies (Figs. 6-7), with and
without oil compressibility (eq. 12), with the energy dissipated per cycle.

``characterise(model, study)`` is the notebook entry point; the CLI command
``hpsweep spring`` wraps it, :func:`write_tables` and :func:`hpsweep.report.figures.spring_figures`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from .core import strut_loop
from .params import Model, ParameterError, SpringStudy  # noqa: F401 (SpringStudy re-exported)
from .physics.damper import BLASIUS_EXPONENT
from .physics.gas_spring import gas_spring_force, gas_spring_stiffness, thermal_dynamic_stiffness
from .physics.strut import strut_force_curve

SAMPLES_PER_CYCLE = 2000
MAX_LOOP_STEP = 1e-5  # [s] largest RK4 step of the compressible loop
# The explicit step must resolve the oil-column dynamics, whose time constant scales as V / beta
# (and vanishes at flow reversal, where the step chatters): dt <= LOOP_STEP_FACTOR * min(V1, V2) / beta.
# 3e7 (Pa s / m³) gives 1e-5 s for the defaults; measured stable, and halving it changes the energy per cycle by < 0.1 %.
LOOP_STEP_FACTOR = 3.0e7




def damping_energy_per_cycle(c_compression, c_rebound, amplitude, frequency):
    """Energy dissipated per cycle by the 1.75-power damper under ``x = X sin(2 pi f t)`` [J].

    ``∮ F_d dx = ∫ C |ẋ|^2.75 dt = (C_com + C_reb) (X w)^2.75 / w · ∫_{-pi/2}^{pi/2} cos^2.75``,
    ``w = 2 pi f``, and ``∫_{-pi/2}^{pi/2} cos^n = sqrt(pi) Γ((n+1)/2) / Γ(n/2 + 1)``.
    The gas spring is conservative and adds nothing.

    Parameters
    ----------
    c_compression, c_rebound : [N (s/m)^1.75]; amplitude : X [m]; frequency : f [Hz]
    """
    n = BLASIUS_EXPONENT + 1.0
    w = 2.0 * math.pi * frequency
    half_cycle = math.sqrt(math.pi) * math.gamma((n + 1.0) / 2.0) / math.gamma(n / 2.0 + 1.0)
    return (c_compression + c_rebound) * (amplitude * w) ** n / w * half_cycle


def loop_energy(frame: pd.DataFrame) -> float:
    """``∮ F dx`` of one sampled cycle [J]: periodic trapezoid rule on ``F ẋ`` (samples evenly spaced in t)."""
    t = frame["t"].to_numpy()
    dt = (t[-1] - t[0]) / (len(t) - 1)
    p = frame["force"].to_numpy() * frame["velocity"].to_numpy()
    return float(dt * (p.sum() - 0.5 * (p[0] + p[-1])))


def force_deflection(model: Model, charge_pressures, deflection) -> pd.DataFrame:
    """Gas-spring force and stiffness against deflection (Figs. 4-5).

    Returns one row per (charge pressure [Pa], deflection [m]) with
    ``gas_force`` [N] and ``stiffness`` [N/m]; NaN beyond gas collapse.
    """
    x = np.asarray(deflection, dtype=float)
    rows = []
    for pc in charge_pressures:
        m = model.replace(charge_pressure=float(pc))
        args = (m.weight, m.area_ratio, m.gas_height, m.polytropic_exponent)
        f = gas_spring_force(x, *args)
        k = gas_spring_stiffness(x, *args)
        rows.append(pd.DataFrame({"charge_pressure": float(pc), "deflection": x,
                                  "gas_force": np.where(np.isfinite(f), f, np.nan),
                                  "stiffness": np.where(np.isfinite(k), k, np.nan)}))
    return pd.concat(rows, ignore_index=True)


def _check_stroke(model: Model, amplitude: float):
    limit = model.gas_height / model.area_ratio
    if amplitude >= limit:
        raise ParameterError("spring.amplitude", amplitude,
                             f"must be below the gas-collapse deflection H0/a = {limit:.4g} m at "
                             f"charge pressure {model.charge_pressure / 1e6:g} MPa")


def loop_incompressible(model: Model, amplitude: float, frequency: float) -> pd.DataFrame:
    """One cycle of the strut's rod force under ``x = X sin(2 pi f t)`` (eqs. 6, 13, 14), incompressible oil.

    The force is the strut law of :mod:`hpsweep.physics.strut` (the kernel's), with the rod
    velocity ``v = -ẋ`` in its rebound-positive convention: ``W + (F_gas - W + F_stop) - F_d(v)``.
    Returns ``t`` [s], ``deflection`` [m], ``velocity`` [m/s] (compression positive) and
    ``force`` [N] (total rod force, static load included).
    """
    _check_stroke(model, amplitude)
    w = 2.0 * math.pi * frequency
    t = np.linspace(0.0, 1.0 / frequency, SAMPLES_PER_CYCLE + 1)
    x = amplitude * np.sin(w * t)
    xdot = amplitude * w * np.cos(w * t)
    spring, damper, _ = strut_force_curve(model, x, -xdot)
    return pd.DataFrame({"t": t, "deflection": x, "velocity": xdot, "force": model.weight + spring - damper})


def strut_curves(model: Model, charge_pressures, deflection) -> pd.DataFrame:
    """Static rod force of the paper's and the physical strut against deflection (docs/model.md §1.1, §4).

    One row per (strut kind, charge pressure [Pa], deflection [m]) with ``force`` [N]
    (``W + F_gas - W + F_stop``, NaN beyond gas collapse), and the marks of the physical
    strut: ``top_out`` [m] (x_top), ``bump_stop`` and ``rebound_stop`` [m] (signed deflections).
    A charge pressure at which the bump stop would lie beyond gas collapse (``model.bump_stop_travel
    >= H0/a``) has no physical strut and only its paper curve.
    """
    x = np.asarray(deflection, dtype=float)
    rows = []
    for kind in ("paper", "physical"):
        for pc in charge_pressures:
            try:
                m = model.replace(charge_pressure=float(pc), strut=kind)
            except ParameterError:  # the bump stop lies beyond gas collapse at this charge: no such physical strut
                continue
            spring, _, collapsed = strut_force_curve(m, x)
            rows.append(pd.DataFrame({"strut": kind, "charge_pressure": float(pc), "deflection": x,
                                      "force": np.where(collapsed, np.nan, m.weight + spring),
                                      "top_out": m.top_out_deflection, "bump_stop": m.bump_stop_position,
                                      "rebound_stop": -m.rebound_stop_position}))
    return pd.concat(rows, ignore_index=True)


MAX_LOOP_STEPS = 1e9  # integration steps of one compressible loop: beyond, the study is refused before it starts


def _loop_substeps(frequency: float, bulk_modulus: float, cylinder_oil_volume: float,
                   accumulator_oil_volume: float) -> int:
    """RK4 steps per output sample of the compressible loop at ``frequency`` [Hz]: the step resolves the oil column."""
    max_step = min(MAX_LOOP_STEP, LOOP_STEP_FACTOR * min(cylinder_oil_volume, accumulator_oil_volume) / bulk_modulus)
    return max(1, math.ceil(1.0 / frequency / SAMPLES_PER_CYCLE / max_step))


def compressible_loop_steps(frequency: float, bulk_modulus: float, cylinder_oil_volume: float,
                            accumulator_oil_volume: float, cycles: int) -> float:
    """Integration steps of :func:`loop_compressible` (as a float: it may be astronomically many)."""
    period_steps = 1.0 / frequency / SAMPLES_PER_CYCLE / min(
        MAX_LOOP_STEP, LOOP_STEP_FACTOR * min(cylinder_oil_volume, accumulator_oil_volume) / bulk_modulus)
    return float(cycles) * SAMPLES_PER_CYCLE * max(1.0, math.ceil(period_steps))


def loop_compressible(model: Model, amplitude: float, frequency: float, bulk_modulus: float,
                      cylinder_oil_volume: float, accumulator_oil_volume: float, cycles: int = 3) -> pd.DataFrame:
    """The last of ``cycles`` cycles of the strut with compressible oil (eq. 12; see :mod:`hpsweep.core.strut_loop`).

    Same columns as :func:`loop_incompressible`; NaN force if the gas collapsed.
    """
    _check_stroke(model, amplitude)
    a1 = model.piston_area
    prm = np.zeros(strut_loop.N_LOOP_PARAM)
    prm[strut_loop.L_A1], prm[strut_loop.L_A2] = a1, a1 / model.area_ratio
    prm[strut_loop.L_P0], prm[strut_loop.L_H0], prm[strut_loop.L_R] = model.static_pressure, model.gas_height, model.polytropic_exponent
    # Valve law p1 - p_g = K |Q|^1.75: with Q = A1 ẋ this is C ẋ^1.75 / A1, so K = C / A1^2.75.
    prm[strut_loop.L_K_COM] = model.compression_coefficient / a1 ** (1.0 + BLASIUS_EXPONENT)
    prm[strut_loop.L_K_REB] = model.rebound_coefficient / a1 ** (1.0 + BLASIUS_EXPONENT)
    if prm[strut_loop.L_K_COM] <= 0 or prm[strut_loop.L_K_REB] <= 0:
        raise ParameterError("model.c_compression", model.c_compression, "the compressible loop needs both damping coefficients > 0")
    prm[strut_loop.L_BETA], prm[strut_loop.L_V1], prm[strut_loop.L_V2] = bulk_modulus, cylinder_oil_volume, accumulator_oil_volume
    w = 2.0 * math.pi * frequency
    prm[strut_loop.L_X], prm[strut_loop.L_OMEGA] = amplitude, w
    period = 1.0 / frequency
    every = _loop_substeps(frequency, bulk_modulus, cylinder_oil_volume, accumulator_oil_volume)
    dt = period / (SAMPLES_PER_CYCLE * every)
    n_steps = cycles * SAMPLES_PER_CYCLE * every
    out = np.full((n_steps // every + 1, 3), np.nan)
    strut_loop.compressible_loop(prm, dt, n_steps, every, out)
    last = out[(cycles - 1) * SAMPLES_PER_CYCLE:]
    t = last[:, 0] - last[0, 0] if np.isfinite(last[0, 0]) else np.linspace(0.0, period, SAMPLES_PER_CYCLE + 1)
    x = amplitude * np.sin(w * t)
    return pd.DataFrame({"t": t, "deflection": x, "velocity": amplitude * w * np.cos(w * t), "force": a1 * last[:, 1]})


@dataclass(frozen=True)
class SpringCharacteristics:
    curves: pd.DataFrame  # Figs. 4-5: charge_pressure, deflection, gas_force, stiffness
    struts: pd.DataFrame  # paper vs physical strut: strut, charge_pressure, deflection, force, top_out, stops
    loops: pd.DataFrame  # Figs. 6-7: frequency, oil ("incompressible"/"compressible"), t, deflection, velocity, force
    energy: pd.DataFrame  # per frequency and oil model: energy per cycle, closed form (incompressible damper)
    damper: pd.DataFrame | None = None  # docs/model.md §11: velocity, blasius, damper (with its knees), friction, total
    thermal: pd.DataFrame | None = None  # docs/model.md §11: the thermal law's |k| and loss angle against frequency


def damper_curve(model: Model, velocity=None) -> pd.DataFrame:
    """The strut's force against its speed (docs/model.md §1.2, §11): ``velocity`` [m/s] (rebound +, default -2..2),
    ``blasius`` (the §1.2 law without valves), ``damper`` (with the blow-off knees), ``friction`` (``F_c
    tanh(v / v_eps)``) and ``total`` = damper + friction [N], the force that resists the stroke; the knees
    ``vb_rebound``, ``vb_compression`` [m/s] (NaN: no valve)."""
    v = np.linspace(-2.0, 2.0, 801) if velocity is None else np.asarray(velocity, dtype=float)
    zero = np.zeros_like(v)
    spring, damper, _ = strut_force_curve(model, zero, v)
    ideal = model.replace(blowoff_velocity_compression=None, blowoff_velocity_rebound=None, seal_friction=0.0)
    _, blasius, _ = strut_force_curve(ideal, zero, v)
    friction = -spring  # at x = 0 the spring part is minus the friction alone
    nan = float("nan")
    return pd.DataFrame({"velocity": v, "blasius": blasius, "damper": damper, "friction": friction,
                         "total": damper + friction,
                         "vb_rebound": nan if model.blowoff_velocity_rebound is None else model.blowoff_velocity_rebound,
                         "vb_compression": nan if model.blowoff_velocity_compression is None
                         else -model.blowoff_velocity_compression})


def thermal_stiffness(model: Model, frequencies=None, amplitude: float = 1e-3, steps_per_cycle: int = 2000,
                      cycles: int | None = None) -> pd.DataFrame:
    """The thermal gas law's dynamic stiffness against frequency (docs/model.md §11), from a sinusoidal stroke of
    ``amplitude`` [m] through the kernel's laws (:func:`hpsweep.core.strut_loop.thermal_stroke_harmonic`) beside the
    closed form :func:`hpsweep.physics.gas_spring.thermal_dynamic_stiffness`: per ``frequency`` [Hz] (default 0.01-30
    Hz) ``stiffness`` = |k| [N/m] and ``loss_angle`` [deg] of the stroke, ``closed_form_stiffness`` and
    ``closed_form_loss_angle``, ``energy_per_cycle`` ∮ F dx [J] and its closed form ``π X² Im k``. The model's own
    ``gas_law`` need not be thermal: the study uses its ``heat_capacity_ratio`` and ``thermal_time_constant``. Enough
    cycles for the temperature's transient (``e^{-t/τ}``) to die out, at least 4 steps a ``τ`` (RK4's stability): ``cycles`` default ``max(3, 12 τ f)`` (3 if
    adiabatic)."""
    from .physics.strut import strut_coefficients

    f = np.geomspace(0.01, 30.0, 61) if frequencies is None else np.asarray(frequencies, dtype=float)
    m = model.replace(gas_law="thermal", strut="paper")  # no stops or top-out in a small stroke
    sp = strut_coefficients(m)
    tau, gamma = m.thermal_time_constant, m.heat_capacity_ratio
    k_iso = m.weight * m.area_ratio / m.gas_height
    rows = []
    out = np.empty(3)
    for fi in f:
        n = cycles or (3 if math.isinf(tau) else int(min(max(3, math.ceil(12.0 * tau * fi) + 1), 2000)))
        steps = steps_per_cycle if math.isinf(tau) else max(steps_per_cycle, math.ceil(4.0 / (fi * tau)))  # dt <= tau/4
        strut_loop.thermal_stroke_harmonic(sp, 2.0 * math.pi * fi, amplitude, steps, n, out)
        k = complex(out[0], out[1]) / amplitude
        kc = complex(thermal_dynamic_stiffness(2.0 * math.pi * fi, k_iso, gamma, tau))
        rows.append({"frequency": float(fi), "stiffness": abs(k), "loss_angle": math.degrees(math.atan2(k.imag, k.real)),
                     "closed_form_stiffness": abs(kc), "closed_form_loss_angle": math.degrees(math.atan2(kc.imag, kc.real)),
                     "energy_per_cycle": float(out[2]), "closed_form_energy": math.pi * amplitude**2 * kc.imag})
    return pd.DataFrame(rows)


def characterise(model: Model, study: SpringStudy, charge_pressures=None) -> SpringCharacteristics:
    """Compute Figs. 4-7 for ``model`` (its charge pressure is used for the loops)."""
    for f in study.frequencies:  # every loop's length is known before any is integrated: refuse what cannot end
        steps = compressible_loop_steps(f, study.bulk_modulus, study.cylinder_oil_volume, study.accumulator_oil_volume,
                                        study.cycles)
        if steps > MAX_LOOP_STEPS:
            raise ParameterError("spring.frequencies", f, f"the compressible-oil loop at {f:g} Hz would take {steps:.3g} "
                                 f"integration steps (at most {MAX_LOOP_STEPS:.0e}); use frequencies of at least "
                                 f"{f * steps / MAX_LOOP_STEPS:.3g} Hz")
    pressures = charge_pressures or study.charge_pressures or (3.0e6, 5.0e6, 7.0e6)
    x = np.linspace(study.deflection_min, study.deflection_max, 601)
    curves = force_deflection(model, pressures, x)
    loops, energy = [], []
    closed = {}
    for f in study.frequencies:
        closed[f] = damping_energy_per_cycle(model.compression_coefficient, model.rebound_coefficient, study.amplitude, f)
        for oil, frame in (
            ("incompressible", loop_incompressible(model, study.amplitude, f)),
            ("compressible", loop_compressible(model, study.amplitude, f, study.bulk_modulus, study.cylinder_oil_volume,
                                               study.accumulator_oil_volume, study.cycles)),
        ):
            frame.insert(0, "oil", oil)
            frame.insert(0, "frequency", float(f))
            loops.append(frame)
            energy.append({"frequency": float(f), "oil": oil, "peak_velocity": study.amplitude * 2 * math.pi * f,
                           "energy_per_cycle": loop_energy(frame), "closed_form_damper": closed[f],
                           "closed_form_friction": 4.0 * model.seal_friction * study.amplitude,
                           "peak_force": float(frame["force"].max()), "min_force": float(frame["force"].min())})
    struts = strut_curves(model, pressures, np.linspace(min(study.deflection_min, -0.25), max(study.deflection_max, 0.20), 901))
    return SpringCharacteristics(curves, struts, pd.concat(loops, ignore_index=True), pd.DataFrame(energy),
                                 damper_curve(model), thermal_stiffness(model))


SPRING_OUTPUTS = ("force_deflection.parquet", "strut_force_deflection.parquet", "loops.parquet", "energy.parquet",
                  "damper_force_velocity.parquet", "thermal_stiffness.parquet", "fig4_force_deflection.png",
                  "fig5_stiffness_deflection.png", "strut_force_deflection.png", "fig6_load_deflection.png",
                  "fig7_load_velocity.png", "damper_force_velocity.png", "thermal_stiffness.png")
"""Every file ``hpsweep spring`` may write (:func:`write_tables`, :func:`hpsweep.report.figures.spring_figures`): what
it claims in its folder before writing (:func:`hpsweep.sweep.store.claim_outputs`)."""


def write_tables(result: SpringCharacteristics, out: Path) -> list[Path]:
    """The characterisation's Parquet tables into ``out`` (each written whole, then renamed); returns their paths.

    The figures are :func:`hpsweep.report.figures.spring_figures`.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, frame in (("force_deflection", result.curves), ("strut_force_deflection", result.struts),
                        ("loops", result.loops), ("energy", result.energy), ("damper_force_velocity", result.damper),
                        ("thermal_stiffness", result.thermal)):
        if frame is None:
            continue
        path = out / f"{name}.parquet"
        tmp = path.with_suffix(".parquet.tmp")
        frame.to_parquet(tmp, index=False)
        tmp.replace(path)
        paths.append(path)
    return paths
