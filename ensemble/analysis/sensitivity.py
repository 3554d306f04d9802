"""Global sensitivity indices of a sampled design, with bootstrap confidence intervals.

The method follows the design (``ensemble.analysis.design``), and SALib does the estimation:

- ``sobol`` (Saltelli sample, N (D + 2) rows): first-order S1 and total ST indices,
  Jansen / Saltelli estimators (SALib ``analyze.sobol``), ``S1 = V[E(Y|X_i)] / V(Y)``,
  ``ST = E[V(Y|X_~i)] / V(Y)``;
- ``morris`` (trajectories): mu* (mean absolute elementary effect, in output units per
  whole range of the parameter), sigma (their standard deviation: interaction or
  non-linearity) and mu*'s confidence interval (SALib ``analyze.morris``);
- ``lhs`` / ``random``: S1 by RBD-FAST (SALib ``analyze.rbd_fast``, Tarantola et al. 2006;
  Plischke 2010): the rows are re-ordered along each input in turn and the power of the
  output at the first M = 10 harmonics of that ordering is V[E(Y|X_i)].

Binary outputs (0/1: periodic, chaotic, rubs, lifts) and the heavy-tailed Lyapunov exponent
also get PAWN (SALib ``analyze.pawn``: the median over slices of each input of the
Kolmogorov-Smirnov distance between the output's conditional and unconditional CDFs), a
moment-independent measure that neither a 0/1 output's variance nor a heavy tail misleads;
with a Sobol design it is computed from the 2N independent base rows (A and B), and its
half-width is 1.96 x the standard deviation of SALib's estimate over ``PAWN_RESAMPLES``
bootstrap resamples of those rows (a normal approximation). A median of KS distances is
biased upwards: ``pawn_null`` is the level no influence at all reaches, from permutations
of the output (:func:`pawn_null`).
``estimator`` says which were computed.

Confidence intervals are 95 % bootstrap intervals (half-widths, as SALib gives them), from
``RESAMPLES`` resamples seeded with the design's seed. An index is *trusted* when its
half-width is at most the design's ``target_halfwidth`` (``TRUST_HALFWIDTH`` without one) and
it lies in [0, 1] within its interval (:func:`trust`: ``S1_trusted``, ``ST_trusted``,
``pawn_trusted``, ``trusted`` and a ``trust_note``); :func:`ranking` ranks trusted indices
only. Rows whose output is missing (a
diverged variant, a Lyapunov exponent that could not be estimated) are dropped where the
method allows (lhs / random: the row; morris: its trajectory); a Sobol design with a missing
output gives no indices for it, and the ``note`` says why. So does an output that is
constant over the design (no variance to share out).
"""

from __future__ import annotations

import re
import warnings

import numpy as np
import pandas as pd

from ..model.channels import Channels
from .design import Design

RESAMPLES = 500
PAWN_RESAMPLES = 100
PAWN_SLICES = 10  # slices of each input (SALib's S)
CONF_LEVEL = 0.95
Z95 = 1.959963984540054  # the normal quantile of a 95 % interval's half-width
TRUST_HALFWIDTH = 0.1  # an index is trusted up to this half-width without a design target
PAWN_NULL_PERMUTATIONS = 20  # permutations of the output for PAWN's no-influence level
COLUMNS = ["output", "parameter", "method", "estimator", "S1", "S1_conf", "ST", "ST_conf",
           "pawn", "pawn_conf", "pawn_null", "mu_star", "sigma", "mu_star_conf", "n_used",
           "n_design", "note"]
# Outputs served by PAWN beside the variance-based indices: 0/1 outputs and heavy tails.
HEAVY_TAILED = ("lyapunov_per_rev",)


def moment_free(name: str, unit: str) -> bool:
    """Whether an output also gets PAWN (module docstring)."""
    return unit == "0/1" or name in HEAVY_TAILED


def outputs(variants: pd.DataFrame) -> dict[str, tuple[np.ndarray, str]]:
    """The outputs of a run's variant table: name -> (values, unit). Numeric: pp at the rub
    node and the pedestal bearing (um), contact fraction, max normal force (N), lift-off
    fraction, largest Lyapunov exponent (1/rev: from the twins, for every variant, where the
    run has them; else the label's indicator, which only aperiodic variants get); binary
    (0/1): periodic (a P<n> label), chaotic, rubs (any contact), lifts (the pedestal ever
    lifts)."""
    ch = Channels.of_table(variants)
    motion = variants["motion"].astype(str)
    diverged = variants["diverged"].to_numpy(bool)

    def num(col: str, scale: float = 1.0) -> np.ndarray:
        x = pd.to_numeric(variants[col], errors="coerce").to_numpy(float) * scale
        return np.where(diverged | ~np.isfinite(x), np.nan, x)

    def flag(x) -> np.ndarray:
        return np.where(diverged, np.nan, np.asarray(x, dtype=float))

    values = [
        (num(f"pp_{ch.rub_y}_m", 1e6), "um"),
        (num(f"pp_{ch.bearing_y}_m", 1e6), "um"),
        (num("contact_fraction"), "-"),
        (num("max_normal_force_N"), "N"),
        (num("liftoff_fraction"), "-"),
        (num("lyapunov_twin_per_rev" if "lyapunov_twin_per_rev" in variants
             else "motion_lyapunov_per_rev"), "1/rev"),
        (flag(motion.str.fullmatch(r"P\d+")), "0/1"),
        (flag(motion == "chaotic"), "0/1"),
        (flag(variants["contact_fraction"].fillna(0) > 0), "0/1"),
        (flag(variants["liftoff_fraction"].fillna(0) > 0), "0/1"),
    ]
    return dict(zip(output_names(ch), values, strict=True))


def output_names(ch: Channels) -> list[str]:
    """The names of :func:`outputs`, for a rotor's channels (known before anything runs)."""
    return [f"pp_{ch.rub_y}_um", f"pp_{ch.bearing_y}_um", "contact_fraction",
            "max_normal_force_N", "liftoff_fraction", "lyapunov_per_rev", "periodic",
            "chaotic", "rubs", "lifts"]


def _rows(design: Design, method: str, res: dict | None, n_used: int, note: str) -> list:
    out = []
    for i, name in enumerate(design.names):
        def get(key, i=i):
            return float(np.asarray(res[key])[i]) if res is not None and key in res else np.nan

        out.append({"parameter": name, "method": method, "estimator": method,
                    "S1": get("S1"), "S1_conf": get("S1_conf"), "ST": get("ST"),
                    "ST_conf": get("ST_conf"), "pawn": np.nan, "pawn_conf": np.nan,
                    "pawn_null": np.nan,
                    "mu_star": get("mu_star"), "sigma": get("sigma"),
                    "mu_star_conf": get("mu_star_conf"), "n_used": n_used,
                    "n_design": design.rows, "note": note})
    return out


def base_rows(design: Design) -> np.ndarray:
    """Positions of the independent rows of a design: a Sobol design's A and B base rows
    (SALib's layout: blocks of D + 2 rows A_j, AB_j^1 ... AB_j^D, B_j), else every row."""
    if design.method != "sobol":
        return np.arange(design.rows)
    d = len(design.names)
    starts = np.arange(design.n) * (d + 2)
    return np.sort(np.r_[starts, starts + d + 1])


def pawn_indices(design: Design, xs: np.ndarray, ys: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """PAWN medians of each parameter (SALib) over the independent rows ``xs``, ``ys``
    (``base_rows``), and their 95 % half-widths from a bootstrap of those rows (seeded
    with the design's)."""
    from SALib.analyze import pawn

    def estimate(ix: np.ndarray) -> np.ndarray:
        return np.asarray(pawn.analyze(design.problem, xs[ix], ys[ix], S=PAWN_SLICES,
                                       seed=design.seed)["median"], float)

    point = estimate(np.arange(len(ys)))
    rng = np.random.default_rng(design.seed)
    boot = np.array([estimate(rng.integers(0, len(ys), len(ys)))
                     for _ in range(PAWN_RESAMPLES)])
    return point, Z95 * np.nanstd(boot, axis=0, ddof=1)


def pawn_null(design: Design, xs: np.ndarray, ys: np.ndarray) -> float:
    """The level a PAWN median reaches with no influence at all, as SALib's estimator
    gives it: the 95th percentile, over ``PAWN_NULL_PERMUTATIONS`` random permutations of
    the output against the inputs (which break every dependence) and over the parameters,
    of the PAWN medians of the independent rows ``xs``, ``ys``. A median of KS distances is
    biased upwards; a parameter below this level is not told from one without influence."""
    from SALib.analyze import pawn

    rng = np.random.default_rng(design.seed + 1)
    null = [np.asarray(pawn.analyze(design.problem, xs, rng.permutation(ys), S=PAWN_SLICES,
                                    seed=design.seed)["median"], float)
            for _ in range(PAWN_NULL_PERMUTATIONS)]
    return float(np.percentile(np.concatenate(null), 95))


def indices(design: Design, x: np.ndarray, y: np.ndarray, moment_free: bool = False
            ) -> pd.DataFrame:
    """Indices of one output ``y`` over the design rows ``x`` (rows in ``design_row``
    order, columns ``design.names``): one row per parameter, columns of COLUMNS but
    ``output``; ``moment_free``: PAWN beside (module docstring)."""
    table = _indices(design, x, y)
    rows = base_rows(design)
    xs, ys = np.asarray(x, dtype=float)[rows], np.asarray(y, dtype=float)[rows]
    # PAWN on every base row or not at all: the rows with an output are a conditional
    # sample otherwise (a Lyapunov exponent that only aperiodic runs have)
    if moment_free and np.isfinite(ys).all() and np.ptp(ys) > 0:
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore")
            table["pawn"], table["pawn_conf"] = pawn_indices(design, xs, ys)
            table["pawn_null"] = pawn_null(design, xs, ys)
        table["estimator"] = table["method"] + "+pawn"
    return table


def _indices(design: Design, x: np.ndarray, y: np.ndarray) -> pd.DataFrame:
    """The indices of the design's own method (``indices``)."""
    from SALib.analyze import morris, rbd_fast, sobol

    problem = design.problem
    y = np.asarray(y, dtype=float)
    x = np.asarray(x, dtype=float)
    if len(y) != design.rows:
        raise ValueError(f"{len(y)} outputs for a design of {design.rows} rows")
    d = len(design.names)
    keep = np.isfinite(y)
    if design.method == "morris":  # drop whole trajectories with a missing output
        keep = np.repeat(keep.reshape(-1, d + 1).all(axis=1), d + 1)
    note = "" if keep.all() else f"{int((~np.isfinite(y)).sum())} missing outputs"
    if design.method == "sobol" and not keep.all():
        return pd.DataFrame(_rows(design, design.method, None, 0, note + "; Sobol needs all"))
    if keep.sum() < 2 or np.ptp(y[keep]) == 0:
        why = "constant over the design" if keep.sum() >= 2 else "too few outputs"
        return pd.DataFrame(_rows(design, design.method, None, int(keep.sum()),
                                  "; ".join(filter(None, [note, why]))))
    kw = dict(num_resamples=RESAMPLES, conf_level=CONF_LEVEL, seed=design.seed)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # SALib's advice on N; the note carries n_used
        if design.method == "sobol":
            res = sobol.analyze(problem, y, calc_second_order=False, **kw)
        elif design.method == "morris":
            res = morris.analyze(problem, x[keep], y[keep], num_levels=design.levels, **kw)
        else:
            res = rbd_fast.analyze(problem, x[keep], y[keep], **kw)
    return pd.DataFrame(_rows(design, design.method, res, int(keep.sum()), note))


def group_columns(variants: pd.DataFrame, design: Design, axes=()) -> list[str]:
    """The columns that tell one copy of the design from another: case and the fixed axes."""
    return [c for c in dict.fromkeys(("case", *axes)) if c in variants
            and c not in design.names]


def group_keys(table: pd.DataFrame) -> list[str]:
    """The columns before ``output`` in a sensitivity table (``case``, ``gamma``...): which
    copy of the design a row belongs to."""
    return list(table.columns[: list(table.columns).index("output")])


def sensitivity_table(variants: pd.DataFrame, design: Design, axes=()) -> pd.DataFrame:
    """Every output's indices for every copy of the design (case x axis values): the
    columns of COLUMNS, after the group columns (``case``, ``gamma``, ...)."""
    groups = group_columns(variants, design, axes)
    parts = []
    for key, g in variants.groupby(groups, sort=True) if groups else [((), variants)]:
        key = key if isinstance(key, tuple) else (key,)
        g = g.sort_values("design_row")
        if len(g) != design.rows or (g.design_row.to_numpy() != np.arange(design.rows)).any():
            raise ValueError(f"group {dict(zip(groups, key, strict=True))}: {len(g)} of the "
                             f"design's {design.rows} rows; run the whole design first")
        x = g[design.names].to_numpy(float)
        for name, (y, unit) in outputs(g).items():
            t = indices(design, x, y, moment_free(name, unit))
            t.insert(0, "output", name)
            t.insert(1, "unit", unit)
            for col, val in zip(groups, key, strict=True):
                t.insert(groups.index(col), col, val)
            parts.append(t)
    target = design.target_halfwidth or TRUST_HALFWIDTH
    return trust(pd.concat(parts, ignore_index=True), target)


def trust(table: pd.DataFrame, target: float) -> pd.DataFrame:
    """``table`` with ``S1_trusted``, ``ST_trusted``, ``pawn_trusted``, ``trusted`` (every
    index the row has is trusted) and ``trust_note``: an index is trusted when its 95 %
    half-width is at most ``target`` and it lies in [0, 1] within its interval (a Sobol
    or PAWN index lives in [0, 1]; one outside by more than its interval is an estimator
    failing, not a value). A PAWN median below its no-effect level (``pawn_null``) is not
    ranked (``pawn_trusted`` false) without making the row untrusted: it says "no
    influence seen". A missing index is neither; Morris mu* is not checked (it has units)."""
    t = table.copy()
    notes = [[] for _ in range(len(t))]
    trusted = np.ones(len(t), dtype=bool)
    null = (t["pawn_null"].to_numpy(float) if "pawn_null" in t
            else np.full(len(t), np.nan))
    for col in ("S1", "ST", "pawn"):
        v, c = t[col].to_numpy(float), t[f"{col}_conf"].to_numpy(float)
        have = np.isfinite(v)
        wide = have & ~(c <= target)
        outside = have & ((v < -c) | (v > 1 + c))
        noise = have & (col == "pawn") & (v <= null)
        ok = have & ~wide & ~outside & ~noise
        t[f"{col}_trusted"] = np.where(have, ok, False)
        trusted &= ok | ~have | noise
        for i in np.flatnonzero(wide):
            notes[i].append(f"{col} has no interval" if not np.isfinite(c[i])
                            else f"{col} +-{c[i]:.2f} wider than {target:g}")
        for i in np.flatnonzero(outside):
            notes[i].append(f"{col} = {v[i]:.2f} outside [0, 1] beyond its interval")
        for i in np.flatnonzero(noise):
            notes[i].append(f"pawn {v[i]:.2f} below its no-effect level {null[i]:.2f}")
    has_any = np.isfinite(t[["S1", "ST", "pawn"]].to_numpy(float)).any(axis=1)
    t["trusted"] = trusted & has_any
    t["trust_note"] = ["; ".join(n) for n in notes]
    return t


def ranking(table: pd.DataFrame, output: str, trusted_only: bool = True, **where
            ) -> pd.Series:
    """Parameters of ``output`` (in the group ``where``) ranked by ST, else PAWN, else mu*,
    else S1 (an output with PAWN, a 0/1 or heavy-tailed one: by PAWN first): the trusted
    values only (``trust``), unless ``trusted_only`` is false. The Series is named after the
    index it ranks by."""
    t = table[table.output == output]
    for k, v in where.items():
        t = t[np.isclose(t[k], v)] if np.issubdtype(t[k].dtype, np.number) else t[t[k] == v]
    moment_free_first = "estimator" in t and t["estimator"].astype(str).str.contains(
        "pawn").any()
    order = ("pawn", "ST", "mu_star", "S1") if moment_free_first else ("ST", "pawn",
                                                                       "mu_star", "S1")
    for col in order:
        vals = t[col].where(t[f"{col}_trusted"]) if trusted_only and f"{col}_trusted" in t \
            else t[col]
        if vals.notna().any():
            return pd.Series(vals.to_numpy(), index=t["parameter"], name=col).dropna(
            ).sort_values(ascending=False, kind="stable")
    return pd.Series(dtype=float)


def output_label(name: str, unit: str) -> str:
    """An axis label for an output: 'pp y23 (µm)', 'contact fraction', ..."""
    pretty = re.sub(r"_(um|N)$", "", name).replace("_", " ").replace("liftoff", "lift-off")
    pretty = pretty.replace("per rev", "exponent")
    return pretty if unit in ("-", "0/1") else f"{pretty} ({unit.replace('um', 'µm')})"
