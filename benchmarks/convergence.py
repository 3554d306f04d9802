"""Label convergence study: do the motion labels stay put when the time step is refined?

    python benchmarks/convergence.py [--resolutions 10,20,40,80] [--sample 200] [--seed 2026]
        [--endpoint 10,20,40] [--default N] [--out benchmarks/out/convergence]

Variants: the three paper studies (``paper_speed``, ``paper_bolt_small_lift``,
``paper_bolt_large_lift``: 78 variants with their sweep settings, 256 recorded revolutions and
a Lyapunov twin) and a fixed, seeded sample of ``--sample`` cells of ``atlas_gamma_kappa``
(its settings: 128 revolutions, no twin). Each is integrated at every points-per-period of
``--resolutions`` with the switches located inside the step (the default treatment), and at
the resolutions of ``--endpoint`` with the former endpoint trapezoid, to show what locating
buys. Per variant and run it records the label, the period, the revolutions it needed and the
peak-to-peak amplitudes (``convergence.parquet`` under ``--out``; every run is cached there,
so a rerun computes only what is missing). It prints, per treatment and resolution:

- the share of labels equal to those at twice the resolution (paper studies, atlas sample,
  both), and the share transient;
- the relative change of the pp amplitudes of y23 and y26 at twice the resolution (median,
  95th percentile, largest).

Then the default resolution (``--default``, else ``IntegrationSettings().points_per_period``)
is run once more with verification (``IntegrationSettings.verify``: copies at half the step
and from a nudged start): the share of labels that equal those at twice the resolution or are
marked ``label_robust = false``, the share so marked, and the transient share of the paper
studies. The last line reads

    RESULT label_agreement=<share> transient_share=<share> default_points_per_period=<n>

for the default against twice the default, over the studies and the sample (agreement counts
a label that equals its twice-the-resolution label or is marked not robust; transient_share
is that of the paper studies' variants at the default).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

from ensemble.engine.driver import Ensemble  # noqa: E402
from ensemble.engine.integration import IntegrationSettings  # noqa: E402
from ensemble.study.sweep import load_sweep  # noqa: E402
from ensemble.study.tables import analyse  # noqa: E402

STUDIES = ("paper_speed", "paper_bolt_small_lift", "paper_bolt_large_lift")
ATLAS = "atlas_gamma_kappa"
KEEP = ["group", "variant_id", "case", "gamma", "kappa", "delta_1", "gap", "motion", "period",
        "decided_by", "transient_revs", "transient_planned_revs", "record_revs", "pp_y23_m",
        "pp_y26_m", "pp_y_p_m", "steps_per_rev"]
VERIFY = ["label_robust", "robust_note", "motion_half_step", "motion_perturbed"]


def groups(sample: int, seed: int) -> dict[str, tuple[pd.DataFrame, IntegrationSettings]]:
    """Variant tables and sweep settings of the studies and the atlas sample."""
    out = {}
    for name in STUDIES:
        sw = load_sweep(name)
        out[name] = (sw.variants.assign(record=False), sw.settings)
    sw = load_sweep(ATLAS)
    cells = sw.variants.sample(n=sample, random_state=seed).sort_values("variant_id")
    out[f"{ATLAS}_sample"] = (cells.assign(record=False), sw.settings)
    return out


def run_group(name, variants, settings, ppp, switching, verify, cache: Path) -> pd.DataFrame:
    tag = f"{name}_{switching}_{ppp}{'_verify' if verify else ''}"
    path = cache / f"{tag}.parquet"
    if path.exists():
        return pd.read_parquet(path)
    s = dataclasses.replace(settings, points_per_period=ppp, switching=switching,
                            verify=verify)
    t0 = time.perf_counter()
    v = analyse(Ensemble(settings=s, threads=os.cpu_count()).run(variants)).variants
    wall = time.perf_counter() - t0
    v = v.assign(group=name)
    cols = [c for c in KEEP + (VERIFY if verify else []) if c in v]
    out = v[cols].assign(points_per_period=ppp, switching=switching, verify=verify,
                         wall_s=wall)
    cache.mkdir(parents=True, exist_ok=True)
    out.to_parquet(path)
    print(f"  ran {tag}: {len(v)} variants in {wall:.0f} s", flush=True)
    return out


def _share(mask) -> float:
    mask = np.asarray(mask, bool)
    return float(mask.mean()) if mask.size else float("nan")


def compare(a: pd.DataFrame, b: pd.DataFrame) -> dict:
    """Labels and amplitudes of run a against run b (twice the resolution), row by row."""
    m = a.merge(b, on=["group", "variant_id"], suffixes=("", "_fine"))
    paper = m.group.isin(STUDIES)
    same = m.motion == m.motion_fine
    change = np.abs(np.concatenate([m.pp_y23_m_fine / m.pp_y23_m - 1,
                                    m.pp_y26_m_fine / m.pp_y26_m - 1]))
    change = change[np.isfinite(change)]
    return {"merged": m, "same": same, "all": _share(same), "paper": _share(same[paper]),
            "atlas": _share(same[~paper]), "pp_median": np.median(change),
            "pp_p95": np.percentile(change, 95), "pp_max": change.max()}


def print_agreement(runs: dict, res: list[int], end: list[int]) -> None:
    print("\nLabels against twice the resolution (share equal: paper studies / atlas sample / "
          "all), transient share, pp change of y23 and y26 (median / 95 % / max), wall time of the "
          "run:")
    for switching, resolutions in (("located", res), ("endpoint", end)):
        for ppp in resolutions:
            a = runs[switching, ppp]
            fine = runs.get((switching, 2 * ppp))
            if fine is None:
                fine = runs.get(("located", 2 * ppp))
            wall = a.groupby("group").wall_s.first().sum()
            tr = _share(a.motion == "transient")
            tr_paper = _share(a.motion[a.group.isin(STUDIES)] == "transient")
            line = f"  {switching:8s} {ppp:3d} pts/period:"
            if fine is None:
                print(f"{line} (no run at {2 * ppp})  transient {tr:.3f} (paper {tr_paper:.3f})"
                      f"  wall {wall:.0f} s")
                continue
            c = compare(a, fine)
            against = "" if (switching, 2 * ppp) in runs else " (vs located)"
            print(f"{line} labels {c['paper']:.3f} / {c['atlas']:.3f} / {c['all']:.3f}{against}"
                  f"  transient {tr:.3f} (paper {tr_paper:.3f})  pp {100 * c['pp_median']:.3g}"
                  f" / {100 * c['pp_p95']:.3g} / {100 * c['pp_max']:.3g} %  wall {wall:.0f} s")


def print_pp_order(runs: dict, res: list[int], end: list[int]) -> None:
    """Median pp error against the finest located run, and its fitted order, per treatment."""
    finest = runs[("located", max(res))]
    print(f"\npp amplitude of y23 and y26 against the finest run (located, {max(res)} points "
          f"per period), variants periodic with the same period in both (median relative error):")
    for switching, resolutions in (("located", res), ("endpoint", end)):
        pts = []
        for ppp in resolutions:
            if switching == "located" and ppp == max(res):
                continue
            m = runs[switching, ppp].merge(finest, on=["group", "variant_id"],
                                           suffixes=("", "_fine"))
            m = m[(m.motion == m.motion_fine) & m.motion.str.match(r"^P\d+$")]
            err = np.abs(np.concatenate([m.pp_y23_m / m.pp_y23_m_fine - 1,
                                         m.pp_y26_m / m.pp_y26_m_fine - 1]))
            pts.append((ppp, float(np.median(err)), len(m)))
            print(f"  {switching:8s} {ppp:3d}: {100 * pts[-1][1]:.3g} % ({len(m)} variants)")
        if len(pts) >= 2:
            order = -np.polyfit(np.log([p for p, *_ in pts]), np.log([e for _, e, _ in pts]), 1)[0]
            print(f"  {switching:8s} fitted order of the median error: {order:.2f}")


def print_default(verified: pd.DataFrame, fine: pd.DataFrame, default: int) -> str:
    """The verified default against twice its resolution; returns the RESULT line."""
    c = compare(verified, fine)
    m = c["merged"]
    robust = m.label_robust.astype(bool)
    ok = c["same"] | ~robust
    paper = m.group.isin(STUDIES)
    print(f"\nDefault {default} points per period, with verification:")
    print(f"  equal at twice the resolution: {c['all']:.3f}; equal or marked not robust: "
          f"{_share(ok):.3f}; marked not robust: {_share(~robust):.3f} "
          f"(paper {_share(~robust[paper]):.3f}, atlas {_share(~robust[~paper]):.3f})")
    flips = m[~c["same"]]
    if len(flips):
        print("  labels that change at twice the resolution:")
        cols = ["group", "case", "gamma", "kappa", "motion", "motion_fine", "label_robust",
                "robust_note"]
        print("    " + flips[cols].to_string(index=False).replace("\n", "\n    "))
    shaky = m[~robust]
    if len(shaky):
        print("  marked not robust:")
        cols = ["group", "case", "gamma", "kappa", "motion", "robust_note"]
        print("    " + shaky[cols].to_string(index=False).replace("\n", "\n    "))
    transient = _share(verified.motion[verified.group.isin(STUDIES)] == "transient")
    print(f"  transient (paper studies): {transient:.3f}; wall time of the verified run: "
          f"{verified.groupby('group').wall_s.first().sum():.0f} s")
    return (f"RESULT label_agreement={_share(ok):.4f} transient_share={transient:.4f} "
            f"default_points_per_period={default}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--resolutions", default="10,20,40,80")
    p.add_argument("--endpoint", default="10,20,40",
                   help="resolutions also run with the endpoint treatment ('' for none)")
    p.add_argument("--sample", type=int, default=200)
    p.add_argument("--seed", type=int, default=2026)
    p.add_argument("--default", type=int, default=IntegrationSettings().points_per_period)
    p.add_argument("--out", default="benchmarks/out/convergence")
    opts = p.parse_args(argv)
    out = Path(opts.out)
    cache = out / "runs"
    res = [int(x) for x in opts.resolutions.split(",")]
    end = [int(x) for x in opts.endpoint.split(",") if x]
    todo = groups(opts.sample, opts.seed)
    print(f"{sum(len(v) for v, _ in todo.values())} variants: "
          + ", ".join(f"{k} {len(v)}" for k, (v, _) in todo.items()), flush=True)
    runs = {}
    for switching, resolutions in (("located", res), ("endpoint", end)):
        for ppp in resolutions:
            runs[switching, ppp] = pd.concat(
                [run_group(n, v, s, ppp, switching, False, cache) for n, (v, s) in todo.items()],
                ignore_index=True)
    verified = pd.concat([run_group(n, v, s, opts.default, "located", True, cache)
                          for n, (v, s) in todo.items()], ignore_index=True)
    pd.concat([*runs.values(), verified], ignore_index=True).to_parquet(
        out / "convergence.parquet")
    print_agreement(runs, res, end)
    print_pp_order(runs, res, end)
    fine = runs.get(("located", 2 * opts.default))
    if fine is None:
        print(f"no located run at {2 * opts.default} points per period: no RESULT")
        return 1
    print(print_default(verified, fine, opts.default))
    return 0


if __name__ == "__main__":
    sys.exit(main())
