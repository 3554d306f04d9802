"""Does the augmented-Lagrangian contact change the speed study's labels? Penalty against it.

    python benchmarks/augmented_lagrangian.py [--rotor NAME_OR_FILE] [--out CSV]

The source enforces its rub "by the augmented Lagrangian method" and gives the contact
stiffness eps_N = 80 MN/m, but no tolerance for the multiplier's passes. This runs the rub
and coupled cases of ``paper_speed`` (its settings, without verification) with the pure
penalty (the default, ``augmented = 0``) and with three augmented-Lagrangian passes a step
to a penetration of 10, 1 and 0.1 um (``augmented_tol``), and prints, per reading, the
largest penetration, the agreement with the source's labels
(``sweeps/paper_speed_regimes.csv``) and how many labels differ from the penalty's, then the
labels side by side; the last line reads

    RESULT penalty=<matched> alm_10um=<matched> alm_1um=<matched> alm_0.1um=<matched> entries=<n>
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import pandas as pd  # noqa: E402

from ensemble.calibration.target import agreement, read_target, run_labels  # noqa: E402
from ensemble.engine.driver import Ensemble  # noqa: E402
from ensemble.model.rotor_file import load_rotor  # noqa: E402
from ensemble.study.sweep import builtin_sweeps, load_sweep  # noqa: E402
from ensemble.study.tables import analyse  # noqa: E402

READINGS = {"penalty": {}, "alm_10um": dict(augmented=3, augmented_tol=1e-5),
            "alm_1um": dict(augmented=3, augmented_tol=1e-6),
            "alm_0.1um": dict(augmented=3, augmented_tol=1e-7)}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rotor", default=None, help="rotor file or built-in name (default rotor)")
    ap.add_argument("--out", default=None, help="CSV of the labels side by side")
    args = ap.parse_args(argv)
    sw = load_sweep("paper_speed")
    rows = sw.variants.assign(record=False)
    rows = rows[rows["case"] != "looseness"]  # the multiplier acts on the rub only
    target = read_target(builtin_sweeps()["paper_speed"].parent / "paper_speed_regimes.csv",
                         "gamma")
    target = target[target["case"] != "looseness"]
    labels, matched = {}, {}
    for name, kw in READINGS.items():
        s = dataclasses.replace(sw.settings, verify=False, **kw)
        v = analyse(Ensemble(load_rotor(args.rotor), s).run(rows)).variants
        lab = run_labels(v, target, "gamma")
        labels[name] = lab.set_index(["case", "gamma"])["label"]
        a = agreement(lab).iloc[0]
        matched[name] = int(a["matched"])
        differ = int((labels[name] != labels["penalty"]).sum())
        print(f"{name:10s} largest penetration {v['max_penetration_m'].max() * 1e6:6.2f} um, "
              f"{matched[name]} of {int(a['entries'])} clear entries match the source, "
              f"{differ} of {len(lab)} labels differ from the penalty's", flush=True)
    table = pd.DataFrame(labels).assign(source=target.set_index(["case", "gamma"])["motion"])
    print(table.to_string())
    if args.out:
        table.to_csv(args.out)
    print("RESULT " + " ".join(f"{k}={v}" for k, v in matched.items())
          + f" entries={int(target['clear'].sum())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
