"""A run folder that survives a crash: chunk files written atomically, keyed by input hash.

    OUT/sweep.toml                         the sweep file as run
    OUT/chunks/c00003-<hash>.<table>.parquet  one file per table and chunk
    OUT/variants.parquet, poincare.parquet, peaks.parquet, histories.parquet   (assembled)

The assembled tables are written a chunk at a time (a row group per chunk, the chunks'
column types unified), so assembling holds one chunk in memory, not the run.

A chunk's hash covers its variant rows, the integration settings, the rotor file and the
package version, so an edited sweep never reuses stale results. Each file is written to a
temporary name and renamed (``ensemble.study.export``); the ``variants`` file of a chunk is
written last, then ``c00003-<hash>.done.json``, the chunk's manifest: the row count and
SHA-256 of each of its files. A run killed at any instant (SIGKILL included) leaves only
finished chunks or files that are ignored, and a re-run skips the finished chunks after
checking them against their manifests: a file cut short (a full disk, a copy stopped
half-way, a bad sector) is found, named and computed again. ``check_run`` checks a folder
without running anything (``rotor-ensemble check``).
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import re
import socket
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from .. import __version__
from .export import (
    META_KEY,
    dictionary_columns,
    jsonable,
    provenance,
    read_parquet,
    write_atomic,
    write_parquet,
)
from .tables import TABLE_NAMES, Tables


class RunDirError(ValueError):
    """A run folder that cannot be used; the message says why and how to go on."""


class DiskFull(RunDirError):
    """The run folder's disk filled up while a chunk was written."""


def file_sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _rows(path: Path) -> int | None:
    """Rows of a Parquet file from its footer; None for a file that is not one (cut
    short, or missing)."""
    try:
        return pq.read_metadata(path).num_rows
    except (OSError, pa.ArrowException):
        return None


def check_out_dir(out, flag: str = "--out") -> Path:
    """``out`` as a run folder: an existing folder or a new path, and no file on its way
    (checked before anything runs)."""
    out = Path(out)
    for p in (out, *out.parents):
        if p.exists() and not p.is_dir():
            what = "is an existing file" if p == out else f"lies under the file {p}"
            raise RunDirError(f"{flag} {out} {what}; allowed a folder (a new one, or a run "
                              "folder to resume)")
        if p.exists():
            break
    return out


LOCK = ".run.lock"
ASSEMBLED = "assembled.json"  # the chunk keys of the assembled tables, in their order
CHUNK_FILE = re.compile(r"c(\d+)-(\w+)\.(\w+)\.parquet")


class FolderLocked(RunDirError):
    """Another live run holds the run folder."""


# The run locks this process holds. A forked worker closes its copies at once: a lock's
# flock lasts while any copy of its descriptor is open, so a worker that inherited one would
# keep a killed run's folder held until the worker itself ended.
_HELD_LOCKS: set[int] = set()


def _close_locks_in_child() -> None:
    for fd in _HELD_LOCKS:
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_close_locks_in_child)


class RunLock:
    """One run per folder at a time: ``OUT/.run.lock``, held with ``flock`` while the run
    lives and naming its pid, host and start time. The kernel drops the ``flock`` when the
    process dies, however it dies, so a killed run's lock is free for the next run (which
    says whose it was), and neither a half-written lock nor a reused pid can block a
    folder. A second run into a held folder is refused with the holder's name. A lock that
    names another host is refused too: on a shared file system that host's ``flock`` may
    not be seen from here."""

    def __init__(self, out):
        self.path = Path(out) / LOCK
        self.mine = {"pid": os.getpid(), "host": socket.gethostname(),
                     "started": time.strftime("%Y-%m-%d %H:%M:%S")}
        self.fd: int | None = None

    @property
    def held(self) -> bool:
        return self.fd is not None

    def acquire(self) -> None:
        """Hold the folder (made if new); a second call does nothing."""
        if self.held:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        while True:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                holder = _holder(fd)
                os.close(fd)
                raise FolderLocked(f"{self.path.parent} is held by {_name(holder)}; one run "
                                   "per folder: wait for it, stop it, or give this run "
                                   "another --out") from None
            try:  # the file we locked is still the lock (not one a finishing run removed)
                same = os.stat(self.path).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
        holder = _holder(fd)
        if holder.get("host") not in (None, self.mine["host"]):
            os.close(fd)
            raise FolderLocked(f"{self.path.parent} is held by {_name(holder)}, another "
                               f"host; if that run is gone, remove {self.path} and run again")
        if holder.get("pid") not in (None, self.mine["pid"]):
            print(f"rotor-ensemble: note: {self.path.parent} was held by pid "
                  f"{holder['pid']}, which is gone (a killed run): its lock is taken over",
                  file=sys.stderr, flush=True)
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(self.mine).encode(), 0)
        self.fd = fd
        _HELD_LOCKS.add(fd)

    def release(self) -> None:
        if self.fd is None:
            return
        fd, self.fd = self.fd, None
        _HELD_LOCKS.discard(fd)
        try:
            self.path.unlink()  # (before the unlock: a waiting run then re-opens anew)
        except FileNotFoundError:
            pass
        os.close(fd)


def lock_held(out) -> bool:
    """A live process holds run folder ``out`` (its ``flock``)."""
    path = Path(out) / LOCK
    if not path.exists():
        return False
    fd = os.open(path, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def _holder(fd: int) -> dict:
    """What a lock file says of its holder ({} for an empty or unreadable one)."""
    try:
        data = json.loads(os.pread(fd, 4096, 0) or b"{}")
    except ValueError:
        return {}
    return data if isinstance(data, dict) else {}


def _name(holder: dict) -> str:
    return (f"pid {holder.get('pid', '?')} on {holder.get('host', '?')}, running since "
            f"{holder.get('started', '?')}")


# Written in this order: the variants table last, as the chunk's done-marker.
TABLES = (*(t for t in TABLE_NAMES if t != "variants"), "variants")


def chunk_hash(rows: pd.DataFrame, settings: dict, rotor_text: str) -> str:
    payload = json.dumps({"rows": jsonable(rows.to_dict(orient="list")),
                          "settings": jsonable(settings), "rotor": rotor_text,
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

    def _manifest(self, index: int, h: str) -> Path:
        return self.chunks / f"c{index:05d}-{h}.done.json"

    def done(self, index: int, h: str) -> bool:
        """Chunk ``index`` of hash ``h`` is written whole: its files match the row counts
        and checksums of its manifest. A damaged chunk (a file cut short by a full disk or
        a copy, a bad sector) is removed, with a warning that names it, so that the run
        computes it again."""
        if not self._path(index, h, "variants").exists():
            return False
        problems = self.verify(index, h)
        if not problems:
            return True
        print(f"rotor-ensemble: warning: chunk {index} (c{index:05d}-{h}) is damaged "
              f"({'; '.join(problems)}); it is computed again", file=sys.stderr, flush=True)
        for f in self.chunks.glob(f"c{index:05d}-{h}.*"):
            f.unlink()
        return False

    def verify(self, index: int, h: str) -> list[str]:
        """What is wrong with chunk ``index`` of hash ``h`` (nothing: an empty list). With
        a manifest: each table's file, row count and SHA-256. A chunk of an older version
        without one: each table's Parquet footer readable."""
        manifest = self._manifest(index, h)
        if not manifest.exists():
            return ["no manifest"] if not self._legacy_readable(index, h) else []
        try:
            m = json.loads(manifest.read_text())
        except (OSError, ValueError) as exc:
            return [f"manifest unreadable: {exc}"]
        problems = []
        for name, sha in (m.get("files") or {}).items():
            f = self.chunks / name
            if not f.exists() or file_sha256(f) != sha:
                problems.append(f"{name}: {'missing' if not f.exists() else 'checksum differs'}")
        for name in TABLES:
            path = self._path(index, h, name)
            want = (m.get("tables") or {}).get(name, {})
            if not path.exists():
                problems.append(f"{name} table missing")
            elif file_sha256(path) != want.get("sha256"):
                problems.append(f"{name} table: checksum differs")
            elif (n := _rows(path)) != want.get("rows"):
                problems.append(f"{name} table: {n} rows, manifest {want.get('rows')}")
        return problems

    def _legacy_readable(self, index: int, h: str) -> bool:
        return all(_rows(self._path(index, h, name)) is not None for name in TABLES)

    def finished(self) -> set[int]:
        """Indices of the chunks with a variants file, of any hash (whether it is the
        current sweep's, and whole, is for ``done`` to check)."""
        return {int(p.name[1:p.name.index("-")])
                for p in self.chunks.glob("c*.variants.parquet")}

    def write_chunk(self, index: int, h: str, tables: Tables, extra: tuple = ()) -> None:
        """Write the chunk's tables (the variants table last), then its manifest: the row
        count and SHA-256 of each file, and the SHA-256 of the ``extra`` files written
        beside them before (a continuation point's final state). A disk that fills up
        stops the run with a ``DiskFull`` error; the chunk has no manifest then."""
        for old in self.chunks.glob(f"c{index:05d}-*"):  # results of an older sweep
            if f"-{h}." not in old.name:
                old.unlink()
        try:
            record = {}
            for name in TABLES:
                path = self._path(index, h, name)
                write_parquet(getattr(tables, name), path, tables.meta)
                record[name] = {"rows": len(getattr(tables, name)),
                                "sha256": file_sha256(path)}
            files = {Path(f).name: file_sha256(Path(f)) for f in extra}
            text = json.dumps({"chunk": index, "hash": h, "tables": record, "files": files},
                              indent=1)
            write_atomic(self._manifest(index, h), lambda tmp: tmp.write_text(text))
        except OSError as exc:
            if exc.errno in (errno.ENOSPC, errno.EDQUOT):
                raise DiskFull(f"{self.out}: the disk is full (writing chunk {index}: "
                               f"{exc.strerror}); the chunks written before it are kept: "
                               "free some space and run the same command again to "
                               "resume") from exc
            raise

    def read_chunk(self, index: int, h: str) -> Tables:
        parts, meta = {}, {}
        for name in TABLES:
            parts[name], meta = read_parquet(self._path(index, h, name))
        return Tables(**parts, meta=meta)

    def read_variants(self, index: int, h: str, columns: list[str] | None = None
                      ) -> pd.DataFrame:
        """The variants table of chunk ``index`` of hash ``h``: its ``columns`` that it has
        (default: all)."""
        path = self._path(index, h, "variants")
        names = pq.read_schema(path).names
        cols = None if columns is None else [c for c in dict.fromkeys(columns) if c in names]
        return pq.read_table(path, columns=cols).to_pandas()

    def assemble(self, keys: list[tuple[int, str]], meta: dict | None = None) -> None:
        """Concatenate the chunks ``keys`` into the run's tables (in their order), with the
        chunks' provenance updated by ``meta`` (the sweep as run now: title, report...),
        a chunk at a time."""
        first = provenance(pq.read_schema(self._path(*keys[0], "variants")))
        run_meta = {**first, **(meta or {})}
        text = json.dumps({"chunks": [[int(i), h] for i, h in keys]})
        write_atomic(self.chunks / ASSEMBLED, lambda tmp: tmp.write_text(text))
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
    md[META_KEY] = json.dumps(jsonable(meta)).encode()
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

    write_atomic(out, write)


def variants_file(out) -> Path:
    """The assembled variants table of run folder ``out``, written last: its presence marks
    a finished run."""
    path = Path(out) / "variants.parquet"
    if not path.exists():
        raise FileNotFoundError(f"{out}: no variants.parquet (not a finished run folder)")
    return path


def run_rows(out) -> int:
    """Variants in the assembled table of a finished run folder (from the file's footer)."""
    return pq.ParquetFile(variants_file(out)).metadata.num_rows


def load_variants(out, columns) -> Tables:
    """The variants table of a finished run folder, its ``columns`` and swept axes only
    (those it has), with empty Poincare, peak and history tables and
    ``meta["variants_only"]`` set: what the report of a run too large to hold reads
    (``ensemble.study.contents.report_tables``)."""
    f = pq.ParquetFile(variants_file(out))
    meta = provenance(f.schema_arrow)
    wanted = dict.fromkeys([*columns, *(meta.get("axes") or {})])
    cols = [c for c in wanted if c in f.schema_arrow.names]
    empty = {name: pd.DataFrame() for name in TABLE_NAMES if name != "variants"}
    return Tables(variants=f.read(columns=cols).to_pandas(), **empty,
                  meta={**meta, "variants_only": True})


def load_run(out) -> Tables:
    """The assembled tables of a finished run folder."""
    out = variants_file(out).parent
    parts, meta = {}, {}
    for name in TABLES:
        parts[name], meta = read_parquet(out / f"{name}.parquet")
    return Tables(**parts, meta=meta)


def check_run(out) -> tuple[list[str], list[str]]:
    """Check run folder ``out`` without running anything: every chunk against its manifest
    (``RunDir.verify``), and the assembled tables against the chunks' row counts. Returns
    (what was found whole, what is wrong)."""
    run = RunDir(out)
    if not run.chunks.is_dir():
        raise RunDirError(f"{out}: no chunks folder (not a run folder)")
    found = sorted({(int(m.group(1)), m.group(2)) for p in run.chunks.iterdir()
                    if (m := CHUNK_FILE.fullmatch(p.name))})
    index = run.chunks / ASSEMBLED
    keys = ([tuple(k) for k in json.loads(index.read_text())["chunks"]] if index.exists()
            else found)  # an unfinished run: every chunk there is
    ok, bad = [], []
    stale = sorted(set(found) - set(keys))
    if stale:
        ok.append(f"{len(stale)} chunk(s) of an earlier sweep, not part of the tables "
                  f"(first: c{stale[0][0]:05d}-{stale[0][1]})")
    if lock_held(run.out):
        ok.append("a run holds the folder now (.run.lock): what it writes may be partial")
    rows = dict.fromkeys(TABLES, 0)
    for i, h in keys:
        problems = run.verify(i, h)
        if problems:
            bad.append(f"chunk {i} (c{i:05d}-{h}): {'; '.join(problems)}")
        for name in TABLES:
            rows[name] += _rows(run._path(i, h, name)) or 0
    ok.append(f"{len(keys) - len(bad)} of {len(keys)} chunks whole")
    for name in TABLES:
        path = run.out / f"{name}.parquet"
        n = _rows(path) if path.exists() else None
        if not path.exists():
            bad.append(f"{name}.parquet missing (the run has not finished: run it again)")
        elif n is None:
            bad.append(f"{name}.parquet unreadable")
        elif not bad and n != rows[name]:
            bad.append(f"{name}.parquet: {n} rows, its chunks {rows[name]}")
        else:
            ok.append(f"{name}.parquet: {n} rows")
    return ok, bad
