"""Accuracy figures of the model, the reduction and the engine, printed in one run.

    python benchmarks/accuracy.py [--skip-reference] [--rotor NAME_OR_FILE]

1. Reduced model (19 DOFs) against the full FE model (105 DOFs): natural frequencies below
   the cut-off at 0 and 6 x omega_n1, unbalance response at nodes 23 and 26 over gamma =
   0.25 ... 6.5, for the system-mode basis and the classical fixed-interface one.
2. Engine, both faults off, against the frequency-domain unbalance response.
3. Step halving: periodic peak-to-peak amplitudes at N and 2N steps per revolution.
4. Engine (reduced) against the full-order reference: Poincare points of one periodic case
   per fault, as a fraction of the orbit size (about a minute).
The tests assert the same quantities against the issue's tolerances.
"""

from __future__ import annotations

import argparse
import os
import sys

import numpy as np
import pandas as pd

sys.path.insert(0, os.path.join(os.path.dirname(__file__), ".."))

from ensemble.engine.driver import Ensemble  # noqa: E402
from ensemble.engine.integration import IntegrationSettings  # noqa: E402
from ensemble.engine.reference import run_reference  # noqa: E402
from ensemble.model.assembly import RotorModel  # noqa: E402
from ensemble.model.craig_bampton import craig_bampton  # noqa: E402
from ensemble.model.harmonic import unbalance_response  # noqa: E402
from ensemble.model.modal import modes  # noqa: E402
from ensemble.model.rotor_file import load_rotor  # noqa: E402

PP = ["pp_y23_m", "pp_z23_m", "pp_y26_m", "pp_z26_m", "pp_y_p_m"]


def reduction(model: RotorModel) -> None:
    omegas = np.linspace(0.25, 6.5, 251) * model.omega_n1
    U = unbalance_response(model.matrices(), model.unbalance, omegas)
    for method in ("system-modes", "fixed-interface"):
        red = craig_bampton(model, method=method)
        f_err = []
        # The modes below the cut-off at rest, at rest and at speed (a mode above it at rest
        # may split below it at speed; neither basis was built to hold it).
        kept = int((modes(model.matrices(), 0.0, damped=False).freq_hz < red.cutoff_hz).sum())
        for rpm in (0.0, 6 * model.omega_n1_rpm):
            ff = modes(model.matrices(), rpm, damped=False).freq_hz[:kept]
            fr = modes(red.matrices(), rpm, damped=False).freq_hz[:kept]
            f_err.append(np.abs(fr / ff - 1).max())
        Ur = unbalance_response(red.matrices(), red.unbalance, omegas)
        worst = 0.0
        for n in (23, 26):
            for d in "yz":
                j = model.dof(n, d)
                err = np.abs(red.recover(Ur, j)[:, 0] - U[:, j]) / np.abs(U[:, j])
                worst = max(worst, err.max())
        print(f"  {method:15s} size {red.n:2d}: the {kept} modes below {red.cutoff_hz:.0f} Hz "
              f"within "
              f"{100 * f_err[0]:.2g} % (0 r/min), {100 * f_err[1]:.2g} % (6 x omega_n1); "
              f"unbalance response at nodes 23, 26 within {100 * worst:.2g} %")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--skip-reference", action="store_true")
    p.add_argument("--rotor", default=None, help="a rotor file or built-in name (default)")
    opts = p.parse_args(argv)
    model = RotorModel(load_rotor(opts.rotor))
    print(f"rotor: {model.spec.source}")
    print("1. reduction against the full model")
    reduction(model)

    print("2. engine, faults off, against the frequency domain (last revolution, 1x fit)")
    gammas = [0.5, 1.0, 2.5, 6.0]
    ens = Ensemble(model, IntegrationSettings(record_revs=2))
    res = ens.run(pd.DataFrame({"gamma": gammas, "case": "healthy", "record": True}))
    U = unbalance_response(model.matrices(), model.unbalance, np.array(gammas) * model.omega_n1)
    worst = 0.0
    for k, g in enumerate(gammas):
        h = res.histories[k].iloc[-ens.settings.samples_per_rev:]
        w = g * model.omega_n1
        A = np.column_stack([np.cos(w * h.t_s), -np.sin(w * h.t_s)])
        for name, j in (("y23", model.dof(23, "y")), ("y26", model.dof(26, "y")),
                        ("y_p", model.pedestal_dof())):
            (a, b), *_ = np.linalg.lstsq(A, h[name].to_numpy(), rcond=None)
            worst = max(worst, abs(a + 1j * b - U[k, j]) / abs(U[k, j]))
    print(f"  complex amplitude error at y23, y26, y_p, gamma = {gammas}: {100 * worst:.3g} %")

    print("3. step halving (gamma 2 rub, 3 looseness, 4 coupled)")
    cases = pd.DataFrame({"gamma": [2.0, 3.0, 4.0], "case": ["rub", "looseness", "coupled"]})
    tabs = [Ensemble(model, IntegrationSettings(steps_per_rev=n, transient_revs=150,
                                                record_revs=24)).run(cases).table
            for n in (1280, 2560)]
    change = np.abs(tabs[1][PP[:2] + PP[4:]].to_numpy() / tabs[0][PP[:2] + PP[4:]].to_numpy() - 1)
    print(f"  largest change of pp amplitudes (y23, z23, y_p): {100 * change.max():.3g} %")

    if not opts.skip_reference:
        print("4. engine against the full-order reference (Poincare points / orbit size)")
        ens = Ensemble(model, IntegrationSettings(record_revs=16))
        for _, c in cases.iterrows():
            df = pd.DataFrame([c])
            r = ens.run(df)
            row = r.table.iloc[0]
            ref = run_reference(model, ens.prepare(df).iloc[0], int(row.steps_per_rev),
                                int(row.transient_revs) + 16,
                                record_from=int(row.transient_revs))
            pp = row[PP].to_numpy(float)
            size = np.array([max(pp[:2])] * 2 + [max(pp[2:4])] * 2 + [pp[4]])
            err = np.abs(r.poincare[0][:, :5] - ref.poincare[:, :5]).max(axis=0) / size
            print(f"  {c.case:9s} gamma {c.gamma}: {err.max():.2e} "
                  f"(contact fraction {row.contact_fraction:.4f} vs {ref.contact_fraction:.4f})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
