"""The attractors of a multi-start run (a sweep with ``starts = N``), cell by cell.

    OUT/attractors.parquet   one row per attractor of each cell: cell, case, <axes>,
                             attractor (0, 1, ...), motion (most of its starts' label),
                             period, motions (every label its starts got, "chaotic 4,
                             quasi-periodic 3"), n_starts, basin_share,
                             representative_start, starts (their numbers, "0 3 5"),
                             pp_<rub y>_um, pp_<bearing y>_um, contact_fraction (of the
                             representative start),
                             settled, n_attractors, n_unsettled (of the cell), start_seed

Grouping: ``ensemble.analysis.attractors``. A cell whose starts all end on one attractor has
one row with ``n_attractors = 1`` and ``basin_share = 1``. Starts still ``transient`` at the
settling cap, or ``diverged``, form groups of their own with ``settled`` false: they are
listed (their share is part of the basin picture) but not counted in ``n_attractors``;
``n_unsettled`` counts those starts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.attractors import Start, cell_scale, group
from ..model.channels import Channels
from .export import write_parquet
from .tables import Tables

FILE = "attractors.parquet"
UNSETTLED = ("transient", "diverged")  # groups of starts that are not attractors


def _starts_of(cell: pd.DataFrame, records: dict[int, np.ndarray]) -> list[Start]:
    return [Start(int(r.start), str(r.motion), None if pd.isna(r.period) else int(r.period),
                  records[int(r.variant_id)]) for r in cell.itertuples()]


def attractor_table(tables: Tables) -> pd.DataFrame:
    """Attractors of every cell of a multi-start run (module docstring)."""
    v = tables.variants
    if "cell" not in v or "start" not in v:
        raise ValueError("not a multi-start run (no 'cell' and 'start' columns)")
    ch = Channels.of_table(v)
    omega_n1 = float(tables.meta["omega_n1_rpm"]) * 2 * np.pi / 60
    p = tables.poincare
    records = {int(k): g.sort_values("rev")[list(ch.poincare)].to_numpy(float)
               for k, g in p.groupby("variant_id")}
    axes = [a for a in (tables.meta.get("axes") or {}) if a in v]
    keep = ["cell", "case", *axes, *[c for c in ("design_row",) if c in v]]
    rows = []
    for _, cell in v.sort_values(["cell", "start"]).groupby("cell", sort=True):
        starts = _starts_of(cell, records)
        scale = cell_scale(cell[ch.pp_columns].to_numpy(float),
                           float(cell.gamma.iloc[0]) * omega_n1)
        ids = group(starts, scale)
        first = cell.iloc[0]
        label = [_majority(cell[ids == a]) for a in range(ids.max() + 1)]
        settled = [m not in UNSETTLED for m in label]
        for a in range(ids.max() + 1):
            members = cell[ids == a]
            rep = members.iloc[0]
            counts = members.motion.value_counts()
            rows.append({**{k: first[k] for k in keep}, "attractor": a,
                         "motion": label[a],
                         "period": members[members.motion == label[a]].period.iloc[0],
                         "motions": ", ".join(f"{m} {n}" for m, n in counts.items()),
                         "n_starts": len(members), "basin_share": len(members) / len(cell),
                         "representative_start": int(rep.start),
                         "starts": " ".join(str(int(s)) for s in members.start),
                         f"pp_{ch.rub_y}_um": rep[f"pp_{ch.rub_y}_m"] * 1e6,
                         f"pp_{ch.bearing_y}_um": rep[f"pp_{ch.bearing_y}_m"] * 1e6,
                         "contact_fraction": rep.contact_fraction,
                         "settled": settled[a], "n_attractors": int(sum(settled)),
                         "n_unsettled": int(np.isin(ids, np.flatnonzero(~np.array(settled)))
                                            .sum()),
                         "start_seed": int(first.get("start_seed", 0))})
    out = pd.DataFrame(rows)
    out["period"] = pd.array(out["period"], dtype="Int64")
    return out


def _majority(members: pd.DataFrame) -> str:
    """The label most of an attractor's starts got (the first start's on a tie)."""
    counts = members.motion.value_counts()
    top = counts[counts == counts.max()].index
    return members.motion.iloc[0] if members.motion.iloc[0] in top else str(top[0])


def write_attractors(out, tables: Tables) -> pd.DataFrame:
    """:func:`attractor_table` written to ``OUT/attractors.parquet``."""
    table = attractor_table(tables)
    write_parquet(table, Path(out) / FILE, {**tables.meta, "table": "attractors"})
    return table


def cells(attractors: pd.DataFrame) -> pd.DataFrame:
    """One row per cell: n_attractors, multistable, and the attractors as 'P1 75 % | P2 25 %'."""
    def summary(g):
        g = g.sort_values("basin_share", ascending=False)
        return " | ".join(f"{m} {100 * s:.0f} %" for m, s in zip(g.motion, g.basin_share,
                                                                strict=True))

    keys = [c for c in attractors.columns[: list(attractors.columns).index("attractor")]]
    out = attractors.groupby(keys, sort=True).agg(n_attractors=("n_attractors", "first"))
    out["attractors"] = attractors.groupby(keys, sort=True).apply(summary, include_groups=False)
    out["multistable"] = out.n_attractors > 1
    return out.reset_index()
