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
    """A P1 variant with a long planned transient is recorded at a probe: by the bound
    (the default, converged_tol) its amplitudes within that tolerance of the ones recorded
    after the planned transient, by two steady windows alone (early_stop, converged_tol
    off) within the period tolerance; its label is the planned one either way. A chaotic
    variant whose windows do not pass is recorded where it was planned, bit for bit."""
    from ensemble.analysis.poincare import RTOL
    from ensemble.engine.driver import Ensemble
    from ensemble.engine.integration import IntegrationSettings
    from ensemble.model.rotor_file import load_rotor
    from ensemble.study.tables import analyse

    rows = pd.DataFrame({"case": ["coupled", "coupled"], "gamma": [1.0, 5.5],
                         "kappa": [1.0, 1.2]})
    s = IntegrationSettings(record_revs=128)
    modes = {"plan": dict(converged_tol=None, early_stop=False), "default": {},
             "steady": dict(converged_tol=None)}
    out = {}
    ticks = []
    for mode, change in modes.items():
        res = Ensemble(load_rotor("reconstruction"),  # (its P1 and chaotic variants)
                       dataclasses.replace(s, **change)).run(
            rows, progress=lambda r, total, mode=mode: ticks.append((mode, r / total)))
        out[mode] = (analyse(res).variants, res.poincare)
    for mode in modes:  # the share done never goes back at a hand-on
        f = [x for t, x in ticks if t == mode]
        assert np.all(np.diff(f) >= 0) and f[-1] == 1.0
    plan, p_plan = out["plan"]
    assert not plan.transient_converged.any() and plan.transient_bound.isna().all()
    assert plan.transient_stop.tolist() == ["planned", "planned"]
    pp = [c for c in plan.columns if c.startswith("pp_") and c.endswith("_m")]
    for mode, stop, tol in (("default", "converged", s.converged_tol),
                            ("steady", "steady", RTOL)):
        early, p_early = out[mode]
        assert early.transient_stop.tolist() == [stop, "planned"], mode
        assert early.transient_converged.tolist() == [True, False]
        assert early.transient_revs[0] < early.transient_planned_revs[0] == plan.transient_revs[0]
        assert early.transient_bound[0] <= tol
        assert early.motion.tolist() == plan.motion.tolist() == ["P1", "chaotic"]
        rel = np.abs(early.loc[0, pp].to_numpy(float) / plan.loc[0, pp].to_numpy(float) - 1)
        assert rel.max() <= tol, mode
        np.testing.assert_array_equal(p_early[1], p_plan[1])  # the chaotic one: same bits
        assert early.loc[1, pp].tolist() == plan.loc[1, pp].tolist()
