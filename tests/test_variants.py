"""Variant tables: defaults from the rotor file, the source's kappa rule, clear errors."""

import math

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.variants import VariantError, prepare
from ensemble.faults.pedestal import c_b1_of_kappa
from ensemble.model.assembly import RotorModel
from ensemble.model.rotor_file import load_rotor


@pytest.fixture(scope="module")
def model():
    return RotorModel()


def test_defaults_and_kappa_rule(model):
    t = prepare(pd.DataFrame({"gamma": [1.0, 2.0], "case": ["rub", "coupled"],
                              "kappa": [4, 0]}), model)
    assert t.gap.tolist() == [80e-6, 80e-6] and t.mu.tolist() == [0.3, 0.3]
    # eps_T: the rotor file's (the default rotor's calibrated 33.3 MN/m), else eps_N.
    assert t.eps_N.tolist() == [8e7, 8e7] and t.eps_T.tolist() == [model.spec.rub.eps_T] * 2
    assert model.spec.rub.eps_T == pytest.approx(33.28e6, rel=1e-3)
    bare = prepare(pd.DataFrame({"gamma": [1.0]}), RotorModel(load_rotor("reconstruction")))
    assert bare.eps_T.tolist() == bare.eps_N.tolist() == [8e7]  # no eps_T in that file
    assert t.k_b1.tolist() == [2e4, 2.0] and t.c_b1.tolist() == [125.0, 2000 / 256]
    assert t.k_b2.tolist() == [2e8 - 2e4, 2e8 - 2.0] and t.delta_1.tolist() == [math.inf] * 2
    assert t.rub.tolist() == [True, True] and t.looseness.tolist() == [False, True]
    assert t.speed_rpm.tolist() == [1680.0, 3360.0]
    # docs/model.md s. 4: c_b1 halves per step of kappa.
    np.testing.assert_allclose(c_b1_of_kappa(np.arange(9)),
                               [7.8125, 15.625, 31.25, 62.5, 125, 250, 500, 1000, 2000])


def test_speed_rpm_instead_of_gamma(model):
    t = prepare(pd.DataFrame({"speed_rpm": [3360.0]}), model)
    assert t.gamma[0] == pytest.approx(2.0) and t.case[0] == "healthy"


BAD = [
    ({"gamma": [1.0, -1.0]}, "row 1 (variant_id 1), column 'gamma'", "(0, 50]"),
    ({"gamma": [1.0], "gap": [-1e-5]}, "column 'gap'", "(0, 0.01] m"),
    ({"gamma": [1.0], "mu": [-0.1]}, "column 'mu'", "[0, 10]"),
    ({"gamma": [1.0], "k_b1": [0.0]}, "column 'k_b1'", "out of range"),
    ({"gamma": [1.0], "case": ["bent"]}, "column 'case'", "allowed rub, looseness"),
    ({"gamma": [1.0], "mu_f": [0.3]}, "column 'mu_f' is not a parameter", "allowed:"),
    ({"gamma": [1.0], "kappa": [4], "k_b1": [3e4]}, "give 'kappa' or 'k_b1'", ""),
    ({"gamma": [1.0], "case": ["rub"], "rub": [False]}, "contradicts case 'rub'", ""),
    ({"variant_id": [3, 3], "gamma": [1.0, 2.0]}, "ids must be unique", ""),
    ({"case": ["rub"]}, "'gamma'", "'speed_rpm'"),
    ({"gamma": [1.0], "pedestal_law": ["approx"]}, "pedestal_law", "exact, simplified"),
]


@pytest.mark.parametrize("cols,where,allowed", BAD, ids=[b[1][:30] for b in BAD])
def test_bad_variants(model, cols, where, allowed):
    with pytest.raises(VariantError) as exc:
        prepare(pd.DataFrame(cols), model)
    assert where in str(exc.value) and allowed in str(exc.value)


def test_errors_come_before_any_kernel(model, monkeypatch):
    import ensemble.engine.batch as batch
    from ensemble.engine.driver import Ensemble

    def boom(*a, **k):  # pragma: no cover - must not be reached
        raise AssertionError("a kernel input was built for a bad table")

    monkeypatch.setattr(batch, "build_batch", boom)
    with pytest.raises(VariantError, match="column 'gap'"):
        Ensemble(model, backend="numpy").run(pd.DataFrame({"gamma": [1.0], "gap": [0.0]}))


def test_eps_T_gaps_take_the_rotor_default(model):
    import dataclasses

    from ensemble.model.assembly import RotorModel

    spec = model.spec
    m = RotorModel(dataclasses.replace(spec, rub=dataclasses.replace(spec.rub, eps_T=1e6)))
    t = prepare(pd.DataFrame({"gamma": [1.0, 1.0], "eps_T": [2e6, None]}), m)
    assert t.eps_T.tolist() == [2e6, 1e6]


def test_a_loose_pedestal_that_never_settles_is_refused(model):
    """kappa = -4 (k_b1 = 2e-4 N/m) without bolt damping: the pedestal creeps back at
    k_b1 over the Rayleigh damping of the rotor's mass, ~1e-5 1/s, so 18 e-folds would take
    years; refused before any step, with the row and the numbers named."""
    from ensemble.engine.driver import Ensemble

    with pytest.raises(VariantError, match=r"row 1 \(variant_id 1\).*slowest mode decays at"):
        Ensemble(model, backend="numpy").run(pd.DataFrame(
            {"gamma": [1.0, 1.0], "case": "looseness", "kappa": [4, -4], "c_b1": [125, 0]}))


def test_a_prepared_table_prepares_to_itself(model):
    t = prepare(pd.DataFrame({"gamma": [1.0, 3.0], "case": ["coupled", "rub"],
                              "kappa": [2.5, 4]}), model)
    pd.testing.assert_frame_equal(prepare(t, model), t)


def test_a_variant_names_its_faults_as_a_set_and_the_source_cases_are_aliases(model):
    """``faults``: a list of fault names or names joined by '+' ('none' for none); the
    source's case names (rub, looseness, coupled, healthy) are the aliases of the four sets
    of the rub and the pedestal, and a table carries both columns."""
    t = prepare(pd.DataFrame({"gamma": 1.0, "faults": [["rub", "pedestal"], "rub", "none",
                                                       ("pedestal",), "pedestal+rub"]}),
                model)
    assert t.case.tolist() == ["coupled", "rub", "healthy", "looseness", "coupled"]
    assert t.faults.tolist() == ["rub+pedestal", "rub", "none", "pedestal", "rub+pedestal"]
    assert t.rub.tolist() == [True, True, False, False, True]
    assert t.looseness.tolist() == [True, False, False, True, True]
    by_case = prepare(pd.DataFrame({"gamma": 1.0, "case": ["coupled", "healthy"]}), model)
    assert by_case.faults.tolist() == ["rub+pedestal", "none"]
    with pytest.raises(VariantError, match=r"row 0 .*column 'faults': 'bent' is not a "
                                           r"fault; allowed rub, pedestal"):
        prepare(pd.DataFrame({"gamma": [1.0], "faults": ["rub+bent"]}), model)
    with pytest.raises(VariantError, match="column 'faults': 'pedestal' contradicts case 'rub'"):
        prepare(pd.DataFrame({"gamma": [1.0], "faults": ["pedestal"], "case": ["rub"]}), model)
