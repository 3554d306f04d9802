"""The report of a run folder: every figure the run supports, and the index that shows them."""

import re

from ensemble.cli import main
from ensemble.study.runner import run_sweep
from ensemble.study.sweep import load_sweep

SWEEP = """
name = "mini"
title = "Mini study"
cases = ["rub", "looseness", "coupled"]
record = true
[fixed]
gap = 60e-6
[axes]
gamma = [5.0, 5.5, 6.0]
[settings]
transient_revs = 20
record_revs = 16
[report]
swept = "gamma"
cascade_dofs = ["y23"]
compare = [["rub", "coupled"]]
at = [5.5]
"""


def test_run_folder_report(tmp_path, capsys, taichi_cpu):
    sweep_file = tmp_path / "mini.toml"
    sweep_file.write_text(SWEEP)
    out = tmp_path / "run"
    run_sweep(load_sweep(str(sweep_file)), out, progress=False)
    assert main(["report", str(out)]) == 0
    index = (out / "index.html").read_text()
    pngs = sorted(p.name for p in (out / "figures").glob("*.png"))
    expected = {"campbell.png", "bifurcation_y23_gamma.png", "compare_rub_coupled_gamma_5.5.png",
                "pedestal_gamma_5.5.png"} | {f"cascade_{c}_y23_{k}.png" for c in
                                              ("rub", "looseness", "coupled")
                                              for k in ("waterfall", "heatmap")}
    assert expected <= set(pngs)
    for name in pngs:  # the index shows every figure
        assert f"figures/{name}" in index
    assert len(re.findall(r"<tr", index)) >= 9  # the motion table: a row per variant
    assert "Mini study" in index
    # export writes what other tools read
    assert main(["export", str(out), "--format", "csv"]) == 0
    assert (out / "export" / "variants.csv").exists()
    assert "variants.csv (9 rows)" in capsys.readouterr().out


def test_a_run_of_several_sweeps_draws_their_reports_beside_the_next_sweeps(tmp_path, capsys,
                                                                             taichi_cpu):
    """``rotor-ensemble run A B``: A's report is drawn in a background process while B
    integrates (``ensemble.commands.run._Reports``), B's by this process and the background
    one together; both are complete, printed in the sweeps' order after the runs, and each
    has the figures, bytes and index the report command draws from its run folder."""
    import shutil

    files = []
    for name, gammas in (("first", "[5.0, 6.0]"), ("second", "[5.5, 6.0]")):
        f = tmp_path / f"{name}.toml"
        f.write_text(SWEEP.replace('"mini"', f'"{name}"').replace(
            '["rub", "looseness", "coupled"]', '["rub", "coupled"]').replace(
            "[5.0, 5.5, 6.0]", gammas).replace("at = [5.5]", "at = [6.0]"))
        files.append(str(f))
    out = tmp_path / "run"
    assert main(["run", *files, "--out", str(out), "--workers", "1", "--quiet"]) == 0
    printed = capsys.readouterr().out
    lines = [ln.strip() for ln in printed.splitlines() if "report" in ln]
    assert lines == [f"report: {out / 'first' / 'index.html'}",
                     f"report: {out / 'second' / 'index.html'}",
                     f"report of all sweeps: {out / 'index.html'}"], printed
    assert printed.index("report: ") > printed.rindex("variants in 1 chunks")  # after the runs
    for name in ("first", "second"):
        index = (out / name / "index.html").read_text()
        pngs = sorted(p.name for p in (out / name / "figures").glob("*.png"))
        assert {"campbell.png", "bifurcation_y23_gamma.png"} <= set(pngs)
        assert all(f"figures/{p}" in index for p in pngs)
        again = tmp_path / f"again_{name}"
        shutil.copytree(out / name, again,
                        ignore=shutil.ignore_patterns("figures", "index.html", "atlas*"))
        assert main(["report", str(again)]) == 0
        assert sorted(p.name for p in (again / "figures").glob("*.png")) == pngs
        for png in pngs:
            assert (again / "figures" / png).read_bytes() == (out / name / "figures" / png
                                                              ).read_bytes(), (name, png)
        assert (again / "index.html").read_text() == index
        assert (again / "atlas.html").exists() == (out / name / "atlas.html").exists()


def test_claims_give_each_figure_to_one_drawer(tmp_path):
    """Two drawers of one report (``ensemble.report.Claims`` on one folder): each figure
    goes to the first that asks, never to both."""
    from ensemble.report import Claims

    a, b = Claims(tmp_path), Claims(tmp_path)
    assert a.take("x.png") and not b.take("x.png") and not a.take("x.png")
    assert b.take("y.png") and not a.take("y.png")


def test_the_last_report_is_shared_only_where_a_copy_of_its_tables_fits():
    """``ensemble.report._room_for_a_copy``: a helper's copy of tables larger than
    half the available memory is not made (the report is then drawn by one process)."""
    import pandas as pd

    from ensemble.report import _room_for_a_copy
    from ensemble.study.tables import Tables

    small = Tables(variants=pd.DataFrame({"a": [1.0]}), poincare=pd.DataFrame(),
                   peaks=pd.DataFrame(), histories=pd.DataFrame(), meta={})
    assert _room_for_a_copy(small)

    class Huge(pd.DataFrame):
        def memory_usage(self, *a, **k):
            return pd.Series([2 ** 62])

    huge = Tables(variants=Huge({"a": [1.0]}), poincare=pd.DataFrame(), peaks=pd.DataFrame(),
                  histories=pd.DataFrame(), meta={})
    assert not _room_for_a_copy(huge)
