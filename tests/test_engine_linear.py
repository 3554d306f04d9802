"""Engine with both faults off against the frequency-domain unbalance response."""

import numpy as np
import pandas as pd

from ensemble.engine.integration import IntegrationSettings
from ensemble.model.harmonic import unbalance_response
from ensemble.model.rotor_file import load_rotor


def _fit_1x(t, x, omega):
    """Complex amplitude U of x = Re(U e^{i Omega t}) by least squares over whole turns."""
    A = np.column_stack([np.cos(omega * t), -np.sin(omega * t)])
    (a, b), *_ = np.linalg.lstsq(A, x, rcond=None)
    return a + 1j * b


def test_healthy_steady_state_matches_frequency_domain(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    gammas = [0.5, 1.0, 2.5, 6.0]
    ens = Ensemble(settings=IntegrationSettings(record_revs=2))
    res = ens.run(pd.DataFrame({"gamma": gammas, "case": "healthy", "record": True}))
    model = ens.model
    U = unbalance_response(model.matrices(), model.unbalance, np.array(gammas) * model.omega_n1)
    dofs = {"y23": model.dof(23, "y"), "z23": model.dof(23, "z"), "y26": model.dof(26, "y"),
            "z26": model.dof(26, "z"), "y_p": model.pedestal_dof()}
    for k, g in enumerate(gammas):
        h = res.histories[k]
        last = h.iloc[-ens.settings.samples_per_rev:]  # the last revolution
        for name, j in dofs.items():
            got = _fit_1x(last.t_s.to_numpy(), last[name].to_numpy(), g * model.omega_n1)
            # Issue 3: amplitude and phase within 0.5 %. The budget: the reduction (0.07 %
            # at nodes 23 and 26, see test_craig_bampton), Newmark's phase error
            # (Omega dt)^2 / 12 < 1e-5, and the transient left after 18 e-folds (1.5e-8).
            assert abs(got - U[k, j]) / abs(U[k, j]) < 5e-3, (g, name, got, U[k, j])
    assert not res.table.rub_contact.any() and (res.table.newton_failures == 0).all()


def test_fine_steps_keep_the_slow_dynamics(taichi_cpu):
    """At 80 points per period (dt = 1.9 us) the step's departure from the identity is
    (Omega dt)^2 ~ 1e-7 for the rotor's first mode and 6e-11 for a weak bolt's creep mode, so
    the operators must carry it to far better than that (``step_operators``): the healthy
    steady state still matches the frequency domain, and a pedestal on a 20 N/m bolt
    (kappa = 1), started from rest, creeps back instead of growing (it did, by 5 % a
    revolution, when P1 was formed as a product)."""
    from ensemble.engine.driver import Ensemble

    s = IntegrationSettings(points_per_period=80, transient_revs=40, record_revs=2,
                            settle_factor=1.0)
    rotor = load_rotor("reconstruction")  # its numbers: dt = 1.9 us, a lift of ~1.2 mm
    ens = Ensemble(rotor, settings=s)
    res = ens.run(pd.DataFrame({"gamma": [1.0], "case": ["healthy"], "record": True}))
    model = ens.model
    U = unbalance_response(model.matrices(), model.unbalance, [model.omega_n1])[0]
    last = res.histories[0].iloc[-ens.settings.samples_per_rev:]
    got = _fit_1x(last.t_s.to_numpy(), last["y23"].to_numpy(), model.omega_n1)
    j = model.dof(23, "y")
    assert abs(got - U[j]) / abs(U[j]) < 5e-3
    s = IntegrationSettings(points_per_period=80, transient_revs=0, record_revs=24,
                            settle_factor=1.0)
    p = Ensemble(rotor, settings=s).run(pd.DataFrame({"gamma": [1.0], "case": ["looseness"],
                                               "kappa": [1.0], "gap": [50e-6]})).poincare[0]
    y_p = p[:, 4]
    assert not res.table.diverged.any() and y_p.max() < 1.5e-3  # lifted ~1.2 mm at most
    assert y_p[-1] < 0.8 * y_p.max()  # and on its way back


def test_gravity_reading_starts_from_the_static_equilibrium(taichi_cpu):
    from ensemble.engine.driver import Ensemble

    ens = Ensemble(settings=IntegrationSettings(gravity=True, record_revs=4,
                                                transient_revs=150))
    res = ens.run(pd.DataFrame({"gamma": [0.5, 0.5], "case": ["healthy", "rub"],
                                "unbalance_scale": [0.0, 0.0]}))
    model = ens.model
    g = np.zeros(model.n_dof)
    g[0 : 4 * model.n_nodes : 4] = -9.80665
    g[-1] = -9.80665
    u_static = np.linalg.solve(model.K, model.M @ g)  # full model, pedestal on its base
    p = res.poincare
    # Without unbalance the rotor rests at its static sag (a few tenths of a mm), the
    # reduction represents the distributed weight to 0.1 %, the pedestal is pressed, and
    # the stop, 80 um above the equilibrium, is never touched.
    np.testing.assert_allclose(p[:, -1, 0], u_static[model.dof(23, "y")], rtol=1e-3)
    np.testing.assert_allclose(p[:, -1, 4], u_static[model.pedestal_dof()], rtol=1e-3)
    assert u_static[model.dof(23, "y")] < -1e-4 and (p[:, -1, 4] < 0).all()
    assert not res.table.rub_contact.any()
    assert "gravity on" in res.meta["reading"]
