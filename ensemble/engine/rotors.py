"""Variants on rotors of their own: the ``rotor.<key>`` columns of a variant table.

A variant table may set rotor-file values row by row, in columns named ``rotor.`` and a key
of ``ensemble.model.rotor_keys`` (``rotor.shaft.outer_diameter``,
``rotor.disc[1].unbalance``, ``rotor.shaft.element_length[0:9]``, ``rotor.damping.beta_on``).
The rows that set the same values share one rotor; a row that sets none (a missing value)
keeps the engine's own. A ``gravity`` column (true / false; missing: the settings') gives
rows their own reading of the load in the same way: the linear part holds the gravity load
and the static equilibrium the gaps count from. Each rotor's FE model, reduction, linear
part and slowest decay rate (:class:`RotorPart`) are made once and kept for the engine's
later runs, and all the rows step in one batch: every variant has its own step operators
already (``ensemble.engine.batch``), so candidate rotors of a calibration run side by side
as one ensemble, not one run after another.

What a rotor changed by key keeps: its node numbers and roles (``rotor_keys.NODE_KEYS``, so
every channel keeps its name) and the reference speed omega_n1 that gamma is measured in
(``[damping] omega_n1_rpm``); a row that would change either is refused before any kernel.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

from ..faults import FAULTS
from ..model.assembly import RotorModel
from ..model.channels import Channels
from ..model.craig_bampton import ReducedModel, craig_bampton
from ..model.modal import slowest_decay_rate
from ..model.rotor_file import RotorFileError
from ..model.rotor_keys import rotor_table, with_values
from .linear import LinearPart, linear_part
from .variants import ROTOR_PREFIX as PREFIX

MAX_KEPT = 512  # rotors an engine keeps built (a calibration wave's candidates)


def rotor_columns(table: pd.DataFrame) -> list[str]:
    """The ``rotor.<key>`` columns of a variant table, in its order."""
    return [c for c in table.columns if str(c).startswith(PREFIX)]


def own_rotors(table: pd.DataFrame) -> bool:
    """Whether rows of ``table`` may run on rotors other than the engine's own (rotor
    columns, or a gravity column)."""
    return bool(rotor_columns(table)) or "gravity" in table


@dataclass(frozen=True)
class RotorPart:
    """One rotor of a batch: ``values`` ((key, value), ...) set on the engine's rotor (empty
    for the engine's own) and whether gravity acts, its model, reduction, linear part and
    slowest decay rate (1/s), and where its faults act in its reduced coordinates
    (``ensemble.kernels.layout.DofLayout``)."""

    values: tuple
    gravity: bool
    model: RotorModel
    reduced: ReducedModel
    linear: LinearPart
    decay_rate: float
    layout: L.DofLayout = L.DEFAULT

    @property
    def n(self) -> int:
        return self.linear.M.shape[0]


def fault_dofs(model: RotorModel) -> tuple[list[int], L.DofLayout]:
    """The full-model DOFs the reduction keeps physical (in their places' order), and the
    layout of the rotor's faults: every fault of the registry but an ``OPTIONAL`` one the
    rotor does not declare (its ``present``), at the DOFs it declares (``physical_dofs``)."""
    faults = tuple(f for f in FAULTS if not f.OPTIONAL or f.present(model.spec))
    roles = {}
    for f in faults:
        roles.update(f.physical_dofs(model))
    lay = L.dof_layout(roles, faults)
    if len(set(lay.Q_OUT)) != lay.N_OUT:
        raise ValueError("the engine needs the rub node and a bearing on the pedestal, at "
                         "two nodes")
    return L.retained_dofs(roles, lay), lay


def build_part(model: RotorModel, gravity: bool, values: tuple = ()) -> RotorPart:
    """The :class:`RotorPart` of ``model`` (the engine's reduction and linear part)."""
    retained, lay = fault_dofs(model)
    red = craig_bampton(model, retained=retained)
    lin = linear_part(model, red, gravity, lay)
    healthy = red.matrices()
    return RotorPart(values, gravity, model, red, lin,
                     slowest_decay_rate(healthy.M, healthy.K, healthy.C), lay)


def _value(v):
    """A cell as a rotor-file value: a float, an int, a bool or a string."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v)
    return v


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v)) or v is pd.NA


class RotorFamily:
    """The engine's rotor and the rotors its variant rows set by key (module docstring)."""

    def __init__(self, base: RotorPart):
        self.base = base
        self.gravity = base.gravity  # the settings' reading, for rows that give none
        self._table: dict | None = None
        self._kept: OrderedDict[tuple, RotorPart] = OrderedDict()

    def part(self, values: tuple, gravity: bool | None = None) -> RotorPart:
        """The rotor with ``values`` set ((key, value) pairs; () is the engine's own), with
        gravity or not (None: the settings')."""
        gravity = self.gravity if gravity is None else bool(gravity)
        if not values and gravity == self.gravity:
            return self.base
        key = (values, gravity)
        if key in self._kept:
            self._kept.move_to_end(key)
            return self._kept[key]
        if not values:
            model = self.base.model
        else:
            if self._table is None:
                self._table = rotor_table(self.base.model.spec)
            spec = with_values(self._table, dict(values),
                               f"{self.base.model.spec.source} with {dict(values)}")
            model = RotorModel(spec)
            self._check(model, values)
        part = build_part(model, gravity, values)
        if part.layout != self.base.layout:
            raise RotorFileError(f"rotor values {dict(values)}: its faults would act on other "
                                 "DOFs than the engine's rotor's")
        self._kept[key] = part
        while len(self._kept) > MAX_KEPT:
            self._kept.popitem(last=False)
        return part

    def _check(self, model: RotorModel, values: tuple) -> None:
        base = self.base.model
        if not math.isclose(model.omega_n1_rpm, base.omega_n1_rpm, rel_tol=1e-12):
            raise RotorFileError(
                f"rotor values {dict(values)}: omega_n1 would be {model.omega_n1_rpm:.6g} "
                f"r/min, the engine's rotor has {base.omega_n1_rpm:.6g}; gamma is measured in "
                f"one omega_n1 for all rows: give [damping] omega_n1_rpm in the rotor file")
        if Channels.of_spec(model.spec) != Channels.of_spec(base.spec):
            raise RotorFileError(f"rotor values {dict(values)}: the rub node and the pedestal "
                                 f"bearing must stay where they are")

    def groups(self, table: pd.DataFrame) -> tuple[list[RotorPart], np.ndarray]:
        """The rotors of ``table``'s rows, and each row's index into them (the engine's own
        rotor first when any row keeps it)."""
        cols = rotor_columns(table)
        if not cols and "gravity" not in table:
            return [self.base], np.zeros(len(table), dtype=np.int64)
        gravity = (table["gravity"].tolist() if "gravity" in table
                   else [None] * len(table))
        keys = []
        for row, g in zip(zip(*(table[c].tolist() for c in cols), strict=True) if cols
                          else [()] * len(table), gravity, strict=True):
            keys.append((tuple((c[len(PREFIX):], _value(v))
                               for c, v in zip(cols, row, strict=True) if not _missing(v)),
                         None if _missing(g) else bool(g)))
        order: dict[tuple, int] = {}
        index = np.array([order.setdefault(k, len(order)) for k in keys], dtype=np.int64)
        parts = []
        for k in order:
            try:
                parts.append(self.part(*k))
            except RotorFileError as exc:
                r = keys.index(k)
                vid = table["variant_id"].iloc[r] if "variant_id" in table else r
                raise RotorFileError(f"variants row {r} (variant_id {vid}): {exc}") from None
        return parts, index
