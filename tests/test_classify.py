"""End-to-end motion labels on maps and oscillators with known motion types."""

import math

import numpy as np
import pytest

from ensemble import testing as known
from ensemble.analysis.classify import classify_channel, classify_motion

OMEGA = 2 * np.pi * 50.0  # rad/s
GOLDEN = (math.sqrt(5) - 1) / 2


def logistic(r, n=400, n_trans=3000, x0=0.1234):
    # r = 3.83 sits just above the period-3 saddle-node (3.8284), where the approach to P3 is
    # slow (multiplier ~0.5 but intermittent laminar phases), hence the long transient
    return known.logistic(r, n, n_trans, x0)


def harmonic_poincare(components, n_rev=200):
    """(x, v) of x = sum A cos(order Omega t + phase), sampled at t = 2 pi k / Omega."""
    t = np.arange(n_rev) * 2 * np.pi / OMEGA
    x = sum(a * np.cos(o * OMEGA * t + ph) for o, a, ph in components)
    v = sum(-a * o * OMEGA * np.sin(o * OMEGA * t + ph) for o, a, ph in components)
    return np.column_stack([x, v])


H1, H2, H3 = (1.0, 1.0, 0.7), (0.5, 0.3, -1.1), (1 / 3, 0.2, 2.0)


def duffing(b, n_rec, n_trans=100, twin_d0=0.0):
    """(x, v) at t = 2 pi k after n_trans periods, and the renormalised twin separations."""
    sec, _, sep = known.duffing(b, n_rec, n_trans, twin_d0)
    return sec, sep


def with_noise(s, rel, seed=11):
    """Noise of rel times each channel's extent (integrator-level for rel = 1e-9..1e-7)."""
    return s + rel * np.ptp(s, axis=0) * np.random.default_rng(seed).standard_normal(s.shape)


@pytest.mark.parametrize("r, motion", [(3.2, "P2"), (3.5, "P4"), (3.83, "P3"), (4.0, "chaotic")])
def test_logistic_map(r, motion):
    c = classify_motion(logistic(r))
    assert c.motion == motion
    assert c.period == (int(motion[1:]) if motion[0] == "P" else None)


def test_logistic_chaos_indicators_agree():
    c = classify_motion(logistic(4.0))
    assert c.decided_by.startswith("chaos indicators, majority 3/3")
    assert {k: c.indicators[k].verdict for k in ("zero_one", "lyapunov", "spectrum")} == {
        "zero_one": "chaotic", "lyapunov": "chaotic", "spectrum": "chaotic"}
    assert c.indicators["lyapunov"].value == pytest.approx(math.log(2), abs=0.1)
    assert set(c.table().indicator) >= {"steady", "period", "zero_one", "lyapunov", "spectrum"}


@pytest.mark.parametrize("noise", [0.0, 1e-9, 1e-7])
@pytest.mark.parametrize("components, motion", [((H1,), "P1"), ((H1, H2), "P2"),
                                                ((H3,), "P3"), ((H1, H2, H3), "P6")])
def test_harmonic_sums(components, motion, noise):
    c = classify_motion(with_noise(harmonic_poincare(components), noise))
    assert c.motion == motion and c.decided_by.startswith("period detection")


@pytest.mark.parametrize("noise", [0.0, 1e-7])
def test_golden_mean_two_tone_is_quasi_periodic(noise):
    s = harmonic_poincare(((1.0, 1.0, 0.0), (GOLDEN, 0.5, 0.3)), n_rev=300)
    c = classify_motion(with_noise(s, noise))
    assert c.motion == "quasi-periodic"
    assert c.indicators["period"].verdict == "aperiodic"
    assert all(c.indicators[k].verdict == "regular" for k in ("zero_one", "lyapunov", "spectrum"))


@pytest.mark.parametrize("noise", [0.0, 1e-7])
def test_ueda_chaos(noise):
    sec, _ = duffing(7.5, 300)
    c = classify_motion(with_noise(sec, noise))
    assert c.motion == "chaotic" and c.steady.steady
    assert c.indicators["zero_one"].value > 0.9


def test_ueda_with_twin():
    sec, sep = duffing(7.5, 300, twin_d0=1e-8)
    c = classify_motion(sec, twin_log_separation=np.log(sep), twin_renormalised=True,
                        twin_d0=1e-8)
    assert c.motion == "chaotic"
    lyap = c.indicators["lyapunov"]
    assert lyap.note.startswith("twin-renormalised")
    assert lyap.value == pytest.approx(0.65, rel=0.25)  # Benettin, 3000 periods: 0.647


@pytest.mark.parametrize("b, motion", [(0.3, "P1"), (5.0, "P2"), (6.0, "P3")])
def test_periodic_duffing(b, motion):
    # Verified independently by shooting (Newton on P^p(z) = z with the same RK4 map): fixed
    # points of P^1 at B = 0.3, P^2 at B = 5, P^3 at B = 6, multipliers |mu| = exp(-0.05 pi p)
    # = 0.85, 0.73, 0.62 (stable foci), and P^q(z) != z for q < p.
    sec, _ = duffing(b, 200)
    assert classify_motion(sec).motion == motion
    assert classify_motion(with_noise(sec, 1e-7)).motion == motion


def test_decaying_transients():
    k = np.arange(300)[:, None]
    # P1 plus a slowly decaying exponential (tau = 1000 rev, 0.5 in x): the Poincare points
    # creep (5e-4 per rev) toward the fixed point; the extent of the tail is the creep itself
    p1 = harmonic_poincare((H1,), n_rev=300) + 0.5 * np.exp(-k / 1000.0) * [1.0, OMEGA]
    c = classify_motion(p1)
    assert c.motion == "transient" and c.period is None
    assert c.decided_by.startswith("steady-state check")
    # P2 with a slow drift small against the orbit: periodic after detrending -> 'drift'
    p2 = harmonic_poincare((H1, H2), n_rev=300) + 0.2 * np.exp(-k / 3000.0) * [1.0, OMEGA]
    c = classify_motion(p2)
    assert c.motion == "transient" and c.decided_by == "steady-state check (drift)"
    assert c.steady.period == 2
    # damped free vibration at an incommensurate frequency strobed at 1x: a spiral into P1
    th = GOLDEN * 2 * np.pi * k[:, 0]
    env = np.exp(-k[:, 0] / 2000.0)
    spiral = np.column_stack([0.3 + 0.1 * env * np.cos(th), 5.0 + 30.0 * env * np.sin(th)])
    c = classify_motion(spiral)
    assert c.motion == "transient" and "line changes" in c.decided_by
    # the same circle without decay is a steady torus
    steady = np.column_stack([0.3 + 0.1 * np.cos(th), 5.0 + 30.0 * np.sin(th)])
    assert classify_motion(steady).motion == "quasi-periodic"
    # a Duffing record that starts before its transient has died out (multiplier 0.85/period)
    sec, _ = duffing(0.3, 80, n_trans=0)
    assert classify_motion(sec).motion == "transient"
    # ... and one that has nearly converged onto its fixed point: the spiral (rotation near 1/3
    # per period) is within the absolute floor's tolerance of P3 branches but also within 10x
    # of P1, so it is not called P3
    sec, _ = duffing(0.3, 150, n_trans=20)
    c = classify_motion(sec)
    assert c.motion == "transient" and c.decided_by == "steady-state check (unresolved period)"
    assert classify_motion(duffing(0.3, 150, n_trans=50)[0]).motion == "P1"


def test_single_channel_helper():
    # P2 orbit whose 1x/2 term is zero in y at the section (phase pi/2): y alone repeats every
    # revolution ('P1', the accepted single-channel ambiguity); with the velocity it is P2
    s = harmonic_poincare((H1, (0.5, 0.3, np.pi / 2)))
    assert classify_channel(s[:, 0]).motion == "P1"
    assert classify_channel(s[:, 0], s[:, 1]).motion == "P2"
    # P1 sampled where y = 0, with noise at 1e-8 of the orbit: the y channel is pure noise at
    # the section; the displacement history supplies the channel scale
    rng = np.random.default_rng(4)
    s = harmonic_poincare(((1.0, 1.0, np.pi / 2),)) + 1e-8 * rng.standard_normal((200, 2)) * [
        2.0, 2.0 * OMEGA]
    dt = 2 * np.pi / OMEGA / 64
    t = dt * np.arange(64 * 200)
    y_hist = np.cos(OMEGA * t + np.pi / 2)
    c = classify_channel(s[:, 0], s[:, 1], time_series=y_hist, dt=dt, f_run=50.0)
    assert c.motion == "P1"
    assert c.peaks.label[0] == "1x" and c.peaks.amplitude[0] == pytest.approx(1.0, rel=1e-3)


def test_peaks_table_from_time_series():
    dt = 2 * np.pi / OMEGA / 64
    t = dt * np.arange(64 * 120)
    y = np.cos(OMEGA * t + 0.7) + 0.3 * np.cos(0.5 * OMEGA * t - 1.1)
    c = classify_motion(harmonic_poincare((H1, H2)), time_series=y, dt=dt, f_run=50.0)
    assert c.motion == "P2"
    assert list(c.peaks.label[:2]) == ["1x", "1x/2"]
    assert list(c.peaks.amplitude[:2]) == pytest.approx([1.0, 0.3], rel=5e-3)


def test_short_record_is_refused():
    with pytest.raises(ValueError):
        classify_motion(logistic(4.0, n=50))


def _relaxation(n, period=80.0):
    """A slow relaxation oscillation: a displacement that creeps down and is kicked back up
    once every ``period`` samples, and a velocity that rings out after each kick (the
    loosened pedestal on a 2 N/m bolt, strobed once a revolution, looks like this)."""
    phase = (np.arange(n) / period) % 1.0
    return np.column_stack([1.0 - phase, -0.01 + 0.5 * np.exp(-40 * phase)])


def test_a_record_of_three_slow_cycles_is_too_short():
    """Three cycles of a P80 relaxation in 256 samples: the chaos indicators read the slow
    creep as diffusion (0-1 test) and as broadband (spectrum) and called it chaotic; with
    fewer than eight cycles of its dominant motion the record is too short to decide."""
    c = classify_motion(_relaxation(256))
    assert c.motion == "transient" and "slow content" in c.decided_by
    assert c.indicators["steady"].value > 0.5
    # Chaos with its slow content does not trip the check (Ueda: largest share 0.30).
    sec = known.duffing(7.5, 256)[0]
    assert classify_motion(sec).motion == "chaotic"


def test_a_still_channel_does_not_veto_the_label():
    """A channel that moves at noise level (1e-13 of its scale) carries no slow content."""
    chaos = known.logistic(4.0, 256)
    still = 1e-13 * np.sin(2 * np.pi * 3 * np.arange(256) / 256)
    c = classify_motion(np.column_stack([chaos, still]), channel_scale=np.array([1.0, 1.0]))
    assert c.motion == "chaotic"
