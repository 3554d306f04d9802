"""Rotor-file values by key (ensemble.model.rotor_keys) and variants on rotors of their own
(``rotor.<key>`` and ``gravity`` columns, ensemble.engine.rotors).

The engine's claim for such rows: every variant of a mixed batch steps the same bits as in
a batch of its own rotor alone, even where the rotors' reduced models differ in size (the
smaller are padded with inert coordinates). Checked on the Poincare record, the final state
and the statistics, so a wrong operator group, a wrong load vector or a padding that leaked
into a real coordinate would show.
"""

import math
import textwrap
import tomllib

import numpy as np
import pandas as pd
import pytest

from ensemble.engine.integration import IntegrationSettings
from ensemble.engine.variants import VariantError
from ensemble.model.rotor_file import RotorFileError, load_rotor
from ensemble.model.rotor_keys import dumps, get_value, rotor_table, set_value, with_values

# The reconstruction (uniform shaft, 15 mm, 0.034 m elements): its numbers are the test's.
RECONSTRUCTION = "reconstruction"


@pytest.fixture(scope="module")
def base():
    return rotor_table(load_rotor(RECONSTRUCTION))


def test_keys_set_values_as_the_file_spells_them(base):
    spec = with_values(base, {"shaft.element_length[0:9]": 0.04, "disc[disc 2].width": 0.012,
                              "rub.eps_T": 1e7, "damping.beta_on": "shaft",
                              "pedestal.right.mass": 2.0, "bearing[1].k_y": 4e8})
    assert spec.shaft.element_lengths[:9] == (0.04,) * 9
    assert spec.shaft.element_lengths[9:] == (0.034,) * 16  # the rest keep theirs
    assert spec.discs[1].width == 0.012 and spec.discs[0].width == 0.0093
    assert spec.rub.eps_T == 1e7 and spec.damping.beta_on == "shaft"
    assert spec.pedestals[0].mass == 2.0 and spec.bearings[1].k_y == 4e8
    assert get_value(base, "disc[1].unbalance") == 1.56e-4
    assert get_value(base, "shaft.element_length[22:25]") == [0.034] * 3
    # The changed rotor is a rotor file: its text reads back to the same rotor.
    again = with_values(tomllib.loads(spec.text), {})
    assert again.shaft == spec.shaft and again.discs == spec.discs and again.rub == spec.rub


def test_dumps_round_trips_the_default_rotor(base):
    assert tomllib.loads(dumps(base, "a header\nof two lines")) == base


@pytest.mark.parametrize("key, value, words", [
    ("disc[0].node", 3, "node numbers"),
    ("rub.direction", "-y", "node numbers"),
    ("shaft.n_elements", 30, "node numbers"),
    ("disc[5].width", 0.01, "index 5 out of range"),
    ("disc[disc 9].width", 0.01, "no entry named 'disc 9'"),
    ("gearbox.ratio", 2.0, "no table 'gearbox'"),
    ("disc.width", 0.01, "array of tables"),
    ("disc[0].width[0:2]", 0.01, "only element_length"),
    ("shaft.element_length[30:40]", 0.01, "selects no element"),
    ("disc[0].width", 3.0, "[[disc]] 'disc 1'.width: 3.0 is out of range"),
])
def test_bad_keys_and_values_name_the_key(base, key, value, words):
    with pytest.raises(RotorFileError) as err:
        with_values(base, {key: value})
    assert words in str(err.value)


def test_set_value_spreads_a_single_number_before_a_slice(base):
    data = tomllib.loads(dumps(base))
    set_value(data, "shaft.outer_diameter[23:25]", 0.02)
    assert data["shaft"]["outer_diameter"] == [0.015] * 23 + [0.02] * 2


def _rows():
    rows = pd.DataFrame(dict(case=["coupled", "rub", "looseness", "coupled", "rub"],
                             gamma=[3.0, 1.0, 4.0, 2.0, 2.5], gap=80e-6))
    # A thinner shaft keeps more modes below the cut-off: a reduced model of another size.
    rows["rotor.shaft.outer_diameter"] = [np.nan, 0.0125, 0.0125, np.nan, np.nan]
    rows["rotor.disc[1].unbalance"] = [np.nan, np.nan, 3e-4, 3e-4, np.nan]
    rows["gravity"] = [None, None, None, None, True]
    return rows


def test_a_mixed_batch_steps_each_variant_as_its_own_rotor_does(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    s = IntegrationSettings(transient_revs=6, record_revs=8, twin=True, converged_tol=0)
    ens = Ensemble(load_rotor(RECONSTRUCTION), s)
    rows = _rows()
    parts, index = ens.family.groups(ens.prepare(rows))
    assert sorted({p.n for p in parts}) == [19, 21]  # two reduced sizes in one batch
    assert [p.gravity for p in parts] == [False, False, False, False, True]
    mixed = ens.run(rows)
    for k in range(len(rows)):
        alone = ens.run(rows.iloc[[k]])
        n = parts[index[k]].n
        assert np.array_equal(mixed.poincare[k], alone.poincare[0], equal_nan=True)
        assert np.array_equal(mixed.final.u[k, :n], alone.final.u[0, :n])
        assert not mixed.final.u[k, n:].any()  # the padding stayed inert
        for col in ("pp_y23_m", "pp_y_p_m", "max_normal_force_N", "liftoff_fraction"):
            assert mixed.table[col][k] == alone.table[col][0] or (
                math.isnan(mixed.table[col][k]) and math.isnan(alone.table[col][0]))
    # The rotors really differ: the same case and speed on another rotor moves differently.
    other = ens.run(rows.iloc[[0]].assign(**{"rotor.disc[1].unbalance": 3e-4}))
    assert not np.array_equal(other.poincare[0], mixed.poincare[0])
    assert "per variant (column gravity" in mixed.meta["reading"]


def test_a_rotor_row_that_cannot_be_built_is_refused_before_any_kernel():
    from ensemble.engine.driver import Ensemble

    # (prepare is the first thing run does: the rows are checked before any batch is made)
    ens = Ensemble(load_rotor(RECONSTRUCTION), IntegrationSettings(transient_revs=2,
                                                                  record_revs=2))
    rows = pd.DataFrame(dict(case=["rub", "rub"], gamma=[1.0, 2.0],
                             **{"rotor.disc[0].width": [0.01, 0.5]}))
    with pytest.raises(RotorFileError, match=r"variants row 1 \(variant_id 1\).*width"):
        ens.prepare(rows)
    rows = pd.DataFrame(dict(case=["rub"], gamma=[1.0],
                             **{"rotor.damping.omega_n1_rpm": [1700.0],
                                "rotor.damping.omega_n2_rpm": [6450.0]}))
    with pytest.raises(RotorFileError, match="omega_n1 would be 1700"):
        ens.prepare(rows)
    with pytest.raises(VariantError, match="column 'gravity'"):
        ens.prepare(pd.DataFrame(dict(case=["rub"], gamma=[1.0], gravity=["yes"])))


def test_a_sweep_may_sweep_a_rotor_value(tmp_path):
    from ensemble.study.sweep import SweepError, load_sweep

    text = textwrap.dedent('''\
        name = "rotor_axis"
        cases = ["rub"]
        [fixed]
        gamma = 1.0
        [axes]
        "rotor.shaft.outer_diameter" = [0.014, 0.016]
        ''')
    (tmp_path / "s.toml").write_text(text)
    rows = load_sweep(str(tmp_path / "s.toml")).variants
    assert rows["rotor.shaft.outer_diameter"].tolist() == [0.014, 0.016]
    (tmp_path / "t.toml").write_text(text.replace('"rotor.shaft', '"rotors.shaft'))
    with pytest.raises(SweepError, match="rotors.shaft.outer_diameter.*not a variant"):
        load_sweep(str(tmp_path / "t.toml"))


def test_a_row_on_its_own_rotor_runs_as_that_rotor_does_as_the_engines_own(taichi_cpu, base):
    """Its unset variant values (gap, eps_T, ...) come from its rotor, not the engine's: the
    rotor's own engine gives the same bits."""
    from ensemble.engine.driver import Ensemble

    s = IntegrationSettings(transient_revs=6, record_revs=8, converged_tol=0)
    values = {"rub.eps_T": 2.5e6, "rub.gap": 60e-6, "rub.mu": 0.2,
              "pedestal.right.k_base": 1.5e8, "disc[1].unbalance": 3e-4}
    rows = pd.DataFrame(dict(case=["coupled", "coupled"], gamma=[2.0, 2.0]))
    rows = rows.assign(**{f"rotor.{k}": [np.nan, v] for k, v in values.items()})
    ens = Ensemble(load_rotor(RECONSTRUCTION), s)
    table = ens.prepare(rows)
    assert table.loc[1, ["eps_T", "gap", "mu", "k_b2"]].tolist() == [
        2.5e6, 60e-6, 0.2, 1.5e8 - 2e4]
    assert table.loc[0, ["eps_T", "gap", "mu"]].tolist() == [8e7, 80e-6, 0.3]
    mixed = ens.run(rows)
    own = Ensemble(with_values(base, values), s).run(rows.iloc[[1]][["case", "gamma"]])
    assert np.array_equal(mixed.poincare[1], own.poincare[0])
    assert mixed.table["max_normal_force_N"][1] == own.table["max_normal_force_N"][0]
