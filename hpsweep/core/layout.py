"""Named slots of the kernels' flat float64 arrays (parameter vectors, work rows): every kernel layout, in one place.

A :class:`Layout` is the list of slots, each a name and a size, in order; the offsets follow
from it, so adding a state, a parameter or an accumulator is one entry here and its use
in the kernel. A slot may hold a coefficient record of :mod:`hpsweep.coefficients` (its size
is the record's field count, and only such a record packs into it). Kernels read the offsets as module-level integer constants (numba freezes
globals at compile time, so every index stays a compile-time constant for LLVM); the
user layer packs by name (:meth:`Layout.pack`) instead of restating the offsets.

Below the class, the layouts themselves: the quarter car's parameter vector (:data:`PARAMS`) and work rows
(:data:`WORK`), the pitch-plane vehicle's axle block (:data:`AXLE`), parameter vector (:data:`PITCH_PARAMS`) and work
rows (:data:`PITCH_WORK`), and the status codes. No numba here, so the registries that read the rows
(:mod:`hpsweep.metrics`) import without compiling or loading any kernel.
"""

from __future__ import annotations

import numpy as np

from ..coefficients import ControlCoefficients, StrutCoefficients, TyreCoefficients


class Layout:
    """Slots ``name=size`` of a flat vector, in the order given; a size may be a coefficient record class
    (:mod:`hpsweep.coefficients`), whose fields the slot then holds."""

    def __init__(self, **sizes):
        offsets, counts, records, at = {}, {}, {}, 0
        for name, size in sizes.items():
            if isinstance(size, type) and issubclass(size, tuple) and hasattr(size, "_fields"):
                records[name], size = size, len(size._fields)
            if not (isinstance(size, int) and size >= 1):
                raise ValueError(f"layout slot {name!r}: size {size!r} must be an integer >= 1 or a record class")
            offsets[name], counts[name] = at, size
            at += size
        self._offsets, self._sizes, self._records, self.size = offsets, counts, records, at

    def __getattr__(self, name: str) -> int:
        """The offset of slot ``name`` (``PARAMS.inv_ms``)."""
        try:
            return self.__dict__["_offsets"][name]
        except KeyError:
            raise AttributeError(f"no slot {name!r} in this layout") from None

    def __len__(self) -> int:
        return self.size

    def names(self) -> tuple[str, ...]:
        return tuple(self._offsets)

    def record(self, name: str):
        """The coefficient record class slot ``name`` holds, or None for a plain slot."""
        return self._records.get(name)

    def span(self, name: str) -> slice:
        """The slice of slot ``name``."""
        start = self._offsets[name]
        return slice(start, start + self._sizes[name])

    def pack(self, out: np.ndarray, **values) -> np.ndarray:
        """Write ``values`` (by slot name; a scalar or as many values as the slot holds) into ``out``, in place."""
        for name, value in values.items():
            record = self._records.get(name)
            if record is not None and not isinstance(value, record):
                raise TypeError(f"layout slot {name!r} holds a {record.__name__}, got {type(value).__name__}")
            span = self.span(name)
            if np.size(value) not in (1, span.stop - span.start):
                raise ValueError(f"layout slot {name!r} holds {span.stop - span.start} values, got {np.size(value)}")
            out[span] = value
        return out

    def new(self, **values) -> np.ndarray:
        """A zeroed vector of this layout with ``values`` packed in."""
        return self.pack(np.zeros(self.size), **values)


# --- filter sections (core.filters) and status codes ------------------------------
N_COEF = 5  # coefficients per bilinear biquad section (core.filters)
# --- the quarter car (core.kernel): parameter vector of one point ------------------
N_WK_SECTIONS = 4  # ISO 2631-1 W_k (input m/s², output m/s²)
N_AP_SECTIONS = 2  # vertical absorbed power (input m/s², unit conversion folded in; output sqrt(W))
N_SHOCK_SECTIONS = 1  # low-pass of peak_accel at run.shock_cutoff (input and output m/s²)
N_SECTIONS = N_WK_SECTIONS + N_AP_SECTIONS + N_SHOCK_SECTIONS
N_COMFORT_SECTIONS = N_WK_SECTIONS + N_AP_SECTIONS  # the twin runs these (not the shock low-pass)
PARAMS = Layout(
    inv_ms=1,  # 1/m_s [1/kg]
    inv_mu=1,  # 1/m_u [1/kg]
    kt=1,  # tyre stiffness [N/m]
    tyre=TyreCoefficients,  # the tyre law's coefficients (hpsweep.coefficients; docs/model.md §4.3)
    inv_tyre=1,  # 1 / static tyre force [1/N] (dynamic load coefficient)
    strut=StrutCoefficients,  # the strut law's coefficients (hpsweep.coefficients)
    control=ControlCoefficients,  # the controller's coefficients (hpsweep.coefficients)
    twin_k=1, twin_c=1,  # the linear twin's stiffness [N/m] and damping [N s/m] (hpsweep.twin; docs/model.md §1.6)
    stroke=1,  # stroke limit [m]
    lift=1,  # tyre extension at which the wheel leaves the ground (m_s+m_u) g / K_t [m]
    top=1,  # top-out deflection x_top for the top_out metric [m] (for every strut kind; -inf: none)
    stop_c=1,  # bump-stop travel for the stop_contact metric [m] (inf: no stops)
    stop_r=1,  # rebound-stop travel [m] (inf: no stops)
    phi=1,  # road decay per step [-]
    q=1,  # road innovation scale per step [m]
    sigma=1,  # road standard deviation [m]
    # Deterministic road (docs/model.md §6): two tables in the flat ``tables`` array, read by linear interpolation
    # (table_value): the profile at the lane's offset + v t, and the obstacle at v t (the same for every lane).
    speed=1,  # v [m/s]
    prof_base=1, prof_n=1, prof_s0=1, prof_inv_ds=1,  # table start and length [-], first distance [m], 1/ds [1/m]
    obs_base=1, obs_n=1, obs_s0=1, obs_inv_ds=1,
    filters=N_SECTIONS * N_COEF,  # filter sections, N_COEF coefficients each (core.filters): W_k, absorbed power, shock
)
# --- rows of the work array: state, accumulators, status --------------------------
WORK = Layout(
    zs=1, vs=1, zu=1, vu=1, zr=1,  # z_s, ż_s, z_u, ż_u, z_r
    f=1,  # FSAL: the suspension force (passive kernel), its spring part (controlled kernel) at the state [N]
    damper=1, scale=1, force=1,  # controlled kernel: F_d(v) at the state [N]; valve scale s, actuator force F_a held
    filt=2 * N_SECTIONS,  # two states per filter section
    ba2=1, x2=1, dtd2=1, peak=1, exceed=1, lift=1,  # sums of a_s², x², dtd²; max |x|; samples |x| > stroke, airborne
    stop=1, top=1, tyre2=1, rim=1,  # samples on a stop, in top-out; sum of (tyre dev / static)²; samples on the rim
    wk2=1, wk4=1, wkpeak=1, ap2=1,  # sums of a_w², a_w⁴, max |a_w|, sum of AP output²
    shockpeak=1,  # max |low-passed body acceleration|
    scale_sum=1, dpower=1, apower=1, force2=1,  # sums of s, s F_d(v) v, F_a v, F_a² (docs/model.md §7)
    twin=4,  # the linear twin's z_s, ż_s, z_u, ż_u (docs/model.md §1.6)
    twin_ba2=1, twin_x2=1, twin_dtd2=1,  # the twin's sums of a_s², x², (z_u - z_r)²
    twin_filt=2 * N_COMFORT_SECTIONS, twin_wk2=1, twin_ap2=1,  # its W_k and absorbed-power filters; sums of a_w², AP²
    offset=1, det=1,  # the lane's start distance on the profile [m]; deterministic road now [m]
    status=1,  # status code as a float
)
OK, BOTTOMED_OUT, NON_FINITE = 0, 1, 2
STATUS_NAMES = ("ok", "bottomed_out", "non_finite")  # the status codes' names, in code order

# --- the pitch-plane vehicle (core.pitch_kernel) --------------------------------------------------------------
MAX_AXLES = 3  # = hpsweep.params.MAX_AXLES (a test checks)

# --- parameters of one point --------------------------------------------------------------------------------
AXLE = Layout(  # one axle's block
    x=1,  # position from the CG [m], forward positive
    inv_mu=1, kt=1,  # 1/m_u [1/kg], K_t [N/m]
    tyre=TyreCoefficients,  # the tyre law's coefficients (hpsweep.coefficients)
    lift=1,  # tyre deflection at lift-off [m]
    delay=1,  # road delay behind the front axle [steps]
    stroke=1, top=1, stop_c=1, stop_r=1,  # for the metrics only: design stroke, x_top, stop travels [m]
    inv_tyre=1,  # 1 / static tyre force [1/N]
    strut=StrutCoefficients,  # the strut law's coefficients (hpsweep.coefficients)
    control=ControlCoefficients,  # the axle's controller (hpsweep.coefficients), reading the body point above it
    twin_k=1, twin_c=1,  # the linear twin's strut stiffness [N/m] and damping [N s/m] at this axle (docs/model.md §1.6)
)
PITCH_PARAMS = Layout(
    inv_m=1, inv_i=1,  # 1/M [1/kg], 1/I [1/(kg m²)]
    driver=1,  # driver's seat position [m]
    phi=1, q=1, sigma=1,  # the front road's recursion (as the quarter car's)
    # Deterministic road under the front axle (docs/model.md §6), the quarter car's tables (core.kernel.table_value):
    speed=1, prof_base=1, prof_n=1, prof_s0=1, prof_inv_ds=1, obs_base=1, obs_n=1, obs_s0=1, obs_inv_ds=1,
    axles=MAX_AXLES * AXLE.size,  # the axles' blocks, front first
    filters=N_SECTIONS * N_COEF,  # the quarter car's filter sections (W_k, absorbed power, shock)
)
# --- rows of the work array ---------------------------------------------------------------------------------
PITCH_WORK = Layout(
    z=1, vz=1, th=1, vth=1,  # heave, pitch and their rates
    zu=2 * MAX_AXLES,  # z_u, ż_u of axle a at zu + 2a, zu + 2a + 1
    f=MAX_AXLES,  # FSAL: each axle's strut force (passive kernel) or its spring part (controlled kernel) [N]
    damper=MAX_AXLES, scale=MAX_AXLES, force=MAX_AXLES,  # controlled: F_d(v) [N], valve scale and F_a held, per axle
    zr=1,  # front road (random part)
    offset=1,  # the front axle's distance on the measured profile at t = 0 [m]
    ba2=1, pitch2=1,  # sums of driver-seat acceleration², pitch acceleration²
    # per axle: sum x², sum dtd², max |x|, samples |x| > stroke, airborne, on a stop, in top-out, sum (tyre dev/static)²
    x2=MAX_AXLES, dtd2=MAX_AXLES, peak=MAX_AXLES, exceed=MAX_AXLES, lift=MAX_AXLES, stop=MAX_AXLES, top=MAX_AXLES,
    tyre2=MAX_AXLES, rim=MAX_AXLES,  # ... and samples on the rim
    filt=2 * N_SECTIONS,  # two states per filter section
    wk2=1, wk4=1, wkpeak=1, ap2=1, shockpeak=1,  # at the driver's seat, as the quarter car's
    scale_sum=MAX_AXLES, dpower=MAX_AXLES, apower=MAX_AXLES, force2=MAX_AXLES,  # per axle: sums of s, s F_d v, F_a v, F_a²
    status=1,
    # The linear twin (docs/model.md §1.6): z, ż, θ, θ̇ and per axle z_u, ż_u; its sums of the driver-seat and pitch
    # accelerations², per axle x² and (z_u - z_r)²; its W_k and absorbed-power filters and their sums of a_w², AP².
    twin=4 + 2 * MAX_AXLES, twin_ba2=1, twin_pitch2=1, twin_x2=MAX_AXLES, twin_dtd2=MAX_AXLES,
    twin_filt=2 * N_COMFORT_SECTIONS, twin_wk2=1, twin_ap2=1,
    # Scratch of one step: each axle's road at the step's three stage times (axle 0 at t, t + dt/2, t + dt, then axle
    # 1, 2), interpolated from the ring buffer once by the road's lane loop and read by the model's and the twin's.
    roads=3 * MAX_AXLES,
)

# --- the whole vehicle on two tracks (core.body_kernel; docs/model.md §9) --------------------------------------------
FULL_MAX_AXLES = 6  # = hpsweep.params.MAX_FULL_AXLES (a test checks)
FULL_MAX_WHEELS = 2 * FULL_MAX_AXLES  # wheel 2 i is axle i's left wheel, 2 i + 1 its right
N_STREAMS = 4  # noise streams of the two tracks: z_1 (the one-track road's), z_2, and their filters y_1, y_2

# --- parameters of one point --------------------------------------------------------------------------------
WHEEL = Layout(  # one wheel's block
    x=1, y=1,  # position from the CG [m]: forward, left positive
    side=1,  # 0: the left track, 1: the right
    inv_mu=1, kt=1,  # 1/m_u [1/kg], K_t [N/m]
    tyre=TyreCoefficients,
    lift=1,  # tyre deflection at lift-off [m]
    delay=1,  # road delay behind the front axle [steps]
    stroke=1, top=1, stop_c=1, stop_r=1,  # for the metrics only: design stroke, x_top, stop travels [m]
    inv_tyre=1,  # 1 / static tyre force [1/N]
    strut=StrutCoefficients,
    control=ControlCoefficients,  # the wheel's controller, reading the body point above it
    twin_k=1, twin_c=1,  # the linear twin's strut stiffness [N/m] and damping [N s/m] at this wheel (docs/model.md §1.6)
)
FULL_PARAMS = Layout(
    inv_m=1, inv_iy=1, inv_ix=1,  # 1 / the rigid body's mass [1/kg], pitch and roll inertia [1/(kg m²)]
    n_wheels=1, n_arb=1,  # wheels in use, axles with an anti-roll bar slot in use (as floats; one-track bodies: 0)
    driver_x=1, driver_y=1,  # the driver's point [m]
    inv_seat=1, seat_k=1, seat_c=1, seat_travel=1, seat_stop_k=1,  # 1/m_s (0: rigid seat), k_s, c_s, travel, stop k
    phi=1, q=1, sigma=1,  # each track process's recursion (the quarter car's), its standard deviation
    # the coherence filters' exact update (hpsweep.physics.road.coherence_filter): y' = c_z0 z_k + c_y y_k + c_z1 z_k+1
    # + c_h eta_k; the tracks' half-sum s = s_z z_1 + s_y y_1 and half-difference d = d_z z_2 + d_y y_2
    c_z0=1, c_y=1, c_z1=1, c_h=1, s_z=1, s_y=1, d_z=1, d_y=1,
    streams=1,  # noise streams in use: 1 (identical tracks), 2 (n_c = inf) or 4
    speed=1,
    # Deterministic road under the front axle (docs/model.md §6, §9): the left and right profiles and the obstacle
    # (core.kernel.table_value), the obstacle's share on each side (0 or 1)
    prof_base=1, prof_n=1, prof_s0=1, prof_inv_ds=1, obs_base=1, obs_n=1, obs_s0=1, obs_inv_ds=1,
    rprof_base=1, rprof_n=1, rprof_s0=1, rprof_inv_ds=1,
    obs_left=1, obs_right=1,
    arb=FULL_MAX_AXLES,  # each axle's anti-roll stiffness [N m/rad]
    inv_track=FULL_MAX_AXLES,  # 1 / its track width [1/m]
    wheels=FULL_MAX_WHEELS * WHEEL.size,
    filters=N_SECTIONS * N_COEF,
)
# --- rows of the work array ---------------------------------------------------------------------------------
FULL_WORK = Layout(
    z=1, vz=1, th=1, vth=1, ph=1, vph=1, zs=1, vs=1,  # heave, pitch, roll, the seat, with their rates
    zu=FULL_MAX_WHEELS, vu=FULL_MAX_WHEELS,  # each wheel's z_u, ż_u
    temp=FULL_MAX_WHEELS,  # each strut's gas temperature ratio T / T_w (1 for the polytropic law; docs/model.md §11)
    spring=FULL_MAX_WHEELS, damper=FULL_MAX_WHEELS,  # FSAL: each strut's spring and damper parts [N]
    scale=FULL_MAX_WHEELS, force=FULL_MAX_WHEELS,  # the valve scale and actuator force held, per wheel
    road=N_STREAMS,  # z_1, z_2, y_1, y_2 (random parts)
    offset=1,  # the front axle's distance on the measured profile at t = 0 [m]
    ba2=1, pitch2=1, roll2=1,  # sums of the seat's (or driver point's) acceleration², pitch and roll acceleration²
    seat_x2=1, seat_stop=1,  # sums of the seat's travel², samples on its stops
    # per wheel: sum x², sum dtd², max |x|, samples |x| > stroke, airborne, on a stop, in top-out, sum (tyre dev/static)²,
    # on the rim; sums of s, s F_d v, F_a v, F_a²
    x2=FULL_MAX_WHEELS, dtd2=FULL_MAX_WHEELS, peak=FULL_MAX_WHEELS, exceed=FULL_MAX_WHEELS, lift=FULL_MAX_WHEELS,
    stop=FULL_MAX_WHEELS, top=FULL_MAX_WHEELS, tyre2=FULL_MAX_WHEELS, rim=FULL_MAX_WHEELS,
    scale_sum=FULL_MAX_WHEELS, dpower=FULL_MAX_WHEELS, apower=FULL_MAX_WHEELS, force2=FULL_MAX_WHEELS,
    filt=2 * N_SECTIONS, wk2=1, wk4=1, wkpeak=1, ap2=1, shockpeak=1,  # at the seat, as the quarter car's
    status=1,
    # The linear twin (docs/model.md §1.6, §9): the body's eight states, each wheel's z_u and ż_u; its sums of the seat's,
    # pitch and roll accelerations², per wheel x² and (z_u - z_r)²; its W_k and absorbed-power filters and their sums.
    twin=8, twin_zu=FULL_MAX_WHEELS, twin_vu=FULL_MAX_WHEELS, twin_ba2=1, twin_pitch2=1, twin_roll2=1,
    twin_x2=FULL_MAX_WHEELS, twin_dtd2=FULL_MAX_WHEELS,
    twin_filt=2 * N_COMFORT_SECTIONS, twin_wk2=1, twin_ap2=1,
)
