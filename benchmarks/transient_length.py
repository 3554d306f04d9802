"""How long a transient the atlas' labels need: a sample of a finished atlas rerun with
shorter fixed transients, its labels and amplitudes compared with the run's own.

    python benchmarks/transient_length.py RUN_DIR [--sweep atlas_gamma_kappa]
        [--where "kappa <= 1.25"] [--sample 80] [--seed 1] [--revs 1000,3000]

RUN_DIR: a finished run of the sweep (e.g. ``python benchmarks/atlas.py --keep DIR``), whose
variants used the planned transient (18 e-folds of the slowest decay). For each length in
--revs, the sampled variants run again with ``transient_revs`` = that length and the
sweep's other settings, and the script prints how many labels are equal, the relative
change of pp at the rub node (median, max), which labels differ, and the planned transient
of the sample. Measured in this run on this machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np
import pandas as pd

from ensemble.engine.driver import Ensemble
from ensemble.study.sweep import load_sweep
from ensemble.study.tables import analyse
from ensemble.study.workers import natural_frequencies


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("run_dir")
    p.add_argument("--sweep", default="atlas_gamma_kappa")
    p.add_argument("--where", default="kappa <= 1.25", help="pandas query of the sample")
    p.add_argument("--sample", type=int, default=80)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--revs", default="1000,3000")
    a = p.parse_args(argv)
    done = pd.read_parquet(Path(a.run_dir) / "variants.parquet")
    pick = done.query(a.where)
    pick = pick.sample(min(a.sample, len(pick)), random_state=a.seed)
    sweep = load_sweep(a.sweep)
    rows = sweep.variants.set_index("variant_id").loc[pick.variant_id].reset_index()
    ref = pick.set_index("variant_id")
    pp = [c for c in done.columns if c.startswith("pp_") and c.endswith("_m")][0]
    print(f"{len(rows)} variants ({a.where}); planned transient median "
          f"{ref.transient_planned_revs.median():.0f}, max {ref.transient_planned_revs.max()}")
    for revs in (int(r) for r in a.revs.split(",")):
        ens = Ensemble(None, dataclasses.replace(sweep.settings, transient_revs=revs))
        t = time.perf_counter()
        tab = analyse(ens.run(rows), natural_hz=natural_frequencies(ens)).variants
        tab = tab.set_index("variant_id")
        r = ref.loc[tab.index]
        same = tab.motion == r.motion
        change = np.abs(tab[pp] / r[pp] - 1)
        print(f"transient {revs}: labels equal {int(same.sum())}/{len(same)}; {pp} change "
              f"median {change.median():.2g}, max {change.max():.2g} "
              f"({time.perf_counter() - t:.0f} s)")
        for vid in tab.index[~same]:
            print(f"    gamma {r.gamma[vid]:.2f} kappa {r.kappa[vid]:g}: {r.motion[vid]} -> "
                  f"{tab.motion[vid]}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
