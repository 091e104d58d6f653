"""Deterministic road inputs (docs/model.md §6): measured profiles, discrete obstacles, tyre enveloping, ISO 8608 fits.

A measured profile is a table ``distance, elevation`` [m], or ``distance, left, right`` [m] for the two wheel
tracks of the whole vehicle (docs/model.md §9). Obstacles are analytic
shapes placed at a distance along the road. The tyre's enveloping is a moving
average of the elevation over the contact length (a point contact follows every
sharp edge exactly, so it overstates obstacle shocks: a real tyre bridges them).

The spatial PSD is estimated by Welch's method and fitted with ISO 8608 §5,
``G_d(n) = G_d(n0) (n / n0)^-w`` with ``n0 = 0.1 cycles/m``, over the band where
the fit is defined.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InputError, ParameterError
from .._numba import jit
from .psd import welch_psd
from .road import ISO_8608_ROUGHNESS, REFERENCE_WAVENUMBER

OBSTACLES = ("half_round", "step", "cosine_bump")
ISO_FIT_BAND = (0.011, 2.83)  # [cycles/m] ISO 8608's spatial frequency range of the fit
CLASS_LETTERS = "ABCDEFGH"


MAX_PROFILE_SAMPLES = 5e7  # samples of a resampled profile (400 MB of float64): beyond, the file is refused


class ProfileError(InputError):
    """A malformed profile file; the message names the file and the row."""


@dataclass(frozen=True)
class Profile:
    """A measured road profile on a uniform grid (resampled linearly if the file's spacing varies).

    A two-track profile (columns ``distance, left, right``) holds the left track in ``elevation`` and the right one in
    ``right``; a one-track profile has ``right = None`` and drives both tracks of a two-track vehicle.
    """

    path: str
    distance: np.ndarray  # [m], increasing, uniform
    elevation: np.ndarray  # [m], the left track of a two-track profile
    sha256: str  # of the file's bytes: results of a changed file are not resumed
    right: np.ndarray | None = None  # [m], the right track (None: one track)

    @property
    def two_track(self) -> bool:
        return self.right is not None

    @property
    def tracks(self) -> tuple[np.ndarray, ...]:
        """The elevations [m], one per track: ``(elevation,)`` or ``(left, right)``."""
        return (self.elevation,) if self.right is None else (self.elevation, self.right)

    @property
    def length(self) -> float:
        return float(self.distance[-1] - self.distance[0])

    @property
    def spacing(self) -> float:
        return float(self.distance[1] - self.distance[0])


def _file_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _columns_of(path: Path, names: list[str], found: str | None = None) -> tuple[str, ...]:
    """The columns a profile table must have, from the ones it has: ``distance, elevation`` or ``distance, left, right``
    (``found``: how the message quotes what the file has)."""
    if "distance" in names and ("left" in names or "right" in names) and "elevation" not in names:
        wanted = ("distance", "left", "right")
    else:
        wanted = ("distance", "elevation")
    missing = [c for c in wanted if c not in names]
    if missing:
        found = found or f"found {', '.join(names) or 'none'}"
        raise ProfileError(f"{path}: {found} lacks column(s) {', '.join(missing)}; needs distance,elevation (or "
                           "distance,left,right for two tracks) [m]")
    return wanted


def read_profile(path: str | Path) -> Profile:
    """Read a ``distance,elevation`` (one track) or ``distance,left,right`` (two tracks) CSV (header required) or a
    Parquet file with those columns.

    Raises :class:`ProfileError` naming the file and, where it applies, the 1-based data row:
    missing columns, non-numeric or NaN values, non-increasing distance, fewer than 2 rows.
    """
    path = Path(path)
    if not path.is_file():
        raise ProfileError(f"{path}: no such profile file")
    try:
        if path.suffix.lower() in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            table = pq.read_table(path)
            wanted = _columns_of(path, table.column_names)
            d, *zs = (np.asarray(table.column(c).to_numpy(zero_copy_only=False), dtype=float) for c in wanted)
        else:
            wanted, (d, *zs) = _read_csv(path)
    except ProfileError:
        raise
    except Exception as e:  # not a table at all
        raise ProfileError(f"{path}: not a readable profile table ({type(e).__name__}: {e})") from None
    for name, values in zip(wanted, (d, *zs)):
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size:
            raise ProfileError(f"{path}: row {bad[0] + 1}: {name} = {values[bad[0]]!r} is not a finite number")
    if d.size < 2:
        raise ProfileError(f"{path}: needs at least 2 rows, has {d.size}")
    steps = np.diff(d)
    bad = np.flatnonzero(steps <= 0)
    if bad.size:
        i = bad[0] + 1
        raise ProfileError(f"{path}: row {i + 1}: distance {d[i]!r} does not increase (previous row: {d[i - 1]!r})")
    spacing = float(np.median(steps))
    if np.ptp(steps) > 1e-6 * spacing:  # resample onto a uniform grid at the median spacing
        samples = (d[-1] - d[0]) / spacing
        if samples > MAX_PROFILE_SAMPLES:
            raise ProfileError(f"{path}: distances from {d[0]:g} to {d[-1]:g} m at the median spacing {spacing:g} m "
                               f"would be {samples:.3g} samples (at most {MAX_PROFILE_SAMPLES:.0e}); the spacing is very "
                               "uneven: resample the profile evenly")
        grid = d[0] + spacing * np.arange(int(math.floor((d[-1] - d[0]) / spacing)) + 1)
        zs, d = [np.interp(grid, d, z) for z in zs], grid
    return Profile(str(path), d, zs[0], _file_hash(path), zs[1] if len(zs) > 1 else None)


def _read_csv(path: Path) -> tuple[tuple[str, ...], list[np.ndarray]]:
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError:
        raise ProfileError(f"{path}: not a UTF-8 text file (CSV with header distance,elevation, or Parquet)") from None
    lines = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    if not lines:
        raise ProfileError(f"{path}: empty; needs a header distance,elevation and rows")
    header = [h.strip().lower() for h in lines[0].split(",")]
    wanted = _columns_of(path, header, f"header {lines[0]!r}")
    index = [header.index(c) for c in wanted]
    values = np.empty((len(wanted), len(lines) - 1))
    for row, line in enumerate(lines[1:], start=1):
        cells = line.split(",")
        try:
            values[:, row - 1] = [float(cells[i]) for i in index]
        except (ValueError, IndexError):
            raise ProfileError(f"{path}: row {row}: {line.strip()!r} is not {('two', 'three')[len(wanted) - 2]} numbers "
                               f"{','.join(wanted)}") from None
    return wanted, list(values)


def obstacle_elevation(s, shape: str, height: float, length: float):
    """Elevation [m] of an obstacle at distance ``s`` [m] from its start (0 before it).

    ``half_round``: a half cylinder of radius ``height`` (``2 height`` long);
    ``step``: ``height`` from ``s = 0`` on; ``cosine_bump``: ``height (1 - cos(2 pi s / length)) / 2``
    over ``0 <= s <= length``.
    """
    s = np.asarray(s, dtype=float)
    if shape == "half_round":
        r = height
        inside = (s >= 0.0) & (s <= 2.0 * r)
        return np.where(inside, np.sqrt(np.clip(r * r - (s - r) ** 2, 0.0, None)), 0.0)
    if shape == "step":
        return np.where(s >= 0.0, height, 0.0)
    if shape == "cosine_bump":
        inside = (s >= 0.0) & (s <= length)
        return np.where(inside, 0.5 * height * (1.0 - np.cos(2.0 * math.pi * s / length)), 0.0)
    raise ParameterError("road.obstacle", shape, f"must be one of {', '.join(OBSTACLES)}")


def envelope_margin(spacing: float, contact_length: float = 0.0, tyre_radius: float | None = None) -> int:
    """Samples of ``spacing`` [m] on each side that a point's enveloping reaches: ``ceil(L/2 / ds)`` for a contact
    length ``L`` [m], ``ceil(R / ds)`` for a rigid wheel of radius ``R`` [m], 0 for a point contact."""
    half = tyre_radius if tyre_radius is not None else 0.5 * contact_length
    return int(math.ceil(half / spacing - 1e-9)) if half > 0.0 else 0


def moving_average(z: np.ndarray, spacing: float, contact_length: float) -> np.ndarray:
    """The road under a tyre that envelops ``contact_length`` [m]: the mean of the linear interpolant of ``z``
    (uniform ``spacing`` [m]) over ``[s - L/2, s + L/2]``, from the cumulative trapezoid integral, at the samples
    whose window lies wholly inside the data: ``z[m : n - m]`` with ``m`` = :func:`envelope_margin`."""
    m = envelope_margin(spacing, contact_length)
    if m == 0:
        return z.copy()
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (z[1:] + z[:-1]) * spacing)])
    s = np.arange(z.size) * spacing
    centre = s[m : z.size - m]
    half = 0.5 * contact_length
    return (np.interp(centre + half, s, cum) - np.interp(centre - half, s, cum)) / contact_length


def hub_path(z: np.ndarray, spacing: float, radius: float) -> np.ndarray:
    """The road under a rigid wheel of ``radius`` [m] (docs/model.md §6): the height of its hub over the profile
    ``z`` (uniform ``spacing`` [m]) minus ``R``, the upper envelope of the circles of radius ``R`` over every
    sample, ``max_j z[i + j] + sqrt(R² - (j ds)²) - R`` over ``|j ds| <= R``, at the samples whose circle lies
    wholly inside the data: ``z[m : n - m]`` with ``m`` = :func:`envelope_margin`. On flat ground it is ``z``; over a
    half-round of radius ``r`` the hub rises by ``r``, over ``2 sqrt(r² + 2 R r)``."""
    m = envelope_margin(spacing, tyre_radius=radius)
    n = z.size
    out = z[m : n - m].copy()
    for j in range(1, m + 1):
        dx = j * spacing
        if dx > radius:
            break
        drop = math.sqrt(radius * radius - dx * dx) - radius
        np.maximum(out, z[m + j : n - m + j] + drop, out=out)
        np.maximum(out, z[m - j : n - m - j] + drop, out=out)
    return out


def enveloped(z: np.ndarray, spacing: float, contact_length: float = 0.0, tyre_radius: float | None = None) -> np.ndarray:
    """The road a tyre feels over the profile ``z`` (uniform ``spacing`` [m]): the :func:`hub_path` of a rigid wheel
    of ``tyre_radius`` [m], else the :func:`moving_average` over ``contact_length`` [m] (0: ``z`` itself). Every
    window is whole: the result is ``2 m`` samples shorter than ``z`` (``m`` = :func:`envelope_margin`) and its first
    sample lies ``m`` samples into ``z``."""
    if tyre_radius is not None:
        return hub_path(z, spacing, tyre_radius)
    return moving_average(z, spacing, contact_length)


# --- ISO 8608 fit --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RoadFit:
    length: float  # [m]
    spacing: float  # [m]
    wavenumber: np.ndarray  # [cycles/m]
    psd: np.ndarray  # [m³] (m² per cycle/m), one-sided
    roughness: float  # fitted G_d(n0) [m³]
    waviness: float  # fitted w [-]
    band: tuple[float, float]  # [cycles/m] band of the fit
    iso_class: str
    band_centres: np.ndarray | None = None  # [cycles/m] the third-octave bands the line is fitted to
    band_psd: np.ndarray | None = None  # [m³] the PSD averaged in each of them
    # ISO 8608's fit by two lines meeting at n0 (waviness w1 below, w2 above; None: too few bands on one side)
    two_slope_roughness: float | None = None  # G_d(n0) of the two-line fit [m³]
    waviness_low: float | None = None  # w1 below n0 [-]
    waviness_high: float | None = None  # w2 above n0 [-]

    @property
    def two_slope_class(self) -> str | None:
        """The ISO 8608 class of the two-line fit's ``G_d(n0)`` (None without that fit)."""
        return None if self.two_slope_roughness is None else iso_class_of(self.two_slope_roughness)


def iso_class_of(roughness: float) -> str:
    """ISO 8608 class whose band holds ``G_d(n0)`` (bounds at the geometric means between classes)."""
    for k, letter in enumerate(CLASS_LETTERS):
        if roughness < 32e-6 * 4.0**k:
            return letter
    return CLASS_LETTERS[-1]


def third_octave_bands(lo: float, hi: float) -> np.ndarray:
    """``[[lower edge, centre, upper edge], ...]`` [cycles/m] of the third-octave bands (centres ``n0 2^(k/3)``)
    that lie wholly inside ``[lo, hi]``."""
    k = np.arange(math.ceil(3 * math.log2(lo / REFERENCE_WAVENUMBER) + 0.5),
                  math.floor(3 * math.log2(hi / REFERENCE_WAVENUMBER) - 0.5) + 1)
    centres = REFERENCE_WAVENUMBER * 2.0 ** (k / 3.0)
    return np.column_stack([centres * 2.0 ** (-1 / 6), centres, centres * 2.0 ** (1 / 6)])


def fit_iso_8608(distance, elevation, segment_length: float = 200.0) -> RoadFit:
    """Welch PSD of a profile (Hann, 50 % overlap, segments of ``segment_length`` m) and its ISO 8608 fit.

    As ISO 8608 does, the PSD is first averaged in third-octave bands (the mean of the Welch bins in each band: the
    band's power over its width), and ``log G`` is fitted on ``log n`` by least squares over the band centres, one
    equal weight per band, within the ISO band ∩ the resolved band (above 2 cycles per segment, below a quarter of
    the sampling wavenumber). A linear-frequency fit would weight the short waves (most of the bins) and bend the
    line towards them wherever the spectrum has a knee.
    """
    d, z = np.asarray(distance, dtype=float), np.asarray(elevation, dtype=float)
    spacing = float(d[1] - d[0])
    nperseg = int(min(z.size, max(16, round(segment_length / spacing))))
    n, g = welch_psd(z - z.mean(), 1.0 / spacing, nperseg=nperseg)
    lo = max(ISO_FIT_BAND[0], 2.0 / (nperseg * spacing))
    hi = min(ISO_FIT_BAND[1], 0.25 / spacing)
    centres, values = [], []
    for lower, centre, upper in third_octave_bands(lo, hi) if hi > lo else ():
        inside = (n >= lower) & (n < upper) & (g > 0)
        if inside.any():
            centres.append(centre)
            values.append(float(g[inside].mean()))
    if len(centres) < 3:
        raise ProfileError(f"profile of {d[-1] - d[0]:.1f} m at {spacing:g} m spacing resolves too little of the "
                           f"ISO 8608 band {ISO_FIT_BAND[0]}..{ISO_FIT_BAND[1]} cycles/m for a fit")
    centres, values = np.array(centres), np.array(values)
    u = np.log(centres / REFERENCE_WAVENUMBER)
    slope, intercept = np.polyfit(u, np.log(values), 1)
    roughness = float(math.exp(intercept))
    two = two_slope_fit(u, np.log(values))
    return RoadFit(float(d[-1] - d[0]), spacing, n, g, roughness, float(-slope), (lo, hi), iso_class_of(roughness),
                   centres, values, *(two or (None, None, None)))


def two_slope_fit(u: np.ndarray, log_g: np.ndarray) -> tuple[float, float, float] | None:
    """ISO 8608's fit by two straight lines in log-log that meet at ``n0``: ``log G = log G_d(n0) - w1 min(u, 0) -
    w2 max(u, 0)``, ``u = log(n / n0)``, by least squares over the band centres (one weight per band). Returns
    ``(G_d(n0) [m³], w1, w2)``, or None with fewer than two bands on either side of ``n0``."""
    below, above = np.count_nonzero(u < 0), np.count_nonzero(u > 0)
    if below < 2 or above < 2:
        return None
    design = np.column_stack([np.ones_like(u), np.minimum(u, 0.0), np.maximum(u, 0.0)])
    (c0, c1, c2), *_ = np.linalg.lstsq(design, log_g, rcond=None)
    return float(math.exp(c0)), float(-c1), float(-c2)


def synthetic_profile(iso_class: str, length: float, spacing: float = 0.05, seed: int = 0,
                      cutoff_wavenumber: float = 0.01) -> tuple[np.ndarray, np.ndarray]:
    """A profile with ISO 8608 class ``iso_class``'s PSD (w = 2 above ``cutoff_wavenumber``), exact AR(1) in distance.

    The spatial form of docs/model.md §1.4: ``G_d(n) = G0 n0² / (n² + n00²)``, variance ``pi G0 n0² / (2 n00)``.
    """
    g0 = ISO_8608_ROUGHNESS[iso_class]
    sigma = math.sqrt(math.pi * g0 * REFERENCE_WAVENUMBER**2 / (2.0 * cutoff_wavenumber))
    phi = math.exp(-2.0 * math.pi * cutoff_wavenumber * spacing)
    q = sigma * math.sqrt(-math.expm1(-4.0 * math.pi * cutoff_wavenumber * spacing))
    count = int(round(length / spacing)) + 1
    xi = np.random.default_rng(seed).standard_normal(count)
    z = np.empty(count)
    z[0] = sigma * xi[0]
    _ar1(z, xi, phi, q)
    return spacing * np.arange(count), z


@jit
def _ar1(z, xi, phi, q):
    for k in range(1, z.size):
        z[k] = phi * z[k - 1] + q * xi[k]
