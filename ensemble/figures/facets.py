"""Three-axis atlases: regime maps as small multiples over a third axis, and the share of each
regime against it.

``regime_facets`` draws one regime map (``ensemble.figures.regime``) per value of ``facet``,
with shared colours (the fixed :data:`~.regime.MOTION_COLOURS`), shared axes and one legend;
``regime_shares`` stacks, for each value of ``facet``, the share of the (x, y) cells in each
motion type, with the share of cells where the rotor touches the stop and of cells whose
label is not robust drawn over it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..engine.verify import not_robust
from .regime import (
    MISSING_COLOUR,
    MOTION_COLOURS,
    category_order,
    draw_cells,
    draw_marks,
    label_axes,
    legend_text,
    motion_category,
    refined_patch,
    regime_grid,
    tick_labels,
)
from .style import RC, new_figure
from .waveforms import SWEEP_SHORT, case_name, sweep_factor, sweep_label


def facet_title(col: str, value: float) -> str:
    """'$\\delta_1$ = 0.1 mm'; an infinite value reads '> any lift' (the bolts never act)."""
    sym, unit = SWEEP_SHORT.get(col, (col, ""))
    if np.isinf(value):
        return f"{sym} = ∞ (never reached)"
    return f"{sym} = {value * sweep_factor(col):.3g}{unit}"


def _complete(v: pd.DataFrame, x: str, y: str) -> pd.DataFrame:
    """``v`` with a row (motion missing: 'not computed') for every (x, y) point of the
    whole atlas that it lacks, so that every panel has the same cells."""
    full = pd.MultiIndex.from_product([np.sort(v[x].unique()), np.sort(v[y].unique())],
                                      names=[x, y])
    return v.set_index([x, y]).reindex(full).reset_index()


def regime_facets(variants: pd.DataFrame, x: str, y: str, facet: str,  # noqa: PLR0913
                  case: str | None = None, ncols: int = 4, contact_mark: str | None = "hatch",
                  motion_col: str = "motion"):
    """One regime map per value of ``facet`` (small multiples: same axes, same colours)."""
    v = variants if case is None else variants[variants["case"] == case]
    if not len(v):
        raise ValueError(f"no variants of case {case!r}")
    values = np.sort(v[facet].unique())
    nrows = -(-len(values) // ncols)
    ncols = min(ncols, len(values))
    with plt.rc_context({**RC, "hatch.linewidth": 0.5}):
        fig, axes = new_figure(nrows, ncols, size=(2.6 * ncols + 1.9, 2.25 * nrows + 0.5),
                               squeeze=False)
        present, marks = set(), set()
        for ax, val in zip(axes.flat, values, strict=False):
            sub = v[np.isclose(v[facet], val) | (np.isinf(val) & np.isinf(v[facet]))]
            full = _complete(sub.drop(columns=[facet]), x, y)
            g = regime_grid(full, x, y, None, motion_col, True, "rub_contact", "label_robust")
            draw_cells(ax, g, dense=True, labels=False)
            draw_marks(ax, g, contact_mark, boundary=True)
            label_axes(ax, g, x, y)
            _sparse(ax, g.xs, x, "x", most=6)
            _sparse(ax, g.ys, y, "y", most=6)
            ax.set_xlabel("")
            ax.set_ylabel("")
            ax.set_title(facet_title(facet, val), fontsize=9)
            present |= set(g.present)
            known = g.code >= 0
            marks |= {"touch"} if g.contact.any() else set()
            marks |= {"shaky"} if (g.shaky & known).any() else set()
            marks |= {"missing"} if (~known).any() else set()
            marks |= {"computed"} if g.computed.any() else set()
        for k, ax in enumerate(axes.flat):
            ax.set_visible(k < len(values))
            if k % ncols:  # inner panels: the left column carries the y labels
                ax.tick_params(labelleft=False)
            if k + ncols < len(values):  # the panel below carries the x labels
                ax.tick_params(labelbottom=False)
        fig.supxlabel(sweep_label(x), fontsize=10)
        fig.supylabel(sweep_label(y), fontsize=10)
        title = f"Motion regimes{', ' + case_name(case) if case else ''}, one panel per " \
                f"{SWEEP_SHORT.get(facet, (facet, ''))[0]}"
        fig.suptitle(title, fontsize=11)
        fig.tight_layout(rect=(0, 0, 0.86, 1))
        fig.legend(handles=_legend(present, marks, contact_mark), loc="center left",
                   bbox_to_anchor=(0.865, 0.5), frameon=False, fontsize=8)
    return fig


def _sparse(ax, vals: np.ndarray, col: str, which: str, most: int) -> None:
    """At most ``most`` labelled ticks on a small panel's categorical axis."""
    idx = np.arange(0, len(vals), max(1, int(np.ceil(len(vals) / most))))
    setter = ax.set_xticks if which == "x" else ax.set_yticks
    setter(idx, np.asarray(tick_labels(vals, col), dtype=object)[idx])
    for tick in (ax.xaxis if which == "x" else ax.yaxis).get_major_ticks():
        tick.label1.set_visible(True)  # the full map's thinning hid some
    ax.tick_params(axis=which, which="minor", length=0)


def _legend(present: set, marks: set, contact_mark) -> list:
    handles = [Patch(facecolor=MOTION_COLOURS[c], edgecolor="none", label=legend_text(c))
               for c in category_order() if c in present]
    if "touch" in marks and contact_mark == "hatch":
        handles.append(Patch(facecolor="0.45", edgecolor=(1, 1, 1, 0.8), hatch="////",
                             label="rotor touches\nthe stop"))
        handles.append(Line2D([], [], color="k", lw=2.0, label="rub boundary"))
    if "shaky" in marks:
        handles.append(Patch(facecolor=(0.5, 0.5, 0.5, 0.55), edgecolor=(0, 0, 0, 0.7),
                             hatch="xxx", label="label not robust"))
    if "missing" in marks:
        handles.append(Patch(facecolor=MISSING_COLOUR, edgecolor="#bbbbbb", hatch="xx",
                             label="not computed"))
    if "computed" in marks:
        handles.append(refined_patch())
    return handles


def share_table(variants: pd.DataFrame, facet: str, case: str | None = None,
                motion_col: str = "motion") -> pd.DataFrame:
    """Share (0-1) of the variants in each motion category per value of ``facet``, with
    ``touches_stop`` and ``not_robust`` shares and the count ``n``."""
    v = variants if case is None else variants[variants["case"] == case]
    cat = v[motion_col].map(motion_category).fillna("other")
    shares = pd.crosstab(v[facet], cat, normalize="index")
    shares = shares[[c for c in category_order() if c in shares]]
    grouped = v.groupby(facet)
    shares["touches_stop"] = grouped["rub_contact"].mean() if "rub_contact" in v else np.nan
    shares["not_robust"] = not_robust(v).groupby(v[facet]).mean()
    shares["n"] = grouped.size()
    return shares


def regime_shares(variants: pd.DataFrame, facet: str, case: str | None = None,
                  motion_col: str = "motion"):
    """Stacked shares of the motion types against ``facet`` (categorical: one bar per value,
    an infinite value included), with the share of cells that touch the stop."""
    t = share_table(variants, facet, case, motion_col)
    cats = [c for c in category_order() if c in t]
    fig, ax = new_figure(size=(6.4, 3.8))
    pos = np.arange(len(t))
    bottom = np.zeros(len(t))
    for c in cats:
        ax.bar(pos, t[c], 0.8, bottom=bottom, color=MOTION_COLOURS[c], label=legend_text(c),
               edgecolor="white", linewidth=0.4)
        bottom += t[c].to_numpy()
    if t["touches_stop"].notna().any():
        ax.plot(pos, t["touches_stop"], "k-o", ms=3.5, lw=1.2, label="touches the stop")
    if (t["not_robust"] > 0).any():
        ax.plot(pos, t["not_robust"], "--s", color="0.35", ms=3, lw=1.0,
                label="label not robust")
    ax.set_xticks(pos, ["∞" if np.isinf(val) else f"{val * sweep_factor(facet):.3g}"
                        for val in t.index], rotation=45 if len(t) > 8 else 0)
    ax.set_xlabel(sweep_label(facet))
    ax.set_ylabel("Share of the cells (-)")
    ax.set_ylim(0, 1)
    ax.set_xlim(-0.6, len(t) - 0.4)
    ax.grid(axis="x", visible=False)
    n = int(t["n"].iloc[0]) if t["n"].nunique() == 1 else None
    ax.set_title(f"Regime shares{', ' + case_name(case) if case else ''}"
                 + (f" ({n} cells per bar)" if n else ""))
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, fontsize=8)
    fig.tight_layout()
    return fig
