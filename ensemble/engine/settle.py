"""Settle before giving up, and record early what has converged.

**Probe windows.** A variant whose planned transient (18 e-folds of its slowest linear
mode, ``ensemble.engine.integration``) is long first records a probe window at
``FIRST_PROBE_REVS`` revolutions, then at twice that, ... while a probe ends before
``PROBE_SHARE`` of the plan. A probe is kept as the variant's record when its Poincare
map has converged, by an a-posteriori bound (:func:`remaining_drift`): a periodic branch
whose points approach their limit at least as fast as the slowest linear mode decays,
exp(-sigma t), and that moved by r over a span of T revolutions, is within
r / (exp(sigma T / f_run) - 1) of that limit (used where the probe shows that rate); one
whose steps do not grow moves by at most r x (revolutions left to the planned record) / T
(used otherwise). The bound must be below
``IntegrationSettings.converged_tol`` (1e-6 of the attractor's size: a thousandth of the
period tolerance of the labels), the branch's spread over the second half of the probe no
larger than over the first (it contracts: no orbit is being left), and the window steady
to the labels' own test (``is_steady``); a probe that fails
only hands the integration on (it was transient anyway), so aperiodic motion is recorded
where it was planned, bit for bit as without probes. The table says which
(``transient_converged``, ``transient_bound``).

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

from ..analysis.poincare import MAX_PERIOD, effective_scale
from ..analysis.steady import check_steady

FIRST_PROBE_REVS = 256  # revolutions before the first probe window
PROBE_SHARE = 0.5  # a probe ends before this share of the planned transient
MIN_BRANCH = 6  # points per branch of a period in a probe
CONTRACTION_FLOOR = 1e-11  # relative spread under which round-off hides the trend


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


# Many arguments on purpose: the window, its scales and the two rates of the bound.
def remaining_drift(samples: np.ndarray, pp: np.ndarray, omega: float,  # noqa: PLR0913
                    decay_per_rev: float, remaining_revs: float,
                    max_period: int = MAX_PERIOD) -> float:
    """Bound on how far (relative to the attractor's size, channel by channel as the labels
    scale it) a window's last Poincare points can still move before the planned record
    ends, ``remaining_revs`` later: min over periods p of r_p x (1 / (exp(sigma T_p /
    f_run) - 1) or remaining_revs / T_p), r_p the largest spread of a branch s[j::p] over the
    window, T_p = p (points per branch - 1) its span in revolutions, decay_per_rev = sigma /
    f_run. The first factor holds if the branch approaches its limit at least as fast as
    the slowest linear mode decays, and is used only where the window shows that rate (its
    second half's spread at most exp(-sigma half / f_run) of its first's); the second
    holds if the steps do not grow (checked: the second half's spread no larger than the
    first's, past round-off). inf where no period has a contracting branch or the window
    is not finite."""
    s = np.asarray(samples, float)
    if not np.all(np.isfinite(s)) or not np.all(np.isfinite(pp)) or decay_per_rev <= 0:
        return np.inf
    x = s / effective_scale(s, channel_scale=channel_scale(pp, omega))
    half = len(x) // 2
    best = np.inf
    for p in range(1, max_period + 1):
        m = len(x) // p
        if m < MIN_BRANCH:
            break

        def spread(part, p=p):
            return max(float(np.ptp(part[j::p], axis=0).max()) for j in range(p))

        first, second = spread(x[:half]), spread(x[half:])
        if second > max(first, CONTRACTION_FLOOR):
            continue
        span = p * (m - 1)
        # The linear rate only where the window shows it: the second half's spread at most
        # exp(-sigma half / f_run) of the first's (1 % slack for the branch ends).
        at_linear_rate = second <= 1.01 * first * np.exp(-decay_per_rev * half)
        factor = (1.0 / np.expm1(decay_per_rev * span) if at_linear_rate
                  else max(remaining_revs, 0.0) / span)
        best = min(best, spread(x) * factor)
    return best


def transient_cap(transient: np.ndarray, record_revs: int, settle_factor: float) -> np.ndarray:
    """Largest transient (revolutions) a variant may reach while settling."""
    base = np.maximum(np.asarray(transient, float), record_revs)
    return np.ceil(base * settle_factor).astype(np.int64)


class Windows:
    """Recorded windows of V variants (module doc): ``start`` (revolution), ``length``,
    ``done``; ``poincare`` (V, record_revs, C) holds the last record_revs samples, ``long``
    the whole window of the variants whose window is longer (row -> (length, C)), and the
    same for the twins' log separations (``twin``, ``long_twin``) when there are twins."""

    def __init__(self, transient: np.ndarray, settings, n_channels: int,
                 decay_per_rev: np.ndarray | None = None):
        s = settings
        V = len(transient)
        self.R = s.record_revs
        self.longest = s.record_revs * s.settle_record_factor
        self.settle_factor = s.settle_factor
        self.planned = np.asarray(transient, np.int64).copy()
        self.start = self.planned.copy()
        # Probe windows (module doc): only where the transient was planned from the decay.
        self.tol = s.converged_tol if s.transient_revs is None and s.converged_tol else None
        self.decay = (np.zeros(V) if decay_per_rev is None
                      else np.asarray(decay_per_rev, float))
        self.probing = np.zeros(V, dtype=bool)
        self.converged = np.zeros(V, dtype=bool)
        self.bound = np.full(V, np.nan)
        if self.tol is not None and decay_per_rev is not None:
            first = np.array([self._next_probe(k, -1) for k in range(V)], dtype=float)
            self.probing = np.isfinite(first)
            self.start = np.where(self.probing, first, self.planned).astype(np.int64)
        self.length = np.full(V, self.R, dtype=np.int64)
        self.cap = transient_cap(self.planned, self.R, s.settle_factor)
        self.done = np.zeros(V, dtype=bool)
        self.windows = np.ones(V, dtype=np.int64)
        self.poincare = np.full((V, self.R, n_channels), np.nan)
        self.long: dict[int, np.ndarray] = {}
        self.twin = np.full((V, self.R), np.nan) if s.twin else None
        self.long_twin: dict[int, np.ndarray] = {}

    def _next_probe(self, k: int, r: int) -> float:
        """Start of row k's first probe window after revolution r (inf: none left)."""
        p = FIRST_PROBE_REVS
        while p <= r:
            p *= 2
        return float(p) if p + self.R <= PROBE_SHARE * self.planned[k] else np.inf

    def end(self) -> np.ndarray:
        """Revolution at which each row's record would end as things stand (a probing row's:
        that of the planned record, which it reaches unless a probe converges)."""
        return np.where(self.probing, self.planned + self.R, self.start + self.length)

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

    def settle(self, r: np.ndarray, ended: np.ndarray, pp: np.ndarray, omega: np.ndarray
               ) -> np.ndarray:
        """Rows ``ended`` finished their window at their revolutions r (one per row of
        ended; pp: their peak-to-peak amplitudes): a probe that converged is done, one that
        did not hands on to the next probe or the planned transient; of the others, those
        that are steady, or may not go on, are done, the rest get a new, longer window from
        r + 1. Returns the rows with a new window."""
        again, probes = [], []
        r = np.broadcast_to(np.asarray(r, dtype=np.int64), np.shape(ended))
        for i, k in enumerate(ended):
            rk = int(r[i])
            nxt = rk + 1
            if self.probing[k]:
                left = self.planned[k] + self.R - (rk + 1)  # to the planned record's end
                bound = remaining_drift(self.record(k), pp[i], omega[k], self.decay[k], left)
                if bound <= self.tol and is_steady(self.record(k), pp[i], omega[k]):
                    # converged, and steady to the labels' own test: this probe is the record
                    self.done[k] = self.converged[k] = True
                    self.bound[k] = bound
                else:  # hand on to the next probe, or to the planned transient
                    after = self._next_probe(k, rk)
                    self.probing[k] = np.isfinite(after)
                    self.start[k] = int(after) if self.probing[k] else self.planned[k]
                    self.poincare[k] = np.nan
                    if self.twin is not None:
                        self.twin[k] = np.nan
                    probes.append(k)
                continue
            if (self.settle_factor > 1 and nxt <= self.cap[k]
                    and is_steady(self.record(k), pp[i], omega[k]) is False):
                again.append(k)
                self.windows[k] += 1
                self.start[k] = nxt
                self.length[k] = min(2 * self.length[k], self.longest)
                self.poincare[k] = np.nan
                if self.length[k] > self.R:
                    self.long[k] = np.full((self.length[k], self.poincare.shape[2]), np.nan)
                    if self.twin is not None:
                        self.twin[k] = np.nan
                        self.long_twin[k] = np.full(self.length[k], np.nan)
            else:
                self.done[k] = True
        return np.asarray(again + probes, dtype=np.int64)
