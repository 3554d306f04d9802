"""Sweep files: a declarative TOML description of a set of variants.

    name = "paper_speed"              # also the output folder's name
    title = "Speed study (section 3.1)"
    rotor = "default"                 # a built-in rotor's name, or a rotor file (relative to
                                      # the sweep file)
    grid = "full"                     # "full": every combination of the axes; "zip": in step
    chunk_size = 256                  # variants per chunk (the unit of crash safety)
    record = true                     # histories: true, false, or a table of axis values
    [settings]                        # ensemble.engine.integration.IntegrationSettings fields
    record_revs = 256
    [fixed]                           # every variant (any variant-table column)
    gap = 80e-6
    [[cases]]                         # one block per case, with its own overrides
    case = "looseness"
    delta_1 = 1e-3
    [axes]                            # lists, or {start, stop, step} (stop included)
    gamma = { start = 0.5, stop = 6.0, step = 0.5 }
    [report]                          # figure choices (ensemble.report)

    starts = 8                        # starts per cell: 0 at rest, the others random
    start_seed = 2026                 # (ensemble.engine.starts); start_box = 2.0
    continue = "gamma"                # or: each gamma starts where the last one ended,
                                      # up and down (ensemble.study.continuation)

A ``[refine]`` table makes the grid adaptive: the axes give the coarse grid, which is
refined wave after wave where the watched labels change (``ensemble.study.refine``).

Instead of (or besides) ``[axes]``, a ``[design]`` table samples parameter ranges (Sobol,
Morris, Latin hypercube, random: ``ensemble.analysis.design``); the axes then repeat the whole
design at each of their combinations, and every row records its ``design_row``.

A shorthand ``cases = ["rub", "coupled"]`` is accepted, and a case may be given by its fault
set, ``faults = ["rub", "pedestal"]`` (the rows carry the source's name of the set). Errors
name the key (and the line, for TOML syntax errors) and what is allowed; the variant table is
then validated by ``ensemble.engine.variants.prepare``: before anything runs on a probe of
every case and each axis's extremes (``ensemble.study.grid``), then each chunk as it is made.
"""

from __future__ import annotations

import dataclasses
import math
import re
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.design import Design, DesignError, parse_design
from ..engine.integration import IntegrationSettings
from ..engine.starts import DEFAULT_BOX
from ..engine.variants import (
    CASES,
    KNOWN,
    RANGES,
    ROTOR_PREFIX,
    VariantError,
    case_of,
    case_switches,
    fault_set,
)
from ..model.rotor_file import BUILTIN_ROTORS
from .grid import Axis, VariantGrid
from .refine import (
    MAX_FINEST,
    RefineError,
    Refinement,
    finest_axes,
    finest_grid,
    parse_refine,
)

NUMERIC = set(RANGES) | {"speed_rpm"}  # the parameters whose values are numbers

TOP_KEYS = {"name", "title", "rotor", "grid", "chunk_size", "record", "settings", "fixed",
            "cases", "axes", "report", "description", "design", "starts", "start_seed",
            "start_box", "continue", "refine"}
# A table held whole (``Sweep.variants``) has at most this many rows; a run never holds one
# (``ensemble.study.runner`` makes its rows a chunk at a time).
MAX_IN_MEMORY = 1_000_000


class SweepError(ValueError):
    """A sweep file that cannot be run; the message names the key."""


@dataclass
class Sweep:
    name: str
    title: str
    rotor: str | None  # None: the built-in rotor
    settings: IntegrationSettings
    grid: VariantGrid  # the raw variant rows, made on demand (validated later)
    axes: dict[str, Axis]
    chunk_size: int
    report: dict = field(default_factory=dict)
    source: str = ""
    text: str = ""
    design: Design | None = None  # a sampled design (``[design]``), else a grid
    starts: int = 1  # starts per cell (``ensemble.engine.starts``)
    continue_axis: str | None = None  # continuation along this axis (run-up and run-down)
    refine: Refinement | None = None  # an adaptive grid (``ensemble.study.refine``)

    def __len__(self) -> int:
        return len(self.grid)

    def meta(self) -> dict:
        """What the run's tables keep of the sweep (their provenance)."""
        return dict(sweep=self.name, sweep_title=self.title, sweep_toml=self.text,
                    axes={k: v.describe() for k, v in self.axes.items()}, report=self.report,
                    refine=self.refine.to_dict() if self.refine else None,
                    design=self.design.to_dict() if self.design else None,
                    starts=self.starts, continue_axis=self.continue_axis)

    @property
    def variants(self) -> pd.DataFrame:
        """The whole raw variant table (for sweeps of up to MAX_IN_MEMORY variants; a run
        takes its rows a chunk at a time from ``grid``)."""
        if len(self.grid) > MAX_IN_MEMORY:
            raise SweepError(f"{self.name}: {len(self.grid):,} variants; a table of at most "
                             f"{MAX_IN_MEMORY:,} is held whole (take rows from .grid.rows)")
        return self.grid.rows(0, len(self.grid))


def _shipped() -> dict[str, Path]:
    """The shipped sweep and calibration files by name (a rotor file beside them, which a
    sweep names by its path, is neither)."""
    root = resources.files("ensemble.sweeps")
    return {Path(p.name).stem: Path(str(p)) for p in root.iterdir()
            if p.name.endswith(".toml") and not is_rotor_file(Path(str(p)))}


def is_rotor_file(path: Path) -> bool:
    """A rotor file (``ensemble.model.rotor_file``) has a ``[shaft]`` table, which no sweep
    or calibration file has."""
    try:
        return "shaft" in tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return False


def is_calibration(path: Path) -> bool:
    """A calibration file (``ensemble.calibration.spec``) names the study it fits: a
    top-level ``study`` key, which no sweep file has."""
    try:
        return "study" in tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError):
        return False


def builtin_sweeps() -> dict[str, Path]:
    """Sweep files shipped with the package (the ``sweeps`` folder), by name."""
    return {k: p for k, p in _shipped().items() if not is_calibration(p)}


def builtin_calibrations() -> dict[str, Path]:
    """Calibration files shipped with the package (the ``sweeps`` folder), by name."""
    return {k: p for k, p in _shipped().items() if is_calibration(p)}


def resolve(name_or_path: str, calibration: bool = False) -> Path:
    """A file's path, or the shipped sweep (``calibration``: calibration) of that name."""
    p = Path(name_or_path)
    if p.is_file():
        return p
    shipped = builtin_calibrations() if calibration else builtin_sweeps()
    if name_or_path in shipped:
        return shipped[name_or_path]
    what = "calibration" if calibration else "sweep"
    raise SweepError(f"{what} {name_or_path!r}: no such file, and not a built-in {what} "
                     f"(built-in: {', '.join(sorted(shipped))})")


def _axis_values(key: str, spec) -> Axis:
    if isinstance(spec, list):
        if not spec:
            raise SweepError(f"[axes].{key}: empty list")
        if key in NUMERIC:
            bad = [v for v in spec if isinstance(v, bool) or not isinstance(v, (int, float))]
            if bad:
                raise SweepError(f"[axes].{key}: {bad[0]!r} is not a number; allowed a "
                                 "list of numbers or {start, stop, step}")
        return Axis(key, spec)
    if isinstance(spec, dict):
        extra = set(spec) - {"start", "stop", "step"}
        if extra or not {"start", "stop", "step"} <= set(spec):
            raise SweepError(f"[axes].{key}: a range needs exactly start, stop, step")
        try:
            start, stop, step = (float(spec[k]) for k in ("start", "stop", "step"))
        except (TypeError, ValueError):
            raise SweepError(f"[axes].{key}: start, stop and step must be numbers") from None
        if step <= 0 or stop < start:
            raise SweepError(f"[axes].{key}: need step > 0 and stop >= start")
        n = int(np.floor((stop - start) / step + 1e-9)) + 1
        return Axis(key, start=start, step=step, n=n)  # values made when asked for
    raise SweepError(f"[axes].{key}: a list of values or {{start, stop, step}}")


def _not_parameters(keys) -> set[str]:
    """The keys that are no variant parameter (a ``rotor.<key>`` column is one:
    ``ensemble.engine.rotors``)."""
    return {k for k in set(keys) - KNOWN if not str(k).startswith(ROTOR_PREFIX)}


def _named_case(c: dict, i: int) -> dict:
    """A [[cases]] block given by its fault set (``faults = ["rub", "pedestal"]``) under the
    name of that set (``coupled``): a sweep's cases carry their names."""
    try:
        on = fault_set(c["faults"], f"[[cases]] #{i + 1}.faults")
    except VariantError as e:
        raise SweepError(str(e)) from None
    return {"case": case_of(on), **{k: v for k, v in c.items() if k != "faults"}}


def _cases(raw) -> list[dict]:
    if raw is None:
        return [{}]
    items = [{"case": c} if isinstance(c, str) else c for c in raw]
    for i, c in enumerate(items):
        if isinstance(c, dict) and "faults" in c and "case" not in c:
            items[i] = c = _named_case(c, i)
        if not isinstance(c, dict) or not isinstance(c.get("case"), str):
            got = c.get("case") if isinstance(c, dict) else c
            raise SweepError(f"[[cases]] #{i + 1}.case: {got!r}; allowed {', '.join(CASES)}")
        try:
            case_switches(c["case"], f"[[cases]] #{i + 1}.case")
        except VariantError as e:
            raise SweepError(str(e)) from None
        bad = _not_parameters(c)
        if bad:
            raise SweepError(f"[[cases]] #{i + 1}.{sorted(bad)[0]}: not a variant parameter")
    return items


def load_sweep(name_or_path: str) -> Sweep:
    """Read, check and expand a sweep file (or a built-in sweep's name)."""
    path = resolve(name_or_path)
    if is_calibration(path):
        raise SweepError(f"{path}: a calibration file (it names a study); run it with "
                         f"rotor-ensemble calibrate")
    text = path.read_text()
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:  # the message carries line and column
        raise SweepError(f"{path}: not valid TOML: {exc}") from None
    try:
        return _build(data, path, text)
    except SweepError as exc:
        line = _line_of(text, str(exc))
        raise SweepError(f"{path}{f', line {line}' if line else ''}: {exc}") from None


def _line_of(text: str, message: str) -> int | None:
    """Line of the key a message starts with ('[axes].gama: ...' -> the line of 'gama')."""
    key = re.match(r"^(\[\[?[\w. ]+\]?\](?: #\d+)?\.)?(\w+)", message)
    if not key:
        return None
    name = key.group(2)
    for i, line in enumerate(text.splitlines(), start=1):
        if re.match(rf"^\s*{re.escape(name)}\s*=", line) or line.strip() == f"[{name}]":
            return i
    return None


def _build(data: dict, path: Path, text: str) -> Sweep:
    unknown = set(data) - TOP_KEYS
    if unknown:
        raise SweepError(f"{sorted(unknown)[0]}: unknown key; allowed "
                         f"{', '.join(sorted(TOP_KEYS))}")
    settings = _settings(data.get("settings", {}))
    fixed = data.get("fixed", {})
    bad = _not_parameters(fixed)
    if bad:
        raise SweepError(f"[fixed].{sorted(bad)[0]}: not a variant parameter")
    axes_raw = data.get("axes", {})
    design = _design(data, fixed, axes_raw)
    if not axes_raw and design is None:
        raise SweepError("[axes]: at least one swept axis (or a [design]) is needed")
    bad = _not_parameters(axes_raw)
    if bad:
        raise SweepError(f"[axes].{sorted(bad)[0]}: not a variant parameter")
    axes = {k: _axis_values(k, v) for k, v in axes_raw.items()}
    cases = _cases(data.get("cases"))
    starts = _starts(data, axes)
    grid = data.get("grid", "full")
    if grid not in ("full", "zip"):
        raise SweepError(f"grid: {grid!r}; allowed 'full' or 'zip'")
    if grid == "zip" and len({len(v) for v in axes.values()}) > 1:
        raise SweepError("grid = 'zip': every axis needs the same number of values")
    record = data.get("record")
    if record is not None and not isinstance(record, (bool, dict)):
        raise SweepError("record: true, false, or a table of axis values")
    rows = VariantGrid(fixed, cases, axes, grid, design, starts["starts"],
                       starts["start_seed"], starts["start_box"], record)
    if isinstance(record, dict):
        bad = [k for k in record if k not in rows.columns]
        if bad:
            raise SweepError(f"[record].{bad[0]}: not a column of the sweep")
    chunk = data.get("chunk_size", 256)
    if not isinstance(chunk, int) or chunk < 1:
        raise SweepError(f"chunk_size: {chunk!r}; allowed integers >= 1")
    rotor_path = rotor_of(data.get("rotor", "default"), path)
    refinement = _refinement(data, axes, settings, grid)
    return Sweep(data.get("name", path.stem), data.get("title", path.stem), rotor_path,
                 settings, rows, axes, chunk, data.get("report", {}), str(path), text, design,
                 starts["starts"], starts["continue"], refinement)


def _refinement(data: dict, axes: dict, settings: IntegrationSettings, grid: str
                ) -> Refinement | None:
    """The sweep's ``[refine]``: on a full grid of single starts, without a design or a
    continuation."""
    if "refine" not in data:
        return None
    for key, bad, allowed in (("grid", grid != "full", "'full'"),
                              ("design", "design" in data, "none"),
                              ("starts", data.get("starts", 1) != 1, "1"),
                              ("continue", "continue" in data, "none")):
        if bad:
            raise SweepError(f"{key}: not with [refine] (an adaptive grid refines a full grid "
                             f"of one start per cell); allowed {allowed}")
    try:
        cases = max(1, len(data.get("cases") or [None]))
        ref = parse_refine(data["refine"], axes, settings.verify, cases)
    except RefineError as exc:
        raise SweepError(str(exc)) from None
    n = cases * math.prod(
        len(a) for a in finest_axes(axes, ref).values())
    if n > MAX_FINEST:
        raise SweepError(f"levels: {ref.levels} makes a finest lattice of {n:,} nodes; allowed "
                         f"at most {MAX_FINEST:,} (fewer levels, or a coarser or shorter grid)")
    return ref


def finest_sweep(sweep: Sweep) -> Sweep:
    """The uniform sweep of a refined sweep's finest lattice (``ensemble.study.refine``):
    every node the refinement may compute, with the same variant ids, for a comparison
    against the refined run at the same resolution."""
    if sweep.refine is None:
        raise SweepError(f"{sweep.name}: not a refined sweep (no [refine])")
    grid = finest_grid(sweep.grid, sweep.refine)
    text = (f"# The uniform finest grid of the refined sweep {sweep.name!r}: its axes "
            f"{', '.join(sweep.refine.axes)} at step / {2 ** sweep.refine.levels}.\n"
            + sweep.text)
    return dataclasses.replace(sweep, name=f"{sweep.name}_uniform", grid=grid,
                               axes=grid.axes, refine=None, text=text)


def rotor_of(rotor, path: Path) -> str | None:
    """The rotor a file names: None for the built-in default, a built-in rotor's name, or a
    rotor file's path (relative to ``path``'s folder)."""
    if rotor == "default":
        return None
    if not isinstance(rotor, str):
        raise SweepError(f"rotor: {rotor!r}; allowed a built-in name or a rotor file")
    p = (path.parent / rotor).resolve()
    if p.is_file():
        return str(p)
    if rotor in BUILTIN_ROTORS:
        return rotor
    raise SweepError(f"rotor: {rotor!r} is not a built-in rotor ({', '.join(BUILTIN_ROTORS)}) "
                     f"or a rotor file")


def _settings(st: dict) -> IntegrationSettings:
    allowed = {f.name for f in fields(IntegrationSettings)}
    bad = set(st) - allowed
    if bad:
        raise SweepError(f"[settings].{sorted(bad)[0]}: unknown; allowed "
                         f"{', '.join(sorted(allowed))}")
    try:
        return IntegrationSettings(**st)
    except (TypeError, ValueError) as exc:
        raise SweepError(f"[settings]: {exc}") from None


def _starts(data: dict, axes: dict) -> dict:
    """Multi-start cells (``starts``, ``start_seed``, ``start_box``) and continuation
    (``continue``: the axis along which each point starts where the previous one ended)."""
    out = {"starts": data.get("starts", 1), "start_seed": data.get("start_seed", 0),
           "start_box": data.get("start_box", DEFAULT_BOX), "continue": data.get("continue")}
    for key, low in (("starts", 1), ("start_seed", 0)):
        v = out[key]
        if isinstance(v, bool) or not isinstance(v, int) or v < low:
            raise SweepError(f"{key}: {v!r}; allowed integers >= {low}")
    box = out["start_box"]
    if isinstance(box, bool) or not isinstance(box, (int, float)) or not box > 0:
        raise SweepError(f"start_box: {box!r}; allowed numbers > 0 (x the linear unbalance "
                         f"response)")
    if out["starts"] > 1 and "design" in data:
        raise SweepError("starts: a sampled design takes one start per row (its indices "
                         "need one output per design row); allowed 1 with a [design]")
    cont = out["continue"]
    if cont is not None:
        if cont not in axes or len(axes[cont]) < 2:
            raise SweepError(f"continue: {cont!r}; allowed an [axes] key with at least two "
                             f"values ({', '.join(axes) or 'none'})")
        if out["starts"] > 1:
            raise SweepError("starts: a continuation sweep starts each point from the last "
                             "one; allowed 1 with 'continue'")
        if "design" in data:
            raise SweepError("continue: not with a [design]; allowed on grids")
    return out


def _design(data: dict, fixed: dict, axes: dict) -> Design | None:
    """The sweep's [design], checked against the fixed values and axes it must not repeat."""
    if "design" not in data:
        return None
    try:
        design = parse_design(data["design"], NUMERIC)
    except DesignError as exc:
        raise SweepError(str(exc)) from None
    for name in design.names:
        if name in fixed or name in axes:
            where = "[fixed]" if name in fixed else "[axes]"
            raise SweepError(f"[design.ranges].{name}: also given in {where}; a parameter is "
                             f"either sampled or fixed/swept")
    return design
