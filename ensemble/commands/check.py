"""``rotor-ensemble check``: a run folder checked without running anything."""

from __future__ import annotations

import argparse

HELP = "check a run folder's chunks against their manifests and its assembled tables"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder written by 'run'")


def run(args: argparse.Namespace) -> int:
    """Exit status 0: all whole; 1: something is damaged or missing (listed)."""
    from ..study.store import check_run

    ok, bad = check_run(args.run_dir)
    for line in ok:
        print(f"  ok: {line}")
    for line in bad:
        print(f"  damaged: {line}")
    print(f"{args.run_dir}: " + ("whole" if not bad else
                                 f"{len(bad)} problem(s); running the same sweep into it again "
                                 "computes the damaged chunks anew"))
    return 1 if bad else 0
