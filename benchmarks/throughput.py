"""Throughput of the ensemble engine against a NumPy implementation of the same step.

    python benchmarks/throughput.py [--gamma 5.0] [--revs 2] [--threads N] [--quick]
                                    [--lanes-pairs 3]

Measures variant-steps per second (one Newmark-Newton step of one variant) of the Taichi
kernel for batches of 1, 100, 1000 and 4000 coupled-fault variants (rub + loosened
pedestal, the source's kappa = 4, a spread of gaps), of ``ensemble.engine.numpy_step`` (the same
reduced step vectorised over variants in NumPy) on the same batches, and of the full-order
NumPy reference (``ensemble.engine.reference``, one variant, 105 DOFs). All on this machine, in this
run, after a warm-up launch that pays for the kernel compilation. Also prints the peak
memory of the process and the wall time of one variant of the source's speed study.

The last line reads ``RESULT variant_steps_per_s=<x> numpy_ratio=<y>
atlas_variant_steps_per_s=<a> study_variant_steps_per_s=<z> dgemm_gflops=<g>
lanes2_atlas_ratio=<l1> lanes2_spread_ratio=<l2>``: x and y
for the spread batch, 1000 coupled variants with gamma spread over 0.5 ... 6 (every variant
its own operators: Taichi, the median of three revolutions, and Taichi against NumPy on the
same batch); a for the atlas batch, 1008 coupled variants at 16 speeds with 63 (kappa x
gap) values at each (63 variants a speed share their operators, as in an atlas); z for the
source's speed study run end to end as ``rotor-ensemble run`` runs it, in a fresh process
(``paper_speed``: twins and verification copies counted, labelling and writing included);
g this host's DGEMM rate on all its cores in the same run (GFLOP/s), by which rates of
different hosts are compared (the line above it scales x, a and z to a host of 120); l1
and l2 the rate with two variants a kernel thread over the rate with one
(``Ensemble(lanes=2)``, ``ensemble.engine.lanes``), on the atlas and the spread batch.
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import time

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from ensemble.engine.batch import build_batch  # noqa: E402
from ensemble.engine.driver import Ensemble  # noqa: E402
from ensemble.engine.integration import IntegrationSettings  # noqa: E402
from ensemble.engine.numpy_step import revolution as numpy_revolution  # noqa: E402
from ensemble.engine.reference import run_reference  # noqa: E402
from ensemble.kernels import layout as L  # noqa: E402
from ensemble.study.pace import dgemm_gflops  # noqa: E402


def peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def coupled_batch(ens: Ensemble, n: int, gamma):
    """n coupled variants at ``gamma`` (a number, or (low, high): spread evenly)."""
    rng = np.random.default_rng(0)
    gam = np.linspace(*gamma, n) if isinstance(gamma, tuple) else gamma
    df = pd.DataFrame({"gamma": gam, "case": "coupled", "kappa": 4.0,
                       "gap": rng.uniform(50e-6, 80e-6, n)})
    table = ens.prepare(df)
    return table, recording_batch(ens, table)


def recording_batch(ens: Ensemble, table: pd.DataFrame):
    """The batch of prepared ``table``, every variant in its window (counting)."""
    b = build_batch(table, ens.linear, ens.model.omega_n1, ens.model.spec.rub.direction,
                    ens.decay_rate, ens.settings)
    b.ipar[:, L.IPAR.acc] = 1
    return b


def time_revolutions(step, b, revs: int) -> float:
    t = time.perf_counter()
    for _ in range(revs):
        step(b)
    return time.perf_counter() - t


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--gamma", type=float, default=5.0, help="speed of the batch (default 5)")
    p.add_argument("--revs", type=int, default=2, help="revolutions timed per batch")
    p.add_argument("--threads", type=int, default=None, help="Taichi CPU threads")
    p.add_argument("--sizes", default="1,100,1000,4000", help="batch sizes")
    p.add_argument("--quick", action="store_true", help="smaller NumPy runs (for CI smoke)")
    p.add_argument("--lanes-pairs", type=int, default=3,
                   help="pairs of revolutions timed in turn, one lane and two (default 3)")
    a = p.parse_args(argv)

    ens = Ensemble(settings=IntegrationSettings(), threads=a.threads)
    taichi_step = ens._stepper()
    print(f"machine: {os.cpu_count()} cores; arch {ens.arch}; reduced size {ens.reduced.n}; "
          f"coupled fault at gamma = {a.gamma}")
    _, warm = coupled_batch(ens, 8, a.gamma)
    t = time.perf_counter()
    taichi_step(warm)
    print(f"warm-up launch (compile or cache load): {time.perf_counter() - t:.2f} s")

    sizes = [int(s) for s in a.sizes.split(",")]
    rows = []
    for n in sizes:
        table, b = coupled_batch(ens, n, a.gamma)
        steps = int(b.steps[0])
        taichi_step(b)  # settle the batch past the start-up
        el = time_revolutions(taichi_step, b, a.revs)
        rate_ti = n * steps * a.revs / el
        # NumPy step on a copy of the same state, fewer steps when the batch is large.
        _, bn = coupled_batch(ens, n, a.gamma)
        numpy_revs = 1
        bn.ipar[:, L.IPAR.steps] = steps if not a.quick else 128
        el_np = time_revolutions(numpy_revolution, bn, numpy_revs)
        rate_np = n * int(bn.ipar[0, L.IPAR.steps]) * numpy_revs / el_np
        rows.append((n, steps, rate_ti, rate_np, peak_mb()))
        print(f"batch {n:5d}: taichi {rate_ti:10.3e} variant-steps/s   numpy {rate_np:10.3e}"
              f"   ratio {rate_ti / rate_np:6.1f}   peak memory {peak_mb():7.1f} MB", flush=True)

    # Full-order reference: one variant, the same speed and steps per revolution.
    table, _ = coupled_batch(ens, 1, a.gamma)
    steps = rows[0][1]
    t = time.perf_counter()
    run_reference(ens.model, table.iloc[0], steps, 1)
    rate_ref = steps / (time.perf_counter() - t)
    print(f"full-order reference (105 DOFs, one variant): {rate_ref:10.3e} steps/s")

    # One variant of the source's speed study (coupled, gamma = 1, default settings).
    study = pd.DataFrame({"gamma": [1.0], "case": ["coupled"], "kappa": [4.0]})
    t = time.perf_counter()
    res = ens.run(study)
    el_engine = time.perf_counter() - t
    total_steps = int(res.table.steps_per_rev[0]) * int(res.table.transient_revs[0]
                                                       + res.table.record_revs[0])
    print(f"speed study, coupled, gamma = 1 ({total_steps} steps): engine {el_engine:.2f} s; "
          f"full-order reference {total_steps / rate_ref:.0f} s (from its step rate above)")

    g = dgemm_rate()
    spread, ratio = spread_batch(ens, taichi_step, a.quick)
    atlas = atlas_batch(ens, taichi_step)
    two = Ensemble(settings=IntegrationSettings(), threads=a.threads, lanes=2)
    lanes_atlas, lanes_spread = lanes_ratios(ens, two, a.lanes_pairs)
    study = study_rate(a.threads)
    g = max(g, dgemm_rate())  # (before and after: the host's speed drifts)
    f = REFERENCE_DGEMM / g
    print(f"scaled to a host with DGEMM at {REFERENCE_DGEMM:.0f} GFLOP/s (this one "
          f"{g:.0f}): spread {spread * f:.3e}, atlas {atlas * f:.3e}, study {study * f:.3e} "
          f"variant-steps/s")
    print(f"RESULT variant_steps_per_s={spread:.4g} numpy_ratio={ratio:.3g} "
          f"atlas_variant_steps_per_s={atlas:.4g} study_variant_steps_per_s={study:.4g} "
          f"dgemm_gflops={g:.4g} lanes2_atlas_ratio={lanes_atlas:.3g} "
          f"lanes2_spread_ratio={lanes_spread:.3g}")
    return 0


REFERENCE_DGEMM = 120.0  # GFLOP/s on 2 cores: the host the throughput targets are set for


def dgemm_rate() -> float:
    """This host's DGEMM rate on all its cores (GFLOP/s, the best of five)."""
    return dgemm_gflops(n=2000, repeats=5, threads=os.cpu_count() or 1)


def atlas_batch(ens: Ensemble, step, repeats: int = 3) -> float:
    """1008 coupled variants: 16 speeds (gamma 0.5 ... 6) x 9 bolt stiffnesses (kappa
    0 ... 8) x 7 gaps (50 ... 80 um), the 63 variants of a speed sharing their operators;
    Taichi, the median of ``repeats`` revolutions, each of a fresh batch past its first."""
    g, k, gap = np.meshgrid(np.linspace(0.5, 6.0, 16), np.arange(9.0),
                            np.linspace(50e-6, 80e-6, 7), indexing="ij")
    df = pd.DataFrame({"gamma": g.ravel(), "case": "coupled", "kappa": k.ravel(),
                       "gap": gap.ravel()})
    table = ens.prepare(df)
    rates = []
    for _ in range(repeats):
        b = recording_batch(ens, table)
        step(b)  # past the start-up
        rates.append(float(b.steps[:len(df)].sum()) / time_revolutions(step, b, 1))
    groups = len(np.unique(b.ipar[:len(df), L.IPAR.op]))
    rate = float(np.median(rates))
    print(f"batch  1008, 16 speeds x 63 (kappa x gap), {groups} operator groups: taichi "
          f"{rate:10.3e} variant-steps/s (median of {', '.join(f'{r:.3e}' for r in rates)})",
          flush=True)
    return rate


def spread_batch(ens: Ensemble, step, quick: bool, repeats: int = 3) -> tuple[float, float]:
    """1000 coupled variants with gamma spread over 0.5 ... 6 (each its own steps per
    revolution, so one launch waits for the slowest): Taichi (the median of ``repeats``
    revolutions, each of a fresh batch past its first revolution: this machine is noisy)
    and NumPy, one revolution."""
    rates = []
    for _ in range(repeats):
        _, b = coupled_batch(ens, 1000, (0.5, 6.0))
        step(b)  # past the start-up
        rates.append(float(b.steps[:1000].sum()) / time_revolutions(step, b, 1))
    rate_ti = float(np.median(rates))
    # NumPy, vectorised over the variants that share a step count (its loop steps a batch
    # in lock-step, so a spread batch would pay the slowest variant's steps for all).
    table, _ = coupled_batch(ens, 1000, (0.5, 6.0))
    work = el_np = 0.0
    for n_steps in np.unique(b.steps[:1000]):
        rows = table[b.steps[:1000] == n_steps]
        bn = recording_batch(ens, rows)
        if quick:
            bn.ipar[:, L.IPAR.steps] = 128
        el_np += time_revolutions(numpy_revolution, bn, 1)
        work += float(bn.ipar[:, L.IPAR.steps].sum())
    rate_np = work / el_np
    print(f"batch  1000, gamma 0.5 ... 6: taichi {rate_ti:10.3e} variant-steps/s (median of "
          f"{', '.join(f'{r:.3e}' for r in rates)})   numpy "
          f"{rate_np:10.3e}   ratio {rate_ti / rate_np:6.1f}", flush=True)
    return rate_ti, rate_ti / rate_np


def lanes_ratios(one: Ensemble, two: Ensemble, pairs: int = 3) -> tuple[float, float]:
    """Two variants a kernel thread (``Ensemble(lanes=2)``, ``ensemble.engine.lanes``)
    against one, on the atlas batch and the spread batch: revolutions timed in turn, one
    lane then two, ``pairs`` times; the median of the pairs' ratios (rate with two lanes /
    rate with one; above 1: two lanes are faster on this host)."""
    import contextlib
    import io

    steps = one._stepper(), two._stepper()
    _, warm = coupled_batch(two, 8, 5.0)
    t = time.perf_counter()
    steps[1](warm)
    print(f"two lanes: warm-up launch (compile or cache load) {time.perf_counter() - t:.2f} s")
    ratios = {"atlas": [], "spread": []}
    for _ in range(pairs):
        rate = {}
        for lanes, step in zip((1, 2), steps, strict=True):
            with contextlib.redirect_stdout(io.StringIO()):  # (the batches' own lines)
                rate["atlas", lanes] = atlas_batch(one, step, repeats=1)
                rate["spread", lanes] = spread_batch(one, step, True, repeats=1)[0]
        for k in ratios:
            ratios[k].append(rate[k, 2] / rate[k, 1])
    out = [float(np.median(ratios[k])) for k in ("atlas", "spread")]
    for k, r in zip(ratios, out, strict=True):
        print(f"two lanes / one lane, {k} batch: {r:.3f} (pairs "
              f"{', '.join(f'{x:.3f}' for x in ratios[k])})", flush=True)
    return out[0], out[1]


def study_rate(threads) -> float:
    """The source's speed study (paper_speed: 36 variants, each with its twin and two
    verification copies) run end to end as ``rotor-ensemble run`` runs it, labelling and
    writing included: ``run_sweep`` in a fresh process (this one holds a Taichi runtime, so
    its worker processes would be spawned, not forked: ``ensemble.study.runner.
    start_method``); variant-steps of every integrated copy per second of its wall time."""
    import json
    import subprocess
    import tempfile

    code = ("import json, sys\n"
            "from ensemble.study.runner import run_sweep\n"
            "from ensemble.study.sweep import load_sweep\n"
            "_, s = run_sweep(load_sweep('paper_speed'), sys.argv[1], progress=False,\n"
            "                 threads=json.loads(sys.argv[2]))\n"
            "print('SUMMARY', json.dumps({k: s[k] for k in ('variant_steps', 'wall_s')}))\n")
    root = os.path.join(os.path.dirname(__file__), "..")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (os.path.abspath(root), os.environ.get("PYTHONPATH")) if p)}
    with tempfile.TemporaryDirectory() as out:
        run = subprocess.run([sys.executable, "-c", code, out, json.dumps(threads)],
                             capture_output=True, text=True, env=env, check=True)
    s = json.loads(run.stdout.rsplit("SUMMARY", 1)[1])
    rate = s["variant_steps"] / s["wall_s"]
    print(f"speed study end to end: {s['variant_steps']:.3g} variant-steps in {s['wall_s']:.1f} s:"
          f" {rate:.3e} variant-steps/s", flush=True)
    return float(rate)


if __name__ == "__main__":
    sys.exit(main())
