"""Parquet and CSV files of the result tables, with the run's provenance.

Parquet keeps the column types (nullable integers, booleans, strings) and carries in its
schema metadata, under the key ``rotor_ensemble``, a JSON object with the package version,
the rotor file (TOML text and source), the integration settings and the reading (gravity or
not) of the run; :func:`read_parquet` gives back the same table and that object. CSV is for
spreadsheets: plain numbers (``%.10g``), ``true``/``false``, empty cells for missing values,
an infinite value (``delta_1 = inf``: "larger than any lift") as an empty cell with a
companion column ``<name>_is_inf`` (a spreadsheet would read "inf" as text), and the same
provenance beside it in ``<name>.meta.json``.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

META_KEY = b"rotor_ensemble"


def jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else str(v)  # JSON has no inf / nan
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    return obj


def write_atomic(path: Path, write) -> None:
    """Write through a temporary file in the same folder, then rename: never a half file."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        write(tmp)
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def dictionary_columns(schema: pa.Schema) -> list[str]:
    """The columns worth Parquet's dictionary encoding: the text ones (labels, cases). Number
    columns (orbits, histories) are written plain: dictionary encoding is tried on them
    and given up: on the histories' floats it costs write and read time and makes the file
    larger, for the same values read back."""
    return [f.name for f in schema
            if pa.types.is_string(f.type) or pa.types.is_large_string(f.type)
            or pa.types.is_dictionary(f.type)]


def write_parquet(df: pd.DataFrame, path, meta: dict) -> Path:
    """``df`` to ``path`` (atomically) with ``meta`` in the schema metadata."""
    path = Path(path)
    table = pa.Table.from_pandas(df, preserve_index=False)
    md = dict(table.schema.metadata or {})
    md[META_KEY] = json.dumps(jsonable(meta)).encode()
    table = table.replace_schema_metadata(md)
    write_atomic(path, lambda p: pq.write_table(
        table, p, use_dictionary=dictionary_columns(table.schema)))
    return path


def provenance(schema: pa.Schema) -> dict:
    """The provenance object in a table's schema metadata (:func:`write_parquet`)."""
    return json.loads((schema.metadata or {}).get(META_KEY, b"{}"))


def read_parquet(path) -> tuple[pd.DataFrame, dict]:
    """The table and the provenance object written by :func:`write_parquet`."""
    table = pq.read_table(path)
    return table.to_pandas(), provenance(table.schema)


def write_csv(df: pd.DataFrame, path, meta: dict) -> Path:
    """``df`` to ``path`` for spreadsheets, provenance to ``<path>.meta.json``."""
    path = Path(path)
    out = df.copy()
    for col in list(out.columns):
        if out[col].dtype == bool or str(out[col].dtype) == "boolean":
            out[col] = out[col].map({True: "true", False: "false"}).astype("string")
        elif out[col].dtype == float and np.isinf(out[col]).any():
            pos = out.columns.get_loc(col)
            out.insert(pos + 1, f"{col}_is_inf",
                       np.isinf(out[col]).map({True: "true", False: "false"}))
            out[col] = out[col].where(np.isfinite(out[col]))
    write_atomic(path, lambda p: out.to_csv(p, index=False, float_format="%.10g", na_rep=""))
    write_atomic(path.with_name(path.name + ".meta.json"),
            lambda p: p.write_text(json.dumps(jsonable(meta), indent=1)))
    return path
