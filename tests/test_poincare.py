"""Period detection from once-per-revolution samples with known periods."""

import numpy as np
import pytest

from ensemble.analysis.poincare import RTOL, attractor_scale, detect_period

OMEGA = 2 * np.pi * 50.0  # rad/s


def poincare(components, n_rev=200, phase0=0.0):
    """(displacement, velocity) of x = sum A cos(order Omega t + phase) at t = 2 pi k / Omega.

    The two channels differ in units by Omega ~ 314, which the per-channel scaling must absorb.
    """
    t = (np.arange(n_rev) + phase0) * 2 * np.pi / OMEGA
    x = sum(a * np.cos(o * OMEGA * t + ph) for o, a, ph in components)
    v = sum(-a * o * OMEGA * np.sin(o * OMEGA * t + ph) for o, a, ph in components)
    return np.column_stack([x, v])


H1 = (1.0, 1.0, 0.7)
H2 = (0.5, 0.3, -1.1)
H3 = (1 / 3, 0.2, 2.0)


@pytest.mark.parametrize(
    "components, period",
    [((H1,), 1), ((H1, H2), 2), ((H3,), 3), ((H1, H3), 3), ((H1, H2, H3), 6),
     (((1.0, 1.0, 0.3), (1 / 12, 0.1, 0.0)), 12), (((5 / 7, 1.0, 0.1),), 7)],
)
def test_harmonic_sums(components, period):
    res = detect_period(poincare(components))
    assert res.period == period and not res.drifting and res.resolved
    # true repeats are at round-off (<= 1e-9 of the scale); every smaller candidate is off by
    # >= 1 % of the extent, i.e. the decision is not marginal at rtol = 1e-3
    assert res.residual[period - 1] < 1e-9
    assert np.all(np.minimum(res.residual, res.detrended)[: period - 1] > 10 * RTOL)
    table = res.table()
    assert list(table.p[table.repeats])[0] == period


@pytest.mark.parametrize("noise", [1e-9, 1e-8, 1e-7])
@pytest.mark.parametrize("components, period", [((H1,), 1), ((H1, H2), 2), ((H1, H2, H3), 6)])
def test_integrator_noise_does_not_change_the_period(components, period, noise):
    s = poincare(components)
    rng = np.random.default_rng(7)
    # noise relative to the orbit size (peak-to-peak of the continuous orbit, ~2 in x, ~630 in v)
    size = np.array([2.0, 2.0 * OMEGA])
    s = s + noise * size * rng.standard_normal(s.shape)
    assert detect_period(s).period == period


def test_noise_above_tolerance_is_not_periodic():
    # noise of 1e-2 of the orbit is 10x the repeat tolerance: the test must be able to fail
    s = poincare((H1, H2)) + 1e-2 * np.random.default_rng(1).standard_normal((200, 2)) * [2, 600]
    assert detect_period(s).period is None


def test_fixed_point_round_off_and_exact_zero():
    s = np.array([[1.234e-4, -0.56]]) * (1 + 1e-15 * np.random.default_rng(2).standard_normal(
        (100, 2)))
    assert detect_period(s).period == 1
    assert detect_period(np.zeros((100, 3))).period == 1


def test_aperiodic_and_longer_periods():
    golden = (np.sqrt(5) - 1) / 2
    s = poincare(((1.0, 1.0, 0.0), (golden, 0.5, 0.0)))
    assert detect_period(s).period is None
    assert detect_period(s, max_period=30).period is None
    s13 = poincare(((1 / 13, 1.0, 0.2),))
    assert detect_period(s13).period is None  # P13 is aperiodic for max_period = 12
    assert detect_period(s13, max_period=13).period == 13


def test_slow_drift_is_detected_and_flagged():
    # P2 plus a decaying exponential (tau = 2000 rev, 0.2 in x): over the 100-rev tail each
    # branch drifts by ~0.01 in x, 3e-2 of the extent (> rtol), but smoothly (its curvature
    # leaves ~2e-4 after a linear fit), so it repeats once the trend is removed: P2, drifting
    k = np.arange(200)[:, None]
    s = poincare((H1, H2)) + 0.2 * np.exp(-k / 2000.0) * [1.0, 300.0]
    res = detect_period(s)
    assert res.period == 2 and res.drifting
    assert res.residual[1] > 10 * RTOL and res.detrended[1] <= RTOL
    # a drift 100x smaller (4e-4 of the extent over the tail) is inside the tolerance
    res = detect_period(poincare((H1, H2)) + 0.002 * np.exp(-k / 2000.0) * [1.0, 300.0])
    assert res.period == 2 and not res.drifting


def test_decaying_spiral_near_one_third_is_not_p3():
    # z_k = z* + 0.9^k exp(2 pi i k (1/3 + 0.002)): neighbour differences z_{k+3} - z_k shrink
    # below 1e-3 of the tail extent, but each branch contracts onto z*: not P3, not P1
    k = np.arange(240)
    z = 0.05 * 0.97**k * np.exp(2j * np.pi * k * (1 / 3 + 0.002))
    s = np.column_stack([1.0 + z.real, 2.0 + z.imag])
    res = detect_period(s)
    assert res.period is None


def test_channel_at_zero_needs_a_scale():
    # A P1 orbit sampled where x = 0: the x channel holds only noise (1e-8 of the orbit).
    # Judged alone against its own noise it looks aperiodic (documented limitation); with the
    # attractor scale from the time history it is P1.
    rng = np.random.default_rng(3)
    s = poincare(((1.0, 1.0, np.pi / 2),)) + 1e-8 * rng.standard_normal((200, 2)) * [2, 600]
    assert detect_period(s).period is None
    t = np.arange(20000) * 2 * np.pi / OMEGA / 100
    hist = np.column_stack([np.cos(OMEGA * t + np.pi / 2), -OMEGA * np.sin(OMEGA * t + np.pi / 2)])
    scale = attractor_scale(hist)
    assert scale == pytest.approx([2.0, 2 * OMEGA], rel=1e-3)
    assert detect_period(s, channel_scale=scale).period == 1
    assert detect_period(s, atol=[1e-6, 1e-3]).period == 1


def test_short_record_is_refused():
    with pytest.raises(ValueError, match="needs >= 36"):
        detect_period(poincare((H1,), n_rev=60))
