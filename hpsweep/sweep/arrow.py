"""numpy columns <-> Arrow arrays, without pandas.

``hpsweep grid`` writes and reads its parts with pyarrow alone: ``pyarrow.array()``,
``Table.to_numpy()`` and ``pyarrow.parquet.read_table()`` each import pandas (0.3 s,
more than the kernel's start-up), so the parts are built from and read into raw
buffers here. Three column kinds exist in a part (docs/model.md §3.3): ``int64`` keys,
``float64`` values (NaN stored as null, as ``Table.from_pandas`` does: a failed
trajectory's metrics are missing values to every Parquet reader) and strings
(status, string-valued swept keys).
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa


def arrow_type(values: np.ndarray) -> pa.DataType:
    """The part's column type for ``values``: string, int64 or float64."""
    if values.dtype.kind in "OUS":
        return pa.string()
    return pa.int64() if values.dtype.kind in "iu" else pa.float64()


def to_arrow(values: np.ndarray) -> pa.Array:
    """One numpy column as an Arrow array of :func:`arrow_type` (NaN floats become nulls)."""
    values = np.asarray(values)
    n = len(values)
    kind = arrow_type(values)
    if kind == pa.string():
        names, index = np.unique(values.astype(str), return_inverse=True)  # few distinct values: status, road class
        encoded = [name.encode() for name in names]
        offsets = np.zeros(n + 1, dtype=np.int32)
        np.cumsum(np.array([len(e) for e in encoded], dtype=np.int32)[index], out=offsets[1:])
        return pa.Array.from_buffers(pa.string(), n, [None, pa.py_buffer(offsets), pa.py_buffer(b"".join(encoded[i] for i in index))])
    if kind == pa.int64():
        return pa.Array.from_buffers(pa.int64(), n, [None, pa.py_buffer(np.ascontiguousarray(values, dtype=np.int64))])
    data = np.ascontiguousarray(values, dtype=np.float64)
    missing = np.isnan(data)
    nulls = int(missing.sum())
    validity = pa.py_buffer(np.packbits(~missing, bitorder="little")) if nulls else None
    return pa.Array.from_buffers(pa.float64(), n, [validity, pa.py_buffer(data)], null_count=nulls)


def _chunk_to_numpy(chunk: pa.Array) -> np.ndarray:
    n, offset = len(chunk), chunk.offset
    validity, *buffers = chunk.buffers()
    if pa.types.is_string(chunk.type) or pa.types.is_large_string(chunk.type):
        width = np.int64 if pa.types.is_large_string(chunk.type) else np.int32
        offsets = np.frombuffer(buffers[0], dtype=width)[offset:offset + n + 1]
        data = bytes(buffers[1]) if buffers[1] is not None else b""
        if chunk.null_count:
            raise TypeError("a string column with missing values")  # never written by hpsweep
        out = np.empty(n, dtype=object)
        decoded: dict[bytes, str] = {}  # few distinct values (status, an ISO class): one str object each, shared
        for i in range(n):
            raw = data[offsets[i]:offsets[i + 1]]
            text = decoded.get(raw)
            out[i] = text if text is not None else decoded.setdefault(raw, raw.decode())
        return out
    if chunk.type == pa.int64():
        if chunk.null_count:
            raise TypeError("an integer column with missing values")  # never written by hpsweep
        return np.frombuffer(buffers[0], dtype=np.int64)[offset:offset + n].copy()
    if chunk.type == pa.float64():
        out = np.frombuffer(buffers[0], dtype=np.float64)[offset:offset + n].copy()
        if chunk.null_count:
            valid = np.unpackbits(np.frombuffer(validity, dtype=np.uint8), bitorder="little")[offset:offset + n]
            out[valid == 0] = np.nan
        return out
    raise TypeError(f"column type {chunk.type} is not one hpsweep writes")


def to_numpy(column: pa.ChunkedArray | pa.Array) -> np.ndarray:
    """An Arrow column of a part as numpy: int64, float64 (nulls as NaN) or an object array of str."""
    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    if not chunks:
        return np.empty(0, dtype=np.int64 if column.type == pa.int64() else np.float64 if column.type == pa.float64() else object)
    return np.concatenate([_chunk_to_numpy(c) for c in chunks]) if len(chunks) > 1 else _chunk_to_numpy(chunks[0])
