"""The plan said before a sweep starts, and a run that cannot fit refused before it writes."""

from collections import namedtuple

import pytest

from ensemble.study import plan as plan_mod
from ensemble.study.runner import run_sweep
from ensemble.study.sweep import load_sweep

SWEEP = """
name = "planned"
cases = ["rub", "coupled"]
record = true
chunk_size = 3
[axes]
gamma = [1.0, 2.0, 3.0]
[settings]
record_revs = 128
twin = true
"""


def _sweep(tmp_path):
    p = tmp_path / "planned.toml"
    p.write_text(SWEEP)
    return load_sweep(str(p))


# A Sobol design with twins at two speeds: 32 x (6 + 2) rows at each.
TWINNED = """name = "sensitivity_coupled"
title = "Sensitivity of the coupled fault: Sobol indices at gamma = 1 and 3"
rotor = "default"
cases = ["coupled"]
record = false
chunk_size = 128

[axes]
gamma = [1.0, 3.0]

[design]
method = "sobol"
n = 32
seed = 2026

[design.ranges]
gap = { low = 40e-6, high = 120e-6 }                    # m, rub clearance g_0
mu = { low = 0.1, high = 0.4 }                          # Coulomb friction coefficient
eps_N = { low = 2e7, high = 3.2e8, scale = "log" }      # N/m, contact stiffness
kappa = { low = 2.0, high = 6.0 }                       # k_b1 = 2 x 10^kappa N/m, c_b1 tied
delta_1 = { low = 0.05e-3, high = 1.0e-3, scale = "log" }  # m, loosened-bolt clearance
unbalance_scale = { low = 0.5, high = 2.0, scale = "log" }  # x the rotor file's unbalance

[settings]
record_revs = 128
twin = true        # the largest Lyapunov exponent from a perturbed twin

[report]
swept = "gamma"
"""


def test_the_plan_counts_every_copy_and_every_table(tmp_path):
    from ensemble.engine.batch import planned_transient, steps_and_dt
    from ensemble.engine.driver import Ensemble

    p = tmp_path / "twinned.toml"
    p.write_text(TWINNED)
    sw = load_sweep(str(p))
    ens = Ensemble(settings=sw.settings)
    table = ens.prepare(sw.variants)
    p = plan_mod.plan(ens, table, sw.chunk_size, 4, "/tmp")
    omega = table.gamma.to_numpy() * ens.model.omega_n1
    steps = steps_and_dt(table, ens.linear, omega, sw.settings)[0]
    tr = planned_transient(table, ens.linear, omega / 6.283185307179586, ens.decay_rate,
                           sw.settings)
    assert p.variant_steps == pytest.approx(2 * (steps * (tr + 128)).sum())  # with twins
    assert (p.variants, p.chunks, p.pending_chunks) == (512, 4, 4)
    text = p.describe()
    assert "512 variants in 4 chunks (4 to run)" in text and "variant-steps" in text


def test_a_run_that_cannot_fit_the_disk_is_refused_before_it_writes(tmp_path, monkeypatch):
    usage = namedtuple("usage", "total used free")
    monkeypatch.setattr(plan_mod.shutil, "disk_usage", lambda p: usage(10**6, 10**6, 1000))
    out = tmp_path / "run"
    with pytest.raises(plan_mod.PlanError, match=r"the tables need about .* but .* has 1 kB"):
        run_sweep(_sweep(tmp_path), out, progress=False)
    assert not out.exists()
    monkeypatch.setattr(plan_mod, "available_memory", lambda: 1000.0)
    monkeypatch.setattr(plan_mod.shutil, "disk_usage", lambda p: usage(10**12, 0, 10**12))
    with pytest.raises(plan_mod.PlanError, match=r"of memory needed, 1 kB available"):
        run_sweep(_sweep(tmp_path), out, progress=False)
    assert not out.exists()
