"""Regime map: the motion type of one case over two swept parameters, one cell per variant.

Colours are fixed (:data:`MOTION_COLOURS`), so a label has the same colour in every figure:

=================  ========  =================  ========
P1                 blue      P5-P12 (grouped)   brown
P2                 green     quasi-periodic     cyan
P3                 orange    chaotic            red
P4                 purple    transient          grey
diverged           black     other labels       yellow
=================  ========  =================  ========

With ``group_high=False`` P5 ... P12 get a colour each (:data:`HIGH_PERIOD_COLOURS`).
Grid points missing from the table are drawn hatched grey ("not computed"); cells where the
rotor touches the stop (``rub_contact``) can be hatched, and the rub boundary (edges between
touching and free cells) is drawn as a thick line. Cells whose label is not robust
(``label_robust`` false: a copy at half the step or from a nudged start got another label,
``ensemble.engine.verify``) are greyed and cross-hatched in black, so that a reader sees which cells
of the map are claims and which are not. An adaptive map (``ensemble.study.refine``) outlines
the cells it computed, the others being filled: dense outlines show where it was refined.
"""

from __future__ import annotations

from dataclasses import dataclass

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection, PatchCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, to_rgb
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

from ..engine.verify import not_robust
from .bifurcation import motion_abbreviation
from .style import RC, new_figure
from .waveforms import case_name, sweep_factor, sweep_label

HIGH_PERIOD_COLOURS = {"P5": "#8c564b", "P6": "#c49c94", "P7": "#e377c2", "P8": "#f7b6d2",
                       "P9": "#bcbd22", "P10": "#dbdb8d", "P11": "#98df8a", "P12": "#ffbb78"}
MOTION_COLOURS = {"P1": "#1f77b4", "P2": "#2ca02c", "P3": "#ff7f0e", "P4": "#9467bd",
                  "P5-P12": "#8c564b", **HIGH_PERIOD_COLOURS,
                  "quasi-periodic": "#17becf", "chaotic": "#d62728", "transient": "#b0b0b0",
                  "diverged": "#000000", "other": "#f0e442"}
MISSING_COLOUR = "#eeeeee"
REFINED_STYLE = {"edgecolor": (0, 0, 0, 0.45), "linewidth": 0.3}  # an adaptive map's outlines


def motion_category(motion, group_high: bool = True) -> str | None:
    """Legend category of a motion label: 'P7' -> 'P5-P12' when grouped; unknown -> 'other';
    missing (NaN/None) -> None."""
    if not isinstance(motion, str):
        return None
    if group_high and motion in HIGH_PERIOD_COLOURS:
        return "P5-P12"
    return motion if motion in MOTION_COLOURS else "other"


def category_order(group_high: bool = True) -> list[str]:
    """All categories in legend order."""
    high = ["P5-P12"] if group_high else list(HIGH_PERIOD_COLOURS)
    return (["P1", "P2", "P3", "P4"] + high
            + ["quasi-periodic", "chaotic", "transient", "diverged", "other"])


def category_codes(motions, group_high: bool = True) -> np.ndarray:
    """Index of each motion's category in ``category_order(group_high)``; -1 where the
    label is missing. (A category per distinct motion, not per row: a million-cell atlas
    has a few dozen.)"""
    order = category_order(group_high)
    motions = pd.Series(motions).astype(object)
    distinct = pd.unique(motions)
    per_motion = pd.Series([-1 if (c := motion_category(m, group_high)) is None
                            else order.index(c) for m in distinct],
                           index=pd.Index(distinct, dtype=object))
    return motions.map(per_motion).to_numpy(dtype=int)


DENSE = 15  # cells a side above which the cells carry no text and no white edges
TICK_EVERY_CELL = 200  # cells a side up to which every cell has a tick mark


def tick_labels(vals: np.ndarray, col: str) -> list[str]:
    k = sweep_factor(col)
    return ["∞" if np.isinf(v) else f"{v * k:.3g}" for v in vals]


@dataclass
class RegimeGrid:
    """The (y, x) cells of one case: motion code (-1 missing), contact and robustness."""

    xs: np.ndarray
    ys: np.ndarray
    code: np.ndarray
    contact: np.ndarray
    shaky: np.ndarray
    labels: np.ndarray  # the motion label of each cell ('' missing)
    order: list[str]
    present: list[str]
    computed: np.ndarray  # an adaptive map's computed cells (the others are filled)


def regime_grid(variants, x, y, case, motion_col, group_high, contact_col,
                robust_col) -> RegimeGrid:
    v = variants
    if case is not None:
        v = v[v["case"] == case]
    elif "case" in v and v["case"].nunique() > 1:
        raise ValueError(f"several cases {list(v['case'].unique())}: pass case=")
    if v.duplicated([x, y]).any():
        raise ValueError(f"several variants share an ({x}, {y}) point: filter the table")
    xs, ys = np.sort(v[x].unique()), np.sort(v[y].unique())
    ix, iy = pd.Index(xs).get_indexer(v[x]), pd.Index(ys).get_indexer(v[y])
    order = category_order(group_high)
    codes = category_codes(v[motion_col], group_high)
    code = np.full((len(ys), len(xs)), -1)
    code[iy, ix] = codes
    labels = np.full(code.shape, "", dtype=object)
    labels[iy, ix] = v[motion_col].to_numpy()

    def mask(col, missing):
        out = np.zeros_like(code, dtype=bool)
        if col in v:
            out[iy, ix] = v[col].fillna(missing).astype(bool).to_numpy()
        return out

    shaky = np.zeros_like(code, dtype=bool)
    shaky[iy, ix] = not_robust(v, robust_col).to_numpy()
    present = set(codes[codes >= 0].tolist())
    return RegimeGrid(xs, ys, code, mask(contact_col, False), shaky, labels, order,
                 [c for k, c in enumerate(order) if k in present],
                 mask("computed", False) if "level" in v else np.zeros_like(code, dtype=bool))


def regime_map(variants: pd.DataFrame, x: str = "gamma", y: str = "kappa",  # noqa: PLR0913
               case: str | None = None, motion_col: str = "motion", group_high: bool = True,
               contact_col: str = "rub_contact", contact_mark: str | None = "hatch",
               boundary: bool = True, labels: bool | None = None,
               robust_col: str = "label_robust", fig=None):
    """Cells of the (``x``, ``y``) grid coloured by motion type, for one ``case``.

    (Many arguments on purpose: each is a drawing option with a default.) The axes are
    categorical (one column / row per distinct value, ticks at the values, in the axis
    units of :func:`~.waveforms.sweep_label`), so unevenly spaced or infinite values
    (delta_1 = inf) are drawn as equal cells. ``labels``: the abbreviated motion in each
    cell (readable in grey-scale print; default: only on grids of at most DENSE cells a
    side, where the text still fits). ``contact_mark``: 'hatch', 'dot' (a black dot in
    the cell's corner) or None for the cells that touch the stop. ``robust_col``: cells
    where it is false are greyed and cross-hatched (absent column: none). Legends: the
    motion types present (abbreviation in brackets), then the markers.
    """
    if contact_mark not in ("hatch", "dot", None):
        raise ValueError(f"contact_mark {contact_mark!r}; allowed 'hatch', 'dot', None")
    g = regime_grid(variants, x, y, case, motion_col, group_high, contact_col, robust_col)
    dense = max(len(g.xs), len(g.ys)) > DENSE
    labels = not dense if labels is None else labels
    with plt.rc_context({**RC, "hatch.linewidth": 0.6}):
        if fig is None:
            fig, ax = new_figure(size=(6.2, 3.9))
        else:
            ax = fig.axes[0]
        draw_cells(ax, g, dense, labels)
        draw_marks(ax, g, contact_mark, boundary)
        if labels:
            _cell_text(ax, g, contact_mark)
        label_axes(ax, g, x, y)
        name = case if case is not None else (
            variants["case"].iloc[0] if "case" in variants else None)
        ax.set_title(f"Motion regimes{', ' + case_name(name) if name is not None else ''}")
        _legends(ax, g, contact_mark, boundary)
        fig.tight_layout()
    return fig


def draw_cells(ax, g: RegimeGrid, dense: bool, labels: bool) -> None:
    cmap = ListedColormap([MOTION_COLOURS[c] for c in g.order])
    norm = BoundaryNorm(np.arange(len(g.order) + 1) - 0.5, len(g.order))
    ex, ey = np.arange(len(g.xs) + 1) - 0.5, np.arange(len(g.ys) + 1) - 0.5
    ax.pcolormesh(ex, ey, np.ma.masked_less(g.code, 0), cmap=cmap, norm=norm,
                  edgecolors="none" if dense else "white", linewidth=0.6)
    ax.set_facecolor("white")
    missing = np.nonzero(g.code < 0)
    _overlay(ax, missing, facecolor=MISSING_COLOUR, edgecolor="#bbbbbb", hatch="xx")
    if labels:
        for j, i in zip(*missing, strict=True):
            ax.text(i, j, "n/c", ha="center", va="center", fontsize=6.5, color="0.4")


def _overlay(ax, cells, **style) -> None:
    """The cells (j, i) of ``cells`` (np.nonzero's rows and columns, row by row) hatched, as
    one collection of one rectangle per run of neighbouring cells in a row: an atlas has
    thousands of cells to mark (a million-cell one, hundreds of thousands), and a patch
    each took seconds to add and minutes to draw."""
    j, i = (np.asarray(a) for a in cells)
    if len(j):
        start = np.r_[True, (j[1:] != j[:-1]) | (i[1:] != i[:-1] + 1)]
        first = np.flatnonzero(start)
        length = np.diff(np.r_[first, len(j)])
        runs = [Rectangle((i[k] - 0.5, j[k] - 0.5), n, 1)
                for k, n in zip(first, length, strict=True)]
        ax.add_collection(PatchCollection(runs, lw=0, **style), autolim=False)


def draw_marks(ax, g: RegimeGrid, contact_mark, boundary: bool) -> None:
    """Contact hatching or dots, the not-robust cross-hatching, the rub boundary."""
    touch = np.nonzero(g.contact & (g.code >= 0))
    if contact_mark == "hatch":
        _overlay(ax, touch, facecolor="none", edgecolor=(1, 1, 1, 0.55), hatch="////")
    elif contact_mark == "dot":
        ax.plot(touch[1] + 0.33, touch[0] + 0.3, "o", ms=3, color="k", mec="w", mew=0.5)
    _overlay(ax, np.nonzero(g.shaky & (g.code >= 0)), facecolor=(0.5, 0.5, 0.5, 0.55),
             edgecolor=(0, 0, 0, 0.7), hatch="xxx")
    if boundary:
        _boundary(ax, g.contact, g.code >= 0)
    j, i = np.nonzero(g.computed)
    if len(j):  # an adaptive map: the cells computed (dense where it was refined)
        ax.add_collection(PatchCollection(
            [Rectangle((a - 0.5, b - 0.5), 1, 1) for b, a in zip(j, i, strict=True)],
            facecolor="none", **REFINED_STYLE), autolim=False)


def _cell_text(ax, g: RegimeGrid, contact_mark) -> None:
    for (j, i), c in np.ndenumerate(g.code):
        if c >= 0:
            ax.text(i, j, motion_abbreviation(g.labels[j, i]), ha="center", va="center",
                    fontsize=7 if len(g.xs) <= 14 else 5.5, color=_ink(g.order[c]),
                    bbox=dict(boxstyle="round,pad=0.12", fc=MOTION_COLOURS[g.order[c]],
                              ec="none", alpha=0.8) if contact_mark == "hatch" else None)


def label_axes(ax, g: RegimeGrid, x: str, y: str) -> None:
    for axis, vals, col, most in ((ax.xaxis, g.xs, x, 13), (ax.yaxis, g.ys, y, 11)):
        if len(vals) <= TICK_EVERY_CELL:
            axis.set_ticks(np.arange(len(vals)), tick_labels(vals, col))
            _thin(axis, len(vals), most=most)
        else:  # a tick at the labelled cells only (a mark a cell would be a solid bar)
            step = int(np.ceil(len(vals) / (most - 4)))  # (their labels run longer)
            at = np.arange(0, len(vals), step)
            axis.set_ticks(at, tick_labels(vals[at], col))
    ax.set_xlim(-0.5, len(g.xs) - 0.5)
    ax.set_ylim(-0.5, len(g.ys) - 0.5)
    ax.grid(False)
    ax.tick_params(length=2)
    ax.set_xlabel(sweep_label(x))
    ax.set_ylabel(sweep_label(y))


def _legends(ax, g: RegimeGrid, contact_mark, boundary: bool) -> None:
    """The motion types present, then the markers that appear."""
    handles = [Patch(facecolor=MOTION_COLOURS[c], edgecolor="none", label=legend_text(c))
               for c in g.present]
    leg = ax.legend(handles=handles, title="Motion", loc="upper left",
                    bbox_to_anchor=(1.02, 1.0), borderaxespad=0, frameon=False)
    known = g.code >= 0
    extra = []
    if contact_mark == "hatch" and g.contact.any():
        extra.append(Patch(facecolor="0.45", edgecolor=(1, 1, 1, 0.8), hatch="////",
                           label="rotor touches\nthe stop"))
    elif contact_mark == "dot" and g.contact.any():
        extra.append(Line2D([], [], ls="none", marker="o", ms=3, color="k",
                            label="rotor touches\nthe stop"))
    if boundary and g.contact.any() and (~g.contact & known).any():
        extra.append(Line2D([], [], color="k", lw=2.0, label="rub boundary"))
    if (g.shaky & known).any():
        extra.append(Patch(facecolor=(0.5, 0.5, 0.5, 0.55), edgecolor=(0, 0, 0, 0.7),
                           hatch="xxx", label="label not robust\n(half step or\nnudged start"
                                              " differs)"))
    if (~known).any():
        extra.append(Patch(facecolor=MISSING_COLOUR, edgecolor="#bbbbbb", hatch="xx",
                           label="not computed"))
    if g.computed.any():
        extra.append(refined_patch())
    if extra:
        ax.add_artist(leg)
        ax.legend(handles=extra, loc="lower left", bbox_to_anchor=(1.02, 0.0),
                  borderaxespad=0, frameon=False)


def refined_patch() -> Patch:
    """The legend entry of an adaptive map's outlines."""
    return Patch(facecolor="white", edgecolor=REFINED_STYLE["edgecolor"], linewidth=0.6,
                 label="computed here\n(others filled\nfrom the smallest\ncomputed cell\n"
                       "covering them)")


def legend_text(category: str) -> str:
    """'chaotic' -> 'chaotic (CH)'; 'P1' stays 'P1'."""
    short = motion_abbreviation(category)
    return category if short == category else f"{category} ({short})"


def _ink(category: str) -> str:
    r, g, b = to_rgb(MOTION_COLOURS[category])
    return "black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.55 else "white"


def _thin(axis, n: int, most: int = 13) -> None:
    """Label every k-th tick only when there are more than ``most``."""
    if n > most:
        step = int(np.ceil(n / most))
        for k, t in enumerate(axis.get_ticklabels()):
            t.set_visible(k % step == 0)


def boundary_segments(contact: np.ndarray, known: np.ndarray) -> list:
    """The rub boundary of a (y, x) grid of cells in cell-index coordinates (cell (j, i)
    spans i +- 0.5, j +- 0.5): one segment ((x0, y0), (x1, y1)) between each pair of
    neighbouring computed cells that differ in ``contact``."""
    c = np.where(known, contact, np.nan)
    j, i = np.nonzero(np.abs(np.diff(c, axis=1)) == 1)  # between (j, i) and (j, i + 1)
    segs = [((a + 0.5, b - 0.5), (a + 0.5, b + 0.5)) for b, a in zip(j, i, strict=True)]
    j, i = np.nonzero(np.abs(np.diff(c, axis=0)) == 1)  # between (j, i) and (j + 1, i)
    segs += [((a - 0.5, b + 0.5), (a + 0.5, b + 0.5)) for b, a in zip(j, i, strict=True)]
    return segs


def _boundary(ax, contact: np.ndarray, known: np.ndarray) -> None:
    """Thick segments between neighbouring computed cells that differ in ``contact``."""
    segs = boundary_segments(contact, known)
    if segs:  # one collection: a dense atlas's boundary has thousands of segments
        ax.add_collection(LineCollection(segs, colors="k", linewidths=2.0,
                                         capstyle="projecting"), autolim=False)
