"""A refined sweep run on the rotor: its waves are chunks like any others (hashed, resumable
after SIGKILL, not run twice), its rows carry their level and cell bounds, its computed
nodes equal the uniform finest run's bit for bit, and its report draws the finest-level map."""

import numpy as np
import pandas as pd
from killed import kill_run_when

from ensemble.cli import main
from ensemble.study.export import read_parquet
from ensemble.study.refine import ATLAS_FILE
from ensemble.study.runner import run_sweep
from ensemble.study.store import load_run
from ensemble.study.sweep import finest_sweep, load_sweep

# 3 x 3 coarse nodes, one level: 25 finest nodes, of which 18 are computed (P2 on one side,
# P1, P3, QP... on the other).
REFINED = """
name = "tiny_refined"
cases = ["coupled"]
record = false
chunk_size = 2
[fixed]
gap = 80e-6
[axes]
gamma = {{ start = 2.5, stop = 3.5, step = 0.5 }}
kappa = {{ start = 0.0, stop = 8.0, step = 4.0 }}
[refine]
levels = 1
also = ["rub_contact"]
[report]
regime = {{ x = "gamma", y = "kappa" }}
"""


def _sweep(tmp_path):
    p = tmp_path / "tiny_refined.toml"
    p.write_text(REFINED.format())
    return p


def _run(sweep, out) -> int:
    return main(["run", str(sweep), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-report"])


def test_a_refined_run_equals_the_uniform_finest_run_where_it_computed(tmp_path, capsys,
                                                                       taichi_cpu):
    path = _sweep(tmp_path)
    sweep = load_sweep(str(path))
    refined, _ = run_sweep(sweep, tmp_path / "refined", progress=False, workers=1)
    uniform, _ = run_sweep(finest_sweep(sweep), tmp_path / "uniform", progress=False,
                           workers=1)
    v = refined.variants
    assert {"level", "wave", "gamma_lo", "gamma_hi", "kappa_lo", "kappa_hi"} <= set(v)
    assert len(v) < len(uniform.variants) == 25
    coarse = v[v.level == 0]
    assert len(coarse) == 9 and (coarse.wave == 0).all()
    assert np.allclose(coarse.gamma_hi - coarse.gamma_lo, 0.5)
    fine = v[v.level == 1]
    assert np.allclose(fine.gamma_hi - fine.gamma_lo, 0.25)
    # a variant's result does not depend on its batch: the nodes both computed agree
    u = uniform.variants.set_index("variant_id").loc[v.variant_id]
    assert (u.motion.to_numpy() == v.motion.to_numpy()).all()
    assert (u.pp_y23_m.to_numpy() == v.pp_y23_m.to_numpy()).all()
    assert (u.gamma.to_numpy() == v.gamma.to_numpy()).all()
    # the finest-level map: every node once, computed ones as computed
    atlas, meta = read_parquet(tmp_path / "refined" / ATLAS_FILE)
    assert len(atlas) == 25 and not atlas.duplicated(["gamma", "kappa"]).any()
    assert atlas.computed.sum() == len(v)
    assert meta["refine"]["levels"] == 1 and meta["refine"]["waves"][0]["variants"] == 9
    # the report draws the filled map
    assert main(["report", str(tmp_path / "refined")]) == 0
    assert (tmp_path / "refined" / "figures" / "regime_coupled_gamma_kappa.png").exists()
    page = (tmp_path / "refined" / "atlas.html").read_text()
    assert "filled from variant" in page  # the hover names a filled cell's source


def test_a_refinement_killed_in_a_wave_resumes_there_and_runs_nothing_twice(tmp_path,
                                                                            capsys,
                                                                            taichi_cpu):
    path, out = _sweep(tmp_path), tmp_path / "run"
    # wave 0 is 9 nodes in 5 chunks (0 ... 4): killed once the first of wave 1 is written
    kill_run_when(path, out, "c00005-*.done.json")
    chunks = out / "chunks"
    written = {p.name for p in chunks.glob("*.done.json")}
    assert 6 <= len(written)
    capsys.readouterr()
    assert _run(path, out) == 0
    printed = capsys.readouterr().out
    total = len(list(chunks.glob("*.done.json")))
    assert total > len(written)
    assert f"({total - len(written)} run now, {len(written)} already done)" in printed, printed
    after = load_run(out).variants.sort_values("variant_id").reset_index(drop=True)
    assert not after.duplicated("variant_id").any()
    whole = tmp_path / "whole"
    assert _run(path, whole) == 0
    again = load_run(whole).variants.sort_values("variant_id").reset_index(drop=True)
    cols = ["variant_id", "motion", "pp_y23_m", "level", "wave", "gamma_lo", "kappa_hi"]
    pd.testing.assert_frame_equal(after[cols], again[cols])
    capsys.readouterr()
    assert main(["check", str(out)]) == 0
    assert f"{total} of {total} chunks whole" in capsys.readouterr().out
