"""A design folder: one file per evaluated batch, under the results store's folder lock."""

from __future__ import annotations

import contextlib
import json
import math
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..sweep.store import atomic_write, folder_lock, refuse_another_tools_folder
from .spec import OWN, Design, DesignError

class DesignStore:
    """``DIR/_batches/batch-NNNN.json`` per evaluated batch (its unit rows and summary rows), written atomically; a
    resumed design reuses a batch whose rows are the ones the method asks for again."""

    def __init__(self, directory: Path, design: Design):
        self.dir, self.design = Path(directory), design

    @contextlib.contextmanager
    def opened(self, force: bool = False, wait: bool = False):
        """Hold the folder's writer lock (:func:`hpsweep.sweep.store.folder_lock`, the results store's) for the
        ``with`` block, with the folder made ready for this design: a folder of another design is refused unless
        ``force``, which replaces its outputs."""
        refuse_another_tools_folder(self.dir, "design")
        self.dir.mkdir(parents=True, exist_ok=True)
        manifest = self.dir / "_design.json"
        others = [p for p in self.dir.iterdir() if p.name not in OWN and not p.name.startswith(".")]
        if others and not manifest.exists() and not force:
            raise DesignError(f"{self.dir}: --out holds files hpsweep did not write ({others[0].name}, ...); choose an "
                              "empty or new folder, or --force to write beside them")
        with folder_lock(self.dir, wait, what="design", folder="folder") as fd:
            held = json.loads(manifest.read_text()).get("design_hash") if manifest.exists() else None
            if held is not None and held != self.design.hash:
                if not force:
                    raise DesignError(f"{self.dir}: holds another design (hash {held}; this one is "
                                      f"{self.design.hash}); use --force to replace it or --out for another folder")
            if force or held != self.design.hash:
                for name in OWN[2:]:
                    target = self.dir / name
                    if target.is_dir():
                        shutil.rmtree(target)
                    elif target.exists():
                        target.unlink()
                atomic_write(manifest, json.dumps({"format": "hpsweep-design/1", "design_hash": self.design.hash,
                                                    "name": self.design.name, "file": self.design.file}).encode())
            (self.dir / "_batches").mkdir(exist_ok=True)
            try:
                self.lock_fd = fd
                yield self
            finally:
                self.lock_fd = None

    def batch(self, index: int, unit_rows: np.ndarray, evaluate: Callable[[], list[dict]]) -> tuple[list[dict], bool]:
        """The summary rows of batch ``index``: stored ones if their rows are ``unit_rows`` exactly, else
        ``evaluate()``'s, stored. Returns the rows and whether they were computed now."""
        path = self.dir / "_batches" / f"batch-{index:04d}.json"
        if path.exists():
            with contextlib.suppress(ValueError, KeyError, OSError):
                stored = json.loads(path.read_text())
                if stored["design_hash"] == self.design.hash and np.array_equal(np.array(stored["unit_rows"]), unit_rows):
                    return [{k: (float("nan") if v is None else v) for k, v in row.items()} for row in stored["rows"]], False
        rows = evaluate()
        blob = {"design_hash": self.design.hash, "unit_rows": unit_rows.tolist(),
                "rows": [{k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
                         for row in rows]}
        atomic_write(path, json.dumps(blob).encode())  # floats round-trip exactly through JSON's repr
        return rows, True
