"""Settle before giving up: a variant whose recorded window is not steady keeps integrating.

At the end of a variant's window of ``record_revs`` revolutions its Poincare record is put
to the classifier's steady-state test (``ensemble.analysis.steady.check_steady`` with the channel
scales the labels use, :func:`channel_scale`), so the engine and the label agree on what
"steady" means. A variant that fails starts a fresh window at once, in the same batch while
the settled variants stop; each new window is twice as long as the last, up to
``settle_record_factor`` x ``record_revs``, because a record can fail for two reasons: the
motion still drifts (a later window cures that), or the record is too short for the motion
(a torus near a rational rotation number that a short record does not fill, a long period,
slow intermittency: a longer record cures that). New windows start until the transient
would pass the cap ``settle_factor`` x max(planned transient, record_revs); only then can a
variant be labelled 'transient'. The table's ``transient_revs`` are the revolutions it
needed, ``record_revs`` the length of the window that was labelled.

:class:`Windows` keeps, per variant, the window's start and length and its Poincare record:
the last ``record_revs`` samples of every variant in one array, and the whole window of the
variants whose final window is longer.
"""

from __future__ import annotations

import numpy as np

from ..analysis.poincare import MAX_PERIOD
from ..analysis.steady import check_steady


def channel_scale(pp: np.ndarray, omega: float) -> np.ndarray:
    """Attractor size per Poincare channel: the window's peak-to-peak of y23, z23, y26,
    z26, y_p (m) and Omega times it for their velocities (m/s)."""
    pp = np.asarray(pp, float)
    return np.concatenate([pp, omega * pp])


def is_steady(samples: np.ndarray, pp: np.ndarray, omega: float,
              max_period: int = MAX_PERIOD) -> bool | None:
    """The classifier's steady-state verdict on one window; None when the window is too
    short to judge (fewer revolutions than the tests need) or not finite."""
    if not np.all(np.isfinite(samples)) or not np.all(np.isfinite(pp)):
        return None
    try:
        return check_steady(samples, max_period=max_period,
                            channel_scale=channel_scale(pp, omega)).steady
    except ValueError:
        return None


def transient_cap(transient: np.ndarray, record_revs: int, settle_factor: float) -> np.ndarray:
    """Largest transient (revolutions) a variant may reach while settling."""
    base = np.maximum(np.asarray(transient, float), record_revs)
    return np.ceil(base * settle_factor).astype(np.int64)


class Windows:
    """Recorded windows of V variants (module doc): ``start`` (revolution), ``length``,
    ``done``; ``poincare`` (V, record_revs, C) holds the last record_revs samples, ``long``
    the whole window of the variants whose window is longer (row -> (length, C)), and the
    same for the twins' log separations (``twin``, ``long_twin``) when there are twins."""

    def __init__(self, transient: np.ndarray, settings, n_channels: int):
        s = settings
        V = len(transient)
        self.R = s.record_revs
        self.longest = s.record_revs * s.settle_record_factor
        self.settle_factor = s.settle_factor
        self.planned = np.asarray(transient, np.int64).copy()
        self.start = self.planned.copy()
        self.length = np.full(V, self.R, dtype=np.int64)
        self.cap = transient_cap(self.planned, self.R, s.settle_factor)
        self.done = np.zeros(V, dtype=bool)
        self.windows = np.ones(V, dtype=np.int64)
        self.poincare = np.full((V, self.R, n_channels), np.nan)
        self.long: dict[int, np.ndarray] = {}
        self.twin = np.full((V, self.R), np.nan) if s.twin else None
        self.long_twin: dict[int, np.ndarray] = {}

    def position(self, r: int) -> np.ndarray:
        """Index of revolution r in each variant's window (< 0: transient)."""
        return r - self.start

    def history_index(self, w: np.ndarray) -> np.ndarray:
        """Index in the history buffer of window position w: histories keep the last
        record_revs revolutions of a window (< 0: not kept)."""
        return w - (self.length - self.R)

    def store(self, idx: np.ndarray, w: np.ndarray, values: np.ndarray, twin=None) -> None:
        """Poincare samples (and twin log separations) of rows idx at window positions w."""
        hw = w - (self.length[idx] - self.R)
        keep = hw >= 0
        self.poincare[idx[keep], hw[keep]] = values[keep]
        if twin is not None:
            self.twin[idx[keep], hw[keep]] = twin[keep]
        for i in np.flatnonzero(self.length[idx] > self.R):
            k = int(idx[i])
            self.long[k][w[i]] = values[i]
            if twin is not None:
                self.long_twin[k][w[i]] = twin[i]

    def record(self, k: int) -> np.ndarray:
        """The whole window of row k."""
        return self.long.get(k, self.poincare[k])

    def settle(self, r: int, ended: np.ndarray, pp: np.ndarray, omega: np.ndarray
               ) -> np.ndarray:
        """Rows ``ended`` finished their window at revolution r (pp: their peak-to-peak
        amplitudes): those that are steady, or may not go on, are done; the others get a
        new, longer window from r + 1. Returns the latter."""
        again = []
        for i, k in enumerate(ended):
            nxt = r + 1
            if (self.settle_factor > 1 and nxt <= self.cap[k]
                    and is_steady(self.record(k), pp[i], omega[k]) is False):
                again.append(k)
            else:
                self.done[k] = True
        again = np.asarray(again, dtype=np.int64)
        for k in again:
            self.windows[k] += 1
            self.start[k] = r + 1
            self.length[k] = min(2 * self.length[k], self.longest)
            self.poincare[k] = np.nan
            if self.length[k] > self.R:
                self.long[k] = np.full((self.length[k], self.poincare.shape[2]), np.nan)
                if self.twin is not None:
                    self.twin[k] = np.nan
                    self.long_twin[k] = np.full(self.length[k], np.nan)
        return again
