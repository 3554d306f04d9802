"""Probe windows (ensemble.engine.settle): the a-posteriori bound against sequences whose
distance to their limit is known, and the engine's early records against the planned
ones."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.settle import remaining_drift

R, C = 128, 10
PP = np.ones(5)  # attractor size 1 per displacement channel (velocities: omega x 1)
OMEGA = 1.0


def _p2_orbit():
    rng = np.random.default_rng(4)
    return rng.uniform(-0.5, 0.5, (2, C))


@pytest.mark.parametrize("q", [0.9, 0.97, 0.995])
def test_the_bound_holds_for_a_geometric_approach_at_the_linear_rate(q):
    """x_k = orbit(k mod 2) + A q^k: the distance left after the window is A q^(R-1) per
    channel; with decay_per_rev = -ln q the bound must not be below it (and close: within
    the factor of the ends of the window)."""
    orbit, a = _p2_orbit(), np.linspace(1e-4, 3e-4, C)
    k = np.arange(R)
    x = orbit[k % 2] + np.outer(q ** k, a)
    left = float((a * q ** (R - 1)).max())  # pp = 1: relative = absolute
    bound = remaining_drift(x, PP, OMEGA, -np.log(q), remaining_revs=1e9)
    assert left <= bound <= 3 * left / q ** 2, (left, bound)


def test_a_slower_approach_than_the_linear_rate_is_caught_by_the_second_bound():
    """The approach is slower than the rate given (q = 0.999 per revolution against a
    stated 0.9): the no-speed-up bound r x revs left / T still holds for what moves before
    the planned record ends."""
    orbit, a, q = _p2_orbit(), 1e-6, 0.999
    k = np.arange(R)
    x = orbit[k % 2] + a * (q ** k)[:, None]
    left_revs = 500
    moves = a * q ** (R - 1) * (1 - q ** left_revs)
    bound = remaining_drift(x, PP, OMEGA, -np.log(0.9), remaining_revs=left_revs)
    assert bound >= moves


def test_growing_or_aperiodic_windows_have_no_bound():
    orbit = _p2_orbit()
    k = np.arange(R)
    growing = orbit[k % 2] + np.outer(1.03 ** k, np.full(C, 1e-9))  # leaving an orbit
    assert remaining_drift(growing, PP, OMEGA, 0.01, 1e4) == np.inf
    torus = 0.5 * np.cos(2 * np.pi * 0.3819660112501051 * k)[:, None] * np.ones(C)
    assert remaining_drift(torus, PP, OMEGA, 0.01, 1e4) > 1e-2  # quasi-periodic: no bound
    nan = orbit[k % 2].copy()
    nan[5, 3] = np.nan
    assert remaining_drift(nan, PP, OMEGA, 0.01, 1e4) == np.inf


def test_early_records_match_the_planned_ones():
    """A P1 variant with a long planned transient is recorded at a probe, its label equal
    and its amplitudes within the tolerance of the one recorded after the planned
    transient; a chaotic variant gets no early record and is bit for bit the same."""
    from ensemble.engine.driver import Ensemble
    from ensemble.engine.integration import IntegrationSettings
    from ensemble.model.rotor_file import load_rotor
    from ensemble.study.tables import analyse

    rows = pd.DataFrame({"case": ["coupled", "coupled"], "gamma": [1.0, 5.5],
                         "kappa": [1.0, 1.2]})
    s = IntegrationSettings(record_revs=128)
    out = {}
    ticks = []
    for tol in (None, s.converged_tol):
        res = Ensemble(load_rotor("reconstruction"),  # (its P1 and chaotic variants)
                       dataclasses.replace(s, converged_tol=tol)).run(
            rows, progress=lambda r, total, tol=tol: ticks.append((tol, r / total)))
        out[tol] = (analyse(res).variants, res.poincare)
    for tol in (None, s.converged_tol):  # the share done never goes back at a hand-on
        f = [x for t, x in ticks if t == tol]
        assert np.all(np.diff(f) >= 0) and f[-1] == 1.0
    (plan, p_plan), (early, p_early) = out[None], out[s.converged_tol]
    assert early.transient_converged.tolist() == [True, False]
    assert not plan.transient_converged.any() and plan.transient_bound.isna().all()
    assert early.transient_revs[0] < early.transient_planned_revs[0] == plan.transient_revs[0]
    assert early.transient_bound[0] <= s.converged_tol
    assert early.motion.tolist() == plan.motion.tolist() == ["P1", "chaotic"]
    pp = [c for c in plan.columns if c.startswith("pp_") and c.endswith("_m")]
    rel = np.abs(early.loc[0, pp].to_numpy(float) / plan.loc[0, pp].to_numpy(float) - 1)
    assert rel.max() <= s.converged_tol
    np.testing.assert_array_equal(p_early[1], p_plan[1])  # the chaotic one: same bits
    assert early.loc[1, pp].tolist() == plan.loc[1, pp].tolist()
