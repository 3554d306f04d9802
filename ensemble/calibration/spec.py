"""Calibration files: what a calibration varies, what it must keep, what it fits to.

    name = "calibrate_paper_speed"     # also the output folder's name
    title = "..."
    study = "paper_speed"              # the sweep file whose labels are fitted (a built-in
                                       # name, or a path relative to this file)
    rotor = "default"                  # optional: the rotor calibrated (default: the study's)
    chunk_size = 72                    # optional: variants per chunk of a wave

    [target]                           # the published motion types (ensemble.calibration.target)
    file = "paper_speed_regimes.csv"   # relative to this file

    [settings]                         # the candidates' runs: overrides of the study's settings
    verify = false

    [parameters.unbalance]             # one table per fitted (or solved) parameter
    rotor = ["disc[0].unbalance", "disc[1].unbalance"]   # rotor-file keys it sets
    low = 1.56e-4                      # SI, the rotor file's units
    high = 1.56e-2
    scale = "log"                      # "linear" (default) or "log"
    unit = "g m"                       # optional: the unit its figures show
    mode = "value"                     # "value" (default): the value at every key;
                                       # "factor": x the rotor file's value there;
                                       # "total": a slice's length, spread evenly over it
    [parameters.beta_on]
    rotor = "damping.beta_on"
    choices = ["structure", "shaft"]   # a reading: one of these (no range)
    [parameters.gravity]
    column = "gravity"                 # a variant column instead of rotor-file keys

    [constraints.critical_speeds]      # checked on the modal model before any time step
    rpm = [1680.0, 6450.0]             # the first forward synchronous critical speeds
    tolerance = 0.01                   # relative
    solve = ["shaft_diameter", "span_2"]   # parameters solved so that they hold (optional)

    [design]                           # the first wave: space-filling (ensemble.analysis.design)
    method = "lhs"                     # "lhs", "sobol" or "random"
    n = 64
    seed = 2026
    [refine]                           # then waves of local refinement around the best
    rounds = 2
    around = 4                         # best candidates refined around
    n = 16                             # candidates per round
    width = 0.25                       # half-width of the first box, share of each range
    shrink = 0.5                       # each later box: this x the one before
    verify = 8                         # the best 8 rerun with the study's own settings
                                       # (its verification): the best is then the one with
                                       # the most matches whose labels are robust (0: none)

Parameters are applied in file order. Rotor keys are those of ``ensemble.model.rotor_keys``;
node numbers cannot be changed (the roles stay). Every error names its key and what is
allowed, before anything runs.
"""

from __future__ import annotations

import copy
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..engine.variants import KNOWN, RANGES
from ..model.rotor_file import RotorFileError, load_rotor
from ..model.rotor_keys import get_value, key_parts, rotor_table, set_value
from ..study.sweep import Sweep, SweepError, load_sweep, resolve, rotor_of

TOP_KEYS = {"name", "title", "description", "study", "rotor", "chunk_size", "target",
            "settings", "parameters", "constraints", "design", "refine"}
PARAM_KEYS = {"rotor", "column", "low", "high", "scale", "unit", "mode", "choices"}
MODES = ("value", "factor", "total")
DESIGN_METHODS = ("lhs", "sobol", "random")
# Variant columns a parameter may set: the numeric parameters and the per-row gravity.
COLUMNS = set(RANGES) | {"gravity"}
# Display units of the figures and tables: the factor from SI.
UNITS = {"": 1.0, "m": 1.0, "mm": 1e3, "um": 1e6, "kg": 1.0, "g": 1e3, "kg m": 1.0,
         "g m": 1e3, "N/m": 1.0, "MN/m": 1e-6, "N s/m": 1.0, "1/s": 1.0, "s": 1.0,
         "Pa": 1.0, "GPa": 1e-9, "kg/m^3": 1.0}


class CalibrationError(ValueError):
    """A calibration file that cannot be run; the message names the key."""


@dataclass(frozen=True)
class Parameter:
    """A value the calibration varies: at rotor-file ``keys`` or at variant ``column``."""

    name: str
    keys: tuple[str, ...] = ()
    column: str | None = None
    low: float | None = None
    high: float | None = None
    scale: str = "linear"
    mode: str = "value"
    choices: tuple | None = None
    unit: str = ""

    @property
    def categorical(self) -> bool:
        return self.choices is not None

    def from_unit(self, u: float):
        """The value at unit coordinate u in [0, 1]: its range (log or linear), or one of
        its choices (equal shares of [0, 1])."""
        u = min(max(float(u), 0.0), 1.0)
        if self.categorical:
            return self.choices[min(int(u * len(self.choices)), len(self.choices) - 1)]
        if self.scale == "log":
            return self.low * (self.high / self.low) ** u
        return self.low + (self.high - self.low) * u

    def to_unit(self, value) -> float:
        """The unit coordinate of ``value`` (a choice: the middle of its share)."""
        if self.categorical:
            return (self.choices.index(value) + 0.5) / len(self.choices)
        if self.scale == "log":
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)

    @property
    def display(self) -> float:
        """Factor from SI to the parameter's display unit."""
        return UNITS[self.unit]

    def label(self) -> str:
        return f"{self.name} ({self.unit})" if self.unit else self.name


@dataclass(frozen=True)
class CriticalSpeeds:
    """The first forward synchronous critical speeds (r/min) within ``tolerance``
    (relative), ``solve``: parameters solved so that they hold."""

    rpm: tuple[float, ...]
    tolerance: float
    solve: tuple[str, ...] = ()


@dataclass(frozen=True)
class Refine:
    rounds: int = 0
    around: int = 4
    n: int = 16
    width: float = 0.25
    shrink: float = 0.5
    verify: int = 0


@dataclass
class Calibration:
    """A checked calibration file."""

    name: str
    title: str
    study: Sweep
    study_path: Path
    rotor: str | None  # None: the built-in rotor
    target_path: Path
    settings: dict  # overrides of the study's [settings]
    parameters: tuple[Parameter, ...]
    constraints: CriticalSpeeds | None
    design: dict
    refine: Refine
    chunk_size: int
    source: str = ""
    text: str = ""
    extra: dict = field(default_factory=dict)

    @property
    def free(self) -> tuple[Parameter, ...]:
        """The parameters the design samples (the others are solved by a constraint)."""
        solved = set(self.constraints.solve) if self.constraints else set()
        return tuple(p for p in self.parameters if p.name not in solved)

    @property
    def solved(self) -> tuple[Parameter, ...]:
        solved = self.constraints.solve if self.constraints else ()
        by_name = {p.name: p for p in self.parameters}
        return tuple(by_name[s] for s in solved)


def _number(raw: dict, key: str, where: str, default=None, low=None, low_open=False,
            integer=False):
    v = raw.get(key, default)
    if v is None:
        raise CalibrationError(f"{where}.{key}: required")
    kind = int if integer else (int, float)
    if isinstance(v, bool) or not isinstance(v, kind) or (
            isinstance(v, float) and not math.isfinite(v)):
        raise CalibrationError(f"{where}.{key}: {v!r}; allowed "
                               f"{'an integer' if integer else 'a finite number'}")
    if low is not None and (v <= low if low_open else v < low):
        raise CalibrationError(f"{where}.{key}: {v!r}; allowed {'>' if low_open else '>='} "
                               f"{low:g}")
    return v


def _check_keys(raw, allowed: set[str], where: str) -> None:
    if not isinstance(raw, dict):
        raise CalibrationError(f"{where}: a table")
    bad = sorted(set(raw) - allowed)
    if bad:
        raise CalibrationError(f"{where}.{bad[0]}: unknown key; allowed "
                               f"{', '.join(sorted(allowed))}")


def _parameter(name: str, raw) -> Parameter:  # noqa: C901, PLR0912 - one check per key
    where = f"[parameters.{name}]"
    _check_keys(raw, PARAM_KEYS, where)
    keys = raw.get("rotor", ())
    keys = (keys,) if isinstance(keys, str) else tuple(keys)
    column = raw.get("column")
    if bool(keys) == (column is not None):
        raise CalibrationError(f"{where}: give rotor (rotor-file keys) or column (a variant "
                               f"column), one of them")
    for k in keys:
        if not isinstance(k, str):
            raise CalibrationError(f"{where}.rotor: {k!r} is not a rotor-file key")
        try:
            key_parts(k)
        except RotorFileError as exc:
            raise CalibrationError(f"{where}.rotor: {exc}") from None
    if column is not None and column not in COLUMNS:
        raise CalibrationError(f"{where}.column: {column!r}; allowed {', '.join(sorted(COLUMNS))}")
    mode = raw.get("mode", "value")
    if mode not in MODES:
        raise CalibrationError(f"{where}.mode: {mode!r}; allowed {', '.join(MODES)}")
    if mode != "value" and column is not None:
        raise CalibrationError(f"{where}.mode: {mode!r} applies to rotor keys; a column takes "
                               f"its value")
    if mode == "total" and not all(k.endswith("]") for k in keys):
        raise CalibrationError(f"{where}.mode: 'total' spreads a length over a slice "
                               f"(shaft.element_length[a:b])")
    unit = raw.get("unit", "")
    if unit not in UNITS:
        raise CalibrationError(f"{where}.unit: {unit!r}; allowed {', '.join(map(repr, UNITS))}")
    if "choices" in raw:
        choices = raw["choices"]
        if not isinstance(choices, list) or len(choices) < 2 or len(set(map(repr, choices))) \
                != len(choices):
            raise CalibrationError(f"{where}.choices: a list of at least two distinct values")
        if {"low", "high", "scale"} & set(raw):
            raise CalibrationError(f"{where}: choices or a range (low, high), not both")
        if mode != "value":
            raise CalibrationError(f"{where}.mode: choices take mode 'value'")
        return Parameter(name, keys, column, choices=tuple(choices), unit=unit)
    low = _number(raw, "low", where)
    high = _number(raw, "high", where)
    scale = raw.get("scale", "linear")
    if scale not in ("linear", "log"):
        raise CalibrationError(f"{where}.scale: {scale!r}; allowed 'linear' or 'log'")
    if not low < high:
        raise CalibrationError(f"{where}: need low < high (got {low:g}, {high:g})")
    if scale == "log" and low <= 0:
        raise CalibrationError(f"{where}: a log range needs low > 0 (got {low:g})")
    if column is not None:
        lo, lo_open, hi, _ = RANGES.get(column, (-math.inf, False, math.inf, ""))
        if (low <= lo if lo_open else low < lo) or high > hi:
            raise CalibrationError(f"{where}: [{low:g}, {high:g}] leaves the range of column "
                                   f"{column!r}, {'(' if lo_open else '['}{lo:g}, {hi:g}]")
    return Parameter(name, keys, column, float(low), float(high), scale, mode, unit=unit)


def _constraints(raw, names: list[str]) -> CriticalSpeeds | None:
    if not raw:
        return None
    _check_keys(raw, {"critical_speeds"}, "[constraints]")
    where = "[constraints.critical_speeds]"
    c = raw["critical_speeds"]
    _check_keys(c, {"rpm", "tolerance", "solve"}, where)
    rpm = c.get("rpm")
    if not isinstance(rpm, list) or not rpm or any(
            isinstance(x, bool) or not isinstance(x, (int, float)) or x <= 0 for x in rpm):
        raise CalibrationError(f"{where}.rpm: a list of critical speeds (r/min, > 0)")
    if sorted(rpm) != rpm:
        raise CalibrationError(f"{where}.rpm: lowest first")
    tol = _number(c, "tolerance", where, low=0.0, low_open=True)
    solve = tuple(c.get("solve", ()))
    for s in solve:
        if s not in names:
            raise CalibrationError(f"{where}.solve: {s!r} is not a parameter; allowed "
                                   f"{', '.join(names)}")
    if len(solve) > len(rpm):
        raise CalibrationError(f"{where}.solve: {len(solve)} parameters for {len(rpm)} "
                               f"critical speeds; allowed at most as many as speeds")
    return CriticalSpeeds(tuple(float(x) for x in rpm), float(tol), solve)


def _design(raw) -> dict:
    _check_keys(raw, {"method", "n", "seed"}, "[design]")
    method = raw.get("method", "lhs")
    if method not in DESIGN_METHODS:
        raise CalibrationError(f"[design].method: {method!r}; allowed "
                               f"{', '.join(DESIGN_METHODS)}")
    n = _number(raw, "n", "[design]", low=1, integer=True)
    if method == "sobol" and n & (n - 1):
        raise CalibrationError(f"[design].n: {n}; a Sobol design needs a power of 2")
    return {"method": method, "n": n, "seed": _number(raw, "seed", "[design]", default=0,
                                                      low=0, integer=True)}


def _refine(raw) -> Refine:
    _check_keys(raw, {"rounds", "around", "n", "width", "shrink", "verify"}, "[refine]")
    w = "[refine]"
    r = Refine(_number(raw, "rounds", w, 0, low=0, integer=True),
               _number(raw, "around", w, 4, low=1, integer=True),
               _number(raw, "n", w, 16, low=1, integer=True),
               float(_number(raw, "width", w, 0.25, low=0.0, low_open=True)),
               float(_number(raw, "shrink", w, 0.5, low=0.0, low_open=True)),
               _number(raw, "verify", w, 0, low=0, integer=True))
    if r.width > 0.5 or r.shrink > 1:
        raise CalibrationError(f"{w}: width <= 0.5 and shrink <= 1 (got {r.width}, {r.shrink})")
    return r


def load_calibration(path) -> Calibration:
    """Read and check a calibration file (a path, or a built-in name)."""
    try:
        p = resolve(str(path), calibration=True)
    except SweepError as exc:
        raise CalibrationError(str(exc)) from None
    text = p.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise CalibrationError(f"{p}: not valid TOML: {exc}") from None
    try:
        return _build(data, p, text)
    except (CalibrationError, SweepError) as exc:
        raise CalibrationError(f"{p}: {exc}") from None


def _build(data: dict, path: Path, text: str) -> Calibration:
    _check_keys(data, TOP_KEYS, "the file")
    for key in ("study", "target", "parameters", "design"):
        if key not in data:
            raise CalibrationError(f"{key}: required")
    study_path = _relative(path, data["study"])
    study = load_sweep(str(study_path))
    rotor = study.rotor if "rotor" not in data else rotor_of(data["rotor"], path)
    target = data["target"]
    _check_keys(target, {"file"}, "[target]")
    if "file" not in target:
        raise CalibrationError("[target].file: required")
    target_path = _relative(path, target["file"], "[target].file")
    raw_params = data["parameters"]
    if not isinstance(raw_params, dict) or not raw_params:
        raise CalibrationError("[parameters]: at least one parameter table")
    params = tuple(_parameter(k, v) for k, v in raw_params.items())
    settings = data.get("settings", {})
    _check_keys(settings, set(study.settings.__dataclass_fields__), "[settings]")
    for p in params:
        if p.column is not None and p.column in KNOWN and p.column in study.grid.columns:
            raise CalibrationError(f"[parameters.{p.name}].column: {p.column!r} is set by the "
                                   f"study itself; a parameter is fitted or fixed")
    cons = _constraints(data.get("constraints"), [p.name for p in params])
    if cons is not None:
        for s in cons.solve:
            if next(p for p in params if p.name == s).categorical:
                raise CalibrationError(f"[constraints.critical_speeds].solve: {s!r} has "
                                       f"choices; a solved parameter needs a range")
    _check_rotor_keys(params, rotor)
    chunk = _number(data, "chunk_size", "the file", default=study.chunk_size, low=1,
                    integer=True)
    cal = Calibration(data.get("name", path.stem), data.get("title", path.stem), study,
                      study_path, rotor, target_path, settings, params, cons,
                      _design(data["design"]), _refine(data.get("refine", {})), chunk,
                      str(path), text)
    if not cal.free:
        raise CalibrationError("[parameters]: every parameter is solved; at least one must be "
                               "fitted")
    return cal


def _check_rotor_keys(params: tuple[Parameter, ...], rotor: str | None) -> None:
    """Every rotor key names a value the rotor file can hold (a factor: one it gives)."""
    base = rotor_table(load_rotor(rotor))
    for p in params:
        for key in p.keys:
            try:
                set_value(copy.deepcopy(base), key, p.from_unit(0.5))
                if p.mode == "factor":
                    old = get_value(base, key)
                    if isinstance(old, (list, bool, str)):
                        raise RotorFileError(f"rotor key {key!r}: mode 'factor' needs one "
                                             f"number there")
            except RotorFileError as exc:
                raise CalibrationError(f"[parameters.{p.name}].rotor: {exc}") from None


def _relative(path: Path, name, key: str = "study") -> Path:
    """A file named in the calibration file: relative to it, or a built-in sweep's name."""
    if not isinstance(name, str):
        raise CalibrationError(f"{key}: {name!r} is not a file name")
    p = (path.parent / name)
    if p.is_file():
        return p.resolve()
    if key == "study":
        try:
            return resolve(name)
        except SweepError as exc:
            raise CalibrationError(f"study: {exc}") from None
    raise CalibrationError(f"{key}: {name!r} is not a file (relative to {path.parent})")
