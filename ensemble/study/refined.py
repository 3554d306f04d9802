"""A refined sweep run (``[refine]``, ``ensemble.study.refine``): the coarse grid, then wave
after wave the nodes where the watched labels change (``ensemble.study.waves``), and the
finest-level map (``atlas.parquet``) at the end."""

from __future__ import annotations

import pandas as pd

from ..engine.driver import Ensemble
from .export import write_parquet
from .plan import plan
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
from .store import RunDir, RunLock
from .summary import finish_run
from .sweep import Sweep
from .tables import Tables
from .waves import WaveRun, plan_sample
from .workers import Workers, pool_scope


# Many arguments on purpose: the sweep, its engine, the folder and who runs it.
def run_refined(sweep: Sweep, ens: Ensemble, run: RunDir, lock: RunLock,  # noqa: PLR0913
                t0: float, how: tuple, progress: bool) -> tuple[Tables | None, dict]:
    """Run a refined sweep into ``run`` (``how``: dask, workers, threads); returns the
    tables (as ``run_sweep``) and the summary, with the waves under ``"refine"``."""
    ref = sweep.refine
    lattice = Lattice(sweep.grid, ref)
    fine = finest_grid(sweep.grid, ref)
    most = min(lattice.n, ref.budget or lattice.n)
    bound = plan(ens, plan_sample(ens, fine), sweep.chunk_size, 1, run.out, variants=most)
    lock.acquire()
    run.prepare(sweep.text)
    if progress:
        levels = f"{ref.levels} level{'s' * (ref.levels > 1)}"
        print(f"  refined on {', '.join(ref.axes)} to {levels}: at most "
              f"{most:,} of the {lattice.n:,} finest nodes, planned "
              f"{bound.variant_steps:.3g} variant-steps at most", flush=True)
    wanted = ["variant_id", "motion", "label_robust", *ref.watched]

    def cells(tab: Tables) -> Tables:
        nodes = tab.variants["variant_id"].to_numpy()
        tab.variants = tab.variants.assign(**cell_columns(lattice, nodes))
        return tab

    # The waves share one pool of worker processes (started once, not once a wave).
    with pool_scope(), Workers(*how) as pool:
        waves = WaveRun(sweep, ens, run, pool, progress)

        def evaluate(nodes, wave: int) -> pd.DataFrame:
            got = waves.read(waves.wave(fine.take(nodes), wave, cells), wanted)
            missing = [c for c in ref.watched if c not in got]
            if missing:
                raise RefineError(f"[refine]: {missing[0]!r} is not a column of this sweep's "
                                  "variants table (a channel the rotor file does not name?)")
            return got

        _, log = refine(lattice, evaluate)
    meta = {**sweep.meta(), "refine": lattice_meta(lattice, log)}
    tables, out_summary = finish_run(sweep, run, waves.keys, meta, t0, waves.chunks_run,
                                     waves.run_now)
    variants = (tables.variants if tables is not None
                else pd.read_parquet(run.out / "variants.parquet"))
    write_parquet(finest_map(variants, meta["refine"]), run.out / ATLAS_FILE, meta)
    out_summary["refine"] = {"waves": log, "computed": sum(w["variants"] for w in log),
                             "finest": lattice.n, "axes": list(ref.axes),
                             "levels": ref.levels}
    return tables, out_summary
