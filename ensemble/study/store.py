"""A run folder that survives a crash: chunk files written atomically, keyed by input hash.

    OUT/sweep.toml                         the sweep file as run
    OUT/chunks/c00003-<hash>.<table>.parquet  one file per table and chunk
    OUT/variants.parquet, poincare.parquet, peaks.parquet, histories.parquet   (assembled)

The assembled tables are written a chunk at a time (a row group per chunk, the chunks'
column types unified), so assembling holds one chunk in memory, not the run.

A chunk's hash covers its variant rows, the integration settings, the rotor file and the
package version, so an edited sweep never reuses stale results. Each file is written to a
temporary name and renamed (``ensemble.study.export``); the ``variants`` file of a chunk is written
last and marks the chunk done, so a run killed at any instant (SIGKILL included) leaves only
finished chunks or files that are ignored, and a re-run skips the finished chunks.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from .export import (
    META_KEY,
    _atomic,
    _jsonable,
    dictionary_columns,
    provenance,
    read_parquet,
    write_parquet,
)
from .tables import TABLE_NAMES, Tables

# Written in this order: the variants table last, as the chunk's done-marker.
TABLES = (*(t for t in TABLE_NAMES if t != "variants"), "variants")


def chunk_hash(rows: pd.DataFrame, settings: dict, rotor_text: str) -> str:
    payload = json.dumps({"rows": _jsonable(rows.to_dict(orient="list")),
                          "settings": _jsonable(settings), "rotor": rotor_text,
                          "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


def remove_dead_temporaries(folder: Path) -> list[Path]:
    """Remove the temporary files (``.<name>.<pid>.tmp``, ``ensemble.study.export``) that a
    killed writer left in ``folder``: those whose pid is no live process on this machine
    (the chunks are written by the run's own process). Returns what was removed."""
    gone = []
    for tmp in folder.glob(".*.tmp"):
        pid = tmp.name.rsplit(".", 2)[-2]
        if not pid.isdigit():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
            gone.append(tmp)
        except PermissionError:  # a live process of another user
            continue
    return gone


class RunDir:
    def __init__(self, out):
        self.out = Path(out)
        self.chunks = self.out / "chunks"

    def _path(self, index: int, h: str, table: str) -> Path:
        return self.chunks / f"c{index:05d}-{h}.{table}.parquet"

    def prepare(self, sweep_text: str) -> None:
        """Make the folder; the assembled tables of an earlier run are removed (variants
        first), so that a run stopped before its ``assemble`` never leaves an old
        variants table beside newer long tables."""
        self.chunks.mkdir(parents=True, exist_ok=True)
        for folder in (self.out, self.chunks):
            remove_dead_temporaries(folder)
        for name in reversed(TABLES):
            (self.out / f"{name}.parquet").unlink(missing_ok=True)
        (self.out / "sweep.toml").write_text(sweep_text)

    def done(self, index: int, h: str) -> bool:
        return self._path(index, h, "variants").exists()

    def finished(self) -> set[int]:
        """Indices of the chunks with a variants file, of any hash (whether it is the
        current sweep's is for the caller to check)."""
        return {int(p.name[1:p.name.index("-")])
                for p in self.chunks.glob("c*.variants.parquet")}

    def write_chunk(self, index: int, h: str, tables: Tables) -> None:
        for old in self.chunks.glob(f"c{index:05d}-*.parquet"):  # results of an older sweep
            if f"-{h}." not in old.name:
                old.unlink()
        for name in TABLES:
            write_parquet(getattr(tables, name), self._path(index, h, name), tables.meta)

    def read_chunk(self, index: int, h: str) -> Tables:
        parts, meta = {}, {}
        for name in TABLES:
            parts[name], meta = read_parquet(self._path(index, h, name))
        return Tables(**parts, meta=meta)

    def assemble(self, keys: list[tuple[int, str]], meta: dict | None = None) -> None:
        """Concatenate the chunks ``keys`` into the run's tables (in their order), with the
        chunks' provenance updated by ``meta`` (the sweep as run now: title, report...),
        a chunk at a time."""
        first = provenance(pq.read_schema(self._path(*keys[0], "variants")))
        run_meta = {**first, **(meta or {})}
        for name in TABLES:  # the variants table last: the run's done-marker
            concat_parquet([self._path(i, h, name) for i, h in keys],
                           self.out / f"{name}.parquet", run_meta)


def concat_parquet(paths: list[Path], out: Path, meta: dict) -> None:
    """The tables in ``paths`` one after another into ``out`` (atomically), one row group
    each, with ``meta`` as its provenance; column types are unified over the files (an
    integer column of one chunk and a float one of another become float, an all-missing
    column takes the others' type), so the result reads as the pandas concatenation."""
    schemas = [pq.read_schema(p) for p in paths]
    rows = [pq.read_metadata(p).num_rows for p in paths]
    kept = [s for s, n in zip(schemas, rows, strict=True) if n] or schemas[:1]
    target = pa.unify_schemas([s.remove_metadata() for s in kept],
                              promote_options="permissive")
    md = dict(kept[0].metadata or {})
    md[META_KEY] = json.dumps(_jsonable(meta)).encode()
    target = target.with_metadata(md)

    def write(tmp: Path) -> None:
        with pq.ParquetWriter(tmp, target, use_dictionary=dictionary_columns(target)) as writer:
            for p, n in zip(paths, rows, strict=True):
                if not n:
                    continue
                t = pq.read_table(p)
                cols = [t.column(f.name).cast(f.type) if f.name in t.column_names
                        else pa.nulls(n, f.type) for f in target]
                writer.write_table(pa.Table.from_arrays(cols, schema=target))
            if not any(rows):
                writer.write_table(target.empty_table())

    _atomic(out, write)


def _variants_file(out) -> Path:
    """The assembled variants table of run folder ``out``, written last: its presence marks
    a finished run."""
    path = Path(out) / "variants.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{out}: no variants.parquet (not a finished run folder)")
    return path


def run_rows(out) -> int:
    """Variants in the assembled table of a finished run folder (from the file's footer)."""
    return pq.ParquetFile(_variants_file(out)).metadata.num_rows


def load_variants(out, columns) -> Tables:
    """The variants table of a finished run folder, its ``columns`` and swept axes only
    (those it has), with empty Poincare, peak and history tables and
    ``meta["variants_only"]`` set: what the report of a run too large to hold reads
    (``ensemble.figures.report.report_tables``)."""
    f = pq.ParquetFile(_variants_file(out))
    meta = provenance(f.schema_arrow)
    wanted = dict.fromkeys([*columns, *(meta.get("axes") or {})])
    cols = [c for c in wanted if c in f.schema_arrow.names]
    empty = {name: pd.DataFrame() for name in TABLE_NAMES if name != "variants"}
    return Tables(variants=f.read(columns=cols).to_pandas(), **empty,
                  meta={**meta, "variants_only": True})


def load_run(out) -> Tables:
    """The assembled tables of a finished run folder."""
    out = _variants_file(out).parent
    parts, meta = {}, {}
    for name in TABLES:
        parts[name], meta = read_parquet(out / f"{name}.parquet")
    return Tables(**parts, meta=meta)
