"""One look for every figure: print-size fonts, thin frames, a colour per case."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")  # files only; no screen on clusters and CI

import matplotlib.pyplot as plt  # noqa: E402

RC = {
    "font.size": 10,
    "axes.labelsize": 10,
    "axes.titlesize": 10,
    "legend.fontsize": 8.5,
    "xtick.labelsize": 9,
    "ytick.labelsize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.5,
    "lines.linewidth": 1.3,
    "savefig.dpi": 200,
    "savefig.bbox": "tight",
    "figure.dpi": 100,
}

WHIRL_COLOURS = {"forward": "#1f5fa8", "backward": "#c0392b", "planar": "#555555"}


def new_figure(nrows: int = 1, ncols: int = 1, size=(6.0, 4.0), **kw):
    """A figure and axes with the house style (6 x 4 in: one column of a two-column page)."""
    with plt.rc_context(RC):
        fig, axes = plt.subplots(nrows, ncols, figsize=size, **kw)
    return fig, axes


def save(fig, path) -> None:
    with plt.rc_context(RC):
        fig.savefig(path)
    plt.close(fig)
