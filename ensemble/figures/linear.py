"""Campbell diagram and Bode plot of the linear rotor, drawn from their tables."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from .style import RC, WHIRL_COLOURS, new_figure


def campbell_figure(table: pd.DataFrame, critical=(), orders=(1.0,), fig=None):
    """Natural frequency (Hz) against spin speed (r/min), whirl by colour and line style.

    ``table``: :func:`ensemble.model.modal.campbell`; ``critical``: CriticalSpeed list to mark.
    """
    with plt.rc_context(RC):
        if fig is None:
            fig, ax = new_figure(size=(6.0, 4.2))
        else:
            ax = fig.axes[0]
        styles = {"forward": "-", "backward": "--", "planar": ":"}
        for _, g in table.groupby("mode"):
            g = g.sort_values("speed_rpm")
            # Draw segment by segment so that the whirl colour follows the mode.
            for w, seg in _runs(g, "whirl"):
                ax.plot(seg["speed_rpm"], seg["freq_hz"], styles[w], color=WHIRL_COLOURS[w])
        v = np.array([table["speed_rpm"].min(), table["speed_rpm"].max()])
        for k in orders:
            ax.plot(v, k * v / 60, color="k", lw=0.9)
            ax.annotate(f"{k:g}x", (v[1], k * v[1] / 60), fontsize=8, ha="right", va="bottom")
        for c in critical:
            if v[0] <= c.rpm <= v[1]:
                ax.plot(c.rpm, c.rpm / 60, "o", ms=5, mfc="white",
                        mec=WHIRL_COLOURS[c.whirl], mew=1.3)
                fwd = c.whirl == "forward"  # forward labels below right, backward above left
                ax.annotate(f"{c.rpm:.0f}", (c.rpm, c.rpm / 60),
                            xytext=(5, -11) if fwd else (-5, 5), textcoords="offset points",
                            fontsize=7.5, ha="left" if fwd else "right",
                            color=WHIRL_COLOURS[c.whirl])
        names = {"forward": "forward whirl", "backward": "backward whirl",
                 "planar": "no whirl sense (at rest)"}
        for w in ("forward", "backward", "planar"):
            if (table["whirl"] == w).any():
                ax.plot([], [], styles[w], color=WHIRL_COLOURS[w], label=names[w])
        ax.plot([], [], "o", mfc="white", mec="k", label="synchronous critical speed")
        ax.set_xlabel("Spin speed (r/min)")
        ax.set_ylabel("Natural frequency (Hz)")
        ax.set_xlim(v)
        ax.set_ylim(0, table["freq_hz"].max() * 1.05)
        ax.set_title("Campbell diagram")
        # Below the axes, not inside: the mode lines of any rotor may cross any inner corner.
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
    return fig


def _runs(g: pd.DataFrame, col: str):
    """Consecutive runs of equal ``col``, each extended by one row to join the lines."""
    vals = g[col].to_numpy()
    start = 0
    for k in range(1, len(vals) + 1):
        if k == len(vals) or vals[k] != vals[start]:
            yield vals[start], g.iloc[start : min(k + 1, len(vals))]
            start = k


def bode_figure(table: pd.DataFrame, critical=(), title: str = "", fig=None):
    """Amplitude (um, log) and phase (deg) of the unbalance response against speed.

    ``table``: :func:`ensemble.model.harmonic.bode_table`, one line per DOF label.
    """
    with plt.rc_context(RC):
        if fig is None:
            fig, (ax_a, ax_p) = new_figure(2, 1, size=(6.0, 5.0), sharex=True,
                                           gridspec_kw={"height_ratios": [2, 1]})
        else:
            ax_a, ax_p = fig.axes[:2]
        for label, g in table.groupby("dof", sort=False):
            ax_a.semilogy(g["speed_rpm"], g["amplitude_um"], label=label)
            ax_p.plot(g["speed_rpm"], np.rad2deg(np.unwrap(np.deg2rad(g["phase_deg"]))),
                      label=label)
        for c in critical:
            if table["speed_rpm"].min() <= c.rpm <= table["speed_rpm"].max():
                for ax in (ax_a, ax_p):
                    ax.axvline(c.rpm, color=WHIRL_COLOURS[c.whirl], lw=0.7, ls=":")
        ax_a.set_ylabel("Amplitude (um, 0-peak)")
        ax_p.set_ylabel("Phase (deg)\n" + r"$u = A\,\cos(\Omega t + \varphi)$")
        ax_p.set_xlabel("Spin speed (r/min)")
        ax_a.legend(loc="best")
        ax_a.set_title(title or "Unbalance response")
        fig.align_ylabels((ax_a, ax_p))
    return fig
