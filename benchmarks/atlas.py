"""Wall time, CPU share and peak memory of the ``atlas_gamma_kappa`` sweep, end to end.

    python benchmarks/atlas.py [--sweep atlas_gamma_kappa] [--keep DIR] [--dask ADDR]

Runs ``rotor-ensemble run <sweep> --out <fresh folder>`` in a child process (the command a
user types: integration, labelling at the default resolution of the label issue, writing
and the report, with the sweep file's own settings) and measures it from outside with
``os.wait4``: wall time, CPU time of the child and of the processes it waited for (user +
system; worker processes it starts are counted when it reaps them), and the child's peak
resident memory. The CPU share is CPU time / wall time (200 % = both cores of this machine
busy throughout).

The last line reads ``RESULT atlas_wall_s=<s> variants=<n> cpu_share=<%> peak_mb=<MB>``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sweep", default="atlas_gamma_kappa", help="sweep name or file")
    p.add_argument("--keep", default=None, help="run folder to keep (default: a temporary one)")
    p.add_argument("--dask", default=None, help="passed on to rotor-ensemble run --dask")
    a = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(a.keep) if a.keep else Path(tmp) / "run"
        if out.exists() and any(out.iterdir()):
            raise SystemExit(f"--keep {out}: not empty (the benchmark times a fresh run)")
        cmd = [sys.executable, "-m", "ensemble.cli", "run", a.sweep, "--out", str(out)]
        if a.dask:
            cmd += ["--dask", a.dask]
        print("running: " + " ".join(cmd), flush=True)
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd)
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        rc = os.waitstatus_to_exitcode(status)
        if rc != 0:
            print(f"rotor-ensemble run exited with {rc}", file=sys.stderr)
            return rc
        cpu = usage.ru_utime + usage.ru_stime
        variants = len(pd.read_parquet(out / "variants.parquet", columns=["variant_id"]))
    peak_mb = usage.ru_maxrss / 1024
    print(f"{variants} variants in {wall:.1f} s wall, {cpu:.1f} s CPU "
          f"({100 * cpu / wall:.0f} % of one core), peak memory {peak_mb:.0f} MB "
          f"({os.cpu_count()} cores)")
    print(f"RESULT atlas_wall_s={wall:.1f} variants={variants} cpu_share={100 * cpu / wall:.0f}"
          f" peak_mb={peak_mb:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
