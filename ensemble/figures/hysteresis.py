"""Continuation figures: run-up and run-down drawn apart, with the jumps between them.

``hysteresis_figure``: peak-to-peak amplitude against the continued axis, run-up solid with
upward triangles, run-down dashed with downward ones, the stretches where they differ
shaded and the jumps that bound them drawn as arrows; one panel per chain (case and the
values of the other axes). ``bifurcation_updown``: the Poincare samples
of both directions, run-up filled and run-down open, side by side at each value.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ..study.continuation import chain_keys, hysteresis
from .bifurcation import dof_axis
from .style import new_figure
from .waveforms import SWEEP_SHORT, case_name, dof_label, sweep_factor, sweep_label

STYLES = {"up": dict(color="#1f5fa8", ls="-", marker="^", label="run-up"),
          "down": dict(color="#c0392b", ls="--", marker="v", label="run-down")}


def chain_title(key: dict) -> str:
    parts = [case_name(key["case"])]
    pedestal = ("kappa", "k_b1", "c_b1", "k_b2", "delta_1")  # no say in a single rub
    for k, v in key.items():
        if k != "case" and not (key["case"] == "rub" and k in pedestal):
            sym, unit = SWEEP_SHORT.get(k, (k, ""))
            parts.append(f"{sym} = {float(v) * sweep_factor(k):g}{unit}")
    return ", ".join(parts)


def _chain_panels(variants: pd.DataFrame, axis: str, axes, keys):
    """A figure with one panel per chain: (fig, [(ax, chain key as a dict, its rows)])."""
    keys = list(keys) if keys else chain_keys(variants, axis, list(axes))
    groups = list(variants.groupby(keys, sort=True))
    fig, grid = new_figure(len(groups), 1, size=(6.2, 2.6 * len(groups) + 0.9),
                           squeeze=False, sharex=True)
    return fig, [(ax, dict(zip(keys, key if isinstance(key, tuple) else (key,),
                               strict=True)), g) for ax, (key, g) in zip(grid[:, 0], groups,
                                                                        strict=True)]


def hysteresis_figure(variants: pd.DataFrame, jumps: pd.DataFrame, axis: str = "gamma",  # noqa: PLR0913
                      axes=(), dof: str | None = None, keys=None):
    """pp of ``dof`` (default: y at the rub node; µm) against ``axis``, up and down."""
    from ..model.channels import Channels

    dof = Channels.of_table(variants).rub_y if dof is None else dof
    fig, chains = _chain_panels(variants, axis, axes, keys)
    k = sweep_factor(axis)
    pp = f"pp_{dof}_m"
    for ax, key, g in chains:
        for direction in ("up", "down"):
            d = g[g.direction == direction].sort_values(axis)
            st = STYLES[direction]
            ax.plot(d[axis] * k, d[pp] * 1e6, ms=4, lw=1.2, mfc="white" if direction == "down"
                    else st["color"], **st)
        band = hysteresis(g, axis, list(key), pp).sort_values(axis)
        apart = band.amplitude_differs.to_numpy()
        xs = band[axis].to_numpy(float) * k
        for i in np.flatnonzero(apart):  # the stretches where two motions coexist
            lo = xs[i] - 0.5 * (xs[i] - xs[i - 1] if i else 0.0)
            hi = xs[i] + 0.5 * (xs[i + 1] - xs[i] if i + 1 < len(xs) else 0.0)
            ax.axvspan(lo, hi, color="#f3d9a4", alpha=0.6, lw=0, zorder=0)
        j = jumps
        for c, v in key.items():
            j = j[j[c] == v] if c == "case" else j[np.isclose(j[c], v)]
        if "hysteresis" in j:
            j = j[j.hysteresis.astype(bool)]
        for r in j[j.kind.str.contains("amplitude")].itertuples():
            x = 0.5 * (getattr(r, f"from_{axis}") + getattr(r, f"to_{axis}")) * k
            y0, y1 = getattr(r, f"from_{pp}") * 1e6, getattr(r, f"to_{pp}") * 1e6
            ax.annotate("", (x, y1), (x, y0), arrowprops=dict(
                arrowstyle="-|>", color=STYLES[r.direction]["color"], lw=1.4,
                shrinkA=0, shrinkB=0))
        ax.set_title(chain_title(key), loc="left")
        ax.set_ylabel(f"pp of {dof_label(dof)} (µm)")
    first, last = chains[0][0], chains[-1][0]
    first.plot([], [], color="0.3", lw=0, marker=r"$\uparrow$", ms=8, label="jump")
    first.fill_between([], [], color="#f3d9a4", alpha=0.6, label="up and down differ")
    first.legend(loc="best", fontsize=8)
    last.set_xlabel(sweep_label(axis))
    fig.suptitle("Run-up and run-down (each point starts where the previous one ended)",
                 fontsize=10)
    fig.tight_layout()
    return fig


def bifurcation_updown(variants: pd.DataFrame, poincare: pd.DataFrame, axis: str = "gamma",  # noqa: PLR0913
                       axes=(), dof: str | None = None, keys=None):
    """Poincare samples of ``dof`` against ``axis``: run-up filled, run-down open."""
    from ..model.channels import Channels

    dof = Channels.of_table(variants).rub_y if dof is None else dof
    fig, chains = _chain_panels(variants, axis, axes, keys)
    k = sweep_factor(axis)
    ylab, yk = dof_axis(dof)
    vals = np.sort(variants[axis].unique()) * k
    dx = 0.15 * (np.min(np.diff(vals)) if len(vals) > 1 else 1.0)
    for ax, key, g in chains:
        for sign, direction in ((-1, "up"), (1, "down")):
            ids = g[g.direction == direction][["variant_id", axis]]
            p = poincare.merge(ids, on="variant_id")
            st = STYLES[direction]
            ax.plot(p[axis] * k + sign * dx, p[dof] * yk, ls="none", marker="o", ms=2.6,
                    mew=0.6, color=st["color"], mfc=st["color"] if direction == "up"
                    else "none", label=st["label"], rasterized=len(p) > 2000)
        ax.set_title(chain_title(key), loc="left")
        ax.set_ylabel(ylab)
    chains[0][0].legend(loc="best", fontsize=8, markerscale=2)
    chains[-1][0].set_xlabel(sweep_label(axis))
    fig.suptitle(f"Bifurcation diagram of {dof_label(dof)}, run-up and run-down (Poincaré "
                 "section)", fontsize=10)
    fig.tight_layout()
    return fig
