"""The kernel's Newmark-Newton step on a single-DOF impact oscillator, against its closed form.

A mass m on a spring k starts at x = 0 with velocity v0 towards a penalty stop (eps_N) at
gap g. Free flight x = (v0 / w0) sin(w0 t) reaches g at t1 = asin(g w0 / v0) / w0 with
speed v1 = v0 cos(w0 t1). In contact m x'' + (k + eps_N) x = eps_N g: with wc^2 = (k + eps_N)
/ m and x_e = eps_N g / (k + eps_N), x - x_e = R sin(wc tau + phi), tan(phi) =
(g - x_e) wc / v1, so contact lasts t_c = (pi - 2 phi) / wc and ends at speed -v1 (the
undamped penalty is conservative).
"""

import numpy as np
import pandas as pd
import pytest

from ensemble.batch import LinearPart, build_batch
from ensemble.model import RotorModel
from ensemble.newmark import IntegrationSettings
from ensemble.variants import prepare
from kernels import layout as L

M1, K1, GAP, V0, EPS = 1.0, 1e4, 1e-4, 0.05, 8e7


def _closed_form():
    w0, wc = np.sqrt(K1 / M1), np.sqrt((K1 + EPS) / M1)
    t1 = np.arcsin(GAP * w0 / V0) / w0
    v1 = V0 * np.cos(w0 * t1)
    x_e = EPS * GAP / (K1 + EPS)
    phi = np.arctan2(GAP - x_e, v1 / wc)
    return t1, (np.pi - 2 * phi) / wc, v1


def _run(steps_per_contact, taichi_cpu):
    from kernels.newmark import revolution

    t1, t_c, v1 = _closed_form()
    wc = np.sqrt((K1 + EPS) / M1)
    dt = 2 * np.pi / wc / steps_per_contact
    n_steps = 128 * int(np.ceil((t1 + 2 * t_c) / dt / 128))  # flight, contact, rebound
    # Five decoupled DOFs: the impact mass (the rub DOF), z, a healthy pedestal, two more.
    M = np.diag([M1, M1, 1.0, 1.0, 1.0])
    K = np.diag([K1, K1, 0.0, 1e6, 1e6])
    lin = LinearPart(M, K, np.zeros((5, 5)), np.zeros((5, 5)), np.zeros(5, complex),
                     np.zeros(5), 2e8, 0.0, 0.0, 1.0, np.zeros(5), 0.0, 0.0)
    omega = 2 * np.pi / (n_steps * dt)  # one "revolution" spans the whole event
    model = RotorModel()
    table = prepare(pd.DataFrame({"gamma": [omega / model.omega_n1], "case": ["rub"],
                                  "gap": [GAP], "eps_N": [EPS], "mu": [0.0]}), model)
    s = IntegrationSettings(steps_per_rev=n_steps, transient_revs=0, record_revs=1)
    b = build_batch(table, lin, model.omega_n1, "+y", 1.0, s)
    b.v[0, 0] = V0
    b.ipar[:, L.I_ACC] = 1
    revolution(b.par, b.ipar, b.ops.P1, b.ops.P2, b.ops.H, b.ops.wc, b.ops.ws, b.ops.wg,
               b.u, b.v, b.ustar, b.fnl, b.hist, b.stats, b.rec)
    contact_time = b.stats[0, L.S_CONTACT] * dt
    energy = 0.5 * M1 * b.v[0, 0] ** 2 + 0.5 * K1 * b.u[0, 0] ** 2
    assert b.stats[0, L.S_IMPACTS] == 1 and b.u[0, 0] < GAP  # one impact, flying again
    return contact_time, np.sqrt(2 * (energy - 0.5 * K1 * GAP**2) / M1), t_c, v1, dt


def test_impact_duration_and_rebound_speed(taichi_cpu):
    for ppc in (25, 50, 200):
        t_contact, v_out, t_c, v1, dt = _run(ppc, taichi_cpu)
        # The contact is counted in whole steps, so its duration is known to one step;
        # Newmark's period error adds (wc dt)^2 / 12 (0.5 % at 25 steps per period).
        assert abs(t_contact - t_c) <= dt + 5e-3 * t_c
        # Rebound speed: average acceleration conserves energy in each linear phase; what
        # is lost or gained comes from the steps that straddle onset and release
        # (seen: 0.17 % at 25 steps per contact period, below 1e-4 from 50 on).
        assert abs(v_out / v1 - 1) < (2e-3 if ppc < 50 else 1e-4)


def test_closed_form_is_sane():
    t1, t_c, v1 = _closed_form()
    # Stiff stop: the contact lasts about half a period of sqrt(eps_N / m).
    assert t_c == pytest.approx(np.pi / np.sqrt(EPS / M1), rel=0.05)
    assert 0 < v1 < V0 and t1 > 0
