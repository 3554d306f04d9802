"""A run too large to hold, in miniature: chunks made and planned in waves, a bounded number
of tasks in flight, the tables assembled a chunk at a time and left on disk. The files
must be those of the same sweep run whole in one process."""

import re

import numpy as np
import pandas as pd
import pytest

from ensemble.study import chunks as chunks_module
from ensemble.study import runner, workers
from ensemble.study import summary as summary_module
from ensemble.study.store import concat_parquet, load_run
from ensemble.study.sweep import load_sweep

SWEEP = """
name = "streamed"
cases = ["rub", "coupled"]
record = { gamma = [5.5] }
chunk_size = 5
[fixed]
gap = 60e-6
[axes]
gamma = { start = 5.0, stop = 6.0, step = 0.1 }
[settings]
transient_revs = 6
record_revs = 8
"""


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")
def test_a_streamed_run_writes_the_tables_of_a_whole_one(tmp_path, monkeypatch):
    p = tmp_path / "streamed.toml"
    p.write_text(SWEEP)
    sweep = load_sweep(str(p))
    whole, s_whole = runner.run_sweep(sweep, tmp_path / "whole", progress=False, workers=1)
    monkeypatch.setattr(chunks_module, "WAVE_VARIANTS", 7)  # waves of 2 chunks
    monkeypatch.setattr(summary_module, "IN_MEMORY_VARIANTS", 10)  # 22 variants: left on disk
    monkeypatch.setattr(workers, "IN_FLIGHT_PER_SLOT", 1)
    submitted, running, most = [], [0], [0]
    real = workers._run_tasks

    def watched(tasks, submit, first_done, limit, on_part):
        def count(t):
            submitted.append(t)
            running[0] += 1
            most[0] = max(most[0], running[0])
            return submit(t)

        def done(task, tab):
            running[0] -= 1
            on_part(task, tab)

        real(tasks, count, first_done, limit, done)

    monkeypatch.setattr(workers, "_run_tasks", watched)
    none, s_streamed = runner.run_sweep(sweep, tmp_path / "streamed", progress=False,
                                        workers=2)
    assert none is None and not s_streamed["tables_in_memory"]
    assert most[0] <= 2 < len(submitted)  # never more than a task per slot in flight
    streamed = load_run(tmp_path / "streamed")
    for name in ("variants", "poincare", "peaks", "histories"):
        pd.testing.assert_frame_equal(getattr(streamed, name), getattr(whole, name),
                                      check_exact=True)
    assert len(whole.variants) == 22 and len(whole.histories)
    for key in ("variants", "chunks", "chunks_run", "variant_steps", "diverged"):
        assert s_streamed[key] == s_whole[key], key
    pd.testing.assert_frame_equal(s_streamed["motion_counts"], s_whole["motion_counts"])


def test_assembled_columns_take_the_type_of_all_chunks(tmp_path):
    a = pd.DataFrame({"n": [1, 2], "note": [None, None], "ok": [True, False]})
    b = pd.DataFrame({"n": [2.5], "note": ["nudged start"], "ok": [True]})
    empty = a.iloc[:0]
    paths = []
    for i, df in enumerate((a, empty, b)):
        paths.append(tmp_path / f"{i}.parquet")
        df.to_parquet(paths[-1], index=False)
    concat_parquet(paths, tmp_path / "all.parquet", {"run": 1})
    got = pd.read_parquet(tmp_path / "all.parquet")
    want = pd.concat([a, b], ignore_index=True)
    assert got.n.tolist() == [1.0, 2.0, 2.5] and got.n.dtype == float
    assert got.note.tolist()[2] == "nudged start" and got.note.isna().tolist()[:2] == [True] * 2
    assert got.ok.tolist() == want.ok.tolist()
    assert np.all(got.columns == want.columns)


def test_only_chunks_of_the_sweep_as_it_is_count_as_finished(tmp_path):
    """A chunk file of an edited sweep (another hash) is not finished work: the plan and
    the progress bar must count it as pending. Chunk numbers past 99 999 are read whole."""
    import dataclasses

    from ensemble.engine.driver import Ensemble
    from ensemble.study.store import RunDir

    p = tmp_path / "streamed.toml"
    p.write_text(SWEEP)
    sweep = load_sweep(str(p))
    ens = Ensemble(None, sweep.settings)
    run = RunDir(tmp_path / "run")
    run.chunks.mkdir(parents=True)
    chunks = chunks_module.Chunks(sweep, ens, dataclasses.asdict(sweep.settings), run)
    h0, _ = chunks.chunk(0)
    h1, _ = chunks.chunk(1)
    from ensemble.study.tables import TABLE_NAMES, Tables

    empty = Tables(**{n: pd.DataFrame({"variant_id": pd.Series([], dtype="int64")})
                      for n in TABLE_NAMES})
    run.write_chunk(0, h0, empty)  # a whole chunk (with its manifest)
    for name in (f"c00001-{h1[::-1]}", "c123456-0123456789abcdef"):
        (run.chunks / f"{name}.variants.parquet").write_bytes(b"")
    assert run.finished() == {0, 1, 123456}
    assert chunks.finished() == [0]  # chunk 1's file is of another sweep, 123456 past the end


GRID = """
name = "grid"
title = "A grid too large to hold, in miniature"
cases = ["rub", "coupled"]
[fixed]
gap = 60e-6
[axes]
gamma = [5.0, 5.5, 6.0]
kappa = [0.0, 4.0]
[settings]
transient_revs = 6
record_revs = 8
[report]
regime = { x = "gamma", y = "kappa" }
swept = "gamma"
"""


@pytest.mark.filterwarnings("ignore::DeprecationWarning", "ignore::ResourceWarning")
def test_a_run_too_large_to_hold_gets_a_report_from_its_variants_table(tmp_path, monkeypatch,
                                                                      capsys):
    """Past IN_MEMORY_VARIANTS (12 variants here against 5) the run's tables stay on disk,
    and its report is drawn from the variants table alone: the regime maps of the same
    cells as the whole run's, the Campbell diagram, and an index with the counts by case
    and motion type instead of a row per variant (past TABLE_ROWS). Past
    REPORT_MAX_VARIANTS the run gets no report, and says why; ``rotor-ensemble report``
    draws the same variants-only report."""
    from ensemble.cli import main
    from ensemble.figures import html
    from ensemble.study import contents, plan

    p = tmp_path / "grid.toml"
    p.write_text(GRID)
    whole = tmp_path / "whole"
    assert main(["run", str(p), "--out", str(whole), "--workers", "1", "--quiet"]) == 0
    monkeypatch.setattr(summary_module, "IN_MEMORY_VARIANTS", 5)
    monkeypatch.setattr(plan, "IN_MEMORY_VARIANTS", 5)
    monkeypatch.setattr(html, "TABLE_ROWS", 5)
    big = tmp_path / "big"
    capsys.readouterr()
    assert main(["run", str(p), "--out", str(big), "--workers", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    assert "stay on disk" in printed and "from the variants table alone" in printed
    assert f"report: {big / 'index.html'}" in printed
    maps = {f"regime_{c}_gamma_kappa.png" for c in ("rub", "coupled")}
    assert maps | {"campbell.png"} == {f.name for f in (big / "figures").glob("*.png")}
    index = (big / "index.html").read_text()
    assert 'id="counts"' in index and 'id="variants"' not in index
    assert "12 variants" in index
    v = load_run(whole).variants
    assert html.counts_html(v) in index  # the whole run's counts, from the variants alone
    counts = index.split('id="counts"', 1)[1]
    assert sum(int(n) for n in re.findall(r"<td>(\d+)</td>", counts)) == 12
    for case in ("rub", "coupled"):
        assert f'<td class="text">{case}</td>' in counts
    for name in maps:  # the same regime maps as the whole run's report, byte for byte
        assert (big / "figures" / name).read_bytes() == (whole / "figures" / name).read_bytes()
    # its atlas: the same cells, the Poincare samples streamed a chunk at a time
    from ensemble.explorer.details import read_chunk

    a, b = (read_chunk(d, 0) for d in (whole, big))
    assert a.keys() == b.keys() == {str(i) for i in range(12)}
    assert all(a[i]["poincare"] == b[i]["poincare"] for i in a)
    small = contents.report_tables(big)
    assert small.meta["variants_only"] and len(small.histories) == 0
    pd.testing.assert_frame_equal(small.variants, v[small.variants.columns])
    monkeypatch.setattr(contents, "REPORT_MAX_VARIANTS", 10)
    capsys.readouterr()
    assert main(["run", str(p), "--out", str(big), "--workers", "1", "--quiet"]) == 0
    assert "no report: it is drawn for at most 10 variants" in capsys.readouterr().out
    with pytest.raises(ValueError, match="12 variants; a report is drawn for at most 10"):
        main(["report", str(big)])
