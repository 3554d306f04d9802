"""Run a sweep in chunks, on worker processes or a Dask cluster, into a run folder.

The sweep's rows are made a chunk at a time (``ensemble.study.grid``), in waves of about
``WAVE_VARIANTS`` variants; each wave's chunks are cut into tasks, costliest first
(:func:`split_tasks`), and a few tasks per worker slot are in flight at a time, so this
process holds the tables of the tasks in flight, not of the sweep. By default one worker
process per core takes the tasks (``workers = 1``: this process alone); with ``dask`` (a
scheduler address, or ``"local:N"`` for a local cluster of N worker processes) the
cluster's workers do, each building its own engine once (one Taichi runtime per process)
and sending the tables back, so workers need no shared disk. This process writes a chunk
when its last task is back and assembles the tables a chunk at a time at the end. Either
way the files are the same and a finished chunk is never run twice.
"""

from __future__ import annotations

import dataclasses
import itertools
import multiprocessing
import os
import sys
import threading
import time
import tomllib
import weakref
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from ..engine.integration import IntegrationSettings
from ..engine.verify import COPIES, not_robust
from ..model.modal import modes
from ..model.rotor_file import load_rotor, parse_rotor
from .export import write_parquet
from .grid import TableGrid
from .plan import IN_MEMORY_VARIANTS, PLAN_SAMPLE, PLAN_SCALED, WAVE_VARIANTS, plan, variant_work
from .refine import (
    ATLAS_FILE,
    Lattice,
    RefineError,
    cell_columns,
    finest_grid,
    finest_map,
    lattice_meta,
    refine,
)
from .store import RunDir, RunLock, chunk_hash, load_run, run_rows
from .sweep import Sweep
from .tables import Tables, analyse

_WORKER_ENGINES: dict = {}  # one engine per (rotor, settings) in each worker process
MIN_TASK = 2  # variants: a task costs ~0.3 s beside its integration (batch, labels, transfer)
TASKS_PER_WORKER = 8  # tasks per worker process, so the last ones are small
IN_FLIGHT_PER_SLOT = 4  # tasks submitted ahead per worker slot (the rest wait here)


_NATURAL: weakref.WeakKeyDictionary[Ensemble, dict] = weakref.WeakKeyDictionary()


def natural_frequencies(ens: Ensemble, n: int = 3) -> tuple[float, ...]:
    """fn1..fnn (Hz) of the healthy rotor at rest, one per y/z pair, for peak names: one
    eigen-solve of the full model per engine (about 70 ms here; a worker labels many
    tasks with one engine)."""
    held = _NATURAL.setdefault(ens, {})
    if n not in held:
        f = modes(ens.model.matrices(), 0.0, damped=False).freq_hz
        held[n] = tuple(float(x) for x in f[::2][:n])
    return held[n]


def _key(rotor_text: str, settings: dict, threads: int | None) -> tuple:
    return (rotor_text, tuple(sorted(settings.items())), threads)


def _engine(rotor_text: str, settings: dict, threads: int | None) -> Ensemble:
    key = _key(rotor_text, settings, threads)
    if key not in _WORKER_ENGINES:
        _WORKER_ENGINES.clear()  # a worker kept for the next sweep holds that one's only
        spec = parse_rotor(tomllib.loads(rotor_text), "rotor of the sweep", rotor_text)
        _WORKER_ENGINES[key] = Ensemble(spec, IntegrationSettings(**settings), threads=threads)
    return _WORKER_ENGINES[key]


def run_chunk(rotor_text: str, settings: dict, rows: pd.DataFrame,
              threads: int | None = None, progress: Callable | None = None) -> Tables:
    """Integrate and label one chunk (runs in a Dask worker or in this process). The rotor
    travels as its TOML text, so a worker needs no access to the client's files."""
    ens = _engine(rotor_text, settings, threads)
    res = ens.run(rows, progress=progress)
    return analyse(res, natural_hz=natural_frequencies(ens))


def _client(dask: str):
    from dask.distributed import Client, LocalCluster

    if dask.startswith("local:"):
        n = int(dask.split(":", 1)[1])
        threads = max(1, (os.cpu_count() or 1) // n)
        cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                               dashboard_address=None)
        return Client(cluster), cluster, threads
    return Client(dask), None, None


@dataclass
class Task:
    """A part of a pending chunk, the unit of scheduling (the chunk stays the unit of
    writing and resuming): chunk ``chunk`` with hash ``key``, ``part`` of ``parts``, its
    rows and their planned variant-steps."""

    chunk: int
    key: str
    part: int
    parts: int
    rows: pd.DataFrame
    cost: float


def split_tasks(pending: list, works: list[np.ndarray], workers: int) -> list[Task]:
    """The pending chunks ((index, hash, rows), each with its rows' planned variant-steps
    in ``works``) cut into tasks of about max(MIN_TASK, n / (TASKS_PER_WORKER x workers))
    variants (a chunk into the nearest whole number of equal parts), costliest first: a
    worker that finishes early takes the next, so the last tasks are small and no core
    waits long for the slowest."""
    total = sum(len(rows) for *_, rows in pending)
    size = max(MIN_TASK, -(-total // (TASKS_PER_WORKER * workers)))
    tasks = []
    for (i, h, rows), work in zip(pending, works, strict=True):
        n = max(1, round(len(rows) / size))  # parts of about the task size
        cuts = np.linspace(0, len(rows), n + 1).round().astype(int)
        for p in range(n):
            tasks.append(Task(i, h, p, n, rows.iloc[cuts[p]: cuts[p + 1]],
                              float(np.sum(work[cuts[p]: cuts[p + 1]]))))
    tasks.sort(key=lambda t: -t.cost)
    return tasks


@contextmanager
def _one_blas_thread():
    """Worker processes started inside inherit BLAS on one thread: the cores are theirs."""
    keys = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
    old = {k: os.environ.get(k) for k in keys}
    os.environ.update({k: "1" for k in keys})
    try:
        yield
    finally:
        for k, v in old.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


_SHARED: dict = {}  # while shared_pool() is open: "on" and the pool, by (workers, threads)


@contextmanager
def shared_pool():
    """Sweeps run inside share one pool of worker processes (a command that runs several
    sweeps starts its workers once: about 3 s each, for the imports, Taichi and its kernel);
    the pool ends with the block. Outside it each sweep starts and ends its own."""
    _SHARED["on"] = True
    try:
        yield
    finally:
        _SHARED.pop("on", None)
        pool = _SHARED.pop("pool", None)
        if pool is not None:
            pool[1].shutdown(cancel_futures=True)


def start_method() -> str:
    """How worker processes start: ``"fork"`` (a copy of this process, its imports and the
    rotor's reduction already made: two workers answered their first task about 1.7 s
    sooner here) on Linux while this process has no Taichi runtime and no thread but the
    main one; else ``"spawn"`` (a fresh interpreter). A Taichi runtime does not survive a
    fork (its threads stay behind), nor does a lock another thread holds at that instant."""
    if not sys.platform.startswith("linux") or threading.active_count() > 1:
        return "spawn"
    from kernels.runtime import current_arch  # (imports taichi)

    if current_arch() is not None or _taichi_running():
        return "spawn"
    return "fork"


def _taichi_running() -> bool:
    """A Taichi runtime made in this process other than by ``kernels.runtime``."""
    from taichi.lang import impl

    return impl.get_runtime().prog is not None


def _worker_start(parent: int, forked: bool) -> None:
    """In a worker process: end with the run that started it (``_exit_with_parent``) and,
    if forked, put BLAS on one thread (a spawned worker reads that from the environment,
    ``_one_blas_thread``; a forked one has its parent's BLAS loaded already)."""
    if forked:
        from threadpoolctl import threadpool_limits

        threadpool_limits(limits=1)
    _exit_with_parent(parent)


def process_pool(n_workers: int) -> ProcessPoolExecutor:
    """Worker processes (``start_method``), each ending itself when this process is gone."""
    method = start_method()
    return ProcessPoolExecutor(
        max_workers=n_workers, mp_context=multiprocessing.get_context(method),
        initializer=_worker_start, initargs=(os.getpid(), method == "fork"))


@contextmanager
def _worker_pool(n_workers: int, threads: int):
    """The pool for one sweep: the shared one (``shared_pool``) when open, else its own."""
    if not _SHARED.get("on"):
        pool = process_pool(n_workers)
        try:
            yield pool
        except BaseException:
            pool.shutdown(wait=False, cancel_futures=True)
            raise
        # Every task is back: the workers end on their own (about 0.3 s for two) while
        # this process assembles the run's tables.
        pool.shutdown(wait=False)
        return
    key = (n_workers, threads)
    held = _SHARED.get("pool")
    if held is None or held[0] != key:
        if held is not None:
            held[1].shutdown()
        _SHARED["pool"] = held = (key, process_pool(n_workers))
    try:
        yield held[1]
    except BaseException:  # a broken or interrupted pool is not handed to the next sweep
        _SHARED.pop("pool", None)
        held[1].shutdown(wait=False, cancel_futures=True)
        raise


def _exit_with_parent(parent: int, every_s: float = 1.0) -> None:
    """In a worker process: end it when the run that started it is gone (a killed run
    must not leave its workers behind, idle and holding their memory)."""
    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(every_s)
        os._exit(1)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


def _run_tasks(tasks: Iterable[Task], submit, first_done, limit: int, on_part) -> None:
    """Keep at most ``limit`` tasks submitted, taking the next from ``tasks`` as each one
    ends, and hand each finished one to on_part (in completion order): the client holds
    the tables of the tasks in flight, not of the sweep."""
    running: dict = {}
    it = iter(tasks)

    def fill() -> None:
        while len(running) < limit and (t := next(it, None)) is not None:
            running[submit(t)] = t

    fill()
    while running:
        for fut in first_done(list(running)):
            on_part(running.pop(fut), fut.result())
        fill()


class Chunks:
    """The sweep's chunks, made as they come (``ensemble.study.grid``): prepared rows and
    hash of each, the keys of all seen so far, and the pending ones in waves of about
    ``WAVE_VARIANTS`` variants with their planned work. ``grid``: the rows (default: the
    sweep's), numbered in the run folder from ``offset`` (a refinement's waves follow one
    another there, ``ensemble.study.refine``)."""

    def __init__(self, sweep: Sweep, ens: Ensemble, settings: dict, run: RunDir,  # noqa: PLR0913
                 grid=None, offset: int = 0):
        self.sweep, self.ens, self.settings, self.run = sweep, ens, settings, run
        self.grid = sweep.grid if grid is None else grid
        self.offset = offset
        self.n = -(-len(self.grid) // sweep.chunk_size)
        self.keys: list[tuple[int, str]] = []
        self.ran: list[int] = []  # chunks run now (their index in the run folder)
        self._finished: dict[int, str] = {}  # hashes of the chunks found written
        self._checked = False

    def chunk(self, i: int) -> tuple[str, pd.DataFrame]:
        """Hash and prepared rows of chunk i (its index in the run folder)."""
        size, k = self.sweep.chunk_size, i - self.offset
        rows = self.ens.prepare(self.grid.rows(k * size, (k + 1) * size))
        return chunk_hash(rows, self.settings, self.ens.model.spec.text), rows

    def finished(self) -> list[int]:
        """The chunks already written for this sweep as it is now (their hash matches);
        iterating then skips them without making their rows again. Checked once."""
        if self._checked:
            return sorted(self._finished)
        self._checked = True
        for i in sorted(self.run.finished()):
            if self.offset <= i < self.offset + self.n and self.run.done(
                    i, h := self.chunk(i)[0]):
                self._finished[i] = h
        return sorted(self._finished)

    def done_variants(self) -> int:
        """Variants in the chunks found written."""
        size = self.sweep.chunk_size
        return sum(min(size, len(self.grid) - (i - self.offset) * size)
                   for i in self._finished)

    def __iter__(self) -> Iterator[tuple[int, str, pd.DataFrame]]:
        for i in range(self.offset, self.offset + self.n):
            if i in self._finished:
                self.keys.append((i, self._finished[i]))
                continue
            h, rows = self.chunk(i)
            self.keys.append((i, h))
            if not self.run.done(i, h):
                self.ran.append(i)
                yield i, h, rows

    def waves(self) -> Iterator[tuple[list, list[np.ndarray]]]:
        wave, count = [], 0
        for chunk in self:
            wave.append(chunk)
            count += len(chunk[2])
            if count >= WAVE_VARIANTS:
                yield wave, [variant_work(self.ens, rows) for *_, rows in wave]
                wave, count = [], 0
        if wave:
            yield wave, [variant_work(self.ens, rows) for *_, rows in wave]


# Many arguments on purpose: the sweep, where it goes and how it runs.
def run_sweep(sweep: Sweep, out, dask: str | None = None, progress: bool = True,  # noqa: PLR0913
              threads: int | None = None, workers: int | None = None
) -> tuple[Tables | None, dict]:
    """Run every pending chunk of ``sweep`` into ``out``; returns the tables (None for a
    run of more than ``IN_MEMORY_VARIANTS``: they stay on disk) and a summary.

    The rows are made a chunk at a time (``ensemble.study.grid``), after a probe of every
    case and each axis's extreme values has passed the checks. ``workers``: processes on
    this machine (default: one per core; 1: this process alone, with ``threads`` Taichi
    threads). With several, each wave of chunks is cut into tasks (:func:`split_tasks`)
    that the worker processes take one by one, each with ``threads`` Taichi threads
    (default: cores / workers), labelling included; a chunk is written as soon as its last
    task is back. With ``dask`` the tasks go to the cluster's workers instead, a few per
    worker thread in flight. A single small chunk runs in this process."""
    lock = RunLock(out)  # one run per folder (ensemble.study.store.RunLock)
    try:
        return _run_sweep(sweep, out, dask, progress, threads, workers, lock)
    finally:
        lock.release()


def _run_sweep(sweep: Sweep, out, dask, progress, threads, workers,  # noqa: PLR0913
               lock: RunLock) -> tuple[Tables | None, dict]:
    """``run_sweep``'s work, holding ``lock`` from the moment it reads or makes the
    folder (a plan refused before that leaves no folder behind)."""
    if Path(out).is_dir():
        lock.acquire()
    t0 = time.perf_counter()
    ens = Ensemble(load_rotor(sweep.rotor), sweep.settings, threads=threads)
    grid = sweep.grid
    # Every case and the ends of every axis checked, their transients planned, before
    # anything runs (ensemble.study.grid.VariantGrid.probe).
    variant_work(ens, ens.prepare(grid.probe()))
    settings = dataclasses.asdict(sweep.settings)
    _WORKER_ENGINES[_key(ens.model.spec.text, settings, threads)] = ens
    run = RunDir(out)
    if sweep.refine is not None:
        return _run_refined(sweep, ens, run, lock, t0, (dask, workers, threads), progress)
    chunks = Chunks(sweep, ens, settings, run)
    sample = ens.prepare(grid.take(grid.sample_index(
        PLAN_SAMPLE if len(grid) <= PLAN_SAMPLE else PLAN_SCALED)))
    cost = plan(ens, sample, sweep.chunk_size, chunks.n - len(chunks.finished()), out,
                variants=len(grid))  # refuses what cannot fit
    lock.acquire()
    run.prepare(sweep.text)
    with Workers(dask, workers, threads) as pool:
        pool.run(chunks, run, lambda tab, i: _with_sweep(tab, sweep), progress,
                 cost.describe(), cost.variant_steps)
    return _finish(sweep, run, chunks, settings, t0)


class Workers:
    """Who runs a sweep's tasks: this process, worker processes on this machine (default:
    one per core), or a Dask cluster's workers (``dask``: an address or ``"local:N"``),
    opened for the block."""

    def __init__(self, dask: str | None, workers: int | None, threads: int | None):
        self.dask, self.threads = dask, threads
        self.cores = os.cpu_count() or 1
        self.n = max(1, min(workers or self.cores, self.cores))
        self.client = self.cluster = self.worker_threads = None

    def __enter__(self) -> Workers:
        if self.dask:
            self.client, self.cluster, self.worker_threads = _client(self.dask)
            self.n = max(1, sum(self.client.nthreads().values()))  # the cluster's slots
        return self

    def __exit__(self, *exc) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    # Many arguments on purpose: what runs, where it is written, and what is shown.
    def run(self, chunks: Chunks, run: RunDir, decorate, progress: bool,  # noqa: PLR0913
            plan_line: str, planned_steps: float, name: str | None = None) -> None:
        """Run the pending chunks of ``chunks`` and write each (``decorate(tables,
        index)`` first) as its last task is back; a single small chunk runs here."""
        sweep, ens = chunks.sweep, chunks.ens
        job = (ens.model.spec.text, chunks.settings)
        n_grid, done = len(chunks.grid), chunks.done_variants()
        pending = chunks.n - len(chunks.finished())
        waves = chunks.waves()
        first = next(waves, ([], []))
        tasks = split_tasks(*first, self.n) if (self.dask or self.n > 1) else []
        parallel = bool(self.dask) or len(tasks) > 1 or (self.n > 1 and pending > len(first[0]))
        if progress:
            how = (f"on the Dask cluster ({self.n} slots)" if self.dask else
                   f"{self.n} worker processes" if parallel else "this process")
            print(f"  {plan_line}; {how}", flush=True)
        bar = Progress(planned_steps, planned_steps * done / max(n_grid, 1), n_grid, done,
                       progress, name or sweep.name)
        if parallel:
            more = (t for wave in waves for t in split_tasks(*wave, self.n))
            threads = (self.worker_threads if self.dask
                       else (self.threads or max(1, self.cores // self.n)))
            _run_parallel(job, run, decorate, itertools.chain(tasks, more), bar, self.client,
                          threads, self.n, bool(self.dask))
        else:
            for wave, works in itertools.chain([first], waves):
                for (i, h, rows), work in zip(wave, works, strict=True):
                    tick = _ticker(bar, float(work.sum()), len(rows))
                    tab = run_chunk(*job, rows, self.threads, progress=tick)
                    run.write_chunk(i, h, decorate(tab, i))
                    tick(1, 1)
        bar.close()


def _run_refined(sweep: Sweep, ens: Ensemble, run: RunDir, lock: RunLock,  # noqa: PLR0913
                 t0: float, how: tuple, progress: bool) -> tuple[Tables | None, dict]:
    """A sweep with ``[refine]`` (``ensemble.study.refine``): the coarse grid, then wave
    after wave the nodes where the watched labels change. Each wave's rows are cut into
    chunks numbered on from the last wave's and run as any sweep's, so a stopped
    refinement resumes at its first unfinished wave (the waves before it are derived
    again from their written chunks, which are not run twice)."""
    ref = sweep.refine
    lattice = Lattice(sweep.grid, ref)
    fine = finest_grid(sweep.grid, ref)
    most = min(lattice.n, ref.budget or lattice.n)
    settings = dataclasses.asdict(sweep.settings)
    bound = plan(ens, _plan_sample(ens, fine), sweep.chunk_size, 1, run.out, variants=most)
    lock.acquire()
    run.prepare(sweep.text)
    if progress:
        print(f"  refined on {', '.join(ref.axes)} to {ref.levels} levels: at most "
              f"{most:,} of the {lattice.n:,} finest nodes, planned "
              f"{bound.variant_steps:.3g} variant-steps at most", flush=True)
    keys: list[tuple[int, str]] = []
    ran: list[np.ndarray] = []  # the nodes of the chunks run now
    n_ran = 0
    offset = 0
    wanted = ["variant_id", "motion", "label_robust", *ref.watched]

    def evaluate(nodes: np.ndarray, wave: int) -> pd.DataFrame:
        nonlocal offset, n_ran
        grid = TableGrid(fine.take(nodes))
        chunks = Chunks(sweep, ens, settings, run, grid=grid, offset=offset)
        cost = plan(ens, _plan_sample(ens, grid), sweep.chunk_size,
                    chunks.n - len(chunks.finished()), run.out, variants=len(grid))

        def decorate(tab: Tables, _i: int) -> Tables:
            tab = _with_sweep(tab, sweep)
            cells = cell_columns(lattice, tab.variants["variant_id"].to_numpy(np.int64))
            tab.variants = tab.variants.assign(wave=wave, **cells)
            return tab

        pool.run(chunks, run, decorate, progress, f"wave {wave}: {cost.describe()}",
                 cost.variant_steps, name=f"{sweep.name} wave {wave}")
        keys.extend(chunks.keys)
        size = sweep.chunk_size
        ran.extend(nodes[(i - offset) * size:(i - offset + 1) * size] for i in chunks.ran)
        n_ran += len(chunks.ran)
        offset += chunks.n
        got = pd.concat([run.read_variants(i, h, wanted) for i, h in chunks.keys],
                        ignore_index=True)
        missing = [c for c in ref.watched if c not in got]
        if missing:
            raise RefineError(f"[refine]: {missing[0]!r} is not a column of this sweep's "
                              "variants table (a channel the rotor file does not name?)")
        return got

    # The waves share one pool of worker processes (started once, not once a wave).
    with (nullcontext() if _SHARED.get("on") else shared_pool()), Workers(*how) as pool:
        _, log = refine(lattice, evaluate)
    meta = {**_sweep_meta(sweep), "refine": lattice_meta(lattice, log)}
    run.assemble(keys, meta=meta)
    now = np.concatenate(ran) if ran else np.zeros(0, np.int64)
    tables, out_summary = _tables_and_summary(
        sweep, run, meta, settings, t0, (n_ran, len(keys)),
        lambda v: np.isin(v.variant_id.to_numpy(), now))
    write_parquet(finest_map(tables.variants if tables is not None
                             else pd.read_parquet(run.out / "variants.parquet"), meta["refine"]),
                  run.out / ATLAS_FILE, meta)
    computed = sum(w["variants"] for w in log)
    out_summary["refine"] = {"waves": log, "computed": computed, "finest": lattice.n,
                             "axes": list(ref.axes), "levels": ref.levels}
    return tables, out_summary


def _plan_sample(ens: Ensemble, grid) -> pd.DataFrame:
    """Prepared rows of ``grid`` that stand for it in a plan (all, or a sample)."""
    size = PLAN_SAMPLE if len(grid) <= PLAN_SAMPLE else PLAN_SCALED
    return ens.prepare(grid.take(grid.sample_index(size)))


def _finish(sweep: Sweep, run: RunDir, chunks: Chunks, settings: dict, t0: float
            ) -> tuple[Tables | None, dict]:
    """Assemble the run's tables (a chunk at a time), read them back if the run is small
    enough to hold, the attractor table of a multi-start run, and the summary."""
    run.assemble(chunks.keys, meta=_sweep_meta(sweep))
    ran = np.asarray(chunks.ran, dtype=np.int64)  # chunk i: ids i x chunk_size ...
    return _tables_and_summary(
        sweep, run, _sweep_meta(sweep), settings, t0, (len(ran), chunks.n),
        lambda v: np.isin(v.variant_id.to_numpy() // sweep.chunk_size, ran))


# Many arguments on purpose: the run, its provenance and what was run now.
def _tables_and_summary(sweep: Sweep, run: RunDir, meta: dict, settings: dict,  # noqa: PLR0913
                        t0: float, chunks: tuple[int, int], run_now: Callable
                        ) -> tuple[Tables | None, dict]:
    """The assembled tables (if the run is small enough to hold), the attractor table of a
    multi-start run, and the summary. ``chunks``: (run now, in all); ``run_now(variants)``:
    which rows were run now."""
    out = run.out
    n = run_rows(out)
    held = n <= IN_MEMORY_VARIANTS
    tables = load_run(out) if held else None
    att = None
    if sweep.starts > 1 and held:
        from .attractors import write_attractors

        att = write_attractors(out, tables)
    meta = tables.meta if held else {**meta, "settings": settings}
    frames = [tables.variants] if held else variant_batches(out, list(sweep.axes))
    out_summary = summary(frames, meta, time.perf_counter() - t0, *chunks, run_now)
    out_summary["tables_in_memory"] = held
    if att is not None:
        from .attractors import cells

        out_summary["attractors"] = cells(att)
    return tables, out_summary


# Many arguments on purpose: what the run is, where it goes, and who runs it.
def _run_parallel(job, run, decorate, tasks, bar, client, threads,  # noqa: PLR0913
                  n_workers: int, dask: bool) -> None:
    """Run the tasks on worker processes (or the Dask client), a few per slot in flight,
    and write each chunk (``decorate(tables, index)`` first) when its last task is back."""
    rotor_text, settings = job
    parts: dict[int, list] = {}

    def on_part(task: Task, tab: Tables) -> None:
        done = parts.setdefault(task.chunk, [None] * task.parts)
        done[task.part] = tab
        if all(p is not None for p in done):
            run.write_chunk(task.chunk, task.key, decorate(Tables.concat(done), task.chunk))
            del parts[task.chunk]
        bar.advance(task.cost, len(task.rows))

    limit = IN_FLIGHT_PER_SLOT * n_workers
    if dask:
        from dask.distributed import wait

        _run_tasks(tasks, lambda t: client.submit(run_chunk, rotor_text, settings, t.rows,
                                                  threads, pure=False),
                   lambda fs: wait(fs, return_when="FIRST_COMPLETED").done, limit, on_part)
        return
    with _one_blas_thread(), _worker_pool(n_workers, threads) as pool:
        _run_tasks(tasks, lambda t: pool.submit(run_chunk, rotor_text, settings, t.rows,
                                                threads),
                   lambda fs: wait_futures(fs, return_when=FIRST_COMPLETED).done, limit,
                   on_part)


def _ticker(bar, work: float, n: int) -> Callable[[int, int], None]:
    """Progress within a chunk of n variants and ``work`` planned variant-steps:
    revolutions done / revolutions in all, of both."""
    done = [0.0]

    def tick(revs: int, total: int) -> None:
        f = max(revs / total, done[0])  # never backwards
        bar.advance(work * (f - done[0]), n * (f - done[0]))
        done[0] = f

    return tick


def _sweep_meta(sweep: Sweep) -> dict:
    return dict(sweep=sweep.name, sweep_title=sweep.title, sweep_toml=sweep.text,
                axes={k: v.describe() for k, v in sweep.axes.items()}, report=sweep.report,
                refine=sweep.refine.to_dict() if sweep.refine else None,
                design=sweep.design.to_dict() if sweep.design else None,
                starts=sweep.starts, continue_axis=sweep.continue_axis)


def _with_sweep(tab: Tables, sweep: Sweep) -> Tables:
    tab.meta.update(_sweep_meta(sweep))
    return tab


class Progress:
    """The progress bar of a run: its length is the planned variant-steps, so that its rate
    and time left hold when tasks differ in cost (they run costliest first); it shows the
    variants done beside."""

    # Many arguments on purpose: totals and what is done already, of work and of variants.
    def __init__(self, work: float, work_done: float, variants: int,  # noqa: PLR0913
                 variants_done: float, show: bool, name: str):
        from tqdm import tqdm

        class Bar(tqdm):
            monitor_interval = 0  # no monitor thread: worker processes may be forked after

        fmt = "{desc} variants: {percentage:3.0f}% of the work|{bar}| [{elapsed}<{remaining}]"
        self.name, self.variants, self.done = name, variants, float(variants_done)
        self.bar = Bar(total=max(work, 1.0), initial=work_done, disable=not show,
                        desc=f"{name}: {self.done:.0f}/{variants}",
                        smoothing=0.1, mininterval=1.0, bar_format=fmt)
        self.advance(0.0, 0.0)

    def advance(self, work: float, variants: float) -> None:
        self.done += variants
        self.bar.set_description_str(f"{self.name}: {self.done:.0f}/{self.variants}",
                                     refresh=False)
        self.bar.update(work)

    def close(self) -> None:
        self.bar.close()


SUMMARY_COLUMNS = ("variant_id", "case", "motion", "steps_per_rev", "transient_revs",
                   "record_revs", "transient_planned_revs", "diverged", "newton_failures",
                   "label_robust", "robust_note")


def variant_batches(out, axes: list[str]) -> Iterator[pd.DataFrame]:
    """The assembled variants table of ``out`` in batches (of pyarrow's default size), the
    columns the summary reads only."""
    import pyarrow.parquet as pq

    f = pq.ParquetFile(Path(out) / "variants.parquet")
    cols = [c for c in (*SUMMARY_COLUMNS, *axes) if c in f.schema_arrow.names]
    for batch in f.iter_batches(columns=cols):
        yield batch.to_pandas()


# Many arguments on purpose: the variants, the run's provenance and what was run now.
def summary(variants: Iterable[pd.DataFrame], meta: dict, wall_s: float,  # noqa: PLR0913
            ran: int, chunks: int, run_now: Callable[[pd.DataFrame], np.ndarray]) -> dict:
    """Counts and rates, from the variants table in one or more parts (a large run's is
    read a row group at a time); the steps counted are those of the rows where
    ``run_now`` is True (the variants run now, not those of finished chunks)."""
    st = meta.get("settings") or {}
    # Every integrated copy counts: the twin doubles, verification adds the half-step copy
    # (twice the steps) and the nudged one (their own settling is not in the table).
    copies = (2 if st.get("twin") else 1) * (1 + sum(COPIES.values()) if st.get("verify")
                                             else 1)
    axes = list(meta.get("axes") or {})
    n = diverged = newton = late = 0
    steps = 0.0
    counts, shaky = [], []
    for v in variants:
        now = v[run_now(v)]
        steps += float((now.steps_per_rev * (now.transient_revs + now.record_revs)).sum())
        n += len(v)
        diverged += int(v.diverged.sum())
        newton += int(v.newton_failures.sum())
        if "transient_planned_revs" in v:
            late += int((v.transient_revs > v.transient_planned_revs).sum())
        counts.append(v.groupby(["case", "motion"]).size())
        if "label_robust" in v:
            shaky.append(v[not_robust(v)][["variant_id", "case",
                                           *[a for a in axes if a in v], "robust_note"]])
    steps *= copies
    counts = pd.concat(counts).groupby(level=[0, 1]).sum().unstack(fill_value=0)
    out = {"variants": n, "chunks_run": ran, "chunks": chunks, "wall_s": wall_s,
           "variant_steps": steps, "variant_steps_per_s": steps / wall_s if ran else np.nan,
           "diverged": diverged, "newton_failures": newton, "motion_counts": counts,
           "settled_late": late}
    if shaky:
        out["not_robust"] = pd.concat(shaky, ignore_index=True)
    return out


def print_summary(s: dict, out: Path) -> None:
    print(f"\n{s['variants']} variants in {s['chunks']} chunks ({s['chunks_run']} run now, "
          f"{s['chunks'] - s['chunks_run']} already done) in {s['wall_s']:.1f} s")
    if s["chunks_run"]:
        print(f"  {s['variant_steps']:.3g} variant-steps (twins and verification copies "
              f"counted), {s['variant_steps_per_s']:.3g} per second (integration, labelling "
              f"and writing)")
    print(f"  diverged: {s['diverged']}, steps with Newton not converged: {s['newton_failures']}")
    if s.get("settled_late"):
        print(f"  needed a longer transient or record to settle: {s['settled_late']}")
    if "not_robust" in s:
        n = len(s["not_robust"])
        print(f"  labels robust (same at half the step and from a nudged start): "
              f"{s['variants'] - n} of {s['variants']}")
        if n:
            print("    not robust: " + s["not_robust"].to_string(index=False).replace(
                "\n", "\n    "))
    if "attractors" in s:
        c = s["attractors"]
        print(f"  cells with more than one attractor: {int(c.multistable.sum())} of {len(c)} "
              f"(attractors.parquet)")
        if c.multistable.any():
            print("    " + c[c.multistable].drop(columns=["multistable"]).to_string(
                index=False).replace("\n", "\n    "))
    if "refine" in s:
        r = s["refine"]
        print(f"  refined on {', '.join(r['axes'])}: {r['computed']:,} of the {r['finest']:,} "
              f"finest nodes computed ({100 * r['computed'] / r['finest']:.1f} %) in "
              f"{sum(1 for w in r['waves'] if w['variants'])} waves: "
              + ", ".join(f"{w['variants']:,}" for w in r["waves"] if w["variants"]))
        left = r["waves"][-1].get("budget_left_out", 0)
        if left:
            print(f"    the budget left {left} differing cells unsplit: the map is coarser there")
        print("    a region smaller than the coarse spacing that touches no computed node "
              "can be missed (ensemble.study.refine)")
    print("  motion types by case:")
    print("    " + s["motion_counts"].to_string().replace("\n", "\n    "))
    print(f"  tables: {Path(out) / 'variants.parquet'} (+ poincare, peaks, histories"
          f"{'; the finest-level map: ' + ATLAS_FILE if 'refine' in s else ''})")
