"""The results folder (SPEC §3.3): one Parquet part per finished chunk plus a manifest.

``pandas.read_parquet(DIR)`` opens the folder as one table: Parquet dataset
discovery skips names starting with ``_`` or ``.``, so the manifest
(``_manifest.json``), temporary parts (``.part-*.tmp``) and the report folder
(``_report/``) never get in its way. Parts are written to a temporary name
and renamed, so a killed run leaves only whole parts behind.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
from pathlib import Path

import numba
import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .._version import __version__
from ..metrics import METRIC_UNITS
from ..params import parameter_info
from .spec import SECTIONS, Sweep, SweepError

MANIFEST = "_manifest.json"
REPORT_DIR = "_report"
FORMAT = "hpsweep-results/1"


def column_units(sweep: Sweep) -> dict[str, str]:
    units = {"point": "1", "seed": "1", **METRIC_UNITS, "status": ""}
    for key in sweep.grid:
        section, name = key.split(".", 1)
        units[name] = PARAMETER_UNITS[section].get(name, {}).get("unit", "")
    return units


PARAMETER_UNITS = {section: parameter_info(cls) for section, cls in SECTIONS.items()}


class ResultStore:
    def __init__(self, directory: str | Path):
        self.dir = Path(directory)

    # --- opening ---------------------------------------------------------------------
    def prepare(self, sweep: Sweep, force: bool = False) -> None:
        """Create or resume the folder for ``sweep``; ``force`` discards what it holds first.

        A folder holding another sweep's results is refused unless ``force``.
        """
        if self.dir.exists() and not self.dir.is_dir():
            raise SweepError(f"{self.dir}: --out must be a folder, and this is a file")
        if self.dir.exists() and any(self.dir.iterdir()):
            manifest = self.read_manifest(missing_ok=True)
            if manifest is None:
                raise SweepError(f"{self.dir}: --out is not empty and holds no hpsweep results ({MANIFEST} missing); "
                                 "choose an empty or new folder")
            if force:
                self.clear()
            elif manifest["sweep_hash"] != sweep.hash:
                raise SweepError(
                    f"{self.dir}: holds results of a different sweep ({manifest['name']!r}, hash "
                    f"{manifest['sweep_hash']}; this one is {sweep.hash}); use --force to replace them "
                    "or --out for another folder")
        self.dir.mkdir(parents=True, exist_ok=True)
        for stale in self.dir.glob(".part-*.tmp"):
            stale.unlink()
        if self.read_manifest(missing_ok=True) is None:
            self._write_manifest(sweep)

    def clear(self) -> None:
        for part in self.dir.glob("part-*.parquet"):
            part.unlink()
        for name in (MANIFEST, REPORT_DIR):
            target = self.dir / name
            if target.is_dir():
                shutil.rmtree(target)
            elif target.exists():
                target.unlink()

    def _write_manifest(self, sweep: Sweep) -> None:
        manifest = {
            "format": FORMAT,
            "name": sweep.name,
            "title": sweep.title,
            "sweep_hash": sweep.hash,
            "sweep": sweep.resolved(),
            "sweep_toml": sweep.resolved_toml(),
            "source": sweep.path,
            "chunks": [c.id for c in sweep.chunks()],
            "units": column_units(sweep),
            "versions": versions(),
        }
        self._atomic_write(self.dir / MANIFEST, json.dumps(manifest, indent=2).encode())

    def read_manifest(self, missing_ok: bool = False) -> dict | None:
        path = self.dir / MANIFEST
        if not path.is_file():
            if missing_ok:
                return None
            raise SweepError(f"{self.dir}: not an hpsweep results folder ({MANIFEST} missing)")
        try:
            manifest = json.loads(path.read_text())
        except (OSError, ValueError) as e:
            raise SweepError(f"{path}: unreadable manifest ({e})") from None
        if manifest.get("format") != FORMAT:
            raise SweepError(f"{path}: unknown results format {manifest.get('format')!r} (expected {FORMAT})")
        return manifest

    # --- parts -----------------------------------------------------------------------
    def done(self) -> set[str]:
        return {p.name[len("part-"):-len(".parquet")] for p in self.dir.glob("part-*.parquet")}

    def write_part(self, chunk_id: str, frame: pd.DataFrame, sweep: Sweep) -> None:
        table = pa.Table.from_pandas(frame, schema=self.schema(sweep, frame), preserve_index=False)
        tmp = self.dir / f".part-{chunk_id}.tmp"
        with open(tmp, "wb") as f:
            pq.write_table(table, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.dir / f"part-{chunk_id}.parquet")

    def schema(self, sweep: Sweep, frame: pd.DataFrame) -> pa.Schema:
        units = column_units(sweep)
        fields = []
        for name in frame.columns:
            if name == "status" or frame[name].dtype == object or pd.api.types.is_string_dtype(frame[name]):
                typ = pa.string()
            elif pd.api.types.is_integer_dtype(frame[name]):
                typ = pa.int64()
            else:
                typ = pa.float64()
            fields.append(pa.field(name, typ, metadata={"unit": units.get(name, "")}))
        meta = {
            "hpsweep": json.dumps({"units": units, "sweep_hash": sweep.hash, "sweep_toml": sweep.resolved_toml(),
                                   "versions": versions()}),
        }
        return pa.schema(fields, metadata=meta)

    def read(self, columns: list[str] | None = None) -> pd.DataFrame:
        """All finished parts as one table (``columns`` only, if given), sorted by point and seed."""
        if not any(self.dir.glob("part-*.parquet")):
            return pd.DataFrame()
        if columns is not None:
            columns = list(dict.fromkeys(["point", "seed", *columns]))
        frame = pd.read_parquet(self.dir, columns=columns)
        return frame.sort_values(["point", "seed"], kind="stable").reset_index(drop=True)

    @staticmethod
    def _atomic_write(path: Path, data: bytes) -> None:
        tmp = path.with_name("." + path.name + ".tmp")
        tmp.write_bytes(data)
        os.replace(tmp, path)


def versions() -> dict[str, str]:
    return {"hpsweep": __version__, "numba": numba.__version__, "numpy": np.__version__, "pyarrow": pa.__version__,
            "python": platform.python_version()}
