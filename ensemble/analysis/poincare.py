"""Period of a once-per-revolution Poincare record.

``samples`` is (n_rev, n_channels) (a 1-D array is one channel); channels may have different
units, so every comparison is made channel by channel against that channel's own tolerance

    tol_c = max(rtol * S_c, floor_rel * max_k |s_kc|, atol_c),   S_c = attractor extent,

with S_c = max_k s_kc - min_k s_kc over the compared tail (or the caller's ``channel_scale``,
e.g. the peak-to-peak of the recorded time history, see ``attractor_scale``). Defaults:

* rtol = 1e-3: points repeat to 0.1 % of the attractor extent; a time integrator leaves errors of
  1e-9..1e-6 of the orbit size, so true repeats pass by >= 3 decades, while distinct points of a
  periodic orbit or of an aperiodic set are typically >= 1e-2 of the extent apart.
* floor_rel = 1e-5: the absolute floor for a fixed point or a tiny orbit, whose Poincare extent is
  round-off or integrator noise; points within 1e-5 of the channel's magnitude count as equal.
* atol = 0: an extra absolute floor in channel units (e.g. 1e-12 m) when magnitudes can be ~0.

Residual of candidate p = 1..max_period over the last ``tail`` fraction of the record, in units
of the effective scale tol_c / rtol. The tail is split into the p branches j = 0..p-1 (samples
k = j, j+p, j+2p, ...); p repeats when every branch stays at one point over the whole tail:

    r_p = max_{j,c} (max_m s_{j+mp,c} - min_m s_{j+mp,c}) / (tol_c / rtol)   (raw; iff <= rtol)
    e_p = the same after removing each branch's least-squares line in m        (detrended)

(branches of fewer than 5 points are not detrended: e_p = r_p there). Comparing every branch
across the whole tail, not only neighbours s_k and s_{k+p}, keeps a slowly decaying spiral whose
rotation is near 1/p (neighbour differences within tolerance, branches contracting onto one
point) from passing for P_p. The period is the smallest p with min(r_p, e_p) <= rtol. With
e_p <= rtol < r_p the orbit repeats only after removing a drift larger than the tolerance:
``drifting`` (a slowly decaying transient onto P_p; ``steady`` calls it a transient). The
period is ``resolved`` when every smaller candidate q < p misses by a clear margin,
min(r_q, e_q) > SEPARATION rtol (SEPARATION = 10): genuine P_p points are >= 1e-2 of the extent
apart, while a record that has nearly, but not quite, converged onto a P_q within the absolute
floor (e.g. a spiral at 1-2 tolerances from a fixed point whose rotation is near 1/p) is not
(``steady`` reports that as a transient, 'unresolved period'). The tail
must hold at least 3 max_period samples (>= 3 points per branch) and max_period + 8 samples.

Limitation: a channel that sits at ~0 at the section (its magnitude and extent both noise) is
judged against noise unless ``channel_scale`` or ``atol`` is given.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

RTOL = 1e-3
FLOOR_REL = 1e-5
MAX_PERIOD = 12
TAIL = 0.5
MIN_DETREND = 5  # branches with fewer points are compared raw
SEPARATION = 10.0  # smaller candidates must miss by this many rtol for a resolved period


@dataclass(frozen=True)
class PeriodResult:
    """Period detection outcome; arrays are indexed by candidate p - 1."""

    period: int | None  # smallest p with min(raw, detrended) <= rtol, None if aperiodic
    drifting: bool  # raw residual at the period exceeds rtol (drift larger than the tolerance)
    resolved: bool  # every q < period misses by > SEPARATION * rtol (False if aperiodic)
    residual: np.ndarray  # r_p, raw branch extent, in units of the effective scale
    detrended: np.ndarray  # e_p, branch extent after removing each branch's linear trend
    rtol: float
    scale: np.ndarray  # effective scale per channel, tol_c / rtol (channel units)
    n_tail: int  # samples in the compared tail

    def table(self) -> pd.DataFrame:
        """One row per candidate p: residual, detrended, repeats (min of the two <= rtol)."""
        p = np.arange(1, self.residual.size + 1)
        return pd.DataFrame({"p": p, "residual": self.residual, "detrended": self.detrended,
                             "repeats": np.minimum(self.residual, self.detrended) <= self.rtol})


def as_samples(samples: np.ndarray) -> np.ndarray:
    """(n, n_channels) float64 view of a record; a 1-D record is one channel."""
    s = np.asarray(samples, dtype=np.float64)
    if s.ndim == 1:
        s = s[:, None]
    if s.ndim != 2 or s.shape[0] < 2:
        raise ValueError("samples must be (n_rev, n_channels) with n_rev >= 2")
    if not np.all(np.isfinite(s)):
        raise ValueError("samples contain inf or nan")
    return s


def attractor_scale(series: np.ndarray) -> np.ndarray:
    """Peak-to-peak of each column over the last half of a time history (channel units)."""
    s = as_samples(series)
    tail = s[s.shape[0] // 2:]
    return tail.max(axis=0) - tail.min(axis=0)


def effective_scale(
    samples: np.ndarray,
    *,
    rtol: float = RTOL,
    floor_rel: float = FLOOR_REL,
    atol: float | np.ndarray = 0.0,
    channel_scale: np.ndarray | None = None,
) -> np.ndarray:
    """tol_c / rtol per channel (module doc): extent, raised to the absolute floors."""
    s = as_samples(samples)
    extent = s.max(axis=0) - s.min(axis=0)
    if channel_scale is not None:
        extent = np.maximum(extent, np.broadcast_to(np.asarray(channel_scale, float), extent.shape))
    floor = np.maximum(floor_rel * np.abs(s).max(axis=0), np.asarray(atol, dtype=np.float64))
    return np.maximum(np.maximum(extent, floor / rtol), np.finfo(np.float64).tiny)


def _branch_residuals(s: np.ndarray, p: int) -> tuple[float, float]:
    """(r_p, e_p) of scaled samples s (module doc). The branches s[j::p] have one of two
    lengths (n // p + 1 for j < n % p, else n // p), so each length's branches are taken
    together as one array (length, branches, channels): a few array operations per period
    instead of a dozen per branch."""
    n, channels = s.shape
    short, longer = divmod(n, p)  # every branch has `short` points, the first `longer` one more
    whole = s[: short * p].reshape(short, p, channels)  # whole[m, j] = s[j + m p]
    groups = [whole[:, longer:]] if short else []
    if longer:
        groups.append(np.concatenate([whole[:, :longer], s[None, short * p:]], axis=0))
    raw = det = 0.0
    for g in groups:  # (points, branches, channels)
        spread = float((g.max(axis=0) - g.min(axis=0)).max())
        raw = max(raw, spread)
        if g.shape[0] >= MIN_DETREND:
            m = np.arange(g.shape[0], dtype=np.float64)
            m -= m.mean()
            slope = np.einsum("i,ijc->jc", m, g) / (m @ m)
            r = g - g.mean(axis=0) - m[:, None, None] * slope
            spread = float((r.max(axis=0) - r.min(axis=0)).max())
        det = max(det, spread)
    return raw, det


def detect_period(
    samples: np.ndarray,
    *,
    max_period: int = MAX_PERIOD,
    rtol: float = RTOL,
    floor_rel: float = FLOOR_REL,
    atol: float | np.ndarray = 0.0,
    channel_scale: np.ndarray | None = None,
    tail: float = TAIL,
) -> PeriodResult:
    """Smallest p <= max_period with s[k+p] = s[k] for all k in the tail, within tol_c.

    Every branch s[j::p] of the tail must stay within tol_c (module doc).
    """
    s = as_samples(samples)
    if max_period < 1:
        raise ValueError("max_period must be >= 1")
    n_tail = int(round(tail * s.shape[0]))
    need = max(3 * max_period, max_period + 8)
    if n_tail < need:
        raise ValueError(f"tail of {n_tail} samples; max_period={max_period} needs >= {need} "
                         f"(record >= {int(np.ceil(need / tail))} revolutions)")
    s = s[-n_tail:]
    scale = effective_scale(s, rtol=rtol, floor_rel=floor_rel, atol=atol,
                            channel_scale=channel_scale)
    raw = np.empty(max_period)
    det = np.empty(max_period)
    for p in range(1, max_period + 1):
        raw[p - 1], det[p - 1] = _branch_residuals(s / scale, p)
    hits = np.flatnonzero(np.minimum(raw, det) <= rtol)
    period = int(hits[0]) + 1 if hits.size else None
    drifting = bool(period is not None and raw[period - 1] > rtol)
    best = np.minimum(raw, det)
    resolved = bool(period is not None and np.all(best[: period - 1] > SEPARATION * rtol))
    return PeriodResult(period, drifting, resolved, raw, det, rtol, scale, n_tail)
