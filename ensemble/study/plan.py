"""What a sweep will cost, said before it starts, and a run that cannot fit refused.

``plan(ens, sample, chunk_size, pending, out, variants=...)`` counts the variants and chunks,
the planned variant-steps (steps per revolution x (planned transient + record) per
variant, twins and verification copies counted: settling can add up to ``settle_factor`` x
the transient, and a transient that ends early takes less; from every row, or scaled from a
sample of a large sweep) and the size of the tables it will write and hold (the wall time
is estimated where the run's tasks are known, from this host's pace:
``ensemble.study.pace``):

- disk: the variant table (~``VARIANT_ROW_BYTES`` a row), the Poincare table (record_revs x
  12 values), the histories of recorded variants (record_revs x samples_per_rev x 10
  values), each written twice (chunk files, then the assembled tables);
- memory: one chunk's histories, Poincare records and batch state, the tables of the
  chunks in flight (at most ``WAVE_VARIANTS`` variants' worth), and the assembled tables
  if the run has at most ``IN_MEMORY_VARIANTS`` (a larger run leaves them on disk).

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
from ..engine.settle import FIRST_PROBE_REVS, PROBE_WINDOWS
from ..engine.verify import COPIES

# Chunks planned and cut into tasks together (costliest first within a wave); the tables of
# the chunks in flight are at most this many variants' worth, whatever the sweep's size.
WAVE_VARIANTS = 16_384
# A run of at most this many variants gives back its assembled tables in memory (report,
# sensitivity and attractor tables then follow); a larger one leaves them on disk.
IN_MEMORY_VARIANTS = 200_000
PLAN_SAMPLE = 20_000  # a sweep of at most this many rows is planned from every row
# A larger sweep's planned work is scaled from this many rows drawn at random: each row's
# plan solves the eigenproblem of its lifted pedestal (about 0.5 ms a distinct bolt
# stiffness), 4.2 s for 20,000 rows of a 4e9-variant gamma x kappa grid against 1.1 s
# for 2,000 (the mean work per row moved by at most 3 % between seeds at either size)
PLAN_SCALED = 2_000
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
    disk_bytes: float
    memory_bytes: float
    sampled: int = 0  # rows the planned work was scaled from (0: every row)

    def describe(self) -> str:
        basis = f", scaled from {self.sampled:,} rows" if self.sampled else ""
        return (f"{self.variants:,} variants in {self.chunks:,} chunks ({self.pending_chunks:,} "
                f"to run); planned {self.variant_steps:.3g} variant-steps (the planned "
                f"transients in full, before any settling{basis}); tables about "
                f"{_size(self.disk_bytes)} on disk, {_size(self.memory_bytes)} in memory")


def duration(s: float) -> str:
    if s < 90:
        return f"{s:.0f} s"
    if s < 5400:
        return f"{s / 60:.0f} min"
    if s < 3 * 86400:
        return f"{s / 3600:.1f} h"
    if s < 730 * 86400:
        return f"{s / 86400:.0f} days"
    return f"{s / (365.25 * 86400):.3g} years"


def _size(b: float) -> str:
    for unit, f in (("PB", 1e15), ("TB", 1e12), ("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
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
    return work_bounds(ens, table)[0]


def work_bounds(ens, table: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """Each row's :func:`variant_work`, and the least it can take: where a probe window can
    end the transient (``ensemble.engine.settle``), as if the first probe and its pair did
    (``earliest_transient``)."""
    s = ens.settings
    omega = table["gamma"].to_numpy(float) * ens.model.omega_n1
    parts, index = ens.family.groups(table)  # each row's rotor (ensemble.engine.rotors)
    work, least = np.empty(len(table)), np.empty(len(table))
    for g, part in enumerate(parts):
        w = np.flatnonzero(index == g)
        rows = table.iloc[w]
        steps, _, _ = steps_and_dt(rows, part.linear, omega[w], s, part.layout)
        transient = planned_transient(rows, part.linear, omega[w] / (2 * np.pi),
                                      part.decay_rate, s, part.layout)
        work[w] = steps * (transient + s.record_revs)
        least[w] = steps * (earliest_transient(transient, s) + s.record_revs)
    return work * integrated_copies(s), least * integrated_copies(s)


def earliest_transient(transient: np.ndarray, s) -> np.ndarray:
    """The shortest transient a row of planned ``transient`` can end with under settings
    s: its first probe's pair as the record (``ensemble.engine.settle``), where probes run."""
    if s.transient_revs is not None or not (s.converged_tol or s.early_stop):
        return transient
    pair_start = FIRST_PROBE_REVS + s.record_revs
    can = transient >= FIRST_PROBE_REVS + PROBE_WINDOWS * s.record_revs
    return np.where(can, pair_start, transient)


def integrated_copies(s) -> int:
    """Copies integrated per variant: itself, its twin, its verification copies."""
    return (1 + sum(COPIES.values()) if s.verify else 1) * (2 if s.twin else 1)


# Many arguments on purpose: what runs, how it is cut, and where it goes.
def plan(ens, sample: pd.DataFrame, chunk_size: int, pending: int, out,  # noqa: PLR0913
         work: np.ndarray | None = None, variants: int | None = None,
         recorded: float | None = None) -> Plan:
    """The plan of running a sweep of ``variants`` rows (default: the rows of ``sample``,
    prepared) with ``ens``'s settings (module docstring); ``sample``: every row, or rows
    spread over the sweep, whose mean planned work is scaled to all; ``work``: their
    :func:`variant_work`, if the caller has it already; ``recorded``: variants with
    histories (default: from the sample). Raises PlanError if it cannot fit."""
    s = ens.settings
    work = variant_work(ens, sample) if work is None else np.asarray(work, float)
    n = len(sample) if variants is None else int(variants)
    total = float(np.mean(work)) * n if len(work) else 0.0
    if recorded is None:
        recorded = (float(sample["record"].mean()) * n if "record" in sample else 0.0)
    rec = float(recorded)
    poincare_per = s.record_revs * POINCARE_VALUES * 8
    history_per = s.record_revs * s.samples_per_rev * HISTORY_VALUES * 8
    poincare, histories = n * poincare_per, rec * history_per
    disk = 2 * (n * VARIANT_ROW_BYTES + poincare + histories)
    chunk = min(chunk_size, n)
    per_copy = s.settle_record_factor * s.record_revs * 10 * 8 + 4000
    chunk_mem = (chunk * integrated_copies(s) * per_copy
                 + min(rec, chunk) * s.record_revs * s.samples_per_rev * 8 * 8 * 2)
    held = n if n <= IN_MEMORY_VARIANTS else min(n, WAVE_VARIANTS)  # tables in memory
    memory = chunk_mem + held * (VARIANT_ROW_BYTES + poincare_per
                                 + (rec / max(n, 1)) * history_per)
    p = Plan(n, -(-n // chunk_size), pending, total, disk, memory,
             len(sample) if len(sample) < n else 0)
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
