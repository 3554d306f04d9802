"""Indicators that tell chaotic from regular (quasi-periodic) aperiodic motion.

Thresholds (each indicator's verdict is 'chaotic' above it, 'regular' otherwise):

* 0-1 test, K > K_CHAOTIC = 0.5. Gottwald & Melbourne (2009), correlation method: K -> 0 for
  regular, -> 1 for chaotic dynamics; finite records give ~0-0.2 and ~0.8-1.0, 0.5 is the midpoint
  they recommend.
* Largest Lyapunov exponent per revolution (forcing period) > LYAP_CHAOTIC = 0.05. Regular
  sets give 0 up to fit noise of ~0.01 per revolution (a twisted torus separates linearly,
  ln d ~ ln k, whose fitted slope over ~100 revolutions is ~0.02); rotor and Duffing chaos sit
  at ~0.1-1 per revolution (Ueda's attractor 0.65 per forcing period, logistic r=4: ln 2).
* Spectral broadband fraction > BROADBAND_CHAOTIC = 0.01: power outside the discrete lines over
  all power (mean removed). A Hann line leaks < 3e-4 of its power beyond +-3 bins, so a line
  spectrum (periodic or quasi-periodic, incommensurate lines) stays below 1e-3 even with noise
  at 1e-7 of the orbit; chaos has a continuous spectrum, typically 10-100 % broadband. A line is
  a local maximum of the power with P >= LINE_SNR = 100 (20 dB) times the running median over
  +-16 bins; a chi-square(2) broadband bin exceeds 100 times its median with probability
  2^-100, so broadband never passes for a line.

Units: ``lyapunov_rosenstein`` and ``lyapunov_from_separation`` return ``exponent`` per unit of
``dt`` (dt in s: 1/s; dt = 1 with once-per-revolution data: per revolution) and ``per_sample``;
twin separations are once per revolution by contract, so there per_sample is per revolution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .spectrum import local_floor

K_CHAOTIC = 0.5
LYAP_CHAOTIC = 0.05
BROADBAND_CHAOTIC = 0.01
LINE_SNR = 100.0
LINE_HALF_WIDTH = 3


@dataclass(frozen=True)
class ZeroOneResult:
    """Gottwald-Melbourne 0-1 test: K = median over c of K_c."""

    K: float
    K_c: np.ndarray
    c: np.ndarray
    verdict: str  # 'chaotic' if K > K_CHAOTIC else 'regular'


@dataclass(frozen=True)
class LyapunovResult:
    """Largest Lyapunov exponent and the curve it was fitted to."""

    exponent: float  # per unit of dt (1/s for dt in s; per revolution for dt = 1 rev)
    per_sample: float  # exponent * dt
    stderr: float  # standard error of exponent (nan when not defined)
    method: str  # 'rosenstein' | 'twin' | 'twin-renormalised'
    curve: np.ndarray  # mean ln divergence (rosenstein) or ln separation (twin) per sample
    fit_start: int  # fitted samples fit_start..fit_stop - 1 of curve
    fit_stop: int
    verdict: str  # 'chaotic' if the exponent per revolution > LYAP_CHAOTIC else 'regular'


@dataclass(frozen=True)
class SpectralResult:
    """Line versus broadband power of a uniformly sampled record."""

    broadband_fraction: float  # 1 - line power / total power
    n_lines: int
    line_freq: np.ndarray  # frequencies of the lines, cycles per unit of dt, strongest first
    verdict: str  # 'chaotic' if broadband_fraction > BROADBAND_CHAOTIC else 'regular'


def zero_one_test(phi: np.ndarray, *, n_c: int = 100, seed: int = 0) -> ZeroOneResult:
    """0-1 test for chaos of an observable phi_j, j = 1..N (N >= 100; >= 500 recommended).

    For c uniform in (pi/5, 4 pi/5) (avoiding resonance with periods 1 and 2):
        p_c(n) = sum_{j<=n} phi_j cos(j c),  q_c(n) = sum_{j<=n} phi_j sin(j c)
        M_c(n) = 1/(N - n_cut) sum_{j=1}^{N-n_cut} [p_c(j+n) - p_c(j)]^2 + [q_c(j+n) - q_c(j)]^2
        K_c = corr(n, M_c(n)),  n = 1..n_cut = N/10,   K = median_c K_c.
    phi is mean-removed first, which makes the oscillatory term V_osc = (E phi)^2
    (1 - cos nc) / (1 - cos c) of the modified D_c vanish. seed fixes the c draw (reproducible).
    """
    phi = np.asarray(phi, dtype=np.float64).ravel()
    n = phi.size
    if n < 100:
        raise ValueError("the 0-1 test needs >= 100 samples")
    phi = phi - phi.mean()
    sd = phi.std()
    if sd == 0.0:
        return ZeroOneResult(0.0, np.zeros(n_c), np.zeros(n_c), "regular")
    phi = phi / sd
    c = np.random.default_rng(seed).uniform(np.pi / 5, 4 * np.pi / 5, n_c)
    jc = c[:, None] * np.arange(1, n + 1)[None, :]
    p = np.cumsum(phi * np.cos(jc), axis=1)
    q = np.cumsum(phi * np.sin(jc), axis=1)
    n_cut = n // 10
    m = n - n_cut
    lags = np.arange(1, n_cut + 1)
    M = np.empty((n_c, n_cut))
    for i, lag in enumerate(lags):
        M[:, i] = ((p[:, lag:lag + m] - p[:, :m]) ** 2 + (q[:, lag:lag + m] - q[:, :m]) ** 2
                   ).mean(axis=1)
    lc = lags - lags.mean()
    Mc = M - M.mean(axis=1, keepdims=True)
    denom = np.sqrt((lc @ lc) * (Mc**2).sum(axis=1))
    K_c = np.where(denom > 0, (Mc @ lc) / np.where(denom > 0, denom, 1.0), 0.0)
    K = float(np.median(K_c))
    return ZeroOneResult(K, K_c, c, "chaotic" if K > K_CHAOTIC else "regular")


def _standardise(x: np.ndarray) -> np.ndarray:
    s = np.asarray(x, dtype=np.float64)
    s = s[:, None] if s.ndim == 1 else s
    sd = s.std(axis=0)
    keep = sd > 0
    return (s[:, keep] - s[:, keep].mean(axis=0)) / sd[keep]


def _default_delay(s: np.ndarray) -> int:
    """First lag at which the mean autocorrelation of the columns falls below 1/e."""
    n = s.shape[0]
    f = np.fft.rfft(s, n=2 * n, axis=0)
    ac = np.fft.irfft(np.abs(f) ** 2, axis=0)[:n].mean(axis=1)
    ac = ac / ac[0]
    below = np.flatnonzero(ac < np.exp(-1.0))
    return int(min(below[0] if below.size else 1, max(1, n // 20))) or 1


def _mean_period(s: np.ndarray) -> int:
    """1 / power-weighted mean frequency, in samples (Rosenstein's Theiler window)."""
    pw = (np.abs(np.fft.rfft(s, axis=0)) ** 2).sum(axis=1)[1:]
    f = np.fft.rfftfreq(s.shape[0])[1:]
    return max(1, int(np.ceil(pw.sum() / (pw @ f)))) if pw.sum() > 0 else 1


def _fit(curve: np.ndarray, start: int, stop: int) -> tuple[float, float]:
    """Least-squares slope of curve[start:stop] vs index and its standard error."""
    k = np.arange(start, stop, dtype=np.float64)
    y = curve[start:stop]
    kc = k - k.mean()
    slope = float(kc @ (y - y.mean()) / (kc @ kc))
    if k.size < 3:
        return slope, float("nan")
    r = y - y.mean() - slope * kc
    return slope, float(np.sqrt((r @ r) / (k.size - 2) / (kc @ kc)))


# Many arguments on purpose: keyword-only estimator options, each with a documented default.
def lyapunov_rosenstein(  # noqa: PLR0913
        x: np.ndarray,
        *,
        dt: float = 1.0,
        dim: int | None = None,
        delay: int | None = None,
        theiler: int | None = None,
        horizon: int | None = None,
        max_refs: int = 2000,
        fit_level: float = 0.5,
        t_rev: float | None = None,
        ) -> LyapunovResult:
    """Largest Lyapunov exponent of a uniformly sampled record (Rosenstein et al. 1993).

    x (N,) or (N, c), columns standardised. Delay embedding Y_i = (x_i, x_{i+tau}, ...,
    x_{i+(m-1)tau}) (all columns), default tau = first lag with autocorrelation < 1/e and
    m = ceil(4 / c). Each reference i has nearest neighbour j with |i - j| > theiler (default:
    the mean period, 1 / power-weighted mean frequency); the divergence curve
        y(k) = < ln |Y_{i+k} - Y_{j+k}| >_i,   k = 0..horizon,
    is fitted with a line from k = 0 until y first reaches y(0) + fit_level (y_sat - y(0)),
    y_sat = < ln |Y_a - Y_b| > over random pairs (the attractor size); a curve that never rises
    that far (regular motion) is fitted over the whole horizon. exponent = slope / dt.
    t_rev: revolution (forcing) period in the units of dt (default dt: one sample per
    revolution); the verdict compares exponent * t_rev, the exponent per revolution, with
    LYAP_CHAOTIC.
    """
    s = _standardise(x)
    if s.shape[1] == 0:
        z = np.zeros(1)
        return LyapunovResult(0.0, 0.0, float("nan"), "rosenstein", z, 0, 1, "regular")
    n, c = s.shape
    tau = delay if delay is not None else _default_delay(s)
    m = dim if dim is not None else max(1, int(np.ceil(4 / c)))
    w = theiler if theiler is not None else _mean_period(s)
    big_m = n - (m - 1) * tau
    hz = horizon if horizon is not None else min(max(20, 10 * w), big_m // 4)
    if big_m - hz < 4 * (w + 1) or hz < 3:
        raise ValueError("record too short for this embedding / horizon")
    y = np.concatenate([s[i * tau: i * tau + big_m] for i in range(m)], axis=1)
    base = y[: big_m - hz]
    tree = cKDTree(base)
    refs = np.unique(np.linspace(0, base.shape[0] - 1, min(max_refs, base.shape[0])).astype(int))
    k = min(2 * w + 2, base.shape[0])
    dist, idx = tree.query(base[refs], k=k)
    idx = np.atleast_2d(idx).reshape(refs.size, -1)
    far = np.abs(idx - refs[:, None]) > w
    ok = far.any(axis=1)
    refs, nn = refs[ok], idx[ok, np.argmax(far[ok], axis=1)]
    floor = 1e-12
    curve = np.array([np.mean(np.log(np.maximum(
        np.linalg.norm(y[refs + i] - y[nn + i], axis=1), floor))) for i in range(hz + 1)])
    rng = np.random.default_rng(0)
    a, b = rng.integers(0, big_m, (2, 4000))
    y_sat = np.mean(np.log(np.maximum(np.linalg.norm(y[a] - y[b], axis=1), floor)))
    level = curve[0] + fit_level * (y_sat - curve[0])
    reach = np.flatnonzero(curve >= level)
    stop = max(int(reach[0]) + 1 if reach.size else curve.size, 3)
    slope, se = _fit(curve, 0, stop)
    per_rev = slope / dt * (t_rev if t_rev is not None else dt)
    verdict = "chaotic" if per_rev > LYAP_CHAOTIC else "regular"
    return LyapunovResult(slope / dt, slope, se / dt, "rosenstein", curve, 0, stop, verdict)


def lyapunov_from_separation(
    separation: np.ndarray,
    *,
    dt: float = 1.0,
    is_log: bool = False,
    renormalised: bool = False,
    d0: float | np.ndarray | None = None,
    skip: int = 0,
    saturation: float | None = None,
) -> LyapunovResult:
    """Largest Lyapunov exponent from a perturbed twin trajectory.

    Contract: ``separation[k]`` is the norm of twin - variant (any fixed norm of the state or of
    the Poincare channels, consistently scaled) at t0 + k dt, k = 0..n-1 (once per revolution:
    dt = 1 rev or T_rev s), or its natural log when ``is_log``.

    * renormalised=False (free twin, never reset): separation[0] is the initial separation.
      exponent = least-squares slope of ln d_k vs k dt over k = skip..k_stop - 1, where
      k_stop is the first k at which ln d comes within ln 10 of ln(saturation)
      (default saturation = max d, used only if d grew by more than a decade; otherwise the whole
      record is fitted, giving the decay rate of a stable twin).
    * renormalised=True (Benettin): after every sample the twin was reset to separation d0
      along the current separation, so separation[k] is the growth over one interval from d0
      (d0 scalar or per interval; required).  exponent = mean_k ln(d_k / d0_k) / dt over
      k >= skip, stderr = std / sqrt(n) / dt.
    """
    v = np.asarray(separation, dtype=np.float64).ravel()
    ln_d = v if is_log else np.log(np.maximum(v, np.finfo(np.float64).tiny))
    if renormalised:
        if d0 is None:
            raise ValueError("renormalised separations need d0")
        ln_d0 = np.broadcast_to(np.log(np.asarray(d0, dtype=np.float64)), ln_d.shape)
        g = (ln_d - ln_d0)[skip:]
        if g.size < 2:
            raise ValueError("need >= 2 intervals after skip")
        lam = float(g.mean())
        se = float(g.std(ddof=1) / np.sqrt(g.size))
        verdict = "chaotic" if lam > LYAP_CHAOTIC else "regular"
        return LyapunovResult(lam / dt, lam, se / dt, "twin-renormalised", np.cumsum(g),
                              skip, ln_d.size, verdict)
    if ln_d.size - skip < 3:
        raise ValueError("need >= 3 samples after skip")
    top = np.log(saturation) if saturation is not None else ln_d[skip:].max()
    stop = ln_d.size
    if saturation is not None or top - ln_d[skip] > np.log(10.0):
        near = np.flatnonzero(ln_d[skip:] >= top - np.log(10.0))
        if near.size:
            stop = skip + int(near[0]) + 1
    stop = max(stop, skip + 3)
    slope, se = _fit(ln_d, skip, stop)
    verdict = "chaotic" if slope > LYAP_CHAOTIC else "regular"
    return LyapunovResult(slope / dt, slope, se / dt, "twin", ln_d, skip, stop, verdict)


def spectral_indicator(x: np.ndarray, *, dt: float = 1.0, line_snr: float = LINE_SNR
                       ) -> SpectralResult:
    """Broadband fraction of the Hann power spectrum of a 1-D record (thresholds: module doc).

    P_k = one-sided |DFT(w (x - mean x))|^2 with the Hann window w; lines are local maxima with
    P_k >= line_snr * running median; line power is the sum of P over +-3 bins of each line.
    """
    x = np.asarray(x, dtype=np.float64).ravel()
    # one-sided power (Parseval weights: 2 inside, 1 at DC and at the Nyquist bin of an even N)
    w = 0.5 - 0.5 * np.cos(2.0 * np.pi * np.arange(x.size) / x.size)
    pw = np.abs(np.fft.rfft(w * (x - x.mean()))) ** 2
    pw[1: (x.size + 1) // 2] *= 2.0
    pw[0] = 0.0
    total = pw[1:].sum()
    if total <= 0.0:
        return SpectralResult(0.0, 0, np.zeros(0), "regular")
    floor = local_floor(pw)
    padded = np.pad(pw, 1, mode="reflect")  # an edge bin (Nyquist) is compared with its neighbour
    is_peak = (pw >= padded[:-2]) & (pw > padded[2:]) & (pw >= line_snr * floor)
    is_peak[0] = False
    lines = np.flatnonzero(is_peak)
    mask = np.zeros(pw.size, dtype=bool)
    for k in lines:
        mask[max(1, k - LINE_HALF_WIDTH): k + LINE_HALF_WIDTH + 1] = True
    frac = float(1.0 - pw[mask].sum() / total)
    lines = lines[np.argsort(pw[lines])[::-1]]
    verdict = "chaotic" if frac > BROADBAND_CHAOTIC else "regular"
    freq = np.fft.rfftfreq(x.size, dt)[lines]
    return SpectralResult(max(frac, 0.0), int(lines.size), freq, verdict)
