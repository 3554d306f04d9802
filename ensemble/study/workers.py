"""Who runs a sweep's chunks: this process, worker processes on this machine, or a Dask
cluster's workers.

A wave of chunks is cut into tasks, costliest first (:func:`split_tasks`), and a few tasks
per worker slot are in flight at a time, so the client holds the tables of the tasks in
flight, not of the sweep. Worker processes (one per core by default) are started once per
command inside :func:`shared_pool`, forked where that is safe (:func:`start_method`); a Dask
worker builds its own engine once (one Taichi runtime per process) and sends the tables
back, so workers need no shared disk. :class:`Workers` writes a chunk when its last task is
back.
"""

from __future__ import annotations

import itertools
import multiprocessing
import os
import sys
import threading
import time
import tomllib
import weakref
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor
from concurrent.futures import wait as wait_futures
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from ..engine.integration import IntegrationSettings
from ..engine.verify import COPIES, RUNS
from ..model.modal import modes
from ..model.rotor_file import parse_rotor
from .chunks import Chunks
from .pace import (
    WorkMemo,
    cluster_id,
    describe_estimate,
    dgemm_gflops,
    estimate_wall,
    host_id,
    load_cluster_pace,
    load_pace,
)
from .store import RunDir
from .tables import Tables, analyse, analyse_main, copy_labels, with_verification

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


def register_engine(ens: Ensemble, settings: dict, threads: int | None) -> None:
    """Hand this process's engine to the tasks it runs itself (no second set-up)."""
    _WORKER_ENGINES[_key(ens.model.spec.text, settings, threads)] = ens


def _engine(rotor_text: str, settings: dict, threads: int | None) -> Ensemble:
    key = _key(rotor_text, settings, threads)
    if key not in _WORKER_ENGINES:
        _WORKER_ENGINES.clear()  # a worker kept for the next sweep holds that one's only
        spec = parse_rotor(tomllib.loads(rotor_text), "rotor of the sweep", rotor_text)
        _WORKER_ENGINES[key] = Ensemble(spec, IntegrationSettings(**settings), threads=threads)
    return _WORKER_ENGINES[key]


# Many arguments on purpose: the job, its rows, and how they run.
def run_chunk(rotor_text: str, settings: dict, rows: pd.DataFrame,  # noqa: PLR0913
              threads: int | None = None, progress: Callable | None = None,
              copy: str | None = None):
    """Integrate and label one chunk (runs in a Dask worker or in this process) and return
    its Tables. The rotor travels as its TOML text, so a worker needs no access to the
    client's files. With ``copy`` (one of ``ensemble.engine.verify.RUNS``, verification
    on) only that run of each variant: the main one gives (its Tables without the
    verification columns, its CopyLabels), a copy its CopyLabels
    (``ensemble.study.tables.with_verification`` joins them)."""
    return _integrate(_engine(rotor_text, settings, threads), rows, progress, copy)[0]


# Many arguments on purpose: the job, its rows, and how they run.
def run_task(rotor_text: str, settings: dict, rows: pd.DataFrame,  # noqa: PLR0913
             threads: int | None = None, copy: str | None = None):
    """``run_chunk`` as a worker runs a task, with what it cost: (its result, the
    variant-steps each row integrated, seconds busy, the worker's process id), the
    engine's set-up in a fresh
    worker not counted (it is the run's overhead, ``ensemble.study.pace``)."""
    ens = _engine(rotor_text, settings, threads)
    t = time.perf_counter()
    out, work = _integrate(ens, rows, None, copy)
    return out, work, time.perf_counter() - t, os.getpid()


def integrated_work(res) -> np.ndarray:
    """Variant-steps each row of ``res`` integrated: steps per revolution x every
    revolution up to its record's end, its twin's and its verification copies' counted."""
    twin = 2 if res.meta["settings"].get("twin") else 1
    work = np.zeros(len(res.table))
    for r in (res, *res.copies.values()):
        t = r.table
        work += (t.steps_per_rev * (t.transient_revs + t.record_revs)).to_numpy(float) * twin
    return work


def _integrate(ens: Ensemble, rows: pd.DataFrame, progress, copy):
    res = ens.run(rows, progress=progress, copy=copy)
    work = integrated_work(res)
    if copy is None or not ens.settings.verify:
        return analyse(res, natural_hz=natural_frequencies(ens)), work
    if copy == "main":
        return analyse_main(res, natural_hz=natural_frequencies(ens)), work
    return copy_labels(res), work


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
    rows and their planned variant-steps; ``copy``: which run of its variants
    (``ensemble.engine.verify.RUNS``) where verification's runs go apart, else None."""

    chunk: int
    key: str
    part: int
    parts: int
    rows: pd.DataFrame
    cost: float
    copy: str | None = None
    first: int = 0  # the position of its first row in the chunk
    size: int = 0  # the rows of its chunk

    def place(self) -> slice:
        """Its rows' positions in the chunk."""
        return slice(self.first, self.first + len(self.rows))


def split_tasks(pending: list, works: list[np.ndarray], workers: int,
                verify: bool = False) -> list[Task]:
    """The pending chunks ((index, hash, rows), each with its rows' planned variant-steps
    in ``works``) cut into tasks of about max(MIN_TASK, n / (TASKS_PER_WORKER x workers))
    variants (a chunk into the nearest whole number of equal parts), costliest first: a
    worker that finishes early takes the next, so the last tasks are small and no core
    waits long for the slowest. With ``verify`` each part is a task per run of
    ``ensemble.engine.verify.RUNS`` (the main run and each copy, its share of the work by
    its step factor): a variant's copies are independent runs, and the longest variant of
    a study no longer holds one worker for all of its copies while the others idle."""
    total = sum(len(rows) for *_, rows in pending)
    size = max(MIN_TASK, -(-total // (TASKS_PER_WORKER * workers)))
    factors = {"main": 1, **COPIES} if verify else {None: 1}
    tasks = []
    for (i, h, rows), work in zip(pending, works, strict=True):
        n = max(1, round(len(rows) / size))  # parts of about the task size
        cuts = np.linspace(0, len(rows), n + 1).round().astype(int)
        for p in range(n):
            cost = float(np.sum(work[cuts[p]: cuts[p + 1]]))
            for copy, f in factors.items():
                tasks.append(Task(i, h, p, n, rows.iloc[cuts[p]: cuts[p + 1]],
                                  cost * f / sum(factors.values()), copy, int(cuts[p]),
                                  len(rows)))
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


def pool_scope():
    """``shared_pool()`` unless one is open already: the sweeps or waves run inside start
    their worker processes once."""
    return nullcontext() if _SHARED.get("on") else shared_pool()


def start_method() -> str:
    """How worker processes start: ``"fork"`` (a copy of this process, its imports and the
    rotor's reduction already made, so its first task is answered sooner) on Linux while
    this process has no Taichi runtime and no thread but the main one; else ``"spawn"`` (a
    fresh interpreter). A Taichi runtime does not survive a fork (its threads stay behind),
    nor does a lock another thread holds at that instant."""
    if not sys.platform.startswith("linux") or threading.active_count() > 1:
        return "spawn"
    from ensemble.kernels.runtime import current_arch  # (imports taichi)

    if current_arch() is not None or _taichi_running():
        return "spawn"
    return "fork"


def _taichi_running() -> bool:
    """A Taichi runtime made in this process other than by ``ensemble.kernels.runtime``."""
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


def _pool_running(n_workers: int, threads: int) -> bool:
    """Whether the shared pool holds worker processes of this shape already."""
    held = _SHARED.get("pool")
    return held is not None and held[0] == (n_workers, threads)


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



class Workers:
    """Who runs a sweep's tasks: this process, worker processes on this machine (default:
    one per core), or a Dask cluster's workers (``dask``: an address or ``"local:N"``),
    opened for the block."""

    def __init__(self, dask: str | None, workers: int | None, threads: int | None):
        self.dask, self.threads = dask, threads
        self.cores = os.cpu_count() or 1
        self.n = max(1, min(workers or self.cores, self.cores))
        self.client = self.cluster = self.worker_threads = self.cluster_key = None
        self.slots: dict = {}
        self.worker_dgemm: dict = {}

    def __enter__(self) -> Workers:
        if self.dask:
            self.client, self.cluster, self.worker_threads = _client(self.dask)
            self.slots = self.client.nthreads()  # each worker's threads, by address
            self.n = max(1, sum(self.slots.values()))  # the cluster's slots
            # Who the workers are and how fast each one's core is now: the pace the
            # plan takes (ensemble.study.pace.load_cluster_pace).
            self.cluster_key = cluster_id(self.client.run(host_id), self.slots)
            self.worker_dgemm = self.client.run(dgemm_gflops)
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
        verify = bool(chunks.settings.get("verify"))
        tasks = split_tasks(*first, self.n, verify) if (self.dask or self.n > 1) else []
        parallel = bool(self.dask) or len(tasks) > 1 or (self.n > 1 and pending > len(first[0]))
        threads = (self.worker_threads if self.dask
                   else (self.threads or max(1, self.cores // self.n)) if parallel
                   else self.threads or self.cores)
        memo = WorkMemo()
        warm = parallel and not self.dask and _pool_running(self.n, threads)
        self.estimate_s = self._estimate(chunks, first, tasks if parallel else None,
                                         planned_steps, memo, threads, warm)
        if progress:
            how = (f"on the Dask cluster ({self.n} slots)" if self.dask else
                   f"{self.n} worker processes" if parallel else "this process")
            print(f"  {plan_line}; {how}", flush=True)
            where = "on the Dask cluster" if self.dask else "on this host"
            print(f"  {describe_estimate(*self.estimate_s)} {where}, from "
                  f"{self.pace.source}", flush=True)
        bar = Progress(planned_steps, planned_steps * done / max(n_grid, 1), n_grid, done,
                       progress, name or sweep.name)
        if parallel:
            more = (t for wave in waves for t in split_tasks(*wave, self.n, verify))
            self.measured = _run_parallel(job, run, decorate, itertools.chain(tasks, more),
                                          bar, self.client, threads, self.n, bool(self.dask),
                                          memo)
            self.measured.update(threads=threads or 1, warm=warm)
        else:
            for wave, works in itertools.chain([first], waves):
                for (i, h, rows), work in zip(wave, works, strict=True):
                    tick = _ticker(bar, float(work.sum()), len(rows))
                    tab = run_chunk(*job, rows, self.threads, progress=tick)
                    run.write_chunk(i, h, decorate(tab, i))
                    tick(1, 1)
        bar.close()
        memo.save()

    # Many arguments on purpose: the first wave, its tasks, and what the pace is read from.
    def _estimate(self, chunks: Chunks, first, tasks, planned_steps: float,  # noqa: PLR0913
                  memo: WorkMemo, threads: int, warm: bool) -> tuple[float, float]:
        """Seconds the run will take, at least and at most (``ensemble.study.pace``): the
        first wave's tasks (or chunks, run here one after another), each costed by what
        its rows needed last time on this host, or else at least as if every transient
        that can end early did at its first probe and at most by the plan; scaled to
        every wave by their plan."""
        # (a Dask worker's threads: its own choice)
        self.pace = (load_cluster_pace(self.cluster_key, self.worker_dgemm, self.slots,
                                       threads, chunks.sweep.name) if self.dask
                     else load_pace(threads or 1, chunks.sweep.name))
        wave, works = first
        least = [chunks.least[h] for _, h, _ in wave]
        if tasks is None:
            jobs = [(h, slice(0, len(rows)), None, float(w.sum()), float(e.sum()))
                    for (_, h, rows), w, e in zip(wave, works, least, strict=True)]
            workers = 1
        else:
            index = {h: i for i, (_, h, _) in enumerate(wave)}
            jobs = []
            for t in tasks:
                e = least[index[t.key]][t.place()].sum()
                share = t.cost / max(float(works[index[t.key]][t.place()].sum()), 1e-300)
                jobs.append((t.key, t.place(), t.copy, t.cost, float(e) * share))
            workers = self.n
        low, high = [], []
        for key, rows, copy, most, fewest in jobs:
            known = memo.cost(key, rows, copy)
            low.append(fewest if known is None else known)
            high.append(most if known is None else known)
        first_plan = float(sum(float(w.sum()) for w in works))
        scale = max(1.0, planned_steps / first_plan) if first_plan > 0 else 1.0
        return tuple(estimate_wall([c * scale for c in costs], workers, self.pace, warm)
                     for costs in (low, high))


# Many arguments on purpose: what the run is, where it goes, and who runs it.
def _run_parallel(job, run, decorate, tasks, bar, client, threads,  # noqa: PLR0913
                  n_workers: int, dask: bool, memo: WorkMemo) -> dict:
    """Run the tasks on worker processes (or the Dask client), a few per slot in flight,
    and write each chunk (``decorate(tables, index)`` first) when its last task is back.
    Returns what the tasks cost: variant-steps integrated, seconds busy in all and of the
    busiest worker (``ensemble.study.pace``); each task's work goes into ``memo``."""
    rotor_text, settings = job
    parts: dict[int, list] = {}
    runs: dict[tuple[int, int], dict] = {}  # a part's runs back so far, where they go apart
    busy: dict[int, float] = {}
    spent = {"work": 0.0}

    def on_part(task: Task, back) -> None:
        tab, work, seconds, pid = back
        busy[pid] = busy.get(pid, 0.0) + seconds
        spent["work"] += float(np.sum(work))
        memo.keep(task.key, task.size, task.place(), task.copy, work)
        share = 1.0
        if task.copy is not None:
            share = 1.0 / len(RUNS)
            got = runs.setdefault((task.chunk, task.part), {})
            got[task.copy] = tab
            tab = None
            if len(got) == len(RUNS):
                main_tables, main = got.pop("main")
                tab = with_verification(main_tables, main, {c: got[c] for c in COPIES})
                del runs[task.chunk, task.part]
        if tab is not None:
            done = parts.setdefault(task.chunk, [None] * task.parts)
            done[task.part] = tab
            if all(p is not None for p in done):
                run.write_chunk(task.chunk, task.key,
                                decorate(Tables.concat(done), task.chunk))
                del parts[task.chunk]
        bar.advance(task.cost, share * len(task.rows))

    limit = IN_FLIGHT_PER_SLOT * n_workers
    if dask:
        from dask.distributed import wait

        _run_tasks(tasks, lambda t: client.submit(run_task, rotor_text, settings, t.rows,
                                                  threads, t.copy, pure=False),
                   lambda fs: wait(fs, return_when="FIRST_COMPLETED").done, limit, on_part)
    else:
        with _one_blas_thread(), _worker_pool(n_workers, threads) as pool:
            _run_tasks(tasks, lambda t: pool.submit(run_task, rotor_text, settings, t.rows,
                                                    threads, t.copy),
                       lambda fs: wait_futures(fs, return_when=FIRST_COMPLETED).done, limit,
                       on_part)
    return {"work": spent["work"], "busy_s": float(sum(busy.values())),
            "busiest_s": max(busy.values(), default=0.0), "dask": dask}


def _ticker(bar, work: float, n: int) -> Callable[[int, int], None]:
    """Progress within a chunk of n variants and ``work`` planned variant-steps:
    revolutions done / revolutions in all, of both."""
    done = [0.0]

    def tick(revs: int, total: int) -> None:
        f = max(revs / total, done[0])  # never backwards
        bar.advance(work * (f - done[0]), n * (f - done[0]))
        done[0] = f

    return tick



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

