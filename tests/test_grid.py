"""Sweep rows made a chunk at a time (ensemble.study.grid) against the whole table built the
plain way (every combination listed, then the design and the starts crossed in), and the
cost of a huge sweep: counted and cut without its table."""

import itertools
import tracemalloc

import numpy as np
import pandas as pd
import pytest

from ensemble.study.sweep import builtin_sweeps, load_sweep


def whole_table(sw) -> pd.DataFrame:
    """The sweep's table built in one go: rows {**fixed, **case, **axes} for every case and
    combination, the design crossed in, then the starts (the construction before rows were
    made lazily)."""
    g = sw.grid
    values = [g.axes[k].take(np.arange(len(g.axes[k]))).tolist() for k in g.axes]
    combos = (list(itertools.product(*values)) if g.grid == "full"
              else list(zip(*values, strict=True)))
    df = pd.DataFrame([{**g.fixed, **case, **dict(zip(g.axes, c, strict=True))}
                       for case in g.cases for c in combos])
    if g.design is not None:
        df = df.merge(g.design.sample(), how="cross")
    if g.starts > 1:
        df = df.assign(cell=np.arange(len(df))).merge(
            pd.DataFrame({"start": np.arange(g.starts)}), how="cross")
        df["start_seed"], df["start_box"] = g.start_seed, g.start_box
    df.insert(0, "variant_id", np.arange(len(df)))
    df["record"] = g.record_mask(df)
    return df


SYNTHETIC = """
name = "mixed"
grid = "full"
record = { gamma = [1.0, 3.0], case = "looseness" }
[fixed]
gap = 80e-6
[[cases]]
case = "rub"
mu = 0
[[cases]]
case = "looseness"
delta_1 = 1e-3
pedestal_law = "simplified"
[axes]
gamma = { start = 1.0, stop = 3.0, step = 0.5 }
kappa = [0, 2, 4.5]
slip = ["nodal", "surface"]
"""


def _write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("name", sorted(builtin_sweeps()))
def test_builtin_sweeps_rows_equal_the_whole_table(name):
    sw = load_sweep(name)
    whole = whole_table(sw)
    pd.testing.assert_frame_equal(sw.variants, whole)
    cuts = np.unique(np.r_[0, np.linspace(0, len(sw), 5).astype(int)[1:-1], len(sw)])
    parts = pd.concat([sw.grid.rows(a, b) for a, b in itertools.pairwise(cuts)],
                      ignore_index=True)
    pd.testing.assert_frame_equal(parts, whole)


def test_cases_with_their_own_columns_and_record_spec(tmp_path):
    sw = load_sweep(_write(tmp_path, SYNTHETIC))
    whole = whole_table(sw)
    assert len(sw) == 2 * 5 * 3 * 2 == len(whole)
    for a, b in [(0, 7), (29, 31), (30, 60), (55, 60)]:  # one case, both, the last rows
        pd.testing.assert_frame_equal(sw.grid.rows(a, b), whole.iloc[a:b].reset_index(
            drop=True))
    assert whole.record.sum() == 2 * 3 * 2  # looseness at gamma 1 and 3
    g = sw.grid  # the plan's sample (all rows of a sweep this small) counts them all
    assert g.record_mask(g.take(g.sample_index(20_000))).sum() == whole.record.sum()
    # A chunk of rub rows alone still carries the looseness columns, empty, as floats.
    rub = sw.grid.rows(0, 10)
    assert rub.delta_1.isna().all() and rub.delta_1.dtype == float
    assert (rub.mu == 0).all() and rub.mu.dtype == float


def test_design_and_starts_rows(tmp_path):
    design = SYNTHETIC.replace('kappa = [0, 2, 4.5]\n', '').replace(
        'record = { gamma = [1.0, 3.0], case = "looseness" }', 'record = false') + """
[design]
method = "random"
n = 6
seed = 3
[design.ranges]
kappa = { low = 0.0, high = 4.0 }
"""
    sw = load_sweep(_write(tmp_path, design))
    whole = whole_table(sw)
    pd.testing.assert_frame_equal(sw.grid.rows(13, 40), whole.iloc[13:40].reset_index(
        drop=True))
    starts = SYNTHETIC.replace("[fixed]", "starts = 3\nstart_seed = 5\n[fixed]")
    sw = load_sweep(_write(tmp_path, starts, "t.toml"))
    whole = whole_table(sw)
    pd.testing.assert_frame_equal(sw.grid.rows(17, 95), whole.iloc[17:95].reset_index(
        drop=True))


def test_probe_covers_each_axis_extremes(tmp_path):
    sw = load_sweep(_write(tmp_path, SYNTHETIC))
    probe = sw.grid.probe()
    whole = whole_table(sw).set_index("variant_id")
    assert set(probe.case) == {"rub", "looseness"} and set(probe.slip) == {"nodal", "surface"}
    assert (probe.gamma.min(), probe.gamma.max()) == (1.0, 3.0)
    assert (probe.kappa.min(), probe.kappa.max()) == (0, 4.5)
    assert len(probe) == 2 * 2 * 2 * 2
    # They are rows of the sweep, under their own variant_id.
    pd.testing.assert_frame_equal(probe.set_index("variant_id"), whole.loc[probe.variant_id])


def test_a_sweep_of_8e9_variants_is_counted_and_cut_without_its_table(tmp_path):
    text = """
name = "huge"
[fixed]
case = "coupled"
[axes]
gamma = { start = 0.1, stop = 100.0, step = 1e-4 }
kappa = { start = 0.0, stop = 8.0, step = 1e-3 }
"""
    tracemalloc.start()
    sw = load_sweep(_write(tmp_path, text))
    n = len(sw)
    last = sw.grid.rows(n - 3, n)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert n == 999_001 * 8_001
    assert last.variant_id.tolist() == [n - 3, n - 2, n - 1]
    assert last.gamma.tolist() == [100.0] * 3 and last.kappa.tolist() == [7.998, 7.999, 8.0]
    assert peak < 50e6, peak  # nothing of size n (8e9 rows) was made
    with pytest.raises(ValueError, match="7,993,007,001 variants"):
        sw.variants  # noqa: B018 (the property refuses to build it)
