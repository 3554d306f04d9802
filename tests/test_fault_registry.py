"""The fault registry: a third fault is one module and one registry entry.

In a fresh process (the layout and the kernel are built from ``ensemble.faults.FAULTS`` at
import), ``tests/faults_extra/base_spring.py`` (an extra linear spring-damper k_a, beta k_a
under the pedestal) is added to the registry and nothing else is touched. The healthy rotor
with it must move as the healthy rotor whose rotor file has k_base + k_a (the same physics
written the other way; their reduced bases differ slightly, so 0.5 % on the amplitudes,
against a 10 % change that the spring makes), in the Taichi kernel and in the NumPy step,
with the fault's own result column in the table.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

SCRIPT = r"""
import json, re, sys
sys.path.insert(0, sys.argv[1])
import ensemble.faults as F
import base_spring
F.FAULTS = F.FAULTS + (base_spring,)  # the registry entry: the only change
import pandas as pd
from ensemble.kernels import layout as L
from ensemble.engine.driver import Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.model.rotor_file import load_rotor
text = load_rotor(None).text
k_b = float(re.search(r"^k_base = (\S+)", text, re.M).group(1))
stiff = sys.argv[2]
with open(stiff, "w") as fh:
    fh.write(re.sub(r"^k_base = \S+", f"k_base = {k_b + base_spring.K_A!r}", text, flags=re.M))
rows = pd.DataFrame({"case": "healthy", "gamma": [0.8, 2.5]})
out = {"layout_has_k_a": hasattr(L.PAR, "k_a"), "k_b": k_b}
k_a = base_spring.K_A
s = IntegrationSettings(transient_revs=60, record_revs=4, steps_per_rev=256)
base_spring.K_A = 0.0
out["plain_y_p"] = Ensemble(None, s).run(rows).table.filter(like="pp_").to_numpy()[:, 4].tolist()
s = IntegrationSettings(transient_revs=60, record_revs=4, steps_per_rev=256)
for backend, r in (("taichi", rows), ("numpy", rows.iloc[:1])):
    base_spring.K_A = k_a
    res = Ensemble(None, s, backend=backend).run(r).table
    base_spring.K_A = 0.0  # the reference: the stiffer base alone
    ref = Ensemble(stiff, s, backend=backend).run(r).table
    out[backend] = {"with": res.filter(like="pp_").to_numpy().tolist(),
                    "stiff": ref.filter(like="pp_").to_numpy().tolist(),
                    "column": res["extra_spring_N_m"].tolist()}
print("RESULT " + json.dumps(out))
"""


def test_a_third_fault_is_one_module_and_one_registry_entry(tmp_path):
    import numpy as np

    here = Path(__file__).parent / "faults_extra"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", SCRIPT, str(here), str(tmp_path / "stiff.toml")],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    out = json.loads(r.stdout.split("RESULT ", 1)[1])
    assert out["layout_has_k_a"]
    for backend in ("taichi", "numpy"):
        w, s = np.array(out[backend]["with"]), np.array(out[backend]["stiff"])
        assert out[backend]["column"] == [1.0e8] * len(w)
        assert np.all(np.abs(w[:, 4] / out["plain_y_p"][: len(w)] - 1) > 0.1)  # it acts
        # rub node and pedestal bearing (y, z) and y_p: the same motion both ways
        np.testing.assert_allclose(w, s, rtol=5e-3)


NODE_SCRIPT = r"""
import importlib, json, sys
sys.path.insert(0, sys.argv[1])
cfg = json.loads(sys.argv[2])
import ensemble.faults as F
fault = importlib.import_module(cfg["module"])
F.FAULTS = F.FAULTS + (fault,)  # the registry entry: the only change
import numpy as np
import pandas as pd
from ensemble.kernels import layout as L
from ensemble.engine.driver import Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.model.harmonic import unbalance_response
from ensemble.model.matrices import Matrices
from ensemble.study.tables import analyse
K, F0 = cfg["K"], cfg["F"]
rows = pd.DataFrame({"case": "healthy", "gamma": 0.8, "record": True,
                     cfg["k_col"]: [0.0, K, 0.0], cfg["f_col"]: [0.0, 0.0, F0]})
s = IntegrationSettings(transient_revs=60, record_revs=16)
ens = Ensemble(None, s)
res = ens.run(rows)
v = analyse(res).variants
m = ens.model
omega = float(res.table["speed_rpm"].iloc[0]) * np.pi / 30
ref = []
for k, f in zip(rows[cfg["k_col"]], rows[cfg["f_col"]]):
    Kf = m.K.copy()
    for node, d in cfg["springs"]:
        Kf[m.dof(node, d), m.dof(node, d)] += k
    f_u = m.unbalance.astype(complex)
    for node, d, re, im in cfg["forces"]:  # f cos(th) = Re(f e^(i th)), f sin(th) = Re(-i f ..)
        f_u[m.dof(node, d)] += f * complex(re, im) / omega**2
    U = unbalance_response(Matrices(m.M, Kf, m.C, m.G), f_u, [omega])[0]
    ref.append({n: [float(abs(U[d])), float(np.degrees(np.angle(U[d])))]
                for n, d in (("rub", m.dof(m.spec.rub.node, "y")),
                             ("brg", next(m.dof(b.node, "y") for b in m.spec.bearings
                                          if b.pedestal)))})
ch = res.channels
eng = [{"rub": [r[f"amp_1x_{ch.rub_y}_m"], r[f"phase_1x_{ch.rub_y}_deg"]],
        "brg": [r[f"amp_1x_{ch.bearing_y}_m"], r[f"phase_1x_{ch.bearing_y}_deg"]]}
       for _, r in v.iterrows()]
one = rows.iloc[[2]].assign(record=False)
short = IntegrationSettings(transient_revs=4, record_revs=2)
pp = {b: Ensemble(None, short, backend=b).run(one).table.filter(like="pp_").to_numpy()[0]
      .tolist() for b in ("taichi", "numpy")}
pivoted = None
if L.N_NL > 4:  # the eliminating solve on a matrix that needs its pivots (zero diagonal)
    from pivot_check import pivoted_error
    pivoted = pivoted_error(L.N_NL)
out = {"N_NL": L.N_NL, "Q_OUT": list(L.Q_OUT), "Q": {n: getattr(L.Q, n) for n in L.Q.names},
       "pivoted": pivoted,
       "steps": res.table["steps_per_rev"].tolist(), "engine": eng, "reference": ref, "pp": pp}
print("RESULT " + json.dumps(out))
"""


def _node_faults(cfg: dict) -> dict:
    here = Path(__file__).parent / "faults_extra"
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    r = subprocess.run([sys.executable, "-c", NODE_SCRIPT, str(here), json.dumps(cfg)],
                       capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    return json.loads(r.stdout.split("RESULT ", 1)[1])


def _check_against_the_frequency_domain(out: dict) -> None:
    """The 1x response at the rub node and the pedestal's bearing equals the full model's
    frequency-domain response with the fault's springs in K and its force in the load
    (0.5 % in amplitude, 0.5 deg in phase: the reduction's error at these nodes is below
    0.6 %, and 60 transient revolutions leave 1e-4 of the start); the stiff springs set
    their row's step; both act; the NumPy step agrees with the kernel."""
    import numpy as np

    steps = out["steps"]
    assert steps[1] > steps[0] == steps[2]  # its stiff spring sets the step of its row
    for eng, ref in zip(out["engine"], out["reference"], strict=True):
        for node in ("rub", "brg"):
            (a, p), (a_ref, p_ref) = eng[node], ref[node]
            assert abs(a / a_ref - 1) < 5e-3, (node, a, a_ref)
            assert abs((p - p_ref + 180) % 360 - 180) < 0.5, (node, p, p_ref)
    base, stiff, forced = (o["rub"][0] for o in out["engine"])
    assert abs(stiff / base - 1) > 0.1 and abs(forced / base - 1) > 0.1  # both act
    # the two steps sum the predictor in other orders: round-off, 1e-10 of the largest pp
    pp = np.array(out["pp"]["taichi"])
    np.testing.assert_allclose(out["pp"]["numpy"], pp, rtol=1e-9, atol=1e-10 * pp.max())


def test_a_fault_at_another_node_with_its_own_columns_and_the_rotor_angle():
    """``tests/faults_extra/node_spring.py``: a spring to ground (its variant column k_node)
    and a force turning with the rotor (f_sync cos th, the law's rotor angle) on y of a disc
    node no other fault uses. Added to the registry alone, it becomes a fourth fault DOF
    (the reduction keeps it, the kernel's Newton solve grows to 4 unknowns, the pedestal's
    bearing DOFs move up a place), and the rotor moves as the full model with its spring
    and force (``_check_against_the_frequency_domain``)."""
    out = _node_faults({"module": "node_spring", "k_col": "k_node", "f_col": "f_sync",
                        "K": 2e9, "F": 30.0, "springs": [[10, "y"]],
                        "forces": [[10, "y", 1.0, 0.0]]})
    assert out["N_NL"] == 4 and out["Q"]["node_y"] == 3
    assert out["Q_OUT"] == [0, 1, 4, 5, 2]  # rub y, z; bearing y, z; y_p
    _check_against_the_frequency_domain(out)


def test_six_fault_dofs_take_the_eliminating_newton_solve():
    """``tests/faults_extra/node_springs.py``: springs on y, z of a disc node and y of a bare
    shaft node, and a force turning with the rotor in y and z (cos th, sin th) at the disc:
    six fault DOFs with the rub's and the pedestal's, past the 4 x 4 inverse, so the Newton
    solve eliminates; the rotor moves as the full model with the springs and the force."""
    out = _node_faults({"module": "node_springs", "k_col": "k_nodes", "f_col": "f_rot",
                        "K": 2e9, "F": 30.0, "springs": [[10, "y"], [10, "z"], [5, "y"]],
                        "forces": [[10, "y", 1.0, 0.0], [10, "z", 0.0, -1.0]]})
    assert out["N_NL"] == 6 and [out["Q"][n] for n in ("spring_y", "spring_z", "other_y")] \
        == [3, 4, 5]
    assert out["Q_OUT"] == [0, 1, 6, 7, 2]
    assert out["pivoted"] < 1e-12  # a system with a zero diagonal, against numpy's solve
    _check_against_the_frequency_domain(out)


CLAMP_SCRIPT = r"""
import json, sys
sys.path.insert(0, sys.argv[1])
registered = sys.argv[2] == "1"
import ensemble.faults as F
if registered:
    import clamp
    F.FAULTS = F.FAULTS + (clamp,)  # the registry entry: the only change
import numpy as np
import pandas as pd
from ensemble.engine.driver import Ensemble
from ensemble.engine.integration import IntegrationSettings
from ensemble.model.rotor_file import RotorFileError, load_rotor, parse_rotor
rows = pd.DataFrame({"case": ["healthy", "coupled"], "gamma": [0.8, 2.5], "kappa": 4.0})
s = IntegrationSettings(transient_revs=20, record_revs=4)
plain = Ensemble(None, s)
out = {"plain_n_nl": plain.layout.N_NL,
       "plain_pp": plain.run(rows).table.filter(like="pp_").to_numpy().tolist()}
if registered:
    import tomllib
    from ensemble.model.harmonic import unbalance_response
    from ensemble.model.matrices import Matrices
    from ensemble.study.tables import analyse
    text = load_rotor(None).text + "\n[clamp]\nnode = 10\nk_y = 2.0e9\n"
    spec = parse_rotor(tomllib.loads(text), "clamped", text)
    clamped = Ensemble(spec, IntegrationSettings(transient_revs=60, record_revs=16))
    out["clamped_n_nl"] = clamped.layout.N_NL
    res = clamped.run(pd.DataFrame({"case": "healthy", "gamma": [0.8], "record": True}))
    v = analyse(res).variants
    m = clamped.model
    omega = float(res.table["speed_rpm"].iloc[0]) * np.pi / 30
    K = m.K.copy()
    K[m.dof(10, "y"), m.dof(10, "y")] += 2.0e9
    U = unbalance_response(Matrices(m.M, K, m.C, m.G), m.unbalance, [omega])[0]
    d = m.dof(m.spec.rub.node, "y")
    ch = res.channels
    out["clamped"] = [v[f"amp_1x_{ch.rub_y}_m"].iloc[0], v[f"phase_1x_{ch.rub_y}_deg"].iloc[0]]
    out["reference"] = [float(abs(U[d])), float(np.degrees(np.angle(U[d])))]
    out["plain_after_pp"] = plain.run(rows).table.filter(like="pp_").to_numpy().tolist()
    try:
        bad = text.replace("node = 10\nk_y", "node = 99\nk_y")
        parse_rotor(tomllib.loads(bad), "bad", bad)
    except RotorFileError as e:
        out["bad"] = str(e)
    try:
        parse_rotor(tomllib.loads(text.replace("[clamp]", "[clamps]")), "typo")
    except RotorFileError as e:
        out["typo"] = str(e)
print("RESULT " + json.dumps(out))
"""


def test_an_optional_fault_with_its_own_table_acts_only_in_a_rotor_that_declares_it():
    """``tests/faults_extra/clamp.py``: a spring to ground at the node its own rotor-file
    table [clamp] names, present only in a rotor whose file has that table. Registered, a
    rotor without [clamp] keeps the rub's and the pedestal's layout (3 fault DOFs) and
    steps the same bits as with the plain registry (another process); a rotor with it gets a
    fourth fault DOF (its own layout and kernel, in the same process as the first) and
    moves as the full model with the spring in K (0.5 %, 0.5 deg); its table is checked
    when the file is read, and a misspelt table is an unknown key."""
    here = str(Path(__file__).parent / "faults_extra")
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    outs = []
    for registered in ("1", "0"):
        r = subprocess.run([sys.executable, "-c", CLAMP_SCRIPT, here, registered],
                           capture_output=True, text=True, env=env, timeout=900)
        assert r.returncode == 0, r.stderr[-3000:]
        outs.append(json.loads(r.stdout.split("RESULT ", 1)[1]))
    with_clamp, without = outs
    assert with_clamp["plain_n_nl"] == without["plain_n_nl"] == 3
    assert with_clamp["plain_pp"] == without["plain_pp"]  # bit for bit
    assert with_clamp["plain_after_pp"] == without["plain_pp"]  # after the clamped kernel ran
    assert with_clamp["clamped_n_nl"] == 4
    (a, p), (a_ref, p_ref) = with_clamp["clamped"], with_clamp["reference"]
    assert abs(a / a_ref - 1) < 5e-3 and abs((p - p_ref + 180) % 360 - 180) < 0.5
    assert "[clamp].node: 99 is out of range" in with_clamp["bad"]
    assert "[clamps]: unknown key" in with_clamp["typo"] and "clamp" in with_clamp["typo"]
