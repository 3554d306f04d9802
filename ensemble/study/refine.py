"""Adaptive atlases: refine a sweep's grid only where the watched labels change.

A sweep with a ``[refine]`` table computes its axes' grid (the *coarse* grid, level 0) and
then, wave after wave, halves the spacing where the map is not uniform:

    [refine]
    levels = 2                        # finest spacing: the axes' step / 2**levels
    on = ["motion"]                   # watched labels (boundary-first under a budget)
    also = ["rub_contact"]            # watched too, refined after the "on" boundaries
    budget = 3000                     # at most this many variants (optional)
    axes = ["gamma", "kappa"]         # refined axes (default: every {start, stop, step} axis)

All variants lie on the *finest lattice*: the grid of the refined axes at spacing
step / 2**levels, every value of the other axes (their values are facets, each refined
on its own). A variant's ``variant_id`` is its row number in the uniform sweep of that
lattice (:func:`finest_sweep`), so a refined run and a uniform one at the same finest
resolution share ids.

The grid is a quadtree (2-D) or octree (3-D) of *cells*: boxes whose 2**d corners are
computed nodes. A level-l cell spans 2**(levels - l) finest spacings a side. After each
wave, every unsplit cell below the finest level whose closed box holds computed nodes that
differ in a watched column (its corners, and nodes on its faces that a split neighbour
computed), or a node whose label is ``transient`` or not robust, is split: the nodes at half
its spacing in its box are computed next (those already computed are reused). The
refinement stops at the finest level, when no cell differs, or at the budget, which is
spent on the cells that differ in ``on`` first, coarser cells first.

Each node stands for the half-open box of its own level's spacing around it, on every
refined axis: ``<axis>_lo <= x < <axis>_hi`` (the rows carry ``level`` and these bounds).
The finest-level map fills each finest node from the computed node of the highest level
whose box holds it (:func:`finest_map`; ``atlas.parquet`` of a refined run).

Known limit: a region of another label that lies wholly inside one coarse cell, touching
none of its corners nor a face node a neighbour computes, is not seen (an island smaller
than the coarse spacing can be missed); the coarse spacing is the smallest feature the
refinement is sure to find.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass

import numpy as np
import pandas as pd

from ..engine.verify import not_robust
from .grid import Axis, VariantGrid

REFINE_KEYS = {"levels", "on", "also", "budget", "axes"}
# Label columns a refinement may watch (``motion_<channel>``/``period_<channel>`` too).
WATCHABLE = ("motion", "period", "rub_contact", "label_robust", "decided_by", "diverged",
             "transient_converged")
_PER_CHANNEL = re.compile(r"(motion|period)_[a-z]\w*")
MAX_LEVELS = 8
MAX_FINEST = 50_000_000  # finest-lattice nodes: the waves are worked out on dense arrays
ATLAS_FILE = "atlas.parquet"  # a refined run's finest-level map (finest_map)
# Variant columns the engine derives from a parameter (ensemble.engine.variants.prepare)
DERIVED = {"gamma": ("speed_rpm",), "speed_rpm": ("gamma",), "kappa": ("k_b1", "c_b1")}
ALWAYS = -2  # a node code: transient or not robust, a difference of its own
UNKNOWN = -1  # a node code: not computed


class RefineError(ValueError):
    """A [refine] table that cannot be run; the message names the key."""


@dataclass(frozen=True)
class Refinement:
    """A sweep's ``[refine]`` table (module docstring)."""

    levels: int
    axes: tuple[str, ...]
    on: tuple[str, ...] = ("motion",)
    also: tuple[str, ...] = ()
    budget: int | None = None

    @property
    def watched(self) -> tuple[str, ...]:
        return (*self.on, *(c for c in self.also if c not in self.on))

    def to_dict(self) -> dict:
        return {"levels": self.levels, "axes": list(self.axes), "on": list(self.on),
                "also": list(self.also), "budget": self.budget}


def _columns(raw, key: str) -> tuple[str, ...]:
    if isinstance(raw, str):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(c, str) for c in raw):
        raise RefineError(f"[refine].{key}: a list of column names")
    for c in raw:
        if c not in WATCHABLE and not _PER_CHANNEL.fullmatch(c):
            raise RefineError(f"[refine].{key}: {c!r} is not a label column; allowed "
                              f"{', '.join(WATCHABLE)}, motion_<channel>, period_<channel>")
    return tuple(raw)


def parse_refine(raw, axes: dict[str, Axis], verify: bool, cases: int = 1) -> Refinement:
    """The ``[refine]`` table of a sweep with ``axes`` and ``cases`` cases, checked;
    ``verify``: the sweep's labels are verified (``label_robust`` exists)."""
    if not isinstance(raw, dict):
        raise RefineError("[refine]: a table (levels, on, also, budget, axes)")
    bad = set(raw) - REFINE_KEYS
    if bad:
        raise RefineError(f"[refine].{sorted(bad)[0]}: unknown; allowed "
                          f"{', '.join(sorted(REFINE_KEYS))}")
    levels = raw.get("levels")
    if isinstance(levels, bool) or not isinstance(levels, int) or not 1 <= levels <= MAX_LEVELS:
        raise RefineError(f"levels: {levels!r}; allowed integers 1 ... {MAX_LEVELS} (the finest "
                          "spacing is the axes' step / 2**levels)")
    on = _columns(raw.get("on", ["motion"]), "on")
    if not on:
        raise RefineError("on: at least one watched column")
    also = _columns(raw.get("also", []), "also")
    for key, cols in (("on", on), ("also", also)):
        if "label_robust" in cols and not verify:
            raise RefineError(f"[refine].{key}: 'label_robust' needs [settings] verify = true")
    ranges = [k for k, a in axes.items() if a.series is None and len(a) >= 2]
    if "axes" not in raw and not ranges:
        raise RefineError("[refine]: no axis to refine; allowed [axes] given as {start, stop, "
                          "step} with at least two values")
    names = raw.get("axes", ranges)
    if not isinstance(names, list) or not names or not all(isinstance(a, str) for a in names):
        raise RefineError("[refine].axes: a list of [axes] keys")
    for a in names:
        if a not in axes:
            raise RefineError(f"[refine].axes: {a!r} is not an [axes] key "
                              f"({', '.join(axes) or 'none'})")
        if axes[a].series is not None or len(axes[a]) < 2:
            raise RefineError(f"[refine].axes: {a!r} needs {{start, stop, step}} with at "
                              "least two values (its spacing is halved)")
    budget = raw.get("budget")
    if budget is not None:
        if isinstance(budget, bool) or not isinstance(budget, int) or budget < 1:
            raise RefineError(f"budget: {budget!r}; allowed integers >= 1 (variants)")
        coarse = cases * math.prod(len(a) for a in axes.values())
        if budget < coarse:
            raise RefineError(f"budget: {budget} is less than the coarse grid's {coarse} "
                              "variants; allowed at least that many")
    return Refinement(levels, tuple(sorted(names, key=list(axes).index)), on, also, budget)


def finest_axes(axes: dict[str, Axis], ref: Refinement) -> dict[str, Axis]:
    """The axes of the finest lattice: each refined axis at step / 2**levels (its start and
    stop kept), the others as they are."""
    k = 2 ** ref.levels
    return {name: Axis(name, start=a.start, step=a.step / k, n=(a.n - 1) * k + 1)
            if name in ref.axes else a for name, a in axes.items()}


def finest_grid(grid: VariantGrid, ref: Refinement) -> VariantGrid:
    """The uniform grid of the finest lattice (its rows: every node of the refinement)."""
    return VariantGrid(grid.fixed, grid.cases, finest_axes(grid.axes, ref), grid.grid,
                       grid.design, grid.starts, grid.start_seed, grid.start_box, grid.record)


class Lattice:
    """The finest lattice of a refinement: nodes numbered as the rows of its uniform grid
    (case slowest, then the axes, the last fastest), held as an array of shape
    (facets, *refined axes) in which the waves are worked out."""

    def __init__(self, grid: VariantGrid, ref: Refinement):
        self.ref = ref
        self.levels = ref.levels
        self.axes = finest_axes(grid.axes, ref)
        names = list(self.axes)
        self.full_shape = (len(grid.cases), *(len(a) for a in self.axes.values()))
        self.refined = [1 + names.index(a) for a in ref.axes]  # dims of full_shape
        self.facet_dims = [d for d in range(len(self.full_shape)) if d not in self.refined]
        self.order = [*self.facet_dims, *self.refined]
        self.shape = tuple(self.full_shape[d] for d in self.refined)
        self.n_facets = math.prod(self.full_shape[d] for d in self.facet_dims)
        self.n = math.prod(self.full_shape)
        node = np.arange(self.n, dtype=np.int64).reshape(self.full_shape)
        self.node = node.transpose(self.order).reshape(self.n_facets, *self.shape)

    @property
    def dim(self) -> int:
        return len(self.shape)

    def coarse(self) -> np.ndarray:
        """The nodes of the coarse grid (level 0), ascending."""
        s = 2 ** self.levels
        sl = (slice(None), *(slice(None, None, s) for _ in self.shape))
        return np.sort(self.node[sl].ravel())

    def level(self, nodes: np.ndarray) -> np.ndarray:
        """Lattice level of each node: the coarsest level whose grid has it (0: coarse).
        A finest index k is on the level-l grid when 2**(levels - l) divides it."""
        lev = np.zeros(len(nodes), dtype=np.int64)
        for k in self.position(nodes).T:
            low = np.where(k == 0, 2 ** self.levels, k & -k)  # the largest power of 2 in k
            twos = np.minimum(np.log2(low).round().astype(np.int64), self.levels)
            lev = np.maximum(lev, self.levels - twos)
        return lev

    def position(self, nodes: np.ndarray) -> np.ndarray:
        """Index of each node along each refined axis, shape (n, d)."""
        idx = np.unravel_index(np.asarray(nodes, dtype=np.int64), self.full_shape)
        return np.stack([idx[d] for d in self.refined], axis=1)

    def codes(self, variants: pd.DataFrame, cols: tuple[str, ...]) -> np.ndarray:
        """Node codes, in node order, of the computed ``variants``: one code per distinct
        combination of the columns ``cols`` (``UNKNOWN`` where not computed, ``ALWAYS``
        where the label is transient or not robust)."""
        code = np.full(self.n, UNKNOWN, dtype=np.int64)
        key = pd.MultiIndex.from_frame(variants[list(cols)].astype(object).fillna("<NA>"))
        c = pd.factorize(key)[0].astype(np.int64)
        code[variants["variant_id"].to_numpy(np.int64)] = np.where(_always(variants), ALWAYS, c)
        return code

    def next_wave(self, variants: pd.DataFrame, budget_left: int | None = None
                  ) -> tuple[np.ndarray, dict]:
        """The nodes of the next wave, ascending, from the ``variants`` computed so far
        (``variant_id`` and the watched columns), and what was decided: cells split per
        level, cells that differ, cells the budget left unsplit."""
        flat = self.codes(variants, self.ref.watched)
        code, code_on = flat[self.node], self.codes(variants, self.ref.on)[self.node]
        cells = []  # (priority, level, facet, lower corner...)
        for lev in range(self.levels):
            s = 2 ** (self.levels - lev)
            cells += [(c[0], lev, *c[1:]) for c in self._differing(code, code_on, s)]
        # Under a budget the facets take turns (their k-th cells, then their k+1-th...),
        # so no case or facet value is starved by the ones before it.
        cells.sort()
        turn: dict[tuple, int] = {}
        for i, c in enumerate(cells):
            k = c[:3]
            cells[i] = (c[0], c[1], turn.setdefault(k, 0), *c[2:])
            turn[k] += 1
        cells.sort()
        cells = [(c[0], c[1], *c[3:]) for c in cells]
        chosen: set[int] = set()
        split = dict.fromkeys(range(self.levels), 0)
        left_out = 0
        offsets = list(itertools.product((0, 1, 2), repeat=self.dim))
        for _prio, lev, f, *corner in cells:
            h = 2 ** (self.levels - lev - 1)  # the children's spacing
            new = {int(self.node[(f, *(c + h * k for c, k in zip(corner, o, strict=True)))])
                   for o in offsets}
            new = {n for n in new if flat[n] == UNKNOWN} - chosen
            if budget_left is not None and len(chosen) + len(new) > budget_left:
                left_out += 1
                continue
            chosen |= new
            split[lev] += 1
        return np.array(sorted(chosen), dtype=np.int64), {
            "split": split, "differing": len(cells), "budget_left_out": left_out}

    def _differing(self, code: np.ndarray, code_on: np.ndarray, s: int) -> list[tuple]:
        """The unsplit cells of side ``s`` (finest spacings) whose closed box differs:
        (priority 0 if it differs in ``on``, else 1; facet; lower corner...)."""
        d = self.dim
        known = code != UNKNOWN
        n_cells = [(n - 1) // s for n in self.shape]
        # Every corner computed (the cell exists) and its centre not (it is not split).
        exists = np.ones((self.n_facets, *n_cells), dtype=bool)
        for o in itertools.product((0, s), repeat=d):
            sl = (slice(None), *(slice(k, k + s * m, s) for k, m in zip(o, n_cells, strict=True)))
            exists &= known[sl]
        centre = (slice(None), *(slice(s // 2, s // 2 + s * m, s) for m in n_cells))
        leaf = exists & ~known[centre]
        if not leaf.any():
            return []
        differs = _box_differs(code, s, n_cells)
        differs_on = _box_differs(code_on, s, n_cells)
        out = []
        for idx in zip(*np.nonzero(leaf & differs), strict=True):
            f, *cell = (int(i) for i in idx)
            prio = 0 if differs_on[(f, *cell)] else 1
            out.append((prio, f, *(c * s for c in cell)))
        return out


def _box_differs(code: np.ndarray, s: int, n_cells: list[int]) -> np.ndarray:
    """Per cell of side ``s``: its closed box holds an ``ALWAYS`` node, or computed nodes
    with two codes."""
    d = code.ndim - 1
    win = np.lib.stride_tricks.sliding_window_view(code, (s + 1,) * d, axis=tuple(range(1, d + 1)))
    win = win[(slice(None), *(slice(0, s * m, s) for m in n_cells))]
    axes = tuple(range(d + 1, 2 * d + 1))
    big = np.iinfo(np.int64).max
    hi = np.where(win >= 0, win, -1).max(axis=axes)
    lo = np.where(win >= 0, win, big).min(axis=axes)
    always = (win == ALWAYS).any(axis=axes)
    return always | ((hi >= 0) & (lo != hi))


def _always(variants: pd.DataFrame) -> np.ndarray:
    """Rows that count as a difference of their own: a transient label, or one that
    verification found not robust."""
    transient = (variants["motion"].astype(object) == "transient").to_numpy(bool)
    return transient | not_robust(variants).to_numpy(bool)


def cell_columns(lattice: Lattice, nodes: np.ndarray) -> dict[str, np.ndarray]:
    """``level`` and, per refined axis, ``<axis>_lo`` and ``<axis>_hi`` (the half-open box
    a node stands for) of ``nodes``."""
    lev = lattice.level(nodes)
    pos = lattice.position(nodes)
    out = {"level": lev}
    for j, name in enumerate(lattice.ref.axes):
        a = lattice.axes[name]
        x = a.start + pos[:, j] * a.step
        half = a.step * 2.0 ** (lattice.levels - lev) / 2
        out[f"{name}_lo"] = x - half
        out[f"{name}_hi"] = x + half
    return out


def refine(lattice: Lattice, evaluate, on_wave=None) -> tuple[pd.DataFrame, list[dict]]:
    """Run the waves: ``evaluate(nodes, wave)`` computes the nodes (ascending) and returns
    their rows (``variant_id`` = node, the watched columns); wave 0 is the coarse grid, and
    the refinement's budget holds over all waves.
    Returns every computed row (with ``wave``) and a record of each wave; ``on_wave(record)``
    is told of each as it ends."""
    nodes = lattice.coarse()
    parts, log = [], []
    wave = 0
    decided: dict = {}
    while len(nodes):
        rows = evaluate(nodes, wave).assign(wave=wave)
        parts.append(rows)
        record = {"wave": wave, "variants": len(nodes), **decided}
        log.append(record)
        if on_wave is not None:
            on_wave(record)
        done = pd.concat(parts, ignore_index=True)
        budget = lattice.ref.budget
        left = None if budget is None else budget - len(done)
        nodes, decided = lattice.next_wave(done, left)
        wave += 1
    log.append({"wave": wave, "variants": 0, **decided})
    if on_wave is not None:
        on_wave(log[-1])
    return pd.concat(parts, ignore_index=True), log


def lattice_meta(lattice: Lattice, log: list[dict] | None = None) -> dict:
    """What the tables' provenance keeps of a refinement: its table, the finest lattice of
    each refined axis (start, step, n) and the record of its waves."""
    return {**lattice.ref.to_dict(),
            "facets": [a for a in lattice.axes if a not in lattice.ref.axes],
            "shape": list(lattice.full_shape), "refined_dims": list(lattice.refined),
            "finest": {a: {"start": lattice.axes[a].start, "step": lattice.axes[a].step,
                           "n": len(lattice.axes[a])} for a in lattice.ref.axes},
            "waves": log or []}


def finest_map(variants: pd.DataFrame, refine_meta: dict) -> pd.DataFrame:
    """The finest-level map of a refined run: one row per node of the finest lattice (per
    case and value of the other axes), each filled from the computed row of the highest
    ``level`` whose box (``<axis>_lo <= x < <axis>_hi``) holds it, with the node's own
    axis values, ``computed`` (the row is that node's own) and the source's ``variant_id``.
    Painting the rows coarse level first, finer over them, is that rule."""
    fin = refine_meta["finest"]
    names = list(fin)
    # The facet of a row (its case and the other axes' values) from its node number: two
    # cases of one name (another kappa, say) are two facets.
    shape = tuple(refine_meta["shape"])
    idx = np.unravel_index(variants["variant_id"].to_numpy(np.int64), shape)
    others = [d for d in range(len(shape)) if d not in refine_meta["refined_dims"]]
    facet = np.ravel_multi_index([idx[d] for d in others], [shape[d] for d in others])
    out = []
    for _key, g in variants.groupby(facet, sort=True):
        g = g.sort_values(["level", "variant_id"], kind="stable").reset_index(drop=True)
        grid_shape = tuple(fin[a]["n"] for a in names)
        owner = np.full(grid_shape, -1, dtype=np.int64)
        spans = []
        for a in names:
            start, step, n = fin[a]["start"], fin[a]["step"], fin[a]["n"]
            lo = np.ceil(np.round((g[f"{a}_lo"].to_numpy(float) - start) / step, 6))
            hi = np.ceil(np.round((g[f"{a}_hi"].to_numpy(float) - start) / step, 6))
            spans.append((np.clip(lo, 0, n).astype(int), np.clip(hi, 0, n).astype(int)))
        for r in range(len(g)):
            owner[tuple(slice(lo[r], hi[r]) for lo, hi in spans)] = r
        if (owner < 0).any():
            raise ValueError("finest_map: the coarse grid is not computed whole")
        nodes = np.indices(grid_shape).reshape(len(grid_shape), -1)
        filled = g.iloc[owner.reshape(-1)].reset_index(drop=True)
        own = np.ones(len(filled), dtype=bool)
        for a, k in zip(names, nodes, strict=True):  # the source row is the node's own
            start, step = fin[a]["start"], fin[a]["step"]
            own &= np.round((filled[a].to_numpy(float) - start) / step).astype(int) == k
            filled[a] = np.round(start + k * step, 12)
        # A filled cell carries its source's results, not its parameters: what the engine
        # derived from a refined axis (the speed from gamma, the bolt from kappa) is not
        # this cell's.
        for a in names:
            for col in DERIVED.get(a, ()):
                if col in filled:
                    filled[col] = filled[col].where(own)
        filled["computed"] = own
        out.append(filled)
    return pd.concat(out, ignore_index=True)


def map_rows(variants: pd.DataFrame, meta: dict) -> pd.DataFrame:
    """The rows a regime map draws: a refined run's finest-level map (``finest_map``),
    else the variants as they are."""
    ref = meta.get("refine")
    if not ref or "shape" not in ref or "level" not in variants:
        return variants
    return finest_map(variants, ref)
