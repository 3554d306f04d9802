"""Has a once-per-revolution Poincare record reached steady state?

Two branches, chosen by the period check of ``poincare.detect_period`` on the last half:

1. Periodic tail (period p found). Steady iff the raw repeat residual r_p <= rtol (1e-3 of the
   attractor extent, the period tolerance itself) and the period is resolved. A record that
   repeats only after removing a linear trend of each branch (``drifting``) is a slowly
   decaying transient onto P_p and is reported not steady ('drift'); that is the strict reading
   on purpose: a drift larger than the repeat tolerance is not guessed away. A period whose
   smaller candidates also nearly repeat (within 10 rtol, ``PeriodResult.resolved`` False) is
   reported not steady ('unresolved period'): the record is too close to the tolerance to tell
   P_p from a P_q it is still converging to.

2. Aperiodic tail. Statistics per channel, normalised by the effective scale S_c of the whole
   record (extent with the floors of ``poincare.effective_scale``):

   * halves A (first) and B (second), max over channels: mean_shift = |mean_B - mean_A| / S_c;
     spread_ratio and extent_ratio = max(q_B / q_A, q_A / q_B) for q = std and peak-to-peak
     (rtol S_c added to both, so noise-level spreads compare equal). Not steady
     ('halves differ') if mean_shift > SHIFT_TOL = 0.2 or a ratio > RATIO_TOL = 2. Measured on
     Ueda's chaotic attractor (windows of 100 / 200 / 300 samples): largest mean_shift 0.14
     (300), largest spread ratio 1.93 / 1.47 / 1.29 and extent ratio 1.68 / 1.22 / 1.14; a record
     that still contains the decay onto its attractor has ratios >> 2.
   * line structure: per channel, the strongest spectral line of the whole record (Hann,
     ``spectrum``) is measured in each half (refined amplitude A, floor F = running median of the
     amplitude spectrum, relative floor nu = F / A). Where it is a line in both halves
     (A >= LINE_SNR F, LINE_SNR = 10), not steady ('line changes') if its relative change
     |A_B - A_A| / max(A_A, A_B) > max(LINE_TOL, LINE_SIGMA sqrt(nu_A^2 + nu_B^2)),
     LINE_TOL = 0.01, LINE_SIGMA = 5: the change must exceed 1 % and 5 times the amplitude error
     that the floor can cause, so the random line amplitudes of chaos (nu ~ 0.01-0.1) do not
     count. This catches a slowly decaying spiral (damped free vibration strobed at 1x, ratio
     exp(-n/(2 tau))) for tau up to ~30 n revolutions; a steady torus keeps its line amplitudes
     to ~1e-3 (leakage of the other lines; Hann skirts give nu ~ 1e-3).
   * trend: the record cut into N_BLOCKS = 8 blocks; block mean and block std of every channel
     are fitted with a line in the block index; trend = fitted change over the record / S_c,
     t = slope / standard error (6 degrees of freedom). Not steady ('trend') if, for any channel
     and statistic, |trend| > TREND_TOL = 0.02 and t > T_CRIT = 8. Over 150 windows of 300
     samples of Ueda's chaotic attractor the largest t was 6.1 (99th percentile 5.0), so chaos
     passes; a drift of the mean of an aperiodic set gives t >> 8.

   * slow content: per channel, the share of the (Hann-windowed, mean-free) variance at fewer
     than SLOW_CYCLES = 8 cycles per record. Not steady ('slow content') if it exceeds
     SLOW_TOL = 0.5 in any channel: the record then holds fewer than eight cycles of the
     motion that dominates that channel (a slow relaxation, a torus with a small rotation
     number, a slowly beating one), too few for the chaos indicators, which read such a
     record as diffusion (0-1 test) or as broadband (spectrum): a loosened pedestal on a
     2 N/m bolt creeps down for ~80 revolutions and bounces off its base, three times in 256
     revolutions (share 0.87), and was called chaotic. Over 73 windows of 256 samples of
     Ueda's chaotic attractor the largest share was 0.30; the logistic map at r = 4 0.12.

A quasi-periodic orbit whose rotation number is so close to a rational that the record does not
fill its invariant curve also fails these tests: the record is then too short to decide, and
'transient' is the honest answer (``ensemble.engine.settle`` then tries a longer record).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .poincare import (
    FLOOR_REL,
    MAX_PERIOD,
    RTOL,
    PeriodResult,
    as_samples,
    detect_period,
    effective_scale,
)
from .spectrum import amplitude_spectrum, local_floor, refine_peak

SHIFT_TOL = 0.2
RATIO_TOL = 2.0
TREND_TOL = 0.02
T_CRIT = 8.0
N_BLOCKS = 8
LINE_SNR = 10.0
LINE_TOL = 0.01
LINE_SIGMA = 5.0
SLOW_CYCLES = 8
SLOW_TOL = 0.5


@dataclass(frozen=True)
class SteadyState:
    """Verdict of the steady-state check and the numbers behind it."""

    steady: bool
    reason: str  # 'periodic' | 'drift' | 'unresolved period' | 'halves differ'
    #              | 'line changes' | 'trend' | 'slow content' | 'aperiodic, stationary'
    period: int | None  # period of the tail (the one it drifts toward when reason == 'drift')
    drift: float  # raw repeat residual r_p at that period (<= rtol: steady), nan if aperiodic
    mean_shift: float  # halves, max over channels, / scale
    spread_ratio: float  # halves, max over channels of max(std_B / std_A, std_A / std_B)
    extent_ratio: float  # the same for the peak-to-peak
    line_change: float  # relative line amplitude change over its allowance (nan if no line)
    trend: float  # largest |fitted change| of block mean/std over the record, / scale
    trend_t: float  # t-statistic of that trend
    period_check: PeriodResult
    slow: float = float("nan")  # largest share of a channel's variance below SLOW_CYCLES


def _half_stats(s: np.ndarray, scale: np.ndarray, rtol: float) -> tuple[float, float, float]:
    """(mean_shift, spread_ratio, extent_ratio) of the two halves (module doc)."""
    m = s.shape[0] // 2
    a, b = s[s.shape[0] - 2 * m: s.shape[0] - m], s[-m:]
    shift = np.abs(b.mean(axis=0) - a.mean(axis=0)) / scale
    eps = rtol * scale

    def ratio(qa: np.ndarray, qb: np.ndarray) -> float:
        r = (qb + eps) / (qa + eps)
        return float(np.maximum(r, 1.0 / r).max())

    return (float(shift.max()), ratio(a.std(axis=0), b.std(axis=0)),
            ratio(np.ptp(a, axis=0), np.ptp(b, axis=0)))


def line_change(s: np.ndarray, *, line_tol: float = LINE_TOL) -> float:
    """Largest relative amplitude change of a line between halves, over the allowed change.

    Returns max_c |A_B - A_A| / max(A_A, A_B) / max(1, LINE_SIGMA sqrt(nu_A^2 + nu_B^2) /
    line_tol), so that > line_tol means 'line changes' (module doc); nan if no channel has a line.
    """
    m = s.shape[0] // 2
    halves = (s[s.shape[0] - 2 * m: s.shape[0] - m], s[-m:])
    worst = float("nan")
    for c in range(s.shape[1]):
        full = amplitude_spectrum(s[:, c], 1.0)
        if full.amplitude.max() <= 0.0:
            continue
        f_line = full.freq_hz[int(np.argmax(full.amplitude))]
        amps, nus = [], []
        for h in halves:
            sp = amplitude_spectrum(h[:, c], 1.0)
            k0 = int(round(f_line / sp.df))
            lo, hi = max(1, k0 - 1), min(sp.amplitude.size - 1, k0 + 1)
            k = lo + int(np.argmax(sp.amplitude[lo: hi + 1]))
            floor = local_floor(sp.amplitude)[k]
            if not sp.amplitude[k] >= LINE_SNR * floor:
                break
            amps.append(refine_peak(sp.amplitude, k)[1])
            nus.append(floor / sp.amplitude[k])
        else:
            allowed = max(1.0, LINE_SIGMA * float(np.hypot(*nus)) / line_tol)
            change = abs(amps[1] - amps[0]) / max(amps) / allowed
            worst = change if not change <= worst else worst
    return worst


def block_trend(
    s: np.ndarray, scale: np.ndarray, *, n_blocks: int = N_BLOCKS, trend_tol: float = TREND_TOL,
    t_crit: float = T_CRIT,
) -> tuple[float, float]:
    """(|fitted change over the record| / S, t) of the block mean / std trend that decides.

    The largest change among those with |change| > trend_tol and t > t_crit, else the largest.
    """
    m = s.shape[0] // n_blocks
    blocks = s[s.shape[0] - m * n_blocks:].reshape(n_blocks, m, -1)
    stats = np.concatenate([blocks.mean(axis=1), blocks.std(axis=1)], axis=1)
    stats = stats / np.concatenate([scale, scale])
    i = np.arange(n_blocks, dtype=np.float64) - 0.5 * (n_blocks - 1)
    slope = (i @ stats) / (i @ i)
    resid = stats - stats.mean(axis=0) - np.outer(i, slope)
    se = np.sqrt((resid**2).sum(axis=0) / (n_blocks - 2) / (i @ i))
    change = slope * n_blocks
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(se > 0, np.abs(slope) / se, np.where(slope != 0, np.inf, 0.0))
    significant = (np.abs(change) > trend_tol) & (t > t_crit)
    j = int(np.argmax(np.where(significant, np.abs(change), -1.0))) if significant.any() \
        else int(np.argmax(np.abs(change)))
    return float(abs(change[j])), float(t[j])


def slow_content(s: np.ndarray, scale: np.ndarray | None = None, *, rtol: float = RTOL,
                 cycles: int = SLOW_CYCLES) -> float:
    """Largest share over channels of the mean-free, Hann-windowed variance at fewer than
    ``cycles`` cycles per record (module doc); channels that move by no more than rtol of
    their effective ``scale`` (noise level, as for the other tests) are left out; nan if
    none is left."""
    worst = float("nan")
    w = np.hanning(s.shape[0])
    for c in range(s.shape[1]):
        x = s[:, c] - s[:, c].mean()
        if not np.ptp(x) > (0.0 if scale is None else rtol * scale[c]):
            continue
        power = np.abs(np.fft.rfft(x * w)) ** 2
        total = power[1:].sum()
        share = float(power[1:cycles].sum() / total) if total > 0 else 0.0
        worst = share if not share <= worst else worst
    return worst


def check_steady(  # noqa: PLR0913
        samples: np.ndarray,
        *,
        max_period: int = MAX_PERIOD,
        rtol: float = RTOL,
        floor_rel: float = FLOOR_REL,
        atol: float | np.ndarray = 0.0,
        channel_scale: np.ndarray | None = None,
        shift_tol: float = SHIFT_TOL,
        ratio_tol: float = RATIO_TOL,
        trend_tol: float = TREND_TOL,
        t_crit: float = T_CRIT,
        line_tol: float = LINE_TOL,
        ) -> SteadyState:
    """Steady-state verdict of a Poincare record (n_rev, n_channels); rules in the module doc."""
    s = as_samples(samples)
    pc = detect_period(s, max_period=max_period, rtol=rtol, floor_rel=floor_rel, atol=atol,
                       channel_scale=channel_scale)
    if s.shape[0] < 2 * N_BLOCKS:
        raise ValueError(f"need >= {2 * N_BLOCKS} samples")
    scale = effective_scale(s, rtol=rtol, floor_rel=floor_rel, atol=atol,
                            channel_scale=channel_scale)
    shift, spread, ext = _half_stats(s, scale, rtol)
    trend, t = block_trend(s, scale, trend_tol=trend_tol, t_crit=t_crit)
    if pc.period is not None:
        drift = float(pc.residual[pc.period - 1])
        reason = "drift" if pc.drifting else "periodic" if pc.resolved else "unresolved period"
        return SteadyState(reason == "periodic", reason, pc.period, drift, shift, spread, ext,
                           float("nan"), trend, t, pc)
    lc = line_change(s, line_tol=line_tol)
    slow = slow_content(s, scale, rtol=rtol)
    if shift > shift_tol or spread > ratio_tol or ext > ratio_tol:
        verdict, reason = False, "halves differ"
    elif lc > line_tol:
        verdict, reason = False, "line changes"
    elif trend > trend_tol and t > t_crit:
        verdict, reason = False, "trend"
    elif slow > SLOW_TOL:
        verdict, reason = False, "slow content"
    else:
        verdict, reason = True, "aperiodic, stationary"
    return SteadyState(verdict, reason, None, float("nan"), shift, spread, ext, lc, trend, t, pc,
                       slow)
