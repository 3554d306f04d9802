"""Windowed amplitude spectrum, peak naming relative to the running speed, and the 1x fit.

Amplitude spectrum of x_j = x(t0 + j dt), j = 0..N-1 (periodic Hann window
w_j = 0.5 - 0.5 cos(2 pi j / N)):

    X_k = sum_j w_j (x_j - mean(x)) exp(-2 pi i j k / N),   f_k = k / (N dt)  [Hz]
    A_k = 2 |X_k| / sum_j w_j   (k >= 1; the Nyquist bin of an even N uses 1 |X_k| / sum_j w_j)

sum_j w_j = N/2, i.e. the coherent gain 0.5 is divided out, so a sine of amplitude A centred on a
bin reads A. The mean is removed before windowing (it is returned separately as ``mean``), so the
DC bin is 0 and the window's DC leakage does not mask low-frequency lines.

Between bins the Hann peak reads low (scalloping, down to 0.849 A at half a bin). A peak at bin k
is refined from the larger neighbour k+s (s = +-1), ratio a = A_{k+s} / A_k, with the exact
two-bin relation of the Hann kernel (Grandke 1983):

    delta = (2 a - 1) / (a + 1)          (offset in bins, 0 <= delta <= 1/2)
    f = (k + s delta) df,   A = A_k (1 - delta^2) / sinc(delta)

which is exact for an isolated pure sine; neighbouring lines and noise bias it slightly.

Naming (``name_frequency``): order = f / f_run. Candidates are reduced rationals p/q (q <= 12):
'1x', '2x', '1x/2', '1x/3', '4x/3', ...; and with natural frequencies fn_i: 'fn1', 'm x+fn1',
'm x-fn1', 'fn1-m x' (m = 1..3). A candidate matches when |f - f_candidate| <= tol_bins * df with
tol_bins = 0.5 by default (refined isolated peaks sit within ~0.01 bin of the truth; half a bin is
the resolution limit, below which two candidate lines cannot be told apart anyway). Among matches
the simplest wins, complexity q for p/q, 1 for fn_i, 1 + m for combinations; ties go to the
closest. Unmatched peaks get label ''.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction

import numpy as np
import pandas as pd
from scipy.ndimage import median_filter

MAX_DENOMINATOR = 12  # largest q in the p/q labels
TOL_BINS = 0.5  # label matching tolerance, in frequency bins df = 1 / (N dt)
PEAK_REL_HEIGHT = 1e-3  # peaks below this fraction of the largest amplitude are not listed
PEAK_MIN_SNR = 10.0  # amplitude over the local median floor (20 dB) for a listed peak
FLOOR_HALF_WIDTH = 16  # bins each side in the running-median floor


@dataclass(frozen=True)
class Spectrum:
    """One-sided Hann amplitude spectrum of a real record."""

    freq_hz: np.ndarray  # f_k = k df, k = 0..N//2
    amplitude: np.ndarray  # A_k, same units as x (sine amplitude, not RMS)
    df: float  # frequency resolution 1 / (N dt), Hz
    mean: float  # mean of x, removed before windowing
    n: int  # number of samples


@dataclass(frozen=True)
class HarmonicFit:
    """Least-squares component x ~ amplitude cos(order Omega t + phase)."""

    order: float  # multiple of the spin speed (1.0 for 1x, 0.5 for 1x/2)
    amplitude: float  # units of x
    phase: float  # rad, in (-pi, pi]
    mean: float  # fitted constant term
    residual_rms: float  # RMS of x minus the whole fit
    n_rev: float  # revolutions of the 1x covered by the fitted samples


def amplitude_spectrum(x: np.ndarray, dt: float) -> Spectrum:
    """Hann-windowed one-sided amplitude spectrum, coherent-gain corrected (see module doc)."""
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or x.size < 8:
        raise ValueError("x must be a 1-D record of at least 8 samples")
    if not dt > 0:
        raise ValueError("dt must be > 0")
    n = x.size
    mean = float(x.mean())
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(n) / n)
    amp = np.abs(np.fft.rfft(w * (x - mean))) * (2.0 / w.sum())
    amp[0] = 0.0
    if n % 2 == 0:
        amp[-1] *= 0.5
    return Spectrum(np.fft.rfftfreq(n, dt), amp, 1.0 / (n * dt), mean, n)


def local_floor(values: np.ndarray, half_width: int = FLOOR_HALF_WIDTH) -> np.ndarray:
    """Running median over 2 half_width + 1 bins: the broadband floor under the lines, the
    record mirrored about its ends (scipy.ndimage's "reflect": d c b a | a b c d | d c b a).

    Records shorter than the window take the same median in NumPy: scipy 1.17's
    median_filter returned unset memory (values like 2e-322) for 2 or 4 samples with a
    window of 33 (``tests/test_spectrum.py``)."""
    x = np.asarray(values, dtype=np.float64)
    size = 2 * half_width + 1
    if x.size >= size or x.size == 0:
        return median_filter(x, size=size, mode="reflect")
    m = np.mod(np.arange(-half_width, x.size + half_width), 2 * x.size)
    padded = x[np.where(m >= x.size, 2 * x.size - 1 - m, m)]
    return np.median(np.lib.stride_tricks.sliding_window_view(padded, size), axis=1)


def refine_peak(amp: np.ndarray, k: int) -> tuple[float, float]:
    """(bin position k + s delta, amplitude) of the Hann peak at bin k (module doc equation)."""
    if k <= 0 or k >= amp.size - 1 or amp[k] <= 0.0:
        return float(k), float(amp[k])
    s = 1 if amp[k + 1] >= amp[k - 1] else -1
    a = amp[k + s] / amp[k]
    delta = min(max((2.0 * a - 1.0) / (a + 1.0), 0.0), 0.5)
    return k + s * delta, float(amp[k] * (1.0 - delta**2) / np.sinc(delta))


def local_maxima(x: np.ndarray, height: float, distance: int) -> np.ndarray:
    """Indices of the local maxima of x with x >= height, none within ``distance`` bins of
    a higher one kept before it: scipy.signal.find_peaks(x, height=height,
    distance=distance), the same indices (``tests/test_spectrum.py`` compares them), in
    NumPy (scipy.signal takes about a second to import, in every worker process).

    A maximum is a run of equal samples, neither the first nor the last run, above both
    neighbouring runs, at the run's middle sample (the left one of two). The distance rule
    keeps the highest first (ties in ``np.argsort``'s order, as scipy's) and drops every
    other maximum closer than ``distance``; only maxima with a neighbour that close take
    part in it."""
    x = np.asarray(x, dtype=np.float64)
    if x.size < 3:
        return np.zeros(0, dtype=np.intp)
    start = np.flatnonzero(np.concatenate(([True], x[1:] != x[:-1])))
    end = np.concatenate((start[1:] - 1, [x.size - 1]))
    v = x[start]
    inner = np.flatnonzero((v[1:-1] > v[:-2]) & (v[1:-1] > v[2:])) + 1
    peaks = (start[inner] + end[inner]) // 2
    peaks = peaks[x[peaks] >= height]
    if peaks.size < 2:
        return peaks
    close = np.diff(peaks) < distance
    if not close.any():
        return peaks
    keep = np.ones(peaks.size, dtype=bool)
    near = np.zeros(peaks.size, dtype=bool)
    near[:-1] |= close
    near[1:] |= close
    order = np.argsort(x[peaks])[::-1]
    for j in order[near[order]]:
        if not keep[j]:
            continue
        k = j - 1
        while k >= 0 and peaks[j] - peaks[k] < distance:
            keep[k] = False
            k -= 1
        k = j + 1
        while k < peaks.size and peaks[k] - peaks[j] < distance:
            keep[k] = False
            k += 1
    return peaks[keep]


def name_frequency(
    freq_hz: float,
    f_run: float,
    tol_hz: float,
    *,
    natural_hz: tuple[float, ...] = (),
    max_den: int = MAX_DENOMINATOR,
    max_comb: int = 3,
) -> tuple[str, float]:
    """Label of a frequency relative to f_run (Hz) and its target frequency (nan if none).

    Rules and tolerance in the module docstring.
    """
    best: tuple[float, float, str, float] | None = None  # (complexity, error, label, target)

    def offer(complexity: float, target: float, label: str) -> None:
        nonlocal best
        err = abs(freq_hz - target)
        if target > 0 and err <= tol_hz and (best is None or (complexity, err) < best[:2]):
            best = (complexity, err, label, target)

    order = freq_hz / f_run
    for q in range(1, max_den + 1):
        p = round(order * q)
        if p >= 1 and math.gcd(p, q) == 1:
            offer(q, p * f_run / q, f"{p}x" if q == 1 else f"{p}x/{q}")
    for i, fn in enumerate(natural_hz, start=1):
        offer(1, fn, f"fn{i}")
        for m in range(1, max_comb + 1):
            offer(1 + m, m * f_run + fn, f"{m}x+fn{i}")
            offer(1 + m, m * f_run - fn, f"{m}x-fn{i}")
            offer(1 + m, fn - m * f_run, f"fn{i}-{m}x")
    return ("", float("nan")) if best is None else (best[2], best[3])


# Many arguments on purpose: keyword-only options, each with a default.
def spectrum_peaks(  # noqa: PLR0913
        x: np.ndarray,
        dt: float,
        f_run: float | None = None,
        *,
        natural_hz: tuple[float, ...] = (),
        n_peaks: int = 20,
        rel_height: float = PEAK_REL_HEIGHT,
        min_snr: float = PEAK_MIN_SNR,
        tol_bins: float = TOL_BINS,
        max_den: int = MAX_DENOMINATOR,
        ) -> pd.DataFrame:
    """Strongest peaks of the Hann spectrum of x, refined and named relative to f_run (Hz).

    A peak is a local maximum at least 3 bins from a stronger one, with amplitude
    >= rel_height * max(A) and >= min_snr * local median floor. Returns a DataFrame sorted by
    amplitude, columns: freq_hz, amplitude, order (freq / f_run, nan without f_run),
    label ('' if unnamed), target_hz (frequency of the label), snr (amplitude / floor).
    """
    spec = amplitude_spectrum(x, dt)
    amp = spec.amplitude
    cols = ["freq_hz", "amplitude", "order", "label", "target_hz", "snr"]
    if amp.max() <= 0.0:
        return pd.DataFrame(columns=cols)
    floor = local_floor(amp)
    idx = local_maxima(amp, rel_height * amp.max(), 3)
    rows = []
    for k in idx:
        snr = amp[k] / floor[k] if floor[k] > 0 else np.inf
        if snr < min_snr:
            continue
        pos, a = refine_peak(amp, int(k))
        f = pos * spec.df
        label, target = "", float("nan")
        if f_run is not None:
            label, target = name_frequency(f, f_run, tol_bins * spec.df,
                                           natural_hz=tuple(natural_hz), max_den=max_den)
        rows.append((f, a, f / f_run if f_run else float("nan"), label, target, snr))
    df = pd.DataFrame(rows, columns=cols)
    return df.sort_values("amplitude", ascending=False, ignore_index=True).head(n_peaks)


def _fundamental_revs(orders: tuple[float, ...]) -> int:
    """Revolutions of the 1x in one common period of all orders (lcm of their denominators)."""
    q = 1
    for o in orders:
        q = math.lcm(q, Fraction(o).limit_denominator(MAX_DENOMINATOR).denominator)
    return q


def fit_harmonics(
    x: np.ndarray, dt: float, omega: float, *, t0: float = 0.0, orders: tuple[float, ...] = (1.0,)
) -> tuple[HarmonicFit, ...]:
    """Least-squares fit x(t) ~ c0 + sum_h [a_h cos(h Omega t) + b_h sin(h Omega t)].

    t = t0 + j dt [s], omega = spin speed Omega [rad/s]. Uses the longest leading part of the
    record that spans an integer number of common periods of all orders (an integer number of
    revolutions when only integer orders are fitted; falls back to integer revolutions when the
    record is shorter than one common period). With A cos(h Omega t + phase) =
    A cos(phase) cos(h Omega t) - A sin(phase) sin(h Omega t):  A = hypot(a, b),
    phase = atan2(-b, a).
    """
    x = np.asarray(x, dtype=np.float64)
    if x.ndim != 1 or not dt > 0 or not omega > 0:
        raise ValueError("need a 1-D x, dt > 0 and omega > 0")
    orders = tuple(float(o) for o in orders)
    t_rev = 2.0 * np.pi / omega
    duration = x.size * dt
    revs = _fundamental_revs(orders) * math.floor(duration / (_fundamental_revs(orders) * t_rev))
    if revs == 0:
        revs = math.floor(duration / t_rev)
    if revs == 0:
        raise ValueError("record shorter than one revolution")
    n = min(x.size, int(round(revs * t_rev / dt)))
    t = t0 + dt * np.arange(n)
    cols = [np.ones(n)]
    for h in orders:
        cols += [np.cos(h * omega * t), np.sin(h * omega * t)]
    design = np.column_stack(cols)
    coef, *_ = np.linalg.lstsq(design, x[:n], rcond=None)
    resid = float(np.sqrt(np.mean((x[:n] - design @ coef) ** 2)))
    fits = []
    for i, h in enumerate(orders):
        a, b = coef[1 + 2 * i], coef[2 + 2 * i]
        fits.append(HarmonicFit(h, float(np.hypot(a, b)), float(np.arctan2(-b, a)),
                                float(coef[0]), resid, n * dt / t_rev))
    return tuple(fits)


def fit_1x(
    x: np.ndarray, dt: float, omega: float, *, t0: float = 0.0,
    other_orders: tuple[float, ...] = (),
) -> HarmonicFit:
    """Amplitude and phase of the 1x component, x ~ A cos(Omega t + phase) (see fit_harmonics).

    other_orders (e.g. (0.5, 2.0)) are fitted alongside so that known lines do not leak into 1x.
    """
    return fit_harmonics(x, dt, omega, t0=t0, orders=(1.0, *other_orders))[0]
