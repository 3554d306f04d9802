"""A run folder filled in waves: each wave's rows are decided from the waves before it.

A refined sweep (``ensemble.study.refine``) and a growing Sobol design
(``ensemble.study.sequential``) run their rows wave after wave into one run folder. Each
wave's rows (rows of the sweep's grid, chosen by number) are cut into chunks numbered on
from the last wave's and run as any sweep's chunks (``ensemble.study.chunks``,
``ensemble.study.workers``), so a stopped run resumes at its first unfinished wave: the
waves before it are decided again, from their written chunks, and none is run twice.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from .chunks import Chunks
from .grid import TableGrid
from .plan import PLAN_SAMPLE, PLAN_SCALED, plan
from .store import RunDir
from .sweep import Sweep
from .tables import Tables
from .workers import Workers


def plan_sample(ens: Ensemble, grid) -> pd.DataFrame:
    """Prepared rows of ``grid`` that stand for it in a plan (all, or a sample)."""
    size = PLAN_SAMPLE if len(grid) <= PLAN_SAMPLE else PLAN_SCALED
    return ens.prepare(grid.take(grid.sample_index(size)))


class WaveRun:
    """The waves of one run folder: the chunk keys of every wave in order, and the variants
    run now (not found written)."""

    # Many arguments on purpose: the sweep, its engine, the folder and who runs it.
    def __init__(self, sweep: Sweep, ens: Ensemble, run: RunDir,  # noqa: PLR0913
                 pool: Workers, progress: bool):
        self.sweep, self.ens, self.run, self.pool, self.progress = sweep, ens, run, pool, progress
        self.settings = dataclasses.asdict(sweep.settings)
        self.keys: list[tuple[int, str]] = []
        self._ran: list[np.ndarray] = []
        self.chunks_run = 0
        self.offset = 0

    def wave(self, rows: pd.DataFrame, wave: int, decorate: Callable | None = None
             ) -> list[tuple[int, str]]:
        """Run ``rows`` (the grid's rows, with their ``variant_id``) as wave ``wave``; each
        chunk's tables get the sweep's provenance, ``wave`` and ``decorate(tables)`` before
        they are written. Returns the wave's chunk keys."""
        sweep, ens = self.sweep, self.ens
        grid = TableGrid(rows)
        chunks = Chunks(sweep, ens, self.settings, self.run, grid=grid, offset=self.offset)
        cost = plan(ens, plan_sample(ens, grid), sweep.chunk_size,
                    chunks.n - len(chunks.finished()), self.run.out, variants=len(grid))

        def written(tab: Tables, _i: int) -> Tables:
            tab.meta.update(sweep.meta())
            tab.variants = tab.variants.assign(wave=wave)
            return decorate(tab) if decorate is not None else tab

        self.pool.run(chunks, self.run, written, self.progress,
                      f"wave {wave}: {cost.describe()}", cost.variant_steps,
                      name=f"{sweep.name} wave {wave}")
        ids = rows["variant_id"].to_numpy(np.int64)
        size = sweep.chunk_size
        self._ran += [ids[(i - self.offset) * size:(i - self.offset + 1) * size]
                      for i in chunks.ran]
        self.chunks_run += len(chunks.ran)
        self.offset += chunks.n
        self.keys += chunks.keys
        return chunks.keys

    def read(self, keys: list[tuple[int, str]], columns: list[str] | None = None
             ) -> pd.DataFrame:
        """The variants of the chunks ``keys`` (their ``columns``; default all)."""
        return pd.concat([self.run.read_variants(i, h, columns) for i, h in keys],
                         ignore_index=True)

    def run_now(self, variants: pd.DataFrame) -> np.ndarray:
        """Which rows of ``variants`` were run now."""
        now = np.concatenate(self._ran) if self._ran else np.zeros(0, np.int64)
        return np.isin(variants["variant_id"].to_numpy(), now)
