"""Sampled designs: a sweep over parameter ranges instead of a grid.

    [design]
    method = "sobol"          # "sobol" (Saltelli), "morris", "lhs" (Latin hypercube), "random"
    n = 64                    # sobol: base sample N -> N (D + 2) rows; morris: trajectories
                              # -> n (D + 1) rows; lhs / random: n rows
    seed = 2026               # the design is a function of the seed (and of the file)
    levels = 4                # morris only: grid levels
    target_halfwidth = 0.1    # sobol only: grow N (64, 128, ...) until the leading indices'
    max_n = 1024              # 95 % half-widths are at most this, or N reaches max_n
    outputs = ["pp_y23_um", "contact_fraction"]   # whose leading indices the target is on
    [design.ranges]           # one entry per sampled parameter (any numeric variant column)
    gap = { low = 40e-6, high = 120e-6 }
    eps_N = { low = 2e7, high = 3.2e8, scale = "log" }   # "linear" (default) or "log"

Samples are drawn by SALib (Saltelli/Sobol sequences, Morris trajectories, Latin hypercube)
or numpy's seeded generator (random), on uniform or log-uniform ranges; the analysis that
matches each method is in :mod:`ensemble.analysis.sensitivity`. Every row carries its
``design_row`` (0 ... rows - 1); a sweep's ``[axes]`` and ``[[cases]]`` then repeat the whole
design at each of their combinations (each design at gamma = 1 and at gamma = 3, ...), and
the indices are computed per combination.

A Sobol design with ``target_halfwidth`` grows in waves: N, 2N, 4N ... up to ``max_n``. The
scrambled Sobol sequence and SALib's Saltelli layout (one block of D + 2 rows per base point)
make the design of N base points the first N (D + 2) rows of the design of 2N, so a wave
reuses every earlier row; the design's rows are those of ``max_n`` and a wave runs the next
block of them (``ensemble.study.sequential``, ``ensemble.study.grown``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

METHODS = ("sobol", "morris", "lhs", "random")
SCALES = ("linear", "log")
DESIGN_KEYS = {"method", "n", "seed", "levels", "ranges", "second_order", "target_halfwidth",
               "max_n", "outputs"}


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
    target_halfwidth: float | None = None  # grow a Sobol design to this 95 % half-width
    max_n: int | None = None  # ... at most to this base sample
    outputs: tuple[str, ...] | None = None  # whose leading indices the target is on

    @property
    def grows(self) -> bool:
        return self.target_halfwidth is not None

    @property
    def largest(self) -> int:
        """The base sample of the whole design: ``max_n`` for a growing one, else ``n``."""
        return self.max_n if self.grows else self.n

    def at(self, n: int) -> Design:
        """The same design at base sample ``n`` (its rows: the first of this one's)."""
        return replace(self, n=n)

    def waves(self) -> list[int]:
        """Base samples of the waves: n, 2n, ... max_n (one wave: n)."""
        out = [self.n]
        while self.grows and out[-1] < self.max_n:
            out.append(out[-1] * 2)
        return out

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
        """Rows at base sample ``n`` (a growing design's first wave)."""
        d = len(self.ranges)
        return {"sobol": self.n * (d + 2), "morris": self.n * (d + 1)}.get(self.method, self.n)

    def sample(self) -> pd.DataFrame:
        """The design's rows (parameter values, SI), with ``design_row``; same seed, same
        rows. A growing design: the rows of ``max_n``, whose first ``rows`` are those of
        ``n``."""
        problem = self.problem
        if self.method == "sobol":
            from SALib.sample import sobol

            x = sobol.sample(problem, self.largest, calc_second_order=False, seed=self.seed)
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
                           for r in self.ranges},
                "target_halfwidth": self.target_halfwidth, "max_n": self.max_n,
                "outputs": list(self.outputs) if self.outputs else None}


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
    target, max_n, outs = _growth(raw, method, n)
    return Design(method, n, _int(raw, "seed", None, 0),
                  tuple(_range(k, v) for k, v in ranges.items()), levels, target, max_n, outs)


def _growth(raw: dict, method: str, n: int) -> tuple:
    """``target_halfwidth``, ``max_n`` and ``outputs`` of a growing Sobol design."""
    target = raw.get("target_halfwidth")
    if target is None:
        for key in ("max_n", "outputs"):
            if key in raw:
                raise DesignError(f"[design].{key}: only with target_halfwidth")
        return None, None, None
    if method != "sobol":
        raise DesignError(f"[design].target_halfwidth: a Sobol design grows; allowed with "
                          f"method = 'sobol' (got {method!r})")
    if isinstance(target, bool) or not isinstance(target, (int, float)) or not 0 < target < 1:
        raise DesignError(f"[design].target_halfwidth: {target!r}; allowed numbers in (0, 1) "
                          "(the 95 % half-width of the leading indices)")
    max_n = _int(raw, "max_n", None, n)
    if max_n & (max_n - 1):
        raise DesignError(f"[design].max_n: {max_n}; a power of 2 >= n (the waves double N)")
    outs = raw.get("outputs")
    if outs is not None and (not isinstance(outs, list) or not outs
                             or not all(isinstance(o, str) for o in outs)):
        raise DesignError("[design].outputs: a list of output names (the sensitivity "
                          "table's 'output' column)")
    return float(target), max_n, tuple(outs) if outs else None


def design_of_meta(meta: dict) -> Design | None:
    """The design recorded in a run's metadata (``None`` for a grid)."""
    d = meta.get("design")
    if not d:
        return None
    ranges = tuple(Range(k, float(v["low"]), float(v["high"]), v.get("scale", "linear"))
                   for k, v in d["ranges"].items())
    outs = d.get("outputs")
    return Design(d["method"], int(d["n"]), int(d["seed"]), ranges, int(d.get("levels", 4)),
                  d.get("target_halfwidth"), d.get("max_n"), tuple(outs) if outs else None)
