"""What a sweep will cost, said before it starts, and a run that cannot fit refused.

``plan(ens, table, settings, chunk_size, out)`` counts the variants and chunks, the planned
variant-steps (steps per revolution x (planned transient + record) per variant, twins and
verification copies counted: settling can add up to ``settle_factor`` x the transient), the
wall time at ``REFERENCE_RATE`` and the size of the tables it will write and hold:

- disk: the variant table (~``VARIANT_ROW_BYTES`` a row), the Poincare table (record_revs x
  12 values), the histories of recorded variants (record_revs x samples_per_rev x 10
  values), each written twice (chunk files, then the assembled tables);
- memory: one chunk's histories, Poincare records and batch state, and the assembled
  tables, held at the end.

A run whose tables would not fit the output disk's free space, or whose largest chunk and
tables would not fit the memory available, is refused with the numbers (``PlanError``).
"""

from __future__ import annotations

import os
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.batch import planned_transient, steps_and_dt
from ..engine.verify import COPIES

# Variant-steps per second end to end (integration, labelling, writing; every copy
# counted) of the default settings on the 2 cores this project is measured on: the main job's
# three studies ran at 3.6e6, 4.7e6 and 4.6e6 (README quick start, 2026-12-15), sweeps of
# many short variants lower (about 2e6 before the predictor change that gained 1.7x). The
# estimate says which rate it used; the progress bar's own rate takes over once chunks end.
REFERENCE_RATE = 3.5e6
VARIANT_ROW_BYTES = 1200  # ~150 columns, compressed parquet is smaller: an upper estimate
POINCARE_VALUES = 12  # variant_id, rev, 10 channels
HISTORY_VALUES = 10  # variant_id, t_s, 5 displacements, F_N, F_T, state


class PlanError(ValueError):
    """A run that cannot fit the output disk or the memory; the message has the numbers."""


@dataclass
class Plan:
    variants: int
    chunks: int
    pending_chunks: int
    variant_steps: float
    wall_s: float
    disk_bytes: float
    memory_bytes: float

    def describe(self) -> str:
        return (f"{self.variants:,} variants in {self.chunks} chunks ({self.pending_chunks} to "
                f"run); planned {self.variant_steps:.3g} variant-steps (before any settling), "
                f"about {_duration(self.wall_s)} at {REFERENCE_RATE:.2g} variant-steps/s; "
                f"tables about {_size(self.disk_bytes)} on disk, "
                f"{_size(self.memory_bytes)} in memory")


def _duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    return f"{s / 3600:.1f} h"


def _size(b: float) -> str:
    for unit, f in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if b >= f:
            return f"{b / f:.3g} {unit}"
    return f"{b:.0f} B"


def available_memory() -> float:
    """Bytes of memory available to this process (MemAvailable on Linux, else all)."""
    try:
        with open("/proc/meminfo") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    return float(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def variant_work(ens, table: pd.DataFrame) -> np.ndarray:
    """Planned variant-steps of each row (prepared): steps per revolution x (planned
    transient + record), times its integrated copies (twin, verification copies)."""
    s = ens.settings
    omega = table["gamma"].to_numpy(float) * ens.model.omega_n1
    steps, _, _ = steps_and_dt(table, ens.linear, omega, s)
    transient = planned_transient(table, ens.linear, omega / (2 * np.pi), ens.decay_rate, s)
    return (steps * (transient + s.record_revs)).astype(float) * integrated_copies(s)


def integrated_copies(s) -> int:
    """Copies integrated per variant: itself, its twin, its verification copies."""
    return (1 + sum(COPIES.values()) if s.verify else 1) * (2 if s.twin else 1)


# Many arguments on purpose: what runs, how it is cut, and where it goes.
def plan(ens, table: pd.DataFrame, chunk_size: int, pending: int, out,  # noqa: PLR0913
         work: np.ndarray | None = None) -> Plan:
    """The plan of running ``table`` (prepared) with ``ens``'s settings (module docstring);
    ``work``: its :func:`variant_work`, if the caller has it already. Raises PlanError if
    it cannot fit."""
    s = ens.settings
    work = float(np.sum(variant_work(ens, table) if work is None else work))
    n, rec = len(table), int(table["record"].sum()) if "record" in table else 0
    poincare = n * s.record_revs * POINCARE_VALUES * 8
    histories = rec * s.record_revs * s.samples_per_rev * HISTORY_VALUES * 8
    disk = 2 * (n * VARIANT_ROW_BYTES + poincare + histories)
    chunk = min(chunk_size, n)
    per_copy = s.settle_record_factor * s.record_revs * 10 * 8 + 4000
    chunk_mem = (chunk * integrated_copies(s) * per_copy
                 + min(rec, chunk) * s.record_revs * s.samples_per_rev * 8 * 8 * 2)
    memory = chunk_mem + n * VARIANT_ROW_BYTES + poincare + histories
    p = Plan(n, -(-n // chunk_size), pending, work, work / REFERENCE_RATE, disk, memory)
    out = Path(out)
    probe = next((q for q in (out, *out.parents) if q.exists()), Path("."))
    free = shutil.disk_usage(probe).free
    if pending and disk > free:
        raise PlanError(f"{p.describe()}: the tables need about {_size(disk)} but {probe} "
                        f"has {_size(free)} free; write to a larger disk (--out), record "
                        f"fewer histories (record = false) or split the sweep")
    avail = available_memory()
    if pending and memory > avail:
        raise PlanError(f"{p.describe()}: about {_size(memory)} of memory needed, "
                        f"{_size(avail)} available; use a smaller chunk_size, record fewer "
                        f"histories or split the sweep")
    return p
