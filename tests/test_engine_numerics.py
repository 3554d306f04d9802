"""Engine numerics: step-size convergence, isolation of variants, divergence, the NumPy step."""

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.integration import IntegrationSettings
from ensemble.model.rotor_file import load_rotor

# Periodic cases of each fault (motion types from test_reference_full_order).
PERIODIC = pd.DataFrame({"gamma": [2.0, 3.0, 4.0], "case": ["rub", "looseness", "coupled"]})
PP = ["pp_y23_m", "pp_z23_m", "pp_y26_m", "pp_y_p_m"]


def test_halving_the_step_changes_periodic_amplitudes_little(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    out = []
    for N in (1280, 2560):  # the rule gives 1280, 896 and 640 for these speeds
        s = IntegrationSettings(steps_per_rev=N, transient_revs=150, record_revs=24)
        out.append(Ensemble(settings=s).run(PERIODIC).table)
    change = np.abs(out[1][PP].to_numpy() / out[0][PP].to_numpy() - 1)
    assert change.max() < 5e-3, change  # issue 3: below 0.5 %


def _short(**kw):
    return IntegrationSettings(transient_revs=3, record_revs=3, **kw)


def test_variant_alone_equals_variant_in_a_batch_of_1000(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    rng = np.random.default_rng(4)
    n = 1000
    batch = pd.DataFrame({"gamma": rng.uniform(5.0, 6.0, n),
                          "case": rng.choice(["rub", "looseness", "coupled"], n),
                          "kappa": rng.uniform(0, 8, n), "gap": rng.uniform(3e-5, 8e-5, n)})
    ens = Ensemble(settings=_short())
    many = ens.run(batch)
    for k in (0, 517, 999):
        alone = ens.run(batch.iloc[[k]])
        np.testing.assert_array_equal(alone.poincare[0], many.poincare[k])
        a, b = alone.table.iloc[0], many.table.iloc[k]
        for col in ["contact_fraction", "liftoff_fraction", *PP]:
            assert a[col] == b[col], col


def test_a_diverging_variant_is_flagged_and_leaves_neighbours_alone(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    ens = Ensemble(settings=_short(divergence_limit=1e-3))
    calm = pd.DataFrame({"gamma": [5.5, 5.5, 5.5], "case": "coupled"})
    wild = calm.copy()
    wild.loc[1, "unbalance_scale"] = 1000.0  # 1000 x the unbalance: mm-scale whirl
    wild["record"] = True
    a, b = ens.run(calm), ens.run(wild)
    assert b.table.diverged.tolist() == [False, True, False]
    assert sorted(b.histories) == [0, 2]  # no stale history for the diverged one
    assert np.isnan(b.poincare[1]).all() and np.isnan(b.table.pp_y23_m[1])
    for k in (0, 2):
        np.testing.assert_array_equal(a.poincare[k], b.poincare[k])


@pytest.mark.parametrize("switching", ["located", "endpoint"])
def test_numpy_backend_matches_taichi(switching, taichi_cpu):
    from ensemble.engine.driver import Ensemble

    df = pd.DataFrame({"gamma": [5.5, 6.0, 5.5], "case": ["rub", "looseness", "coupled"],
                       "record": [False, False, True]})
    a = Ensemble(settings=_short(switching=switching)).run(df)
    b = Ensemble(settings=_short(switching=switching), backend="numpy").run(df)
    # Same step, same laws, different summation order: round-off only.
    scale = np.nanmax(np.abs(a.poincare), axis=(0, 1))
    assert np.nanmax(np.abs(a.poincare - b.poincare) / scale) < 1e-9
    np.testing.assert_allclose(a.histories[2].to_numpy(float), b.histories[2].to_numpy(float),
                               rtol=1e-7, atol=1e-12)


def test_bad_settings_and_rotor_are_refused():
    from ensemble.engine.driver import Ensemble
    from ensemble.model.examples import uniform_beam

    with pytest.raises(ValueError, match="IntegrationSettings.record_revs"):
        IntegrationSettings(record_revs=0)
    with pytest.raises(ValueError, match=r"\[rub\] table and one pedestal"):
        Ensemble(uniform_beam(0.5, 0.02, 4))


def test_augmented_lagrangian_shrinks_the_penetration(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    df = pd.DataFrame({"gamma": [2.0, 1.5], "case": ["rub", "rub"], "record": True})
    pen = {}
    for aug in (0, 8):
        s = IntegrationSettings(augmented=aug, augmented_tol=1e-8, transient_revs=150,
                                record_revs=8)
        res = Ensemble(load_rotor("reconstruction"), settings=s).run(df)  # its 80 N
        t = res.table.iloc[0]
        assert t.rub_contact and t.newton_failures == 0
        pen[aug] = t.max_penetration_m
        for h in res.histories.values():  # no force at a distance from the stop
            touching = h[h.state > 1]
            assert len(touching) and (touching.y23 - 80e-6 > -1e-7).all()
    # Pure penalty: F_N / eps_N ~ 1 um at 80 N; the passes bring it to the tolerance.
    assert pen[0] == pytest.approx(80.6 / 8e7, rel=0.2)
    assert pen[8] < 0.1 * pen[0]
    with pytest.raises(ValueError, match="pure penalty"):
        Ensemble(settings=IntegrationSettings(augmented=2), backend="numpy")
