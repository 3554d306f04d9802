"""The summary of a finished run (counts, rates, labels that are not robust) and its printout."""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path

import numpy as np
import pandas as pd

from ..engine.verify import COPIES, not_robust
from .pace import ESTIMATE_SPREAD
from .plan import IN_MEMORY_VARIANTS
from .refine import ATLAS_FILE
from .store import load_run, run_rows

STATUS_FIELDS = ("output", "met", "computable", "widest", "leading", "why")
SUMMARY_COLUMNS = ("variant_id", "case", "motion", "steps_per_rev", "transient_revs",
                   "record_revs", "transient_planned_revs", "diverged", "newton_failures",
                   "label_robust", "robust_note")


def variant_batches(out, axes: list[str]) -> Iterator[pd.DataFrame]:
    """The assembled variants table of ``out`` in batches (of pyarrow's default size), the
    columns the summary reads only."""
    import pyarrow.parquet as pq

    f = pq.ParquetFile(Path(out) / "variants.parquet")
    cols = [c for c in (*SUMMARY_COLUMNS, *axes) if c in f.schema_arrow.names]
    for batch in f.iter_batches(columns=cols):
        yield batch.to_pandas()


# Many arguments on purpose: the variants, the run's provenance and what was run now.
def summary(variants: Iterable[pd.DataFrame], meta: dict, wall_s: float,  # noqa: PLR0913
            ran: int, chunks: int, run_now: Callable[[pd.DataFrame], np.ndarray]) -> dict:
    """Counts and rates, from the variants table in one or more parts (a large run's is
    read a row group at a time); the steps counted are those of the rows where
    ``run_now`` is True (the variants run now, not those of finished chunks)."""
    st = meta.get("settings") or {}
    # Every integrated copy counts: the twin doubles, verification adds the half-step copy
    # (twice the steps) and the nudged one (their own settling is not in the table).
    copies = (2 if st.get("twin") else 1) * (1 + sum(COPIES.values()) if st.get("verify")
                                             else 1)
    axes = list(meta.get("axes") or {})
    n = diverged = newton = late = 0
    steps = 0.0
    counts, shaky = [], []
    for v in variants:
        now = v[run_now(v)]
        steps += float((now.steps_per_rev * (now.transient_revs + now.record_revs)).sum())
        n += len(v)
        diverged += int(v.diverged.sum())
        newton += int(v.newton_failures.sum())
        if "transient_planned_revs" in v:
            late += int((v.transient_revs > v.transient_planned_revs).sum())
        counts.append(v.groupby(["case", "motion"]).size())
        if "label_robust" in v:
            shaky.append(v[not_robust(v)][["variant_id", "case",
                                           *[a for a in axes if a in v], "robust_note"]])
    steps *= copies
    counts = pd.concat(counts).groupby(level=[0, 1]).sum().unstack(fill_value=0)
    out = {"variants": n, "chunks_run": ran, "chunks": chunks, "wall_s": wall_s,
           "variant_steps": steps, "variant_steps_per_s": steps / wall_s if ran else np.nan,
           "diverged": diverged, "newton_failures": newton, "motion_counts": counts,
           "settled_late": late}
    if shaky:
        out["not_robust"] = pd.concat(shaky, ignore_index=True)
    return out


def print_summary(s: dict, out: Path) -> None:
    est = s.get("estimate_s")
    against = ""
    if est is not None and s["chunks_run"]:
        low, high = est
        against = (f" (estimated: {high:.1f} s)" if high <= ESTIMATE_SPREAD * low
                   else f" (estimated: {low:.1f} to {high:.1f} s)")
    print(f"\n{s['variants']} variants in {s['chunks']} chunks ({s['chunks_run']} run now, "
          f"{s['chunks'] - s['chunks_run']} already done) in {s['wall_s']:.1f} s{against}")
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
    if "refine" in s:
        r = s["refine"]
        print(f"  refined on {', '.join(r['axes'])}: {r['computed']:,} of the {r['finest']:,} "
              f"finest nodes computed ({100 * r['computed'] / r['finest']:.1f} %) in "
              f"{sum(1 for w in r['waves'] if w['variants'])} waves: "
              + ", ".join(f"{w['variants']:,}" for w in r["waves"] if w["variants"]))
        left = r["waves"][-1].get("budget_left_out", 0)
        if left:
            print(f"    the budget left {left} differing cells unsplit: the map is coarser there")
        print("    a region smaller than the coarse spacing that touches no computed node "
              "can be missed (ensemble.study.refine)")
    for w in s.get("sequential") or []:
        met = sum(1 for x in w["status"] if x["met"])
        print(f"  N = {w['n_base']} ({w['rows']} design rows a copy): "
              + ("every watched output meets the target" if w["met"] else
                 f"{met} of {len(w['status'])} (copy, output) pairs meet the target"))
    for x in (s.get("sequential") or [{}])[-1].get("status", []):
        copy = ", ".join(f"{k} = {v}" for k, v in x.items()
                         if k not in STATUS_FIELDS)
        print(f"    {copy}, {x['output']}: "
              + (f"met (leading: {x['leading']}; widest +-{x['widest']:.3f})" if x["met"]
                 else f"not met: {x['why']}"))
    print("  motion types by case:")
    print("    " + s["motion_counts"].to_string().replace("\n", "\n    "))
    print(f"  tables: {Path(out) / 'variants.parquet'} (+ poincare, peaks, histories"
          f"{'; the finest-level map: ' + ATLAS_FILE if 'refine' in s else ''})")



# Many arguments on purpose: the run, its provenance and what was run now.
def finish_run(sweep, run, keys: list[tuple[int, str]], meta: dict, t0: float,  # noqa: PLR0913
               chunks_run: int, run_now: Callable) -> tuple:
    """Assemble the chunks ``keys`` into the run's tables (a chunk at a time, with ``meta``
    as their provenance), read them back if the run is small enough to hold, the attractor
    table of a multi-start run, and the summary; ``run_now(variants)``: which rows were run
    now. Returns (tables or None, summary)."""
    run.assemble(keys, meta=meta)
    out = run.out
    held = run_rows(out) <= IN_MEMORY_VARIANTS
    tables = load_run(out) if held else None
    att = None
    if sweep.starts > 1 and held:
        from .attractors import write_attractors

        att = write_attractors(out, tables)
    settings = dataclasses.asdict(sweep.settings)
    meta = tables.meta if held else {**meta, "settings": settings}
    frames = [tables.variants] if held else variant_batches(out, list(sweep.axes))
    out_summary = summary(frames, meta, time.perf_counter() - t0, chunks_run, len(keys),
                          run_now)
    out_summary["tables_in_memory"] = held
    if att is not None:
        from .attractors import cells

        out_summary["attractors"] = cells(att)
    return tables, out_summary
