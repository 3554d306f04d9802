"""Settling (``ensemble.engine.settle``) and per-variant verification (``ensemble.engine.verify``).

Settling is checked on a system with a known long transient: the healthy rotor at
gamma = 6 started from rest, whose free vibration dies out at the slowest modal decay rate
(7.0 1/s, 24 revolutions an e-fold at 168 Hz), given a planned transient of 20 revolutions.
Its first window still spirals onto the orbit (a transient, honestly); once settled it is P1
at the frequency-domain unbalance response.
"""

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.integration import IntegrationSettings
from ensemble.engine.verify import SUBHARMONIC_TOL, compare
from ensemble.model.harmonic import unbalance_response

SHORT = dict(transient_revs=20, record_revs=80)


def _healthy_fast(settle_factor, taichi_cpu):
    from ensemble.engine.driver import Ensemble
    from ensemble.study.tables import analyse

    ens = Ensemble(settings=IntegrationSettings(settle_factor=settle_factor, **SHORT))
    res = ens.run(pd.DataFrame({"gamma": [6.0], "case": ["healthy"]}))
    return ens, analyse(res).variants.iloc[0]


def test_a_long_transient_is_labelled_once_settled(taichi_cpu):
    ens, unsettled = _healthy_fast(1.0, taichi_cpu)
    # (the spiral still shrinks: its halves differ, or it repeats only with a drift)
    assert unsettled.motion == "transient" and "steady-state" in unsettled.decided_by
    ens, row = _healthy_fast(4.0, taichi_cpu)
    assert row.motion == "P1" and row.settle_windows >= 2
    assert row.transient_planned_revs == 20 and row.transient_revs > 20
    # The windows double: 80, 160, 320 revolutions, each starting where the last ended.
    assert row.record_revs in (160, 320)
    assert row.transient_revs == 20 + (80 if row.record_revs == 160 else 240)
    # By then the free vibration has decayed by exp(-sigma t) below the period tolerance
    # (1e-3 of the orbit) over the compared half of the window ...
    sigma = ens.decay_rate
    f_run = 6.0 * ens.model.omega_n1 / (2 * np.pi)
    assert np.exp(-sigma * (row.transient_revs + row.record_revs / 2) / f_run) < 1e-3
    # ... and the settled orbit is the frequency-domain steady state.
    model = ens.model
    U = unbalance_response(model.matrices(), model.unbalance, [6.0 * model.omega_n1])[0]
    j = model.dof(23, "y")
    assert row.pp_y23_m == pytest.approx(2 * abs(U[j]), rel=5e-3)


def test_windows_double_until_the_cap():
    """A variant that never settles gets windows of 80, 160, ... revolutions, each from where
    the last ended, until a new one would start past the cap."""
    from ensemble.engine.settle import Windows

    s = IntegrationSettings(record_revs=80, settle_factor=2.0, settle_record_factor=4)
    win = Windows(np.array([100]), s, 10)
    assert win.cap[0] == 200  # 2 x max(planned transient 100, record 80)
    trend = np.cumsum(np.ones((512, 10)), axis=0)  # a steady drift: never steady
    seen = []
    rows = np.array([0])
    while not win.done[0]:
        start, length = int(win.start[0]), int(win.length[0])
        seen.append((start, length))
        for i in range(length):
            win.store(rows, np.array([i]), trend[i: i + 1])
        win.settle(start + length - 1, rows, np.zeros((1, 5)), np.ones((1, 5)), np.array([100.0]))
    assert seen == [(100, 80), (180, 160)]  # the next one would start at 340 > 200
    assert win.record(0).shape == (160, 10) and win.windows[0] == 2


def test_compare_rules():
    p = np.full(12, 0.5)
    assert compare({"main": ("P1", 1, p), "half_step": ("P1", 1, p),
                    "perturbed": ("P1", 1, p)}) == (True, "all agree")
    ok, note = compare({"main": ("P1", 1, p), "half_step": ("quasi-periodic", None, p),
                        "perturbed": ("P1", 1, p)})
    assert not ok and "half_step quasi-periodic" in note
    # P2 against P4 where the P4 orbit repeats at period 2 within SUBHARMONIC_TOL: the
    # record cannot tell them apart.
    split = p.copy()
    split[1] = 0.5 * SUBHARMONIC_TOL
    ok, note = compare({"main": ("P2", 2, p), "half_step": ("P4", 4, split),
                        "perturbed": ("P2", 2, p)})
    assert ok and "repeats at P2" in note
    split[1] = 3 * SUBHARMONIC_TOL  # a clear period doubling: a different orbit
    assert not compare({"main": ("P2", 2, p), "half_step": ("P4", 4, split),
                        "perturbed": ("P2", 2, p)})[0]
    # P2 against P3 never agree; nor does anything against 'transient'.
    assert not compare({"main": ("P2", 2, p), "half_step": ("P3", 3, p),
                        "perturbed": ("P2", 2, p)})[0]
    assert not compare({"main": ("P1", 1, p), "half_step": ("P1", 1, p),
                        "perturbed": ("transient", None, None)})[0]


def test_verification_copies(taichi_cpu):
    """The copies run in the same batch: the main rows are bit-identical to a run without
    verification, the half-step copy takes twice the steps, the nudged one starts 1 um off,
    and robust periodic cases come out robust."""
    from ensemble.engine.driver import Ensemble
    from ensemble.study.tables import analyse

    df = pd.DataFrame({"gamma": [2.0, 3.0], "case": ["rub", "looseness"]})
    s = dict(record_revs=80, transient_revs=150)
    plain = Ensemble(settings=IntegrationSettings(**s)).run(df)
    res = Ensemble(settings=IntegrationSettings(verify=True, **s)).run(df)
    np.testing.assert_array_equal(plain.poincare, res.poincare)
    half = res.copies["half_step"].table
    np.testing.assert_array_equal(half.steps_per_rev, 2 * res.table.steps_per_rev)
    nudged = res.copies["perturbed"].poincare
    assert not np.array_equal(nudged, res.poincare)
    v = analyse(res).variants
    assert v.motion.tolist() == ["P1", "P3"]
    assert v.label_robust.all() and (v.robust_note == "all agree").all()
    assert (v.motion_half_step == v.motion).all() and (v.motion_perturbed == v.motion).all()
    assert (v.pp_change_half_step < 5e-3).all()  # issue 3's step-halving budget
