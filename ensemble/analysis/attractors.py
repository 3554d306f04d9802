"""Coexisting attractors: which starts of one cell end on the same attractor.

Two starts share an attractor when they have the same motion label and their Poincare sets
coincide, measured in channels scaled by the cell's attractor size (the largest
peak-to-peak of each output DOF over the starts' whole orbits; velocities: Omega x that):

- periodic (P<n>): every one of the n points of one set lies within ``PERIODIC_TOL`` of a
  point of the other (a P2 orbit seen from either of its two points is one orbit);
- aperiodic (quasi-periodic, chaotic) and unsettled (transient): the centroids, and the
  extents (5th to 95th percentile of each channel), agree within ``CLOUD_TOL``;
- diverged starts are one group of their own.

Starts are taken in order (start 0, the state at rest, first); each joins the first group it
matches or opens a new one, whose representative it is. The basin share of an attractor is
the share of the cell's starts that end on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PERIODIC_TOL = 0.02  # of the cell's attractor size, per channel
CLOUD_TOL = 0.10


@dataclass(frozen=True)
class Start:
    """What the grouping needs of one start: its number, label, period and Poincare set
    (n_rev, channels)."""

    start: int
    motion: str
    period: int | None
    samples: np.ndarray


def _periodic_match(a: np.ndarray, b: np.ndarray, n: int, scale: np.ndarray) -> bool:
    pa, pb = a[-n:] / scale, b[-n:] / scale
    d = np.abs(pa[:, None, :] - pb[None, :, :]).max(axis=2)  # (n, n) Chebyshev distances
    return bool((d.min(axis=1) < PERIODIC_TOL).all() and (d.min(axis=0) < PERIODIC_TOL).all())


def _cloud_match(a: np.ndarray, b: np.ndarray, scale: np.ndarray) -> bool:
    def describe(x):
        x = x[np.isfinite(x).all(axis=1)] / scale
        lo, hi = np.percentile(x, [5, 95], axis=0)
        return x.mean(axis=0), hi - lo

    (ca, ea), (cb, eb) = describe(a), describe(b)
    return bool(np.abs(ca - cb).max() < CLOUD_TOL and np.abs(ea - eb).max() < CLOUD_TOL)


def same_attractor(a: Start, b: Start, scale: np.ndarray) -> bool:
    """Whether starts a and b ended on one attractor (module docstring)."""
    if a.motion != b.motion:
        return False
    if a.motion == "diverged":
        return True
    if not (np.isfinite(a.samples).any() and np.isfinite(b.samples).any()):
        return False
    if a.period is not None and a.motion.startswith("P"):
        return _periodic_match(a.samples, b.samples, int(a.period), scale)
    return _cloud_match(a.samples, b.samples, scale)


def cell_scale(pp: np.ndarray, omega: float) -> np.ndarray:
    """Per-channel attractor size of a cell: the largest peak-to-peak (whole orbit, not
    only its Poincare points) of each output DOF over the starts, (n_starts, 5) in m, and
    Omega times it for the velocities; a floor of 1e-9 of the largest keeps a channel that
    never moves from dividing by 0."""
    pp = np.asarray(pp, float).reshape(-1, np.shape(pp)[-1])
    top = np.nanmax(np.where(np.isfinite(pp), pp, np.nan), axis=0)
    top = np.where(np.isfinite(top), top, 0.0)
    scale = np.concatenate([top, omega * top])
    return np.maximum(scale, 1e-9 * max(float(scale.max()), 1e-300))


def group(starts: list[Start], scale: np.ndarray) -> np.ndarray:
    """Attractor index (0, 1, ...) of each start, in the order given (``scale``: the
    cell's, :func:`cell_scale`)."""
    reps: list[Start] = []
    out = np.empty(len(starts), dtype=int)
    for i, s in enumerate(starts):
        for j, r in enumerate(reps):
            if same_attractor(s, r, scale):
                out[i] = j
                break
        else:
            reps.append(s)
            out[i] = len(reps) - 1
    return out
