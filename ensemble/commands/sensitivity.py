"""``rotor-ensemble sensitivity``: Sobol / Morris / RBD-FAST indices of a sampled run."""

from __future__ import annotations

import argparse

HELP = "sensitivity indices of a run of a sampled design (writes DIR/sensitivity.parquet)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", metavar="DIR", help="a run folder of a sweep with a [design]")
    p.add_argument("--no-report", action="store_true", help="the table only, no figures")


def run(args: argparse.Namespace) -> int:
    from ..study.sensitivity import FILE, write_sensitivity
    from ..study.store import load_run

    tables = load_run(args.run_dir)
    table = write_sensitivity(args.run_dir, tables)
    print(f"{args.run_dir}/{FILE}: {len(table)} rows")
    print_ranking(table)
    if not args.no_report:
        from ..report import write_report

        print(f"report: {write_report(args.run_dir, tables)}")
    return 0


def print_ranking(table) -> None:
    """The parameters of each output in each group, most influential first, by their
    trusted indices only (``ensemble.analysis.sensitivity.ranking``); an output without
    one says why."""
    from ..analysis.sensitivity import group_keys, ranking

    groups = group_keys(table)
    for gkey, g in table.groupby(groups, sort=True) if groups else [((), table)]:
        gkey = gkey if isinstance(gkey, tuple) else (gkey,)
        print("  " + ", ".join(f"{k} = {v}" for k, v in zip(groups, gkey, strict=True))
              + " (trusted indices only; by ST, or by PAWN for 0/1 and heavy-tailed outputs):")
        for out, o in g.groupby("output", sort=False):
            ranked = ranking(o, out)
            text = (f"{ranked.name} " + ", ".join(f"{p} {v:.2f}" for p, v in ranked.items())
                    if len(ranked) else "")
            notes = o.set_index("parameter").get("trust_note")
            if not text:
                first = [n for n in (notes if notes is not None else o.note) if n]
                text = "no trusted index" + (f" ({first[0]})" if first else
                                             f" ({o.note.iloc[0]})" if o.note.iloc[0] else "")
            elif notes is not None:  # the parameters left out, and why
                values = o.set_index("parameter")[ranked.name]
                out_of = [p for p in values.dropna().index if p not in ranked.index]
                quiet = [p for p in out_of if "no-effect" in notes[p]]
                loud = [p for p in out_of if p not in quiet and values[p] > ranked.min()]
                if loud:  # untrusted, but above a ranked one: it may lead
                    text += "; not trusted: " + ", ".join(f"{p} ({notes[p]})" for p in loud)
                if quiet:
                    text += "; no influence seen: " + ", ".join(quiet)
            print(f"    {out:<22} {text}")
