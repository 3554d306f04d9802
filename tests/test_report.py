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
