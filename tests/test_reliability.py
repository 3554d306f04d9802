"""Nothing lost, whatever fails: a chunk cut short, a second run into a held folder, a full
disk, a Dask worker or the run's own process killed mid-run, and inputs that must get a
named error before anything runs."""

import errno
import json
import os
import signal
import socket
import subprocess
import sys
import time

import pandas as pd
import pytest
from test_runner import TINY  # the tiny sweep of the run folder's tests (chunks of 1)

from ensemble.cli import main
from ensemble.study.store import load_run

# Eight variants at gamma = 1 (about 0.3 s each): long enough to be caught mid-run.
SLOW = ", ".join(["1.0", "1.05", "1.1", "1.15"])


def _sweep(tmp_path, gammas="5.5, 6.0", transient=5, name="tiny.toml"):
    p = tmp_path / name
    p.write_text(TINY.format(gammas=gammas, transient=transient))
    return p


def _cli(*args):
    return subprocess.Popen([sys.executable, "-m", "ensemble.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def _wait_for(cond, timeout=120.0, every=0.02):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if cond():
            return True
        time.sleep(every)
    return False


def _run(sweep, out, *extra) -> int:
    return main(["run", str(sweep), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-report", *extra])


def test_a_damaged_chunk_is_found_named_and_computed_again(tmp_path, capsys, taichi_cpu):
    sweep, out = _sweep(tmp_path), tmp_path / "run"
    assert _run(sweep, out) == 0
    before = load_run(out)
    capsys.readouterr()
    assert main(["check", str(out)]) == 0
    assert "4 of 4 chunks whole" in capsys.readouterr().out
    # one chunk's Poincare file cut short, as a full disk or an interrupted copy leaves it
    victim = sorted((out / "chunks").glob("c00002-*.poincare.parquet"))[0]
    victim.write_bytes(victim.read_bytes()[: victim.stat().st_size // 2])
    assert main(["check", str(out)]) == 1
    printed = capsys.readouterr().out
    assert "3 of 4 chunks whole" in printed and "chunk 2 (" in printed
    assert "poincare table: checksum differs" in printed
    assert _run(sweep, out) == 0
    captured = capsys.readouterr()
    assert f"chunk 2 ({victim.name.split('.')[0]}) is damaged" in captured.err
    assert "1 run now, 3 already done" in captured.out
    after = load_run(out)
    pd.testing.assert_frame_equal(after.variants, before.variants)
    pd.testing.assert_frame_equal(after.poincare, before.poincare)
    assert main(["check", str(out)]) == 0


def test_a_second_run_is_refused_while_the_first_holds_the_folder(tmp_path, capsys,
                                                                 taichi_cpu):
    sweep, out = _sweep(tmp_path, SLOW, transient=120), tmp_path / "run"
    lock = out / ".run.lock"
    first = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")

    def holds() -> bool:  # the lock names the first run once it holds it
        try:
            return json.loads(lock.read_text()).get("pid") == first.pid
        except (OSError, ValueError):
            return False

    try:
        assert _wait_for(holds), "the first run never took the folder"
        assert main(["run", str(sweep), "--out", str(out), "--quiet", "--no-report"]) == 2
        err = capsys.readouterr().err
        assert f"is held by pid {first.pid} on {socket.gethostname()}" in err, err
        assert "one run per folder" in err
        assert main(["check", str(out)]) in (0, 1)
        assert "a run holds the folder now" in capsys.readouterr().out
    finally:
        first.kill()
        first.wait()
    killed = {"pid": first.pid, "host": socket.gethostname(), "started": "then"}
    # a lock naming another host is never taken over: its flock may not be seen from here
    lock.write_text(json.dumps({**killed, "host": "elsewhere"}))
    assert main(["run", str(sweep), "--out", str(out), "--quiet", "--no-report"]) == 2
    assert "on elsewhere, running since then, another host" in capsys.readouterr().err
    # the killed run's lock (the kernel dropped its flock) is taken over; the run completes
    lock.write_text(json.dumps(killed))
    assert _run(sweep, out) == 0
    captured = capsys.readouterr()
    assert f"held by pid {first.pid}, which is gone" in captured.err
    assert sorted(load_run(out).variants.variant_id) == list(range(8))
    assert not lock.exists()  # released at the end
    # an empty lock (a run killed as it took the folder) blocks nothing
    lock.write_text("")
    assert _run(sweep, out) == 0
    assert "0 run now, 8 already done" in capsys.readouterr().out


def test_a_forked_worker_does_not_hold_its_run_s_folder(tmp_path):
    """A worker forked from a run (``ensemble.study.workers``) closes its copy of the run
    lock: a killed run's folder is free at once, even while a worker it forked is still
    busy, so the resume that follows is not refused."""
    from ensemble.study.store import RunLock, lock_held

    lock = RunLock(tmp_path)
    lock.acquire()
    ready, started = os.pipe()
    child = os.fork()
    if child == 0:  # the worker: alive well past the run's end
        os.write(started, b"1")  # (after the fork's handlers have run in it)
        time.sleep(3.0)
        os._exit(0)
    try:
        assert os.read(ready, 1) == b"1"
        assert lock_held(tmp_path)
        os.close(lock.fd)  # the run dies (its descriptor closed, the lock file left)
        lock.fd = None
        assert not lock_held(tmp_path), "the forked child still holds the run's lock"
        again = RunLock(tmp_path)
        again.acquire()  # a resumed run takes the folder while the child lives
        again.release()
    finally:
        os.kill(child, signal.SIGKILL)
        os.waitpid(child, 0)
        os.close(ready)
        os.close(started)


def test_a_full_disk_stops_the_run_with_a_named_error_and_the_resume_completes(
        tmp_path, capsys, monkeypatch, taichi_cpu):
    from ensemble.study import store

    sweep = _sweep(tmp_path)
    assert _run(sweep, tmp_path / "whole") == 0
    write = store.write_parquet

    def full_at_chunk_1(df, path, meta):
        """Chunk 1's variants file: half of it reaches the disk, then the disk is full (a
        writer that is not atomic: the resume must not trust it)."""
        out = write(df, path, meta)
        if path.name.startswith("c00001-") and ".variants." in path.name:
            path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))
        return out

    monkeypatch.setattr(store, "write_parquet", full_at_chunk_1)
    out = tmp_path / "run"
    capsys.readouterr()
    assert _run(sweep, out) == 2
    err = capsys.readouterr().err
    assert "the disk is full (writing chunk 1: No space left on device)" in err, err
    assert "run the same command again to resume" in err
    chunks = out / "chunks"
    assert len(list(chunks.glob("c00000-*.done.json"))) == 1
    assert not list(chunks.glob("c00001-*.done.json"))  # half written: no manifest
    assert main(["check", str(out)]) == 1
    assert "chunk 1 (" in capsys.readouterr().out
    monkeypatch.setattr(store, "write_parquet", write)  # space is back
    assert _run(sweep, out) == 0
    captured = capsys.readouterr()
    assert "chunk 1 (" in captured.err and "is damaged" in captured.err
    assert "3 run now, 1 already done" in captured.out
    pd.testing.assert_frame_equal(load_run(out).variants, load_run(tmp_path / "whole").variants)
    assert main(["check", str(out)]) == 0


def test_check_reads_every_chunk_number_and_sets_earlier_sweeps_aside(tmp_path, capsys,
                                                                      taichi_cpu):
    sweep, out = _sweep(tmp_path), tmp_path / "run"
    assert _run(sweep, out) == 0
    chunks = out / "chunks"
    for name in ("c123456-0123456789abcdef", "c00001-fedcba9876543210"):  # not the run's
        for f in chunks.glob("c00000-*"):
            (chunks / f.name.replace(f.name.split(".")[0], name)).write_bytes(f.read_bytes())
    capsys.readouterr()
    assert main(["check", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "2 chunk(s) of an earlier sweep" in printed and "4 of 4 chunks whole" in printed


def test_bad_outputs_and_axis_values_get_named_errors_before_anything_runs(tmp_path, capsys):
    sweep = _sweep(tmp_path)
    afile = tmp_path / "afile"
    afile.write_text("")
    assert main(["run", str(sweep), "--out", str(afile)]) == 2
    assert f"--out {afile} is an existing file; allowed a folder" in capsys.readouterr().err
    assert main(["run", str(sweep), "--out", str(afile / "sub")]) == 2
    assert f"lies under the file {afile}" in capsys.readouterr().err
    bad = tmp_path / "bad.toml"
    bad.write_text(TINY.format(gammas='"fast", 2.0', transient=5))
    assert main(["run", str(bad), "--out", str(tmp_path / "x")]) == 2
    err = capsys.readouterr().err
    assert "[axes].gamma: 'fast' is not a number" in err and "line 9:" in err, err
    assert not (tmp_path / "x").exists()


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")
def test_a_killed_dask_worker_or_client_loses_nothing(tmp_path, taichi_cpu):
    """On a local scheduler with two single-thread worker processes: a worker killed
    (SIGKILL) mid-run costs only its tasks in flight; the run's own process killed and
    started again against the same scheduler resumes. Every variant appears exactly once,
    with the numbers of an undisturbed run in this process, bit for bit."""
    from dask.distributed import Client, LocalCluster

    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import load_sweep

    sweep = _sweep(tmp_path, SLOW, transient=120)
    here, _ = run_sweep(load_sweep(str(sweep)), tmp_path / "here", progress=False, workers=1)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        for case, out in (("worker", tmp_path / "w"), ("client", tmp_path / "c")):
            run = _cli("run", str(sweep), "--out", str(out), "--dask", cluster.scheduler_address,
                       "--quiet", "--no-report")
            written = lambda out=out: list((out / "chunks").glob("*.done.json"))  # noqa: E731
            if not _wait_for(written, timeout=300):  # (the run's own words, if it failed)
                run.kill()
                raise AssertionError(f"no chunk was written: {run.communicate()[0][-4000:]}")
            assert not (out / "variants.parquet").exists(), "the kill should land mid-run"
            if case == "worker":
                pid = next(iter(client.run(os.getpid).values()))
                os.kill(pid, signal.SIGKILL)
            else:
                run.kill()
                run.wait()
                run = _cli("run", str(sweep), "--out", str(out), "--dask",
                           cluster.scheduler_address, "--quiet", "--no-report")
            log = run.communicate(timeout=600)[0]
            assert run.returncode == 0, log
            t = load_run(out)
            assert sorted(t.variants.variant_id) == list(range(8)), case
            pd.testing.assert_frame_equal(t.variants[here.variants.columns], here.variants)
            pd.testing.assert_frame_equal(t.poincare, here.poincare)
