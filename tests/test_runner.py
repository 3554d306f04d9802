"""Sweep runs: a killed run resumes with every variant exactly once; Dask gives the same."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from ensemble.study.store import load_run

TINY = """
name = "tiny"
cases = ["rub", "coupled"]
record = false
chunk_size = 1
[fixed]
gap = 60e-6
[axes]
gamma = [{gammas}]
[settings]
transient_revs = {transient}
record_revs = 8
"""


def _write(tmp_path, gammas="5.5, 6.0", transient=5):
    p = tmp_path / "tiny.toml"
    p.write_text(TINY.format(gammas=gammas, transient=transient))
    return p


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "ensemble.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)


def _children(pid: int) -> list[int]:
    """Processes whose parent is ``pid`` (from /proc)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_killed_sweep_resumes_with_every_variant_once(tmp_path):
    # Eight variants at gamma = 1 (2432 steps per revolution), one per chunk, ~0.3 s each.
    sweep = _write(tmp_path, ", ".join(["1.0", "1.05", "1.1", "1.15"]), transient=120)
    out = tmp_path / "run"
    proc = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
    chunks = out / "chunks"
    deadline = time.time() + 120
    workers, scanned = [], 0.0  # its worker processes, looked up while it runs so that the
    while time.time() < deadline and not list(chunks.glob("*.variants.parquet")):
        if time.time() - scanned > 0.5:  # kill below is not delayed by a scan of /proc
            workers, scanned = _children(proc.pid) or workers, time.time()
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = sorted(chunks.glob("*.variants.parquet"))
    assert workers, "the run should have started worker processes"
    deadline = time.time() + 20  # they watch their parent every second
    while time.time() < deadline and any(_alive(w) for w in workers):
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "worker processes outlived the killed run"
    assert 1 <= len(done) < 8, "the kill should land mid-run"
    assert not (out / "variants.parquet").exists()
    for f in done:  # every chunk marked done is whole and readable
        pd.read_parquet(f)
    # Resume: the finished chunks are skipped, the rest run.
    again = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
    log = again.communicate(timeout=300)[0]
    assert again.returncode == 0, log
    assert f"{8 - len(done)} run now, {len(done)} already done" in log
    assert f"was held by pid {proc.pid}, which is gone" in log  # the killed run's lock
    v = load_run(out).variants
    assert sorted(v.variant_id) == list(range(8))  # every variant exactly once
    assert not list(chunks.glob("*.tmp")) and len(list(chunks.glob("*.parquet"))) == 8 * 4


def test_rerun_of_a_finished_sweep_runs_nothing(tmp_path):
    sweep = _write(tmp_path)
    out = tmp_path / "run"
    for expected in ("4 run now, 0 already done", "0 run now, 4 already done"):
        p = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
        log = p.communicate(timeout=300)[0]
        assert p.returncode == 0 and expected in log, log
    # A new title reuses every chunk, and the tables carry the sweep as run now.
    sweep.write_text(sweep.read_text().replace('name = "tiny"', 'name = "tiny"\ntitle = "New"'))
    p = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
    assert "0 run now, 4 already done" in p.communicate(timeout=300)[0]
    assert load_run(out).meta["sweep_title"] == "New"


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")
def test_local_dask_cluster_gives_the_same_table(tmp_path):
    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import load_sweep

    sweep = load_sweep(str(_write(tmp_path)))
    here, _ = run_sweep(sweep, tmp_path / "here", progress=False)
    there, summary = run_sweep(sweep, tmp_path / "dask", dask="local:2", progress=False)
    assert summary["chunks_run"] == 4
    pd.testing.assert_frame_equal(here.variants, there.variants)
    pd.testing.assert_frame_equal(here.poincare, there.poincare)
    # the run's pace is kept under the cluster (its workers' hosts and threads), for the
    # next run on it (ensemble.study.pace.load_cluster_pace)
    import json

    from ensemble.study.pace import cache_dir

    kept = json.loads((cache_dir() / "pace.json").read_text())
    assert any(k.startswith("dask: ") and k.endswith("| tiny") for k in kept), list(kept)


def test_bad_sweep_fails_before_running(tmp_path):
    bad = Path(tmp_path) / "bad.toml"
    bad.write_text("[axes]\ngamma = [1.0, -2.0]\n")
    p = _cli("run", str(bad), "--out", str(tmp_path / "x"), "--quiet")
    log = p.communicate(timeout=120)[0]
    assert p.returncode == 2 and "(variant_id 1), column 'gamma'" in log, log
    assert not (tmp_path / "x").exists()


def test_temporaries_of_dead_writers_are_removed(tmp_path):
    """A killed run's half-written ``.<name>.<pid>.tmp`` goes at the next run's start; a live
    writer's stays."""
    from ensemble.study.store import RunDir

    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    run = RunDir(tmp_path / "run")
    run.chunks.mkdir(parents=True)
    left = run.chunks / f".c00003-ab12.poincare.parquet.{dead.pid}.tmp"
    live = run.chunks / f".c00004-ab12.poincare.parquet.{os.getpid()}.tmp"
    top = run.out / f".variants.parquet.{dead.pid}.tmp"
    for f in (left, live, top):
        f.write_bytes(b"half")
    run.prepare("name = 'x'\n")
    assert not left.exists() and not top.exists() and live.exists()


def test_sweeps_in_a_shared_pool_use_one_set_of_workers(tmp_path):
    """``shared_pool`` (what ``rotor-ensemble run`` opens around its sweeps): the second
    sweep runs on the first one's worker processes, which end with the block, and each
    sweep's tables are those of a run with workers of its own."""
    from ensemble.study import runner, workers
    from ensemble.study.sweep import load_sweep

    other = tmp_path / "other.toml"
    other.write_text(TINY.format(gammas="4.5, 5.0", transient=4).replace('"tiny"', '"other"'))
    sweeps = [load_sweep(str(_write(tmp_path))), load_sweep(str(other))]
    alone = [runner.run_sweep(s, tmp_path / f"alone_{s.name}", progress=False)[0]
             for s in sweeps]
    pids, shared = [], []
    with workers.shared_pool():
        for s in sweeps:
            shared.append(runner.run_sweep(s, tmp_path / f"shared_{s.name}", progress=False)[0])
            pids.append(sorted(workers._SHARED["pool"][1]._processes))
    assert len(pids[0]) == 2 and pids[1] == pids[0]
    assert "pool" not in workers._SHARED and not any(_alive(p) for p in pids[0])
    for a, b in zip(alone, shared, strict=True):
        pd.testing.assert_frame_equal(a.variants, b.variants)
        pd.testing.assert_frame_equal(a.poincare, b.poincare)


def _cmdline(pid: int) -> bytes:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return b""


def test_forked_workers_give_the_tables_of_one_process(tmp_path):
    """A run's process without a Taichi runtime forks its workers (with one, it spawns
    them): the CLI's workers are copies of it, not fresh interpreters, and its tables are
    those of the same sweep run in one process."""
    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import load_sweep

    code = ("from ensemble.study.workers import start_method; print(start_method()); "
            "from ensemble.kernels.runtime import ensure_init; ensure_init('cpu', 1); "
            "print(start_method())")
    said = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120).stdout.split()
    assert [w for w in said if w in ("fork", "spawn")] == ["fork", "spawn"]
    sweep = _write(tmp_path)
    proc = _cli("run", str(sweep), "--out", str(tmp_path / "cli"), "--quiet", "--no-report")
    seen: dict[int, bytes] = {}
    while proc.poll() is None:
        for w in _children(proc.pid):
            seen[w] = seen.get(w) or _cmdline(w)
        time.sleep(0.05)
    assert proc.returncode == 0, proc.stdout.read()
    workers = [c for c in seen.values() if c]
    assert workers and all(b"spawn_main" not in c and b"ensemble.cli" in c for c in workers)
    alone, _ = run_sweep(load_sweep(str(sweep)), tmp_path / "alone", progress=False, workers=1)
    forked = load_run(tmp_path / "cli")
    for name in ("variants", "poincare", "peaks"):
        pd.testing.assert_frame_equal(getattr(alone, name), getattr(forked, name))
