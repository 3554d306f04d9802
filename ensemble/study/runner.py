"""Run a sweep in chunks, on worker processes or a Dask cluster, into a run folder.

The sweep's rows are made a chunk at a time (``ensemble.study.grid``, ``ensemble.study.chunks``),
after a probe of every case and each axis's extremes has passed the checks and the plan
(``ensemble.study.plan``) has said what the run will cost; the chunks run on this process,
worker processes or a Dask cluster (``ensemble.study.workers``), each written as its last
task is back (``ensemble.study.store``), and the tables are assembled a chunk at a time at
the end, with the run's summary (``ensemble.study.summary``). A finished chunk is never run
twice. A refined sweep (``[refine]``) runs in waves (``ensemble.study.refine``).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from ..model.rotor_file import load_rotor
from .chunks import Chunks
from .export import write_parquet
from .grid import TableGrid
from .plan import IN_MEMORY_VARIANTS, PLAN_SAMPLE, PLAN_SCALED, plan, variant_work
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
from .store import RunDir, RunLock, load_run, run_rows
from .summary import summary, variant_batches
from .sweep import Sweep
from .tables import Tables
from .workers import Workers, pool_scope, register_engine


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
    with pool_scope(), Workers(*how) as pool:
        _, log = refine(lattice, evaluate)
    meta = {**sweep.meta(), "refine": lattice_meta(lattice, log)}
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
    run.assemble(chunks.keys, meta=sweep.meta())
    ran = np.asarray(chunks.ran, dtype=np.int64)  # chunk i: ids i x chunk_size ...
    return _tables_and_summary(
        sweep, run, sweep.meta(), settings, t0, (len(ran), chunks.n),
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



def _with_sweep(tab: Tables, sweep: Sweep) -> Tables:
    tab.meta.update(sweep.meta())
    return tab

