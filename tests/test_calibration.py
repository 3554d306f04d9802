"""Calibration (ensemble.calibration): files, targets, constraints, and a recovery test.

The recovery test makes a target table with the engine from a rotor whose unbalance is
known (0.25 g m on each disc of the built-in reconstruction), hides it, and calibrates the
unbalance and the tangential penalty eps_T to that table through ``rotor-ensemble
calibrate``. Four rub labels (P1, P1, P2, P1 at gamma = 1 ... 4) pin the unbalance between
the contact threshold at gamma = 3 (below about 0.19 g m the rotor does not reach the stop
there) and the onset of a P3 at gamma = 2 (above about 0.33 g m): the best candidate must
lie within a factor 1.5 of the truth and the equally good candidates span less than a third
of the (log) range. The labels do not depend on eps_T across 8 ... 800 MN/m, and the
calibration must say so (not identifiable). Tolerances: the band between those two
thresholds is what four discrete labels can resolve; a factor 1.5 is its half-width on each
side of 0.25 g m.
"""

import json
import math
import tomllib

import pandas as pd
import pytest

from ensemble.calibration.candidates import check
from ensemble.calibration.spec import CalibrationError, load_calibration
from ensemble.calibration.target import (
    NO_CONTACT,
    TargetError,
    agreement,
    read_target,
    run_labels,
)
from ensemble.model.rotor_file import load_rotor
from ensemble.model.rotor_keys import rotor_table

TRUE_UNBALANCE = 2.5e-4  # kg m, on each disc

STUDY = """\
name = "mini_speed"
title = "A short speed study of the single rub"
rotor = "reconstruction"
cases = ["rub"]
record = false
chunk_size = 16
[fixed]
gap = 80e-6
[axes]
gamma = [1.0, 2.0, 3.0, 4.0]
[settings]
record_revs = 96
verify = true
"""

CALIBRATION = """\
name = "mini_calibration"
title = "Unbalance and eps_T from four rub labels"
study = "study.toml"
chunk_size = 16
[target]
file = "target.csv"
[settings]
verify = false
[parameters.unbalance]
rotor = ["disc[0].unbalance", "disc[1].unbalance"]
low = 1.56e-4
high = 1.56e-3
scale = "log"
unit = "g m"
[parameters.eps_T]
rotor = "rub.eps_T"
low = 8e6
high = 8e8
scale = "log"
unit = "MN/m"
[parameters.shaft_diameter]
rotor = ["shaft.outer_diameter", "disc[0].inner_diameter", "disc[1].inner_diameter"]
low = 0.012
high = 0.018
unit = "mm"
[constraints.critical_speeds]
rpm = [1680.0, 6450.0]
tolerance = 0.01
solve = ["shaft_diameter"]
[design]
method = "lhs"
n = 8
seed = 1
[refine]
rounds = 1
around = 2
n = 4
verify = 2
"""


def _write(folder, calibration=CALIBRATION, target="case,gamma,channel,motion\n"
           "rub,1.0,rub node,P1\n"):
    (folder / "study.toml").write_text(STUDY)
    (folder / "cal.toml").write_text(calibration)
    (folder / "target.csv").write_text(target)
    return folder / "cal.toml"


@pytest.mark.parametrize("change, words", [
    (('[design]', '[designs]'), "unknown key"),
    (('rotor = "rub.eps_T"', 'rotor = "rub.eps_T"\ncolumn = "eps_T"'), "one of them"),
    (('unit = "MN/m"', 'unit = "MN/m"\nmode = "twice"'), "mode: 'twice'"),
    (('solve = ["shaft_diameter"]', 'solve = ["diameter"]'), "'diameter' is not a parameter"),
    (('low = 8e6', 'low = 8e9'), "need low < high"),
    (('low = 1.56e-4', 'low = 0.0'), "log range needs low > 0"),
    (('n = 8', 'n = 0'), "[design].n: 0"),
    (('rotor = "rub.eps_T"', 'rotor = "rub[0].eps_T"'), "rub"),
    (('rotor = "rub.eps_T"', 'column = "mu"\nchoices = [0.1, 0.2]'), "not both"),
    (('study = "study.toml"', 'study = "nowhere.toml"'), "nowhere.toml"),
])
def test_calibration_files_name_what_is_wrong(tmp_path, change, words):
    path = _write(tmp_path, CALIBRATION.replace(*change))
    with pytest.raises(CalibrationError) as err:
        cal = load_calibration(path)
        check(cal, rotor_table(load_rotor("reconstruction")),
              {p.name: p.from_unit(0.5) for p in cal.free})
    assert words in str(err.value)


@pytest.mark.parametrize("row, words", [
    ("rub,1.0,rotor,P1", "channel: 'rotor'"),
    ("rub,1.0,rub node,P0", "motion: 'P0'"),
    ("gearbox,1.0,rub node,P1", "case: 'gearbox'"),
    ("looseness,1.0,pedestal bearing,no-contact", "which has no rub"),
    ("rub,fast,rub node,P1", "every entry needs a number"),
])
def test_target_tables_name_the_row_and_column(tmp_path, row, words):
    p = tmp_path / "t.csv"
    p.write_text(f"case,gamma,channel,motion\nrub,2.0,rub node,P2\n{row}\n")
    with pytest.raises(TargetError) as err:
        read_target(p, "gamma")
    assert words in str(err.value)


def test_labels_are_read_at_the_target_channel_and_no_contact_coded():
    target = pd.DataFrame(dict(case=["rub", "rub", "looseness", "coupled", "coupled"],
                               gamma=[0.5, 1.0, 1.0, 1.0, 2.0],
                               channel=["rub node", "rub node", "pedestal bearing",
                                        "state", "rub node"],
                               motion=[NO_CONTACT, "P2", "P3", "chaotic", "P1"],
                               clear=[True, True, True, False, True]))
    v = pd.DataFrame(dict(variant_id=range(5), case=["rub", "rub", "looseness", "coupled",
                                                     "coupled"],
                          gamma=[0.5, 1.0, 1.0, 1.0, 2.0], rub=[True, True, False, True, True],
                          rub_contact=[False, True, False, True, True],
                          diverged=[False, False, False, False, True],
                          motion=["P1", "P2", "P1", "chaotic", "P1"],
                          motion_y14=["P1", "P2", "P1", "P1", "P1"],
                          motion_y30=["P1", "P1", "P3", "P1", "P1"],
                          rub_node=14, pedestal_bearing_node=30))
    lab = run_labels(v, target, "gamma")
    assert lab["label"].tolist() == [NO_CONTACT, "P2", "P3", "chaotic", "diverged"]
    assert lab["match"].tolist() == [True, True, True, True, False]
    a = agreement(lab).iloc[0]  # the unclear entry is not scored
    assert (a["matched"], a["entries"], a["matched_coupled"], a["entries_coupled"]) == (
        3, 4, 0, 1)
    # By candidate, with the unclear entry not run (as a calibration's waves skip it):
    # every candidate still gets every entry, the one not run without a label.
    two = pd.concat([v.assign(cand=0), v.assign(cand=1)]).query("~(case == 'coupled' and "
                                                                 "gamma == 1.0)")
    lab = run_labels(two, target, "gamma", by=["cand"])
    assert len(lab) == 10 and lab.groupby("cand").size().tolist() == [5, 5]
    assert lab.loc[~lab["clear"], "label"].isna().all()
    assert agreement(lab, by=["cand"])["matched"].tolist() == [3, 3]


def test_the_constraint_solves_its_parameters_from_the_modal_model(tmp_path):
    cal = load_calibration(_write(tmp_path, CALIBRATION.replace(
        'solve = ["shaft_diameter"]', 'solve = ["shaft_diameter", "span"]').replace(
        "[constraints", '[parameters.span]\nrotor = "shaft.element_length[9:18]"\n'
        'mode = "total"\nlow = 0.15\nhigh = 0.6\n[constraints').replace(
        'rotor = ["disc[0].unbalance", "disc[1].unbalance"]', 'rotor = ["disc[0].width", '
        '"disc[1].width"]').replace("low = 1.56e-4\nhigh = 1.56e-3", "low = 0.005\nhigh = 0.02")))
    base = rotor_table(load_rotor("reconstruction"))
    c = check(cal, base, {"unbalance": 0.013, "eps_T": 8e7})  # heavier discs than the file's
    assert c.feasible and max(abs(r) for r in c.residuals) < 1e-3
    assert c.values["shaft_diameter"] != pytest.approx(0.015, rel=1e-3)  # it had to move
    # Too narrow a range for the diameter: no solution, recorded as infeasible with why.
    narrow = load_calibration(_write(tmp_path, CALIBRATION.replace(
        "low = 0.012\nhigh = 0.018", "low = 0.016\nhigh = 0.017")))
    c = check(narrow, base, {"unbalance": 1.56e-4, "eps_T": 8e7})
    assert not c.feasible and "no shaft_diameter within their ranges" in c.note


@pytest.fixture(scope="module")
def calibrated(tmp_path_factory, taichi_cpu):
    """A target made from the rotor with TRUE_UNBALANCE, then ``rotor-ensemble calibrate``."""
    from ensemble.cli import main
    from ensemble.engine.driver import Ensemble
    from ensemble.study.sweep import load_sweep
    from ensemble.study.tables import analyse

    folder = tmp_path_factory.mktemp("calibration")
    _write(folder)
    study = load_sweep(str(folder / "study.toml"))
    rows = study.variants.assign(**{"rotor.disc[0].unbalance": TRUE_UNBALANCE,
                                    "rotor.disc[1].unbalance": TRUE_UNBALANCE})
    truth = analyse(Ensemble(load_rotor("reconstruction"), study.settings).run(rows)).variants
    entries = pd.DataFrame(dict(case="rub", gamma=truth["gamma"], channel="rub node",
                                motion="P1"))
    labels = run_labels(truth, entries.assign(clear=True), "gamma")["label"]
    entries.assign(motion=labels).to_csv(folder / "target.csv", index=False)
    out = folder / "out"
    assert main(["calibrate", str(folder / "cal.toml"), "--out", str(out), "--workers", "1",
                 "--quiet"]) == 0
    return folder, out, labels.tolist()


def test_the_calibration_recovers_a_hidden_unbalance(calibrated):
    folder, out, labels = calibrated
    assert labels == ["P1", "P1", "P2", "P1"]  # what the four thresholds above rest on
    summary = json.loads((out / "summary.json").read_text())
    assert summary["matched"] == summary["entries"] == 4
    best = summary["values"]["unbalance"]
    assert abs(math.log(best / TRUE_UNBALANCE)) <= math.log(1.5)
    ident = summary["identifiability"]
    assert ident["unbalance"]["identifiable"] and ident["unbalance"]["share"] < 1 / 3
    assert ident["unbalance"]["low"] <= TRUE_UNBALANCE * 1.5
    assert ident["unbalance"]["high"] >= TRUE_UNBALANCE / 1.5
    assert not ident["eps_T"]["identifiable"]  # the labels do not see the friction penalty
    # ... though every candidate's runs had its eps_T (the rotor key reaches the contact law)
    cand = pd.read_parquet(out / "candidates.parquet").set_index("candidate")
    runs = pd.read_parquet(out / "waves" / "w00" / "variants.parquet")
    assert (runs["eps_T"].to_numpy() == cand.loc[runs["tag_candidate"], "eps_T"].to_numpy()
            ).all()


def test_the_calibration_writes_its_tables_rotor_and_report(calibrated):
    folder, out, _ = calibrated
    cand = pd.read_parquet(out / "candidates.parquet")
    assert len(cand) == 12 and cand["feasible"].all()
    assert {"unbalance", "eps_T", "shaft_diameter", "critical_speed_2_residual",
            "agreement", "matched_rub", "label_rub_gamma_3"} <= set(cand.columns)
    assert (cand["critical_speed_1_residual"].abs() <= 0.01).all()
    summary = json.loads((out / "summary.json").read_text())
    best = load_rotor(out / "best_rotor.toml")  # a rotor file like any other
    assert best.discs[0].unbalance == pytest.approx(summary["values"]["unbalance"])
    study = tomllib.loads((out / "best_study.toml").read_text())
    assert study["rotor"] == "best_rotor.toml" and study["axes"]["gamma"] == [1, 2, 3, 4]
    rerun = pd.read_parquet(out / "best_labels.parquet")
    assert rerun["match"].all()  # its study rerun on the written rotor agrees as well
    assert rerun["robust"].all()  # ... with the study's verification on
    verified = pd.read_parquet(out / "verified_labels.parquet")
    assert verified["candidate"].nunique() == 2 and "robust" in verified
    assert cand["verified"].sum() == 2 and summary["matched_robust"] == 4
    assert summary["best"] in set(verified["candidate"])
    index = (out / "index.html").read_text()
    for png in ("agreement_by_parameter", "entries_best_candidates",
                "best_bifurcation_vs_target"):
        assert f"figures/{png}.png" in index and (out / "figures" / f"{png}.png").stat().st_size
    assert "not identifiable from this target" in index and "best/index.html" in index


def test_a_calibration_started_again_reuses_every_wave(calibrated, capsys, monkeypatch):
    from ensemble.calibration import search
    from ensemble.calibration.search import run_calibration

    def no_solve(*a, **k):
        raise AssertionError("a constraint was solved again")

    monkeypatch.setattr(search, "check", no_solve)  # the checks come from checks.json
    folder, out, _ = calibrated
    first = json.loads((out / "summary.json").read_text())
    before = {p: p.stat().st_mtime_ns for p in (out / "waves").rglob("c*.variants.parquet")}
    _, summary = run_calibration(load_calibration(folder / "cal.toml"), out, workers=1,
                                 progress=True)
    after = {p: p.stat().st_mtime_ns for p in (out / "waves").rglob("c*.variants.parquet")}
    assert before == after and len(after) == 4  # no chunk ran again (2 + 1 + verify)
    assert "0 run now" in capsys.readouterr().out
    assert summary["best"] == first["best"] and summary["values"] == first["values"]


def test_the_best_against_target_figure_puts_the_source_label_on_top():
    from ensemble.figures.calibration import best_against_target

    v = pd.DataFrame(dict(variant_id=[0, 1], case="rub", gamma=[1.0, 2.0], rub_node=23,
                          pedestal_bearing_node=26))
    pts = pd.DataFrame(dict(variant_id=[0, 1], rev=[0, 0], y23=[1e-5, 2e-5]))
    lab = pd.DataFrame(dict(case="rub", gamma=[1.0, 2.0], channel="rub node",
                            motion=["P2", "quasi-periodic"], clear=True,
                            label=["P2", "chaotic"], match=[True, False]))
    fig = best_against_target(v, pts, lab, "gamma")
    texts = {(t.get_text(), t.xy[0]): t.xyann[1] for t in fig.axes[0].texts
             if hasattr(t, "xyann")}
    assert texts[("QP", 2.0)] > texts[("CH", 2.0)]  # the source's QP above the model's CH
    assert "1 of 2 clear entries match" in fig.axes[0].get_title(loc="left")


def test_a_calibration_file_is_not_taken_for_a_sweep():
    from ensemble.study.sweep import SweepError, builtin_calibrations, builtin_sweeps, load_sweep

    assert {"calibrate_paper_speed", "calibrate_paper_speed_readings"} <= set(
        builtin_calibrations())
    assert not set(builtin_calibrations()) & set(builtin_sweeps())
    with pytest.raises(SweepError, match="a calibration file.*rotor-ensemble calibrate"):
        load_sweep(str(builtin_calibrations()["calibrate_paper_speed"]))
    cal = load_calibration("calibrate_paper_speed")  # the shipped one loads and checks
    assert len(cal.free) == 7 and [p.name for p in cal.solved] == ["diameter_middle",
                                                                     "span_discs"]


def test_the_ranking_puts_robust_verified_matches_first():
    """One ranking for the search, the summary and the report's figures."""
    from ensemble.calibration.search import rank

    c = pd.DataFrame(dict(candidate=[0, 1, 2, 3], feasible=[True, True, True, False],
                          matched=[26.0, 25.0, 26.0, 27.0], unsettled=[0, 0, 1, 0],
                          matched_robust=[24.0, 25.0, None, None]))
    assert rank(c)["candidate"].tolist() == [1, 0, 2]  # the infeasible is never ranked
    assert rank(c.drop(columns="matched_robust"))["candidate"].tolist() == [0, 2, 1]
