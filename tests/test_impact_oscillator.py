"""The kernel's Newmark-Newton step on single-DOF oscillators with a switching law, against
their closed forms (``ensemble.testing``), with the switches located inside the step (the
default) and with the former endpoint trapezoid.

- Impact oscillator: a mass on a spring against a penalty stop (the rub's normal law).
- Landing oscillator: a loosened pedestal dropped onto its base (stiffness 2e4 -> 2e8 N/m,
  damping 127 -> 19 000 N s/m at the landing, the reverse at the lift-off).

Errors are of the state a fixed time after the event (the phase error of the whole run), as
a fraction of the event's own scales.
"""

import numpy as np
import pytest

from ensemble.kernels import layout as L
from ensemble.testing import ImpactOscillator, LandingOscillator, fitted_order, step_oscillator

IMPACT = ImpactOscillator()
LANDING = LandingOscillator()


def _impact(steps_per_contact, switching):
    dt = IMPACT.contact_period / steps_per_contact
    t, x, v, st = step_oscillator(IMPACT, dt, IMPACT.t1 + 3 * IMPACT.t_contact, switching)
    xe, ve = IMPACT.state(t)
    energy = 0.5 * IMPACT.m * v**2 + 0.5 * IMPACT.k * x**2
    v_out = np.sqrt(2 * (energy - 0.5 * IMPACT.k * IMPACT.gap**2) / IMPACT.m)
    assert st[L.STATS.impacts] == 1 and x < IMPACT.gap and st[L.STATS.newton_fail] == 0
    err = np.hypot((x - xe) / IMPACT.gap, (v - ve) / IMPACT.v1)
    return st[L.STATS.contact] * dt, v_out, err, dt


@pytest.mark.parametrize("switching", ["located", "endpoint"])
def test_impact_duration_and_rebound_speed(switching, taichi_cpu):
    for ppc in (25, 50, 200):
        t_contact, v_out, _, dt = _impact(ppc, switching)
        # The contact is counted in whole steps, so its duration is known to one step;
        # Newmark's period error adds (wc dt)^2 / 12 (0.5 % at 25 steps per period).
        assert abs(t_contact - IMPACT.t_contact) <= dt + 5e-3 * IMPACT.t_contact
        if switching == "located":
            # The located penalty is the discrete gradient of its energy: the step conserves
            # energy through onset and release (seen: 2e-9, the Newton tolerance).
            assert abs(v_out / IMPACT.v1 - 1) < 1e-7
        else:
            # The endpoint trapezoid gains or loses energy in the steps that straddle onset
            # and release (seen: 0.17 % at 25 steps per contact period, 5e-5 from 50 on).
            assert abs(v_out / IMPACT.v1 - 1) < (2e-3 if ppc < 50 else 1e-4)


def test_impact_convergence_order(taichi_cpu):
    """Located: second order, on a clean power law (seen: 1.97, largest deviation from the
    fit 0.07 in log error). Endpoint: the error depends on where in a step the onset falls,
    so it scatters about the trend by up to a factor of 4 (seen: 1.44 in log error) and is
    not monotone in the step."""
    ppcs = np.array([10, 14, 20, 28, 40, 56, 80, 113, 160])
    dts = IMPACT.contact_period / ppcs
    scatter = {}
    for switching in ("located", "endpoint"):
        err = np.array([_impact(p, switching)[2] for p in ppcs])
        fit = np.polyfit(np.log(dts), np.log(err), 1)
        scatter[switching] = np.abs(np.log(err) - np.polyval(fit, np.log(dts))).max()
        if switching == "located":
            assert fitted_order(dts, err) == pytest.approx(2.0, abs=0.1)
            assert np.all(np.diff(np.log(err)) < 0)  # every refinement helps
        else:
            assert not np.all(np.diff(np.log(err)) < 0)
    assert scatter["located"] < 0.15 and scatter["endpoint"] > 5 * scatter["located"]


def _landing(ppp, switching):
    dt = LANDING.base_period / ppp
    t, y, v, st = step_oscillator(LANDING, dt, LANDING.t_lift + 0.3 * LANDING.t_pressed,
                                  switching)
    ye, ve = LANDING.state(t)
    assert st[L.STATS.newton_fail] == 0
    return abs(v - ve) / abs(LANDING.v_lift), y, ye


def test_landing_closed_form_is_sane():
    # Lifted: 20 Hz on 2e4 N/m; pressed: 2 kHz on 2e8 N/m, damping ratio 0.6.
    assert LANDING.t_pressed == pytest.approx(
        np.pi / np.sqrt(LANDING.k_b / LANDING.m - (LANDING.c_pressed / 2 / LANDING.m) ** 2))
    assert 0 < LANDING.v_lift < -LANDING.v_land
    assert LANDING.v_lift / -LANDING.v_land == pytest.approx(np.exp(-np.pi * 0.6 / 0.8),
                                                             rel=0.05)


def test_landing_convergence_order(taichi_cpu):
    """The damping jumps 150-fold at the landing. Located: its impulse is exact and the
    spring's mean is the discrete gradient, so the step stays second order (seen: 2.03);
    endpoint (damping branch lagged a step): first order at best, and erratic (seen: fitted
    order 0.82, errors of 1e-4 to 1e-1 with no trend between 20 and 320 points per base
    period)."""
    ppps = np.array([20, 40, 80, 160, 320])
    dts = LANDING.base_period / ppps
    loc = np.array([_landing(p, "located")[0] for p in ppps])
    end = np.array([_landing(p, "endpoint")[0] for p in ppps])
    assert fitted_order(dts, loc) > 1.8
    assert np.all(np.diff(np.log(loc)) < 0)
    assert loc[-1] < 2e-4
    assert fitted_order(dts, end) < 1.5
    assert end[-1] > 10 * loc[-1]


def test_closed_form_is_sane():
    # Stiff stop: the contact lasts about half a period of sqrt(eps_N / m).
    assert IMPACT.t_contact == pytest.approx(np.pi / np.sqrt(IMPACT.eps_N / IMPACT.m), rel=0.05)
    assert 0 < IMPACT.v1 < IMPACT.v0 and IMPACT.t1 > 0
