"""The variant rows of a sweep, made a chunk at a time: the grid is never held whole.

A sweep's rows are numbered 0 ... n - 1 in a fixed order: case (slowest), then the axes'
combination (``grid = "full"``: the last axis fastest, as ``itertools.product``; ``"zip"``:
the axes in step), then the design row, then the start (fastest). Row i is computed from
i alone (a mixed-radix decode), so :meth:`VariantGrid.rows` builds rows [start, stop) in
time and memory proportional to stop - start, whatever n is: a sweep of 8e9 variants is
counted, planned and cut into chunks without building its table.

The columns and their types are those of the whole table (a chunk of one case has the
other cases' columns too, empty), so a chunk's rows, and its hash, do not depend on how
the sweep was cut.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..analysis.design import Design

# Past this many corner rows (2 per numeric axis, every value of the others) the probe
# varies one axis at a time.
MAX_PROBE_CORNERS = 4096


def _take(series: pd.Series, ix: np.ndarray) -> pd.Series:
    """series[ix], its type kept (a column of NaN stays a string column if it is one)."""
    return series.iloc[ix].reset_index(drop=True)


def sample_index(n: int, size: int, seed: int = 0) -> np.ndarray:
    """``size`` row numbers of n spread at random (all of them if there are no more)."""
    if n <= size:
        return np.arange(n, dtype=np.int64)
    rng = np.random.default_rng(seed)
    return np.unique(rng.integers(0, n, size, dtype=np.int64))


class Axis:
    """The values of one swept parameter: a list, or a range start + i step (i < n, each
    rounded to 12 decimals) kept as its three numbers."""

    def __init__(self, name: str, values: list | None = None,
                 start: float = 0.0, step: float = 0.0, n: int = 0):
        self.name = name
        self.series = pd.Series(values) if values is not None else None
        self.start, self.step = start, step
        self.n = len(values) if values is not None else n

    def __len__(self) -> int:
        return self.n

    def take(self, ix: np.ndarray) -> pd.Series:
        """Values at positions ``ix`` (in the column type of the whole table)."""
        if self.series is not None:
            return _take(self.series, ix)
        return pd.Series([round(self.start + int(i) * self.step, 12) for i in ix], dtype=float)

    def value(self, i: int):
        return self.take(np.array([i])).iloc[0]

    def numeric(self) -> bool:
        return self.series is None or (pd.api.types.is_numeric_dtype(self.series)
                                       and not pd.api.types.is_bool_dtype(self.series))

    def probe(self) -> list[int]:
        """Positions whose values stand for all in a check of ranges: the least and the
        largest of a numeric axis (the checks are intervals, and the derived values
        monotone in each parameter), else the first of every distinct value."""
        if self.series is None:
            return sorted({0, self.n - 1})
        if self.numeric():
            return sorted({int(self.series.argmin()), int(self.series.argmax())})
        return sorted(int(np.flatnonzero((self.series == v).to_numpy())[0])
                      for v in pd.unique(self.series))

    def describe(self, limit: int = 10_000):
        """The axis for the run's provenance: its values, or its range if it is long."""
        if self.n <= limit:
            return self.take(np.arange(self.n)).tolist()
        return {"start": self.value(0), "stop": self.value(self.n - 1),
                "step": self.step if self.series is None else None, "n": self.n}


@dataclass
class VariantGrid:
    """Rows of a sweep (module docstring): ``fixed`` values, ``cases`` (each a dict of
    overrides), ``axes``, an optional sampled ``design``, ``starts`` per cell, and the
    ``record`` spec (bool or {column: values})."""

    fixed: dict
    cases: list[dict]
    axes: dict[str, Axis]
    grid: str = "full"
    design: Design | None = None
    starts: int = 1
    start_seed: int = 0
    start_box: float = 2.0
    record: object = None  # None: record every variant of a sweep of <= 200

    def __post_init__(self):
        lens = [len(a) for a in self.axes.values()]
        self.combos = math.prod(lens) if self.grid == "full" else (lens[0] if lens else 1)
        self._design_rows = self.design.sample() if self.design is not None else None
        self.design_n = len(self._design_rows) if self._design_rows is not None else 1
        self.n = len(self.cases) * self.combos * self.design_n * self.starts
        self.columns = self._skeleton_columns()

    def __len__(self) -> int:
        return self.n

    def _case_column(self, key: str) -> pd.Series:
        """One value per case ((case overrides fixed), NaN where neither gives one), typed
        as the whole table's column."""
        vals = [c[key] if key in c else self.fixed.get(key, np.nan) for c in self.cases]
        return pd.Series(vals)

    def _skeleton_columns(self) -> list[str]:
        """Column order of the whole table: the first appearance of each key in the rows
        {**fixed, **case, **axes} (cases in order), then the design's columns, cell and the
        start columns, variant_id first and record last."""
        names: dict[str, None] = {}
        for case in self.cases:
            for k in itertools.chain(self.fixed, case, self.axes):
                names.setdefault(k, None)
        cols = list(names)
        if self._design_rows is not None:
            cols += [c for c in self._design_rows.columns if c not in names]
        if self.starts > 1:
            cols += ["cell", "start", "start_seed", "start_box"]
        return ["variant_id", *cols, "record"]

    def _decode(self, idx: np.ndarray) -> dict:
        """Case, axis positions, design row and start of the rows ``idx``."""
        start = idx % self.starts
        cell = idx // self.starts
        d = cell % self.design_n
        a = cell // self.design_n
        case, combo = a // self.combos, a % self.combos
        if not self.axes:
            pos = {}
        elif self.grid == "full":
            shape = tuple(len(ax) for ax in self.axes.values())
            pos = dict(zip(self.axes, np.unravel_index(combo, shape), strict=True))
        else:
            pos = {k: combo for k in self.axes}
        return dict(start=start, cell=cell, design=d, case=case, pos=pos)

    def rows(self, start: int, stop: int) -> pd.DataFrame:
        """Rows [start, stop) of the sweep's table (module docstring)."""
        stop = min(stop, self.n)
        return self._frame(np.arange(start, stop, dtype=np.int64))

    def take(self, idx: np.ndarray) -> pd.DataFrame:
        """The rows numbered ``idx`` (any order, e.g. a sample for the plan)."""
        return self._frame(np.asarray(idx, dtype=np.int64))

    def _frame(self, idx: np.ndarray) -> pd.DataFrame:
        where = self._decode(idx)
        out: dict[str, object] = {"variant_id": idx}
        case_keys = {k for c in self.cases for k in c}
        for name in self.columns[1:-1]:
            if name in self.axes:
                out[name] = self.axes[name].take(where["pos"][name])
            elif name in case_keys:
                out[name] = _take(self._case_column(name), where["case"])
            elif name in self.fixed:
                out[name] = _take(pd.Series([self.fixed[name]]), np.zeros(len(idx), int))
        if self._design_rows is not None:
            part = self._design_rows.iloc[where["design"]].reset_index(drop=True)
            for c in part.columns:
                out.setdefault(c, part[c])
        if self.starts > 1:
            out.update(cell=where["cell"], start=where["start"],
                       start_seed=np.full(len(idx), self.start_seed),
                       start_box=np.full(len(idx), float(self.start_box)))
        df = pd.DataFrame({k: out[k] for k in self.columns[:-1]})
        df["record"] = self.record_mask(df)
        return df

    def record_mask(self, df: pd.DataFrame) -> np.ndarray:
        spec = self.n <= 200 if self.record is None else self.record
        if isinstance(spec, bool):
            return np.full(len(df), spec)
        mask = np.ones(len(df), dtype=bool)
        for k, vals in spec.items():
            vals = vals if isinstance(vals, list) else [vals]
            if not pd.api.types.is_numeric_dtype(df[k]) or pd.api.types.is_bool_dtype(df[k]):
                mask &= df[k].isin(vals).to_numpy()
            else:
                mask &= np.isin(np.round(df[k].astype(float), 12),
                                np.round(np.asarray(vals, float), 12))
        return mask

    def probe(self) -> pd.DataFrame:
        """Rows of the sweep that stand for all of it in its checks: every case, the least
        and the largest value of each numeric axis (in every combination, or one axis at a
        time past MAX_PROBE_CORNERS), every value of the others, every design row (or its
        extremes), the first and last start. If they pass, every row passes the range
        checks (``Axis.probe``); an error names the sweep's variant_id."""
        pos = [a.probe() for a in self.axes.values()]
        if not self.axes:
            combos = [0]
        elif self.grid == "zip":
            combos = sorted(set().union(*pos))
        else:
            shape = tuple(len(a) for a in self.axes.values())
            if math.prod(len(p) for p in pos) <= MAX_PROBE_CORNERS:
                corners = itertools.product(*pos)
            else:  # one axis at a time, the others at their first probe position
                first = [p[0] for p in pos]
                corners = (tuple(first[:i]) + (x,) + tuple(first[i + 1:])
                           for i, p in enumerate(pos) for x in p)
            combos = sorted({int(np.ravel_multi_index(c, shape)) for c in corners})
        designs = range(self.design_n)
        if len(combos) * self.design_n > MAX_PROBE_CORNERS:  # the design's extremes only
            rows = self._design_rows.drop(columns="design_row").reset_index(drop=True)
            designs = sorted({0, *rows.idxmin().tolist(), *rows.idxmax().tolist()})
        starts = sorted({0, self.starts - 1})
        idx = [((c * self.combos + k) * self.design_n + d) * self.starts + s
               for c in range(len(self.cases)) for k in combos for d in designs
               for s in starts]
        return self.take(np.array(idx, dtype=np.int64))

    def sample_index(self, size: int, seed: int = 0) -> np.ndarray:
        """``size`` row numbers spread over the sweep (all of them if it has no more), for
        estimates of its cost."""
        return sample_index(self.n, size, seed)


class TableGrid:
    """The rows of a sweep given as a table (a calibration's candidates at every study point,
    ``ensemble.calibration``), with :class:`VariantGrid`'s interface: rows by number, a probe
    and samples for the plan. The table is held whole (a calibration wave is small)."""

    def __init__(self, table: pd.DataFrame):
        self.table = table.reset_index(drop=True)
        if "variant_id" not in self.table:
            self.table.insert(0, "variant_id", np.arange(len(self.table), dtype=np.int64))
        self.n = len(self.table)
        self.columns = list(self.table.columns)

    def __len__(self) -> int:
        return self.n

    def rows(self, start: int, stop: int) -> pd.DataFrame:
        return self.table.iloc[start:min(stop, self.n)].reset_index(drop=True)

    def take(self, idx: np.ndarray) -> pd.DataFrame:
        return self.table.iloc[np.asarray(idx, dtype=np.int64)].reset_index(drop=True)

    def probe(self) -> pd.DataFrame:
        """Every row: the checks of a table this size cost less than its first step."""
        return self.table.copy()

    def sample_index(self, size: int, seed: int = 0) -> np.ndarray:
        return sample_index(self.n, size, seed)
