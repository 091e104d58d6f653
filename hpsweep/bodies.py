"""A rigid body on wheels, as the body kernel integrates it (docs/model.md §9): :class:`Body` and :func:`body_of`, for
the whole vehicle and for the quarter car and pitch plane with a seat (its one-track case). No numba: the twin's exact
values (:mod:`hpsweep.twin`) and the kernel's driver (:mod:`hpsweep.full_vehicle`) both read it."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .metrics import metric_columns, wheel_labels
from .params import FullVehicle, PitchPlane, Road
from .structure import Element, Output, Structure


@dataclass(frozen=True, eq=False)
class Body:
    """A rigid body on wheels, as the body kernel integrates it (SI units).

    mass, pitch_inertia, roll_inertia : the rigid body's (the seat's share removed) [kg, kg m²]
    x, y : each wheel's position from the CG [m] (forward, left); side : its track (0 left, 1 right)
    axle_of : each wheel's axle; axles : each axle's wheel (a :class:`Model` carrying a wheel's load)
    axle_positions : [m], front first (the delays); bars : ``(k_arb [N m/rad], B [m])`` of axles ``0 ..`` whose wheels are
    ``2 i, 2 i + 1`` (the whole vehicle's; none on one track); driver : ``(x_d, y_d)`` [m]
    seat : ``(m_s, k_s, c_s, travel or None)`` or None (a rigid seat)
    """

    mass: float
    pitch_inertia: float
    roll_inertia: float
    x: np.ndarray
    y: np.ndarray
    side: np.ndarray
    axle_of: np.ndarray
    axles: tuple
    axle_positions: tuple
    bars: tuple
    driver: tuple
    seat: tuple | None

    @property
    def n_wheels(self) -> int:
        return int(self.x.size)

    def delays(self, speed: float) -> np.ndarray:
        """Each axle's ``tau_i = (x_1 - x_i) / v`` [s]."""
        x = np.asarray(self.axle_positions, dtype=float)
        return (x[0] - x) / speed


def uses_body(model) -> bool:
    """Whether ``model`` runs on the body kernel: the whole vehicle, or a quarter car or pitch plane with
    ``seat_mass`` given (0 included: a grid comparing a rigid and a suspended seat runs on one kernel) or a strut with
    the thermal gas law (its temperature state, docs/model.md §11, is the body kernel's only)."""
    if isinstance(model, FullVehicle) or getattr(model, "seat_mass", None) is not None:
        return True
    struts = model.axles if isinstance(model, PitchPlane) else (model,)
    return any(m.gas_law == "thermal" for m in struts)


def _seat_of(model):
    return ((model.seat_mass, model.seat_stiffness, model.seat_damping, model.seat_travel) if model.seated else None)


def body_of(model) -> Body:
    """The :class:`Body` of a whole vehicle, or of a quarter car or pitch plane (with a seat): docs/model.md §9."""
    ms = model.seat_mass if model.seated else 0.0
    if isinstance(model, FullVehicle):
        x = np.repeat(np.asarray(model.axle_positions, dtype=float), 2)
        half = 0.5 * np.asarray(model.track_widths)
        y = np.column_stack([half, -half]).reshape(-1)
        xd, yd = model.driver_position, model.driver_offset
        return Body(model.body_mass - ms, model.pitch_inertia - ms * xd**2, model.roll_inertia - ms * yd**2, x, y,
                    np.tile([0, 1], model.n_axles), np.repeat(np.arange(model.n_axles), 2), model.axles,
                    tuple(model.axle_positions), tuple(zip(model.anti_roll_stiffnesses, model.track_widths)), (xd, yd),
                    _seat_of(model))
    if isinstance(model, PitchPlane):  # one side, one track: no roll (every wheel on the centre line)
        n = model.n_axles
        xd = model.driver_position
        return Body(model.body_mass - ms, model.pitch_inertia - ms * xd**2, 1.0,
                    np.asarray(model.axle_positions, dtype=float), np.zeros(n), np.zeros(n, dtype=int), np.arange(n),
                    model.axles, tuple(model.axle_positions), (), (xd, 0.0), _seat_of(model))
    # the quarter car: one wheel under the body's centre, the seat on it (no pitch, no roll)
    return Body(model.sprung_mass - ms, 1.0, 1.0, np.zeros(1), np.zeros(1), np.zeros(1, dtype=int), np.zeros(1, dtype=int),
                (model,), (0.0,), (), (0.0, 0.0), _seat_of(model))


def streams_of(road: Road) -> int:
    """Noise streams the tracks need: 1 (identical tracks, ``rho = 1`` and ``n_c = inf``, or no random road),
    2 (``n_c = inf``), 4."""
    if road.G0 <= 0.0:
        return 1
    if math.isinf(road.coherence_wavenumber):
        return 1 if road.track_correlation == 1.0 else 2
    return 4


def body_labels(model) -> tuple[str, ...]:
    """The suffixes of the body's per-wheel columns: the whole vehicle's ``a1l, a1r, …``, the pitch plane's ``a1, …``
    (one wheel an axle), the quarter car's one wheel ``a1`` (whose unsuffixed columns are what it reports)."""
    if isinstance(model, FullVehicle):
        return wheel_labels(model.n_axles)
    return tuple(f"a{a + 1}" for a in range(model.n_axles if isinstance(model, PitchPlane) else 1))


def body_columns(model) -> tuple[str, ...]:
    """The metric columns of a model on the body kernel: its kind's (:meth:`hpsweep.kinds.VehicleKind.columns`), the
    seat's included where ``seat_mass`` is given."""
    if isinstance(model, FullVehicle):
        return metric_columns(wheel_labels(model.n_axles))
    return metric_columns(model.n_axles if isinstance(model, PitchPlane) else None, seat=model.seat_mass is not None)


def body_structure(model, stiffness, damping) -> Structure:
    """The :class:`hpsweep.structure.Structure` of a model's rigid body on its wheels (docs/model.md §9, §1.6), with
    linear struts ``stiffness`` [N/m] and ``damping`` [N s/m] per axle (the linear twin's, or any linearisation):
    the one declaration from which the linear twins and exact references of every kind are built.

    Coordinates: the body's heave ``z``, its pitch ``θ`` (the pitch plane and the whole vehicle), its roll ``φ`` (the
    whole vehicle), the seat ``z_s`` (with a suspended seat), each wheel's ``z_u`` (``z_u_a1l``, … as
    :func:`body_labels`). Elements, wheel by wheel: the strut along ``z_u - (z + x θ + y φ)``, the tyre along ``z_u``
    from the wheel's road input (wheel ``w`` reads input ``w``; it never leaves the ground); then each axle's anti-roll
    bar along ``φ - (z_uL - z_uR)/B``, the seat along ``z_s - p_d``. Outputs: ``ba_rms`` (the seat's acceleration, or
    the driver's point's), ``pitch_rms``, ``roll_rms`` (where the body has those coordinates), and per wheel
    ``sws_rms_<w>`` (the strut's deflection), ``dtd_rms_<w>`` (the tyre's, less its road) and ``zu_<w>``."""
    body = body_of(model)
    labels = body_labels(model)
    rotations = {FullVehicle: ("th", "ph"), PitchPlane: ("th",)}.get(type(model), ())
    seated = body.seat is not None
    coordinates = ("z", *rotations, *(("zs",) if seated else ()), *(f"zu_{w}" for w in labels))
    at = {name: i for i, name in enumerate(coordinates)}
    inertias = {"th": body.pitch_inertia, "ph": body.roll_inertia}
    axles = [body.axles[a] for a in body.axle_of]
    mass = np.diag([body.mass, *(inertias[r] for r in rotations), *([body.seat[0]] if seated else []),
                    *(m.unsprung_mass for m in axles)])
    xd, yd = body.driver

    def point(x, y, sign=-1.0):  # the body point (x, y) as row entries, times sign
        lever = {"th": x, "ph": y}
        return ((at["z"], sign), *((at[r], sign * lever[r]) for r in rotations))

    elements = []
    for w, label in enumerate(labels):
        a, zu = int(body.axle_of[w]), at[f"zu_{label}"]
        elements.append(Element("strut", (*point(body.x[w], body.y[w]), (zu, 1.0)), stiffness[a], damping[a], wheel=w,
                                label=f"strut_{label}"))
        elements.append(Element("tyre", ((zu, 1.0),), axles[w].tyre_stiffness, input=w, wheel=w, label=f"tyre_{label}"))
    for i, (karb, track) in enumerate(body.bars):
        if karb != 0.0:
            left, right = at[f"zu_{labels[2 * i]}"], at[f"zu_{labels[2 * i + 1]}"]
            elements.append(Element("spring", ((at["ph"], 1.0), (left, -1.0 / track), (right, 1.0 / track)), karb,
                                    label=f"bar_a{i + 1}"))
    if seated:
        elements.append(Element("spring", ((at["zs"], 1.0), *point(xd, yd)), body.seat[1], body.seat[2], label="seat"))
    outputs = {"ba_rms": Output("a", ((at["zs"], 1.0),) if seated else point(xd, yd, 1.0))}
    outputs.update({name: Output("a", ((at[r], 1.0),)) for r, name in (("th", "pitch_rms"), ("ph", "roll_rms"))
                    if r in at})
    for w, label in enumerate(labels):
        zu = at[f"zu_{label}"]
        outputs[f"sws_rms_{label}"] = Output("q", ((zu, 1.0), *point(body.x[w], body.y[w])))
        outputs[f"dtd_rms_{label}"] = Output("q", ((zu, 1.0),), input=w)
        outputs[f"zu_{label}"] = Output("q", ((zu, 1.0),))
    return Structure(coordinates, mass, tuple(elements), n_inputs=len(labels), outputs=outputs)
