"""Parquet export of a run: the columns of trajectory.csv, in the same order and row order.

``t`` (float64, s), ``robot`` (string), then :data:`phalanx.results.FIELDS` (float64): long
format, one row per robot per recorded time, time-major as in the CSV.  The file's schema
metadata ``phalanx`` (JSON) holds the scenario name, the robot names and the mode.  Needs the
extra ``[parquet]`` (``pip install 'phalanx[parquet]'``: pyarrow).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..results import FIELDS, Result
from ..rundir import atomic_file

__all__ = ["write_parquet", "read_parquet", "require_pyarrow", "INSTALL_HINT"]

INSTALL_HINT = "pip install 'phalanx[parquet]'"


def require_pyarrow():
    """Import and return ``pyarrow.parquet``; ValueError with the install command when
    pyarrow is missing."""
    try:
        import pyarrow.parquet as pq
    except ImportError as exc:
        raise ValueError(f"Parquet needs pyarrow ({exc}); install it with: {INSTALL_HINT}")\
            from None
    return pq


def write_parquet(result, path, *, compression: str = "zstd") -> Path:
    """Write ``result`` (fields shaped (T, N)) to the Parquet file ``path``, written next
    to it and renamed into place at the end; returns the path."""
    pq = require_pyarrow()
    import pyarrow as pa

    t = np.asarray(result.t, dtype=float)
    T, N = len(t), len(result.names)
    shape = np.shape(result.data["x"])
    if shape != (T, N):
        raise ValueError(f"result: expected fields shaped (T, N) = ({T}, {N}), got {shape}")
    columns = {"t": pa.array(np.repeat(t, N)),
               "robot": pa.array(np.tile(np.array(result.names, dtype=object), T),
                                 type=pa.string())}
    for f in FIELDS:
        columns[f] = pa.array(np.asarray(result.data[f], dtype=float).reshape(T * N))
    scen = result.scenario
    meta = {"scenario": getattr(scen, "name", None), "robots": list(result.names),
            "mode": result.mode}
    table = pa.table(columns).replace_schema_metadata({"phalanx": json.dumps(meta)})
    path = Path(path)
    with atomic_file(path) as tmp:
        pq.write_table(table, tmp, compression=compression)
    return path


def read_parquet(path) -> Result:
    """Read a file written by :func:`write_parquet` back into a Result (no scenario)."""
    pq = require_pyarrow()
    table = pq.read_table(path)
    want = ("t", "robot") + FIELDS
    if tuple(table.column_names) != want:
        raise ValueError(f"{path}: not a phalanx trajectory (columns {table.column_names})")
    robots = table.column("robot").to_pylist()
    names = tuple(dict.fromkeys(robots))
    N = len(names)
    T = len(robots) // N if N else 0
    t = table.column("t").to_numpy().reshape(T, N)[:, 0].copy()
    data = {f: table.column(f).to_numpy().reshape(T, N).copy() for f in FIELDS}
    meta = json.loads((table.schema.metadata or {}).get(b"phalanx", b"{}"))
    return Result(t=t, names=names, data=data, mode=meta.get("mode") or "zoh")
