"""Deterministic road inputs of a batch (docs/model.md §6): profile and obstacle tables, per-seed profile offsets.

Shared by the quarter car (:mod:`hpsweep.engine`) and the pitch-plane vehicle (:mod:`hpsweep.vehicle`):
both kernels read the same two tables through :func:`hpsweep.core.kernel.table_value`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .core import kernel
from .errors import ParameterError, RunError, check_memory
from .params import Road, Run, tyre_radius_of
from .physics.profile import Profile, envelope_margin, enveloped, obstacle_elevation, read_profile


_SNAPSHOTS: dict[str, Profile] = {}  # path -> the profile as validated: what every chunk of a run uses


class ProfileChanged(RunError):
    """A measured profile whose bytes are not those the sweep was validated with (a failure while running)."""


def snapshot_profile(path: str, profile: Profile) -> None:
    """Keep ``profile`` (read and hashed by the sweep's validation) as *the* profile at ``path`` for this process and
    the workers it forks: a file replaced during a run is never read into part of it."""
    _SNAPSHOTS[path] = profile


def require_profile(path: str, sha256: str) -> None:
    """Make sure this process runs on the profile with ``sha256``: from its snapshot, or (a Dask worker, a fresh
    process) read once and checked; raises :class:`ProfileChanged` when the file's bytes differ."""
    held = _SNAPSHOTS.get(path)
    if held is not None and held.sha256 == sha256:
        return
    profile = read_profile(path)
    if profile.sha256 != sha256:
        raise ProfileChanged(f"{path}: road.profile changed since the sweep was validated (SHA-256 {profile.sha256[:12]}"
                             f"… instead of {sha256[:12]}…): its chunks would mix two roads; restore the file, or run "
                             "the sweep again with --force on the new one")
    _SNAPSHOTS[path] = profile


def load_profile(path: str) -> Profile:
    """The profile at ``path``: its snapshot (:func:`snapshot_profile`) if this process has one, else read once."""
    if path not in _SNAPSHOTS:
        _SNAPSHOTS[path] = read_profile(path)
    return _SNAPSHOTS[path]


def obstacle_start(road: Road, run: Run) -> float:
    """Distance [m] at which the obstacle starts: ``road.obstacle_position``, else 1 m after the warm-up ends."""
    return road.obstacle_position if road.obstacle_position is not None else road.speed * run.warmup + 1.0


def check_tracks(profile: Profile, two_tracks: bool) -> None:
    """Raise :class:`ParameterError` naming ``road.profile`` when a two-track profile (``distance,left,right``) is
    given to a vehicle that rides one track."""
    if profile.two_track and not two_tracks:
        raise ParameterError("road.profile", profile.path, 'has two tracks (distance,left,right): it needs model.vehicle = '
                             '"full"; the quarter car and the pitch plane ride one (give distance,elevation)')


def right_track_table(road: Road, tyre_radius: float | None = None) -> tuple[np.ndarray, float, float] | None:
    """The right track's profile table of a two-track profile, as :func:`road_tables`' first (same lead and spacing),
    or None (no profile, or one track: it drives both)."""
    p = load_profile(road.profile) if road.profile is not None else None
    if p is None or not p.two_track:
        return None
    return enveloped(p.right, p.spacing, road.contact_length, tyre_radius), profile_lead(road, tyre_radius), 1.0 / p.spacing


def road_tables(road: Road, run: Run, tyre_radius: float | None = None, two_tracks: bool = False
                ) -> tuple[tuple[np.ndarray, float, float], tuple[np.ndarray, float, float]] | None:
    """The deterministic road of docs/model.md §6 as ``((profile, s0, 1/ds), (obstacle, s0, 1/ds))`` tables, or None.

    Each table is uniform and enveloped (:func:`hpsweep.physics.profile.enveloped`: the hub path of a rigid wheel of
    ``tyre_radius`` [m], or the mean over ``road.contact_length``), every window whole. The profile table holds
    the samples whose window lies inside the profile: it starts :func:`profile_lead` into it. The obstacle table
    covers the obstacle with a margin of the window plus 4 samples, enveloped over the road beyond it (0 before,
    0 or the step height after), and the kernel holds its end values beyond. The obstacle grid resolves a quarter of
    a time step's travel, 1/200 of the obstacle and 1/20 of the contact length. A two-track profile's first table is
    its left track (:func:`right_track_table` the right one), and only for ``two_tracks`` (:func:`check_tracks`).
    """
    if not road.deterministic_input:
        return None
    zero = (np.zeros(2), 0.0, 0.0)
    prof = zero
    if road.profile is not None:
        p = load_profile(road.profile)
        check_tracks(p, two_tracks)
        lead = profile_lead(road, tyre_radius)
        prof = (enveloped(p.elevation, p.spacing, road.contact_length, tyre_radius), lead, 1.0 / p.spacing)
    obs = zero
    if road.obstacle is not None:
        extent = {"half_round": 2.0 * road.obstacle_height, "cosine_bump": road.obstacle_length, "step": 0.0}[road.obstacle]
        ds = min(0.25 * road.speed * run.dt, max(extent, road.obstacle_height) / 200.0)
        if road.contact_length > 0:
            ds = min(ds, road.contact_length / 20.0)
        start = obstacle_start(road, run)
        m = envelope_margin(ds, road.contact_length, tyre_radius)
        margin = (m + 4) * ds
        check_memory(f"road.{'obstacle_length' if road.obstacle == 'cosine_bump' else 'obstacle_height'}",
                     road.obstacle_length if road.obstacle == "cosine_bump" else road.obstacle_height,
                     4 * 8.0 * ((extent + 2.0 * margin) / ds + 2 * m), f"the obstacle's table (every {ds:.3g} m)")
        s = (start - margin) + ds * np.arange(-m, int(math.ceil((extent + 2.0 * margin) / ds)) + 1 + m)
        z = obstacle_elevation(s - start, road.obstacle, road.obstacle_height, road.obstacle_length)
        obs = (enveloped(z, ds, road.contact_length, tyre_radius), float(s[m]), 1.0 / ds)
    return prof, obs


def pack_tables(params: np.ndarray, points: Sequence, run: Run, layout=kernel.PARAMS, two_tracks: bool = False
                ) -> np.ndarray:
    """The flat ``tables`` array of a batch; writes each point's table slots into its row of ``params``.

    ``layout`` is the kernel's parameter layout, with the slots ``prof_base, prof_n, prof_s0,
    prof_inv_ds`` and ``obs_*`` (:data:`hpsweep.core.kernel.PARAMS`, ``pitch_kernel.PITCH_PARAMS``).
    A point without a deterministic road keeps both tables at the two zeros the array starts with.
    """
    chunks, size = [np.zeros(2)], 2
    for prm, (model, road) in zip(params, points):
        layout.pack(prm, prof_base=0.0, prof_n=2.0, obs_base=0.0, obs_n=2.0)
        tables = road_tables(road, run, tyre_radius_of(model), two_tracks)
        if tables is None:
            continue
        for (table, s0, inv_ds), kind in zip(tables, ("prof", "obs")):
            layout.pack(prm, **{f"{kind}_base": size, f"{kind}_n": table.size, f"{kind}_s0": s0, f"{kind}_inv_ds": inv_ds})
            chunks.append(table)
            size += table.size
    return np.concatenate(chunks)


def profile_lead(road: Road, tyre_radius: float | None = None) -> float:
    """How far [m] into the measured profile its enveloped table starts: the reach of the tyre's window
    (:func:`hpsweep.physics.profile.envelope_margin` samples), 0 for a point contact or without a profile. A
    trajectory's start (``road.profile_offset``) is where its window first touches the profile."""
    if road.profile is None:
        return 0.0
    p = load_profile(road.profile)
    return envelope_margin(p.spacing, road.contact_length, tyre_radius) * p.spacing


def profile_offsets(road: Road, run: Run, uniform: np.ndarray, wheelbase: float = 0.0,
                    tyre_radius: float | None = None) -> np.ndarray:
    """Start distance [m] of each trajectory's wheel centre on the profile: :func:`profile_lead` plus the fixed
    ``road.profile_offset``, or plus ``uniform`` (per seed) times the free length.

    For a vehicle it is where its rear axle starts; the front axle is ``wheelbase`` [m] ahead.
    """
    if road.profile is None:
        return np.zeros_like(uniform)
    lead = profile_lead(road, tyre_radius)
    if road.profile_offset != "random":
        return np.full_like(uniform, lead + float(road.profile_offset))
    free = load_profile(road.profile).length - profile_needed(road, run, wheelbase, tyre_radius)
    return lead + uniform * free


def profile_needed(road: Road, run: Run, wheelbase: float = 0.0, tyre_radius: float | None = None) -> float:
    """Profile length [m] a trajectory drives over: ``v T`` plus the tyre's window at both ends (twice
    :func:`profile_lead`) plus a vehicle's ``wheelbase`` [m], front to rear axle."""
    return road.speed * run.duration + 2.0 * profile_lead(road, tyre_radius) + wheelbase


def uniform_of(normal: np.ndarray) -> np.ndarray:
    """Uniforms on (0, 1) from standard normals (their CDF): a trajectory's profile offset from normal 1 of its stream."""
    return 0.5 * _erfc(-np.asarray(normal) / math.sqrt(2.0))


_erfc = np.vectorize(math.erfc, otypes=[float])
