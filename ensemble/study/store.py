"""A run folder that survives a crash: chunk files written atomically, keyed by input hash.

    OUT/sweep.toml                         the sweep file as run
    OUT/chunks/c00003-<hash>.<table>.parquet  one file per table and chunk
    OUT/variants.parquet, poincare.parquet, peaks.parquet, histories.parquet   (assembled)

A chunk's hash covers its variant rows, the integration settings, the rotor file and the
package version, so an edited sweep never reuses stale results. Each file is written to a
temporary name and renamed (``ensemble.study.export``); the ``variants`` file of a chunk is written
last and marks the chunk done, so a run killed at any instant (SIGKILL included) leaves only
finished chunks or files that are ignored, and a re-run skips the finished chunks.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import pandas as pd

from .. import __version__
from .export import _jsonable, read_parquet, write_parquet
from .tables import TABLE_NAMES, Tables

# Written in this order: the variants table last, as the chunk's done-marker.
TABLES = (*(t for t in TABLE_NAMES if t != "variants"), "variants")


def chunk_hash(rows: pd.DataFrame, settings: dict, rotor_text: str) -> str:
    payload = json.dumps({"rows": _jsonable(rows.to_dict(orient="list")),
                          "settings": _jsonable(settings), "rotor": rotor_text,
                          "version": __version__}, sort_keys=True, default=str)
    return hashlib.sha256(payload.encode()).hexdigest()[:16]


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
        for name in reversed(TABLES):
            (self.out / f"{name}.parquet").unlink(missing_ok=True)
        (self.out / "sweep.toml").write_text(sweep_text)

    def done(self, index: int, h: str) -> bool:
        return self._path(index, h, "variants").exists()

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

    def assemble(self, keys: list[tuple[int, str]], meta: dict | None = None) -> Tables:
        """Concatenate the chunks ``keys`` into the run's tables and write them, with the
        chunks' provenance updated by ``meta`` (the sweep as run now: title, report...)."""
        tables = Tables.concat([self.read_chunk(i, h) for i, h in keys], meta)
        for name in TABLES:
            write_parquet(getattr(tables, name), self.out / f"{name}.parquet", tables.meta)
        return tables


def load_run(out) -> Tables:
    """The assembled tables of a finished run folder."""
    out = Path(out)
    if not (out / "variants.parquet").exists():
        raise FileNotFoundError(f"{out}: no variants.parquet (not a finished run folder)")
    parts, meta = {}, {}
    for name in TABLES:
        parts[name], meta = read_parquet(out / f"{name}.parquet")
    return Tables(**parts, meta=meta)
