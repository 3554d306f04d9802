"""Sobol designs grown in waves until the leading indices are as precise as asked.

A ``[design]`` with ``target_halfwidth`` (``ensemble.analysis.design``) runs its base sample N,
computes every output's indices and their 95 % bootstrap intervals
(``ensemble.analysis.sensitivity``), and doubles N (reusing every row run so far) until the
*leading* indices of every watched output (``outputs``, default all) have half-widths at
most the target, or N reaches ``max_n``. A parameter leads an output when its S1 or ST is at
least ``LEADING``, or it has the output's largest ST. An output whose Sobol indices cannot be
computed (constant over the design, or with a missing value: a diverged variant) cannot meet
a target; it is reported, and does not hold the growth back.

Each wave's indices are kept against N (``sensitivity_convergence.parquet``: the sensitivity
table's columns with ``n_base`` and ``wave``).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from ..analysis.design import Design, DesignError
from ..analysis.sensitivity import group_keys

LEADING = 0.1  # an index at least this large leads its output
CONVERGENCE_FILE = "sensitivity_convergence.parquet"


def leading(t: pd.DataFrame) -> np.ndarray:
    """Rows of one output's table (one copy of the design) that lead it (module docstring)."""
    s1, st = t["S1"].to_numpy(float), t["ST"].to_numpy(float)
    lead = (s1 >= LEADING) | (st >= LEADING)
    if np.isfinite(st).any():
        lead[int(np.nanargmax(st))] = True
    return lead


def target_status(table: pd.DataFrame, design: Design) -> pd.DataFrame:
    """Per copy of the design and watched output: whether its leading indices meet the
    target (``met``), the widest of their half-widths, and why not."""
    target = design.target_halfwidth
    keys = group_keys(table)
    watched = design.outputs or list(dict.fromkeys(table["output"]))
    rows = []
    for key, g in table.groupby(keys, sort=True) if keys else [((), table)]:
        key = key if isinstance(key, tuple) else (key,)
        for out in watched:
            t = g[g["output"] == out]
            row = {**dict(zip(keys, key, strict=True)), "output": out}
            if not len(t) or not np.isfinite(t["ST"].to_numpy(float)).any():
                note = t["note"].iloc[0] if len(t) else "no such output"
                rows.append({**row, "met": False, "computable": False, "widest": np.nan,
                             "leading": "", "why": f"no Sobol indices ({note})"})
                continue
            lead = t[leading(t)]
            conf = lead[["S1_conf", "ST_conf"]].to_numpy(float)
            widest = float(np.max(conf)) if np.isfinite(conf).all() else np.inf
            met = widest <= target
            rows.append({**row, "met": met, "computable": True, "widest": widest,
                         "leading": ", ".join(lead["parameter"]),
                         "why": "" if met else "an interval is missing" if np.isinf(widest)
                         else f"half-width {widest:.3f} > {target:g}"})
    return pd.DataFrame(rows)


def grow(design: Design, evaluate: Callable, table_of: Callable, on_wave=None
         ) -> tuple[pd.DataFrame, pd.DataFrame, list[dict]]:
    """Run the waves of a growing design: ``evaluate(wave, rows)`` runs (or reads back) the
    design rows ``[0, rows)`` of every copy and returns the variant table of all of them;
    ``table_of(variants, design_at_n)`` is their sensitivity table. Returns the last
    wave's table, every wave's table with ``n_base`` and ``wave`` (the convergence table),
    and a record of each wave (its N, rows, and which outputs met the target)."""
    conv, log = [], []
    table = pd.DataFrame()
    for wave, n in enumerate(design.waves()):
        at = design.at(n)
        variants = evaluate(wave, at.rows)
        table = table_of(variants, at)
        unknown = sorted(set(design.outputs or ()) - set(table["output"]))
        if unknown:
            raise DesignError(f"[design].outputs: {unknown[0]!r} is not an output of this "
                              f"run; allowed {', '.join(dict.fromkeys(table['output']))}")
        conv.append(table.assign(n_base=n, wave=wave))
        status = target_status(table, design)
        computable = status[status["computable"]]
        done = bool(len(computable)) and bool(computable["met"].all())
        record = {"wave": wave, "n_base": n, "rows": at.rows, "met": done,
                  "status": status.to_dict(orient="records")}
        log.append(record)
        if on_wave is not None:
            on_wave(record)
        if done or not len(computable):
            break
    return table, pd.concat(conv, ignore_index=True), log
