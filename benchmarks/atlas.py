"""Wall time, CPU share and peak memory of the ``atlas_gamma_kappa`` sweep, end to end.

    python benchmarks/atlas.py [--sweep atlas_gamma_kappa] [--keep DIR] [--dask ADDR]

Runs ``rotor-ensemble run <sweep> --out <fresh folder>`` in a child process (the command a
user types: integration, labelling at the default resolution of the label issue, writing
and the report, with the sweep file's own settings) and measures it from outside with
``os.wait4``: wall time and CPU time of the child and of the processes it waited for (user +
system; its worker processes are counted when it reaps them). The CPU share is CPU time /
wall time (200 % = both cores of this machine busy throughout). Peak memory is the largest
sum of the resident sets of the child and all its descendants (the worker processes), read
from /proc every 0.2 s.

The last line reads ``RESULT atlas_wall_s=<s> variants=<n> cpu_share=<%> peak_mb=<MB>``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pandas as pd


def _tree_rss_mb(pid: int) -> float:
    """Resident memory (MB) of process pid and all its descendants (Linux /proc)."""
    total, todo = 0.0, [pid]
    while todo:
        p = todo.pop()
        try:
            with open(f"/proc/{p}/status") as fh:
                for line in fh:
                    if line.startswith("VmRSS:"):
                        total += float(line.split()[1]) / 1024
            for task in os.listdir(f"/proc/{p}/task"):
                with open(f"/proc/{p}/task/{task}/children") as fh:
                    todo += [int(c) for c in fh.read().split()]
        except (OSError, ValueError):
            continue
    return total


class PeakMemory(threading.Thread):
    """Samples the process tree's resident memory until stopped; ``peak_mb`` the largest."""

    def __init__(self, pid: int, every_s: float = 0.2):
        super().__init__(daemon=True)
        self.pid, self.every_s, self.peak_mb = pid, every_s, 0.0
        self.halt = threading.Event()

    def run(self) -> None:
        while not self.halt.wait(self.every_s):
            self.peak_mb = max(self.peak_mb, _tree_rss_mb(self.pid))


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
        memory = PeakMemory(proc.pid)
        memory.start()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        memory.halt.set()
        rc = os.waitstatus_to_exitcode(status)
        if rc != 0:
            print(f"rotor-ensemble run exited with {rc}", file=sys.stderr)
            return rc
        cpu = usage.ru_utime + usage.ru_stime
        variants = len(pd.read_parquet(out / "variants.parquet", columns=["variant_id"]))
    peak_mb = max(memory.peak_mb, usage.ru_maxrss / 1024)
    print(f"{variants} variants in {wall:.1f} s wall, {cpu:.1f} s CPU "
          f"({100 * cpu / wall:.0f} % of one core), peak memory {peak_mb:.0f} MB "
          f"(all its processes; the largest one alone {usage.ru_maxrss / 1024:.0f} MB) "
          f"({os.cpu_count()} cores)")
    print(f"RESULT atlas_wall_s={wall:.1f} variants={variants} cpu_share={100 * cpu / wall:.0f}"
          f" peak_mb={peak_mb:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
