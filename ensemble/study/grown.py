"""A growing Sobol design run (``[design] target_halfwidth``, ``ensemble.study.sequential``):
the design's base sample N, then 2N, 4N ... each wave running the next block of design rows
of every copy (``ensemble.study.waves``), until the leading indices meet the target or N
reaches ``max_n``; the indices against N are written to ``sensitivity_convergence.parquet``."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..analysis.design import DesignError
from ..analysis.sensitivity import output_names, sensitivity_table
from ..engine.driver import Ensemble
from ..model.channels import Channels
from .export import write_parquet
from .plan import plan
from .sequential import CONVERGENCE_FILE, grow
from .store import RunDir, RunLock
from .summary import finish_run
from .sweep import Sweep
from .tables import Tables
from .waves import WaveRun, plan_sample
from .workers import Workers, pool_scope


def wave_ids(sweep: Sweep, lo: int, hi: int) -> np.ndarray:
    """The variant ids of design rows [lo, hi) of every copy of the design (case x axis
    values): the grid numbers a design row fastest (``ensemble.study.grid``)."""
    g = sweep.grid
    copies = np.arange(len(g.cases) * g.combos, dtype=np.int64)
    return (copies[:, None] * g.design_n + np.arange(lo, hi, dtype=np.int64)[None, :]).ravel()


# Many arguments on purpose: the sweep, its engine, the folder and who runs it.
def run_grown(sweep: Sweep, ens: Ensemble, run: RunDir, lock: RunLock,  # noqa: PLR0913
              t0: float, how: tuple, progress: bool) -> tuple[Tables | None, dict]:
    """Run a growing design into ``run`` (``how``: dask, workers, threads); returns the
    tables (as ``run_sweep``, with the design of the last wave in their provenance) and
    the summary, with the waves under ``"sequential"``."""
    design = sweep.design
    names = output_names(Channels.of_spec(ens.model.spec))
    unknown = sorted(set(design.outputs or ()) - set(names))
    if unknown:
        raise DesignError(f"[design].outputs: {unknown[0]!r} is not an output of this run; "
                          f"allowed {', '.join(names)}")
    most = len(sweep.grid)
    bound = plan(ens, plan_sample(ens, sweep.grid), sweep.chunk_size, 1, run.out,
                 variants=most)
    lock.acquire()
    run.prepare(sweep.text)
    if progress:
        print(f"  Sobol design grown from N = {design.n} to at most {design.max_n} until the "
              f"leading indices' 95 % half-widths are at most {design.target_halfwidth:g}: "
              f"at most {most:,} variants, planned {bound.variant_steps:.3g} variant-steps "
              "at most", flush=True)
    axes = list(sweep.axes)
    done = [0]  # design rows run so far (of every copy)
    keys: list = []

    def table_of(variants: pd.DataFrame, at) -> pd.DataFrame:
        return sensitivity_table(variants, at, axes=axes)

    def report(record: dict) -> None:
        if progress:
            met = [s for s in record["status"] if s["met"]]
            print(f"  N = {record['n_base']}: {len(met)} of {len(record['status'])} watched "
                  "(copy, output) pairs meet the target", flush=True)

    with pool_scope(), Workers(*how) as pool:
        waves = WaveRun(sweep, ens, run, pool, progress)

        def evaluate(wave: int, rows: int) -> pd.DataFrame:
            keys.extend(waves.wave(sweep.grid.take(wave_ids(sweep, done[0], rows)), wave))
            done[0] = rows
            return waves.read(keys)

        _, convergence, log = grow(design, evaluate, table_of, on_wave=report)
    final = design.at(log[-1]["n_base"])
    meta = {**sweep.meta(), "design": final.to_dict(), "sequential": log}
    tables, out_summary = finish_run(sweep, run, waves.keys, meta, t0, waves.chunks_run,
                                     waves.run_now)
    write_parquet(convergence, run.out / CONVERGENCE_FILE, {**meta, "table": "convergence"})
    out_summary["sequential"] = log
    return tables, out_summary
