"""What the atlas page shows, one row per cell of a regime map or point of a bifurcation
diagram: the cell's grid position, colour category, marks, and the values a hover shows.

Cells sit at categorical positions (column i, row j of the sorted axis values), as in the
static maps (``ensemble.figures.regime``), with the same colour categories, the same
contact and not-robust marks and the same rub boundary (``boundary_segments``). Values
shown to a reader are in the axis units of ``ensemble.figures.waveforms.SWEEP_AXES`` (gap
in µm, delta_1 in mm); text values (motion, notes) travel as integer codes into a list of
names, so a 100 000-cell map carries a few bytes per cell and value.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..engine.variants import ordered_cases
from ..engine.verify import not_robust
from ..figures.regime import boundary_segments, category_codes
from ..figures.waveforms import SWEEP_AXES, SWEEP_SHORT, case_name, sweep_factor

# The indicators of the whole-state label (``ensemble.study.tables.INDICATORS``), in the
# order a hover lists them.
INDICATORS = (("period residual", "motion_period_residual"),
              ("0-1 test K", "motion_zero_one_K"),
              ("Lyapunov exponent (1/rev)", "motion_lyapunov_per_rev"),
              ("broadband share", "motion_broadband"))
EXTRA_PARAMETERS = ("gap", "speed_rpm")  # shown after the swept axes when the table has them

_TEX = {r"\gamma": "γ", r"\Omega": "Ω", r"\omega": "ω", r"\kappa": "κ", r"\delta": "δ",
        r"\mu": "μ", r"\varepsilon": "ε", r"\cdot": "·"}


def plain_label(column: str) -> str:
    """The axis label of ``column`` (``SWEEP_AXES``) in plain Unicode, for a page without a
    TeX renderer: '$\\delta_1$' -> 'δ1', '$10^{\\kappa}$' -> '10^κ'."""
    return plain_tex(SWEEP_AXES.get(column, (column, 1.0))[0])


def plain_tex(text: str) -> str:
    """Matplotlib math text in plain Unicode ('$\\delta_1$' -> 'δ1')."""
    for tex, uni in _TEX.items():
        text = text.replace(tex, uni)
    text = re.sub(r"_\{([^}]*)\}|_(\w)", lambda m: m.group(1) or m.group(2), text)
    return text.replace("$", "").replace("{", "").replace("}", "")


@dataclass
class Coded:
    """Text values as codes into ``names`` (-1: missing)."""

    codes: np.ndarray
    names: list[str]

    @classmethod
    def of(cls, values: pd.Series) -> Coded:
        codes, names = pd.factorize(values.astype(object), use_na_sentinel=True)
        return cls(codes.astype(np.int32), [str(n) for n in names])


@dataclass
class Hover:
    """The hover values of a set of variants: ``fields`` lists (label, key) in display
    order; ``numbers[key]`` are floats in display units, ``texts[key]`` coded text."""

    fields: list[tuple[str, str]] = field(default_factory=list)
    numbers: dict[str, np.ndarray] = field(default_factory=dict)
    texts: dict[str, Coded] = field(default_factory=dict)

    def number(self, label: str, key: str, values) -> None:
        self.fields.append((label, key))
        self.numbers[key] = np.asarray(values, dtype=np.float64)

    def text(self, label: str, key: str, values: pd.Series) -> None:
        self.fields.append((label, key))
        self.texts[key] = Coded.of(values)

    def take(self, rows: np.ndarray) -> Hover:
        """The values of ``rows`` (positions), with the same names: every facet of a map
        shares one hover template, so its codes must mean the same text."""
        return Hover(list(self.fields), {k: a[rows] for k, a in self.numbers.items()},
                     {k: Coded(c.codes[rows], c.names) for k, c in self.texts.items()})


def parameters(variants: pd.DataFrame, meta: dict) -> list[str]:
    """The parameter columns a hover shows: the swept axes, then gap and speed."""
    axes = [a for a in (meta.get("axes") or {}) if a in variants]
    return [*axes, *(c for c in EXTRA_PARAMETERS if c in variants and c not in axes)]


def hover_values(v: pd.DataFrame, meta: dict, attractors: pd.DataFrame | None = None
                 ) -> Hover:
    """Parameters, label, period, robustness with its note, the deciding indicators, and,
    for a multi-start run, the cell's attractor count and basin shares."""
    h = Hover()
    h.text("case", "case", v["case"].map(case_name) if "case" in v
           else pd.Series("", index=v.index))
    for col in parameters(v, meta):
        h.number(plain_label(col), f"p_{col}", v[col].to_numpy(float) * sweep_factor(col))
    h.text("motion", "motion", v["motion"])
    h.number("period (rev)", "period", pd.to_numeric(v.get("period"), errors="coerce"))
    robust = v.get("label_robust")
    h.text("label robust", "robust",
           robust.map({True: "yes", False: "no"}).fillna("not verified")
           if robust is not None else pd.Series("not verified", index=v.index))
    if "robust_note" in v:
        h.text("verification", "note", v["robust_note"].fillna(""))
    if "decided_by" in v:
        h.text("decided by", "decided", v["decided_by"].fillna(""))
    if "computed" in v:  # an adaptive map's cell (ensemble.study.refine.finest_map)
        source = ("filled from variant " + v["variant_id"].astype(str) + " (level "
                  + v["level"].astype(int).astype(str))
        for a in (meta.get("refine") or {}).get("axes", []):
            k = sweep_factor(a)
            mid = (v[f"{a}_lo"] + v[f"{a}_hi"]) / 2 * k  # the source's own value
            sym, unit = SWEEP_SHORT.get(a, (a, ""))
            source += (f", {plain_tex(sym)} = " + mid.map("{:.4g}".format)
                       + plain_tex(unit).replace(" x", ""))
        h.text("cell", "cell", (source + ")").where(~v["computed"].astype(bool), "computed"))
    for label, col in INDICATORS:
        if col in v:
            h.number(label, col, v[col])
    if attractors is not None and "cell" in v:
        per_cell = attractors.groupby("cell")
        basins = per_cell.apply(lambda a: ", ".join(
            f"{m} {s:.2f}" for m, s in zip(a["motion"], a["basin_share"], strict=True)),
            include_groups=False)
        h.number("attractors", "n_attractors", v["cell"].map(per_cell["n_attractors"].first()))
        h.text("basin shares", "basins", v["cell"].map(basins).fillna(""))
    return h


@dataclass
class MapPanel:
    """One regime map (a case, and a value of the facet axis of a three-axis atlas)."""

    case: str
    x: str
    y: str
    xs: np.ndarray  # the sorted axis values of the whole map (SI)
    ys: np.ndarray
    cells: pd.DataFrame  # i, j, variant_id, code, contact, shaky, multistable
    missing: pd.DataFrame  # grid points without a variant: i, j
    boundary: list  # rub boundary segments in cell coordinates
    hover: Hover
    facet: str | None = None
    facet_value: float | None = None

    @property
    def facet_short(self) -> str:
        """'δ1 = 0.1 mm' (a small multiple's title)."""
        sym, unit = SWEEP_SHORT.get(self.facet, (self.facet, ""))
        if np.isinf(self.facet_value):
            return f"{plain_tex(sym)} = ∞"
        return f"{plain_tex(sym)} = {self.facet_value * sweep_factor(self.facet):.6g}{unit}"

    @property
    def facet_label(self) -> str:
        if self.facet is None:
            return ""
        if np.isinf(self.facet_value):
            return f"{plain_label(self.facet).split(' (')[0]}: ∞ (never reached)"
        return f"{plain_label(self.facet)} = {self.facet_value * sweep_factor(self.facet):.6g}"


def map_panels(v: pd.DataFrame, meta: dict, x: str, y: str, facet: str | None = None,
               attractors: pd.DataFrame | None = None) -> list[MapPanel]:
    """The regime maps of ``v`` over (x, y): one per case, and per value of ``facet``
    (every panel of a case on the same axis values). A multi-start run shows its start 0
    (the motion from rest), as its static multistability map does."""
    if "start" in v:
        v = v[v["start"] == 0]
    out = []
    cases = ordered_cases(v["case"])
    for case in cases:
        vc = v[v["case"] == case].reset_index(drop=True)
        xs, ys = np.sort(vc[x].unique()), np.sort(vc[y].unique())
        hover = hover_values(vc, meta, attractors)  # one coding for every facet
        if facet is None:
            out.append(_panel(vc, hover, case, x, y, xs, ys))
            continue
        for val in np.sort(vc[facet].unique()):
            rows = np.flatnonzero((vc[facet] == val).to_numpy())
            out.append(_panel(vc.iloc[rows].reset_index(drop=True), hover.take(rows), case,
                              x, y, xs, ys, facet, float(val)))
    return out


def motion_codes(motion: pd.Series) -> np.ndarray:
    """Index of each motion's colour category in ``category_order()``; -1 where missing
    (``ensemble.figures.regime.category_codes``, as the static maps colour it)."""
    return category_codes(motion).astype(np.int32)


def _panel(v, hover, case, x, y, xs, ys, facet=None, value=None) -> MapPanel:  # noqa: PLR0913
    """(Many arguments on purpose: one panel's table, axes and facet.) A cell without a
    motion label is drawn 'not computed', as in the static map."""
    if v.duplicated([x, y]).any():
        raise ValueError(f"several variants of case {case!r} share an ({x}, {y}) point"
                         + (f" at {facet} = {value}" if facet else ""))
    i = pd.Index(xs).get_indexer(v[x])
    j = pd.Index(ys).get_indexer(v[y])
    contact = (v["rub_contact"].fillna(False).astype(bool) if "rub_contact" in v
               else pd.Series(False, index=v.index))
    n_att = hover.numbers.get("n_attractors")  # a multi-start run's cells
    cells = pd.DataFrame({"i": i, "j": j, "variant_id": v["variant_id"].to_numpy(np.int64),
                          "code": motion_codes(v["motion"]), "contact": contact.to_numpy(),
                          "shaky": not_robust(v).to_numpy(),
                          "multistable": (n_att > 1) if n_att is not None
                          else np.zeros(len(v), dtype=bool)})
    computed = cells[cells["code"] >= 0]
    known = np.zeros((len(ys), len(xs)), dtype=bool)
    known[computed["j"], computed["i"]] = True
    grid_contact = np.zeros_like(known)
    grid_contact[computed["j"], computed["i"]] = computed["contact"].to_numpy()
    mj, mi = np.nonzero(~known)
    return MapPanel(case, x, y, xs, ys, cells, pd.DataFrame({"i": mi, "j": mj}),
                    boundary_segments(grid_contact, known), hover, facet, value)


@dataclass
class BifurcationPanel:
    """Poincare samples of one output against the swept axis, for one case."""

    case: str
    sweep: str
    dof: str
    points: pd.DataFrame  # x (display units), y (µm), variant_id, row (into hover)
    hover: Hover  # one row per variant of the case, in ``variant_ids`` order
    variant_ids: np.ndarray


def bifurcation_panels(v: pd.DataFrame, poincare: pd.DataFrame, meta: dict, sweep: str,
                       dofs: list[str]) -> list[BifurcationPanel]:
    """One diagram per case and output DOF (µm against the swept value)."""
    out = []
    for case in ordered_cases(v["case"]):
        vc = v[v["case"] == case].sort_values(sweep).reset_index(drop=True)
        p = poincare[poincare["variant_id"].isin(vc["variant_id"])]
        row = pd.Series(np.arange(len(vc)), index=vc["variant_id"].to_numpy())
        hover = hover_values(vc, meta)
        for dof in dofs:
            if dof not in p:
                continue
            pts = pd.DataFrame({
                "x": p["variant_id"].map(vc.set_index("variant_id")[sweep]).to_numpy(float)
                * sweep_factor(sweep),
                "y": p[dof].to_numpy(float) * 1e6,
                "variant_id": p["variant_id"].to_numpy(np.int64),
                "row": row.loc[p["variant_id"]].to_numpy(np.int64)})
            # A periodic variant's samples repeat: one point per distinct position (to
            # 1 nm), so that a hover names the variant once, not once per revolution.
            pts = pts[~pd.DataFrame({"v": pts["variant_id"], "y": pts["y"].round(3)})
                      .duplicated().to_numpy()].reset_index(drop=True)
            out.append(BifurcationPanel(case, sweep, dof, pts, hover,
                                        vc["variant_id"].to_numpy(np.int64)))
    return out
