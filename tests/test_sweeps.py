"""Sweep files: the shipped studies, expansion rules, and errors that name the key."""

import pytest

from ensemble.study.sweep import SweepError, builtin_sweeps, load_sweep


def test_shipped_studies_expand_as_the_source_describes():
    s = load_sweep("paper_speed")
    assert len(s.variants) == 36 and s.variants.record.all()
    assert sorted(s.variants.gamma.unique()) == [0.5 * k for k in range(1, 13)]
    assert set(s.variants.case) == {"rub", "looseness", "coupled"}
    assert (s.variants.gap == 80e-6).all() and (s.variants.kappa == 4.0).all()
    small = load_sweep("paper_bolt_small_lift")
    assert len(small.variants) == 27 and sorted(small.variants.kappa.unique()) == list(range(9))
    large = load_sweep("paper_bolt_large_lift").variants
    assert len(large) == 15
    assert (large[large.case == "looseness"].delta_1 == 1e-3).all()
    assert (large[large.case == "coupled"].delta_1 == 0.25e-3).all()
    assert large[large.case == "rub"].delta_1.isna().all()
    atlas = load_sweep("atlas_gamma_kappa")
    assert len(atlas.variants) == 126 * 33 >= 4000 and not atlas.variants.record.any()
    assert {"paper_speed", "atlas_gamma_delta"} <= set(builtin_sweeps())
    verified = load_sweep("atlas_gamma_kappa_verified")
    assert len(verified.variants) == 25 * 9 and verified.settings.verify
    for name in ("paper_speed", "paper_bolt_small_lift", "paper_bolt_large_lift"):
        s = load_sweep(name).settings
        assert s.verify and s.twin and s.record_revs == 256


def _sweep(tmp_path, text):
    p = tmp_path / "s.toml"
    p.write_text(text)
    return p


def test_zip_grid_and_record_selection(tmp_path):
    s = load_sweep(str(_sweep(tmp_path, """
grid = "zip"
cases = ["coupled"]
[axes]
gamma = [1.0, 2.0, 3.0]
kappa = [0, 4, 8]
[record]
gamma = [2.0]
""")))
    assert s.variants[["gamma", "kappa"]].values.tolist() == [[1, 0], [2, 4], [3, 8]]
    assert s.variants.record.tolist() == [False, True, False]


BAD = [
    ("[axes]\ngamma = [1.0]\n[settings]\nrecord_revz = 3\n", "[settings].record_revz"),
    ("[axes]\ngamma = [1.0]\n[settings]\nrecord_revs = 0\n", "IntegrationSettings.record_revs"),
    ("[axes]\ngama = [1.0]\n", "[axes].gama: not a variant parameter"),
    ("[axes]\ngamma = {start = 1, stop = 0, step = 1}\n", "[axes].gamma: need step > 0"),
    ("cases = ['bent']\n[axes]\ngamma = [1.0]\n", "[[cases]] #1.case: 'bent'"),
    ("[fixed]\nmu_f = 0.3\n[axes]\ngamma = [1.0]\n", "[fixed].mu_f"),
    ("grid = 'zip'\n[axes]\ngamma = [1.0, 2.0]\nkappa = [1]\n", "same number of values"),
    ("[axes]\ngamma = = 1.0\n", "line 2"),
    ("[axes]\ngamma = [1.0]\n\n[fixed]\nmu_f = 0.3\n", "line 5: [fixed].mu_f"),
    ("colour = 'red'\n[axes]\ngamma = [1.0]\n", "colour: unknown key"),
    ("rotor = 'nowhere.toml'\n[axes]\ngamma = [1.0]\n", "rotor: 'nowhere.toml'"),
]


@pytest.mark.parametrize("text,words", BAD, ids=[b[1][:25] for b in BAD])
def test_bad_sweep_files_name_the_key(tmp_path, text, words):
    with pytest.raises(SweepError) as exc:
        load_sweep(str(_sweep(tmp_path, text)))
    assert words in str(exc.value) and "s.toml" in str(exc.value)


def test_unknown_sweep_name():
    with pytest.raises(SweepError, match="built-in: atlas_gamma_delta"):
        load_sweep("paper_sped")


def test_a_sweep_of_billions_of_variants_is_planned_and_refused_without_its_table(tmp_path):
    """4e9 variants (the issue's gamma step of 1e-4 times a kappa step of 1e-3): the run
    command counts them, plans them from a sample and refuses the disk they need, without
    building their table: the refusing process stays under 1 GB (its table would take
    hundreds of GB). Its time is a benchmark's, not a test's."""
    import os
    import subprocess
    import sys

    p = tmp_path / "huge.toml"
    p.write_text('name = "huge"\ncases = ["coupled"]\n[axes]\n'
                 "gamma = { start = 0.1, stop = 50.0, step = 1e-4 }\n"
                 "kappa = { start = 1.0, stop = 9.0, step = 1e-3 }\n")
    err = tmp_path / "stderr.txt"
    with open(err, "w") as fh:
        proc = subprocess.Popen([sys.executable, "-m", "ensemble.cli", "run", str(p), "--out",
                                 str(tmp_path / "out")], stdout=subprocess.DEVNULL, stderr=fh)
        # wait4: the peak memory of this child alone (RUSAGE_CHILDREN would report the
        # largest of every child this test process ever had)
        _, status, usage = os.wait4(proc.pid, 0)
        proc.returncode = os.waitstatus_to_exitcode(status)
    stderr = err.read_text()
    assert proc.returncode == 2, stderr
    assert "3,992,507,001 variants in 15,595,731 chunks" in stderr, stderr
    assert "scaled from 2,000 rows" in stderr, stderr  # plan.PLAN_SCALED
    assert "the tables need about" in stderr and "TB" in stderr
    assert not (tmp_path / "out").exists()
    assert usage.ru_maxrss < 1_000_000, usage.ru_maxrss  # kB


def test_a_case_given_by_its_fault_set(tmp_path):
    """[[cases]] may name a case's faults (``faults = ["rub", "pedestal"]``): its rows carry
    the source's name of that set; a name that is no fault is refused at load."""
    s = load_sweep(str(_sweep(tmp_path, """
[[cases]]
faults = ["rub", "pedestal"]
kappa = 2.0
[[cases]]
faults = []
[axes]
gamma = [1.0, 2.0]
""")))
    assert s.variants["case"].tolist() == ["coupled", "coupled", "healthy", "healthy"]
    assert s.variants["kappa"].iloc[:2].tolist() == [2.0, 2.0]
    with pytest.raises(SweepError, match=r"\[\[cases\]\] #1.faults: 'bent' is not a fault"):
        load_sweep(str(_sweep(tmp_path, "[[cases]]\nfaults = ['bent']\n[axes]\ngamma = [1.0]\n")))
