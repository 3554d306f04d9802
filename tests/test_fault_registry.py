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
