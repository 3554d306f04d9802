"""The plan's wall time (ensemble.study.pace): the schedule it assumes, the pace it keeps per
host, and the work it remembers per chunk."""

import numpy as np
import pytest

from ensemble.study import pace


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("ROTOR_ENSEMBLE_CACHE", str(tmp_path))
    return tmp_path


def test_the_makespan_is_that_of_longest_first_on_free_workers():
    # 7 and 5 go to the two workers, 4 to the one with 5, 3 to the one with 7, ...
    assert pace.makespan([3, 5, 7, 4], 2) == 10.0
    assert pace.makespan([10, 1, 1, 1], 2) == 10.0  # one long task bounds it
    assert pace.makespan([2.0] * 6, 3) == 4.0
    assert pace.makespan([1, 2, 3], 1) == 6.0
    assert pace.makespan([], 2) == 0.0


@pytest.fixture
def dgemm(monkeypatch):
    """This host's DGEMM rate, as the test sets it (GFLOP/s on one core)."""
    rate = {"now": 40.0}
    monkeypatch.setattr(pace, "dgemm_gflops", lambda: rate["now"])
    return rate


def test_a_host_without_a_run_plans_from_the_reference_scaled_by_its_dgemm(cache, dgemm):
    p = pace.load_pace(threads=1)
    assert p.rate == pytest.approx(pace.REFERENCE_RATE * 40.0 / pace.REFERENCE_DGEMM_GFLOPS)
    assert "DGEMM" in p.source and p.overhead_s == pace.REFERENCE_OVERHEAD_S


def test_a_measured_dgemm_rate_is_a_rate():
    assert 0.5 < pace.dgemm_gflops() < 1e4  # GFLOP/s of one core


def test_a_run_keeps_its_pace_for_the_next_on_this_host(cache, dgemm):
    pace.record_pace(1, work=8e7, busy_s=20.0, overhead_s=3.0, warm=False, sweep="s1")
    pace.record_pace(1, work=6e7, busy_s=20.0, overhead_s=1.0, warm=True, sweep="s2",
                     dgemm=40.0)
    p = pace.load_pace(threads=1)
    assert p.rate == 3e6 and p.overhead_s == {"cold": 3.0, "warm": 1.0}
    dgemm["now"] = 20.0  # the host at half its speed then: the pace too
    assert pace.load_pace(threads=1).rate == pytest.approx(1.5e6)
    assert "20 GFLOP/s now against 40 then" in pace.load_pace(threads=1).source
    dgemm["now"] = 40.0
    assert "last run on this host (s2" in p.source
    assert pace.load_pace(threads=2).rate != 3e6  # another shape of worker: its own pace
    assert pace.load_pace(threads=1, sweep="s1").rate == 4e6  # a sweep's own last run first
    assert pace.load_pace(threads=1, sweep="s9").rate == 3e6  # else the host's last
    # 4 tasks on 2 workers, longest first: 4 + 1 and 3 + 2 (1e7 variant-steps), 5e7 over
    # 3e6 per second, and the warm overhead
    assert pace.estimate_wall([4e7, 2e7, 3e7, 1e7], 2, p, warm=True) == pytest.approx(
        5e7 / 3e6 + 1.0)
    (cache / "pace.json").write_text("{not json")
    assert "DGEMM" in pace.load_pace(threads=1).source  # a broken file is left alone


def test_the_memo_gives_a_task_what_its_rows_needed_last_time(cache):
    memo = pace.WorkMemo()
    assert memo.cost("chunk-a", slice(0, 4), "main") is None
    memo.keep("chunk-a", 8, slice(0, 4), "main", [1.0, 2.0, 3.0, 4.0])
    assert memo.cost("chunk-a", slice(0, 4), "main") == 10.0
    assert memo.cost("chunk-a", slice(2, 6), "main") is None  # rows 4, 5 never ran
    assert memo.cost("chunk-a", slice(0, 4), "half_step") is None
    memo.save()
    again = pace.WorkMemo()
    assert again.cost("chunk-a", slice(1, 3), "main") == 5.0


def test_the_memo_keeps_the_newest_chunks(cache, monkeypatch):
    monkeypatch.setattr(pace, "MEMO_ROWS", 10)
    memo = pace.WorkMemo()
    for k in range(4):
        memo.keep(f"c{k}", 4, slice(0, 4), None, np.ones(4))
    memo.save()
    kept = pace.WorkMemo()
    assert [kept.cost(f"c{k}", slice(0, 4), None) for k in range(4)] == [None, None, 4.0, 4.0]


def test_an_estimate_whose_transients_may_end_early_is_a_range():
    assert pace.describe_estimate(10.0, 12.0) == "about 12 s"
    text = pace.describe_estimate(40.0, 180.0)
    assert text.startswith("between 40 s and 3 min") and "first probe" in text


def test_the_least_work_of_a_row_ends_its_transient_at_its_first_probes_pair():
    from ensemble.engine.integration import IntegrationSettings
    from ensemble.engine.settle import FIRST_PROBE_REVS
    from ensemble.study.plan import earliest_transient

    s = IntegrationSettings(record_revs=128)
    planned = np.array([150, 511, 512, 8000])  # a probe and its pair fit from 512 on
    pair = FIRST_PROBE_REVS + 128
    np.testing.assert_array_equal(earliest_transient(planned, s), [150, 511, pair, pair])
    off = IntegrationSettings(record_revs=128, converged_tol=None, early_stop=False)
    np.testing.assert_array_equal(earliest_transient(planned, off), planned)


def test_faster_workers_take_more_of_the_tasks():
    # one worker at twice the speed: 4 and 4 to it (4 units of time), 2 to the other
    assert pace.makespan([4, 4, 2], 2, speeds=(2.0, 1.0)) == 4.0
    assert pace.makespan([3, 5, 7, 4], 2, speeds=(1.0, 1.0)) == pace.makespan([3, 5, 7, 4], 2)
    assert pace.makespan([], 2, speeds=(1.0, 1.0)) == 0.0


def test_a_dask_cluster_plans_from_its_own_pace_scaled_by_its_workers(cache, dgemm):
    """A cluster with no run yet: this host's pace scaled by the workers' DGEMM rate against
    this host's; after a run, the cluster's own pace, scaled by its workers now against
    then; its slots weighed by their workers' rates."""
    hosts = {"tcp://a:1": "node-a | cpu | 8 cores", "tcp://b:1": "node-b | cpu | 8 cores"}
    slots = {"tcp://a:1": 1, "tcp://b:1": 2}
    key = pace.cluster_id(hosts, slots)
    assert key == pace.cluster_id(dict(reversed(hosts.items())), slots)  # not by order
    pace.record_pace(1, work=6e7, busy_s=20.0, overhead_s=1.0, warm=False, sweep="s",
                     dgemm=40.0)  # this host: 3e6 per second at 40 GFLOP/s
    first = pace.load_cluster_pace(key, {"tcp://a:1": 60.0, "tcp://b:1": 20.0}, slots, 1, "s")
    assert first.rate == pytest.approx(3e6 * 40.0 / 40.0)  # the workers' mean: 40
    assert first.speeds == pytest.approx((1.5, 0.5, 0.5))  # a's slot, b's two
    assert "no run on this Dask cluster yet" in first.source
    pace.record_pace(1, work=1e8, busy_s=20.0, overhead_s=2.0, warm=False, sweep="s",
                     dgemm=40.0, cluster=key)
    again = pace.load_cluster_pace(key, {"tcp://a:1": 40.0, "tcp://b:1": 40.0}, slots, 1, "s")
    assert again.rate == pytest.approx(5e6) and again.overhead_s["cold"] == 2.0
    assert "last run on this Dask cluster (s" in again.source
    slower = pace.load_cluster_pace(key, {"tcp://a:1": 20.0, "tcp://b:1": 20.0}, slots, 1)
    assert slower.rate == pytest.approx(2.5e6)  # half the workers' rate then
    assert pace.load_pace(threads=1).rate == pytest.approx(3e6)  # this host's is its own
