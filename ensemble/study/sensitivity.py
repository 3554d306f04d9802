"""Sensitivity indices of a sampled run folder, written beside its tables.

    OUT/sensitivity.parquet   columns: case, <fixed axes>, output, unit, parameter, method,
                              S1, S1_conf, ST, ST_conf, mu_star, sigma, mu_star_conf,
                              n_used, n_design, note (NaN where a method gives no value)

The indices are computed by ``ensemble.analysis.sensitivity`` from the run's variant table
and the design recorded in its metadata (``ensemble.analysis.design``).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from ..analysis.design import DesignError, design_of_meta
from ..analysis.sensitivity import sensitivity_table
from .export import read_parquet, write_parquet
from .store import load_run
from .tables import Tables

FILE = "sensitivity.parquet"


def sensitivity(run, write: bool = True) -> pd.DataFrame:
    """The sensitivity table of a run folder (a path) or of its :class:`Tables`; with a
    path and ``write``, also ``sensitivity.parquet`` in the folder."""
    if isinstance(run, Tables):
        return _table(run, "the run")
    tables = load_run(run)
    return write_sensitivity(run, tables) if write else _table(tables, run)


def write_sensitivity(out, tables: Tables) -> pd.DataFrame:
    """The sensitivity table of the run folder ``out`` from its tables (already loaded),
    written to ``out/sensitivity.parquet``."""
    table = _table(tables, out)
    write_parquet(table, Path(out) / FILE, {**tables.meta, "table": "sensitivity"})
    return table


def _table(tables: Tables, where) -> pd.DataFrame:
    design = design_of_meta(tables.meta)
    if design is None:
        raise DesignError(f"{where}: not a sampled design (its sweep file has no [design] "
                          f"table)")
    return sensitivity_table(tables.variants, design, axes=tables.meta.get("axes") or ())


def load_sensitivity(run) -> pd.DataFrame | None:
    """``sensitivity.parquet`` of a run folder if it is newer than the variants table."""
    path, variants = Path(run) / FILE, Path(run) / "variants.parquet"
    if not path.exists() or path.stat().st_mtime < variants.stat().st_mtime:
        return None
    return read_parquet(path)[0]
