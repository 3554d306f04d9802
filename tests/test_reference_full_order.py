"""The engine on the reduced rotor against the full-order NumPy reference (105 DOFs).

One periodic case of each fault, from rest, with the same steps per revolution and the
same fixed transient: the Poincare points must agree within 1 % of the orbit size, and the
motion type read from either must be the same. The transient is fixed (``TRANSIENT``), not
the engine's planned one (up to 287 revolutions here, and it grows with the slow-decay
estimate): the reference is scalar Python, and both models integrate the same interval
either way. These are the suite's slowest tests.
"""

import numpy as np
import pandas as pd
import pytest

from ensemble.analysis.classify import classify_motion
from ensemble.engine.integration import IntegrationSettings
from ensemble.engine.reference import run_reference

RECORD = 24
TRANSIENT = 80  # revolutions: the three cases have settled to their label by then
CASES = [(2.0, "rub", "P1"), (3.0, "looseness", "P3"), (4.0, "coupled", "P1")]


@pytest.mark.parametrize("gamma,case,motion", CASES, ids=[c[1] for c in CASES])
def test_poincare_points_match_full_model(gamma, case, motion, taichi_cpu):
    from ensemble.engine.driver import Ensemble

    ens = Ensemble(settings=IntegrationSettings(record_revs=RECORD, transient_revs=TRANSIENT))
    df = pd.DataFrame({"gamma": [gamma], "case": [case]})
    res = ens.run(df)
    row = res.table.iloc[0]
    n, tr = int(row.steps_per_rev), int(row.transient_revs)
    assert tr == TRANSIENT
    ref = run_reference(ens.model, ens.prepare(df).iloc[0], n, tr + RECORD, record_from=tr)
    pp = row[["pp_y23_m", "pp_z23_m", "pp_y26_m", "pp_z26_m", "pp_y_p_m"]].to_numpy(float)
    # Orbit size: the larger peak-to-peak of the node's two directions; y_p its own.
    size = np.array([max(pp[:2])] * 2 + [max(pp[2:4])] * 2 + [pp[4]])
    err = np.abs(res.poincare[0][:, :5] - ref.poincare[:, :5]).max(axis=0) / size
    assert err.max() < 0.01, err  # seen: 2e-5 (rub), 7e-4 (looseness), 2e-4 (coupled)
    assert ref.contact_fraction == pytest.approx(row.contact_fraction, abs=0.005)
    scale = np.concatenate([pp, pp * gamma * ens.model.omega_n1 / 2])
    got = classify_motion(res.poincare[0], channel_scale=scale, max_period=4)
    want = classify_motion(ref.poincare, channel_scale=scale, max_period=4)
    assert got.motion == want.motion == motion
