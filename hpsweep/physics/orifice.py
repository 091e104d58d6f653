"""Blasius damping from orifice geometry (paper §2.2, eqs. 7-11 and 13; docs/model.md §1.2).

Turbulent flow through a restriction of length ``L``, diameter ``D`` and area
``A`` loses pressure with the Blasius friction factor ``0.3164 Re^-0.25``,
valid for ``Re`` from about 4e3 to 1e5 (smooth pipes). Substituting
``Re = (Q/A) D / nu`` makes the drop proportional to ``Q^1.75``; the geometry
then enters only through the *flow resistance* ``R = L / (D^1.25 A^1.75)``
[m^-3.75], and parallel orifices, long channels in series and the damper
coefficient of docs/model.md §1.2 all follow from combining resistances.

All functions take SI inputs and work on numpy arrays elementwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError, is_number
from .damper import BLASIUS_EXPONENT

BLASIUS_CONSTANT = 0.3164  # Blasius friction-factor constant [-] (eq. 7)
BLASIUS_RANGE = (4.0e3, 1.0e5)  # Reynolds numbers where the Blasius law holds [-]


def reynolds_number(flow, diameter, area, viscosity):
    """Reynolds number of the flow through one restriction, eq. (8).

    Parameters
    ----------
    flow : volume flow rate Q [m³/s] (its magnitude is used)
    diameter : hydraulic diameter D [m]
    area : flow area A [m²] (mean velocity Q/A)
    viscosity : kinematic viscosity ν [m²/s]
    """
    return np.abs(flow) / area * diameter / viscosity


def pressure_drop_darcy(flow, length, diameter, area, density, viscosity):
    """Pressure drop of one restriction with the Blasius friction factor, eq. (7) [Pa].

    ``Δp = 0.3164 L / (Re^0.25 D) · ρ Q² / (2 A²)``, with ``Re`` from eq. (8);
    signed like ``flow``.

    Parameters
    ----------
    flow : Q [m³/s]; length : L [m]; diameter : D [m]; area : A [m²];
    density : ρ [kg/m³]; viscosity : ν [m²/s]
    """
    re = reynolds_number(flow, diameter, area, viscosity)
    return np.sign(flow) * BLASIUS_CONSTANT * length / (re**0.25 * diameter) * density * flow**2 / (2.0 * area**2)


def flow_resistance(length, diameter, area):
    """Blasius flow resistance ``R = L / (D^1.25 A^1.75)`` of one restriction [m^-3.75] (eq. 9)."""
    return length / (diameter**1.25 * area**BLASIUS_EXPONENT)


def parallel_resistance(resistances):
    """Resistance of restrictions in parallel, eq. (10) [m^-3.75].

    They share the pressure drop and add their flows, so
    ``R = (Σ R_i^(-1/1.75))^(-1.75)``: ``n`` identical orifices give ``R / n^1.75``.
    """
    r = np.asarray(resistances, dtype=float)
    return float(np.sum(r ** (-1.0 / BLASIUS_EXPONENT)) ** -BLASIUS_EXPONENT)


def identical_parallel_resistance(resistance: float, count: int) -> float:
    """``count`` identical restrictions of ``resistance`` in parallel, eq. (10): ``R / n^1.75`` [m^-3.75], in
    closed form (no list of ``count`` entries: any count fits in memory)."""
    return float(resistance) / float(count) ** BLASIUS_EXPONENT


def series_resistance(resistances):
    """Resistance of restrictions in series (eq. 11: the long channel after the valves) [m^-3.75].

    They carry the same flow and add their pressure drops, so the resistances add.
    """
    return float(np.sum(np.asarray(resistances, dtype=float)))


def pressure_drop(flow, resistance, density, viscosity):
    """Blasius pressure drop ``0.1582 ρ ν^0.25 R |Q|^1.75 sign(Q)``, eqs. (9)-(11) [Pa].

    Parameters
    ----------
    flow : Q [m³/s]; resistance : R [m^-3.75] (:func:`flow_resistance`, combined
    by :func:`parallel_resistance` / :func:`series_resistance`);
    density : ρ [kg/m³]; viscosity : ν [m²/s]
    """
    return BLASIUS_CONSTANT / 2.0 * density * viscosity**0.25 * resistance * np.abs(flow) ** BLASIUS_EXPONENT * np.sign(flow)


def damping_coefficient(piston_area, density, viscosity, flow_resistance):
    """Damper coefficient from geometry, eq. (13) [N (s/m)^1.75].

    ``C = 0.1582 A1^2.75 ρ ν^0.25 C_d``: the force ``A1 Δp`` with ``Q = A1 ẋ``
    is then ``C ẋ^1.75`` (docs/model.md §1.2).

    Parameters
    ----------
    piston_area : A1 [m²]; density : ρ [kg/m³]; viscosity : ν [m²/s];
    flow_resistance : C_d, the combined resistance of the valve set and channel [m^-3.75]
    """
    return BLASIUS_CONSTANT / 2.0 * piston_area ** (1.0 + BLASIUS_EXPONENT) * density * viscosity**0.25 * flow_resistance


def _error(key, value, allowed):
    return ParameterError(key, value, allowed)


@dataclass(frozen=True)
class Orifice:
    """``count`` identical restrictions in parallel: diameter [m], length [m], area [m²] (default πD²/4)."""

    diameter: float
    length: float
    count: int = 1
    area: float | None = None

    def __post_init__(self):
        for key in ("diameter", "length"):
            v = getattr(self, key)
            if not (is_number(v) and v > 0):
                raise _error(key, v, "must be a positive length in metres")
        if not (isinstance(self.count, int) and not isinstance(self.count, bool) and self.count >= 1):
            raise _error("count", self.count, "must be a positive integer")
        if self.area is not None and not (is_number(self.area) and self.area > 0):
            raise _error("area", self.area, "must be a positive area in m²")

    @property
    def flow_area(self) -> float:
        return self.area if self.area is not None else math.pi * self.diameter**2 / 4.0

    @property
    def resistance(self) -> float:
        """Resistance of the ``count`` restrictions together [m^-3.75]."""
        return identical_parallel_resistance(flow_resistance(self.length, self.diameter, self.flow_area), self.count)


@dataclass(frozen=True)
class DampingGeometry:
    """Valve sets for compression and rebound, the long channel, and the oil (paper §2.2).

    ``compression`` / ``rebound``: the orifice groups open in that stroke (in
    parallel with each other, eq. 10); ``tube``: the channel between cylinder
    and accumulator, in series with either set (eq. 11), or None.
    Oil density [kg/m³] and kinematic viscosity [m²/s] (paper: ν = 20 mm²/s).
    """

    compression: tuple[Orifice, ...]
    rebound: tuple[Orifice, ...]
    tube: Orifice | None = None
    oil_density: float = 870.0
    oil_viscosity: float = 20e-6

    def __post_init__(self):
        for key in ("compression", "rebound"):
            if not getattr(self, key):
                raise _error(key, list(getattr(self, key)), "must list at least one orifice")
        for key in ("oil_density", "oil_viscosity"):
            v = getattr(self, key)
            if not (is_number(v) and v > 0):
                raise _error(key, v, "must be positive")

    def flow_resistance(self, stroke: str) -> float:
        """C_d of eq. (13) for ``stroke`` "compression" or "rebound": valve set + channel [m^-3.75]."""
        valves = parallel_resistance([o.resistance for o in getattr(self, stroke)])
        return series_resistance([valves] + ([self.tube.resistance] if self.tube else []))

    def coefficients(self, piston_area: float) -> tuple[float, float]:
        """``(C_com, C_reb)`` [N (s/m)^1.75] from eq. (13)."""
        return tuple(damping_coefficient(piston_area, self.oil_density, self.oil_viscosity, self.flow_resistance(s))
                     for s in ("compression", "rebound"))

    def reynolds_numbers(self, piston_area: float, velocity: float, stroke: str) -> dict[str, float]:
        """Reynolds number of each restriction at rod speed ``velocity`` [m/s] in ``stroke``.

        The flow ``Q = A1 |v|`` splits between parallel groups in proportion
        to ``R_i^(-1/1.75)`` (equal pressure drop) and then equally within a group.
        """
        q = piston_area * abs(velocity)
        group = getattr(self, stroke)
        weights = np.array([o.resistance ** (-1.0 / BLASIUS_EXPONENT) for o in group])
        out = {}
        for i, (o, w) in enumerate(zip(group, weights / weights.sum())):
            out[f"{stroke}[{i}]"] = float(reynolds_number(q * w / o.count, o.diameter, o.flow_area, self.oil_viscosity))
        if self.tube:
            out["tube"] = float(reynolds_number(q / self.tube.count, self.tube.diameter, self.tube.flow_area, self.oil_viscosity))
        return out

    def blasius_range_problems(self, piston_area: float, velocities) -> list[str]:
        """One line per (stroke, restriction, rod speed) whose Reynolds number leaves :data:`BLASIUS_RANGE`."""
        lo, hi = BLASIUS_RANGE
        problems = []
        for stroke in ("compression", "rebound"):
            for v in velocities:
                for name, re in self.reynolds_numbers(piston_area, v, stroke).items():
                    if not lo <= re <= hi:
                        problems.append(f"{name} at {v:g} m/s: Re = {re:.3g}, outside the Blasius range "
                                        f"{lo:.0e} .. {hi:.0e} (the 1.75 power law is then an extrapolation)")
        return problems
