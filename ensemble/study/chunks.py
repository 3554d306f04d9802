"""A sweep's chunks: the unit of writing and resuming (``ensemble.study.store``), made a
chunk at a time from the sweep's rows (``ensemble.study.grid``) and skipped when they are
found written whole."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np
import pandas as pd

from ..engine.driver import Ensemble
from .plan import WAVE_VARIANTS, work_bounds
from .store import RunDir, chunk_hash
from .sweep import Sweep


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
        self.least: dict[str, np.ndarray] = {}  # (waves)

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
        """The pending chunks in waves, each with its rows' planned variant-steps; the least
        each row can take (``ensemble.study.plan.work_bounds``) is kept in ``least`` by
        chunk hash, for the estimate."""
        wave, count = [], 0
        for chunk in self:
            wave.append(chunk)
            count += len(chunk[2])
            if count >= WAVE_VARIANTS:
                yield wave, self._works(wave)
                wave, count = [], 0
        if wave:
            yield wave, self._works(wave)

    def _works(self, wave: list) -> list[np.ndarray]:
        works = []
        for _, h, rows in wave:
            planned, self.least[h] = work_bounds(self.ens, rows)
            works.append(planned)
        return works

