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
``ensemble.verify``) are greyed and cross-hatched in black, so that a reader sees which cells
of the map are claims and which are not.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.colors import BoundaryNorm, ListedColormap, to_rgb
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle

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


DENSE = 15  # cells a side above which the cells carry no text and no white edges


def _ticks(vals: np.ndarray, col: str) -> list[str]:
    k = sweep_factor(col)
    return ["∞" if np.isinf(v) else f"{v * k:.3g}" for v in vals]


def regime_map(variants: pd.DataFrame, x: str = "gamma", y: str = "kappa",
               case: str | None = None, motion_col: str = "motion", group_high: bool = True,
               contact_col: str = "rub_contact", contact_mark: str | None = "hatch",
               boundary: bool = True, labels: bool | None = None,
               robust_col: str = "label_robust", fig=None):
    """Cells of the (``x``, ``y``) grid coloured by motion type, for one ``case``.

    The axes are categorical (one column / row per distinct value, ticks at the values, in
    the axis units of :func:`~.waveforms.sweep_label`), so unevenly spaced or infinite values
    (delta_1 = inf) are drawn as equal cells. ``labels``: the abbreviated motion in each
    cell (readable in grey-scale print; default: only on grids of at most DENSE cells a
    side, where the text still fits). ``contact_mark``: 'hatch', 'dot' (a black dot in
    the cell's corner) or None for the cells that touch the stop. ``robust_col``: cells
    where it is false are greyed and cross-hatched (absent column: none). Legends: the
    motion types present (abbreviation in brackets), then the markers.
    """
    v = variants
    if case is not None:
        v = v[v["case"] == case]
    elif "case" in v and v["case"].nunique() > 1:
        raise ValueError(f"several cases {list(v['case'].unique())}: pass case=")
    if v.duplicated([x, y]).any():
        raise ValueError(f"several variants share an ({x}, {y}) point: filter the table")
    xs, ys = np.sort(v[x].unique()), np.sort(v[y].unique())
    dense = max(len(xs), len(ys)) > DENSE
    labels = not dense if labels is None else labels
    ix = pd.Index(xs).get_indexer(v[x])
    iy = pd.Index(ys).get_indexer(v[y])
    order = category_order(group_high)
    cats = [motion_category(m, group_high) for m in v[motion_col]]
    code = np.full((len(ys), len(xs)), -1)
    code[iy, ix] = [order.index(c) if c is not None else -1 for c in cats]
    contact = np.zeros_like(code, dtype=bool)
    if contact_col in v:
        contact[iy, ix] = v[contact_col].fillna(False).astype(bool).to_numpy()
    shaky = np.zeros_like(code, dtype=bool)
    if robust_col in v:
        shaky[iy, ix] = ~v[robust_col].fillna(True).astype(bool).to_numpy()
    present = [c for c in order if c in cats]
    with plt.rc_context({**RC, "hatch.linewidth": 0.6}):
        if fig is None:
            fig, ax = new_figure(size=(6.2, 3.9))
        else:
            ax = fig.axes[0]
        cmap = ListedColormap([MOTION_COLOURS[c] for c in order])
        norm = BoundaryNorm(np.arange(len(order) + 1) - 0.5, len(order))
        ex, ey = np.arange(len(xs) + 1) - 0.5, np.arange(len(ys) + 1) - 0.5
        ax.pcolormesh(ex, ey, np.ma.masked_less(code, 0), cmap=cmap, norm=norm,
                      edgecolors="none" if dense else "white", linewidth=0.6)
        ax.set_facecolor("white")
        for j, i in zip(*np.nonzero(code < 0), strict=True):
            ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor=MISSING_COLOUR,
                                   edgecolor="#bbbbbb", hatch="xx", lw=0))
            if labels:
                ax.text(i, j, "n/c", ha="center", va="center", fontsize=6.5, color="0.4")
        touch = np.nonzero(contact & (code >= 0))
        if contact_mark == "hatch":
            for j, i in zip(*touch, strict=True):
                ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, fill=False, hatch="////",
                                       edgecolor=(1, 1, 1, 0.55), lw=0))
        elif contact_mark == "dot":
            ax.plot(touch[1] + 0.33, touch[0] + 0.3, "o", ms=3, color="k", mec="w", mew=0.5)
        elif contact_mark is not None:
            raise ValueError(f"contact_mark {contact_mark!r}; allowed 'hatch', 'dot', None")
        for j, i in zip(*np.nonzero(shaky & (code >= 0)), strict=True):
            ax.add_patch(Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor=(0.5, 0.5, 0.5, 0.55),
                                   hatch="xxx", edgecolor=(0, 0, 0, 0.7), lw=0))
        if boundary:
            _boundary(ax, contact, code >= 0)
        if labels:
            for (j, i), c in np.ndenumerate(code):
                if c >= 0:
                    lab = v[motion_col].iloc[np.flatnonzero((ix == i) & (iy == j))[0]]
                    ax.text(i, j, motion_abbreviation(lab), ha="center", va="center",
                            fontsize=7 if len(xs) <= 14 else 5.5, color=_ink(order[c]),
                            bbox=dict(boxstyle="round,pad=0.12", fc=MOTION_COLOURS[order[c]],
                                      ec="none", alpha=0.8) if contact_mark == "hatch" else None)
        ax.set_xticks(np.arange(len(xs)), _ticks(xs, x))
        ax.set_yticks(np.arange(len(ys)), _ticks(ys, y))
        _thin(ax.xaxis, len(xs))
        _thin(ax.yaxis, len(ys), most=11)
        ax.set_xlim(ex[0], ex[-1])
        ax.set_ylim(ey[0], ey[-1])
        ax.grid(False)
        ax.tick_params(length=2)
        ax.set_xlabel(sweep_label(x))
        ax.set_ylabel(sweep_label(y))
        name = case if case is not None else (v["case"].iloc[0] if "case" in v else None)
        ax.set_title(f"Motion regimes{', ' + case_name(name) if name is not None else ''}")
        handles = [Patch(facecolor=MOTION_COLOURS[c], edgecolor="none", label=_legend_label(c))
                   for c in present]
        leg = ax.legend(handles=handles, title="Motion", loc="upper left",
                        bbox_to_anchor=(1.02, 1.0), borderaxespad=0, frameon=False)
        extra = []
        if contact_mark == "hatch" and contact.any():
            extra.append(Patch(facecolor="0.45", edgecolor=(1, 1, 1, 0.8), hatch="////",
                               label="rotor touches\nthe stop"))
        elif contact_mark == "dot" and contact.any():
            extra.append(Line2D([], [], ls="none", marker="o", ms=3, color="k",
                                label="rotor touches\nthe stop"))
        if boundary and contact.any() and (~contact & (code >= 0)).any():
            extra.append(Line2D([], [], color="k", lw=2.0, label="rub boundary"))
        if (shaky & (code >= 0)).any():
            extra.append(Patch(facecolor=(0.5, 0.5, 0.5, 0.55), edgecolor=(0, 0, 0, 0.7),
                               hatch="xxx", label="label not robust\n(half step or\nnudged "
                                                  "start differs)"))
        if (code < 0).any():
            extra.append(Patch(facecolor=MISSING_COLOUR, edgecolor="#bbbbbb", hatch="xx",
                               label="not computed"))
        if extra:
            ax.add_artist(leg)
            ax.legend(handles=extra, loc="lower left", bbox_to_anchor=(1.02, 0.0),
                      borderaxespad=0, frameon=False)
        fig.tight_layout()
    return fig


def _legend_label(category: str) -> str:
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


def _boundary(ax, contact: np.ndarray, known: np.ndarray) -> None:
    """Thick segments between neighbouring computed cells that differ in ``contact``."""
    ny, nx = contact.shape
    c = np.where(known, contact, np.nan)
    kw = dict(color="k", lw=2.0, solid_capstyle="projecting")
    for j, i in zip(*np.nonzero(np.abs(np.diff(c, axis=1)) == 1), strict=True):
        ax.plot([i + 0.5, i + 0.5], [j - 0.5, j + 0.5], **kw)  # between (j, i) and (j, i+1)
    for j, i in zip(*np.nonzero(np.abs(np.diff(c, axis=0)) == 1), strict=True):
        ax.plot([i - 0.5, i + 0.5], [j + 0.5, j + 0.5], **kw)  # between (j, i) and (j+1, i)
