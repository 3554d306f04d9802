"""What one variant-step of the kernel costs in instructions and cache misses, by lanes.

    python benchmarks/instruction_counts.py [--lanes 1,2] [--launches 3]

Counts, not timings: each count is the same on any run of one host, so versions of the
kernel compare without the host's drift. For each number of lanes (``Ensemble(lanes=...)``,
``ensemble.engine.lanes``) it runs a child process twice under Valgrind's cachegrind (one
Taichi thread; L1 instruction cache 32 kB, L1 data 48 kB, last level 1 MB), once with no
timed launch and once with ``--launches`` launches of one revolution of 64 coupled
variants at gamma 2 (8 bolt stiffnesses x 8 gaps, one operator group), and divides the
difference by the variant-steps of those launches: instructions, data reads and writes,
and L1 instruction and data misses per variant-step. A first child under Valgrind fills
Taichi's offline cache, so neither counted one holds a compilation. Needs ``valgrind`` on
the PATH; each child takes minutes under it.

Last line: ``RESULT lanes=<l> instructions=<i> reads=<r> writes=<w> i1_misses=<m>
d1_misses=<d>`` for each number of lanes, ``;``-separated.
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile

CHILD = """
import sys
import numpy as np, pandas as pd
sys.path.insert(0, {root!r})
from ensemble.engine.batch import build_batch
from ensemble.engine.driver import Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.kernels import layout as L
lanes, launches = int(sys.argv[1]), int(sys.argv[2])
ens = Ensemble(settings=IntegrationSettings(), lanes=lanes, threads=1)
step = ens._stepper()
g, k, gap = np.meshgrid([2.0], np.arange(8.0), np.linspace(50e-6, 80e-6, 8), indexing="ij")
table = ens.prepare(pd.DataFrame({{"gamma": g.ravel(), "case": "coupled", "kappa": k.ravel(),
                                  "gap": gap.ravel()}}))
b = build_batch(table, ens.linear, ens.model.omega_n1, ens.model.spec.rub.direction,
                ens.decay_rate, ens.settings)
b.ipar[:, L.IPAR.acc] = 1
step(b)  # compiled (or loaded from the cache) and past the start-up
for _ in range(launches):
    step(b)
print("STEPS", int(b.steps[:len(table)].sum()) * launches)
"""
EVENTS = ("Ir", "I1mr", "ILmr", "Dr", "D1mr", "DLmr", "Dw", "D1mw", "DLmw")


def counts(script: str, lanes: int, launches: int, folder: str) -> tuple[dict, int]:
    """cachegrind's totals of one child, and the variant-steps it timed."""
    out = os.path.join(folder, f"cg.{lanes}.{launches}")
    run = subprocess.run(
        ["valgrind", "--tool=cachegrind", "--cache-sim=yes", "--I1=32768,8,64",
         "--D1=49152,12,64", "--LL=1048576,16,64", f"--cachegrind-out-file={out}",
         sys.executable, script, str(lanes), str(launches)],
        capture_output=True, text=True, check=True,
        env={**os.environ, "OPENBLAS_NUM_THREADS": "1"})
    steps = int(run.stdout.rsplit("STEPS", 1)[1].split()[0])
    with open(out) as f:
        total = next(line for line in f if line.startswith("summary:")).split()[1:]
    return dict(zip(EVENTS, map(int, total), strict=True)), steps


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--lanes", default="1,2", help="numbers of lanes to count")
    p.add_argument("--launches", type=int, default=3, help="timed launches (revolutions)")
    a = p.parse_args(argv)
    if shutil.which("valgrind") is None:
        print("valgrind is not on the PATH (Debian: apt-get install valgrind)")
        return 2
    root = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
    results = []
    with tempfile.TemporaryDirectory() as folder:
        script = os.path.join(folder, "child.py")
        with open(script, "w") as f:
            f.write(CHILD.format(root=root))
        for lanes in (int(x) for x in a.lanes.split(",")):
            # Taichi's offline cache is filled under Valgrind first: its key may differ
            # from a native run's, and neither count may hold a compilation
            counts(script, lanes, 0, folder)
            base, _ = counts(script, lanes, 0, folder)
            timed, steps = counts(script, lanes, a.launches, folder)
            per = {e: (timed[e] - base[e]) / steps for e in EVENTS}
            print(f"lanes {lanes}: per variant-step {per['Ir']:.0f} instructions, "
                  f"{per['Dr']:.0f} reads, {per['Dw']:.0f} writes, {per['I1mr']:.1f} L1 "
                  f"instruction misses, {per['D1mr'] + per['D1mw']:.1f} L1 data misses "
                  f"({steps} variant-steps counted)", flush=True)
            results.append(f"lanes={lanes} instructions={per['Ir']:.0f} reads={per['Dr']:.0f} "
                           f"writes={per['Dw']:.0f} i1_misses={per['I1mr']:.2f} "
                           f"d1_misses={per['D1mr'] + per['D1mw']:.2f}")
    print("RESULT " + "; ".join(results))
    return 0


if __name__ == "__main__":
    sys.exit(main())
