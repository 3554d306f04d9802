"""The operator fields (ensemble.kernels.operators): batches that take turns in the kernel each step
with their own operators, and the fields grow for a batch with more groups."""

import numpy as np
import pandas as pd

from ensemble.engine.batch import build_batch
from ensemble.engine.driver import launch
from ensemble.engine.integration import IntegrationSettings, operator_columns
from ensemble.engine.numpy_step import revolution as numpy_revolution


def _batch(engine, gammas):
    table = engine.prepare(pd.DataFrame({"case": "coupled", "gamma": gammas, "kappa": 2.0}))
    return build_batch(table, engine.linear, engine.model.omega_n1,
                       engine.model.spec.rub.direction, engine.decay_rate,
                       IntegrationSettings(transient_revs=4, record_revs=4))


def test_batches_taking_turns_step_with_their_own_operators(engine):
    """A and B launched in turn (A, B, A, B) end where the NumPy step takes each
    (round-off apart: 1e-9 of the state's size): every switch copies the other batch's
    operators in (stale ones would step B with A's speeds and steps)."""
    a, b = _batch(engine, (1.0, 2.5, 4.0)), _batch(engine, (3.0, 5.5))
    twins = _batch(engine, (1.0, 2.5, 4.0)), _batch(engine, (3.0, 5.5))
    for _ in range(2):
        launch(a)
        launch(b)
        for t in twins:
            numpy_revolution(t)
    for x, t in zip((a, b), twins, strict=True):
        scale = np.abs(t.u).max()
        assert np.abs(x.u - t.u).max() < 1e-9 * scale


def test_fields_grow_and_hold_the_columns(engine, monkeypatch):
    """With a first capacity of 2 groups, 5 groups grow the fields to 8 (by 4x) and 3 later
    keep them; the held rows are the batch's operators by columns, bit for bit, with zero
    rows up to whole SIMD registers (register_rows(n))."""
    import ensemble.kernels.operators as ko

    monkeypatch.setattr(ko, "MIN_GROUPS", 2)
    fields = ko.OperatorFields(engine.reduced.n, engine.layout.N_NL)
    for gammas, cap in (((1.0, 1.5, 2.0, 3.0, 4.5), 8), ((2.0, 3.0, 6.0), 8)):
        b = _batch(engine, gammas)
        cols = operator_columns(b.ops)
        held = fields.hold(ko.new_owner(), lambda b=b: operator_columns(b.ops))
        assert fields.capacity == cap
        G = len(gammas)
        n = engine.reduced.n
        assert held[0].n == ko.register_rows(n) == 20  # n = 19 for the default rotor
        for f, c in zip(held, cols, strict=True):
            np.testing.assert_array_equal(f.to_numpy()[:G, :, :n], c)
            assert not f.to_numpy()[:G, :, n:].any()
