"""Bifurcation diagram: once-per-revolution (Poincare) samples against a swept parameter.

Inputs: ``variants`` (variant_id, case, the swept column, optionally ``motion``) and
``poincare`` (long: variant_id, rev, the five output DOFs in m, v_* in m/s). Displacements are
plotted in µm, velocities in mm/s. A P-n motion shows n points per swept value, a
quasi-periodic or chaotic one a smear. Motion labels, when annotated, are abbreviated:
P1 ... P12, QP quasi-periodic, CH chaotic, TR transient, DIV diverged; a trailing '?' marks
a label that verification found not robust (``label_robust`` false: it changes at half the
step or from a nudged start).
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.transforms import blended_transform_factory

from ..engine.verify import not_robust
from ..model.channels import Channels
from .style import RC, new_figure
from .waveforms import CASE_COLOURS, case_name, dof_label, sweep_factor, sweep_label

ABBREVIATIONS = {"quasi-periodic": "QP", "chaotic": "CH", "transient": "TR",
                 "diverged": "DIV"}
MARKERS = {"rub": "o", "looseness": "s", "coupled": "^", "healthy": "D"}


def motion_abbreviation(motion) -> str:
    """'P3' stays 'P3'; 'quasi-periodic' -> 'QP', 'chaotic' -> 'CH', ...; missing -> ''."""
    if not isinstance(motion, str):
        return ""
    return ABBREVIATIONS.get(motion, motion)


def dof_axis(dof: str) -> tuple[str, float]:
    if dof.startswith("v_"):
        return f"Velocity {dof_label(dof[2:])}' (mm/s)", 1e3
    return f"Displacement {dof_label(dof)} (µm)", 1e6


# Many arguments on purpose: keyword drawing options with defaults.
def bifurcation_figure(  # noqa: PLR0913
        variants: pd.DataFrame, poincare: pd.DataFrame, dof: str | None = None,
        sweep: str = "gamma", cases=None, panels: bool = False,
        annotate: bool = True, motion_col: str = "motion",
        last: int | None = None, dodge: float = 0.12, markersize: float = 3.0,
        fig=None):
    """Poincare samples of ``dof`` (default: y at the rub node; µm, mm/s for ``v_*``)
    against ``sweep``.

    ``cases``: the cases to draw (default: all, in table order), one colour and marker each,
    overlaid with a sideways ``dodge`` (fraction of the smallest step of the swept value) or,
    with ``panels``, one panel per case sharing the axes. ``last``: only the last n samples
    per variant. ``annotate``: the motion label (column ``motion_col``) above each value.
    """
    cases = list(pd.unique(variants["case"])) if cases is None else list(cases)
    dof = Channels.of_table(variants).rub_y if dof is None else dof
    k = sweep_factor(sweep)
    ylab, yk = dof_axis(dof)
    cols = ["variant_id", "case", sweep] + ([motion_col] if motion_col in variants else [])
    shaky = not_robust(variants)
    pts = poincare.merge(variants[cols], on="variant_id", how="inner")
    if last is not None:
        pts = pts[pts["rev"] >= pts.groupby("variant_id")["rev"].transform("max") - last + 1]
    vals = np.sort(variants[sweep].unique()) * k
    step = np.min(np.diff(vals)) if len(vals) > 1 else 1.0
    with plt.rc_context(RC):
        n = len(cases) if panels else 1
        if fig is None:
            fig, axes = new_figure(n, 1, size=(6.0, 1.8 * n + 1.0 if panels else 4.2),
                                   sharex=True, sharey=True, squeeze=False)
            axes = list(axes[:, 0])
        else:
            axes = fig.axes[:n]
        for j, case in enumerate(cases):
            ax = axes[j if panels else 0]
            p = pts[pts["case"] == case]
            off = 0.0 if panels or len(cases) == 1 else (j - (len(cases) - 1) / 2) * dodge * step
            ax.plot(p[sweep] * k + off, p[dof] * yk, ls="none", marker=MARKERS.get(case, "o"),
                    ms=markersize, mew=0, alpha=0.8, color=CASE_COLOURS.get(case, f"C{j}"),
                    label=case_name(case), rasterized=len(p) > 2000)
            if annotate and motion_col in variants:
                row_j = 0 if panels else j
                _annotate(ax, variants[variants["case"] == case], shaky, sweep, k, off,
                          motion_col,
                          row_j, CASE_COLOURS.get(case, f"C{j}") if not panels else "0.15")
        for ax in axes:
            ax.set_ylabel(ylab)
            ax.set_xlim(vals[0] - 0.6 * step, vals[-1] + 0.6 * step)
        axes[-1].set_xlabel(sweep_label(sweep))
        rows = 1 if panels else len(cases)
        pad = 4 + (11 * rows if annotate and motion_col in variants else 0)
        if panels:
            for ax, case in zip(axes, cases, strict=True):
                ax.set_title(case_name(case), pad=pad, loc="left")
        else:
            axes[0].legend(loc="best", markerscale=1.8, framealpha=0.9)
        title = (f"Bifurcation diagram of {dof_label(dof.removeprefix('v_'))}"
                 f"{' velocity' if dof.startswith('v_') else ''} (Poincaré section, once per"
                 " revolution)")
        if panels:
            fig.suptitle(title, fontsize=10)
        else:
            axes[0].set_title(title, pad=pad)
        if annotate and motion_col in variants:
            used = {motion_abbreviation(m) for m in variants[motion_col]} & set(
                ABBREVIATIONS.values())
            names = {v: k for k, v in ABBREVIATIONS.items()}
            notes = [f"{a} {names[a]}" for a in ABBREVIATIONS.values() if a in used]
            if shaky.any():
                notes.append("? not robust (changes at half the step or from a nudged start)")
            if notes:
                note = ", ".join(notes)
                fig.text(0.99, 0.005, note, ha="right", va="bottom", fontsize=7, color="0.3")
        fig.tight_layout()
    return fig


# Labels closer than this share of the axis would overlap at print size: a dense sweep is
# labelled by runs of equal labels instead of value by value.
MIN_LABEL_SPACING = 0.03


# Keyword drawing options of the caller, passed through.
def _annotate(ax, rows: pd.DataFrame, shaky: pd.Series, sweep: str, k: float,  # noqa: PLR0913
              off: float, motion_col: str, j: int, colour) -> None:
    """Motion labels above the axes, one row of text per case (row j); '?' if not robust.
    Where the swept values stand closer than MIN_LABEL_SPACING of their range, a run of
    equal labels gets one, at its middle, and a run too close to the last labelled one
    none."""
    tr = blended_transform_factory(ax.transData, ax.transAxes)
    rows = rows.sort_values(sweep)
    xs = rows[sweep].to_numpy(float) * k + off
    texts = [motion_abbreviation(r[motion_col]) + ("?" if shaky[i] else "")
             for i, r in rows.iterrows()]
    span = xs.max() - xs.min() if len(xs) > 1 else 0.0
    dense = span > 0 and np.median(np.diff(xs)) < MIN_LABEL_SPACING * span
    if dense:
        runs, start = [], 0
        for i in range(1, len(xs) + 1):
            if i == len(xs) or texts[i] != texts[start]:
                runs.append(((xs[start] + xs[i - 1]) / 2, texts[start]))
                start = i
        labels, last = [], -np.inf
        for x, text in runs:
            if x - last >= MIN_LABEL_SPACING * span:
                labels.append((x, text))
                last = x
    else:
        labels = list(zip(xs, texts, strict=True))
    for x, text in labels:
        ax.annotate(text, (x, 1.0),
                    xycoords=tr, xytext=(0, 2 + 11 * j), textcoords="offset points",
                    ha="center", va="bottom", fontsize=6.5, color=colour,
                    annotation_clip=False)
