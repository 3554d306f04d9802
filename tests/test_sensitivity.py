"""Sampled designs and sensitivity indices, checked on functions whose indices are known, and
a sampled sweep run end to end (killed, resumed, analysed from the command line)."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from ensemble.analysis.design import Design, Range
from ensemble.analysis.sensitivity import COLUMNS, indices
from ensemble.study.store import load_run
from ensemble.study.sweep import SweepError, load_sweep

PI = np.pi


def ishigami(x, a=7.0, b=0.1):
    return np.sin(x[:, 0]) + a * np.sin(x[:, 1]) ** 2 + b * x[:, 2] ** 4 * np.sin(x[:, 0])


def ishigami_indices(a=7.0, b=0.1):
    """Analytic S1 and ST of the Ishigami function on [-pi, pi]^3 (Sobol' & Levitan 1999)."""
    v1 = 0.5 * (1 + b * PI**4 / 5) ** 2
    v2 = a**2 / 8
    v13 = b**2 * PI**8 * (1 / 18 - 1 / 50)
    v = v1 + v2 + v13
    return np.array([v1, v2, 0.0]) / v, np.array([v1 + v13, v2, v13]) / v


def _ishigami_design(method, n, seed=2026):
    return Design(method, n, seed, tuple(Range(f"x{i}", -PI, PI) for i in (1, 2, 3)))


def test_sobol_indices_of_the_ishigami_function():
    # Saltelli sample of N = 1024 (5120 runs): each estimate within its 95 % bootstrap
    # interval of the analytic value, or within 0.05 (the tolerance).
    d = _ishigami_design("sobol", 1024)
    x = d.sample()[d.names].to_numpy()
    assert x.shape == (1024 * 5, 3)
    t = indices(d, x, ishigami(x))
    s1, st = ishigami_indices()
    for col, exact in (("S1", s1), ("ST", st)):
        err = np.abs(t[col].to_numpy() - exact)
        assert (err <= np.maximum(t[f"{col}_conf"].to_numpy(), 0.05)).all(), (col, t)
    # x3 alone does nothing (S1 = 0) but through x1 a lot (ST = 0.24): the design sees it.
    assert abs(t.S1[2]) < 0.05 and t.ST[2] > 0.15


@pytest.mark.parametrize("method", ["lhs", "random"])
def test_first_order_indices_of_the_ishigami_function_from_any_sample(method):
    d = _ishigami_design(method, 2000)
    x = d.sample()[d.names].to_numpy()
    t = indices(d, x, ishigami(x))
    s1, _ = ishigami_indices()
    err = np.abs(t.S1.to_numpy() - s1)
    assert (err <= np.maximum(t.S1_conf.to_numpy(), 0.05)).all(), t
    assert t.ST.isna().all() and t.mu_star.isna().all()  # NaN where the method gives none


def test_morris_mu_star_of_a_linear_model_is_its_coefficient_times_the_range():
    # y = 3 a - 2 b + 0.5 log10(c): every elementary effect of a parameter is its slope
    # times its range (in the design's coordinates: log10 for a log range), so mu* equals
    # that and sigma is 0.
    d = Design("morris", 20, 1, (Range("a", 0.0, 1.0), Range("b", 1.0, 3.0),
                                 Range("c", 10.0, 1000.0, "log")))
    x = d.sample()[d.names].to_numpy()
    y = 3 * x[:, 0] - 2 * x[:, 1] + 0.5 * np.log10(x[:, 2])
    t = indices(d, x, y)
    np.testing.assert_allclose(t.mu_star, [3.0 * 1, 2.0 * 2, 0.5 * 2], rtol=1e-9)
    np.testing.assert_allclose(t.sigma, 0.0, atol=1e-9)
    assert t.S1.isna().all()


def test_designs_are_reproducible_from_the_seed_and_respect_their_ranges():
    ranges = (Range("gap", 40e-6, 120e-6), Range("eps_N", 2e7, 3.2e8, "log"))
    for method in ("sobol", "morris", "lhs", "random"):
        a = Design(method, 16, 5, ranges).sample()
        b = Design(method, 16, 5, ranges).sample()
        c = Design(method, 16, 6, ranges).sample()
        pd.testing.assert_frame_equal(a, b)
        assert not np.allclose(a[["gap", "eps_N"]], c[["gap", "eps_N"]]), method
        assert list(a.design_row) == list(range(len(a))) == list(range(Design(
            method, 16, 5, ranges).rows))
        assert a.gap.between(40e-6, 120e-6).all() and a.eps_N.between(2e7, 3.2e8).all()
    # A log range is uniform in log10: half the samples below the geometric mean.
    big = Design("lhs", 4000, 1, ranges).sample()
    assert abs((big.eps_N < np.sqrt(2e7 * 3.2e8)).mean() - 0.5) < 0.02
    assert abs((big.gap < 80e-6).mean() - 0.5) < 0.02


def test_a_missing_or_constant_output_is_said_not_hidden():
    d = _ishigami_design("sobol", 16)
    x = d.sample()[d.names].to_numpy()
    y = ishigami(x)
    y[3] = np.nan
    t = indices(d, x, y)
    assert t.S1.isna().all() and "1 missing outputs" in t.note[0]
    t = indices(d, x, np.ones(len(x)))
    assert t.ST.isna().all() and "constant" in t.note[0]
    dl = _ishigami_design("lhs", 200)
    xl = dl.sample()[dl.names].to_numpy()
    yl = ishigami(xl)
    yl[:10] = np.nan  # lhs drops the rows it lacks and says so
    t = indices(dl, xl, yl)
    assert t.S1.notna().all() and (t.n_used == 190).all() and "10 missing" in t.note[0]


SAMPLED = """
name = "sampled"
cases = ["coupled"]
record = false
chunk_size = {chunk}
[axes]
gamma = [{gammas}]
[design]
method = "{method}"
n = {n}
seed = 11
[design.ranges]
gap = {{ low = 40e-6, high = 120e-6 }}
eps_N = {{ low = 2e7, high = 3.2e8, scale = "log" }}
[settings]
transient_revs = {transient}
record_revs = 16
settle_factor = 1.0
"""


def _sampled(tmp_path, method="morris", n=2, gammas="1.0", transient=120, chunk=1):
    p = tmp_path / "sampled.toml"
    p.write_text(SAMPLED.format(method=method, n=n, gammas=gammas, transient=transient,
                                chunk=chunk))
    return p


def test_a_sampled_sweep_repeats_its_design_at_every_axis_value(tmp_path):
    sw = load_sweep(str(_sampled(tmp_path, "sobol", 4, "1.0, 3.0")))
    v = sw.variants
    assert len(v) == 2 * 4 * (2 + 2)  # gammas x N (D + 2)
    for _, g in v.groupby("gamma"):
        assert list(g.design_row) == list(range(16))
    a, b = (g.reset_index(drop=True) for _, g in v.groupby("gamma"))
    pd.testing.assert_frame_equal(a[["gap", "eps_N"]], b[["gap", "eps_N"]])
    assert sw.design.to_dict()["ranges"]["eps_N"]["scale"] == "log"


@pytest.mark.parametrize("edit, message", [
    (('method = "sobol"', 'method = "fast"'), "[design].method: 'fast'; allowed sobol"),
    (("n = 4", "n = 6"), "[design].n: 6; a Sobol design needs a power of 2"),
    (("low = 40e-6, high = 120e-6", "low = 120e-6, high = 40e-6"),
     "[design.ranges].gap: need finite low < high"),
    (("low = 2e7", "low = 0.0"), "[design.ranges].eps_N: a log range needs low > 0"),
    (("gap = {", "gapp = {"), "[design.ranges].gapp: not a numeric variant parameter"),
    (("[axes]\ngamma", "[axes]\ngap = [5e-5]\ngamma"),
     "[design.ranges].gap: also given in [axes]"),
    (("chunk_size", "starts = 2\nchunk_size"), "starts: a sampled design takes one start"),
])
def test_bad_designs_are_refused_with_the_key_named(tmp_path, edit, message):
    p = _sampled(tmp_path, "sobol", 4)
    p.write_text(p.read_text().replace(*edit))
    with pytest.raises(SweepError) as err:
        load_sweep(str(p))
    assert message in str(err.value) and "line " in str(err.value), str(err.value)


def _cli(*args):
    return subprocess.Popen([sys.executable, "-m", "ensemble.cli", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)


def test_a_killed_sampled_sweep_resumes_and_gives_its_indices(tmp_path):
    # Morris, 2 trajectories over gap and eps_N at gamma = 1: 6 runs, one chunk each.
    sweep = _sampled(tmp_path)
    out = tmp_path / "run"
    proc = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
    deadline = time.time() + 120
    while time.time() < deadline and not list((out / "chunks").glob("*.variants.parquet")):
        time.sleep(0.01)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(list((out / "chunks").glob("*.variants.parquet")))
    assert 1 <= done < 6, "the kill should land mid-run"
    again = _cli("run", str(sweep), "--out", str(out), "--quiet", "--no-report")
    log = again.communicate(timeout=300)[0]
    assert again.returncode == 0 and f"{6 - done} run now, {done} already done" in log, log
    v = load_run(out).variants
    assert sorted(v.design_row) == list(range(6))
    assert "sensitivity indices (morris)" in log and "pp_y23_um" in log
    s = pd.read_parquet(out / "sensitivity.parquet")
    assert COLUMNS[:9] == [c for c in s.columns if c in COLUMNS][:9]
    assert set(s.parameter) == {"gap", "eps_N"} and (s.method == "morris").all()
    assert {"pp_y23_um", "contact_fraction", "max_normal_force_N", "liftoff_fraction",
            "lyapunov_per_rev", "periodic", "rubs"} <= set(s.output)
    # The gap decides the rub at resonance: its mu* on the contact fraction is the larger.
    cf = s[s.output == "contact_fraction"].set_index("parameter").mu_star
    assert cf["gap"] > cf["eps_N"], s
    # The command reads the run folder back and writes the figures.
    rep = _cli("sensitivity", str(out))
    log = rep.communicate(timeout=300)[0]
    assert rep.returncode == 0, log
    html = (out / "index.html").read_text()
    for name in ("sensitivity_bars_coupled_gamma1.png", "sensitivity_morris_coupled_gamma1.png",
                 "sensitivity_scatter_coupled_gamma1.png"):
        assert (out / "figures" / name).exists() and name in html


def test_the_sensitivity_command_refuses_a_folder_that_is_no_run(tmp_path):
    p = _cli("sensitivity", str(tmp_path / "nothing"))
    assert p.wait(timeout=120) == 2
    assert "no variants.parquet" in p.stdout.read()
