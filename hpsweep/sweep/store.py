"""The results folder (docs/model.md §3.3): one Parquet part per finished chunk, a manifest, a lock.

What counts is decided by the sweep's chunk plan, never by a file name alone: a part
counts only when its name is a chunk of the plan and its footer says so (the chunk id,
the sweep hash and the row count in its schema metadata). A part that cannot be opened
or does not match is moved to ``_quarantine/`` and recomputed; any other file is
ignored with a warning. So a copied part, a truncated part, a part of another sweep or
a stray file can never be counted, and (point, seed) is unique in what
:func:`read_results` returns.

One writer per folder: a run holds an exclusive ``flock`` on ``_lock`` from the first
look at the folder to its last write; a second run is refused at once (naming the
holder's pid) or waits. The kernel releases the lock when its holder dies, so a stale
lock never blocks. Temporary files carry the writer's pid and a random token.

``pandas.read_parquet(DIR)`` opens a clean folder as one table: Parquet dataset
discovery skips names starting with ``_`` or ``.`` (manifest, lock, report,
quarantine, temporary parts). Stray files break that; the warning says so, and
:func:`read_results` always works.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import functools
import json
import os
import re
import platform
import secrets
import shutil
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from typing import TYPE_CHECKING

import numpy as np

from .._version import __version__
from ..errors import RunError
from ..metrics import metric_of
from .spec import PARAMETER_INFO, Sweep, SweepError, sweep_from_dict

if TYPE_CHECKING:  # pandas and pyarrow are imported where a part is read or written, not at start-up
    import pandas as pd
    import pyarrow as pa

MANIFEST = "_manifest.json"
LOCK = "_lock"
REPORT_DIR = "_report"
QUARANTINE = "_quarantine"
FORMAT = "hpsweep-results/2"
TRAJECTORIES = "_trajectories"  # `hpsweep simulate`'s histories of this sweep's trajectories
ROW_GROUP_ROWS = 8192  # rows per Parquet row group of a part
OWNED = (MANIFEST, LOCK, REPORT_DIR, QUARANTINE, TRAJECTORIES)  # names hpsweep manages besides the parts
def column_units(sweep: Sweep) -> dict[str, str]:
    """SI unit of every column of the sweep's parts (a per-axle column has its key's or its metric's unit)."""
    units = {"point": "1", "seed": "1"}
    for column, key in sweep.column_keys.items():
        section, name = key.split(".", 1)
        units[column] = PARAMETER_INFO[section][name]["unit"]
    units.update({name: metric_of(name).unit for name in sweep.metric_columns})
    units["status"] = ""
    return units


def part_columns(sweep: Sweep) -> list[str]:
    """The columns of every part of ``sweep``, in order: ``point``, the swept columns, ``seed``, the metrics
    (:func:`hpsweep.metrics.metric_columns`), ``status`` (what :func:`hpsweep.sweep.executors.chunk_columns` makes)."""
    return ["point", *sweep.swept_columns, "seed", *sweep.metric_columns, "status"]


def with_keys(columns: list[str] | None) -> list[str] | None:
    """``columns`` with the row keys ``point`` and ``seed`` first (None: every column)."""
    return None if columns is None else list(dict.fromkeys(["point", "seed", *columns]))


@functools.lru_cache(maxsize=1)
def versions() -> dict[str, str]:
    """The versions written into the manifest and every part's metadata (read once: ``importlib.metadata`` scans
    sys.path; imported here, ~10 ms, by the first write, which in a run on several workers follows their fork)."""
    from importlib.metadata import version

    return {"hpsweep": __version__, **{name: version(name) for name in ("numba", "numpy", "pyarrow")},
            "python": platform.python_version()}


# The temporary names this module writes (a part's or the manifest's, then renamed): only these are cleaned up.
_OWN_TEMPORARY = re.compile(r"\.(part-[\w-]+|_manifest\.json)\.\d+\.[0-9a-f]{8}\.tmp")


def atomic_write(path: Path, data: bytes) -> None:
    """``data`` into ``path`` whole or not at all: a temporary beside it, fsynced, then renamed over it."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{secrets.token_hex(4)}.tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _row_groups(path: Path, columns: list[str] | None = None) -> Iterator:
    """The row groups of the part at ``path`` (``columns`` only, if given), one Arrow table at a time, every page's
    checksum verified; Arrow's memory is handed back after each (:func:`_release_arrow_memory`)."""
    import pyarrow.parquet as pq

    with pq.ParquetFile(path, page_checksum_verification=True) as part:
        for i in range(part.num_row_groups):
            yield part.read_row_group(i, columns=columns)
            _release_arrow_memory()


def _release_arrow_memory() -> None:
    """Hand the memory Arrow's allocator keeps after a part is written or read back to the system: without it a run
    of 10^6 trajectories held some 30 MB more (``MemoryPool.release_unused``)."""
    import pyarrow as pa

    pa.default_memory_pool().release_unused()


class RunFailure(RunError):
    """A failure of the results store while running (exit 1): the message names the file and what to do."""


def _part_name(chunk_id: str) -> str:
    return f"part-{chunk_id}.parquet"


def _part_meta(path: Path) -> dict:
    """The hpsweep metadata in a part's footer (raises on an unreadable or foreign file)."""
    import pyarrow.parquet as pq

    schema = pq.read_schema(path)
    raw = (schema.metadata or {}).get(b"hpsweep")
    if raw is None:
        raise ValueError("no hpsweep metadata")
    return json.loads(raw)


FOLDER_MARKERS = {"grid": (MANIFEST, "the results of a sweep (hpsweep grid)"),
                  "design": ("_design.json", "a design's evaluations (hpsweep design)"),
                  "calibrate": ("_calibration.json", "a calibration (hpsweep calibrate)"),
                  "limit-speed": ("_limit.json", "ride- or shock-limiting speeds (hpsweep limit-speed)"),
                  "spring": ("_spring.json", "a spring study (hpsweep spring)"),
                  "road": ("_road.json", "road figures (hpsweep road)")}
"""The file that makes a folder one tool's: a folder of one is refused as --out by every other."""
OUTPUTS_FORMAT = "hpsweep-outputs/1"  # the marker of a folder of plain files (limit-speed, spring, road)


def refuse_another_tools_folder(directory: str | Path, tool: str) -> None:
    """Bad input where ``directory`` is another hpsweep tool's output folder (:data:`FOLDER_MARKERS`): ``grid`` into
    a design folder mixed their Parquet files (``pandas.read_parquet`` of it read both), ``simulate`` into a sweep's
    folder wrote its files among the parts."""
    for other, (marker, what) in FOLDER_MARKERS.items():
        if other != tool and (Path(directory) / marker).is_file():
            hint = (f"; its trajectories go to {Path(directory) / TRAJECTORIES}" if tool == "simulate" and other == "grid"
                    else "")
            raise SweepError(f"{directory}: --out holds {what}, and hpsweep {tool} writes into a folder of its own: "
                             f"choose another --out{hint}")


def own_outputs(directory: str | Path, tool: str) -> set[str]:
    """The files of ``directory`` that ``tool`` (limit-speed, spring, road) wrote: those its marker
    (:data:`FOLDER_MARKERS`) lists, where the marker verifies (its sha256); empty without one."""
    try:
        stored = json.loads((Path(directory) / FOLDER_MARKERS[tool][0]).read_text())
    except (OSError, ValueError):
        return set()
    if not isinstance(stored, dict):
        return set()
    sealed = stored.pop("sha256", None)
    outputs = stored.get("outputs")
    if (stored.get("format") != OUTPUTS_FORMAT or stored.get("tool") != tool or sealed != content_digest(stored)
            or not (isinstance(outputs, list) and all(isinstance(n, str) for n in outputs))):
        return set()
    return set(outputs)


def check_outputs(directory: str | Path, tool: str, names) -> None:
    """Bad input where ``tool`` may not write ``names`` into ``directory``: another tool's folder, or a file under one
    of the names that this tool's marker does not list (a user's, or a link) — never overwritten."""
    directory = Path(directory)
    refuse_another_tools_folder(directory, tool)
    if not directory.is_dir():
        return
    ours = own_outputs(directory, tool)
    marker = FOLDER_MARKERS[tool][0]
    for name in names:
        path = directory / name
        if path.is_symlink() or (path.exists() and (name not in ours or not path.is_file())):
            raise SweepError(f"{path}: --out holds this file, which hpsweep {tool} did not write ({marker} does not "
                             "list it" + (", and it is a link" if path.is_symlink() else "") + "): it is never "
                             "overwritten; move it away (a folder of hpsweep 0.4.0 or earlier, which did not mark its files: remove them) "
                             "or choose another --out")


def claim_outputs(directory: str | Path, tool: str, names) -> None:
    """:func:`check_outputs`, then the folder's marker lists ``names`` as ``tool``'s (sealed by its sha256): what a
    command writing a few plain files calls before it writes them."""
    directory = Path(directory)
    check_outputs(directory, tool, names)
    directory.mkdir(parents=True, exist_ok=True)
    content = {"format": OUTPUTS_FORMAT, "tool": tool,
               "outputs": sorted(own_outputs(directory, tool) | set(names))}
    atomic_write(directory / FOLDER_MARKERS[tool][0], json.dumps({**content, "sha256": content_digest(content)},
                                                                 indent=1).encode())


def dangling_link(folder: Path) -> None:
    """Bad input where ``--out`` (or a folder above it) is a symbolic link that leads nowhere: a loop, or a target
    that does not exist (on 0fe447d grid said "a part of its path is a file", the other commands exited 1)."""
    for path in (folder, *folder.parents):
        if path.is_symlink() and not path.exists():
            raise SweepError(f"{folder}: --out cannot be used: {path} is a symbolic link that leads nowhere (a loop "
                             "or a missing target)")


def report_folder(directory: str | Path) -> Path:
    """``directory/_report``, made if needed, where every command writes its report: refused (bad input) where it
    is a symbolic link or not a folder, so that a report never writes through a link into a folder outside the
    results (on 0fe447d a ``_report`` linked to a user's folder had its report.md overwritten)."""
    out = Path(directory) / REPORT_DIR
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise SweepError(f"{out}: is {'a symbolic link' if out.is_symlink() else 'not a folder'}; hpsweep writes a "
                         f"report only into a folder {REPORT_DIR}/ of its own: remove it, or choose another --out")
    out.mkdir(exist_ok=True)
    return out


def content_digest(content: dict) -> str:
    """The sha256 of a JSON object's canonical text (sorted keys): the checksum of every JSON file hpsweep reads back
    (a results manifest, a design's batches)."""
    import hashlib

    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def written_by_hpsweep(path: Path) -> bool:
    """Whether the Parquet file's footer carries hpsweep's metadata (whatever its name): a part, or a design's table."""
    try:
        _part_meta(path)
    except Exception:  # unreadable, or no hpsweep footer
        return False
    return True


@dataclass
class Scan:
    """What a results folder holds for one sweep."""

    parts: dict[str, Path] = field(default_factory=dict)  # chunk id -> verified part
    quarantined: list[str] = field(default_factory=list)  # lines: what was moved to _quarantine/ and why
    ignored: list[Path] = field(default_factory=list)  # files that are not parts of this plan


@contextlib.contextmanager
def folder_lock(directory: Path, wait: bool = False, what: str = "run", folder: str = "results folder"):
    """Hold the writer lock ``directory/_lock`` of an hpsweep folder (an exclusive flock, with the holder's pid
    written into the file) for the ``with`` block; yields its descriptor. One lock rule for every folder hpsweep
    writes (results, designs). Held by another process: a :class:`SweepError` naming its pid, or with ``wait`` a
    wait behind it."""
    fd = os.open(Path(directory) / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        except BlockingIOError:
            holder = os.pread(fd, 64, 0).decode(errors="replace").strip() or "unknown"
            raise SweepError(f"{directory}: another hpsweep {what} (pid {holder}) is writing this {folder}; "
                             "wait for it to finish, pass --wait to queue behind it, or choose another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield fd
    finally:
        os.close(fd)  # releases the flock


class ResultStore:
    def __init__(self, directory: str | Path):
        self.dir = Path(directory)
        self._lock_fd: int | None = None
        self._manifest_due: Sweep | None = None  # prepare()'s manifest, written before the first part

    # --- the lock ----------------------------------------------------------------------
    @contextlib.contextmanager
    def locked(self, wait: bool = False, force: bool = False):
        """Hold the folder's writer lock (created with the folder if needed) for the ``with`` block.

        A folder that holds files hpsweep did not write and no hpsweep results is refused unless ``force``, which
        writes beside those files and never touches them."""
        refuse_another_tools_folder(self.dir, "grid")
        entries = self._entries()
        if entries and not force and not any(self._ours(p) for p in entries):
            names = ", ".join(p.name + ("/" if p.is_dir() else "") for p in entries[:4]) + (" ..." if len(entries) > 4 else "")
            raise SweepError(f"{self.dir}: --out holds files hpsweep did not write ({names}) and no hpsweep results; "
                             "choose an empty or new folder, or pass --force to write beside them (they are kept)")
        self._make_folder()
        with folder_lock(self.dir, wait) as fd:
            try:
                self._lock_fd = fd
                yield self
                self._write_due_manifest()  # a run that wrote no part (nothing was missing) still leaves its manifest
            finally:
                self._lock_fd = None

    @property
    def lock_fd(self) -> int | None:
        """The lock's descriptor while held (forked workers close their copy)."""
        return self._lock_fd

    def _make_folder(self) -> None:
        dangling_link(self.dir)
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepError(f"{self.dir}: --out must be a folder, and this is a file")
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
        except (NotADirectoryError, FileExistsError):
            raise SweepError(f"{self.dir}: --out cannot be created: a part of its path is a file") from None
        except PermissionError:
            raise SweepError(f"{self.dir}: --out cannot be created: permission denied") from None
        except OSError as e:
            raise SweepError(f"{self.dir}: --out cannot be created: {e.strerror or e}") from None
        if not os.access(self.dir, os.W_OK | os.X_OK):
            raise SweepError(f"{self.dir}: --out is not writable (permission denied)")

    # --- opening -----------------------------------------------------------------------
    def prepare(self, sweep: Sweep, force: bool = False) -> list[str]:
        """Create, resume or (``force``) reset the folder for ``sweep``; call with the lock held.

        Returns warnings for the user. A folder of another sweep is refused unless ``force``;
        a missing or corrupt manifest is rebuilt from the parts when they are this sweep's,
        and ``force`` resets such a folder whatever it held. Files that hpsweep did not
        write are never deleted. A new manifest is written just before the first part (or
        when the lock is let go): a run's workers need not wait for it.
        """
        warnings = []
        manifest, problem = self._try_manifest()
        held = manifest["sweep_hash"] if manifest else None
        if manifest is None:
            recovered = self._hash_from_parts()
            if problem:
                warnings.append(f"{self.dir}: {problem}; " + ("rebuilt from the parts" if recovered == sweep.hash
                                                              else "replaced"))
            held = recovered
        if held is not None and held != sweep.hash and not force:
            name = manifest["name"] if manifest else "unknown"
            raise SweepError(f"{self.dir}: holds results of a different sweep ({name!r}, hash {held}; this one is "
                             f"{sweep.hash}); use --force to replace them or --out for another folder")
        if force:
            self.clear()
            kept = self.foreign_files()
            if kept:
                names = ", ".join(p.name + ("/" if p.is_dir() else "") for p in kept[:5])
                warnings.append(f"{self.dir}: --force removed hpsweep's own files only; kept {len(kept)} it did not "
                                f"write: {names}" + (f" and {len(kept) - 5} more" if len(kept) > 5 else ""))
        self._remove_temporaries()
        if force or manifest is None or held != sweep.hash:
            self._manifest_due = sweep
        return warnings

    def _entries(self) -> list[Path]:
        return [p for p in self.dir.iterdir() if not p.name.startswith(".")] if self.dir.is_dir() else []

    @staticmethod
    def _named_part(path: Path) -> bool:
        return path.name.startswith("part-") and path.name.endswith(".parquet")

    @classmethod
    def _ours(cls, path: Path) -> bool:
        """Whether hpsweep wrote ``path``: one of the names it manages, or a part whose footer carries hpsweep's
        metadata (another tool's ``part-0.parquet`` is not ours, whatever its name)."""
        if path.name in OWNED:
            return True
        return cls._named_part(path) and path.is_file() and written_by_hpsweep(path)

    def foreign_files(self) -> list[Path]:
        """What the folder holds that hpsweep did not write (hidden files included)."""
        if not self.dir.is_dir():
            return []
        return sorted(p for p in self.dir.iterdir() if not self._ours(p) and not _OWN_TEMPORARY.match(p.name))

    def _try_manifest(self) -> tuple[dict | None, str | None]:
        path = self.dir / MANIFEST
        if not path.exists():
            return None, None
        try:
            manifest = json.loads(path.read_text())
            if not isinstance(manifest, dict):
                return None, f"{MANIFEST} is unreadable (not a JSON object)"
            if manifest.get("format") != FORMAT or "sweep_hash" not in manifest or "sweep_toml" not in manifest:
                return None, f"{MANIFEST} is of another format ({manifest.get('format')!r}, expected {FORMAT})"
            if not (isinstance(manifest["sweep_hash"], str) and isinstance(manifest["sweep_toml"], str)):
                return None, f"{MANIFEST} is unreadable (its sweep_hash and sweep_toml must be text)"
            sealed = manifest.pop("sha256", None)  # manifests before the checksum have none: read as they are
            if sealed is not None and sealed != content_digest(manifest):
                return None, f"{MANIFEST} is unreadable (its content does not match its sha256: edited or damaged)"
            return manifest, None
        except (OSError, ValueError, AttributeError) as e:
            return None, f"{MANIFEST} is unreadable ({type(e).__name__})"

    def _hash_from_parts(self) -> str | None:
        """The sweep hash most parts of the folder carry (None without readable parts)."""
        counts: dict[str, int] = {}
        for p in self.dir.glob("part-*.parquet"):
            with contextlib.suppress(Exception):
                h = _part_meta(p)["sweep_hash"]
                counts[h] = counts.get(h, 0) + 1
        return max(counts, key=counts.get) if counts else None

    def clear(self) -> None:
        """Remove everything hpsweep wrote here (parts, manifest, report, trajectories, quarantined parts); nothing
        else: a part counts as hpsweep's by its footer, not by its name. A file in ``_quarantine/`` whose footer does
        not say hpsweep wrote it (a user's file that was named like a part, a truncated part) is kept."""
        for part in self.dir.glob("part-*.parquet"):
            if self._ours(part):
                part.unlink()
        quarantine = self.dir / QUARANTINE
        if quarantine.is_dir() and not quarantine.is_symlink():
            for held in quarantine.iterdir():
                if held.is_file() and not held.is_symlink() and written_by_hpsweep(held):
                    held.unlink()
            with contextlib.suppress(OSError):
                quarantine.rmdir()  # only if nothing is left in it
        for name in (MANIFEST, REPORT_DIR, TRAJECTORIES):
            target = self.dir / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()

    def _remove_temporaries(self) -> None:
        # Under the lock no one else writes here: any temporary file is a dead run's.
        for stale in self.dir.glob(".*.tmp"):
            if _OWN_TEMPORARY.match(stale.name):  # another tool's temporary is not ours to remove
                with contextlib.suppress(FileNotFoundError):
                    stale.unlink()

    def _write_due_manifest(self) -> None:
        if self._manifest_due is not None:
            self._write_manifest(self._manifest_due)
            self._manifest_due = None

    def _write_manifest(self, sweep: Sweep) -> None:
        manifest = {
            "format": FORMAT,
            "name": sweep.name,
            "title": sweep.title,
            "sweep_hash": sweep.hash,
            "sweep": sweep.resolved(),
            "sweep_toml": sweep.resolved_toml(),
            "source": sweep.path,
            "chunk_plan": sweep.plan.rule(),
            "precision": sweep.precision,
            "units": column_units(sweep),
            "versions": versions(),
        }
        manifest["sha256"] = content_digest(manifest)
        atomic_write(self.dir / MANIFEST, json.dumps(manifest, indent=2).encode())

    def read_manifest(self) -> dict:
        """The manifest, rebuilt from the parts' footers if it is missing or corrupt (it is not written back)."""
        if not self.dir.is_dir():
            raise SweepError(f"{self.dir}: not a folder; give a results folder written by 'hpsweep grid'")
        manifest, problem = self._try_manifest()
        if manifest is not None:
            return manifest
        majority = self._hash_from_parts()  # once: each part's footer is read here and at most once below
        for p in sorted(self.dir.glob("part-*.parquet")) if majority is not None else ():
            with contextlib.suppress(Exception):
                meta = _part_meta(p)
                if meta.get("sweep_hash") == majority:
                    return {"format": FORMAT, "sweep_hash": meta["sweep_hash"], "sweep_toml": meta["sweep_toml"],
                            "name": tomllib.loads(meta["sweep_toml"]).get("name", "?"), "recovered": problem or "missing"}
        raise SweepError(f"{self.dir}: not an hpsweep results folder ({MANIFEST} "
                         f"{'missing' if problem is None else problem.split(' ', 1)[1]}, and no readable parts)")

    def sweep(self) -> Sweep:
        """The sweep this folder holds, from its manifest (or its parts)."""
        manifest = self.read_manifest()
        return sweep_from_dict(tomllib.loads(manifest["sweep_toml"]), str(self.dir / MANIFEST))

    # --- parts -------------------------------------------------------------------------
    def scan(self, sweep: Sweep, quarantine: bool = True) -> Scan:
        """Verify every file against ``sweep``'s plan; broken parts go to ``_quarantine/`` (if ``quarantine``)."""
        plan, scan = sweep.plan, Scan()
        for path in sorted(self._entries()):
            if path.name in OWNED:
                continue
            chunk = plan.chunk(path.name[len("part-"):-len(".parquet")]) if self._named_part(path) else None
            if chunk is None or not path.is_file():
                scan.ignored.append(path)
                continue
            reason = self._verify(path, chunk, sweep)
            if reason is None:
                scan.parts[chunk.id] = path
            else:
                scan.quarantined.append(f"{path.name}: {reason}")
                if quarantine:
                    target = self.dir / QUARANTINE
                    target.mkdir(exist_ok=True)
                    os.replace(path, target / f"{path.name}.{secrets.token_hex(3)}")
        return scan

    @staticmethod
    def _verify(path: Path, chunk, sweep: Sweep) -> str | None:
        import pyarrow.parquet as pq

        try:
            meta = _part_meta(path)
            parquet = pq.ParquetFile(path)
            rows, names = parquet.metadata.num_rows, parquet.schema_arrow.names
            for _ in _row_groups(path):  # every page's CRC (and its decompression) checked: a flipped byte is found
                pass
        except Exception as e:  # truncated, not Parquet, unreadable, a page that fails its checksum
            return f"unreadable ({type(e).__name__}: {e})" if isinstance(e, OSError) else f"unreadable ({type(e).__name__})"
        if meta.get("sweep_hash") != sweep.hash:
            return f"written by another sweep (hash {meta.get('sweep_hash')})"
        if meta.get("chunk_id") != chunk.id:
            return f"holds chunk {meta.get('chunk_id')!r}, not {chunk.id!r}"
        if rows != chunk.trajectories:
            return f"{rows} rows instead of {chunk.trajectories}"
        expected = part_columns(sweep)
        if names != expected:  # a flipped byte in the footer can rename a column and leave everything else intact
            wrong = next((f"{n!r} where {e!r} belongs" for n, e in zip(names, expected) if n != e),
                         f"{len(names)} columns instead of {len(expected)}")
            return f"its columns are not this sweep's ({wrong})"
        return None

    def scan_warnings(self, scan: Scan) -> list[str]:
        out = [f"{self.dir}: moved {line} to {QUARANTINE}/; it will be recomputed" for line in scan.quarantined]
        if scan.ignored:
            names = ", ".join(p.name + ("/" if p.is_dir() else "") for p in scan.ignored[:5])
            more = f" and {len(scan.ignored) - 5} more" if len(scan.ignored) > 5 else ""
            # pyarrow's dataset discovery (pandas.read_parquet of the folder) skips names starting with "_" or ".".
            read_too = any(not p.name.startswith(("_", ".")) for p in scan.ignored)
            out.append(f"{self.dir}: ignoring {names}{more}: not a part of this sweep's plan" + (
                ". pandas.read_parquet of this folder would read them too; hpsweep.read_results(DIR) reads only the "
                "verified parts" if read_too else ""))
        return out

    def write_part(self, chunk_id: str, columns: dict[str, np.ndarray], sweep: Sweep) -> Path:
        """Write one chunk's rows (column name -> numpy array, in the part's column order) atomically; returns the
        part's path."""
        import pyarrow.parquet as pq

        self._write_due_manifest()  # no part without its manifest
        table = self.part_table(chunk_id, columns, sweep)
        tmp = self.dir / f".part-{chunk_id}.{os.getpid()}.{secrets.token_hex(4)}.tmp"
        try:
            with open(tmp, "wb") as f:
                # Every page carries its CRC (contents verified on every read). Row groups of ROW_GROUP_ROWS and no
                # dictionary for the float columns (tens of thousands of distinct values): the writer buffers a
                # fifth of a large part, not all of it, and writes 2.7x faster (40,000 rows: 66 -> 24 ms).
                pq.write_table(table, f, write_page_checksum=True, row_group_size=ROW_GROUP_ROWS,
                               use_dictionary=[name for name, v in columns.items() if np.asarray(v).dtype.kind != "f"])
                f.flush()
                os.fsync(f.fileno())
            del table
            _release_arrow_memory()
            os.replace(tmp, self.dir / _part_name(chunk_id))
        except OSError as e:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()
            if e.errno in (errno.ENOSPC, errno.EDQUOT):
                raise RunFailure(f"{self.dir}: no space left to write the results; the finished parts are kept: free "
                                 "some space and run the same command again") from None
            raise RunFailure(f"{tmp}: cannot write a part ({e.strerror or e}); the finished parts are kept: run the "
                             "same command again") from None
        return self.dir / _part_name(chunk_id)

    def part_table(self, chunk_id: str, columns: dict[str, np.ndarray], sweep: Sweep) -> pa.Table:
        """The Arrow table of one part: the columns, each field with its unit, the sweep in the footer."""
        import pyarrow as pa

        from .arrow import arrow_type, to_arrow

        units = column_units(sweep)
        fields = [pa.field(name, arrow_type(np.asarray(v)), metadata={"unit": units.get(name, "")})
                  for name, v in columns.items()]
        meta = {
            "hpsweep": json.dumps({"units": units, "sweep_hash": sweep.hash, "chunk_id": chunk_id,
                                   "precision": sweep.precision, "sweep_toml": sweep.resolved_toml(),
                                   "versions": versions()}),
        }
        return pa.Table.from_arrays([to_arrow(v) for v in columns.values()], schema=pa.schema(fields, metadata=meta))

    def iter_parts(self, sweep: Sweep, columns: list[str] | None = None, scan: Scan | None = None,
                   written: dict | None = None) -> Iterator[dict[str, np.ndarray]]:
        """The verified parts' rows as numpy columns (``columns`` only, if given), a part or one of its row groups at a
        time, in the order of the parts' first point and first seed: each point's rows come in seed order.

        ``written`` (chunk id -> columns) are parts this process has just written and still holds: they
        are taken from memory (and popped from it, so that each column is held once), the other parts of ``scan``
        read from disk (with pyarrow alone: no pandas), their pages' checksums verified again.
        """
        from .arrow import to_numpy

        written = written if written is not None else {}
        scan = scan or self.scan(sweep, quarantine=False)
        columns = with_keys(columns)
        plan = sweep.plan
        for chunk_id in sorted(set(scan.parts) | set(written), key=lambda i: (plan.chunk(i).points[0],
                                                                               plan.chunk(i).first_seed)):
            part = written.pop(chunk_id, None)
            if part is not None:
                yield part
                continue
            path = scan.parts[chunk_id]
            try:
                for table in _row_groups(path, columns):  # a row group at a time: a few MB, whatever the part
                    yield {name: to_numpy(table.column(name)) for name in columns or table.column_names}
                    del table
            except Exception as e:  # changed on disk since the scan verified it
                raise RunFailure(f"{path}: cannot be read ({type(e).__name__}: {e}); run 'hpsweep grid' with the "
                                 "same sweep to quarantine and recompute it") from None

    def read_columns(self, sweep: Sweep, columns: list[str] | None = None, scan: Scan | None = None,
                     written: dict | None = None) -> dict[str, np.ndarray]:
        """The verified parts as numpy columns (``columns`` only, if given), sorted by point and seed
        (:meth:`iter_parts` gathered into one preallocated array per column)."""
        scan = scan or self.scan(sweep, quarantine=False)
        ids = set(scan.parts) | set(written or {})
        if not ids:
            return {}
        total = sum(sweep.plan.chunk(i).trajectories for i in ids)
        # Every part goes straight into its slice of one preallocated array per column, and is released: a column is
        # held once (10^6 trajectories: 8 MB per column), not once per part plus once joined plus once sorted.
        rows: dict[str, np.ndarray] = {}
        at = 0
        for part in self.iter_parts(sweep, columns, scan, written):
            n = len(part["point"])
            for name, values in part.items():
                if name not in rows:
                    rows[name] = np.empty(total, dtype=values.dtype)
                rows[name][at:at + n] = values
            at += n
        rows = {name: values[:at] for name, values in rows.items()}
        order = np.lexsort((rows["seed"], rows["point"]))
        if not (order[1:] > order[:-1]).all():  # parts of several point groups interleaved: sorted here
            rows = {name: values[order] for name, values in rows.items()}
        point, seed = rows["point"], rows["seed"]
        if np.any((point[1:] == point[:-1]) & (seed[1:] == seed[:-1])):  # impossible for verified parts of one plan
            raise SweepError(f"{self.dir}: duplicate (point, seed) rows in verified parts")
        return rows

    def read(self, sweep: Sweep, columns: list[str] | None = None, scan: Scan | None = None,
             written: dict | None = None) -> pd.DataFrame:
        """:meth:`read_columns` as one table (a DataFrame; empty when nothing is finished)."""
        import pandas as pd

        return pd.DataFrame(self.read_columns(sweep, columns, scan, written))

def read_results(directory: str | Path, columns: list[str] | None = None) -> pd.DataFrame:
    """All verified rows of a results folder, one per trajectory, whatever else the folder holds.

    Unlike ``pandas.read_parquet(DIR)`` it reads only the parts of the folder's own chunk plan
    that verify (chunk id, sweep hash, row count), so stray or copied files are never counted.
    ``frame.attrs["units"]`` maps each column to its unit (SI), ``attrs["sweep"]`` / ``["sweep_hash"]`` say whose.
    A part of the plan that does not verify is left out with a :class:`RuntimeWarning` naming it and why (``hpsweep
    grid`` with the same sweep quarantines and recomputes it).
    """
    import warnings

    store = ResultStore(directory)
    sweep = store.sweep()
    scan = store.scan(sweep, quarantine=False)
    for line in scan.quarantined:
        warnings.warn(f"{store.dir}: left out {line}; 'hpsweep grid' with the same sweep recomputes it", RuntimeWarning,
                      stacklevel=2)
    return with_units(store.read(sweep, columns, scan), sweep)


def with_units(frame: pd.DataFrame, sweep: Sweep) -> pd.DataFrame:
    """``frame`` with the units of its columns (and whose rows they are) in ``frame.attrs``: pandas keeps no
    Parquet field metadata."""
    frame.attrs.update(units={c: u for c, u in column_units(sweep).items() if c in frame.columns}, sweep=sweep.name,
                       sweep_hash=sweep.hash, title=sweep.title, sweep_toml=sweep.resolved_toml())
    return frame
