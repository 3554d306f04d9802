"""Variants side by side in a kernel thread (ensemble.engine.lanes): the groups, and a
variant's bits alone, in a batch and in any lane."""

import numpy as np
import pandas as pd
import pytest

from ensemble.engine import lanes as lane_groups
from ensemble.engine.integration import IntegrationSettings
from ensemble.kernels import layout as L

IP = L.IPAR

# Periodic, quasi-periodic and chaotic rows at three speeds, two sharing their operators
CASES = pd.DataFrame({"gamma": [1.0, 1.0, 2.5, 2.5, 2.5, 4.0, 0.8],
                      "case": "coupled", "kappa": [4.0, 1.0, 0.0, 2.0, 4.0, 4.0, 8.0]})


def _ipar(op, revs, steps, active=None, twins=0):
    rows = len(op) * (2 if twins else 1)
    ipar = np.zeros((rows, IP.n), dtype=np.int32)
    for a, col in ((op, IP.op), (revs, IP.revs), (steps, IP.steps)):
        ipar[:, col] = np.tile(a, 2) if twins else a
    ipar[:, IP.active] = 1 if active is None else np.tile(active, 2 if twins else 1)
    return ipar


def test_groups_hold_every_active_row_once():
    """Shared groups take rows of one operator group, the others any rows; each active row
    is in one lane of one group, inactive rows in none, the rest of a group is -1, and the
    groups come longest work first."""
    op = np.array([0, 0, 0, 1, 1, 2, 2, 2, 2])
    revs = np.array([1, 32, 1, 1, 5, 1, 1, 1, 32])
    steps = np.array([640, 640, 640, 896, 896, 1280, 1280, 1280, 1280])
    active = np.array([1, 1, 1, 1, 0, 1, 1, 1, 1])
    ipar = _ipar(op, revs, steps, active)
    for shared in (True, False):
        g = lane_groups.groups(ipar, 0, 2, shared)
        rows = g[g >= 0]
        assert sorted(rows) == list(np.flatnonzero(active))
        if shared:
            for grp in g:
                assert len(set(op[grp[grp >= 0]])) == 1
        lead = [max(revs[r] * steps[r] for r in grp[grp >= 0]) for grp in g]
        assert lead == sorted(lead, reverse=True)
    assert lane_groups.groups(ipar, 0, 2, True).shape == (5, 2)  # 2 + 1 + 2 groups
    assert lane_groups.groups(ipar, 0, 2, False).shape == (4, 2)
    one = lane_groups.groups(ipar, 0, 1, True)[:, 0]  # one lane: the active rows,
    assert sorted(one) == list(np.flatnonzero(active))  # longest work first
    assert list(revs[one] * steps[one]) == sorted(revs[one] * steps[one], reverse=True)


def test_twins_share_a_group_with_their_variant():
    ipar = _ipar(np.array([0, 1, 2]), np.array([3, 1, 2]), np.array([640, 896, 640]),
                 np.array([1, 0, 1]), twins=3)
    g = lane_groups.groups(ipar, 3, 2, True)
    assert g.tolist() == [[0, 3], [2, 5]]
    with pytest.raises(ValueError, match="lanes must be 1 or 2"):
        lane_groups.groups(ipar, 3, 4, True)


def test_groups_share_operators_where_that_fills_the_lanes():
    ipar = _ipar(np.repeat(np.arange(4), 8), np.ones(32), np.full(32, 640))
    assert lane_groups.sharing(ipar, 0, 2)  # an atlas's speeds
    ipar = _ipar(np.arange(32), np.ones(32), np.full(32, 640))
    assert not lane_groups.sharing(ipar, 0, 2)  # every variant its own speed


def _compare(a, b):
    for f in ("u", "v", "fnl", "hist"):
        np.testing.assert_array_equal(getattr(a.final, f), getattr(b.final, f), err_msg=f)
    np.testing.assert_array_equal(a.poincare, b.poincare)
    num = a.table.select_dtypes("number").columns
    pd.testing.assert_frame_equal(a.table[num], b.table[num])


@pytest.mark.parametrize(("twin", "device"), [(False, False), (True, False), (True, True)])
def test_two_lanes_give_one_lanes_bits(twin, device, taichi_cpu):
    """The same rows with one and two variants a thread: the same bits in every state,
    Poincare point and table column (with twins: the Lyapunov exponents too; with the
    verification copies, whose half step runs in lanes of its own; with the state kept in
    device arrays, ensemble.engine.device)."""
    from ensemble.engine.driver import Ensemble

    s = IntegrationSettings(twin=twin, verify=twin, transient_revs=60, record_revs=16)
    two = Ensemble(settings=s, lanes=2, device_arrays=device)
    _compare(Ensemble(settings=s, lanes=1).run(CASES), two.run(CASES))


@pytest.mark.parametrize("arrangement", ["swapped", "alone", "strangers"])
def test_a_variant_gives_its_bits_in_any_lane(arrangement, taichi_cpu, monkeypatch):
    """Rows placed in the other lane of their group, alone beside an empty lane, or
    beside a row of other operators (the kernel that loads each lane's): the bits of one
    lane a thread."""
    from ensemble.engine.driver import Ensemble

    s = IntegrationSettings(transient_revs=40, record_revs=16)
    one = Ensemble(settings=s, lanes=1).run(CASES)
    made = lane_groups.groups

    def arranged(ipar, twins, lanes, shared):
        g = made(ipar, twins, lanes, shared)
        rows = g[g >= 0]
        if arrangement == "swapped":
            return np.ascontiguousarray(g[:, ::-1])
        if arrangement == "alone":
            return np.stack([rows, np.full(len(rows), -1)], axis=1).astype(np.int32)
        by_op = rows[np.argsort(ipar[rows, IP.op], kind="stable")]
        half = -(-len(by_op) // 2)
        pairs = np.full((half, 2), -1, dtype=np.int32)
        pairs[:, 0] = by_op[:half]
        pairs[:len(by_op) - half, 1] = by_op[half:][::-1]
        return pairs

    monkeypatch.setattr(lane_groups, "groups", arranged)
    if arrangement == "strangers":
        monkeypatch.setattr(lane_groups, "sharing", lambda ipar, twins, lanes: False)
    _compare(one, Ensemble(settings=s, lanes=2).run(CASES))


def test_lanes_are_checked(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    with pytest.raises(ValueError, match="lanes=3; allowed 1, 2"):
        Ensemble(lanes=3)


@pytest.mark.parametrize("lanes", [1, 2])
def test_kernel_and_numpy_step_agree_after_a_revolution(lanes, engine):
    """One revolution of rows at two speeds, six sharing their operators at each, by the
    kernel and by the NumPy step (ensemble.engine.numpy_step: the same step and laws, its
    sums in BLAS's order) from the same state: each row's u and v agree to 1e-11 of the
    row's largest entry. (Measured 1e-12 to 7e-12 for the worst row of such batches, the
    median row below 2.5e-12: a revolution's round-off, with Newton iterates that stop
    within the tolerance at other points; a law taken on another branch would differ by
    orders of magnitude more. ``benchmarks/round_off.py`` measures the floor: the NumPy
    step against itself with its sums in another order differs as much.)"""
    from ensemble.engine.batch import build_batch
    from ensemble.engine.driver import launch
    from ensemble.engine.numpy_step import revolution as numpy_revolution

    rows = pd.DataFrame({"case": "coupled", "gamma": np.repeat([2.5, 4.0], 6),
                         "kappa": np.tile([0.0, 1.0, 2.0, 4.0, 6.0, 8.0], 2)})
    table = engine.prepare(rows)
    s = IntegrationSettings(transient_revs=4, record_revs=4)
    ti_b, np_b = (build_batch(table, engine.linear, engine.model.omega_n1,
                              engine.model.spec.rub.direction, engine.decay_rate, s)
                  for _ in range(2))
    for b in (ti_b, np_b):  # three revolutions first, both by the kernel: the same start
        launch(b, 3, False, 1)
    launch(ti_b, 1, False, lanes)
    numpy_revolution(np_b)
    n = engine.reduced.n
    for f in ("u", "v"):
        a, b = getattr(ti_b, f)[:, :n], getattr(np_b, f)[:, :n]
        rel = np.abs(a - b).max(axis=1) / np.abs(b).max(axis=1)
        assert rel.max() < 1e-11, (f, rel)
