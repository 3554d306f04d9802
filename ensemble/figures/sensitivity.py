"""Sensitivity figures: index bars with confidence intervals, the Morris mu*-sigma plane, and
scatter plots of each output against each sampled parameter, coloured by regime.

Each figure shows one copy of the design (one case at one set of fixed axis values, e.g. the
coupled fault at gamma = 3); ``group`` names it in the title.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib.patches import Patch
from matplotlib.ticker import NullFormatter

from ..analysis.design import Design
from ..analysis.sensitivity import output_label, outputs
from .regime import MOTION_COLOURS, category_order, motion_category
from .style import new_figure
from .waveforms import SWEEP_SHORT, case_name, sweep_factor

BAR_COLOURS = {"S1": "#1f77b4", "ST": "#ff7f0e", "mu_star": "#2ca02c", "pawn": "#9467bd"}
BAR_LABELS = {"S1": "first order $S_1$", "ST": "total $S_T$", "mu_star": r"$\mu^*$ / max",
              "pawn": "PAWN (median KS)"}
UNTRUSTED_HATCH = "////"  # bars of indices that are not trusted (ensemble.analysis.sensitivity)
# What each design's bars show (figure titles and report captions).
METHOD_INDICES = {"sobol": "Sobol first-order (S1) and total (ST) indices",
                  "morris": "Morris mu* (normalised by the largest)",
                  "lhs": "first-order indices (RBD-FAST)",
                  "random": "first-order indices (RBD-FAST)"}


def group_title(group: dict) -> str:
    """'coupled fault, gamma = 3' from {'case': 'coupled', 'gamma': 3.0}."""
    parts = [case_name(group["case"])] if "case" in group else []
    for k, v in group.items():
        if k != "case":
            sym, unit = SWEEP_SHORT.get(k, (k, ""))
            parts.append(f"{sym} = {float(v) * sweep_factor(k):g}{unit}")
    return ", ".join(parts)


def _select(table: pd.DataFrame, group: dict) -> pd.DataFrame:
    t = table
    for k, v in group.items():
        t = t[np.isclose(t[k].astype(float), float(v))] if k != "case" else t[t[k] == v]
    return t


def _param_label(name: str) -> str:
    return SWEEP_SHORT.get(name, (name, ""))[0]


def _panels(n: int, ncols: int = 5, size=(2.4, 2.2)):
    nrows = -(-n // ncols)
    ncols = min(n, ncols)
    fig, axes = new_figure(nrows, ncols, size=(size[0] * ncols, size[1] * nrows + 0.6),
                           squeeze=False)
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    return fig, axes.flat


def index_bars(table: pd.DataFrame, group: dict, design: Design):
    """One panel per output: S1 and ST (Sobol), S1 (LHS / random) or mu* normalised by its
    largest (Morris), and PAWN where the output has it, per parameter, with the 95 %
    bootstrap interval as error bars; an index that is not trusted (too wide an interval,
    or outside [0, 1] beyond it) is drawn pale and hatched."""
    t = _select(table, group)
    cols = ["mu_star"] if design.method == "morris" else (
        ["S1", "ST"] if design.method == "sobol" else ["S1"])
    if "pawn" in t and t["pawn"].notna().any():
        cols = [*cols, "pawn"]
    every = list(dict.fromkeys(t.output))
    names = [n for n in every if t[t.output == n][cols[0]].notna().any()]
    empty = {n: t[t.output == n].note.iloc[0] for n in every if n not in names}
    fig, axes = _panels(max(len(names), 1))
    params = design.names
    x = np.arange(len(params))
    width = 0.8 / len(cols)
    for ax, name in zip(axes, names, strict=False):
        o = t[t.output == name].set_index("parameter").reindex(params)
        scale = 1.0
        if design.method == "morris":
            top = o["mu_star"].max()
            scale = 1.0 / top if np.isfinite(top) and top > 0 else 1.0
        for k, col in enumerate(cols):
            conf = o["mu_star_conf" if col == "mu_star" else f"{col}_conf"] * scale
            flag = f"{col}_trusted"
            ok = (o[flag].fillna(False).astype(bool).to_numpy() if flag in o
                  else np.ones(len(o), dtype=bool))
            bars = ax.bar(x + (k - (len(cols) - 1) / 2) * width, o[col] * scale, width,
                          yerr=conf, capsize=2, color=BAR_COLOURS[col], ecolor="#333333",
                          error_kw={"linewidth": 0.8}, label=BAR_LABELS[col])
            shown = np.isfinite(o[col].to_numpy(float))
            for bar, trusted, drawn in zip(bars, ok, shown, strict=True):
                if drawn and not trusted:
                    bar.set_alpha(0.45)
                    bar.set_hatch(UNTRUSTED_HATCH)
                    bar.set_edgecolor("#333333")
        ax.set_xticks(x, [_param_label(p) for p in params], rotation=45, ha="right")
        ax.set_title(output_label(name, o["unit"].iloc[0]))
        ax.axhline(0, color="k", linewidth=0.6)
        ax.set_ylim(min(-0.05, ax.get_ylim()[0]), max(1.05, ax.get_ylim()[1]))
        ax.grid(axis="x", visible=False)
    axes[0].set_ylabel("index (-)")
    handles = [Patch(facecolor=BAR_COLOURS[c], label=BAR_LABELS[c]) for c in cols]
    if any(f"{c}_trusted" in t and not t[f"{c}_trusted"].all() for c in cols):
        handles.append(Patch(facecolor="white", edgecolor="#333333", hatch=UNTRUSTED_HATCH,
                             label="not trusted"))
    axes[0].legend(handles=handles, loc="upper left", fontsize=7.5)
    fig.suptitle(f"{METHOD_INDICES[design.method]}, {group_title(group)}; error bars: 95 % "
                 f"bootstrap interval, {int(t.n_used.max())} runs", y=1.0)
    fig.tight_layout()
    if empty:  # outputs without indices, and why
        why = "; ".join(f"{output_label(n, t[t.output == n].unit.iloc[0])}: {note}"
                        for n, note in empty.items())
        fig.text(0.01, -0.01, f"No indices: {why}.", fontsize=7.5, color="0.3", va="top",
                 wrap=True)
    return fig


def morris_plane(table: pd.DataFrame, group: dict, design: Design):
    """mu* against sigma per output (Morris designs): parameters far from the origin matter;
    above the line sigma = mu* they act through interactions or non-linearly."""
    t = _select(table, group)
    names = [n for n in dict.fromkeys(t.output) if t[t.output == n].mu_star.notna().any()]
    fig, axes = _panels(max(len(names), 1))
    for ax, name in zip(axes, names, strict=False):
        o = t[t.output == name]
        ax.scatter(o.mu_star, o.sigma, s=18, color="#1f77b4", zorder=3)
        for _, r in o.iterrows():
            ax.annotate(_param_label(r.parameter), (r.mu_star, r.sigma), fontsize=7,
                        xytext=(3, 2), textcoords="offset points")
        top = float(np.nanmax([o.mu_star.max(), o.sigma.max(), 1e-300]))
        line = np.array([0, 1.1 * top])
        ax.plot(line, line, "--", color="#888888", linewidth=0.8, label=r"$\sigma = \mu^*$")
        ax.set_xlim(0, 1.1 * top)
        ax.set_ylim(0, 1.1 * top)
        unit = o.unit.iloc[0]
        ax.set_title(output_label(name, unit))
        ax.set_xlabel(r"$\mu^*$" + ("" if unit in ("-", "0/1") else f" ({unit})"))
    axes[0].set_ylabel(r"$\sigma$")
    axes[0].legend(loc="upper left", fontsize=7.5)
    fig.suptitle(f"Morris screening, {group_title(group)} "
                 f"({design.n} trajectories, {design.levels} levels)", y=1.0)
    fig.tight_layout()
    return fig


def scatter_grid(variants: pd.DataFrame, group: dict, design: Design):
    """Each numeric output (rows) against each sampled parameter (columns), one dot a run,
    coloured by its motion type (the regime map's colours)."""
    v = _select(variants, group)
    outs = {k: val for k, val in outputs(v).items()
            if val[1] != "0/1" and np.isfinite(val[0]).any()}
    params = design.names
    fig, axes = new_figure(len(outs), len(params), size=(1.75 * len(params) + 1.2,
                                                          1.45 * len(outs) + 0.8),
                           squeeze=False, sharex="col", sharey="row")
    cats = v.motion.map(motion_category).fillna("other")
    colours = cats.map(MOTION_COLOURS).to_numpy()
    for i, (name, (y, unit)) in enumerate(outs.items()):
        for j, p in enumerate(params):
            ax = axes[i, j]
            ax.scatter(v[p].to_numpy(float) * sweep_factor(p), y, s=6, c=colours,
                       linewidths=0, rasterized=True)
            if design.ranges[j].scale == "log":
                ax.set_xscale("log")
                ax.xaxis.set_minor_formatter(NullFormatter())
            if j == 0:
                ax.set_ylabel(output_label(name, unit), fontsize=8)
            if i == len(outs) - 1:
                sym, unit = SWEEP_SHORT.get(p, (p, ""))
                unit = unit.strip()
                ax.set_xlabel(f"{sym} ({unit})" if unit and unit != "x" else sym, fontsize=9)
            ax.tick_params(labelsize=7)
    present = [c for c in category_order() if c in set(cats)]
    handles = [Patch(color=MOTION_COLOURS[c], label=c) for c in present]
    fig.tight_layout(rect=(0, 0, 1, 0.93))
    fig.legend(handles=handles, loc="lower center", ncol=min(len(present), 8), fontsize=8,
               bbox_to_anchor=(0.5, 0.935), frameon=False)
    fig.suptitle(f"Outputs against the sampled parameters, {group_title(group)} (colour: "
                 "motion type)", y=0.995)
    return fig


def convergence(conv: pd.DataFrame, group: dict, design: Design, outs: list[str]):
    """Each watched output's leading indices (S1 and ST of the parameters that lead it at
    the last wave) against the base sample N, with their 95 % intervals as bands, and the
    target half-width about the last estimate."""
    from ..study.sequential import leading

    c = _select(conv, group)
    names = [o for o in outs if c[c.output == o].ST.notna().any()]
    fig, axes = _panels(max(len(names), 1), ncols=3, size=(3.3, 2.6))
    last_n = c.n_base.max()
    for ax, name in zip(axes, names, strict=False):
        o = c[c.output == name]
        last = o[o.n_base == last_n]
        lead = last.parameter[leading(last)].tolist()
        for k, p in enumerate(lead):
            r = o[o.parameter == p].sort_values("n_base")
            colour = f"C{k}"
            for col, style in (("S1", "--"), ("ST", "-")):
                ax.plot(r.n_base, r[col], style, color=colour, marker="o", ms=3,
                        label=f"{_param_label(p)} {col[0]}$_{col[1]}$")
                ax.fill_between(r.n_base, r[col] - r[f"{col}_conf"], r[col] + r[f"{col}_conf"],
                                color=colour, alpha=0.12, linewidth=0)
        ax.set_xscale("log", base=2)
        ax.set_xticks(sorted(o.n_base.unique()), [str(int(n)) for n in sorted(o.n_base.unique())])
        ax.set_title(output_label(name, o.unit.iloc[0]))
        ax.set_xlabel("base sample N")
        ax.axhline(0, color="k", linewidth=0.6)
        ax.legend(fontsize=6.5, loc="best")
    axes[0].set_ylabel("index (-)")
    fig.suptitle(f"Leading Sobol indices against N, {group_title(group)}; bands: 95 % "
                 f"interval, target half-width {design.target_halfwidth:g}", y=1.0)
    fig.tight_layout()
    return fig
