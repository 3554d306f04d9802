"""How work is scheduled changes no result: launches of many revolutions in a transient,
chunks cut into tasks for worker processes, and the costliest tasks first."""

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.driver import RUN_AHEAD_REVS, Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.study.workers import MIN_TASK, split_tasks

SWEEP = """
name = "spread"
cases = ["rub", "coupled"]
record = { gamma = [5.5, 6.0] }
chunk_size = 40
[fixed]
gap = 60e-6
[axes]
gamma = { start = 5.0, stop = 6.0, step = 0.05 }
[settings]
transient_revs = 6
record_revs = 8
"""


def test_many_revolutions_per_launch_give_the_same_bits(monkeypatch):
    """A variant in its transient runs many revolutions a launch (up to its window start,
    while others sample theirs), its twin renormalised inside the kernel between them;
    forcing one revolution per launch (every renormalisation by the driver) must give the
    same numbers, bit for bit, the twins' logarithms of separation included."""
    # planned transients of 169, 216 and 323 revolutions: the first samples its window while
    # the others run ahead in theirs
    rows = pd.DataFrame({"case": ["coupled", "rub", "looseness"], "gamma": [1.5, 3.0, 4.5],
                         "kappa": [2.0, 4.0, 4.0]})
    s = IntegrationSettings(record_revs=8, settle_factor=1.0, twin=True)
    ens = Ensemble(None, s)
    ahead = ens._revolutions_ahead
    both, one = np.array([True, True]), np.array([True, False])
    # one count for all (the NumPy step): up to the first window start, else one
    np.testing.assert_array_equal(ahead(np.array([-30, -12]), both, False, False), [12, 12])
    np.testing.assert_array_equal(ahead(np.array([-30, 0]), both, False, False), [1, 1])
    np.testing.assert_array_equal(ahead(np.array([-30, 0]), one, False, False), [30, 30])
    # twins renormalised by the driver after every revolution: one
    np.testing.assert_array_equal(ahead(np.array([-30]), np.array([True]), True, False), [1])
    # per variant: a transient runs ahead (RUN_AHEAD_REVS while others sample), a window one
    assert RUN_AHEAD_REVS == 32
    np.testing.assert_array_equal(ahead(np.array([-100, -12, 0, 5]), np.ones(4, bool), False),
                                  [32, 12, 1, 1])
    np.testing.assert_array_equal(ahead(np.array([-100, -40]), both, False), [40, 40])
    fast = ens.run(rows)
    monkeypatch.setattr(Ensemble, "_revolutions_ahead",
                        staticmethod(lambda w, *a: np.ones(len(w), dtype=np.int64)))
    slow = ens.run(rows)
    np.testing.assert_array_equal(fast.poincare, slow.poincare)
    np.testing.assert_array_equal(fast.twin_log_separation, slow.twin_log_separation)
    for k in ("u", "v", "fnl", "hist"):
        np.testing.assert_array_equal(getattr(fast.final, k), getattr(slow.final, k))
    pd.testing.assert_frame_equal(fast.table, slow.table)


def test_tasks_cover_every_row_once_costliest_first():
    table = pd.DataFrame({"variant_id": range(100)}, index=range(100))
    pending = [(i, f"h{i}", table.iloc[s: s + 30]) for i, s in enumerate(range(0, 100, 30))]
    work = np.arange(100, dtype=float) ** 2
    works = [work[s: s + 30] for s in range(0, 100, 30)]
    tasks = split_tasks(pending, works, workers=2)
    assert sorted(np.concatenate([t.rows.index for t in tasks]).tolist()) == list(range(100))
    assert all(len(t.rows) >= min(MIN_TASK, len(pending[t.chunk][2])) // 2 for t in tasks)
    assert all(t.cost == work[t.rows.index].sum() for t in tasks)
    costs = [t.cost for t in tasks]
    assert costs == sorted(costs, reverse=True)
    for c, (_, h, rows) in enumerate(pending):  # parts in order rebuild their chunk
        parts = sorted((t for t in tasks if t.chunk == c), key=lambda t: t.part)
        assert pd.concat([t.rows for t in parts]).index.tolist() == rows.index.tolist()
        assert {t.parts for t in parts} == {len(parts)} and {t.key for t in parts} == {h}


def test_verified_variants_go_apart_as_their_runs():
    """With verification each part is a task per run (the main one, at half the step, from
    a nudged start), each with its share of the part's work by its step factor."""
    table = pd.DataFrame({"variant_id": range(8)}, index=range(8))
    work = np.full(8, 4.0)  # planned variant-steps of a row, all four of its runs
    tasks = split_tasks([(0, "h0", table)], [work], workers=2, verify=True)
    assert {t.copy for t in tasks} == {"main", "half_step", "perturbed"}
    for copy, cost in (("main", 1.0), ("half_step", 2.0), ("perturbed", 1.0)):
        mine = sorted((t for t in tasks if t.copy == copy), key=lambda t: t.part)
        assert pd.concat([t.rows for t in mine]).index.tolist() == list(range(8))
        assert sum(t.cost for t in mine) == cost * 8
    costs = [t.cost for t in tasks]
    assert costs == sorted(costs, reverse=True)


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")
@pytest.mark.parametrize("verify", [False, True])
def test_worker_processes_write_the_same_tables_as_one_process(tmp_path, verify):
    """Tasks on two worker processes (with verification, a variant's runs on different
    workers and their labels compared when all are back) give one process's tables."""
    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import load_sweep

    p = tmp_path / "spread.toml"
    p.write_text(SWEEP + ("verify = true\ntwin = true\n" if verify else ""))
    sweep = load_sweep(str(p))
    one, _ = run_sweep(sweep, tmp_path / "one", progress=False, workers=1)
    two, summary = run_sweep(sweep, tmp_path / "two", progress=False, workers=2)
    assert summary["chunks_run"] == 2 and len(one.variants) == 42 and len(one.histories)
    assert ("label_robust" in one.variants) == verify
    for name in ("variants", "poincare", "peaks", "histories"):
        pd.testing.assert_frame_equal(getattr(one, name), getattr(two, name))


def test_device_arrays_give_the_same_bits_and_keep_the_state_there(monkeypatch):
    """The CUDA path run on the CPU (par, the load vectors and the state in Taichi
    ndarrays; ensemble.engine.device): the same numbers as from NumPy arrays, twins and
    histories included, and u, v, the fault forces and history read back once, at the end,
    not after every launch."""
    from ensemble.engine import device

    rows = pd.DataFrame({"case": ["coupled", "rub", "looseness"], "gamma": [3.0, 5.5, 1.2],
                         "record": [True, False, True]})
    s = IntegrationSettings(transient_revs=10, record_revs=8, settle_factor=1.0, twin=True)
    plain = Ensemble(None, s).run(rows)
    reads, launches, made = [], [], []
    init, after = device.DeviceState.__init__, device.DeviceState.after_launch

    def tracked_init(self, b, *args):
        init(self, b, *args)
        made.append(self)
        to_numpy = type(self.u).to_numpy

        def tracked(arr, *a, **k):
            reads.extend(n for n in ("u", "v", "fnl", "hist") if getattr(self, n) is arr)
            return to_numpy(arr, *a, **k)

        monkeypatch.setattr(type(self.u), "to_numpy", tracked)

    def counted_after(self, b):
        launches.append(1)
        return after(self, b)

    monkeypatch.setattr(device.DeviceState, "__init__", tracked_init)
    monkeypatch.setattr(device.DeviceState, "after_launch", counted_after)
    dev = Ensemble(None, s, device_arrays=True).run(rows)
    assert len(made) == 1 and len(launches) > 3
    assert sorted(reads) == ["fnl", "hist", "u", "v"]  # once each: the final fetch
    np.testing.assert_array_equal(plain.poincare, dev.poincare)
    np.testing.assert_array_equal(plain.final.u, dev.final.u)
    np.testing.assert_array_equal(plain.final.hist, dev.final.hist)
    pd.testing.assert_frame_equal(plain.table, dev.table)
    assert plain.histories.keys() == dev.histories.keys() and len(plain.histories) == 2
    for key, h in plain.histories.items():
        pd.testing.assert_frame_equal(h, dev.histories[key], check_exact=True)


def test_a_state_of_the_last_force_alone_resumes_with_it_as_the_two_before(tmp_path):
    """States written before the Newton solve started from the last three steps' forces
    hold the last one only (N_NL columns): read back, it stands for the two before as
    well, as a batch's start does; a state of all FNL columns reads back as written."""
    from ensemble.engine.starts import States
    from ensemble.kernels import layout as L

    rng = np.random.default_rng(3)
    u, v, h = rng.normal(size=(2, 19)), rng.normal(size=(2, 19)), rng.normal(size=(2, 4))
    old = rng.normal(size=(2, L.N_NL))
    States(u, v, old, h).save(tmp_path / "old.npz")
    back = States.load(tmp_path / "old.npz")
    assert back.fnl.shape == (2, L.FNL.n)
    for c in L.FNL_STEPS:
        np.testing.assert_array_equal(back.fnl[:, c: c + L.N_NL], old)
    full = rng.normal(size=(2, L.FNL.n))
    States(u, v, full, h).save(tmp_path / "new.npz")
    np.testing.assert_array_equal(States.load(tmp_path / "new.npz").fnl, full)
