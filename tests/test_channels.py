"""Any rotor is a first-class rotor: outputs are named by the user's nodes, never the default's.

A rotor file like the default one but with the stop at node 14 runs a small sweep to its
report: every column, channel, peak row, figure file and label says 14 where the default
rotor says 23, and nothing anywhere says 23.
"""

import json

import pandas as pd
import pytest

from ensemble.cli import main
from ensemble.model.channels import Channels
from ensemble.model.rotor_file import load_rotor
from ensemble.study.runner import run_sweep
from ensemble.study.store import load_run
from ensemble.study.sweep import load_sweep

SWEEP = """
name = "node14"
title = "Rub at node 14"
rotor = "rotor14.toml"
cases = ["rub", "coupled"]
record = true
[fixed]
gap = 60e-6
[axes]
gamma = [5.0, 5.5]
[settings]
transient_revs = 20
record_revs = 16
[report]
swept = "gamma"
compare = [["rub", "coupled"]]
at = [5.0]
"""


def test_default_rotor_keeps_its_names():
    ch = Channels.of_spec(load_rotor(None))
    assert ch.dofs == ("y23", "z23", "y26", "z26", "y_p")
    assert ch.pp_columns[0] == "pp_y23_m" and ch.roles() == {"rub_node": 23,
                                                             "pedestal_bearing_node": 26}


@pytest.fixture(scope="module")
def run14(tmp_path_factory, taichi_cpu):
    from importlib import resources

    tmp = tmp_path_factory.mktemp("node14")
    text = resources.files("ensemble.data").joinpath("default_rotor.toml").read_text()
    assert "node = 23" in text
    (tmp / "rotor14.toml").write_text(text.replace("node = 23", "node = 14"))
    (tmp / "node14.toml").write_text(SWEEP)
    out = tmp / "run"
    run_sweep(load_sweep(str(tmp / "node14.toml")), out, progress=False)
    assert main(["report", str(out)]) == 0
    return out


def test_a_rotor_with_its_rub_at_node_14_is_named_by_it(run14):
    t = load_run(run14)
    v = t.variants
    assert (v.rub_node == 14).all() and (v.pedestal_bearing_node == 26).all()
    for col in ("pp_y14_m", "pp_z14_m", "pp_y14", "motion_y14", "period_y14", "decided_by_y14",
                "motion_y26", "amp_1x_y14_m", "phase_1x_y14_deg"):
        assert col in v, col
    assert {"y14", "z14", "y26", "z26", "y_p"} <= set(t.histories.columns)
    assert {"y14", "v_y14", "y_p", "v_y_p"} <= set(t.poincare.columns)
    assert set(t.peaks.dof) == {"y14", "y26"}
    assert t.meta["rub_node"] == 14
    # Nothing the user reads carries the default rotor's rub node.
    for frame in (v, t.histories, t.poincare, t.peaks):
        assert not [c for c in frame.columns if "23" in c]
    pngs = sorted(p.name for p in (run14 / "figures").glob("*.png"))
    assert "bifurcation_y14_gamma.png" in pngs and "cascade_rub_y14_heatmap.png" in pngs
    assert not [p for p in pngs if "23" in p]
    index = (run14 / "index.html").read_text()
    assert "y14" in index and "node 14" in index and "y23" not in index


def test_csv_export_and_figure_labels_use_the_rotor_nodes(run14):
    from ensemble.figures import waveforms

    t = load_run(run14)
    assert main(["export", str(run14), "--format", "csv"]) == 0
    header = (run14 / "export" / "variants.csv").read_text().splitlines()[0]
    assert "pp_y14_m" in header and "23" not in header
    meta = json.loads((run14 / "export" / "variants.csv.meta.json").read_text())
    assert meta["rub_node"] == 14
    fig = waveforms.comparison_figure(t.variants, t.histories, 5.0, cases=("rub", "coupled"))
    labels = [ax.get_ylabel() for ax in fig.axes] + [ax.get_title() for ax in fig.axes]
    assert any("y_{14}" in s for s in labels) and any("node 14" in s for s in labels)
    assert not any("23" in s for s in labels)
    fig = waveforms.pedestal_figure(t.variants, t.histories, 5.0, cases=("coupled",))
    assert "node 26" in fig.axes[1].get_title()


def test_a_report_dof_the_rotor_has_not_is_refused(run14):
    from ensemble.report import write_report

    t = load_run(run14)
    t.meta["report"] = {**t.meta.get("report", {}), "cascade_dofs": ["y23"]}
    with pytest.raises(ValueError, match=r"cascade_dofs: 'y23'.*allowed y14, z14, y26"):
        write_report(run14 / "again", t)
    pd.testing.assert_frame_equal(t.variants, load_run(run14).variants)


def test_the_readme_python_example_runs(tmp_path, monkeypatch, taichi_cpu):
    """The README's Python API example, exactly as written there."""
    import re
    from pathlib import Path

    readme = (Path(__file__).parents[1] / "README.md").read_text()
    section = readme.split("## Python API", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S).group(1)
    assert len(code.strip().splitlines()) <= 10
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(code, "README.md", "exec"), scope)
    v = scope["tables"].variants
    assert len(v) == 18 and v.motion.notna().all()
    assert (tmp_path / "regime.png").stat().st_size > 20_000


def test_public_api():
    import ensemble

    for name in ensemble.__all__:
        assert getattr(ensemble, name) is not None, name
    with pytest.raises(AttributeError):
        ensemble.no_such_thing  # noqa: B018
