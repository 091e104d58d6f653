"""A design folder: one file per evaluated batch, under the results store's folder lock."""

from __future__ import annotations

import contextlib
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..sweep.store import (atomic_write, content_digest, folder_lock, refuse_another_tools_folder,
                           written_by_hpsweep)
from .spec import OWN, Design, DesignError

BATCH_FORMAT = "hpsweep-design-batch/1"
OUTPUTS = ("evaluations.parquet", "front.parquet", "indices.parquet", "paper_settings.parquet")
"""The tables a design writes; each carries its design's hash in its Parquet footer (:func:`write_output`)."""


def write_output(path: Path, frame, design_hash: str) -> None:
    """Write one of a design's tables atomically, its footer saying hpsweep wrote it for ``design_hash``: only such a
    file is ever replaced or removed (on 0fe447d a user's evaluations.parquet in --out was deleted, no --force)."""
    import os

    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(frame, preserve_index=False)
    meta = {**(table.schema.metadata or {}), b"hpsweep": json.dumps({"design_hash": design_hash}).encode()}
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    pq.write_table(table.replace_schema_metadata(meta), tmp)
    os.replace(tmp, path)


def _sealed(blob: dict) -> bytes:
    """A batch file's bytes: its content and the sha256 of that content's canonical JSON."""
    return json.dumps({"format": BATCH_FORMAT, "sha256": content_digest(blob), **blob}).encode()


def _unsealed(text: str) -> tuple[dict | None, str | None]:
    """``(content, None)`` of a batch file that verifies, ``(None, why)`` of one that does not. A batch of a design
    before the checksum (no ``format``) is read as it is if its fields have the right types."""
    try:
        stored = json.loads(text)
    except ValueError as e:
        return None, f"not JSON ({e})"
    if not isinstance(stored, dict):
        return None, "not a JSON object"
    sealed = stored.pop("sha256", None)
    form = stored.pop("format", None)
    if form is not None:
        if form != BATCH_FORMAT:
            return None, f"of another format ({form!r})"
        if sealed != content_digest(stored):
            return None, "its content does not match its sha256 (edited or damaged)"
    rows, unit = stored.get("rows"), stored.get("unit_rows")
    if not (isinstance(stored.get("design_hash"), str) and isinstance(rows, list) and isinstance(unit, list)
            and all(isinstance(r, dict) for r in rows) and len(rows) == len(unit)
            and all(isinstance(u, list) and all(isinstance(x, (int, float)) for x in u) for u in unit)
            and all(v is None or isinstance(v, (int, float, str)) for r in rows for v in r.values())):
        return None, "its fields are not a batch's (design_hash, unit_rows, rows)"
    return stored, None


class DesignStore:
    """``DIR/_batches/batch-NNNN.json`` per evaluated batch (its unit rows and summary rows, sealed by a sha256),
    written atomically; a resumed design reuses a batch whose rows are the ones the method asks for again. A batch
    that does not verify is moved to ``DIR/_quarantine/``, said so (``on_warning``) and recomputed."""

    def __init__(self, directory: Path, design: Design, on_warning: Callable[[str], None] | None = None):
        self.dir, self.design = Path(directory), design
        self.warn = on_warning or (lambda message: None)

    def _foreign_outputs(self, manifest_ok: bool) -> list[str]:
        """The design's output names in the folder that hpsweep did not write (a table without its footer, where no
        design manifest vouches for the folder; a _batches that is not a folder)."""
        foreign = [name for name in OUTPUTS if (self.dir / name).exists() and not (
            (self.dir / name).is_file() and not (self.dir / name).is_symlink()
            and (manifest_ok or written_by_hpsweep(self.dir / name)))]
        batches = self.dir / "_batches"
        if batches.exists() and (batches.is_symlink() or not batches.is_dir()):
            foreign.append("_batches")
        return foreign

    @contextlib.contextmanager
    def opened(self, force: bool = False, wait: bool = False):
        """Hold the folder's writer lock (:func:`hpsweep.sweep.store.folder_lock`, the results store's) for the
        ``with`` block, with the folder made ready for this design: a folder of another design is refused unless
        ``force``, which replaces its outputs. Only what hpsweep wrote is ever replaced or removed: a file of the
        user's under one of the design's names is refused, with or without ``force``."""
        refuse_another_tools_folder(self.dir, "design")
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "_design.json"
        others = [p for p in self.dir.iterdir() if p.name not in OWN and not p.name.startswith(".")]
        if others and not manifest.exists() and not force:
            raise DesignError(f"{self.dir}: --out holds files hpsweep did not write ({others[0].name}, ...); choose an "
                              "empty or new folder, or --force to write beside them")
        with folder_lock(self.dir, wait, what="design", folder="folder") as fd:
            held = _held_design(manifest)
            foreign = self._foreign_outputs(manifest_ok=held is not None)
            if foreign:
                raise DesignError(f"{self.dir}: --out holds {', '.join(foreign)}, which hpsweep did not write (no "
                                  "design's footer or manifest); move it away or choose another --out")
            if held is not None and held != self.design.hash:
                if not force:
                    raise DesignError(f"{self.dir}: holds another design (hash {held}; this one is "
                                      f"{self.design.hash}); use --force to replace it or --out for another folder")
            if force or held != self.design.hash:
                self._clear()
                atomic_write(manifest, json.dumps({"format": "hpsweep-design/1", "design_hash": self.design.hash,
                                                    "name": self.design.name, "file": self.design.file}).encode())
            (self.dir / "_batches").mkdir(exist_ok=True)
            try:
                self.lock_fd = fd
                yield self
            finally:
                self.lock_fd = None

    def _clear(self) -> None:
        """Remove the design's outputs (checked to be hpsweep's by :meth:`_foreign_outputs`) and its verified batches;
        a file in ``_batches/`` that is no batch of hpsweep's stays, and so does ``_report/`` (the report rewrites its
        own files)."""
        for name in OUTPUTS:
            with contextlib.suppress(FileNotFoundError):
                (self.dir / name).unlink()
        batches = self.dir / "_batches"
        if batches.is_dir():
            for path in batches.glob("batch-*.json"):
                with contextlib.suppress(OSError):
                    if path.is_file() and _unsealed(path.read_text())[0] is not None:
                        path.unlink()

    def _quarantine(self, path: Path, why: str) -> None:
        target = self.dir / "_quarantine"
        target.mkdir(exist_ok=True)
        import secrets

        moved = target / f"{path.name}.{secrets.token_hex(3)}"
        path.replace(moved)
        self.warn(f"{path}: {why}; moved to {moved} and recomputed")

    def batch(self, index: int, unit_rows: np.ndarray, evaluate: Callable[[], list[dict]]) -> tuple[list[dict], bool]:
        """The summary rows of batch ``index``: stored ones if their rows are ``unit_rows`` to :data:`UNIT_TOLERANCE`,
        else ``evaluate()``'s, stored. Returns the rows and whether they were computed now.

        A batch of another CPU is reused: the method's arithmetic (pymoo's, numpy's vector paths) may move a unit
        row in its last bits between CPUs, which on 0fe447d recomputed every committed batch of a design in a fresh
        clone. Where a stored batch is reused, its unit rows are copied into ``unit_rows`` (in place), so that the
        method goes on from the stored run's rows bit for bit."""
        path = self.dir / "_batches" / f"batch-{index:04d}.json"
        if path.is_file():
            try:
                stored, why = _unsealed(path.read_text())
            except OSError as e:
                stored, why = None, f"unreadable ({e.strerror or e})"
            if stored is None:
                self._quarantine(path, why)
            elif stored["design_hash"] == self.design.hash and _same_rows(np.array(stored["unit_rows"], dtype=float),
                                                                           unit_rows):
                unit_rows[...] = np.array(stored["unit_rows"], dtype=float)
                return [{k: (float("nan") if v is None else v) for k, v in row.items()} for row in stored["rows"]], False
        rows = evaluate()
        blob = {"design_hash": self.design.hash, "unit_rows": unit_rows.tolist(),
                "rows": [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
                         for row in rows]}
        atomic_write(path, _sealed(blob))  # floats round-trip exactly through JSON's repr
        return rows, True


UNIT_TOLERANCE = 1e-12  # unit-cube rows this close are the same request (the last bits of another CPU's arithmetic)


def _same_rows(stored: np.ndarray, asked: np.ndarray) -> bool:
    """Whether a stored batch's unit rows are the ones asked for, to :data:`UNIT_TOLERANCE` in every coordinate."""
    return stored.shape == asked.shape and bool(np.all(np.abs(stored - asked) <= UNIT_TOLERANCE))


def _held_design(manifest: Path) -> str | None:
    """The design hash a folder's ``_design.json`` names (None: no manifest, or not one of hpsweep's)."""
    try:
        held = json.loads(manifest.read_text())
    except (OSError, ValueError):
        return None
    return held.get("design_hash") if isinstance(held, dict) and isinstance(held.get("design_hash"), str) else None


def stored_evaluations(directory: str | Path) -> int:
    """The evaluations a design folder's batches hold (those that verify): what an interrupted design keeps."""
    count = 0
    for path in sorted((Path(directory) / "_batches").glob("batch-*.json")):
        with contextlib.suppress(OSError):
            stored, _ = _unsealed(path.read_text())
            count += len(stored["rows"]) if stored is not None else 0
    return count
