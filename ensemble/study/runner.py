"""Run a sweep in chunks, on worker processes or a Dask cluster, into a run folder.

The sweep's rows are made a chunk at a time (``ensemble.study.grid``, ``ensemble.study.chunks``),
after a probe of every case and each axis's extremes has passed the checks and the plan
(``ensemble.study.plan``) has said what the run will cost; the chunks run on this process,
worker processes or a Dask cluster (``ensemble.study.workers``), each written as its last
task is back (``ensemble.study.store``), and the tables are assembled a chunk at a time at
the end, with the run's summary (``ensemble.study.summary``). A finished chunk is never run
twice. A refined sweep (``[refine]``, ``ensemble.study.refined``) and a growing Sobol
design (``target_halfwidth``, ``ensemble.study.grown``) run in waves.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..engine.driver import Ensemble
from ..model.rotor_file import load_rotor
from .chunks import Chunks
from .grown import run_grown
from .pace import record_pace
from .plan import plan, variant_work
from .refined import run_refined
from .store import RunDir, RunLock
from .summary import finish_run
from .sweep import Sweep
from .tables import Tables
from .waves import plan_sample
from .workers import Workers, register_engine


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
    register_engine(ens, settings, threads)
    run = RunDir(out)
    if sweep.refine is not None:
        return run_refined(sweep, ens, run, lock, t0, (dask, workers, threads), progress)
    if sweep.design is not None and sweep.design.grows:
        return run_grown(sweep, ens, run, lock, t0, (dask, workers, threads), progress)
    chunks = Chunks(sweep, ens, settings, run)
    cost = plan(ens, plan_sample(ens, grid), sweep.chunk_size,  # refuses what cannot fit
                chunks.n - len(chunks.finished()), out, variants=len(grid))
    lock.acquire()
    run.prepare(sweep.text)
    with Workers(dask, workers, threads) as pool:
        pool.run(chunks, run, lambda tab, i: _with_sweep(tab, sweep), progress,
                 cost.describe(), cost.variant_steps)
    tables, summary = _finish(sweep, run, chunks, t0)
    return tables, keep_pace(summary, pool, sweep.name)


def keep_pace(summary: dict, pool: Workers, name: str) -> dict:
    """The run's estimate beside its wall time in the summary, and this run's pace kept
    for the next on this host, or on this Dask cluster (``ensemble.study.pace``)."""
    summary["estimate_s"] = pool.estimate_s
    m = getattr(pool, "measured", None)
    if m:
        record_pace(m["threads"], m["work"], m["busy_s"], summary["wall_s"] - m["busiest_s"],
                    m["warm"], name, pool.pace.dgemm,
                    cluster=pool.cluster_key if m["dask"] else None)
    return summary



def _finish(sweep: Sweep, run: RunDir, chunks: Chunks, t0: float
            ) -> tuple[Tables | None, dict]:
    """Assemble the run's tables (a chunk at a time), read them back if the run is small
    enough to hold, the attractor table of a multi-start run, and the summary."""
    ran = np.asarray(chunks.ran, dtype=np.int64)  # chunk i: ids i x chunk_size ...
    return finish_run(sweep, run, chunks.keys, sweep.meta(), t0, len(ran),
                      lambda v: np.isin(v.variant_id.to_numpy() // sweep.chunk_size, ran))


def _with_sweep(tab: Tables, sweep: Sweep) -> Tables:
    tab.meta.update(sweep.meta())
    return tab

