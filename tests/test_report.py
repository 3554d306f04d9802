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
    integrates (``ensemble.commands.run._Reports``), B's here; both are complete, printed in
    the sweeps' order after the runs, and A's figures are those the report command draws
    from A's run folder."""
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
    again = tmp_path / "again"
    shutil.copytree(out / "first", again, ignore=shutil.ignore_patterns("figures", "index.html"))
    assert main(["report", str(again)]) == 0
    assert (sorted(p.name for p in (again / "figures").glob("*.png"))
            == sorted(p.name for p in (out / "first" / "figures").glob("*.png")))
    for png in ("bifurcation_y23_gamma.png", "cascade_coupled_y23_heatmap.png"):
        assert (again / "figures" / png).read_bytes() == (out / "first" / "figures" / png
                                                          ).read_bytes(), png
