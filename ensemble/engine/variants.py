"""Variant tables: one row a variant, validated and filled in before any kernel runs.

Columns (SI; any not given takes the rotor file's value or the default below):

| column | meaning | allowed |
|---|---|---|
| ``gamma`` | spin speed / omega_n1 (required unless ``speed_rpm``) | (0, 50] |
| ``speed_rpm`` | spin speed in r/min, instead of gamma | (0, 50 omega_n1] |
| ``case`` | ``rub``, ``looseness``, ``coupled`` or ``healthy``: sets ``rub`` / ``looseness`` | |
| ``rub``, ``looseness`` | fault switches (bool) | |
| ``gap`` | rub clearance g_0 (m) | (0, 0.01] |
| ``eps_N``, ``eps_T`` | normal / tangential contact penalty (N/m); eps_T defaults to eps_N | > 0 |
| ``c_rub`` | contact damping (N s/m) | >= 0 |
| ``mu`` | Coulomb friction coefficient | [0, 10] |
| ``kappa`` | bolt stiffness, k_b1 = 2 x 10^kappa N/m, c_b1 = 2000 / 2^(8 - kappa) | [-4, 12] |
| ``k_b1``, ``c_b1`` | lifted stiffness (N/m) and damping (N s/m); default kappa 4 | > 0, >= 0 |
| ``k_b2`` | stiffness of the loosened bolts past delta_1 (N/m); default k_b - k_b1 | >= 0 |
| ``delta_1`` | clearance of the loosened bolts (m); default inf ("delta_1 > y_p") | > 0 |
| ``pedestal_law`` | ``exact`` [2] or ``simplified`` [3] | |
| ``slip`` | ``nodal`` (the source's delta z_23) or ``surface`` (+ R Omega dt) | |
| ``unbalance_scale`` | factor on the rotor file's unbalance | [0, 1000] |
| ``record`` | keep the time history of this variant (bool) | |
| ``gravity`` | gravity on for this row (bool); default ``IntegrationSettings.gravity`` | |
| ``variant_id`` | integer id, unique (default 0, 1, ...) | |
| ``rotor.<key>`` | a rotor-file value for this row (``ensemble.engine.rotors``) | the file's |

Columns named ``study``, ``label``, ``design_row``, ``start``, ``cell``, ``start_seed``,
``start_box``, ``direction``, ``step`` or starting with ``tag_`` are carried through untouched;
any other column is an error (a misspelt parameter must not be ignored silently).
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..faults import FAULTS
from ..faults.parameters import Parameter, VariantError, row_name
from ..model.assembly import RotorModel

ROTOR_PREFIX = "rotor."  # rotor-file values per row (ensemble.engine.rotors)

# A variant's faults are a set of the switched faults' names (``NAME``), the column
# ``faults`` ("rub+pedestal", registry order; "none"); the source's names of the four sets
# of the rub and the loosened pedestal are their aliases, the column ``case``.
SWITCHED = tuple(f for f in FAULTS if f.SWITCH is not None)  # (a fault without is always on)
NO_FAULTS = "none"
ALIASES = {"rub": ("rub",), "looseness": ("pedestal",), "coupled": ("rub", "pedestal"),
           "healthy": ()}
# case -> each switched fault on or off (SWITCHED order)
CASES = {case: tuple(f.NAME in names for f in SWITCHED) for case, names in ALIASES.items()}

# The engine's parameters, then each fault's (its ``PARAMETERS``); RANGES[column] = (low,
# low_open, high, unit) for the numeric checks.
ENGINE_PARAMETERS = (Parameter("gamma", 0.0, 50.0, low_open=True, meaning="speed / omega_n1"),)
SCALE_PARAMETERS = (Parameter("unbalance_scale", 0.0, 1000.0,
                              meaning="factor on the rotor file's unbalance"),)
PARAMETERS = (*ENGINE_PARAMETERS, *(p for f in FAULTS for p in f.PARAMETERS),
              *SCALE_PARAMETERS)
RANGES = {p.name: p.range for p in PARAMETERS}
INFINITE = {p.name for p in PARAMETERS if p.infinite}  # columns that may be inf
CHOICES = {k: v for f in FAULTS for k, v in f.CHOICES.items()}
SWITCHES = tuple(f.SWITCH for f in SWITCHED)
FLAGS = (*SWITCHES, "record")
KNOWN = (set(RANGES) | set(CHOICES) | set(FLAGS)
         | {"speed_rpm", "variant_id", "gravity", "case", "faults"})
# design_row: ensemble.analysis.design; start, cell, start_seed, start_box: ensemble.engine.starts;
# direction, step: ensemble.study.continuation
PASSTHROUGH = ("study", "label", "design_row", "start", "cell", "start_seed", "start_box",
               "direction", "step")


def _check_range(df: pd.DataFrame, col: str, rows: np.ndarray | None = None) -> None:
    """Every value of ``col`` (or of the ``rows`` given) within RANGES[col]."""
    lo, lo_open, hi, unit = RANGES[col]
    vals = pd.to_numeric(df[col], errors="coerce").to_numpy(dtype=float)
    bad_lo = vals <= lo if lo_open else vals < lo
    bad = np.isnan(vals) | bad_lo | (vals > hi)
    if rows is not None:
        bad &= rows
    if col in INFINITE:
        bad &= ~(vals == math.inf)
    if bad.any():
        r = int(np.flatnonzero(bad)[0])
        rng = f"{'(' if lo_open else '['}{lo:g}, {hi:g}]{unit}"
        val = df[col].iloc[r]
        number = isinstance(val, (int, float, np.number)) and not isinstance(val, bool)
        what = "is out of range" if number else "is not a number"
        val = float(val) if number else val
        raise VariantError(f"{row_name(df, r)}, column {col!r}: {val!r} {what}; allowed "
                           f"{'numbers in ' if not number else ''}{rng}")


def prepare(variants: pd.DataFrame, model: RotorModel, pedestal_law: str = "exact",
            slip: str = "nodal") -> pd.DataFrame:
    """Validate ``variants`` and return a full table: every parameter filled, SI units."""
    if not isinstance(variants, pd.DataFrame) or len(variants) == 0:
        raise VariantError("variants must be a non-empty pandas DataFrame, one row a variant")
    df = variants.reset_index(drop=True).copy()
    unknown = [c for c in df.columns
               if c not in KNOWN and c not in PASSTHROUGH
               and not str(c).startswith(("tag_", ROTOR_PREFIX))]
    if unknown:
        raise VariantError(f"variants column {unknown[0]!r} is not a parameter; allowed: "
                           f"{', '.join(sorted(KNOWN))} (and {', '.join(PASSTHROUGH)}, "
                           f"tag_*, {ROTOR_PREFIX}<rotor-file key>)")
    if "variant_id" not in df:
        df.insert(0, "variant_id", np.arange(len(df)))
    ids = pd.to_numeric(df["variant_id"], errors="coerce")
    if ids.isna().any() or (ids != ids.round()).any() or ids.duplicated().any():
        r = int(np.flatnonzero(ids.isna() | (ids != ids.round()) | ids.duplicated())[0])
        raise VariantError(f"variants row {r}, column 'variant_id': ids must be unique integers")
    df["variant_id"] = ids.astype("int64")
    for col, allowed in CHOICES.items():
        if col in df:
            bad = ~df[col].isin(allowed)
            if bad.any():
                r = int(np.flatnonzero(bad)[0])
                raise VariantError(f"{row_name(df, r)}, column {col!r}: {df[col].iloc[r]!r}; "
                                   f"allowed {', '.join(allowed)}")
    _fill_speed(df, model)
    _fill_faults(df)
    df["unbalance_scale"] = (df["unbalance_scale"].fillna(1.0) if "unbalance_scale" in df
                             else 1.0)
    choices = {"pedestal_law": pedestal_law, "slip": slip}  # the settings' defaults
    for f in FAULTS:
        f.fill_variants(df, model.spec, choices, _check_range)
    for col in RANGES:
        _check_range(df, col)
    return df


def _fill_speed(df: pd.DataFrame, model: RotorModel) -> None:
    if "gamma" not in df and "speed_rpm" not in df:
        raise VariantError("variants need a 'gamma' (speed / omega_n1) or 'speed_rpm' column")
    if "speed_rpm" in df:
        rpm = pd.to_numeric(df["speed_rpm"], errors="coerce")
        gamma = rpm / model.omega_n1_rpm
        if "gamma" in df:
            # Both given is fine where they agree (a table that was prepared before).
            agree = np.isclose(df["gamma"].to_numpy(float), gamma.to_numpy(float), rtol=1e-9)
            both = df["gamma"].notna() & rpm.notna() & ~agree
            if both.any():
                r = int(np.flatnonzero(both)[0])
                raise VariantError(f"{row_name(df, r)}: give 'gamma' or 'speed_rpm', not both")
            df["gamma"] = df["gamma"].fillna(gamma)
        else:
            df["gamma"] = gamma
    _check_range(df, "gamma")
    df["gamma"] = df["gamma"].astype(float)
    df["speed_rpm"] = df["gamma"] * model.omega_n1_rpm


def ordered_cases(cases) -> list[str]:
    """The distinct ``cases`` in the order of CASES (the source's), then any other fault
    set by name: the order of figures and atlas tabs."""
    present = set(cases)
    return [c for c in CASES if c in present] + sorted(present - set(CASES))


def fault_set(value, where: str = "faults") -> tuple[bool, ...]:
    """Each switched fault on or off (SWITCHED order) from a fault set: names in a list,
    tuple or set, or joined by "+" ("rub+pedestal"; "none" or "" for none)."""
    if isinstance(value, str):
        names = [] if value.strip() in ("", NO_FAULTS) else value.split("+")
    elif isinstance(value, (list, tuple, set, frozenset, np.ndarray)):
        names = list(value)
    else:
        raise VariantError(f"{where}: {value!r}; a list of fault names or names joined by '+'")
    known = [f.NAME for f in SWITCHED]
    bad = [n for n in names if str(n).strip() not in known]
    if bad:
        raise VariantError(f"{where}: {bad[0]!r} is not a fault; allowed "
                           f"{', '.join(known)} (or {NO_FAULTS!r})")
    names = {str(n).strip() for n in names}
    return tuple(name in names for name in known)


def case_switches(case, where: str = "case") -> tuple[bool, ...]:
    """Each switched fault on or off for a ``case``: one of the source's names (CASES) or
    a fault set's text ("rub+crack")."""
    if isinstance(case, str) and case in CASES:
        return CASES[case]
    try:
        return fault_set(case, where)
    except VariantError:
        raise VariantError(f"{where}: {case!r}; allowed {', '.join(CASES)}, or a set of "
                           f"faults joined by '+' ({', '.join(f.NAME for f in SWITCHED)})"
                           ) from None


def case_of(on) -> str:
    """The case of switches ``on``: the source's name where the set has one, else its
    faults' text."""
    return next((k for k, v in CASES.items() if v == tuple(on)), None) or fault_names(on)


def fault_names(on) -> str:
    """The ``faults`` text of switches ``on`` (SWITCHED order): "rub+pedestal", or "none"."""
    return "+".join(f.NAME for f, o in zip(SWITCHED, on, strict=True) if o) or NO_FAULTS


def _blank(value) -> bool:
    """A cell left empty: None or NaN (a fault set may be a list, so not pd.isna)."""
    return value is None or (isinstance(value, float) and math.isnan(value))


def _fill_faults(df: pd.DataFrame) -> None:
    case = df["case"] if "case" in df else pd.Series([None] * len(df))
    named = [None if _blank(c) else case_switches(c, f"{row_name(df, r)}, column 'case'")
             for r, c in enumerate(case)]
    if "faults" in df:
        sets = [None if _blank(f) else fault_set(f, f"{row_name(df, r)}, column 'faults'")
                for r, f in enumerate(df["faults"])]
        for r, (s, c) in enumerate(zip(sets, named, strict=True)):
            if s is not None and c is not None and s != c:
                raise VariantError(f"{row_name(df, r)}, column 'faults': "
                                   f"{df['faults'].iloc[r]!r} contradicts case "
                                   f"{case.iloc[r]!r}")
        named = [c if c is not None else s for c, s in zip(named, sets, strict=True)]
    for k, col in enumerate(SWITCHES):
        from_case = pd.Series([None if c is None else c[k] for c in named], index=df.index,
                              dtype=object)
        given = df[col] if col in df else pd.Series([None] * len(df))
        clash = given.notna() & from_case.notna() & (given.astype(object) != from_case)
        if clash.any():
            r = int(np.flatnonzero(clash)[0])
            raise VariantError(f"{row_name(df, r)}, column {col!r}: contradicts case "
                               f"{case.iloc[r]!r}")
        df[col] = given.where(given.notna(), from_case).fillna(False).astype(bool)
    df["record"] = df["record"].fillna(False).astype(bool) if "record" in df else False
    if "gravity" in df:  # missing values take the settings' (ensemble.engine.rotors)
        bad = ~df["gravity"].map(lambda g: g is None or g is pd.NA or isinstance(
            g, (bool, np.bool_)) or (isinstance(g, float) and math.isnan(g)))
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            raise VariantError(f"{row_name(df, r)}, column 'gravity': {df['gravity'].iloc[r]!r}; "
                               f"allowed true or false")
    on = list(zip(*(df[s] for s in SWITCHES), strict=True))
    df["case"] = [case_of(o) for o in on]
    df["faults"] = [fault_names(o) for o in on]
