"""The breathing crack (``ensemble.faults.crack``): its flexibility against the table ROSS
ships, its rotor-file table, its signature in a speed sweep and ROSS's time response of the
same rotor with the same crack (``tests/data/ross_crack_reference.json``, made by
``benchmarks/ross_crack_reference.py``).

The time responses run in one fresh process each (a compiled kernel per layout: the rotor
with [crack] has 7 fault DOFs), with gravity on, as ROSS's crack runs are.
"""

import json
import os
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from ensemble.faults import crack
from ensemble.model.assembly import RotorModel
from ensemble.model.rotor_file import RotorFileError, load_rotor, parse_rotor

REFERENCE = json.loads((Path(__file__).parent / "data" / "ross_crack_reference.json")
                       .read_text())
# Rows of ROSS 2.3.0's ross/faults/data/PAPADOPOULOS.csv: (a/R, c44, c55, c45)
ROSS_TABLE = [(0.01, 1.37749e-07, 9.57316e-05, 4.24397e-06),
              (0.2, 0.00474954, 0.144614, 0.0302734),
              (0.6, 0.247011, 1.8922, 0.761595)]


def _cracked_text(depth: float = 0.3, element: int = 22) -> str:
    return load_rotor(None).text + f"\n[crack]\nelement = {element}\ndepth = {depth}\n"


def test_the_flexibility_is_the_table_ross_ships():
    """The fracture-mechanics integrals of the module doc give ROSS's Papadopoulos table to
    its printed digits (1e-4), and the element's tip stiffnesses those ROSS derives for the
    default rotor's element 22 at depth 0.3 (1e-6)."""
    for a_r, c44, c55, c45 in ROSS_TABLE:
        got = crack.flexibility(a_r)
        np.testing.assert_allclose(got, (c44, c55, c45), rtol=1e-4)
    spec = parse_rotor(tomllib.loads(_cracked_text()), "cracked")
    ref = REFERENCE["crack"]
    el = crack.element_of(spec)
    assert el["L"] == pytest.approx(ref["L_m"], rel=1e-12)
    assert el["phi"] == pytest.approx(ref["phi_shear"], rel=1e-9)
    np.testing.assert_allclose(crack.tip_stiffnesses(el, 0.3),
                               (ref["ko_N_per_m"], ref["kcx_N_per_m"], ref["kcz_N_per_m"]),
                               rtol=1e-6)


@pytest.mark.parametrize("old,new,words", [
    ("element = 22", "element = 30", "[crack].element: 30 is out of range; allowed integers 1..25"),
    ("depth = 0.3", "depth = 0.6", "[crack].depth: 0.6 is out of range; allowed [0, 0.5]"),
])
def test_its_table_is_checked_when_the_file_is_read(old, new, words):
    with pytest.raises(RotorFileError) as err:
        parse_rotor(tomllib.loads(_cracked_text().replace(old, new)), "bad")
    assert words in str(err.value)
    with pytest.raises(RotorFileError, match=r"\[crack\].size: unknown key"):
        parse_rotor(tomllib.loads(_cracked_text() + "size = 1\n"), "bad")


RESPONSE = r"""
import json, sys, tomllib
import numpy as np
import pandas as pd
from ensemble.engine.driver import Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.model.rotor_file import parse_rotor
cfg = json.loads(sys.argv[1])
spec = parse_rotor(tomllib.loads(cfg["text"]), "cracked", cfg["text"])
s = IntegrationSettings(transient_revs=cfg["transient"], record_revs=cfg["record"],
                        gravity=True)
ens = Ensemble(spec, s)
rows = pd.DataFrame({"faults": ["crack" if d > 0 else "none" for d in cfg["depth"]],
                     "speed_rpm": cfg["rpm"], "record": True,
                     "crack_depth": [d if d > 0 else 0.3 for d in cfg["depth"]]})
res = ens.run(rows)
ch = res.channels
out = {"n_nl": ens.layout.N_NL, "harmonics": []}
for i in range(len(rows)):
    h = res.histories[i]
    row = {}
    for dof in (ch.rub_y, ch.rub_z):
        x = h[dof].to_numpy(float)
        n = s.samples_per_rev * s.record_revs  # whole revolutions: the record
        X = np.fft.rfft(x[-n:]) / n
        k = s.record_revs  # bin of 1x
        row[dof] = {"0x_m": float(X[0].real), "1x_m": float(2 * abs(X[k])),
                    "2x_m": float(2 * abs(X[2 * k])), "3x_m": float(2 * abs(X[3 * k]))}
    out["harmonics"].append(row)
print("RESULT " + json.dumps(out))
"""


def _harmonics(rpm, depth, transient=60, record=8) -> dict:
    cfg = {"text": _cracked_text(), "rpm": list(rpm), "depth": list(depth),
           "transient": transient, "record": record}
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", RESPONSE, json.dumps(cfg)], capture_output=True,
                       text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.split("RESULT ", 1)[1])


def test_the_time_response_is_ross_s_with_the_same_crack():
    """840 and 1344 r/min (half and 0.8 of the first critical speed), with and without the
    crack (depth 0.3 at element 22, next to the rub node 23): the mean, 1x, 2x and 3x of y and
    the 1x of z at node 23 within 0.2 % of ROSS's converged response (found within 1.1e-4:
    the reference's own step error is about 1e-4, the engine's at 10 points per period and
    its reduced basis are of the same order here); without the crack no 2x (below 1e-6 of
    the 1x). The crack's 2x at half the first critical speed is more than 3x that at 0.8 of
    it."""
    cases = [r for r in REFERENCE["results"] if r["speed_rpm"] in (840.0, 1344.0)]
    out = _harmonics([r["speed_rpm"] for r in cases],
                     [r["depth_ratio"] if r["cracked"] else 0.0 for r in cases])
    assert out["n_nl"] == 7  # the rub's y, z (shared with the crack's right node), y_p, 4 more
    y, z = "y23", "z23"
    for ref, got in zip(cases, out["harmonics"], strict=True):
        where = f"{ref['speed_rpm']} r/min, cracked {ref['cracked']}"
        for key in ("0x_m", "1x_m"):
            assert got[y][key] == pytest.approx(ref["y"][key], rel=2e-3), (where, key)
        assert got[z]["1x_m"] == pytest.approx(ref["z"]["1x_m"], rel=2e-3), where
        if ref["cracked"]:
            for key in ("2x_m", "3x_m"):
                assert got[y][key] == pytest.approx(ref["y"][key], rel=2e-3), (where, key)
        else:
            assert got[y]["2x_m"] < 1e-6 * got[y]["1x_m"], where
    two = {(r["speed_rpm"], r["cracked"]): g[y]["2x_m"]
           for r, g in zip(cases, out["harmonics"], strict=True)}
    assert two[840.0, True] > 3 * two[1344.0, True]


def test_the_signature_2x_near_half_and_3x_near_a_third_of_the_critical_speed():
    """A speed sweep of the cracked rotor (0.26 ... 0.62 of the first critical speed): the
    2x of y at the crack's node peaks within 0.46 ... 0.54 of it, the 3x (below 0.42) within
    0.30 ... 0.37, the crack's known signature."""
    rpm1 = RotorModel(load_rotor(None)).omega_n1_rpm
    gammas = np.round(np.arange(0.26, 0.621, 0.02), 3)
    out = _harmonics(gammas * rpm1, [0.3] * len(gammas), transient=60, record=8)
    two = np.array([h["y23"]["2x_m"] for h in out["harmonics"]])
    three = np.array([h["y23"]["3x_m"] for h in out["harmonics"]])
    assert 0.46 <= gammas[np.argmax(two)] <= 0.54, dict(zip(gammas, two, strict=True))
    low = gammas < 0.42
    assert 0.30 <= gammas[low][np.argmax(three[low])] <= 0.37, dict(zip(gammas, three,
                                                                         strict=True))
