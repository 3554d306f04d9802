"""``rotor-ensemble report``: figures and an HTML index for a run folder."""

from __future__ import annotations

import argparse

HELP = "write the figures and index.html of a run folder"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder written by 'run'")


def run(args: argparse.Namespace) -> int:
    from ..figures.report import report_tables, write_report

    print(write_report(args.run_dir, report_tables(args.run_dir)))
    return 0
