"""Rotor files: the built-in rotors load; every kind of bad file gives an error naming the key.

The bad files are edits of the reconstruction's file (its lines, with their comments, are
what the edits look for)."""

from importlib import resources

import pytest

from ensemble.model.rotor_file import RotorFileError, load_rotor

DEFAULT = resources.files("ensemble.data").joinpath("reconstruction_rotor.toml").read_text()


def _write(tmp_path, text):
    p = tmp_path / "rotor.toml"
    p.write_text(text)
    return p


def _edit(old, new, count=1):
    assert old in DEFAULT, old
    return DEFAULT.replace(old, new, count)


def test_builtin_rotors_load():
    spec = load_rotor("reconstruction")
    assert spec.shaft.n_nodes == 26 and len(spec.discs) == 2
    assert spec.discs[0].mass == pytest.approx(0.5155, abs=5e-4)  # the rotor file's comment
    assert spec.rub.node == 23 and spec.rub.gap == 80e-6 and spec.rub.mu == 0.3
    assert spec.pedestals[0].mass == 1.256 and spec.bearings[1].pedestal == "right"
    assert sum(spec.shaft.element_lengths) == pytest.approx(0.85)
    default = load_rotor()  # the calibrated rotor (docs/model.md s. 8): its header's numbers
    assert default == load_rotor("default") and "calibrated" in default.text.splitlines()[0]
    assert default.discs[0].mass == pytest.approx(0.399, abs=5e-4)
    assert default.discs[1].unbalance == pytest.approx(0.3964e-3, rel=1e-4)
    assert sum(default.shaft.element_lengths) == pytest.approx(0.9973, abs=1e-4)
    assert (default.rub.node, default.bearings[1].node, default.discs[1].node) == (23, 26, 19)
    assert default.rub.eps_T == pytest.approx(33.28e6, rel=1e-3)
    with pytest.raises(RotorFileError, match="built-in rotors: default, reconstruction"):
        load_rotor("calibrated")


def test_user_file_same_as_default(tmp_path):
    assert load_rotor(_write(tmp_path, DEFAULT)).discs == load_rotor("reconstruction").discs


BAD = [
    # (description, edited text, words the message must contain)
    ("unknown key", _edit("nu = 0.3", "nu = 0.3\npoisson = 0.3"),
     ["[material].poisson", "unknown key", "allowed keys"]),
    ("unknown table", DEFAULT + "\n[gravity]\non = true\n",
     ["[gravity]", "unknown key", "allowed keys in the file"]),
    ("missing field", _edit("rho = 7850.0       # kg/m^3\n", ""),
     ["[material].rho", "missing"]),
    ("missing bearing stiffness", _edit("k_z = 2.0e8        # N/m, horizontal\n", ""),
     ["[[bearing]] 'left'.k_z", "missing"]),
    ("non-positive pedestal mass", _edit("mass = 1.256", "mass = 0.0"),
     ["[pedestal.right].mass", "out of range", "(0.0, inf]"]),
    ("negative stiffness", _edit("k_y = 5.0e8        # N/m, vertical", "k_y = -5.0e8"),
     ["[[bearing]] 'left'.k_y", "out of range"]),
    ("negative damping", _edit("c_base = 2.0e2", "c_base = -1.0"),
     ["[pedestal.right].c_base", "[0.0, inf]"]),
    ("zero Young's modulus", _edit("E = 207e9", "E = 0"), ["[material].E", "out of range"]),
    ("disc node out of range", _edit("node = 19", "node = 30"),
     ["[[disc]] 'disc 2'.node", "30", "allowed integers 1..26"]),
    ("rub node out of range", _edit("node = 23", "node = 0"),
     ["[rub].node", "allowed integers 1..26"]),
    ("bearing node not an integer", _edit("node = 26", "node = 26.5"),
     ["[[bearing]] 'right'.node", "allowed integers 1..26"]),
    ("disc wider than its diameter", _edit("width = 0.0093 ", "width = 0.2 "),
     ["[[disc]] 'disc 1'.width", "out of range", "0.068"]),
    ("two discs on one node", _edit("node = 19", "node = 10"),
     ["[[disc]] 'disc 2'.node", "already carries 'disc 1'", "one disc per node"]),
    ("inner diameter too large", _edit("inner_diameter = 0.015          # m (the shaft)",
                                       "inner_diameter = 0.2"),
     ["[[disc]] 'disc 1'.inner_diameter", "smaller than outer_diameter"]),
    ("unknown pedestal", _edit('pedestal = "right"', 'pedestal = "left"'),
     ["[[bearing]] 'right'.pedestal", "allowed: right"]),
    ("bad beta_on", _edit('beta_on = "structure"', 'beta_on = "everything"'),
     ["[damping].beta_on", "'structure' or 'shaft'"]),
    ("friction out of range", _edit("mu = 0.3", "mu = -0.1"), ["[rub].mu", "[0.0, 10.0]"]),
    ("gap zero", _edit("gap = 80e-6", "gap = 0.0"), ["[rub].gap", "out of range"]),
    ("bad direction", _edit('direction = "+y"', 'direction = "up"'), ["[rub].direction"]),
    ("string for a number", _edit("E = 207e9", 'E = "207e9"'),
     ["[material].E", "must be a finite number"]),
    ("element list of wrong length", _edit("outer_diameter = 0.015          # m, solid",
                                           "outer_diameter = [0.015, 0.015]"),
     ["[shaft].outer_diameter", "one number or a list of 25"]),
    ("not TOML", "[material\nE = 1", ["not valid TOML"]),
]


@pytest.mark.parametrize("what,text,words", BAD, ids=[b[0] for b in BAD])
def test_bad_rotor_file(tmp_path, what, text, words):
    with pytest.raises(RotorFileError) as exc:
        load_rotor(_write(tmp_path, text))
    msg = str(exc.value)
    assert "rotor.toml" in msg  # the file is named
    for w in words:
        assert w in msg, f"{what}: {w!r} not in {msg!r}"


def test_missing_table(tmp_path):
    with pytest.raises(RotorFileError, match=r"\[\[bearing\]\]: missing"):
        load_rotor(_write(tmp_path, DEFAULT.split("[[bearing]]")[0]))


def test_missing_file():
    with pytest.raises(RotorFileError, match="does not exist"):
        load_rotor("/nonexistent/rotor.toml")


def test_stepped_shaft_lists(tmp_path):
    text = _edit("outer_diameter = 0.015          # m, solid",
                 "outer_diameter = [" + ", ".join(["0.015"] * 12 + ["0.02"] * 13) + "]")
    spec = load_rotor(_write(tmp_path, text))
    assert spec.shaft.outer_diameters[12] == 0.02 and spec.shaft.outer_diameters[0] == 0.015
