"""``rotor-ensemble inspect``: one variant of a run re-run alone, with its histories."""

from __future__ import annotations

import argparse

HELP = "re-run one variant of a run folder alone with its time histories (for the atlas)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder written by 'run'")
    p.add_argument("--variant", type=int, required=True, metavar="ID",
                   help="the variant_id to re-run (a row of DIR/variants.parquet)")
    p.add_argument("--threads", type=int, default=None, help="Taichi CPU threads")


def run(args: argparse.Namespace) -> int:
    from ..explorer.inspect import inspect_variant

    r = inspect_variant(args.run_dir, args.variant, threads=args.threads)
    print(f"variant {r.variant_id}: tables with its histories in {r.folder}")
    if r.same_bits is True:
        print("  its Poincare samples equal the run's, bit for bit")
    elif r.same_bits is False:
        print("  warning: its Poincare samples differ from the run's (the run folder was "
              "written by another version or settings)")
    if r.detail_file is not None:
        print(f"  atlas detail written anew ({r.detail_file}): reload atlas.html")
    return 0
