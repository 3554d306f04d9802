"""Early stop of the planned transient (``ensemble.engine.settle``): the creep guard against
records whose creep is known, and the engine's early records on the source's studies
against the full planned transient.

A row whose planned transient is too short for a probe window and its pair
(``settle.FIRST_PROBE_REVS`` + 2 record windows) is recorded where it was planned in
either mode, by the same code, so the studies are compared on the rows that can probe.
"""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from ensemble.engine import settle
from ensemble.engine.integration import IntegrationSettings

R, C = 128, 10
PP = np.ones(5)  # attractor size 1 per displacement channel (velocities: omega x 1)
OMEGA = 1.0
LEFT = 8000.0  # revolutions to the planned record's end


def _p1(n, drift_per_rev=0.0, seed=0):
    """A P1 record: one point, round-off noise, and a drift of every channel."""
    rng = np.random.default_rng(seed)
    point = rng.uniform(-0.5, 0.5, C)
    k = np.arange(n)[:, None]
    return point + 1e-13 * rng.standard_normal((n, C)) + drift_per_rev * k


def _long_period(n, drift_per_rev=0.0):
    """A record of period 32, beyond the labels' period test (MAX_PERIOD): aperiodic to
    them, and its means over blocks of whole periods are exact, so that a trend of its mean
    is significant however small; the mean drifting."""
    k = np.arange(n)[:, None]
    phase = 2 * np.pi * k / 32 + np.linspace(0, 1, C)
    return 0.5 * np.cos(phase) + 0.2 * np.sin(3 * phase) + drift_per_rev * k


def _steady(x):
    return settle.is_steady(x, np.ptp(x[:, :5], axis=0), OMEGA)


def test_a_steady_record_does_not_creep():
    assert settle.creep(_p1(2 * R), PP, OMEGA, 1e-3, LEFT) < 1e-3
    x = _long_period(2 * R)
    assert settle.creep(x, np.ptp(x[:, :5], axis=0), OMEGA, 1e-3, LEFT) == 0.0


def test_a_periodic_record_creeping_below_its_own_test_is_caught():
    """A P1 point drifting by 2e-7 of the orbit size per revolution repeats within the
    period tolerance over two windows (steady), but moves by 1.6e-3 before the planned
    record's end: more than the tolerance."""
    x = _p1(2 * R, drift_per_rev=2e-7)
    pp = np.ones(5)
    assert settle.is_steady(x, pp, OMEGA)
    assert settle.creep(x, pp, OMEGA, 1e-3, LEFT) > 1.0
    assert settle.creep(x, pp, OMEGA, 1e-3, 100.0) < 1.0  # little left: no creep to speak of


def test_an_aperiodic_record_creeping_below_its_own_test_is_caught():
    """An aperiodic record whose mean drifts by 1 % of its size over two windows passes
    the labels' trend test (2 %), but the trend is significant and carries it by 30 %
    before the planned record's end. (A drift within the block means' own scatter, as in
    chaos, is not significant: that creep is left to the labels' tests.)"""
    x = _long_period(2 * R, drift_per_rev=0.01 / (2 * R))
    assert _steady(x)
    assert settle.creep(x, np.ptp(x[:, :5], axis=0), OMEGA, 1e-3, LEFT) > 10.0


def _feed(win, record, r0):
    """Store ``record`` as row 0's window from r0 and end it; returns where it goes on."""
    rows = np.array([0])
    for i in range(len(record)):
        win.store(rows, np.array([i]), record[i: i + 1])
    lo, hi = record[:, :5].min(axis=0)[None], record[:, :5].max(axis=0)[None]
    win.settle(r0 + len(record) - 1, rows, lo, hi, np.array([OMEGA]))
    return int(win.start[0]), bool(win.done[0])


@pytest.mark.parametrize("drift", [0.0, 2e-7])
def test_two_steady_windows_end_the_transient_unless_they_creep(drift):
    """Windows of a P1 record from the first probe on: without drift the probe and the
    window after it end the transient (the second is the record); with a creep below the
    labels' test every pair fails the guard, and the record is the planned one."""
    s = IntegrationSettings(record_revs=R, converged_tol=None)
    planned = 2000
    win = settle.Windows(np.array([planned]), s, C, np.array([1e-3]))
    x = _p1(planned + R, drift_per_rev=drift)
    start, done = int(win.start[0]), False
    seen = []
    while not done and start < planned:
        seen.append(start)
        start, done = _feed(win, x[start: start + R], start)
    if drift == 0.0:
        assert seen == [256, 256 + R] and done and win.stop[0] == "steady"
        assert win.start[0] == 256 + R  # the second window is the record
    else:
        assert not done and start == planned and win.stop[0] == "planned"
        assert seen[0] == settle.FIRST_PROBE_REVS


# The rows of the three studies that can probe, with the studies' own settings (verification
# off: its copies are rows of their own, settled by the same rules).
@pytest.fixture(scope="module")
def paper_rows(engine):
    from ensemble.engine.batch import build_batch
    from ensemble.study.sweep import load_sweep

    out = {}
    for name in ("paper_speed", "paper_bolt_small_lift", "paper_bolt_large_lift"):
        sw = load_sweep(name)
        s = dataclasses.replace(sw.settings, verify=False)
        table = engine.prepare(sw.variants)
        b = build_batch(table, engine.linear, engine.model.omega_n1,
                        engine.model.spec.rub.direction, engine.decay_rate, s)
        probes = b.transient[:len(table)] >= settle.FIRST_PROBE_REVS + 2 * s.record_revs
        out[name] = (sw.variants[probes].reset_index(drop=True), s)
    return out


@pytest.fixture(scope="module")
def paper_runs(engine, paper_rows):
    from ensemble.engine.driver import Ensemble
    from ensemble.study.tables import analyse

    out = {}
    for name, (rows, s) in paper_rows.items():
        if not len(rows):
            continue
        for mode, change in (("planned", dict(converged_tol=None, early_stop=False)),
                             ("default", {})):
            ens = Ensemble(engine.model, dataclasses.replace(s, **change))
            out[name, mode] = analyse(ens.run(rows)).variants
    return out


def test_the_early_stop_keeps_every_label_of_the_source_studies(paper_rows, paper_runs):
    """On every row of the three studies that can probe (none of the speed study, whose
    transients are all planned below a probe and its pair; 4 of each bolt study), the
    default (probes, the bound and two steady windows) gives the label and period of the
    full planned transient; the bolt studies' long transients end early."""
    assert len(paper_rows["paper_speed"][0]) == 0
    early = 0
    for name in ("paper_bolt_small_lift", "paper_bolt_large_lift"):
        plan, dflt = paper_runs[name, "planned"], paper_runs[name, "default"]
        assert len(plan) == 4
        assert dflt.motion.tolist() == plan.motion.tolist(), name
        assert dflt.period.tolist() == plan.period.tolist(), name
        assert (plan.transient_stop == "planned").all()
        early += int((dflt.transient_revs < dflt.transient_planned_revs).sum())
    assert early >= 4


def test_a_creeping_pedestal_is_not_stopped_early(paper_runs):
    """The weak bolt (kappa = 0: k_b1 = 2 N/m) of the small-lift study: the loosened
    pedestal creeps down over tens of revolutions and bounces off its base, fewer than eight
    times a window ('slow content'), so no window of it is steady; it runs its planned
    transient (and the windows it needs past it), as with early stop off."""
    plan = paper_runs["paper_bolt_small_lift", "planned"]
    dflt = paper_runs["paper_bolt_small_lift", "default"]
    k = np.flatnonzero((dflt.case == "looseness").to_numpy() & (dflt.kappa == 0.0).to_numpy())
    assert len(k) == 1
    row = dflt.iloc[k[0]]
    assert row.transient_stop == "planned" and not row.transient_converged
    assert row.transient_revs >= row.transient_planned_revs
    assert row.transient_revs == plan.iloc[k[0]].transient_revs
    pd.testing.assert_series_equal(row, plan.iloc[k[0]], check_names=False)


def test_an_orbit_closing_onto_a_long_period_is_not_stopped_early(engine):
    """A cell of the gamma-kappa atlas (gamma = 2.75, kappa = 1) that closes onto P11: its
    repeat residual at period 11 falls from 4 % to 0.7 % of the orbit between the first
    probe and its pair, both of which the labels' tests call stationary (quasi-periodic).
    ``settle.locking`` sees it closing, so the transient runs on past that pair (to a later
    one, periodic by then, or to the plan); the label is the planned one."""
    from ensemble.engine.driver import Ensemble
    from ensemble.study.tables import analyse

    rows = pd.DataFrame({"case": ["coupled"], "gamma": [2.75], "kappa": [1.0], "gap": [80e-6]})
    out = {}
    for mode, change in (("planned", dict(converged_tol=None, early_stop=False)),
                         ("default", {})):
        ens = Ensemble(engine.model, dataclasses.replace(engine.settings, **change))
        out[mode] = analyse(ens.run(rows)).variants.iloc[0]
    assert out["planned"].motion == "P11"
    assert out["default"].motion == "P11" and out["default"].period == 11
    first_pair = settle.FIRST_PROBE_REVS + engine.settings.record_revs
    assert out["default"].transient_revs > first_pair


def test_the_locking_guard_sees_a_residual_closing_geometrically():
    """A P11 orbit approached geometrically (the deviation shrinks 6-fold a window of 128
    revolutions) from a repeat residual of a few per cent: closing, at that pace it repeats
    within the period tolerance in about a window, long before 8000 revolutions; a window
    pair whose residuals do not shrink is not closing."""
    rng = np.random.default_rng(5)
    orbit = rng.uniform(-0.5, 0.5, (11, C))
    k = np.arange(2 * R)
    q = 6.0 ** (-1.0 / R)
    dev = rng.standard_normal((2 * R, C)) * 0.02
    x = orbit[k % 11] + dev * q ** k[:, None]
    scale = settle.channel_scale(np.ptp(x[:, :5], axis=0), OMEGA)
    assert settle.locking(x, scale, LEFT) > 1.0
    flat = orbit[k % 11] + rng.standard_normal((2 * R, C)) * 0.02
    assert settle.locking(flat, scale, LEFT) < 1.0
