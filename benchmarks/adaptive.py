"""A refined atlas against the uniform grid at the same finest resolution, in one run on one
host: the share of the finest cells whose label agrees, and the variant-steps and wall time
of the refined run over the uniform one.

    python benchmarks/adaptive.py [--sweep atlas_gamma_kappa_refined] [--keep DIR]

Runs, each in a child process measured from outside (``os.wait4``, as ``benchmarks/atlas.py``):

1. the uniform sweep of the refined sweep's finest lattice (``ensemble.study.sweep.finest_sweep``:
   the same variant ids), with ``run_sweep``;
2. ``rotor-ensemble run <sweep> --no-report``, the refined run.

Then compares the refined run's finest-level map (``atlas.parquet``) with the uniform run's
variants, cell by cell on ``motion``: the nodes the refinement computed must agree bit for
bit (a variant's result does not depend on its batch), and every other cell is filled from
the smallest computed cell that covers it. Each differing cell is named with why:

- ``island``: its uniform label appears at none of the computed nodes of its coarse cell's
  closed box (a region smaller than the coarse spacing, the method's known limit);
- ``not robust``: the uniform or the filled label is transient, or not robust;
- ``filled``: another difference in a cell filled from a coarser one.

The last line reads ``RESULT cells_equal=<share> variant_steps_ratio=<refined / uniform>
wall_ratio=<refined / uniform> refined_variants=<n> uniform_variants=<n>
boundary_share=<share>``; ``boundary_share`` is the share of the uniform map's cells beside
a boundary (a neighbour along a refined axis has another label): no method that gives the
map cell for cell computes fewer.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd


def _child_uniform(sweep_name: str, out: str) -> int:
    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import finest_sweep, load_sweep

    run_sweep(finest_sweep(load_sweep(sweep_name)), out, progress=False)
    return 0


def _timed(cmd: list[str]) -> tuple[float, float]:
    """Wall and CPU time (s) of a child process and the processes it waited for."""
    print("running: " + " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    rc = os.waitstatus_to_exitcode(status)
    if rc != 0:
        raise SystemExit(f"{cmd[2:4]} exited with {rc}")
    return wall, usage.ru_utime + usage.ru_stime


def _variant_steps(out: Path) -> float:
    """Integrated variant-steps of a run folder's variants (every copy counted, as the run
    summary counts them)."""
    from ensemble.study.export import read_parquet
    from ensemble.study.plan import integrated_copies
    from ensemble.study.sweep import IntegrationSettings

    v, meta = read_parquet(out / "variants.parquet")
    s = IntegrationSettings(**(meta.get("settings") or {}))
    steps = (v.steps_per_rev * (v.transient_revs + v.record_revs)).sum()
    return float(steps) * integrated_copies(s)


def _why(diff: pd.DataFrame, refined: pd.DataFrame, meta: dict) -> pd.Series:
    """Why each differing cell differs (module docstring)."""
    fin = meta["finest"]
    step = {a: fin[a]["step"] * 2 ** meta["levels"] for a in fin}
    start = {a: fin[a]["start"] for a in fin}
    out = []
    for _, cell in diff.iterrows():
        if "transient" in (cell.motion_uniform, cell.motion) or cell.get("shaky", False):
            out.append("not robust")
            continue
        near = refined
        for a in fin:
            lo = start[a] + np.floor((cell[a] - start[a]) / step[a] + 1e-9) * step[a]
            near = near[(near[a] >= lo - 1e-9) & (near[a] <= lo + step[a] + 1e-9)]
        out.append("filled" if cell.motion_uniform in set(near.motion) else "island")
    return pd.Series(out, index=diff.index, dtype=object)


def boundary_share(uni: pd.DataFrame, meta: dict, facets: list[str]) -> float:
    """Share of the uniform map's cells whose label differs from a neighbour's along a
    refined axis: the least share of the cells that any method must compute to give the
    map cell for cell (a cell beside a boundary cannot be known without computing it)."""
    fin = meta["finest"]
    names = list(fin)
    on = 0
    groups = uni.groupby(facets, dropna=False) if facets else [((), uni)]
    for _, g in groups:
        label = np.full(tuple(fin[a]["n"] for a in names), "", dtype=object)
        idx = tuple(np.round((g[a].to_numpy(float) - fin[a]["start"]) / fin[a]["step"])
                    .astype(int) for a in names)
        label[idx] = g.motion.to_numpy()
        edge = np.zeros(label.shape, dtype=bool)
        for k in range(len(names)):
            a, b = [slice(None)] * len(names), [slice(None)] * len(names)
            a[k], b[k] = slice(1, None), slice(None, -1)
            differ = label[tuple(a)] != label[tuple(b)]
            edge[tuple(a)] |= differ
            edge[tuple(b)] |= differ
        on += int(edge.sum())
    return on / len(uni)


def compare(uniform_dir: Path, refined_dir: Path) -> dict:
    from ensemble.engine.verify import not_robust
    from ensemble.study.export import read_parquet
    from ensemble.study.refine import ATLAS_FILE

    uni, _ = read_parquet(uniform_dir / "variants.parquet")
    ref, meta = read_parquet(refined_dir / "variants.parquet")
    atlas, _ = read_parquet(refined_dir / ATLAS_FILE)
    rmeta = meta["refine"]
    axes = list(rmeta["finest"]) + list(rmeta.get("facets") or [])
    key = [*axes, "case"]
    for t in (uni, ref, atlas):
        for a in rmeta["finest"]:
            t[a] = t[a].round(9)
    uni = uni.assign(shaky=not_robust(uni).to_numpy())
    m = atlas.merge(uni[[*key, "variant_id", "motion", "shaky"]], on=key,
                    suffixes=("", "_uniform"))
    if len(m) != len(atlas) or len(m) != len(uni):
        raise SystemExit(f"the maps do not line up: {len(atlas)} refined cells, {len(uni)} "
                         f"uniform, {len(m)} matched")
    same_id = m[m.computed]
    computed_equal = float((same_id.motion == same_id.motion_uniform).mean())
    equal = m.motion == m.motion_uniform
    diff = m[~equal].copy()
    diff["why"] = _why(diff, ref, rmeta)
    facets = ["case", *(rmeta.get("facets") or [])]
    return {"cells_equal": float(equal.mean()), "computed_equal": computed_equal,
            "boundary_share": boundary_share(uni, rmeta, facets),
            "cells": len(m), "diff": diff[[*axes, "motion_uniform", "motion", "computed",
                                          "why"]]}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--sweep", default="atlas_gamma_kappa_refined", help="a refined sweep")
    p.add_argument("--keep", default=None, help="folder to keep both runs in")
    p.add_argument("--child-uniform", nargs=2, metavar=("SWEEP", "OUT"), help=argparse.SUPPRESS)
    a = p.parse_args(argv)
    if a.child_uniform:
        return _child_uniform(*a.child_uniform)
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(a.keep) if a.keep else Path(tmp)
        uniform, refined = root / "uniform", root / "refined"
        for d in (uniform, refined):
            if d.exists() and any(d.iterdir()):
                raise SystemExit(f"{d}: not empty (the benchmark times fresh runs)")
        wall_u, cpu_u = _timed([sys.executable, __file__, "--child-uniform", a.sweep,
                                str(uniform)])
        wall_r, cpu_r = _timed([sys.executable, "-m", "ensemble.cli", "run", a.sweep, "--out",
                                str(refined), "--no-report", "--quiet"])
        steps_u, steps_r = _variant_steps(uniform), _variant_steps(refined)
        n_u = len(pd.read_parquet(uniform / "variants.parquet", columns=["variant_id"]))
        n_r = len(pd.read_parquet(refined / "variants.parquet", columns=["variant_id"]))
        c = compare(uniform, refined)
    print(f"host: {platform.node()} ({platform.processor() or platform.machine()}, "
          f"{os.cpu_count()} cores)")
    print(f"uniform: {n_u} variants, {steps_u:.4g} variant-steps, {wall_u:.1f} s wall, "
          f"{100 * cpu_u / wall_u:.0f} % CPU")
    print(f"refined: {n_r} variants ({100 * n_r / n_u:.1f} %), {steps_r:.4g} variant-steps, "
          f"{wall_r:.1f} s wall, {100 * cpu_r / wall_r:.0f} % CPU")
    print(f"computed nodes whose label equals the uniform run's: {100 * c['computed_equal']:.2f} %")
    print(f"cells of the uniform map beside a boundary (the least any method computes for "
          f"the map cell for cell): {100 * c['boundary_share']:.1f} %")
    d = c["diff"]
    print(f"cells that differ: {len(d)} of {c['cells']}")
    if len(d):
        print("  by reason: " + ", ".join(f"{k} {v}" for k, v in d.why.value_counts().items()))
        print("  " + d.to_string(index=False).replace("\n", "\n  "))
    print(f"RESULT cells_equal={c['cells_equal']:.4f} variant_steps_ratio={steps_r / steps_u:.3f}"
          f" wall_ratio={wall_r / wall_u:.3f} refined_variants={n_r} uniform_variants={n_u}"
          f" boundary_share={c['boundary_share']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
