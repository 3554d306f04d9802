"""What a run's report shows: the tables it reads (all of them, or of a large run the
variants table alone) and the choices of its sweep's ``[report]`` table, for the static
report (``ensemble.report``) and the interactive atlas (``ensemble.explorer``)."""

from __future__ import annotations

from ..model.channels import Channels
from .tables import Tables

# The largest run whose report is drawn: one past IN_MEMORY_VARIANTS reads its variants
# table only, REPORT_COLUMNS and the axes of it (60 bytes a variant for a two-axis grid,
# measured on 1e6 variants), for the regime maps and counts.
REPORT_MAX_VARIANTS = 5_000_000
REPORT_COLUMNS = ("variant_id", "case", "motion", "period", "label_robust", "rub_contact",
                  "diverged")


def report_tables(out) -> Tables:
    """What the report of run folder ``out`` reads: every table of a run of at most
    ``IN_MEMORY_VARIANTS`` variants; of a larger one up to ``REPORT_MAX_VARIANTS``, the
    variants table's ``REPORT_COLUMNS`` and swept axes only (regime maps, the index's
    counts; ``ensemble.study.store.load_variants``). Larger: ValueError."""
    from .plan import IN_MEMORY_VARIANTS
    from .store import load_run, load_variants, run_rows

    n = run_rows(out)
    if n <= IN_MEMORY_VARIANTS:
        return load_run(out)
    if n > REPORT_MAX_VARIANTS:
        raise ValueError(f"{out}: {n:,} variants; a report is drawn for at most "
                         f"{REPORT_MAX_VARIANTS:,} (the tables stay readable in parts: "
                         "pyarrow.parquet.ParquetFile.iter_batches)")
    return load_variants(out, REPORT_COLUMNS)


def report_config(tables: Tables) -> dict:
    """The [report] table of a run with its defaults: the swept axis, the cascade DOFs
    (checked against the rotor's outputs), the comparisons and where they are drawn."""
    meta = tables.meta
    cfg = dict(meta.get("report") or {})
    axes = meta.get("axes") or {}
    ch = Channels.of_meta(meta)
    cfg.setdefault("swept", next(iter(axes), "gamma"))
    cfg.setdefault("cascade_dofs", [ch.rub_y])
    bad = [d for d in cfg["cascade_dofs"] if d not in ch.dofs]
    if bad:
        raise ValueError(f"[report].cascade_dofs: {bad[0]!r} is not an output of this rotor; "
                         f"allowed {', '.join(ch.dofs)} (rub node {ch.rub_node}, pedestal "
                         f"bearing node {ch.bearing_node})")
    cfg.setdefault("compare", [])
    cfg.setdefault("at", [])
    return cfg


def is_one_axis(v, meta: dict, sweep: str) -> bool:
    """A run of one variant per case and value of the swept axis: it gets cascades and
    bifurcation diagrams. A grid of several axes, a sampled design, a multi-start run and a
    continuation have several (their own figures)."""
    return bool(sweep in v and v[sweep].nunique() > 1 and not meta.get("design")
                and (meta.get("starts") or 1) == 1 and not meta.get("continue_axis")
                and not v.duplicated(["case", sweep]).any())
