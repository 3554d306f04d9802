"""Multi-start figures: where the cells hold more than one attractor, and how the starts of one
cell share out among them.

``multistability_map``: the regime map of the starts at rest (start 0), with the cells that
hold more than one attractor outlined and dotted. ``basin_figure``: for one cell, the basin
share of each attractor (bars) and the starts in the plane of their rub-node displacement
and velocity, coloured by the attractor they end on (a slice of the basins).
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.patches import Patch, Rectangle

from .regime import regime_map
from .style import new_figure
from .waveforms import SWEEP_SHORT, case_name, dof_label, sweep_factor

ATTRACTOR_COLOURS = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b",
                     "#e377c2", "#17becf"]
UNSETTLED_COLOUR = "#9a9a9a"


def multistability_map(variants: pd.DataFrame, attractors: pd.DataFrame, x: str, y: str,
                       case: str):
    """Regime map of start 0 with the multistable cells (``n_attractors`` > 1) marked."""
    v = variants[(variants.case == case) & (variants.start == 0)]
    fig = regime_map(v, x=x, y=y, case=case)
    ax = fig.axes[0]
    xs, ys = np.sort(v[x].unique()), np.sort(v[y].unique())
    a = attractors[(attractors.case == case) & (attractors.n_attractors > 1)]
    cells = a.drop_duplicates("cell")
    for r in cells.itertuples():
        i = int(np.argmin(np.abs(xs - getattr(r, x))))
        j = int(np.argmin(np.abs(ys - getattr(r, y))))
        ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, hatch="..",
                               edgecolor="black", lw=1.2))
    handles = [Patch(fill=False, hatch="..", edgecolor="black",
                     label=f"more than one\nattractor ({len(cells)} cells)")]
    ax.add_artist(ax.get_legend())
    ax.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 0.35),
              borderaxespad=0, frameon=False, fontsize=8.5)
    ax.set_title(f"Motion from rest and multistable cells, {case_name(case)}")
    return fig


def _cell_where(attractors: pd.DataFrame, cell: int) -> str:
    a = attractors[attractors.cell == cell].iloc[0]
    keys = [c for c in attractors.columns[: list(attractors.columns).index("attractor")]
            if c not in ("cell", "case", "design_row")]
    parts = [case_name(a.case)]
    for k in keys:
        sym, unit = SWEEP_SHORT.get(k, (k, ""))
        parts.append(f"{sym} = {float(a[k]) * sweep_factor(k):g}{unit}")
    return ", ".join(parts)


def basin_figure(variants: pd.DataFrame, attractors: pd.DataFrame, cell: int):
    """Basin shares of one cell's attractors and its starts coloured by attractor."""
    from ..model.channels import Channels

    a = attractors[attractors.cell == cell].sort_values("attractor")
    v = variants[variants.cell == cell]
    ch = Channels.of_table(v)
    member = {int(s): int(r.attractor) for r in a.itertuples() for s in r.starts.split()}
    colour = {int(r.attractor): (ATTRACTOR_COLOURS[i % len(ATTRACTOR_COLOURS)] if r.settled
                                 else UNSETTLED_COLOUR) for i, r in enumerate(a.itertuples())}
    fig, (left, right) = new_figure(1, 2, size=(8.6, 3.6),
                                    gridspec_kw={"width_ratios": [1, 1.25]})
    pp = f"pp_{ch.rub_y}_um"
    names = [f"{r.motion}, pp {getattr(r, pp):.0f} µm, "
             + ("rubs" if r.contact_fraction > 0 else "free") + ("" if r.settled
                                                                 else " (unsettled)")
             for r in a.itertuples()]
    pos = np.arange(len(a))
    left.barh(pos, a.basin_share * 100, color=[colour[i] for i in a.attractor])
    left.set_yticks(pos, names, fontsize=8)
    left.invert_yaxis()
    left.set_xlabel("Basin share (% of the starts)")
    left.set_xlim(0, 100)
    left.grid(axis="y", visible=False)
    left.set_title(f"{len(v)} starts, {int(a.n_attractors.iloc[0])} attractor(s)", fontsize=9)
    ux, uv = f"start_{ch.rub_y}_m", f"start_v{ch.rub_y}_m_s"
    for _, r in v.sort_values("start").iterrows():
        att = member[int(r.start)]
        right.plot(r[ux] * 1e6, r[uv] * 1e3, ls="none", marker="*" if r.start == 0 else "o",
                   ms=11 if r.start == 0 else 6, color=colour[att], mec="k", mew=0.4)
    right.set_xlabel(f"Start displacement {dof_label(ch.rub_y)} (µm)")
    right.set_ylabel(f"Start velocity {dof_label(ch.rub_y)}' (mm/s)")
    right.set_title("Starts (star: at rest), coloured by where they end", fontsize=9)
    fig.suptitle(f"Coexisting attractors: {_cell_where(attractors, cell)}", fontsize=10)
    fig.tight_layout()
    return fig


def cell_at(attractors: pd.DataFrame, where: dict) -> int:
    """The cell at the values ``where`` ([report] basins = [{gamma = 3.3, kappa = 4}, ...])."""
    a = attractors
    for k, val in where.items():
        if k not in a:
            raise ValueError(f"[report].basins: {k!r} is not a column of attractors.parquet")
        a = a[a[k] == val] if isinstance(val, str) else a[np.isclose(a[k], float(val))]
    if a.cell.nunique() != 1:
        raise ValueError(f"[report].basins: {where} matches {a.cell.nunique()} cells; "
                         f"give a value of every axis")
    return int(a.cell.iloc[0])


def pick_cells(attractors: pd.DataFrame, n: int = 2) -> list[int]:
    """Cells worth a basin figure: the multistable ones with the most even split first."""
    multi = attractors[attractors.n_attractors > 1]
    if not len(multi):
        return []
    evenness = multi.groupby("cell").basin_share.max().sort_values()
    return [int(c) for c in evenness.index[:n]]
