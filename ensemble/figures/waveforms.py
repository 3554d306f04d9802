"""Time waveforms, orbits, contact force and state: two cases overlaid at one swept value.

Inputs are the run's tables: ``variants`` (one row per variant: variant_id, case, the swept
columns, speed_rpm, looseness, liftoff_fraction, ...) and ``histories`` (long: variant_id,
t_s, the five output DOFs in m, F_N in N, state 1/2/3; names from the rotor's node numbers,
``ensemble.model.channels``). Time is shown in revolutions of the rotor,
counted from the start of the plotted window (``time_unit='rev'``), or in seconds of the
simulation clock (``time_unit='s'``). The plotted window is the last ``revs`` revolutions of
the recorded history (the steady state).

Also holds the labels shared by every figure module: case colours and names, axis labels of
the swept parameters.
"""

from __future__ import annotations

import re

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from ..model.channels import Channels
from .style import RC, new_figure

CASE_COLOURS = {"rub": "#1f5fa8", "looseness": "#2e8b57", "coupled": "#c0392b",
                "healthy": "#555555"}
CASE_NAMES = {"rub": "single rub", "looseness": "single looseness", "coupled": "coupled",
              "healthy": "healthy"}
CASE_STYLES = {"rub": "-", "looseness": "-", "coupled": "--", "healthy": ":"}
UM = 1e6  # m -> um

# swept column -> (axis label, factor from the table's SI value to the plotted unit)
SWEEP_AXES = {
    "gamma": (r"Speed ratio $\gamma = \Omega/\omega_{n1}$ (-)", 1.0),
    "speed_rpm": ("Spin speed (r/min)", 1.0),
    "kappa": (r"Bolt stiffness exponent $\kappa$ ($k_{b1} = 2\cdot10^{\kappa}$ N/m)", 1.0),
    "k_b1": (r"Lifted pedestal stiffness $k_{b1}$ (N/m)", 1.0),
    "c_b1": (r"Lifted pedestal damping $c_{b1}$ (N s/m)", 1.0),
    "delta_1": (r"Bolt clearance $\delta_1$ (mm)", 1e3),
    "gap": (r"Rub clearance $g_0$ (µm)", 1e6),
    "mu": (r"Friction coefficient $\mu$ (-)", 1.0),
    "unbalance_scale": ("Unbalance scale (-)", 1.0),
    "eps_N": (r"Contact stiffness $\varepsilon_N$ (N/m)", 1.0),
}
SWEEP_SHORT = {"gamma": (r"$\gamma$", ""), "speed_rpm": ("speed", " r/min"),
               "kappa": (r"$\kappa$", ""), "delta_1": (r"$\delta_1$", " mm"),
               "gap": ("$g_0$", " µm"), "mu": (r"$\mu$", ""), "k_b1": ("$k_{b1}$", " N/m"),
               "c_b1": ("$c_{b1}$", " N s/m"), "eps_N": (r"$\varepsilon_N$", " N/m"),
               "unbalance_scale": ("unbalance", "x")}

def dof_label(dof: str) -> str:
    """Math-text name of an output channel: 'y23' -> '$y_{23}$', 'y_p' -> '$y_p$'."""
    m = re.fullmatch(r"([yz])(\d+)", dof)
    if m:
        return f"${m.group(1)}_{{{m.group(2)}}}$"
    return "$y_p$" if dof == "y_p" else dof

STATE_TICKS = {1: "no contact", 2: "sliding", 3: "sticking"}


def sweep_label(col: str) -> str:
    """Axis label (with unit) of a swept column; unknown columns get their name."""
    return SWEEP_AXES.get(col, (col, 1.0))[0]


def sweep_factor(col: str) -> float:
    """Factor from the table's SI value of ``col`` to the unit of :func:`sweep_label`."""
    return SWEEP_AXES.get(col, (col, 1.0))[1]


def case_name(case: str) -> str:
    return CASE_NAMES.get(case, str(case))


def pick_variant(variants: pd.DataFrame, case: str, value: float, sweep: str = "gamma"
                 ) -> pd.Series:
    """The one row of ``case`` whose ``sweep`` is closest to ``value`` (ValueError if tied)."""
    rows = variants[variants["case"] == case]
    if rows.empty:
        raise ValueError(f"no variant of case {case!r}")
    d = (rows[sweep].astype(float) - float(value)).abs()
    best = rows[np.isclose(d, d.min(), rtol=0, atol=1e-12)]
    if len(best) > 1:
        raise ValueError(f"{len(best)} variants of case {case!r} at {sweep} = {value}; "
                         "filter the table first")
    return best.iloc[0]


def _window(histories: pd.DataFrame, row: pd.Series, revs: float):
    """Last ``revs`` revolutions of the variant's history, and its time axis (s and rev)."""
    h = histories[histories["variant_id"] == row["variant_id"]]
    if h.empty:
        raise ValueError(f"variant {row['variant_id']} has no recorded history")
    f_run = float(row["speed_rpm"]) / 60.0
    t = h["t_s"].to_numpy(float)
    keep = t >= t[-1] - revs / f_run - 1e-12
    h = h[keep]
    t = t[keep]
    return h, t, (t - t[0]) * f_run


def _time_label(time_unit: str) -> str:
    if time_unit == "rev":
        return "Time (revolutions)"
    if time_unit == "s":
        return "Time (s)"
    raise ValueError(f"time_unit {time_unit!r}; allowed 'rev' or 's'")


# Many arguments on purpose: keyword drawing options with defaults.
def comparison_figure(  # noqa: PLR0913
        variants: pd.DataFrame, histories: pd.DataFrame, value: float,
        cases=("rub", "coupled"), sweep: str = "gamma", node: int | None = None,
        revs: float = 4, time_unit: str = "rev", stop: bool = True, fig=None):
    """2 x 2 panels at ``sweep`` = ``value``, ``cases`` overlaid: (a) y_node (µm) against
    time, (b) orbit y against z (µm, equal aspect), (c) normal contact force F_N (N),
    (d) contact state 1/2/3 (steps; the second case drawn 0.08 higher so both stay visible).
    ``node``: default the rub node (``rub_node`` of the table). ``stop``: mark the stop at
    y = +g_0 at the rub node (a stop above the rotor, +y).
    """
    rub = Channels.of_table(variants).rub_node
    node = rub if node is None else node
    with plt.rc_context(RC):
        if fig is None:
            fig, axes = new_figure(2, 2, size=(6.5, 5.2))
            axes = axes.ravel()
        else:
            axes = fig.axes[:4]
        ax_y, ax_o, ax_f, ax_s = axes
        dy, dz = f"y{node}", f"z{node}"
        gaps, spans = set(), []
        for j, case in enumerate(cases):
            row = pick_variant(variants, case, value, sweep)
            h, ts, tr = _window(histories, row, revs)
            t = tr if time_unit == "rev" else ts
            kw = dict(color=CASE_COLOURS.get(case, f"C{j}"), ls=CASE_STYLES.get(case, "-"),
                      lw=1.1, label=case_name(case))
            ax_y.plot(t, h[dy] * UM, **kw)
            ax_o.plot(h[dz] * UM, h[dy] * UM, **kw)
            spans.append(_spans(h[dz], h[dy]))
            ax_f.plot(t, h["F_N"], **kw)
            st = h["state"].to_numpy(float) + 0.08 * j
            ax_s.step(t, st, where="post", **kw)
            if stop and node == rub and bool(row.get("rub", False)) and "gap" in row:
                gaps.add(float(row["gap"]))
        for g in sorted(gaps):
            ax_o.axhline(g * UM, color="0.3", lw=0.8, ls=":", zorder=1)
            ax_y.axhline(g * UM, color="0.3", lw=0.8, ls=":", zorder=1,
                         label=f"stop, {dof_label(dy)[:-1]} = g_0$ = {g * UM:g} µm")
        xl = _time_label(time_unit)
        ax_y.set(xlabel=xl, ylabel=f"Displacement {dof_label(dy)} (µm)",
                 title=f"(a) Time waveform, node {node}")
        ax_o.set(xlabel=f"{dof_label(dz)} (µm)", ylabel=f"{dof_label(dy)} (µm)",
                 title=f"(b) Orbit, node {node}")
        _orbit_aspect(ax_o, spans)
        ax_f.set(xlabel=xl, ylabel="Normal force $F_N$ (N)", title="(c) Rub normal force")
        ax_s.set(xlabel=xl, ylabel="Contact state", title="(d) Contact state")
        ax_s.set_yticks(list(STATE_TICKS), list(STATE_TICKS.values()))
        ax_s.set_ylim(0.7, 3.4)
        ax_s.grid(axis="y", alpha=0)
        for ax in (ax_y, ax_f, ax_s):
            ax.set_xlim(t[0], t[-1])
        _top_legend(fig, ax_y, value_title(sweep, value, variants))
    return fig


def value_title(sweep: str, value: float, variants: pd.DataFrame | None = None) -> str:
    """Short 'symbol = value unit' text of a swept value, e.g. 'γ = 1.5 (2520 r/min)'."""
    sym, unit = SWEEP_SHORT.get(sweep, (sweep, ""))
    text = f"{sym} = {float(value) * sweep_factor(sweep):g}{unit}"
    if sweep == "gamma" and variants is not None and "speed_rpm" in variants:
        near = variants.iloc[[int((variants["gamma"] - float(value)).abs().argmin())]]
        text += f" ({float(near['speed_rpm'].iloc[0]):.0f} r/min)"
    return text


def _top_legend(fig, ax, title: str, ncol: int = 4, order=None) -> None:
    """Title and the legend of ``ax`` in one band above the panels, panels fitted below."""
    title_artist = fig.text(0.5, 0.995, title, fontsize=10, ha="center", va="top")
    h, lab = ax.get_legend_handles_labels()
    if order is not None:
        h, lab = [h[i] for i in order], [lab[i] for i in order]
    r = fig.canvas.get_renderer()
    top = title_artist.get_window_extent(r).transformed(fig.transFigure.inverted()).y0
    leg = fig.legend(h, lab, loc="upper center", bbox_to_anchor=(0.5, top), ncol=ncol,
                     fontsize=8, frameon=False)
    bottom = leg.get_window_extent(r).transformed(fig.transFigure.inverted()).y0
    fig.tight_layout(rect=(0, 0, 1, bottom))


def comparison_figures(variants, histories, values, **kw) -> list:
    """One :func:`comparison_figure` per swept value."""
    return [comparison_figure(variants, histories, v, **kw) for v in values]


def pedestal_figure(variants: pd.DataFrame, histories: pd.DataFrame, value: float,
                    cases=("looseness", "coupled"), sweep: str = "gamma", revs: float = 4,
                    time_unit: str = "rev", fig=None):
    """(a) Pedestal displacement y_p (µm) against time, base y_p = 0 marked and the lifted
    intervals (y_p > 0 on a loosened pedestal) as a band per case along the top, in the case
    colour (``_lift_bands``); (b) orbit at the node whose bearing sits on the pedestal (µm).
    Legend: share of time lifted and base landings per revolution.
    """
    ch = Channels.of_table(variants)
    by, bz = ch.bearing_y, ch.bearing_z
    with plt.rc_context(RC):
        if fig is None:
            fig, axes = new_figure(1, 2, size=(6.5, 3.6),
                                   gridspec_kw={"width_ratios": [1.7, 1]})
        else:
            axes = fig.axes[:2]
        ax_p, ax_o = axes
        delta, spans, patches, bands = [], [], [], []
        for j, case in enumerate(cases):
            row = pick_variant(variants, case, value, sweep)
            h, ts, tr = _window(histories, row, revs)
            t = tr if time_unit == "rev" else ts
            col = CASE_COLOURS.get(case, f"C{j}")
            yp = h["y_p"].to_numpy(float)
            label = case_name(case)
            if bool(row.get("looseness", True)):
                lifted = yp > 0
                label += (f": lifted {100 * row.get('liftoff_fraction', lifted.mean()):.0f} %"
                          f", {row.get('base_contacts_per_rev', np.nan):.2g} landings/rev")
                patches.append(len(ax_p.get_legend_handles_labels()[0]))
                ax_p.fill_between([], [], color=col, alpha=BAND_ALPHA, lw=0,
                                  label=f"lifted ($y_p > 0$), {case_name(case)}")
                bands.append((col, [(t[a], t[min(b, len(t) - 1)]) for a, b in _intervals(lifted)]))
                d1 = float(row.get("delta_1", np.inf))
                if np.isfinite(d1):
                    delta.append(d1)
            ls = CASE_STYLES.get(case, "-")
            ax_p.plot(t, yp * UM, color=col, ls=ls, lw=1.1, label=label)
            ax_o.plot(h[bz] * UM, h[by] * UM, color=col, ls=ls, lw=1.1)
            spans.append(_spans(h[bz], h[by]))
        ax_p.axhline(0, color="k", lw=1.0, label="base ($y_p = 0$)")
        for d1 in sorted(set(delta)):
            ax_p.axhline(d1 * UM, color="0.35", lw=0.8, ls=":")
            ax_p.annotate(r"$\delta_1$", (0.99, d1 * UM), xycoords=("axes fraction", "data"),
                          ha="right", va="bottom", fontsize=7.5)
        _lift_bands(ax_p, bands)
        ax_p.set(xlabel=_time_label(time_unit), ylabel="Pedestal lift $y_p$ (µm)",
                 title="(a) Pedestal lift-off", xlim=(t[0], t[-1]))
        ax_o.set(xlabel=f"{dof_label(bz)} (µm)", ylabel=f"{dof_label(by)} (µm)",
                 title=f"(b) Orbit, node {ch.bearing_node}")
        _orbit_aspect(ax_o, spans)
        n = len(ax_p.get_legend_handles_labels()[0])  # patch, line per loose case, ..., base
        lines = [i for i in range(n) if i not in patches]
        _top_legend(fig, ax_p, value_title(sweep, value, variants), ncol=2,
                    order=lines + patches)
    return fig


BAND = 0.06  # height of one case's band of lifted intervals, axes fraction
BAND_GAP = 0.04  # between the curves and the bands (room for the delta_1 labels), axes fraction
BAND_ALPHA = 0.45


def _lift_bands(ax, bands) -> None:
    """The lifted intervals of each case as its own band along the top of ``ax`` (one band a
    case, stacked, so that cases lifted at once do not blend into a colour of neither), with
    the y-limits raised so that no curve runs under a band. ``bands``: (colour, [(t0, t1),
    ...]) per case."""
    if not bands:
        return
    lo, hi = ax.get_ylim()
    ax.set_ylim(lo, lo + (hi - lo) / (1 - BAND * len(bands) - BAND_GAP))
    for j, (col, spans) in enumerate(bands):
        top = 1 - BAND * j
        for t0, t1 in spans:
            ax.axvspan(t0, t1, ymin=top - BAND, ymax=top, color=col, alpha=BAND_ALPHA, lw=0)


def _spans(z, y) -> tuple[float, float]:
    return float(np.ptp(np.asarray(z, float))), float(np.ptp(np.asarray(y, float)))


def _orbit_aspect(ax, spans, max_ratio: float = 10.0) -> None:
    """Equal aspect unless one direction moves > max_ratio times the other (then the axes
    are scaled apart and the panel says so)."""
    z = max(s[0] for s in spans)
    y = max(s[1] for s in spans)
    if min(z, y) > 0 and max(z, y) / min(z, y) <= max_ratio:
        ax.set_aspect("equal", adjustable="datalim")
    else:
        ax.set_xlabel(ax.get_xlabel() + "\n(axes not to scale)")


def _intervals(mask: np.ndarray):
    """(start, stop) index pairs of the runs of True in ``mask``."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    edges = np.flatnonzero(np.diff(m.astype(np.int8)))
    return list(zip(edges[::2], edges[1::2], strict=True))
