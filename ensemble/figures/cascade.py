"""Spectrum cascades: amplitude spectrum of one DOF, one row per swept value, one case.

:func:`cascade_table` computes the tidy table the plots draw (exportable, testable);
:func:`waterfall_figure` draws it as lines in 3-D, :func:`cascade_heatmap` as a 2-D map
(swept value against frequency, colour = dimensionless amplitude) with the running-speed
orders (1x/2, 1x, 2x, ...) overlaid. Amplitudes are made dimensionless by the largest
component in the whole cascade (within the tabulated frequency range), as in the source.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.collections import PolyCollection
from matplotlib.colors import LogNorm, Normalize

from ..analysis.spectrum import amplitude_spectrum
from ..model.channels import Channels
from .style import RC, new_figure
from .waveforms import SWEEP_SHORT, case_name, dof_label, sweep_factor, sweep_label

ORDER_NAMES = {0.5: "1x/2", 1.0: "1x", 2.0: "2x", 3.0: "3x", 1 / 3: "1x/3", 1.5: "3x/2"}


def _one_case(variants: pd.DataFrame, case) -> tuple[pd.DataFrame, str | None]:
    if case is None:
        cases = variants["case"].unique() if "case" in variants else [None]
        if len(cases) > 1:
            raise ValueError(f"several cases {list(cases)}: pass case=")
        return variants, cases[0]
    return variants[variants["case"] == case], case


def cascade_table(variants: pd.DataFrame, histories: pd.DataFrame, case: str | None = None,
                  dof: str | None = None, sweep: str = "gamma", fmax_hz: float | None = None,
                  fmax_order: float = 3.5) -> pd.DataFrame:
    """Tidy cascade of ``dof`` (default: y at the rub node): one row per (swept value,
    frequency bin).

    Columns: ``sweep`` (the swept value, table units), variant_id, case, dof, f_run_hz (running
    speed, Hz), freq_hz, amplitude (units of ``dof``: m for displacements, N for forces;
    0-peak sine amplitude, Hann window) and amplitude_norm = amplitude / largest amplitude
    in the table (exactly 1.0 at the peak). Bins run from 0 to ``fmax_hz`` (default
    ``fmax_order`` x the highest running speed, capped at the Nyquist frequency). Variants
    without a history or with a non-finite one (diverged) are skipped.
    """
    v, case = _one_case(variants, case)
    dof = Channels.of_table(variants).rub_y if dof is None else dof
    v = v.sort_values(sweep)
    if v[sweep].duplicated().any():
        raise ValueError(f"several variants share a value of {sweep!r}: filter the table")
    if fmax_hz is None:
        fmax_hz = fmax_order * float(v["speed_rpm"].max()) / 60.0
    frames = []
    for _, row in v.iterrows():
        h = histories[histories["variant_id"] == row["variant_id"]]
        x = h[dof].to_numpy(float)
        if len(x) < 8 or not np.isfinite(x).all():
            continue
        t = h["t_s"].to_numpy(float)
        s = amplitude_spectrum(x, float(np.median(np.diff(t))))
        keep = s.freq_hz <= fmax_hz
        frames.append(pd.DataFrame({
            sweep: row[sweep], "variant_id": row["variant_id"], "case": case, "dof": dof,
            "f_run_hz": float(row["speed_rpm"]) / 60.0,
            "freq_hz": s.freq_hz[keep], "amplitude": s.amplitude[keep]}))
    if not frames:
        raise ValueError("no variant with a finite recorded history")
    out = pd.concat(frames, ignore_index=True)
    out["amplitude_norm"] = out["amplitude"] / out["amplitude"].max()
    return out


def _edges(y: np.ndarray) -> np.ndarray:
    """Cell edges around sorted centres y (midpoints; the ends mirrored)."""
    if len(y) == 1:
        return np.array([y[0] - 0.5, y[0] + 0.5])
    mid = 0.5 * (y[1:] + y[:-1])
    return np.concatenate([[2 * y[0] - mid[0]], mid, [2 * y[-1] - mid[-1]]])


def _short_label(sweep: str) -> str:
    """Compact axis label for the 3-D view: the full one when short, else 'symbol (unit)'."""
    full = sweep_label(sweep)
    if len(full) <= 30 or sweep not in SWEEP_SHORT:
        return full
    sym, unit = SWEEP_SHORT[sweep]
    words = full.split("$")[0].strip()
    return f"{words} {sym} ({unit.strip() or '-'})"


def _title(table: pd.DataFrame, dof: str | None, what: str) -> str:
    case = table["case"].iloc[0]
    head = f", {case_name(case)}" if case is not None else ""
    return f"{what} of {dof_label(_dof(table, dof))}{head}"


def _dof(table: pd.DataFrame, dof: str | None) -> str:
    return str(table["dof"].iloc[0]) if dof is None and "dof" in table else str(dof)


def _order_line(y: np.ndarray, f: np.ndarray, lo: float, hi: float):
    """Order line through the row centres (y, f), extended linearly to the edges lo, hi."""
    if len(y) == 1:
        return np.array([lo, hi]), np.array([f[0], f[0]])
    s0 = (f[1] - f[0]) / (y[1] - y[0])
    s1 = (f[-1] - f[-2]) / (y[-1] - y[-2])
    yy = np.concatenate([[lo], y, [hi]])
    ff = np.concatenate([[f[0] + s0 * (lo - y[0])], f, [f[-1] + s1 * (hi - y[-1])]])
    return yy, ff


def cascade_heatmap(table: pd.DataFrame, sweep: str = "gamma", dof: str | None = None,
                    log: bool = True, floor: float = 1e-3,
                    orders=(0.5, 1.0, 2.0), cmap: str = "magma", fig=None):
    """Swept value (vertical) against frequency (Hz, horizontal), colour = A / A_max (-).

    ``log``: logarithmic colour scale from ``floor`` to 1 (sub-harmonics stay visible);
    ``orders``: multiples of the running speed drawn as thin dashed lines, labelled on top.
    """
    with plt.rc_context(RC):
        if fig is None:
            fig, ax = new_figure(size=(6.0, 4.2))
        else:
            ax = fig.axes[0]
        k = sweep_factor(sweep)
        vals = np.sort(table[sweep].unique())
        edges = _edges(vals * k)
        norm = LogNorm(vmin=floor, vmax=1.0) if log else Normalize(0.0, 1.0)
        mesh = None
        for i, val in enumerate(vals):
            r = table[table[sweep] == val]
            f = r["freq_hz"].to_numpy()
            fe = _edges(f)
            a = np.clip(r["amplitude_norm"].to_numpy(), floor if log else 0.0, None)
            mesh = ax.pcolormesh(fe, edges[i:i + 2], a[None, :], norm=norm, cmap=cmap,
                                 shading="flat", rasterized=True)
        fmax = table["freq_hz"].max()
        ax.set_xlim(0, fmax)
        ax.set_ylim(edges[0], edges[-1])
        ax.grid(False)
        per = table.groupby(sweep)["f_run_hz"].first().reindex(vals).to_numpy()
        for o in orders:
            yy, ff = _order_line(vals * k, o * per, edges[0], edges[-1])
            ax.plot(ff, yy, color="w", lw=0.6, ls=(0, (4, 3)), alpha=0.6)
            inside = np.flatnonzero(ff <= fmax)
            if inside.size:
                j = inside[-1]
                ax.annotate(ORDER_NAMES.get(o, f"{o:g}x"),
                            (ff[j], (yy[j] - edges[0]) / (edges[-1] - edges[0])),
                            xycoords=("data", "axes fraction"), xytext=(0, 2),
                            textcoords="offset points", ha="center", va="bottom", fontsize=7.5)
        cb = fig.colorbar(mesh, ax=ax, pad=0.02)
        cb.set_label(r"Dimensionless amplitude $A/A_{max}$ (-)")
        ax.set_xlabel("Frequency (Hz)")
        ax.set_ylabel(sweep_label(sweep))
        ax.set_title(_title(table, dof, "Spectrum cascade"), pad=14)
    return fig


def waterfall_figure(table: pd.DataFrame, sweep: str = "gamma", dof: str | None = None,
                     orders=(0.5, 1.0, 2.0), elev: float = 28, azim: float = -62,
                     color: str = "#1f5fa8", fig=None):
    """3-D waterfall: one spectrum line per swept value; frequency (Hz) x, swept value y,
    A / A_max (-) z; the running-speed ``orders`` traced as dotted lines on the floor."""
    with plt.rc_context(RC):
        if fig is None:
            fig = plt.figure(figsize=(6.0, 4.2))
        ax = fig.add_subplot(projection="3d") if not fig.axes else fig.axes[0]
        k = sweep_factor(sweep)
        vals = np.sort(table[sweep].unique())
        fmax = table["freq_hz"].max()
        lo, hi = (vals[0] * k, vals[-1] * k) if len(vals) > 1 else (vals[0] * k - 0.5,
                                                                     vals[0] * k + 0.5)
        ax.set(xlim=(0, fmax), ylim=(lo, hi), zlim=(0, 1))
        # Back to front, each line over a white face that hides the lines behind it.
        verts, ys = [], []
        for val in vals[::-1]:
            r = table[table[sweep] == val]
            f, a = r["freq_hz"].to_numpy(), r["amplitude_norm"].to_numpy()
            verts.append(np.column_stack([np.r_[f[0], f, f[-1]], np.r_[0, a, 0]]))
            ys.append(val * k)
        faces = PolyCollection(verts, facecolors="white", edgecolors=color, linewidths=0.8)
        ax.add_collection3d(faces, zs=ys, zdir="y")
        per = table.groupby(sweep)["f_run_hz"].first().reindex(vals).to_numpy()
        for o in orders:
            fo = o * per
            ok = fo <= fmax
            if ok.any():
                ax.plot(fo[ok], vals[ok] * k, np.zeros(ok.sum()), color="0.35", lw=0.7, ls=":")
        if len(orders):
            names = ", ".join(ORDER_NAMES.get(o, f"{o:g}x") for o in orders)
            ax.plot([0], [vals[0] * k], [0], color="0.35", lw=0.7, ls=":",
                    label=f"orders {names} (floor)")
            ax.legend(loc="upper right", bbox_to_anchor=(1.0, 0.9), fontsize=7.5,
                      frameon=False)
        ax.set(xlim=(0, fmax), ylim=(lo, hi), zlim=(0, 1))
        ax.set_xlabel("Frequency (Hz)", labelpad=6)
        ax.set_ylabel(_short_label(sweep), labelpad=8)
        ax.set_zlabel(r"$A/A_{max}$ (-)", labelpad=4)
        ax.view_init(elev=elev, azim=azim)
        ax.set_box_aspect((1.6, 1.0, 0.75), zoom=1.12)
        ax.set_title(_title(table, dof, "Spectrum waterfall"), y=1.0)
        fig.subplots_adjust(left=0.0, right=0.95, bottom=0.03, top=1.0)
        for a in (ax.xaxis, ax.yaxis, ax.zaxis):
            a.pane.set_alpha(0.0)
            a._axinfo["grid"]["linewidth"] = 0.4
    return fig
