"""0-1 test, Lyapunov exponents and the spectral indicator on systems with known dynamics."""

import math

import numpy as np
import pytest

from ensemble.analysis.chaos import (
    BROADBAND_CHAOTIC,
    K_CHAOTIC,
    LYAP_CHAOTIC,
    lyapunov_from_separation,
    lyapunov_rosenstein,
    spectral_indicator,
    zero_one_test,
)
from ensemble.testing import OUT, SPP, duffing, logistic

GOLDEN = (math.sqrt(5) - 1) / 2
# Benettin estimate for Ueda's attractor with this integrator (twin renormalised every period,
# 3000 periods): 0.647 +- 0.017 per forcing period = 0.103 per unit time (literature: ~0.1).
UEDA_LAMBDA = 0.103




def quasi_periodic(n, noise=0.0):
    """Golden-mean two-tone signal strobed at its first tone: an invariant circle."""
    th = 2 * np.pi * GOLDEN * np.arange(n)
    s = np.column_stack([1 + 0.5 * np.cos(th + 0.3), -0.5 * GOLDEN * np.sin(th + 0.3)])
    return s + noise * np.random.default_rng(5).standard_normal(s.shape)


def test_zero_one_test():
    # finite records give K ~ 0.9-1 for chaos and |K| ~ 0-0.1 for regular motion; the bounds
    # below leave a margin of 0.4 to the 0.5 threshold on both sides
    assert zero_one_test(logistic(4.0, 500)).K > 0.9
    # banded chaos (2 bands, lambda ~ 0.18): K converges slowly (0.64 at 500, 0.95 at 2000)
    assert zero_one_test(logistic(3.6, 2000)).K > 0.9
    sec = duffing(7.5, 300)[0]
    assert zero_one_test(sec[:, 0]).verdict == "chaotic" and zero_one_test(sec[:, 0]).K > 0.9
    qp = zero_one_test(quasi_periodic(300)[:, 0])
    assert qp.verdict == "regular" and abs(qp.K) < 0.1
    assert abs(zero_one_test(logistic(3.5, 300)).K) < 0.1  # P4
    assert zero_one_test(np.ones(200)).K == 0.0
    assert K_CHAOTIC == 0.5


def test_lyapunov_logistic_is_ln2():
    # exact value ln 2 per iterate at r = 4.
    # Rosenstein on 2000 iterates: neighbours start ~1e-4 apart and the linear range spans
    # ~6 iterates; its bias is a few 1e-3 here, tolerance 0.05 (7 %).
    r = lyapunov_rosenstein(logistic(4.0, 2000))
    assert r.per_sample == pytest.approx(math.log(2), abs=0.05) and r.verdict == "chaotic"
    # renormalised twin (Benettin), 5000 iterates: stderr = std(ln|f'|) / sqrt(5000) ~ 0.016,
    # tolerance 0.05 (3 sigma)
    x, d0 = logistic(4.0, 5000), 1e-9
    grow = np.abs(4.0 * (1 - 2 * x) * d0 + (-4.0) * d0**2) / d0 * d0  # exact one-step growth
    res = lyapunov_from_separation(grow, renormalised=True, d0=d0)
    assert res.per_sample == pytest.approx(math.log(2), abs=0.05)
    assert res.stderr < 0.03
    # the same as natural logs
    res_log = lyapunov_from_separation(np.log(grow), is_log=True, renormalised=True, d0=d0)
    assert res_log.per_sample == pytest.approx(res.per_sample, rel=1e-12)


def test_free_twin_contract():
    # ln d = ln 1e-10 + 0.3 k until saturation at d = 1: the fit stops a decade below it
    k = np.arange(120)
    d = np.minimum(1e-10 * np.exp(0.3 * k), 1.0)
    res = lyapunov_from_separation(d, dt=0.02)  # dt = one revolution at 50 Hz, in s
    assert res.per_sample == pytest.approx(0.3, rel=1e-9)
    assert res.exponent == pytest.approx(15.0, rel=1e-9)  # 1/s
    assert res.fit_stop <= 71  # up to a decade below saturation (k = 69.1); k >= 77 saturated
    # a stable (periodic) variant: the twin decays, exponent = decay rate, regular
    res = lyapunov_from_separation(1e-8 * np.exp(-0.05 * k))
    assert res.per_sample == pytest.approx(-0.05, rel=1e-9) and res.verdict == "regular"
    with pytest.raises(ValueError):
        lyapunov_from_separation(d, renormalised=True)  # d0 required


def test_lyapunov_ueda_positive():
    sec, ts, sep = duffing(7.5, 300, twin_d0=1e-8)
    dt = 2 * math.pi / (SPP / OUT)
    # time series x(t), delay embedding (dim 5). Rosenstein is biased low on short records: over
    # 6 trajectories of 300 periods it gave 0.076-0.104 (Benettin 0.103); tolerance 30 %
    r = lyapunov_rosenstein(ts[:, 0], dt=dt, dim=5, t_rev=2 * math.pi)
    assert r.exponent == pytest.approx(UEDA_LAMBDA, rel=0.3) and r.verdict == "chaotic"
    # 300 Poincare samples: coarse (neighbours ~0.1 of the attractor apart) but clearly positive
    rp = lyapunov_rosenstein(sec)
    assert rp.verdict == "chaotic" and rp.per_sample > 0.3
    # renormalised twin over 300 periods: stderr ~0.05 per period, tolerance 25 %
    rt = lyapunov_from_separation(sep, renormalised=True, d0=1e-8)
    assert rt.per_sample == pytest.approx(UEDA_LAMBDA * 2 * math.pi, rel=0.25)


def test_lyapunov_regular_near_zero():
    # regular motion: |lambda| well below the 0.05 per sample threshold
    assert abs(lyapunov_rosenstein(quasi_periodic(300)).per_sample) < 0.01
    assert abs(lyapunov_rosenstein(quasi_periodic(300, noise=1e-7)).per_sample) < 0.01
    dt = 2 * math.pi / 32
    t = dt * np.arange(9600)
    r = lyapunov_rosenstein(np.cos(t) + 0.5 * np.cos(GOLDEN * t), dt=dt, t_rev=2 * math.pi)
    assert abs(r.exponent) < 0.01 and r.verdict == "regular"
    ts = duffing(0.3, 200)[1]  # periodic Duffing (P1)
    r = lyapunov_rosenstein(ts[:, 0], dt=dt, t_rev=2 * math.pi)
    assert r.exponent < 0.02 and r.verdict == "regular"
    assert LYAP_CHAOTIC == 0.05


def test_spectral_indicator():
    # line spectra stay < 1e-3 broadband (Hann leakage beyond +-3 bins < 3e-4), chaos > 0.3
    qp = spectral_indicator(quasi_periodic(300, noise=1e-7)[:, 0])
    assert qp.broadband_fraction < 1e-3 and qp.verdict == "regular"
    assert qp.line_freq[0] == pytest.approx(1 - GOLDEN, abs=1 / 300)  # the rotation line
    assert spectral_indicator(logistic(3.5, 300)).broadband_fraction < 1e-3  # P4
    assert spectral_indicator(logistic(4.0, 300)).broadband_fraction > 0.5
    assert spectral_indicator(duffing(7.5, 300)[0][:, 0]).broadband_fraction > 0.3
    assert spectral_indicator(np.ones(64)).broadband_fraction == 0.0
    assert BROADBAND_CHAOTIC == 0.01
