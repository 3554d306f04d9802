"""``rotor-ensemble calibrate``: fit a rotor's open values to a published regime table."""

from __future__ import annotations

import argparse

HELP = ("calibrate a rotor to a published regime table (a calibration file, or a built-in "
        "name) into --out")


def add_arguments(p: argparse.ArgumentParser) -> None:
    from ..study.sweep import builtin_calibrations

    p.add_argument("calibration", metavar="CALIBRATION",
                   help="calibration file, or built-in names: "
                        + ", ".join(sorted(builtin_calibrations())))
    p.add_argument("--out", required=True, metavar="DIR", help="calibration folder")
    p.add_argument("--dask", metavar="ADDRESS",
                   help="send the waves' chunks to a Dask scheduler at ADDRESS, or 'local:N'")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="worker processes on this machine (default: one per core)")
    p.add_argument("--threads", type=int, default=None,
                   help="Taichi CPU threads per process (default: cores / workers)")
    p.add_argument("--no-rerun", action="store_true",
                   help="do not rerun the best candidate's study with its own settings")
    p.add_argument("--no-report", action="store_true", help="tables only, no figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def run(args: argparse.Namespace) -> int:
    from ..calibration.report import write_calibration_report
    from ..calibration.search import run_calibration
    from ..calibration.spec import load_calibration
    from ..calibration.target import agreement, run_labels
    from ..study.export import write_parquet
    from ..study.runner import run_sweep
    from ..study.store import check_out_dir
    from ..study.summary import print_summary
    from ..study.sweep import load_sweep
    from ..study.workers import shared_pool

    out = check_out_dir(args.out)
    cal = load_calibration(args.calibration)
    kw = dict(workers=args.workers, dask=args.dask, progress=not args.quiet,
              threads=args.threads)
    print(f"{cal.name}: {cal.title} -> {out}")
    with shared_pool():
        calibrator, summary = run_calibration(cal, out, **kw)
        files = calibrator.write_best()
        rerun = None
        if files is not None and not args.no_rerun:
            study = load_sweep(str(files[1]))
            print(f"the best candidate's study ({study.name}) with its own settings -> "
                  f"{out / 'best'}")
            tables, s = run_sweep(study, out / "best", **kw)
            print_summary(s, out / "best")
            labels = run_labels(tables.variants, calibrator.target, calibrator.swept)
            write_parquet(labels, out / "best_labels.parquet", {"calibration": cal.name})
            rerun = (tables, labels)
            if not args.no_report:
                from ..report import write_report

                print(f"  report: {write_report(out / 'best', tables)}")
    _print(summary, calibrator, rerun, agreement)
    if not args.no_report:
        print(f"report: {write_calibration_report(out, cal, summary, calibrator.swept, rerun)}")
    return 0


def _print(summary: dict, calibrator, rerun, agreement) -> None:
    print(f"\n{summary['candidates']} candidates ({summary['feasible']} meet the "
          f"constraints) in {summary['wall_s']:.1f} s")
    if "best" not in summary:
        print("  no feasible candidate was run")
        return
    print(f"  best: candidate {summary['best']}, {summary['matched']} of {summary['entries']} "
          f"clear entries in the search")
    if "matched_robust" in summary:
        print(f"  verified with the study's settings: {summary['matched_verified']} match, "
              f"{summary['matched_robust']} of them with robust labels (the same at half "
              f"the step and from a nudged start)")
    if rerun is not None:
        a = agreement(rerun[1]).iloc[0]
        print(f"  its study rerun: {int(a['matched'])} of {int(a['entries'])} "
              f"({a['agreement']:.0%})")
        miss = rerun[1][rerun[1]["clear"] & ~rerun[1]["match"]]
        for _, r in miss.iterrows():
            print(f"    resists: {r['case']} at {calibrator.swept} = "
                  f"{r[calibrator.swept]:g}: source {r['motion']}, model {r['label']}")
    for p in calibrator.cal.parameters:
        v = summary["values"][p.name]
        i = summary["identifiability"].get(p.name, {})
        shown = v if p.categorical else f"{float(v) * p.display:.4g} {p.unit}".rstrip()
        span = ("" if p.categorical or p in calibrator.cal.solved
                else f"   (equally good: {i['low'] * p.display:.4g} ... "
                     f"{i['high'] * p.display:.4g}, {i['share']:.0%} of its range"
                     f"{'' if i['identifiable'] else ': not identifiable from this target'})")
        print(f"  {p.name} = {shown}{span}")
