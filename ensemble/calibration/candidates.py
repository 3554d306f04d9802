"""Candidates: parameter values turned into a rotor and variant columns, and their checks.

A candidate is one value per parameter (``ensemble.calibration.spec.Parameter``). Applied in
file order, a parameter sets its rotor-file keys (its value; ``factor``: the file's value
times it; ``total``: a slice's length spread over its elements) or its variant column. The
result is what the candidate's study rows carry: ``rotor.<key>`` columns
(``ensemble.engine.rotors``) and variant columns.

Before anything is time-stepped, the constraint is checked on the modal model alone: the
first forward synchronous critical speeds of the fault-free rotor (gyroscopic, undamped,
pedestal pressed: ``ensemble.model.modal.critical_speeds``) within the tolerance of their
targets. Its ``solve`` parameters are found first, by least squares on
r_i = ln(n_i / n_i,target) over their ranges (``scipy.optimize.least_squares``, from the
rotor file's own values); a candidate whose residuals stay above the tolerance, or whose
rotor is not a valid rotor file, is infeasible, recorded with why, and not run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..model.assembly import RotorModel
from ..model.modal import critical_speeds
from ..model.rotor_file import RotorFileError, RotorSpec
from ..model.rotor_keys import element_slice, get_value, key_parts, with_values
from .spec import Calibration, Parameter

CRITICAL_MAX_FACTOR = 3.0  # critical speeds searched up to this x the highest target


@dataclass
class Resolved:
    """A candidate's rotor-file values ({key: value}) and variant columns ({column: value})."""

    rotor: dict
    columns: dict


def _slice_length(base: dict, key: str) -> int:
    name, index = key_parts(key)[-1]
    n = base["shaft"]["n_elements"]
    return len(range(n)[element_slice(index, n, key)])


def resolve(cal: Calibration, base: dict, values: dict) -> Resolved:
    """The rotor-file values and variant columns of parameter ``values`` ({name: value})."""
    rotor, columns = {}, {}
    for p in cal.parameters:
        v = values[p.name]
        if p.column is not None:
            columns[p.column] = v
            continue
        for key in p.keys:
            if p.mode == "factor":
                old = get_value(base, key)
                if not isinstance(old, (int, float)) or isinstance(old, bool):
                    raise RotorFileError(f"[parameters.{p.name}]: mode 'factor' needs one "
                                         f"number at {key!r} in the rotor file")
                rotor[key] = float(old) * float(v)
            elif p.mode == "total":
                rotor[key] = float(v) / _slice_length(base, key)
            else:
                rotor[key] = v
    return Resolved(rotor, columns)


def rotor_of(cal: Calibration, base: dict, values: dict) -> RotorSpec:
    """The candidate's rotor, checked as a rotor file."""
    return with_values(base, resolve(cal, base, values).rotor, f"candidate {values}")


def forward_critical_speeds(spec: RotorSpec, n: int, max_rpm: float) -> list[float]:
    """The first n forward synchronous critical speeds (r/min) of the fault-free rotor."""
    crit = [c.rpm for c in critical_speeds(RotorModel(spec).matrices(), max_rpm)
            if c.whirl == "forward"]
    return crit[:n]


@dataclass
class Check:
    """A candidate after its constraint: all parameter values (solved ones filled in), the
    critical speeds (r/min, NaN where missing), their relative residuals, and whether it is
    feasible, with why not."""

    values: dict
    rpm: list[float]
    residuals: list[float]
    feasible: bool
    note: str = ""


def _speeds(cal: Calibration, base: dict, values: dict) -> np.ndarray:
    target = cal.constraints.rpm
    crit = forward_critical_speeds(rotor_of(cal, base, values), len(target),
                                   CRITICAL_MAX_FACTOR * target[-1])
    return np.array(crit + [math.nan] * (len(target) - len(crit)))


def check(cal: Calibration, base: dict, values: dict) -> Check:
    """Solve the constraint's parameters for the fitted ``values``, then check it."""
    values = dict(values)
    cons = cal.constraints
    if cons is None:
        try:
            rotor_of(cal, base, values)
        except RotorFileError as exc:
            return Check(values, [], [], False, str(exc))
        return Check(values, [], [], True)
    target = np.array(cons.rpm)
    solved = cal.solved
    note = ""
    if solved:
        note = _solve(cal, base, values, solved, target)
    try:
        rpm = _speeds(cal, base, values)
    except RotorFileError as exc:
        return Check(values, [math.nan] * len(target), [math.nan] * len(target), False,
                     note or str(exc))
    res = rpm / target - 1.0
    ok = bool(np.all(np.abs(res) <= cons.tolerance))
    if not ok and not note:
        worst = int(np.nanargmax(np.abs(np.where(np.isnan(res), np.inf, res))))
        note = (f"critical speed {worst + 1}: {rpm[worst]:.1f} r/min against "
                f"{target[worst]:.1f} (tolerance {cons.tolerance:.1%})")
    return Check(values, rpm.tolist(), res.tolist(), ok, "" if ok else note)


def _solve(cal: Calibration, base: dict, values: dict, solved: tuple[Parameter, ...],
           target: np.ndarray) -> str:
    """Fill ``values`` with the solved parameters (in place); '' or why it failed."""
    def start(p: Parameter) -> float:
        try:
            own = resolve_start(p, base)
            return min(max(p.to_unit(own), 0.0), 1.0)
        except (RotorFileError, ValueError, TypeError, ZeroDivisionError):
            return 0.5

    def residual(u):
        trial = {**values, **{p.name: p.from_unit(x) for p, x in zip(solved, u, strict=True)}}
        try:
            rpm = _speeds(cal, base, trial)
        except RotorFileError:
            return np.full(len(target), 10.0)  # outside what a rotor file allows
        return np.log(np.where(np.isnan(rpm), 10 * target, rpm) / target)

    u0 = np.array([start(p) for p in solved])
    try:
        # To 1e-4 of the speeds (the tolerance is a share of a per cent, typically 1e-2).
        r = least_squares(residual, u0, bounds=(0.0, 1.0), x_scale=0.1, xtol=1e-8,
                          ftol=1e-8, diff_step=1e-6)
    except ValueError as exc:
        return f"solving {', '.join(p.name for p in solved)}: {exc}"
    for p, x in zip(solved, r.x, strict=True):
        values[p.name] = p.from_unit(x)
    if np.any(np.abs(np.expm1(r.fun)) > cal.constraints.tolerance):
        return (f"no {', '.join(p.name for p in solved)} within their ranges meets the "
                f"critical speeds (residuals {', '.join(f'{np.expm1(f):+.2%}' for f in r.fun)})")
    return ""


def resolve_start(p: Parameter, base: dict) -> float:
    """The rotor file's own value of a solved parameter (where the solve starts)."""
    key = p.keys[0]
    v = get_value(base, key)
    v = v[0] if isinstance(v, list) else v
    if p.mode == "factor":
        return 1.0
    if p.mode == "total":
        return float(v) * _slice_length(base, key)
    return float(v)
