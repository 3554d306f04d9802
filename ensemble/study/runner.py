"""Run a sweep in chunks, in this process or on a Dask cluster, into a run folder.

In-process (the default) one :class:`~ensemble.engine.driver.Ensemble` steps each chunk with all
cores. With ``dask`` (a scheduler address, or ``"local:N"`` for a local cluster of N worker
processes) each pending chunk is a task; a worker process builds its own engine once (one
Taichi runtime per process, CPU threads = cores / workers on a local cluster) and sends the
chunk's tables back, and this process writes them, so workers need no shared disk. Either
way the files are the same and a finished chunk is never run twice.
"""

from __future__ import annotations

import dataclasses
import multiprocessing
import os
import time
import tomllib
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures import as_completed as as_completed_futures
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from ..engine.integration import IntegrationSettings
from ..engine.verify import COPIES, not_robust
from ..model.modal import modes
from ..model.rotor_file import load_rotor, parse_rotor
from .plan import plan, variant_work
from .store import RunDir, chunk_hash
from .sweep import Sweep
from .tables import Tables, analyse

_WORKER_ENGINES: dict = {}  # one engine per (rotor, settings) in each worker process
MIN_TASK = 2  # variants: a task costs ~0.3 s beside its integration (batch, labels, transfer)
TASKS_PER_WORKER = 8  # tasks per worker process, so the last ones are small


def natural_frequencies(ens: Ensemble, n: int = 3) -> tuple[float, ...]:
    """fn1..fnn (Hz) of the healthy rotor at rest, one per y/z pair, for peak names."""
    f = modes(ens.model.matrices(), 0.0, damped=False).freq_hz
    return tuple(float(x) for x in f[::2][:n])


def _key(rotor_text: str, settings: dict, threads: int | None) -> tuple:
    return (rotor_text, tuple(sorted(settings.items())), threads)


def _engine(rotor_text: str, settings: dict, threads: int | None) -> Ensemble:
    key = _key(rotor_text, settings, threads)
    if key not in _WORKER_ENGINES:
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
    writing and resuming): ``chunk`` its position in the pending list, ``part`` of
    ``parts``, its rows and their planned variant-steps."""

    chunk: int
    part: int
    parts: int
    rows: pd.DataFrame
    cost: float


def split_tasks(pending: list, work: pd.Series, workers: int) -> list[Task]:
    """The pending chunks cut into tasks of about max(MIN_TASK, n / (TASKS_PER_WORKER x
    workers)) variants (a chunk into the nearest whole number of equal parts), costliest
    first: a worker that finishes early takes the next, so the last tasks are small and no
    core waits long for the slowest."""
    total = sum(len(rows) for *_, rows in pending)
    size = max(MIN_TASK, -(-total // (TASKS_PER_WORKER * workers)))
    tasks = []
    for c, (_, _, rows) in enumerate(pending):
        n = max(1, round(len(rows) / size))  # parts of about the task size
        cuts = np.linspace(0, len(rows), n + 1).round().astype(int)
        for p in range(n):
            part = rows.iloc[cuts[p]: cuts[p + 1]]
            tasks.append(Task(c, p, n, part, float(work.loc[part.index].sum())))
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


def _run_tasks(tasks, submit, wait, on_part) -> None:
    """Submit every task; hand each finished one to on_part (in completion order)."""
    futures = {submit(t): t for t in tasks}
    for fut in wait(futures):
        on_part(futures[fut], fut.result())


# Many arguments on purpose: the sweep, where it goes and how it runs.
def run_sweep(sweep: Sweep, out, dask: str | None = None, progress: bool = True,  # noqa: PLR0913
              threads: int | None = None, workers: int | None = None) -> tuple[Tables, dict]:
    """Run every pending chunk of ``sweep`` into ``out``; returns the tables and a summary.

    ``workers``: processes on this machine (default: one per core; 1: this process alone,
    with ``threads`` Taichi threads). With several, the chunks are cut into tasks
    (:func:`split_tasks`) that the worker processes take one by one, each with ``threads``
    Taichi threads (default: cores / workers), labelling included; a chunk is written as
    soon as its last task is back. With ``dask`` the tasks go to the cluster's workers
    instead. A single small chunk runs in this process."""
    t0 = time.perf_counter()
    ens = Ensemble(load_rotor(sweep.rotor), sweep.settings, threads=threads)
    table = ens.prepare(sweep.variants)  # every row checked before anything runs
    settings = dataclasses.asdict(sweep.settings)
    rotor_text = ens.model.spec.text
    _WORKER_ENGINES[_key(rotor_text, settings, threads)] = ens
    run = RunDir(out)
    starts = range(0, len(table), sweep.chunk_size)
    keys = []
    for i, s in enumerate(starts):
        rows = table.iloc[s : s + sweep.chunk_size]
        keys.append((i, chunk_hash(rows, settings, rotor_text), rows))
    pending = [(i, h, rows) for i, h, rows in keys if not run.done(i, h)]
    work = pd.Series(variant_work(ens, table), index=table.index)  # planned variant-steps
    cost = plan(ens, table, sweep.chunk_size, len(pending), out,  # refuses what cannot fit
                work.to_numpy())
    run.prepare(sweep.text)
    cores = os.cpu_count() or 1
    n_workers = max(1, min(workers or cores, cores))
    client = cluster = worker_threads = None
    if dask:
        client, cluster, worker_threads = _client(dask)
        n_workers = max(1, sum(client.nthreads().values()))  # the cluster's task slots
    tasks = []
    if dask or n_workers > 1:
        tasks = split_tasks(pending, work, n_workers)
    parallel = bool(dask) or len(tasks) > 1
    if progress:
        how = (f"on the Dask cluster ({n_workers} slots)" if dask else
               f"{n_workers} worker processes" if parallel else "this process")
        print(f"  {cost.describe()}; {len(tasks) or len(pending)} tasks, {how}", flush=True)
    left = float(sum(work.loc[rows.index].sum() for *_, rows in pending))
    bar = Progress(float(work.sum()), float(work.sum()) - left, len(table),
                   len(table) - sum(len(r) for *_, r in pending), progress, sweep.name)
    job = (rotor_text, settings)
    try:
        if parallel:
            _run_parallel(job, run, sweep, pending, tasks, bar, client, worker_threads if dask
                          else (threads or max(1, cores // n_workers)), n_workers, bool(dask))
        else:
            for i, h, rows in pending:
                tick = _ticker(bar, float(work.loc[rows.index].sum()), len(rows))
                tab = run_chunk(rotor_text, settings, rows, threads, progress=tick)
                run.write_chunk(i, h, _with_sweep(tab, sweep))
                tick(1, 1)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
    bar.close()
    tables = run.assemble([(i, h) for i, h, _ in keys], meta=_sweep_meta(sweep))
    att = None
    if sweep.starts > 1:
        from .attractors import write_attractors

        att = write_attractors(out, tables)
    ran = set(np.concatenate([rows.variant_id.to_numpy() for *_, rows in pending] or [[]]))
    out_summary = summary(tables, time.perf_counter() - t0, len(pending), len(keys), ran)
    if att is not None:
        from .attractors import cells

        out_summary["attractors"] = cells(att)
    return tables, out_summary


# Many arguments on purpose: what the run is, where it goes, and who runs it.
def _run_parallel(job, run, sweep, pending, tasks, bar, client, threads,  # noqa: PLR0913
                  n_workers: int, dask: bool) -> None:
    """Run the tasks on worker processes (or the Dask client) and write each chunk when its
    last task is back."""
    rotor_text, settings = job
    parts: dict[int, list] = {}

    def on_part(task: Task, tab: Tables) -> None:
        done = parts.setdefault(task.chunk, [None] * task.parts)
        done[task.part] = tab
        if all(p is not None for p in done):
            i, h, _ = pending[task.chunk]
            run.write_chunk(i, h, _with_sweep(Tables.concat(done), sweep))
            del parts[task.chunk]
        bar.advance(task.cost, len(task.rows))

    if dask:
        from dask.distributed import as_completed

        _run_tasks(tasks, lambda t: client.submit(run_chunk, rotor_text, settings, t.rows,
                                                  threads, pure=False), as_completed, on_part)
        return
    with _one_blas_thread(), ProcessPoolExecutor(
            max_workers=n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        _run_tasks(tasks, lambda t: pool.submit(run_chunk, rotor_text, settings, t.rows,
                                                threads), as_completed_futures, on_part)


def _ticker(bar, work: float, n: int) -> Callable[[int, int], None]:
    """Progress within a chunk of n variants and ``work`` planned variant-steps:
    revolutions done / revolutions in all, of both."""
    done = [0.0]

    def tick(revs: int, total: int) -> None:
        f = revs / total
        bar.advance(work * (f - done[0]), n * (f - done[0]))
        done[0] = f

    return tick


def _sweep_meta(sweep: Sweep) -> dict:
    return dict(sweep=sweep.name, sweep_title=sweep.title, sweep_toml=sweep.text,
                axes={k: list(v) for k, v in sweep.axes.items()}, report=sweep.report,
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

        fmt = "{desc} variants: {percentage:3.0f}% of the work|{bar}| [{elapsed}<{remaining}]"
        self.name, self.variants, self.done = name, variants, float(variants_done)
        self.bar = tqdm(total=max(work, 1.0), initial=work_done, disable=not show,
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


def summary(tables: Tables, wall_s: float, ran: int, chunks: int, ran_ids=()) -> dict:
    """Counts and rates; the steps counted are those of the variants run now (ran_ids)."""
    v = tables.variants
    now = v[v.variant_id.isin(list(ran_ids))]
    steps = float((now.steps_per_rev * (now.transient_revs + now.record_revs)).sum())
    st = tables.meta.get("settings") or {}
    # Every integrated copy counts: the twin doubles, verification adds the half-step copy
    # (twice the steps) and the nudged one (their own settling is not in the table).
    steps *= (2 if st.get("twin") else 1) * (1 + sum(COPIES.values()) if st.get("verify")
                                             else 1)
    counts = v.groupby(["case", "motion"]).size().unstack(fill_value=0)
    out = {"variants": len(v), "chunks_run": ran, "chunks": chunks, "wall_s": wall_s,
           "variant_steps": steps, "variant_steps_per_s": steps / wall_s if ran else np.nan,
           "diverged": int(v.diverged.sum()), "newton_failures": int(v.newton_failures.sum()),
           "motion_counts": counts,
           "settled_late": int((v.transient_revs > v.transient_planned_revs).sum())
           if "transient_planned_revs" in v else 0}
    if "label_robust" in v:
        shaky = v[not_robust(v)]
        out["not_robust"] = shaky[["variant_id", "case", *[a for a in tables.meta.get(
            "axes", {}) if a in v], "robust_note"]]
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
    print("  motion types by case:")
    print("    " + s["motion_counts"].to_string().replace("\n", "\n    "))
    print(f"  tables: {Path(out) / 'variants.parquet'} (+ poincare, peaks, histories)")
