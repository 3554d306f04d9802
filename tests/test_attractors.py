"""Coexisting attractors: continuation (run-up / run-down) and multi-start cells, checked on the
hardening Duffing oscillator against harmonic balance, then on the rotor."""

import numpy as np
import pandas as pd
import pytest

from ensemble.analysis.attractors import Start, cell_scale, group
from ensemble.study.continuation import find_jumps, march, sweep_order
from ensemble.testing import duffing_folds, forced_duffing

OMEGAS = np.round(np.arange(1.0, 1.5001, 0.01), 10)
FORCES = np.array([0.2, 0.02])  # two chains: bent resonance with a band; nearly linear
PERIODS, RECORD = 70, 16


def _p1(samples: np.ndarray) -> str:
    """P1 when the once-a-period points repeat to 1e-6 of the orbit."""
    spread = np.ptp(samples, axis=0).max()
    return "P1" if spread < 1e-6 * max(np.abs(samples).max(), 1e-12) else "not P1"


def _continuation() -> pd.DataFrame:
    rows = []

    def integrate(direction, k, state):
        x, v = state if state is not None else (np.zeros(2), np.zeros(2))
        for _ in range(4):  # settle like the engine: go on while the record is not steady
            r = forced_duffing(np.full(2, OMEGAS[k]), x, v, periods=PERIODS, record=RECORD,
                               force=FORCES)
            x, v = r["x"], r["v"]
            if all(_p1(s) == "P1" for s in r["samples"]):
                break
        for c in range(2):
            rows.append({"case": f"F={FORCES[c]}", "direction": direction,
                         "omega": OMEGAS[k], "pp": r["pp"][c],
                         "motion": _p1(r["samples"][c])})
        return r["x"], r["v"]

    march(len(OMEGAS), integrate)
    return pd.DataFrame(rows)


def test_sweep_order_goes_up_then_down_from_the_top():
    assert sweep_order(3) == [("up", 0), ("up", 1), ("up", 2), ("down", 2), ("down", 1),
                              ("down", 0)]


def test_duffing_run_up_and_run_down_jump_where_harmonic_balance_folds():
    # Harmonic balance (one term) of x'' + 0.1 x' + x + 0.5 x^3 = 0.2 cos(omega t): the
    # resonance bends right, run-up falls off it at the peak (omega = 1.3487) and run-down
    # jumps onto it at the lower fold (1.2007). Tolerance 0.02 in omega: the sweep step
    # (0.01) plus the one-term truncation (the upper branch's amplitude differs from
    # harmonic balance by ~1 %, see the multi-start test).
    folds = duffing_folds()
    t = _continuation()
    assert (t.motion == "P1").all()
    jumps = find_jumps(t, "omega", ["case"], "pp")
    strong = jumps[jumps.case == "F=0.2"].set_index("direction")
    assert sorted(strong.index) == ["down", "up"], jumps
    up, down = strong.loc["up"], strong.loc["down"]
    assert up.from_pp > 3 * up.to_pp and down.to_pp > 2 * down.from_pp  # off / onto the peak
    assert up.from_omega - 0.02 <= folds["jump_down"] <= up.to_omega + 0.02, up
    assert down.to_omega - 0.02 <= folds["jump_up"] <= down.from_omega + 0.02, down
    # Inside the band the branches differ (hysteresis), outside they agree; the weakly
    # forced chain has neither jump nor band.
    strong_t = t[t.case == "F=0.2"].pivot(index="omega", columns="direction", values="pp")
    inside = (strong_t.index > folds["jump_up"] + 0.02) & (strong_t.index < folds["jump_down"]
                                                          - 0.02)
    for w in strong_t.index[inside]:  # up on the resonant branch, down on the low one
        hb = folds["amplitude"](w)
        np.testing.assert_allclose(strong_t.up[w] / 2, hb[-1], rtol=0.03)
        np.testing.assert_allclose(strong_t.down[w] / 2, hb[0], rtol=0.03)
    np.testing.assert_allclose(strong_t.up[~inside & (strong_t.index < 1.15)],
                               strong_t.down[~inside & (strong_t.index < 1.15)], rtol=1e-4)
    assert not (jumps.case == "F=0.02").any(), jumps


def _starts_at(omega: float, n: int, seed: int = 7):
    rng = np.random.default_rng(seed)
    x0, v0 = rng.uniform(-2, 2, n), rng.uniform(-2, 2, n)
    x0[0] = v0[0] = 0.0  # start 0: at rest
    for _ in range(4):  # settle like the engine
        r = forced_duffing(np.full(n, omega), x0, v0, periods=80, record=RECORD)
        x0, v0 = r["x"], r["v"]
        if all(_p1(s) == "P1" for s in r["samples"]):
            break
    starts = [Start(i, _p1(r["samples"][i]), 1, r["samples"][i]) for i in range(n)]
    scale = cell_scale(r["pp"][:, None], omega)
    return group(starts, scale), r["pp"]


@pytest.mark.parametrize("omega, expected", [(1.0, 1), (1.27, 2), (1.5, 1)])
def test_multi_start_finds_both_branches_inside_the_band_and_one_outside(omega, expected):
    folds = duffing_folds()
    ids, pp = _starts_at(omega, 16)
    assert ids.max() + 1 == expected
    amps = sorted({round(float(np.mean(pp[ids == a]) / 2), 6) for a in range(expected)})
    hb = folds["amplitude"](omega)
    stable = [hb[0], hb[-1]] if expected == 2 else [hb[0]]  # the middle root is unstable
    np.testing.assert_allclose(amps, stable, rtol=0.02)
    for a in range(expected):  # each attractor's members agree among themselves
        assert np.ptp(pp[ids == a]) < 1e-4 * pp[ids == a].max()


def test_a_cell_with_one_attractor_reports_one_for_every_start_count():
    for n in (1, 2, 4, 8, 16):
        assert _starts_at(1.5, n)[0].max() == 0


# --- The rotor: multi-start cells and continuation through the engine ------------------------

# The built-in reconstruction, whose coexisting orbits these tests were made for.
ROTOR_SWEEP = """
name = "rotor_attractors"
rotor = "reconstruction"
cases = ["rub"]
record = false
{extra}
[fixed]
gap = 80e-6
[axes]
gamma = [{gammas}]
[settings]
transient_revs = 60
record_revs = 128
settle_factor = 1.0
"""


def _rotor_sweep(tmp_path, extra, gammas="3.0", name="s.toml"):
    from ensemble.study.sweep import load_sweep

    p = tmp_path / name
    p.write_text(ROTOR_SWEEP.format(extra=extra, gammas=gammas))
    return load_sweep(str(p))


def test_random_starts_are_reproducible_from_the_seed_whatever_the_count(tmp_path, taichi_cpu):
    from ensemble.study.runner import run_sweep
    from ensemble.study.store import load_run

    start_cols = ["start_y23_m", "start_vy23_m_s", "start_y_p_m", "start_vy26_m_s"]
    three, _ = run_sweep(_rotor_sweep(tmp_path, "starts = 3\nstart_seed = 5"),
                         tmp_path / "a", progress=False)
    two, _ = run_sweep(_rotor_sweep(tmp_path, "starts = 2\nstart_seed = 5", name="b.toml"),
                       tmp_path / "b", progress=False)
    v3, v2 = three.variants.set_index("start"), two.variants.set_index("start")
    np.testing.assert_array_equal(v3.loc[[0, 1], start_cols], v2.loc[[0, 1], start_cols])
    assert (v3.loc[0, start_cols] == 0).all() and (v3.loc[[1, 2], "start_y23_m"] != 0).all()
    other = _rotor_sweep(tmp_path, "starts = 2\nstart_seed = 6", name="c.toml")
    t_other, _ = run_sweep(other, tmp_path / "c", progress=False)
    assert (t_other.variants.set_index("start").loc[1, "start_y23_m"]
            != v2.loc[1, "start_y23_m"])
    # The single rub at gamma = 3, 80 um: one P1 orbit whatever the start.
    for out in ("a", "b", "c"):
        att = pd.read_parquet(tmp_path / out / "attractors.parquet")
        assert len(att) == 1 and att.n_attractors.iloc[0] == 1 and att.motion.iloc[0] == "P1"
        assert att.basin_share.iloc[0] == 1.0
    assert len(load_run(tmp_path / "a").variants) == 3


def test_rotor_continuation_hands_each_point_its_predecessor_state_and_resumes(tmp_path,
                                                                              taichi_cpu):
    from ensemble.engine.starts import States
    from ensemble.study.continuation import run_continuation

    sweep = _rotor_sweep(tmp_path, 'continue = "gamma"', gammas="2.5, 3.0")
    out = tmp_path / "run"
    tables, summary = run_continuation(sweep, out, progress=False)
    v = tables.variants.sort_values("step")
    assert list(v.direction) == ["up", "up", "down", "down"]
    assert list(v.gamma) == [2.5, 3.0, 3.0, 2.5] and list(v.cell) == [0, 1, 1, 0]
    assert summary["chunks_run"] == 4
    # Point k + 1 starts where point k ended: its start columns are the saved final state.
    for k in range(3):
        state = States.load(next((out / "chunks").glob(f"c{k:05d}-*.state.npz")))
        nxt = v.iloc[k + 1]
        np.testing.assert_array_equal([nxt.start_y23_m, nxt.start_vy23_m_s],
                                      [state.u[0, 0], state.v[0, 0]])
    assert (v.iloc[0][["start_y23_m", "start_vy23_m_s"]] == 0).all()  # from rest
    assert (out / "jumps.parquet").exists()
    # A run stopped after its second point resumes there, with the same results.
    for f in (out / "chunks").glob("c0000[23]-*"):
        f.unlink()
    again, summary = run_continuation(sweep, out, progress=False)
    assert summary["chunks_run"] == 2
    pd.testing.assert_frame_equal(again.variants, tables.variants)
    from ensemble.report import write_report

    html = write_report(out, again).read_text()
    for name in ("hysteresis_gamma.png", "bifurcation_updown_y23_gamma.png"):
        assert f"figures/{name}" in html and (out / "figures" / name).exists()


def test_multi_start_and_continuation_settings_are_checked(tmp_path):
    from ensemble.study.sweep import SweepError

    for extra, message in (("starts = 0", "starts: 0; allowed integers >= 1"),
                           ("start_box = -1.0", "start_box: -1.0; allowed numbers > 0"),
                           ('continue = "kappa"', "continue: 'kappa'; allowed an [axes] key"),
                           ('continue = "gamma"\nstarts = 2', "allowed 1 with 'continue'")):
        with pytest.raises(SweepError, match=message.replace("[", r"\[").replace("(", r"\(")):
            _rotor_sweep(tmp_path, extra, gammas="2.5, 3.0")


def test_the_single_rub_holds_a_free_orbit_beside_a_rubbing_one(tmp_path, taichi_cpu):
    """Coexistence established independently: at gamma = 3.3 the linear unbalance response
    of the full FE model reaches 47.7 um at the rub node, inside the 80 um gap, so that
    orbit never touches the stop and is a solution of the rubbing rotor too; from rest the
    transient overshoots into the stop and the rotor settles on a rubbing P3 orbit instead.
    Eight starts (seed 1, box 3) find both: the free orbit equals the frequency-domain
    response (pp within 0.5 %: the reduced basis and the record's sampling), the other
    touches the stop every third revolution."""
    from ensemble.model.assembly import RotorModel
    from ensemble.model.harmonic import unbalance_response
    from ensemble.model.rotor_file import load_rotor
    from ensemble.study.runner import run_sweep
    from ensemble.study.sweep import load_sweep

    model = RotorModel(load_rotor("reconstruction"))
    U = unbalance_response(model.matrices(), model.unbalance, [3.3 * model.omega_n1])[0]
    free = abs(U[model.dof(23, "y")])
    assert free < 80e-6
    p = tmp_path / "coexist.toml"
    p.write_text(ROTOR_SWEEP.format(extra="starts = 8\nstart_seed = 1\nstart_box = 3.0",
                                    gammas="3.3").replace("transient_revs = 60\n", "")
                 .replace("settle_factor = 1.0\n", ""))
    tables, _ = run_sweep(load_sweep(str(p)), tmp_path / "run", progress=False)
    att = pd.read_parquet(tmp_path / "run" / "attractors.parquet")
    assert att.n_attractors.iloc[0] == 2 and att.settled.all()
    v = tables.variants.set_index("start")
    members = {r.motion: [int(s) for s in r.starts.split()] for r in att.itertuples()}
    assert set(members) == {"P1", "P3"} and 0 in members["P3"]
    assert (v.loc[members["P1"], "contact_fraction"] == 0).all()
    assert (v.loc[members["P3"], "contact_fraction"] > 0.05).all()
    np.testing.assert_allclose(v.loc[members["P1"], "pp_y23_m"], 2 * free, rtol=0.005)
    from ensemble.report import write_report

    html = write_report(tmp_path / "run", tables).read_text()
    assert "figures/basins_cell0.png" in html and (tmp_path / "run/figures/basins_cell0.png"
                                                   ).stat().st_size > 20_000
