"""The vehicle as data: generalised coordinates, a constant mass matrix, force elements along constant rows, output rows.

A vehicle (the quarter car, the pitch plane, the whole vehicle, and whatever is declared next: a frame mode, a cab, a
seat in three axes) is a :class:`Structure`: ``n`` generalised coordinates ``q``, a constant symmetric
positive-definite mass matrix ``M``, and force elements. Element ``e`` acts along a constant row ``g_e`` of the
coordinates: its deflection is ``d_e = g_e·q - r_e`` (``r_e`` a road input, or none), its rate ``ḋ_e = g_e·q̇``, and
its force ``F_e`` (positive where it resists ``d_e``: a spring ``F = k d``) returns to the coordinates as the
generalised force ``-g_eᵀ F_e``, so that

    M q̈ = -Σ_e g_eᵀ F_e(d_e, ḋ_e).

A row touches a few coordinates (a strut: the body's heave, pitch and roll and its wheel; an anti-roll bar's twist
``φ - (z_uL - z_uR)/B``: three), which is what a kernel or a linear builder exploits. Outputs are rows too: a metric is
a row of ``q``, ``q̇`` or ``q̈`` (:class:`Output`).

The linear system of a structure (:meth:`Structure.linear_system`) is the one state-space builder of the linear twins
and the exact references (docs/model.md §1.6, §5, §9): each element's linear (or linearised) ``k_e``, ``c_e`` give
``K = Σ k_e g_e g_eᵀ``, ``C = Σ c_e g_e g_eᵀ`` and the road input matrix ``Σ k_e g_e`` (column ``r_e``).

No numba and nothing above numpy: the declarations of :mod:`hpsweep.bodies` and :mod:`hpsweep.physics.linear` build
on it, and a kernel packs its rows.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

ELEMENT_KINDS = ("strut", "tyre", "spring")  # the laws an element may carry (a strut's and a tyre's are per wheel)
QUANTITIES = ("q", "v", "a")  # what an output row reads: the coordinates, their rates, their accelerations
ORDERS = ("blocks", "interleaved")  # state orders of the linear system: (q, q̇), or (q_1, q̇_1, q_2, q̇_2, …)


def _finite(value, what: str) -> float:
    value = float(value)
    if not np.isfinite(value):
        raise ValueError(f"{what} = {value!r}: must be finite")
    return value


@dataclass(frozen=True, eq=False)
class Element:
    """A force element along the constant row ``g`` of the coordinates (:mod:`hpsweep.structure`).

    kind : one of :data:`ELEMENT_KINDS` (``"strut"``: a wheel's strut law, ``"tyre"``: a wheel's tyre law, which reads a
        road input; ``"spring"``: a linear spring and damper, a seat or an anti-roll bar)
    row : ``((coordinate, coefficient), …)``: ``g`` by its nonzero entries [-, or m for a rotation's lever]
    stiffness : ``k`` [N/m] of the linear law or the linearisation (``F = k d + c ḋ``)
    damping : ``c`` [N s/m]
    input : the road input ``r`` the deflection is measured from (``d = g·q - r``), or -1 for none
    wheel : the wheel whose law a strut or tyre element carries (-1 for a spring)
    label : a name for messages and tables
    """

    kind: str
    row: tuple
    stiffness: float = 0.0
    damping: float = 0.0
    input: int = -1
    wheel: int = -1
    label: str = ""

    def __post_init__(self):
        if self.kind not in ELEMENT_KINDS:
            raise ValueError(f"element {self.label!r}: kind {self.kind!r} is not one of {', '.join(ELEMENT_KINDS)}")
        row = tuple((int(i), _finite(c, f"element {self.label!r}: a row coefficient")) for i, c in self.row)
        if not row:
            raise ValueError(f"element {self.label!r}: its row touches no coordinate")
        index = [i for i, _ in row]
        if min(index) < 0 or len(set(index)) != len(index):
            raise ValueError(f"element {self.label!r}: row coordinates {index} must be distinct and >= 0")
        object.__setattr__(self, "row", row)
        for name in ("stiffness", "damping"):
            if _finite(getattr(self, name), f"element {self.label!r}: {name}") < 0.0:
                raise ValueError(f"element {self.label!r}: {name} = {getattr(self, name)!r} must be >= 0")
            object.__setattr__(self, name, float(getattr(self, name)))
        if int(self.input) < -1:
            raise ValueError(f"element {self.label!r}: input = {self.input!r} must be a road input's index or -1")
        if self.input >= 0 and self.damping != 0.0:
            # a damper on a road input reads the road's rate, which the linear system's input does not carry
            raise ValueError(f"element {self.label!r}: damping on a road input is not supported by the linear system")

    def dense(self, n: int) -> np.ndarray:
        """``g`` as a vector of the ``n`` coordinates."""
        g = np.zeros(n)
        for i, c in self.row:
            g[i] = c
        return g


@dataclass(frozen=True, eq=False)
class Output:
    """An output: the row ``row`` (over the coordinates) of ``q``, ``q̇`` or ``q̈`` (``quantity`` ``"q"``, ``"v"``,
    ``"a"``), optionally less a road input ``input`` (a tyre's deflection ``z_u - r``)."""

    quantity: str
    row: tuple
    input: int = -1

    def __post_init__(self):
        if self.quantity not in QUANTITIES:
            raise ValueError(f"output quantity {self.quantity!r} is not one of {', '.join(QUANTITIES)}")
        object.__setattr__(self, "row", tuple((int(i), _finite(c, "an output coefficient")) for i, c in self.row))


class LinearSystem(NamedTuple):
    """``dx/dt = a x + b r`` with ``x`` the coordinates and their rates (in the order asked for) and ``r`` the road
    inputs; each output ``y = rows[name] x + feedthrough[name] r`` (the feedthrough: an acceleration's share of a road
    input, or minus the input a deflection is measured from)."""

    a: np.ndarray
    b: np.ndarray
    rows: dict
    feedthrough: dict


@dataclass(frozen=True, eq=False)
class Structure:
    """A vehicle as data (:mod:`hpsweep.structure`).

    coordinates : the names of the generalised coordinates ``q`` [m or rad]
    mass : the constant symmetric positive-definite mass matrix ``M`` [kg, kg m, kg m²], ``n x n``
    elements : the force elements (:class:`Element`), each along a row of ``q``
    n_inputs : the number of road inputs the elements read
    outputs : ``{name: Output}``, each a row of ``q``, ``q̇`` or ``q̈``
    """

    coordinates: tuple
    mass: np.ndarray
    elements: tuple
    n_inputs: int = 0
    outputs: dict = field(default_factory=dict)

    def __post_init__(self):
        coordinates = tuple(str(c) for c in self.coordinates)
        n = len(coordinates)
        if n == 0 or len(set(coordinates)) != n:
            raise ValueError(f"coordinates {coordinates}: must be at least one, each named once")
        mass = np.array(self.mass, dtype=float)
        if mass.shape != (n, n) or not np.all(np.isfinite(mass)):
            raise ValueError(f"the mass matrix must be a finite {n} x {n} matrix, got shape {mass.shape}")
        if not np.array_equal(mass, mass.T):
            raise ValueError("the mass matrix must be symmetric")
        try:
            np.linalg.cholesky(mass)
        except np.linalg.LinAlgError:
            raise ValueError("the mass matrix must be positive definite") from None
        mass.setflags(write=False)
        elements = tuple(self.elements)
        for e in elements:
            if not isinstance(e, Element):
                raise TypeError(f"an element must be an Element, got {type(e).__name__}")
            if max(i for i, _ in e.row) >= n:
                raise ValueError(f"element {e.label!r}: its row touches a coordinate beyond the {n} declared")
            if e.input >= int(self.n_inputs):
                raise ValueError(f"element {e.label!r}: input {e.input} beyond the {self.n_inputs} road inputs")
        for name, out in self.outputs.items():
            if not isinstance(out, Output):
                raise TypeError(f"output {name!r} must be an Output, got {type(out).__name__}")
            if any(i >= n for i, _ in out.row) or out.input >= int(self.n_inputs):
                raise ValueError(f"output {name!r}: its row reads beyond the structure")
        object.__setattr__(self, "coordinates", coordinates)
        object.__setattr__(self, "mass", mass)
        object.__setattr__(self, "elements", elements)
        object.__setattr__(self, "n_inputs", int(self.n_inputs))
        object.__setattr__(self, "outputs", dict(self.outputs))

    @property
    def n(self) -> int:
        """The number of coordinates."""
        return len(self.coordinates)

    def index(self, name: str) -> int:
        """The position of coordinate ``name``."""
        return self.coordinates.index(name)

    def stiffness_matrix(self) -> np.ndarray:
        """``K = Σ k_e g_e g_eᵀ`` [N/m]."""
        return self._assemble("stiffness")

    def damping_matrix(self) -> np.ndarray:
        """``C = Σ c_e g_e g_eᵀ`` [N s/m]."""
        return self._assemble("damping")

    def _assemble(self, name: str) -> np.ndarray:
        n = self.n
        out = np.zeros((n, n))
        for e in self.elements:
            value = getattr(e, name)
            if value != 0.0:
                g = e.dense(n)
                out += value * np.outer(g, g)
        return out

    def input_matrix(self) -> np.ndarray:
        """The road inputs' generalised forces per metre, ``Σ k_e g_e`` in column ``r_e`` [N/m], ``n x n_inputs``."""
        out = np.zeros((self.n, self.n_inputs))
        for e in self.elements:
            if e.input >= 0:
                for i, c in e.row:
                    out[i, e.input] += e.stiffness * c
        return out

    def _solve_mass(self, rhs: np.ndarray) -> np.ndarray:
        """``M⁻¹ rhs``: a diagonal mass matrix divides row by row (exactly the quotients a hand-written equation of
        motion forms), any other is solved."""
        diag = np.diag(self.mass)
        if np.array_equal(self.mass, np.diag(diag)):
            return rhs / diag[:, None]
        return np.linalg.solve(self.mass, rhs)

    def linear_system(self, order: str = "blocks") -> LinearSystem:
        """The linear system of the elements' ``k_e``, ``c_e`` (:class:`LinearSystem`): ``M q̈ = -K q - C q̇ + B_q r``.

        order : ``"blocks"``: ``x = (q, q̇)``; ``"interleaved"``: ``x = (q_1, q̇_1, q_2, q̇_2, …)``.
        """
        if order not in ORDERS:
            raise ValueError(f"order {order!r} is not one of {', '.join(ORDERS)}")
        n = self.n
        lower = -self._solve_mass(np.hstack([self.stiffness_matrix(), self.damping_matrix()]))
        drive = self._solve_mass(self.input_matrix())
        a = np.zeros((2 * n, 2 * n))
        a[:n, n:] = np.eye(n)
        a[n:] = lower
        b = np.zeros((2 * n, self.n_inputs))
        b[n:] = drive
        rows, feed = {}, {}
        for name, out in self.outputs.items():
            row, ft = np.zeros(2 * n), np.zeros(self.n_inputs)
            if out.quantity == "a":
                for i, c in out.row:
                    row += c * lower[i]
                    ft += c * drive[i]
            else:
                shift = 0 if out.quantity == "q" else n
                for i, c in out.row:
                    row[shift + i] += c
            if out.input >= 0:
                ft[out.input] -= 1.0
            rows[name], feed[name] = row, ft
        if order == "interleaved":
            perm = np.ravel(np.column_stack([np.arange(n), n + np.arange(n)]))
            a, b = a[np.ix_(perm, perm)], b[perm]
            rows = {k: v[perm] for k, v in rows.items()}
        return LinearSystem(a, b, rows, feed)

    def element_rows(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Every element's row as ``width`` fixed slots, ``(index int64[n_e, width], coefficient float64[n_e,
        width])``, unused slots coefficient 0 on coordinate 0: the flat form a kernel loops over."""
        return _fixed_rows([(e.label, e.row) for e in self.elements], width, "element")

    def output_rows(self, width: int) -> tuple[np.ndarray, np.ndarray]:
        """Every output's row (in the order of :attr:`outputs`) in the fixed slots of :meth:`element_rows`."""
        return _fixed_rows(list((name, out.row) for name, out in self.outputs.items()), width, "output")


def _fixed_rows(rows, width: int, what: str) -> tuple[np.ndarray, np.ndarray]:
    """``rows`` (``(label, ((coordinate, coefficient), …))``) as ``width`` fixed slots each."""
    index = np.zeros((len(rows), width), dtype=np.int64)
    coef = np.zeros((len(rows), width))
    for k, (label, row) in enumerate(rows):
        if len(row) > width:
            raise ValueError(f"{what} {label!r} touches {len(row)} coordinates, more than {width}")
        for j, (i, c) in enumerate(row):
            index[k, j], coef[k, j] = i, c
    return index, coef
