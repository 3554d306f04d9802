"""Sobol designs grown in waves (ensemble.study.sequential): the Ishigami function, whose
indices are known in closed form, and the trust flags of ensemble.analysis.sensitivity."""

import numpy as np
import pandas as pd
import pytest

from ensemble.analysis.design import DesignError, parse_design
from ensemble.analysis.sensitivity import indices, ranking, trust
from ensemble.study.sequential import grow, target_status

NAMES = ["x1", "x2", "x3"]
# Ishigami and Homma (1990), a = 7, b = 0.1 (SALib.test_functions.Ishigami)
A, B = 7.0, 0.1
V = A**2 / 8 + B * np.pi**4 / 5 + B**2 * np.pi**8 / 18 + 0.5
V1 = 0.5 * (1 + B * np.pi**4 / 5) ** 2
V2 = A**2 / 8
V13 = B**2 * np.pi**8 * (1 / 18 - 1 / 50)
S1 = np.array([V1, V2, 0.0]) / V
ST = np.array([V1 + V13, V2, V13]) / V


def ishigami(x):
    return np.sin(x[:, 0]) + A * np.sin(x[:, 1]) ** 2 + B * x[:, 2] ** 4 * np.sin(x[:, 0])


def _design(target=0.01, n=64, max_n=4096):
    return parse_design({"method": "sobol", "n": n, "seed": 2026, "target_halfwidth": target,
                         "max_n": max_n,
                         "ranges": {k: {"low": -np.pi, "high": np.pi} for k in NAMES}},
                        set(NAMES))


def _grow(design):
    rows = design.sample()
    asked = []

    def evaluate(wave, n_rows):
        asked.append(n_rows)
        return rows.iloc[:n_rows]

    def table_of(v, at):
        x = v[NAMES].to_numpy(float)
        t = indices(at, x, ishigami(x))
        t.insert(0, "output", "ishigami")
        return trust(t, design.target_halfwidth)

    return grow(design, evaluate, table_of) + (asked,)


def test_ishigami_intervals_shrink_as_one_over_root_n_and_hold_the_analytic_values():
    design = _design()
    table, conv, log, asked = _grow(design)
    ns = sorted(conv.n_base.unique())
    assert ns == [64, 128, 256, 512, 1024, 2048, 4096]  # a target this tight: up to max_n
    assert asked == [n * 5 for n in ns]  # every wave reuses the rows before it
    widths = conv.groupby("n_base")[["S1_conf", "ST_conf"]].mean().mean(axis=1)
    slope = np.polyfit(np.log(ns), np.log(widths.loc[ns].to_numpy()), 1)[0]
    print("mean half-width by N:", widths.round(4).to_dict(), "slope", round(slope, 3))
    assert -0.62 < slope < -0.38  # 1/sqrt(N)
    for n, t in conv.groupby("n_base"):
        t = t.set_index("parameter").loc[NAMES]
        assert (np.abs(t.S1.to_numpy() - S1) <= t.S1_conf.to_numpy()).all(), (n, t.S1)
        assert (np.abs(t.ST.to_numpy() - ST) <= t.ST_conf.to_numpy()).all(), (n, t.ST)
    assert not log[-1]["met"]


def test_growth_stops_at_the_first_wave_that_meets_the_target():
    design = _design(target=0.1)
    table, conv, log, _ = _grow(design)
    status = target_status(table, design)
    assert log[-1]["met"] and status.met.all()
    n = log[-1]["n_base"]
    assert n < 4096 and not log[-2]["met"]
    lead = table.set_index("parameter").loc[["x1", "x2", "x3"]]  # all lead Ishigami
    assert (lead[["S1_conf", "ST_conf"]].to_numpy() <= 0.1).all()
    assert table.trusted.all()
    assert list(ranking(table, "ishigami").index) == ["x1", "x2", "x3"]  # ST 0.56, 0.44, 0.24


def test_an_index_wider_than_the_target_or_outside_0_1_is_not_trusted():
    t = pd.DataFrame({"output": "y", "parameter": ["a", "b", "c", "d"],
                      "S1": [0.5, 0.5, -0.3, 1.2], "S1_conf": [0.05, 0.2, 0.1, 0.1],
                      "ST": [0.6, 0.6, 0.1, 1.0], "ST_conf": [0.05, 0.05, 0.05, 0.05],
                      "pawn": np.nan, "pawn_conf": np.nan, "mu_star": np.nan})
    out = trust(t, 0.1)
    assert out.trusted.tolist() == [True, False, False, False]
    assert "S1 +-0.20 wider than 0.1" in out.trust_note[1]
    assert "S1 = -0.30 outside [0, 1] beyond its interval" in out.trust_note[2]
    assert "S1 = 1.20 outside" in out.trust_note[3]
    assert list(ranking(out, "y").index) == ["d", "a", "b", "c"]  # by ST: all trusted
    only = out.assign(ST_trusted=[True, False, True, False])
    assert list(ranking(only, "y").index) == ["a", "c"]


def test_pawn_ranks_a_binary_output_that_sobol_serves_poorly():
    design = _design(n=256, max_n=256, target=0.1)
    rows = design.sample()
    x = rows[NAMES].to_numpy(float)
    y = (x[:, 0] > 1.0).astype(float)  # a 0/1 output of x1 alone
    t = indices(design, x, y, moment_free=True)
    assert (t.estimator == "sobol+pawn").all()
    p = t.set_index("parameter")
    assert p.pawn["x1"] > 3 * max(p.pawn["x2"], p.pawn["x3"])
    assert (p.pawn_conf > 0).all() and (p.pawn_conf < 0.1).all()


def test_growing_design_keys_are_checked():
    base = {"method": "sobol", "n": 32, "seed": 1, "ranges": {"x1": {"low": 0, "high": 1}}}
    for extra, message in [
        ({"target_halfwidth": 1.5}, "target_halfwidth: 1.5; allowed numbers in (0, 1)"),
        ({"target_halfwidth": 0.1, "max_n": 48}, "max_n: 48; a power of 2"),
        ({"target_halfwidth": 0.1, "max_n": 16}, "max_n: 16; allowed integers >= 32"),
        ({"max_n": 64}, "max_n: only with target_halfwidth"),
    ]:
        with pytest.raises(DesignError) as exc:
            parse_design({**base, **extra}, {"x1"})
        assert message in str(exc.value), (extra, str(exc.value))
    with pytest.raises(DesignError, match="a Sobol design grows"):
        parse_design({**base, "method": "lhs", "target_halfwidth": 0.1}, {"x1"})
