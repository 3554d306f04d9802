"""``rotor-ensemble run``: run sweep files into a run folder, then write the report."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "run one or more sweep files (or built-in sweeps by name) into --out"


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..study.sweep import builtin_sweeps

    p.add_argument("sweeps", nargs="+", metavar="SWEEP",
                   help="sweep file(s), or built-in names: "
                        + ", ".join(sorted(builtin_sweeps())))
    p.add_argument("--out", required=True, metavar="DIR",
                   help="run folder (with several sweeps: one sub-folder per sweep)")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="send chunks to a Dask scheduler at ADDRESS, or 'local:N' for a local "
                        "cluster of N worker processes (default: this process)")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes on this machine (default: one per core; 1: this "
                        "process alone)")
    p.add_argument("--threads", type=int, default=None,
                   help="Taichi CPU threads per process (default: cores / workers)")
    p.add_argument("--chunk-size", type=int, default=None, metavar="N",
                   help="variants per chunk (default: the sweep file's)")
    p.add_argument("--no-report", action="store_true", help="tables only, no figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..study.store import check_out_dir
    from ..study.sweep import load_sweep
    from ..study.workers import shared_pool

    out = check_out_dir(args.out)
    sweeps = [load_sweep(s) for s in args.sweeps]  # every file checked before any runs
    with shared_pool():  # the sweeps' worker processes are started once
        reported = _run_all(args, sweeps, out)
    if len(reported) > 1:
        from ..report import write_parent_index

        print(f"report of all sweeps: {write_parent_index(out, reported)}")
    return 0


class _Reports:
    """The reports of a run's sweeps: every sweep's but the last is drawn in one
    background process while the next sweeps integrate (the worker processes leave
    the cores idle while this process draws); the last one by this process and the
    background process together, when nothing else is left to run (``ensemble.report.
    Claims``). ``close`` prints their lines in the sweeps' order."""

    def __init__(self):
        self.pool = None
        self.pending: list = []

    def _background(self):
        if self.pool is None:
            from ..study.workers import process_pool

            self.pool = process_pool(1)
        return self.pool

    def write(self, target: Path, tables, last: bool) -> None:
        from ..report import write_report_one_thread, write_report_with

        if not last:
            self.pending.append(self._background().submit(write_report_one_thread, target,
                                                          tables))
            return
        self.pending.append(write_report_with(self._background(), target, tables))

    def close(self, failed: bool = False) -> None:
        try:
            if not failed:
                for p in self.pending:
                    print(f"  report: {p if isinstance(p, Path) else p.result()}")
        finally:
            if self.pool is not None:
                self.pool.shutdown(cancel_futures=failed)


def _run_all(args: argparse.Namespace, sweeps: list, out: Path) -> list[str]:
    """Run and report each sweep; the names of those with a report of their own."""
    reports = _Reports()
    try:
        reported = _run_sweeps(args, sweeps, out, reports)
    except BaseException:
        reports.close(failed=True)
        raise
    reports.close()
    return reported


def _run_sweeps(args: argparse.Namespace, sweeps: list, out: Path, reports) -> list[str]:
    from ..study.runner import run_sweep
    from ..study.summary import print_summary

    reported = []
    for i, sw in enumerate(sweeps):
        if args.chunk_size:
            sw.chunk_size = args.chunk_size
        target = out / sw.name if len(sweeps) > 1 else out
        levels = sw.refine.levels if sw.refine else 0
        size = (f"{len(sw):,} coarse variants, refined to {levels} level{'s' * (levels > 1)}"
                if sw.refine else f"at most {len(sw):,} variants, the design grown in waves"
                if sw.design is not None and sw.design.grows else f"{len(sw):,} variants")
        print(f"{sw.name}: {sw.title} ({size}) -> {target}")
        if sw.continue_axis:
            from ..study.continuation import JUMPS_FILE, print_jumps, run_continuation

            if args.dask:
                print("  (a continuation runs its points one after another: in this process)")
            tables, summary = run_continuation(sw, target, progress=not args.quiet,
                                               threads=args.threads)
            print_summary(summary, target)
            print_jumps(summary["jumps"], target / JUMPS_FILE)
        else:
            tables, summary = run_sweep(sw, target, dask=args.dask, progress=not args.quiet,
                                        threads=args.threads, workers=args.workers)
            print_summary(summary, target)
        if tables is None:  # a run too large to hold: its tables stay on disk
            from ..study.contents import REPORT_MAX_VARIANTS, report_tables

            print(f"  the tables ({summary['variants']:,} variants) stay on disk and are "
                  f"read in parts (pyarrow.parquet.ParquetFile.iter_batches); no "
                  f"sensitivity or attractor table is made from them here")
            if args.no_report:
                continue
            if summary["variants"] > REPORT_MAX_VARIANTS:
                print(f"  no report: it is drawn for at most {REPORT_MAX_VARIANTS:,} variants")
                continue
            print("  its report: regime maps and counts, from the variants table alone")
            reports.write(target, report_tables(target), last=i == len(sweeps) - 1)
            reported.append(sw.name)
            continue
        if sw.design is not None:
            from ..study.sensitivity import FILE, write_sensitivity
            from .sensitivity import print_ranking

            table = write_sensitivity(target, tables)
            print(f"  sensitivity indices ({sw.design.method}): {target / FILE}")
            print_ranking(table)
        if not args.no_report:
            reports.write(target, tables, last=i == len(sweeps) - 1)
            reported.append(sw.name)
    return reported
