"""``rotor-ensemble export``: the tables of a run folder as Parquet or CSV files."""

from __future__ import annotations

import argparse
from pathlib import Path

HELP = "write the tables of a run folder as parquet or csv"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder written by 'run'")
    p.add_argument("--format", choices=("parquet", "csv"), default="csv")
    p.add_argument("--to", metavar="DIR", default=None,
                   help="where to write (default: DIR/export)")
    p.add_argument("--tables", default="variants,poincare,peaks,histories",
                   help="comma-separated tables (default: all four)")


def run(args: argparse.Namespace) -> int:
    from ..study.export import write_csv, write_parquet
    from ..study.store import TABLES, load_run

    tables = load_run(args.run_dir)
    to = Path(args.to) if args.to else Path(args.run_dir) / "export"
    to.mkdir(parents=True, exist_ok=True)
    wanted = [t.strip() for t in args.tables.split(",")]
    bad = [t for t in wanted if t not in TABLES]
    if bad:
        raise SystemExit(f"rotor-ensemble export: error: --tables {bad[0]!r}; allowed "
                         f"{', '.join(TABLES)}")
    write = write_csv if args.format == "csv" else write_parquet
    for name in wanted:
        path = write(getattr(tables, name), to / f"{name}.{args.format}", tables.meta)
        print(f"{path} ({len(getattr(tables, name))} rows)")
    return 0
