"""Adaptive refinement (ensemble.study.refine) on maps with known labels, no rotor: where
the refined map equals the uniform finest grid, which islands it misses (its known limit:
a region inside one coarse cell that touches no computed node), the budget, and the
finest-level map rebuilt from the rows' levels and cell bounds."""

import itertools

import numpy as np
import pandas as pd
import pytest

from ensemble.study.grid import Axis, VariantGrid
from ensemble.study.refine import (
    Lattice,
    RefineError,
    cell_columns,
    finest_grid,
    finest_map,
    lattice_meta,
    parse_refine,
    refine,
)
from ensemble.study.sweep import SweepError, load_sweep

H2 = 1 / 64  # the 2-D map's finest spacing: coarse 1/8, three levels


def _lattice(axes: dict, levels: int, **kw):
    grid = VariantGrid({"gap": 1e-4}, [{"case": "coupled"}], axes)
    ref = parse_refine({"levels": levels, **kw}, axes, verify=False)
    return Lattice(grid, ref), finest_grid(grid, ref)


def _unit_axes(names, n_coarse: int) -> dict:
    step = 1.0 / (n_coarse - 1)
    return {a: Axis(a, start=0.0, step=step, n=n_coarse) for a in names}


def map_2d(x, y):
    """A disc (P2), a wavy band (chaotic), and three islands: A one finest cell wide between
    coarse nodes (P3), B one finest node on a coarse node (P4), C a small disc holding a
    coarse node (QP)."""
    m = np.full(np.shape(x), "P1", dtype=object)
    m[np.hypot(x - 0.45, y - 0.5) < 0.28] = "P2"
    m[y > 0.8 + 0.08 * np.sin(3 * np.pi * x)] = "chaotic"
    m[np.isclose(x, 53 * H2) & (y > 0.1) & (y < 0.25)] = "P3"
    m[np.isclose(x, 16 * H2) & np.isclose(y, 40 * H2)] = "P4"
    m[np.hypot(x - 0.86, y - 0.52) < 0.09] = "quasi-periodic"
    return m


ISLANDS = {"A (one finest cell wide, between coarse nodes)": "P3",
           "B (one finest node, on a coarse node)": "P4",
           "C (a disc holding a coarse node)": "quasi-periodic"}


def _run(lattice, fine, label, extra=None):
    """Refine with ``label(*axis values)`` as the oracle; returns the computed rows, the
    wave log and the nodes asked for in each wave."""
    asked = []

    def evaluate(nodes, wave):
        asked.append(nodes)
        rows = fine.take(nodes)
        vals = [rows[a].to_numpy(float) for a in lattice.axes]
        out = pd.DataFrame({"variant_id": nodes, "case": "coupled", "motion": label(*vals),
                            **{a: rows[a] for a in lattice.axes},
                            **cell_columns(lattice, nodes)})
        if extra is not None:
            out = out.assign(**extra(*vals))
        return out

    rows, log = refine(lattice, evaluate)
    return rows, log, asked


def _truth(fine, label):
    allr = fine.rows(0, len(fine))
    return allr, label(*[allr[a].to_numpy(float) for a in fine.axes])


def _coarse_cell_sees(lattice, truth):
    """Per finest node: the corners of its coarse cell do not all share the label (the
    coarse neighbourhood sees a boundary)."""
    s = 2 ** lattice.levels
    t = np.asarray(truth, dtype=object)[lattice.node[0]]  # one facet here
    sees = np.zeros(t.shape, dtype=bool)
    for cell in itertools.product(*[range((n - 1) // s) for n in t.shape]):
        box = tuple(slice(c * s, c * s + s + 1) for c in cell)
        corners = {t[tuple(c * s + o for c, o in zip(cell, off, strict=True))]
                   for off in itertools.product((0, s), repeat=t.ndim)}
        if len(corners) > 1:
            sees[box] = True
    out = np.zeros(lattice.n, dtype=bool)
    out[lattice.node[0].ravel()] = sees.ravel()
    return out


def test_2d_refined_map_equals_the_finest_grid_where_the_coarse_grid_sees_a_boundary():
    lattice, fine = _lattice(_unit_axes("xy", 9), levels=3)
    rows, log, asked = _run(lattice, fine, map_2d)
    # every node is computed once: a wave never asks for a node an earlier one computed
    every = np.concatenate(asked)
    assert len(every) == len(np.unique(every)) == len(rows)
    filled = finest_map(rows, lattice_meta(lattice, log)).sort_values(["x", "y"])
    allr, truth = _truth(fine, map_2d)
    order = np.lexsort((allr.y.to_numpy(), allr.x.to_numpy()))
    truth, sees = truth[order], _coarse_cell_sees(lattice, truth)[order]
    wrong = filled.motion.to_numpy() != truth
    # Where a coarse cell's corners differ, the refined map is the finest grid's, node for
    # node; what it gets wrong lies in coarse cells whose corners agree.
    assert not (wrong & sees).any()
    found = {name: not wrong[truth == lab].any() for name, lab in ISLANDS.items()}
    print("islands found:", found)
    assert found == {"A (one finest cell wide, between coarse nodes)": False,
                     "B (one finest node, on a coarse node)": True,
                     "C (a disc holding a coarse node)": True}
    # the only cells that differ are island A's: the method's stated limit
    assert set(truth[wrong]) == {"P3"}
    assert wrong.sum() == (truth == "P3").sum()
    share = len(rows) / lattice.n
    assert share < 0.35, share
    assert len(rows) == sum(w["variants"] for w in log)


def map_3d(x, y, z):
    m = np.full(np.shape(x), "P1", dtype=object)
    m[np.hypot(np.hypot(x - 0.5, y - 0.45), z - 0.55) < 0.3] = "P2"
    m[x + 0.3 * y - 0.2 * z > 0.95] = "chaotic"
    return m


def test_3d_refined_map_equals_the_finest_grid_where_the_coarse_grid_sees_a_boundary():
    lattice, fine = _lattice(_unit_axes("xyz", 5), levels=2)
    assert lattice.shape == (17, 17, 17)
    rows, log, _ = _run(lattice, fine, map_3d)
    filled = finest_map(rows, lattice_meta(lattice, log)).sort_values(["x", "y", "z"])
    allr, truth = _truth(fine, map_3d)
    order = np.lexsort((allr.z.to_numpy(), allr.y.to_numpy(), allr.x.to_numpy()))
    sees = _coarse_cell_sees(lattice, truth)[order]
    wrong = filled.motion.to_numpy() != truth[order]
    assert not (wrong & sees).any()
    assert not wrong.any()  # no island here: the whole map is the finest grid's
    assert len(rows) / lattice.n < 0.6


def test_finest_map_is_the_smallest_computed_cell_that_covers_each_node():
    """The map from :func:`finest_map` against the rule as stated, by brute force over
    the rows' cell bounds: each finest node takes the row of the highest level whose
    half-open box holds it."""
    lattice, fine = _lattice(_unit_axes("xy", 5), levels=2)
    rows, log, _ = _run(lattice, fine, map_2d)
    filled = finest_map(rows, lattice_meta(lattice, log))
    for _, node in filled.iterrows():
        inside = rows[(rows.x_lo <= node.x + 1e-12) & (node.x + 1e-12 < rows.x_hi)
                      & (rows.y_lo <= node.y + 1e-12) & (node.y + 1e-12 < rows.y_hi)]
        best = inside[inside.level == inside.level.max()]
        assert len(best) == 1
        assert best.variant_id.iloc[0] == node.variant_id
        assert node.computed == (np.isclose(best.x.iloc[0], node.x)
                                 and np.isclose(best.y.iloc[0], node.y))


def test_a_transient_or_not_robust_node_counts_as_a_difference():
    lattice, fine = _lattice(_unit_axes("xy", 5), levels=2)

    def one_transient(x, y):
        m = np.full(np.shape(x), "P1", dtype=object)
        m[np.isclose(x, 0.5) & np.isclose(y, 0.25)] = "transient"
        return m

    rows, _, _ = _run(lattice, fine, one_transient)
    # The four coarse cells around it split (16 new nodes at 1/8), then the four of those
    # that hold it (16 at 1/16): every finest node within 1/8 of it is computed, and
    # nothing else beside the coarse grid.
    near = rows[(np.abs(rows.x - 0.5) <= 1 / 8 + 1e-9) & (np.abs(rows.y - 0.25) <= 1 / 8 + 1e-9)]
    assert len(near) == 25
    assert len(rows) == 25 + 16 + 16

    def robust(x, y):
        return {"label_robust": ~(np.isclose(x, 0.5) & np.isclose(y, 0.25))}

    lattice_r = Lattice(lattice_grid := VariantGrid({}, [{"case": "coupled"}],
                                                    _unit_axes("xy", 5)),
                        parse_refine({"levels": 2}, lattice_grid.axes, verify=True))
    rows_r, _, _ = _run(lattice_r, finest_grid(lattice_grid, lattice_r.ref),
                        lambda x, y: np.full(np.shape(x), "P1", dtype=object), extra=robust)
    assert len(rows_r) == len(rows)


def test_a_budget_is_spent_on_the_watched_boundaries_first():
    axes = _unit_axes("xy", 9)
    grid = VariantGrid({}, [{"case": "coupled"}], axes)
    ref = parse_refine({"levels": 3, "on": ["motion"], "also": ["rub_contact"],
                        "budget": 81 + 60}, axes, verify=False)
    lattice = Lattice(grid, ref)

    def motion(x, y):
        return np.where(x < 0.3, "P1", "P2").astype(object)

    def contact(x, y):
        return {"rub_contact": y > 0.55}

    rows, log, asked = _run(lattice, finest_grid(grid, ref), motion, extra=contact)
    # filled up to the budget: what is left is less than a split's 5 new nodes
    assert 81 + 60 - 5 < len(rows) <= 81 + 60
    # The 8 coarse cells that the motion boundary (x between 0.25 and 0.375) crosses are
    # all split in wave 1; the budget left the contact boundary's cells partly unsplit.
    wave1 = finest_grid(grid, ref).take(asked[1])
    centres = wave1[np.isclose(wave1.x, 0.3125) & (np.round(wave1.y * 16) % 2 == 1)]
    assert len(centres) == 8
    assert log[1]["budget_left_out"] > 0
    on_motion = (wave1.x > 0.25 - 1e-9) & (wave1.x < 0.375 + 1e-9)
    assert on_motion.sum() == 8 + 8 * 2 + 9  # centres, side midpoints, shared midpoints


def test_refine_tables_are_checked_before_anything_runs(tmp_path):
    base = """name = "r"
cases = ["coupled"]
{extra}
[axes]
gamma = {{ start = 1.0, stop = 3.0, step = 0.5 }}
kappa = [1.0, 2.0]
[refine]
{refine}
"""
    cases = {
        "levels = 0": "levels: 0; allowed integers 1 ... 8",
        'levels = 2\naxes = ["kappa"]': "[refine].axes: 'kappa' needs {start, stop, step}",
        'levels = 2\non = ["amplitude"]': "[refine].on: 'amplitude' is not a label column",
        "levels = 2\nbudget = 5": "budget: 5 is less than the coarse grid's 10 variants",
        'levels = 2\nalso = ["label_robust"]': "'label_robust' needs [settings] verify = true",
        "levels = 2\nwobble = 1": "[refine].wobble: unknown",
    }
    for refine_text, message in cases.items():
        p = tmp_path / "r.toml"
        p.write_text(base.format(extra="", refine=refine_text))
        with pytest.raises(SweepError) as exc:
            load_sweep(str(p))
        assert message in str(exc.value), (refine_text, str(exc.value))
    p.write_text(base.format(extra="starts = 4", refine="levels = 2"))
    with pytest.raises(SweepError, match="starts: not with \\[refine\\]"):
        load_sweep(str(p))
    p.write_text(base.replace("kappa = [1.0, 2.0]", "kappa = {{ start = 0, stop = 100, step = 1 }}")
                 .replace("step = 0.5 }}", "step = 0.02 }}").format(extra="", refine="levels = 7"))
    with pytest.raises(SweepError, match="levels: 7 makes a finest lattice of 163,865,601 "
                                         "nodes; allowed at most"):
        load_sweep(str(p))
    p.write_text(base.format(extra="", refine="levels = 2"))
    sweep = load_sweep(str(p))
    assert sweep.refine.axes == ("gamma",) and len(sweep) == 10


def test_the_refined_rows_are_the_uniform_finest_sweeps_rows():
    """A node's variant_id is its row number in the uniform sweep at the finest spacing, and
    its parameters are that row's: a refined and a uniform run share ids."""
    axes = {"gamma": Axis("gamma", start=0.25, step=0.2, n=33),
            "kappa": Axis("kappa", start=0.0, step=1.0, n=9)}
    grid = VariantGrid({"gap": 8e-5}, [{"case": "coupled"}], axes)
    ref = parse_refine({"levels": 2}, axes, verify=False)
    fine = finest_grid(grid, ref)
    uniform = VariantGrid({"gap": 8e-5}, [{"case": "coupled"}],
                          {"gamma": Axis("gamma", start=0.25, step=0.05, n=129),
                           "kappa": Axis("kappa", start=0.0, step=0.25, n=33)})
    lattice = Lattice(grid, ref)
    nodes = lattice.coarse()
    pd.testing.assert_frame_equal(fine.take(nodes), uniform.take(nodes))
    assert np.allclose(fine.take(nodes).gamma.unique(), np.round(0.25 + 0.2 * np.arange(33), 12))


def test_two_cases_of_one_name_are_two_facets_of_the_map():
    """Cases are told apart by their place in the sweep, not their name: two coupled cases
    at another bolt stiffness each get their own finest-level map."""
    axes = _unit_axes("xy", 5)
    grid = VariantGrid({}, [{"case": "coupled", "kappa": 2.0}, {"case": "coupled",
                                                                "kappa": 4.0}], axes)
    ref = parse_refine({"levels": 1}, axes, verify=False, cases=2)
    lattice, fine = Lattice(grid, ref), finest_grid(grid, ref)

    def evaluate(nodes, wave):
        r = fine.take(nodes)
        motion = np.where((r.x > 0.4) & (r.kappa > 3), "P2", "P1").astype(object)
        return pd.DataFrame({"variant_id": nodes, "case": r.case, "kappa": r.kappa,
                             "x": r.x, "y": r.y, "motion": motion,
                             **cell_columns(lattice, nodes)})

    rows, log = refine(lattice, evaluate)
    filled = finest_map(rows, lattice_meta(lattice, log))
    assert len(filled) == 2 * 81 and not filled.duplicated(["kappa", "x", "y"]).any()
    weak = filled[filled.kappa == 2.0]
    assert (weak.motion == "P1").all() and len(weak) == 81
    with pytest.raises(RefineError, match="budget: 40 is less than the coarse grid.s 50"):
        parse_refine({"levels": 1, "budget": 40}, axes, verify=False, cases=2)
