"""Figures of a calibration (``ensemble.calibration``), drawn from its tables.

- :func:`agreement_by_parameter`: matched target entries against each parameter, one panel
  a parameter, a dot a candidate (coloured by its wave), the best starred;
- :func:`entry_matrix`: the best candidates against every target entry, a cell coloured by
  match, with the candidate's label in it: which entries resist;
- :func:`best_against_target`: the best candidate's bifurcation diagram (its study rerun),
  one panel a case, with the source's labels and the model's above it.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter, NullFormatter
from matplotlib.transforms import blended_transform_factory

from ..model.channels import Channels
from .bifurcation import MARKERS, dof_axis, motion_abbreviation
from .style import RC, new_figure
from .waveforms import CASE_COLOURS, case_name, dof_label, sweep_factor, sweep_label

MATCH, MISS, UNCLEAR = "#4caf50", "#e57373", "#d9d9d9"
WAVE_COLOURS = ("#1f5fa8", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2")
CHANNEL_DOFS = {"rub node": "rub_y", "pedestal bearing": "bearing_y"}


def _abbrev(label) -> str:
    """A label as the figures print it: P3, QP, CH, TR, NC (never touches the stop)."""
    return motion_abbreviation(label).replace("no-contact", "NC")


def _axis_values(p, vals: pd.Series) -> tuple[np.ndarray, list | None]:
    """Plotted positions of a parameter's values (display unit; a choice: its index)."""
    if p.categorical:
        names = [str(c) for c in p.choices]
        return np.array([names.index(str(v)) for v in vals], dtype=float), names
    return vals.to_numpy(float) * p.display, None


def agreement_by_parameter(candidates: pd.DataFrame, parameters, entries: int,
                           best: int | None = None):
    """Matched clear entries (of ``entries``) against each parameter."""
    scored = candidates[candidates["feasible"] & candidates["matched"].notna()]
    n = len(parameters)
    cols = min(3, n)
    rows = -(-n // cols)
    rng = np.random.default_rng(0)
    jitter = rng.uniform(-0.18, 0.18, len(scored))
    with plt.rc_context(RC):
        fig, axes = new_figure(rows, cols, size=(3.0 * cols + 0.4, 2.5 * rows + 0.8),
                               sharey=True, squeeze=False)
        waves = sorted(scored["wave"].unique())
        for ax, p in zip(axes.flat, parameters, strict=False):
            x, names = _axis_values(p, scored[p.name])
            if names is not None:
                x = x + rng.uniform(-0.15, 0.15, len(x))
            for w in waves:
                on = (scored["wave"] == w).to_numpy()
                ax.plot(x[on], scored["matched"].to_numpy(float)[on] + jitter[on], "o",
                        ms=3.2, mew=0, alpha=0.75, color=WAVE_COLOURS[int(w) % 6],
                        label="design" if w == 0 else f"refinement {int(w)}")
            if best is not None and best in set(scored["candidate"]):
                b = scored[scored["candidate"] == best]
                bx, _ = _axis_values(p, b[p.name])
                ax.plot(bx, b["matched"], "*", ms=11, color="k", mfc="#ffd54f",
                        label="best", zorder=5)
            if names is not None:
                ax.set_xticks(range(len(names)), names)
                ax.set_xlim(-0.6, len(names) - 0.4)
            elif p.scale == "log":
                ax.set_xscale("log")
                ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
                ax.xaxis.set_minor_formatter(NullFormatter())
            ax.set_xlabel(p.label())
            ax.set_ylim(-0.6, entries + 0.6)
        for ax in axes[:, 0]:
            ax.set_ylabel(f"matched entries (of {entries})")
        for ax in list(axes.flat)[n:]:
            ax.set_visible(False)
        handles, labels = axes.flat[0].get_legend_handles_labels()
        fig.legend(handles, labels, loc="lower center", ncol=len(labels), frameon=False,
                   bbox_to_anchor=(0.5, 0.0))
        fig.suptitle("Agreement with the target against each parameter (a dot a feasible "
                     "candidate)", fontsize=10)
        fig.tight_layout(rect=(0, 0.06, 1, 1))
    return fig


def entry_matrix(labels: pd.DataFrame, ranked: pd.DataFrame, swept: str, top: int = 16):
    """The ``top`` best candidates (rows) against every target entry (columns, by case)."""
    ids = ranked["candidate"].head(top).tolist()
    lab = labels[labels["candidate"].isin(ids)]
    entries = lab.drop_duplicates(["case", swept])[["case", swept, "motion", "clear"]]
    order = {c: i for i, c in enumerate(pd.unique(entries["case"]))}
    entries = entries.sort_values(["case", swept], key=lambda s: s.map(order)
                                  if s.name == "case" else s).reset_index(drop=True)
    k = sweep_factor(swept)
    with plt.rc_context(RC):
        fig, ax = new_figure(1, 1, size=(max(6.0, 0.36 * len(entries) + 1.8),
                                         0.32 * (len(ids) + 1) + 1.6))
        ax.grid(False)
        for i, cid in enumerate(ids):
            row = lab[lab["candidate"] == cid].set_index(["case", swept])
            for j, e in entries.iterrows():
                r = row.loc[(e["case"], e[swept])]
                colour = UNCLEAR if not e["clear"] else MATCH if r["match"] else MISS
                ax.add_patch(plt.Rectangle((j, i + 1), 1, 1, color=colour, ec="white", lw=0.6))
                ax.text(j + 0.5, i + 1.5, _abbrev(r["label"]), ha="center", va="center",
                        fontsize=5.5)
        for j, e in entries.iterrows():
            ax.add_patch(plt.Rectangle((j, 0), 1, 1, color="#fff8e1", ec="white", lw=0.6))
            ax.text(j + 0.5, 0.5, _abbrev(e["motion"]), ha="center", va="center",
                    fontsize=5.5, weight="bold")
        ax.set_xlim(0, len(entries))
        ax.set_ylim(len(ids) + 1, 0)
        ax.set_yticks(np.arange(len(ids) + 1) + 0.5,
                      ["source"] + [f"#{c}" for c in ids], fontsize=7)
        ax.set_xticks(np.arange(len(entries)) + 0.5,
                      [f"{e[swept] * k:g}" for _, e in entries.iterrows()], fontsize=6.5)
        ax.set_xlabel(sweep_label(swept))
        tr = blended_transform_factory(ax.transData, ax.transAxes)
        for case in order:
            cols = entries.index[entries["case"] == case]
            ax.text((cols.min() + cols.max() + 1) / 2, 1.01, case_name(case), transform=tr,
                    ha="center", va="bottom", fontsize=8.5, color=CASE_COLOURS.get(case, "k"))
            if cols.min() > 0:
                ax.axvline(cols.min(), color="k", lw=1.2)
        ax.legend(handles=[Patch(color=MATCH, label="matches the source"),
                           Patch(color=MISS, label="differs"),
                           Patch(color=UNCLEAR, label="source unclear (not scored)")],
                  loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=3, frameon=False,
                  fontsize=7.5)
        ax.set_title("Labels of the best candidates at every target entry (NC: never "
                     "touches the stop)", pad=16)
        fig.tight_layout()
    return fig


def best_against_target(variants: pd.DataFrame, poincare: pd.DataFrame, labels: pd.DataFrame,
                        swept: str):
    """Bifurcation diagram of each case at its target channel, source and model labels."""
    ch = Channels.of_table(variants)
    cases = list(pd.unique(labels["case"]))
    k = sweep_factor(swept)
    with plt.rc_context(RC):
        fig, axes = new_figure(len(cases), 1, size=(6.4, 2.3 * len(cases) + 0.9),
                               sharex=True, squeeze=False)
        for ax, case in zip(axes[:, 0], cases, strict=True):
            lab = labels[labels["case"] == case]
            dof = getattr(ch, CHANNEL_DOFS.get(lab["channel"].iloc[0], "rub_y"))
            ylab, yk = dof_axis(dof)
            v = variants[variants["case"] == case][["variant_id", swept]]
            pts = poincare.merge(v, on="variant_id")
            ax.plot(pts[swept] * k, pts[dof] * yk, ls="none", marker=MARKERS.get(case, "o"),
                    ms=2.6, mew=0, alpha=0.8, color=CASE_COLOURS.get(case, "k"),
                    rasterized=len(pts) > 2000)
            ax.set_ylabel(ylab.replace("Displacement ", ""))
            tr = blended_transform_factory(ax.transData, ax.transAxes)
            for _, r in lab.iterrows():
                colour = "0.55" if not r["clear"] else ("#2e7d32" if r["match"] else "#c62828")
                for row, text in enumerate((r["label"], r["motion"])):  # source on top
                    ax.annotate(_abbrev(text),
                                (r[swept] * k, 1.0), xycoords=tr, xytext=(0, 2 + 10 * row),
                                textcoords="offset points", ha="center", va="bottom",
                                fontsize=6.3, color=colour, annotation_clip=False)
            ax.annotate("source\nmodel", (0.0, 1.0), xycoords="axes fraction",
                        xytext=(-4, 1), textcoords="offset points", ha="right", va="bottom",
                        fontsize=6.3, color="0.3", linespacing=1.25)
            matched = int(lab.loc[lab["clear"], "match"].sum())
            ax.set_title(f"{case_name(case)}: {dof_label(dof)}, {matched} of "
                         f"{int(lab['clear'].sum())} clear entries match", loc="left", pad=24,
                         fontsize=9)
        axes[-1, 0].set_xlabel(sweep_label(swept))
        fig.text(0.99, 0.005, "Labels: source (top) and model (below); green matches, red "
                 "differs, grey: the source is unclear. NC: never touches the stop, QP "
                 "quasi-periodic, CH chaotic, TR transient.", ha="right", va="bottom",
                 fontsize=6.5, color="0.3", wrap=True)
        fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig
