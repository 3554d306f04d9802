"""The rotor angle's table (ensemble.kernels.rotor_angle): each variant finds its own N's rows, and
a step reading the table computes what a step computing cos and sin itself does, bit for bit."""

import numpy as np
import pandas as pd

from ensemble.engine.integration import IntegrationSettings


def test_each_variant_gets_the_rows_of_its_steps(monkeypatch):
    import ensemble.kernels.rotor_angle as ra

    steps = np.array([640, 512, 640, 1280, 512])
    distinct, first, row = ra.angle_rows(steps)
    assert distinct.tolist() == [512, 640, 1280] and first.tolist() == [0, 512, 1152]
    assert row.tolist() == [512, 0, 512, 1152, 0]
    monkeypatch.setattr(ra, "MAX_ROWS", 1200)  # 1280's rows would pass the cap
    distinct, _, row = ra.angle_rows(steps)
    assert distinct.tolist() == [512, 640] and row.tolist() == [512, 0, 512, -1, 0]


def test_table_values_are_the_angles(taichi_cpu):
    from ensemble.kernels import layout as L
    from ensemble.kernels.rotor_angle import angle_table

    steps = np.array([8, 12, 8], dtype=np.int32)
    ipar = np.zeros((3, L.IPAR.n), dtype=np.int32)
    table = angle_table(steps, ipar)
    for k, N in enumerate(steps):
        rows = table[ipar[k, L.IPAR.angles]:][:N]
        th = 2 * np.pi * np.arange(1, N + 1) / N
        np.testing.assert_allclose(rows, np.column_stack([np.cos(th), np.sin(th)]),
                                   atol=1e-15)


def test_a_step_from_the_table_is_a_step_computing_the_angle(taichi_cpu, monkeypatch):
    """The same variants with no table (every N past the cap: each step calls cos and sin)
    give the same bits: the table holds the kernel's own numbers."""
    import ensemble.kernels.rotor_angle as ra
    from ensemble.engine.driver import Ensemble

    df = pd.DataFrame({"gamma": [1.3, 4.6, 5.5], "case": "coupled", "kappa": [1.0, 2.0, 1.2],
                       "record": True})
    s = IntegrationSettings(transient_revs=6, record_revs=4)
    a = Ensemble(settings=s).run(df)
    monkeypatch.setattr(ra, "MAX_ROWS", 0)
    b = Ensemble(settings=s).run(df)
    np.testing.assert_array_equal(a.poincare, b.poincare)
    for k in a.histories:
        np.testing.assert_array_equal(a.histories[k].to_numpy(float),
                                      b.histories[k].to_numpy(float))
