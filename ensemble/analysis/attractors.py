"""Coexisting attractors: which starts of one cell end on the same attractor.

Two starts share an attractor when their Poincare sets coincide, measured in channels
scaled by the cell's attractor size (the largest peak-to-peak of each output DOF over the
starts' whole orbits; velocities: Omega x that):

- periodic (P<n>, both the same n): every one of the n points of one set lies within
  ``PERIODIC_TOL`` of a point of the other (a P2 orbit seen from either of its two points
  is one orbit);
- aperiodic (quasi-periodic, chaotic) and unsettled (transient), whatever their labels: a
  recurrence test, each set's points lie about as close to the other set as to their own,
  or within ``CLOUD_TOL`` of it (``_cloud_match``). Starts on one set whose records got
  different labels (a torus at the edge of chaos) are one attractor whose label is not
  unanimous, not two attractors;
- diverged starts are one group of their own.

Starts are taken in order (start 0, the state at rest, first); each joins the first group it
matches or opens a new one, whose representative it is. The basin share of an attractor is
the share of the cell's starts that end on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PERIODIC_TOL = 0.02  # of the cell's attractor size, per channel
CLOUD_RATIO = 3.0
CLOUD_TOL = 0.05  # two sets closer than this (of the cell's attractor size) are one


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


def _nearest(a: np.ndarray, b: np.ndarray, same: bool) -> float:
    """Mean distance (Euclidean, scaled channels) from each point of a to its nearest point of
    b (not itself when a is b)."""
    d = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2))
    if same:
        np.fill_diagonal(d, np.inf)
    return float(d.min(axis=1).mean())


def _cloud_match(a: np.ndarray, b: np.ndarray, scale: np.ndarray) -> bool:
    """A recurrence test between two sampled sets: the points of each lie as close to the
    other set as to their own (mean nearest-neighbour distance across at most CLOUD_RATIO x
    the larger one within) or within CLOUD_TOL of it, so two samplings of one torus or
    chaotic set match and two separate sets do not."""
    a = a[np.isfinite(a).all(axis=1)] / scale
    b = b[np.isfinite(b).all(axis=1)] / scale
    if len(a) < 2 or len(b) < 2:
        return False
    # A set whose points nearly repeat (a long period read as quasi-periodic) has ~0 within:
    # then the two coincide when they do to the periodic tolerance.
    limit = max(CLOUD_RATIO * max(_nearest(a, a, True), _nearest(b, b, True)), CLOUD_TOL)
    return _nearest(a, b, False) < limit and _nearest(b, a, False) < limit


def _periodic(s: Start) -> bool:
    return s.period is not None and s.motion.startswith("P")


def same_attractor(a: Start, b: Start, scale: np.ndarray) -> bool:
    """Whether starts a and b ended on one attractor (module docstring). Two periodic
    starts must have the same period and points; two aperiodic or unsettled ones are compared
    as sets, whatever their labels (a torus that one start's record calls chaotic is still
    the torus); a periodic start never matches an aperiodic one."""
    if "diverged" in (a.motion, b.motion):
        return a.motion == b.motion
    if not (np.isfinite(a.samples).any() and np.isfinite(b.samples).any()):
        return False
    if _periodic(a) or _periodic(b):
        return (_periodic(a) and _periodic(b) and a.period == b.period
                and _periodic_match(a.samples, b.samples, int(a.period), scale))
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
