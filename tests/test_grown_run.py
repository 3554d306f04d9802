"""A growing Sobol design run on the rotor (ensemble.study.grown): its waves are chunks like
any others (resumable after SIGKILL, each row run once), the convergence table holds every
wave, and the run's design is the one it reached."""

import pandas as pd
from killed import kill_run_when

from ensemble.cli import main
from ensemble.study.export import read_parquet
from ensemble.study.sequential import CONVERGENCE_FILE
from ensemble.study.store import load_run

# Two parameters, N = 4 -> 8 -> 16 (16, 32, 64 rows); a target too tight to meet here.
GROWN = """
name = "tiny_grown"
cases = ["coupled"]
record = false
chunk_size = 4
[fixed]
gamma = 5.5
[design]
method = "sobol"
n = 4
seed = 7
target_halfwidth = 0.01
max_n = 16
outputs = ["pp_y23_um", "contact_fraction"]
[design.ranges]
gap = { low = 40e-6, high = 120e-6 }
mu = { low = 0.1, high = 0.4 }
[settings]
transient_revs = 5
record_revs = 8
"""


def test_a_growing_design_killed_in_a_wave_resumes_there(tmp_path, capsys, taichi_cpu):
    path, out = tmp_path / "grown.toml", tmp_path / "run"
    path.write_text(GROWN)
    # wave 0 is 16 rows in chunks 0 ... 3, wave 1 the next 16 in chunks 4 ... 7
    written = kill_run_when(path, out, "c00004-*.done.json")
    capsys.readouterr()
    assert main(["run", str(path), "--out", str(out), "--workers", "1", "--quiet",
                 "--no-report"]) == 0
    printed = capsys.readouterr().out
    assert f"({16 - written} run now, {written} already done)" in printed, printed
    assert "N = 16 (64 design rows a copy)" in printed
    t = load_run(out)
    assert sorted(t.variants.design_row) == list(range(64))
    assert t.meta["design"]["n"] == 16 and len(t.meta["sequential"]) == 3
    conv, _ = read_parquet(out / CONVERGENCE_FILE)
    assert sorted(conv.n_base.unique()) == [4, 8, 16]
    sens, _ = read_parquet(out / "sensitivity.parquet")
    assert {"trusted", "trust_note", "pawn"} <= set(sens)
    assert not sens[sens.output == "pp_y23_um"].trusted.any()  # +-0.01 is not reached
    pd.testing.assert_frame_equal(
        conv[conv.n_base == 16].drop(columns=["n_base", "wave"]).reset_index(drop=True),
        sens.reset_index(drop=True), check_dtype=False)
