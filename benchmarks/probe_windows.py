"""Do probe windows change what the user reads? A sample of a sweep run twice, with the
planned transient only (``converged_tol = None``, ``early_stop = False``) and with probe
windows (the default: a converged probe, or two steady windows, ends the transient), its
labels, periods and amplitudes compared, and the work each took.

    python benchmarks/probe_windows.py [--sweep atlas_gamma_kappa] [--sample 120]
        [--where "kappa <= 8"] [--seed 3] [--threads 2]

For every sampled variant: the whole-state label, the two node labels, the period and
pp at the rub node; the variants recorded early (``transient_converged``) are where a
difference could come from, so their count, their transient and the largest relative pp
change among them are printed; the variant-steps integrated by each run (steps per
revolution x (transient + record), each copy once: twins and verification copies
follow their variant) and the wall times; then a line
``RESULT labels_equal=<n>/<N> early=<n> pp_change_max=<x> work_ratio=<x>``. Measured in
this run on this machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numpy as np

from ensemble.engine.driver import Ensemble
from ensemble.study.sweep import load_sweep
from ensemble.study.tables import analyse
from ensemble.study.workers import natural_frequencies


def _run(sweep, rows, change, threads):
    ens = Ensemble(sweep.rotor, dataclasses.replace(sweep.settings, **change),
                   threads=threads)
    t = time.perf_counter()
    tab = analyse(ens.run(rows), natural_hz=natural_frequencies(ens)).variants
    return tab.set_index("variant_id"), time.perf_counter() - t


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sweep", default="atlas_gamma_kappa")
    p.add_argument("--where", default=None, help="pandas query on the sweep's rows")
    p.add_argument("--sample", type=int, default=120)
    p.add_argument("--seed", type=int, default=3)
    p.add_argument("--threads", type=int, default=2)
    a = p.parse_args(argv)
    sweep = load_sweep(a.sweep)
    rows = sweep.variants if a.where is None else sweep.variants.query(a.where)
    rows = rows.sample(min(a.sample, len(rows)), random_state=a.seed).sort_values("variant_id")
    planned, t_planned = _run(sweep, rows, dict(converged_tol=None, early_stop=False),
                              a.threads)
    probed, t_probed = _run(sweep, rows, {}, a.threads)
    probed = probed.loc[planned.index]
    nodes = (planned.rub_node.iloc[0], planned.pedestal_bearing_node.iloc[0])
    labels = ["motion", *(f"motion_y{n}" for n in nodes)]
    pp = [c for c in planned.columns if c.startswith("pp_") and c.endswith("_m")][0]
    same = np.ones(len(planned), dtype=bool)
    for c in [*labels, "period"]:
        both_na = planned[c].isna() & probed[c].isna()
        eq = ((planned[c] == probed[c]).fillna(False).astype(bool) | both_na).to_numpy(bool)
        print(f"{c}: equal {int(eq.sum())}/{len(eq)}")
        same &= eq
    early = probed.transient_converged.to_numpy(bool)
    change = np.abs(probed[pp] / planned[pp] - 1).to_numpy()
    work = {name: float((t.steps_per_rev * (t.transient_revs + t.record_revs)).sum())
            for name, t in (("planned", planned), ("probed", probed))}
    print(f"{len(planned)} variants of {a.sweep}{f' ({a.where})' if a.where else ''}; "
          f"recorded early: {int(early.sum())} (their transient median "
          f"{np.median(probed.transient_revs[early]) if early.any() else np.nan:.0f} revs, "
          f"planned median {np.median(planned.transient_revs[early]) if early.any() else 0:.0f};"
          f" largest bound {np.nanmax(probed.transient_bound) if early.any() else np.nan:.2g})")
    print(f"{pp} change: early ones max {change[early].max() if early.any() else 0:.2g}, "
          f"the others max {change[~early].max() if (~early).any() else 0:.2g} (0: bit for bit)")
    print("motion of the early ones: " + ", ".join(
        f"{m} {n}" for m, n in probed.motion[early].value_counts().items()))
    print("why their records start where they do: " + ", ".join(
        f"{m} {n}" for m, n in probed.transient_stop.value_counts().items()))
    for vid in planned.index[~same]:
        r, q = planned.loc[vid], probed.loc[vid]
        print(f"    differs: gamma {r.gamma:.2f} kappa {r.kappa:g}: {r.motion} -> {q.motion} "
              f"(early: {q.transient_stop}, at {q.transient_revs} of {r.transient_revs})")
    print(f"variant-steps: planned {work['planned']:.3g} ({t_planned:.0f} s), probed "
          f"{work['probed']:.3g} ({t_probed:.0f} s)")
    print(f"RESULT labels_equal={int(same.sum())}/{len(same)} early={int(early.sum())} "
          f"pp_change_max={change[early].max() if early.any() else 0:.2g} "
          f"work_ratio={work['probed'] / work['planned']:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
