"""Sampled designs: a sweep over parameter ranges instead of a grid.

    [design]
    method = "sobol"          # "sobol" (Saltelli), "morris", "lhs" (Latin hypercube), "random"
    n = 64                    # sobol: base sample N -> N (D + 2) rows; morris: trajectories
                              # -> n (D + 1) rows; lhs / random: n rows
    seed = 2026               # the design is a function of the seed (and of the file)
    levels = 4                # morris only: grid levels
    [design.ranges]           # one entry per sampled parameter (any numeric variant column)
    gap = { low = 40e-6, high = 120e-6 }
    eps_N = { low = 2e7, high = 3.2e8, scale = "log" }   # "linear" (default) or "log"

Samples are drawn by SALib (Saltelli/Sobol sequences, Morris trajectories, Latin hypercube)
or numpy's seeded generator (random), on uniform or log-uniform ranges; the analysis that
matches each method is in :mod:`ensemble.analysis.sensitivity`. Every row carries its
``design_row`` (0 ... rows - 1); a sweep's ``[axes]`` and ``[[cases]]`` then repeat the whole
design at each of their combinations (each design at gamma = 1 and at gamma = 3, ...), and
the indices are computed per combination.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

METHODS = ("sobol", "morris", "lhs", "random")
SCALES = ("linear", "log")
DESIGN_KEYS = {"method", "n", "seed", "levels", "ranges", "second_order"}


class DesignError(ValueError):
    """A [design] table that cannot be sampled; the message names the key."""


@dataclass(frozen=True)
class Range:
    name: str
    low: float
    high: float
    scale: str = "linear"


@dataclass(frozen=True)
class Design:
    method: str
    n: int
    seed: int
    ranges: tuple[Range, ...]
    levels: int = 4

    @property
    def names(self) -> list[str]:
        return [r.name for r in self.ranges]

    @property
    def problem(self) -> dict:
        """The SALib problem: names, bounds and distributions (uniform / log-uniform)."""
        return {"num_vars": len(self.ranges), "names": self.names,
                "bounds": [[r.low, r.high] for r in self.ranges],
                "dists": ["logunif" if r.scale == "log" else "unif" for r in self.ranges]}

    @property
    def rows(self) -> int:
        d = len(self.ranges)
        return {"sobol": self.n * (d + 2), "morris": self.n * (d + 1)}.get(self.method, self.n)

    def sample(self) -> pd.DataFrame:
        """The design's rows (parameter values, SI), with ``design_row``; same seed, same
        rows."""
        problem = self.problem
        if self.method == "sobol":
            from SALib.sample import sobol

            x = sobol.sample(problem, self.n, calc_second_order=False, seed=self.seed)
        elif self.method == "morris":
            from SALib.sample import morris

            x = morris.sample(problem, self.n, num_levels=self.levels, seed=self.seed)
        elif self.method == "lhs":
            from SALib.sample import latin

            x = latin.sample(problem, self.n, seed=self.seed)
        else:
            from SALib.util import scale_samples

            unit = np.random.default_rng(self.seed).random((self.n, len(self.ranges)))
            x = scale_samples(unit, problem)
        df = pd.DataFrame(x, columns=self.names)
        df.insert(0, "design_row", np.arange(len(df), dtype="int64"))
        return df

    def to_dict(self) -> dict:
        return {"method": self.method, "n": self.n, "seed": self.seed, "levels": self.levels,
                "ranges": {r.name: {"low": r.low, "high": r.high, "scale": r.scale}
                           for r in self.ranges}}


def _range(name: str, spec) -> Range:
    where = f"[design.ranges].{name}"
    if not isinstance(spec, dict) or not {"low", "high"} <= set(spec) \
            or set(spec) - {"low", "high", "scale"}:
        raise DesignError(f"{where}: a table {{low, high}} with an optional scale "
                          f"({' or '.join(SCALES)})")
    try:
        low, high = float(spec["low"]), float(spec["high"])
    except (TypeError, ValueError):
        raise DesignError(f"{where}: low and high must be numbers") from None
    scale = spec.get("scale", "linear")
    if scale not in SCALES:
        raise DesignError(f"{where}.scale: {scale!r}; allowed {', '.join(SCALES)}")
    if not (math.isfinite(low) and math.isfinite(high)) or not low < high:
        raise DesignError(f"{where}: need finite low < high (got {low:g}, {high:g})")
    if scale == "log" and low <= 0:
        raise DesignError(f"{where}: a log range needs low > 0 (got {low:g})")
    return Range(name, low, high, scale)


def _int(raw: dict, key: str, default: int | None, low: int) -> int:
    val = raw.get(key, default)
    if val is None:
        raise DesignError(f"[design].{key}: required (an integer >= {low})")
    if isinstance(val, bool) or not isinstance(val, int) or val < low:
        raise DesignError(f"[design].{key}: {val!r}; allowed integers >= {low}")
    return val


def parse_design(raw, known: set[str]) -> Design:
    """The [design] table of a sweep file, checked; ``known``: the allowed parameter names."""
    if not isinstance(raw, dict):
        raise DesignError("[design]: a table (method, n, seed, [design.ranges])")
    bad = set(raw) - DESIGN_KEYS
    if bad:
        raise DesignError(f"[design].{sorted(bad)[0]}: unknown; allowed "
                          f"{', '.join(sorted(DESIGN_KEYS))}")
    method = raw.get("method")
    if method not in METHODS:
        raise DesignError(f"[design].method: {method!r}; allowed {', '.join(METHODS)}")
    if raw.get("second_order"):
        raise DesignError("[design].second_order: second-order Sobol indices are not "
                          "computed; allowed false")
    ranges = raw.get("ranges") or {}
    if not isinstance(ranges, dict) or not ranges:
        raise DesignError("[design.ranges]: at least one parameter range is needed")
    unknown = sorted(set(ranges) - known)
    if unknown:
        raise DesignError(f"[design.ranges].{unknown[0]}: not a numeric variant parameter; "
                          f"allowed {', '.join(sorted(known))}")
    n = _int(raw, "n", None, 2)
    if method == "sobol" and n & (n - 1):
        raise DesignError(f"[design].n: {n}; a Sobol design needs a power of 2 (Sobol "
                          f"sequences lose their balance otherwise), e.g. "
                          f"{1 << max(1, round(math.log2(n)))}")
    levels = _int(raw, "levels", 4, 2)
    if method == "morris" and levels % 2:
        raise DesignError(f"[design].levels: {levels}; Morris needs an even number of levels")
    return Design(method, n, _int(raw, "seed", None, 0),
                  tuple(_range(k, v) for k, v in ranges.items()), levels)


def design_of_meta(meta: dict) -> Design | None:
    """The design recorded in a run's metadata (``None`` for a grid)."""
    d = meta.get("design")
    if not d:
        return None
    ranges = tuple(Range(k, float(v["low"]), float(v["high"]), v.get("scale", "linear"))
                   for k, v in d["ranges"].items())
    return Design(d["method"], int(d["n"]), int(d["seed"]), ranges, int(d.get("levels", 4)))
