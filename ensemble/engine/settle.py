"""Settle before giving up, and stop the transient early where the motion is steady.

**Probe windows.** The planned transient (18 e-folds of the slowest linear mode,
``ensemble.engine.integration``) is an upper bound: a variant whose plan is long records a
probe window of ``record_revs`` revolutions at ``FIRST_PROBE_REVS`` revolutions, then at
twice that, ... while two windows from there end before the planned record starts. A probe
ends the transient in one of two ways (the table's ``transient_stop``):

- ``converged``: its Poincare map has converged, by an a-posteriori bound
  (:func:`remaining_drift`): a periodic branch whose points approach their limit at least
  as fast as the slowest linear mode decays, exp(-sigma t), and that moved by r over a span
  of T revolutions, is within r / (exp(sigma T / f_run) - 1) of that limit (used where the
  probe shows that rate); one whose steps do not grow moves by at most r x (revolutions left
  to the planned record) / T (used otherwise). The bound must be below
  ``IntegrationSettings.converged_tol`` (1e-6 of the attractor's size: a thousandth of the
  period tolerance of the labels), the branch's spread over the second half of the probe no
  larger than over the first (it contracts: no orbit is being left), and the window steady
  to the labels' own test (``is_steady``);
- ``steady`` (``IntegrationSettings.early_stop``): the probe and the window right after it
  are each steady to the labels' test, the two joined are too (twice the record: a slow
  relaxation of fewer than eight cycles per 2 x record_revs is 'slow content', a periodic
  orbit that creeps by more than the period tolerance over both no longer repeats), and
  nothing creeps (:func:`creep`): extrapolated to the planned record's end, a periodic
  branch moves by less than the period tolerance (``remaining_drift``), an aperiodic set's
  mean or spread by less than the trend tolerance, where its trend is significant, and an
  aperiodic record does not close onto a period before then (:func:`locking`). The
  second window is the record. A steady window whose pair fails is the first of the next
  pair.

A probe that fails only hands the integration on to the next probe, or to the planned
transient (it was transient anyway), so motion that never passes is recorded where it was
planned, bit for bit as without probes. ``transient_bound`` is the bound on the record's
remaining drift (inf for aperiodic motion).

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

from ..analysis.poincare import MAX_PERIOD, RTOL, detect_period, effective_scale
from ..analysis.steady import T_CRIT, TREND_TOL, SteadyState, block_trend, check_steady

FIRST_PROBE_REVS = 256  # revolutions before the first probe window
PROBE_WINDOWS = 2  # a probe starts where this many windows end before the planned record
MIN_BRANCH = 6  # points per branch of a period in a probe
CONTRACTION_FLOOR = 1e-11  # relative spread under which round-off hides the trend
NEAR_PERIOD = 0.1  # repeat residual below which an aperiodic record may be closing onto a period


def channel_scale(pp: np.ndarray, omega: float) -> np.ndarray:
    """Attractor size per Poincare channel: the window's peak-to-peak of y23, z23, y26,
    z26, y_p (m) and Omega times it for their velocities (m/s)."""
    pp = np.asarray(pp, float)
    return np.concatenate([pp, omega * pp])


def steady_state(samples: np.ndarray, pp: np.ndarray, omega: float,
                 max_period: int = MAX_PERIOD) -> SteadyState | None:
    """The classifier's steady-state check of one window; None when the window is too
    short to judge (fewer revolutions than the tests need) or not finite."""
    if not np.all(np.isfinite(samples)) or not np.all(np.isfinite(pp)):
        return None
    try:
        return check_steady(samples, max_period=max_period,
                            channel_scale=channel_scale(pp, omega))
    except ValueError:
        return None


def is_steady(samples: np.ndarray, pp: np.ndarray, omega: float,
              max_period: int = MAX_PERIOD) -> bool | None:
    """:func:`steady_state`'s verdict (None: the window cannot be judged)."""
    v = steady_state(samples, pp, omega, max_period)
    return None if v is None else v.steady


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


# Many arguments on purpose: the record, its scales, the two rates, and its verdict.
def creep(samples: np.ndarray, pp: np.ndarray, omega: float,  # noqa: PLR0913
          decay_per_rev: float, remaining_revs: float,
          verdict: SteadyState | None = None) -> float:
    """How far (relative to the attractor's size, as the labels scale it) a steady record
    of two windows would still move by the planned record's end, ``remaining_revs`` later,
    over the tolerance of the labels' test that it would cross; above 1 the record creeps,
    too slowly for its own test to see, but not for the planned record.

    A periodic record (period p): its :func:`remaining_drift`, or where its branches do
    not contract (round-off, or a slow drift) their spread r over the record's span
    T = p (points per branch - 1) carried on at that pace, r x remaining_revs / T; over
    the period tolerance RTOL. An aperiodic one, the larger of: the largest significant
    (t > T_CRIT) trend of a block mean or spread (``ensemble.analysis.steady.block_trend``)
    carried on over remaining_revs, over TREND_TOL; and ``locking`` (an orbit still
    closing onto a period). ``verdict``: the record's :func:`steady_state`, if the caller
    has it (it says whether the record is periodic)."""
    s = np.asarray(samples, float)
    cs = channel_scale(pp, omega)
    scale = effective_scale(s, channel_scale=cs)
    p = (verdict or check_steady(s, channel_scale=cs)).period
    left = max(remaining_revs, 0.0)
    if p is not None:
        bound = remaining_drift(s, pp, omega, decay_per_rev, remaining_revs)
        if not np.isfinite(bound):
            x = s / scale
            spread = max(float(np.ptp(x[j::p], axis=0).max()) for j in range(p))
            bound = spread * left / (p * (len(x) // p - 1))
        return bound / RTOL
    change, t = block_trend(s, scale)
    trend = change * left / len(s) / TREND_TOL if t > T_CRIT else 0.0
    return max(trend, locking(s, cs, left))


def locking(samples: np.ndarray, channel_scale_: np.ndarray, remaining_revs: float) -> float:
    """An aperiodic record of two windows that is still closing onto a period: for each
    candidate period p whose repeat residual r_p (``ensemble.analysis.poincare.
    detect_period``, relative to the attractor's size) is below NEAR_PERIOD in the second
    window and smaller than in the first, the revolutions n_p until it reaches the period
    tolerance RTOL at that pace (a geometric approach: r_p shrinks by the same factor every
    window); returns remaining_revs / min n_p (above 1: it would repeat, and be labelled
    P_p, before the planned record ends), 0 if no period is closing. A torus near a
    resonance that locks into it looks stationary to the labels' tests while it closes."""
    s = np.asarray(samples, float)
    m = len(s) // 2
    first, second = (detect_period(h, channel_scale=channel_scale_).residual
                     for h in (s[:m], s[m:2 * m]))
    closing = (second < first) & (second <= NEAR_PERIOD) & (second > 0)
    if not closing.any():
        return 0.0
    with np.errstate(divide="ignore"):
        n = m * np.log(RTOL / second[closing]) / np.log(second[closing] / first[closing])
    n = np.maximum(n, 1.0)
    return float(max(remaining_revs, 0.0) / n.min())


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
        planned_from_decay = s.transient_revs is None
        self.tol = s.converged_tol if planned_from_decay and s.converged_tol else None
        self.early = planned_from_decay and s.early_stop
        self.decay = (np.zeros(V) if decay_per_rev is None
                      else np.asarray(decay_per_rev, float))
        self.probing = np.zeros(V, dtype=bool)
        self.stop = np.full(V, "planned", dtype=object)  # why the record starts where it does
        self.bound = np.full(V, np.nan)
        # a steady probe's record and extremes, while the window after it runs (its pair)
        self.previous: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        if (self.tol is not None or self.early) and decay_per_rev is not None:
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

    @property
    def converged(self) -> np.ndarray:
        """Rows whose record is a probe that ended the transient before the plan."""
        return self.stop != "planned"

    def _next_probe(self, k: int, r: int) -> float:
        """Start of row k's first probe window after revolution r (inf: none left)."""
        p = FIRST_PROBE_REVS
        while p <= r:
            p *= 2
        return float(p) if p + PROBE_WINDOWS * self.R <= self.planned[k] else np.inf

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

    # Many arguments on purpose: the rows, where they ended, their extremes and speeds.
    def settle(self, r: np.ndarray, ended: np.ndarray, lo: np.ndarray,  # noqa: PLR0913
               hi: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Rows ``ended`` finished their window at their revolutions r (one per row of
        ended; lo, hi: the window's extremes of the output DOFs, m): a probe that ends the
        transient (module doc) is done, a steady one is followed by the window of its pair,
        any other hands on to the next probe or the planned transient; of the others, those
        that are steady, or may not go on, are done, the rest get a new, longer window from
        r + 1. Returns the rows with a new window."""
        again, probes = [], []
        r = np.broadcast_to(np.asarray(r, dtype=np.int64), np.shape(ended))
        for i, k in enumerate(ended):
            rk = int(r[i])
            nxt = rk + 1
            pp = hi[i] - lo[i]
            if self.probing[k]:
                steady = bool(is_steady(self.record(k), pp, omega[k]))
                if not self._probe_ends_transient(k, rk, lo[i], hi[i], omega[k], steady):
                    self._next_window_of_probe(k, rk, lo[i], hi[i], steady)
                    self.poincare[k] = np.nan
                    if self.twin is not None:
                        self.twin[k] = np.nan
                    probes.append(k)
                continue
            if (self.settle_factor > 1 and nxt <= self.cap[k]
                    and is_steady(self.record(k), pp, omega[k]) is False):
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

    # Many arguments on purpose: the row, where it ended, its extremes, speed and verdict.
    def _probe_ends_transient(self, k: int, rk: int, lo: np.ndarray,  # noqa: PLR0913
                              hi: np.ndarray, omega: float, steady: bool) -> bool:
        """Whether row k's probe, ended at revolution rk (``steady`` to the labels' test),
        is its record (module doc): converged by the bound, or the second of two steady
        windows; sets done, stop and bound if so."""
        rec, pp = self.record(k), hi - lo
        left = self.planned[k] + self.R - (rk + 1)  # to the planned record's end
        bound = remaining_drift(rec, pp, omega, self.decay[k], left)
        if self.tol is not None and steady and bound <= self.tol:
            self.done[k] = True
            self.stop[k], self.bound[k] = "converged", bound
            return True
        if not (self.early and steady and k in self.previous):
            return False
        first, lo0, hi0 = self.previous[k]
        both = np.concatenate([first, rec])
        pp2 = np.maximum(hi, hi0) - np.minimum(lo, lo0)
        joined = steady_state(both, pp2, omega)
        if not (joined is not None and joined.steady
                and creep(both, pp2, omega, self.decay[k], left, joined) <= 1.0):
            return False
        del self.previous[k]
        self.done[k] = True
        self.stop[k], self.bound[k] = "steady", bound
        return True

    # Many arguments on purpose: the row, where it ended, its extremes and verdict.
    def _next_window_of_probe(self, k: int, rk: int, lo: np.ndarray,  # noqa: PLR0913
                              hi: np.ndarray, steady: bool) -> None:
        """Where row k goes on after a probe that did not end its transient: a steady
        probe (with early stop) is followed at once by the window of its pair, if that ends
        before the planned record; any other hands on to the next probe, or to the planned
        transient."""
        self.previous.pop(k, None)
        pair_fits = rk + 1 + self.R <= self.planned[k]
        if self.early and pair_fits and steady:
            self.previous[k] = (self.record(k).copy(), lo.copy(), hi.copy())
            self.start[k] = rk + 1
            return
        after = self._next_probe(k, rk)
        self.probing[k] = np.isfinite(after)
        self.start[k] = int(after) if self.probing[k] else self.planned[k]
