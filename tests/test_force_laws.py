"""Fault force laws: physics properties, and the Taichi twins against the NumPy laws."""

import numpy as np
import pytest
import taichi as ti

from ensemble.contact import NO_CONTACT, SLIDING, STICKING, rub_force
from ensemble.pedestal import EXACT, HEALTHY, SIMPLIFIED, pedestal_force
from kernels.contact import rub_force as rub_ti
from kernels.pedestal import pedestal_force as ped_ti

EPS_N, EPS_T, MU, G0 = 8e7, 8e7, 0.3, 80e-6
K_B, C_B, K_B1, C_B1, D1, BETA = 2e8, 200.0, 2e4, 125.0, 1e-4, 9.4e-5


def _rub(x, v=0.0, slip=0.0, ft=0.0, c=0.0, lam=0.0):
    return rub_force(x, v, slip, ft, lam, G0, EPS_N, EPS_T, c, MU, 1e5)


def test_rub_normal_force_is_penalty_with_kuhn_tucker():
    x = np.linspace(0, 2 * G0, 101)
    r = _rub(x)
    np.testing.assert_allclose(r.F_N, EPS_N * np.maximum(x - G0, 0), rtol=1e-15)
    assert np.all(r.F_N >= 0) and np.all(r.F_N * np.minimum(G0 - x, 0) <= 0)
    assert np.all(r.state[x <= G0] == NO_CONTACT)
    # Contact damping pulls F_N up on approach but never below zero (no adhesion).
    r = _rub(G0 + 1e-7, v=-10.0, c=1e3)
    assert r.F_N == 0 and r.state == NO_CONTACT


def test_rub_return_map_stick_and_slip():
    x = G0 + 1e-5  # F_N = 800 N, mu F_N = 240 N
    small = _rub(x, slip=1e-6)  # trial -80 N: sticks
    assert small.state == STICKING and small.F_T == pytest.approx(-EPS_T * 1e-6)
    big = _rub(x, slip=1e-5)  # trial -800 N: slides at the friction limit, opposing slip
    assert big.state == SLIDING and big.F_T == pytest.approx(-MU * 800.0)
    # The friction force never exceeds mu F_N, for any slip and history.
    rng = np.random.default_rng(1)
    slip, ft = rng.normal(0, 1e-5, 1000), rng.normal(0, 300, 1000)
    r = _rub(np.full(1000, x), slip=slip, ft=ft)
    assert np.all(np.abs(r.F_T) <= MU * r.F_N * (1 + 1e-12))


def _ped(y, law, y_prev=None, v=0.0):
    y_prev = y if y_prev is None else y_prev
    return pedestal_force(y, v, y_prev, law, K_B, C_B, K_B1, C_B1, K_B - K_B1, D1, BETA)


@pytest.mark.parametrize("law", [EXACT, SIMPLIFIED])
def test_pedestal_force_is_continuous_and_piecewise_linear(law):
    y = np.linspace(-2e-4, 4e-4, 60001)
    F = _ped(y, law).F
    assert np.max(np.abs(np.diff(F))) < K_B * (y[1] - y[0]) * 1.0001  # no jumps
    np.testing.assert_allclose(_ped(np.array([-1e-5]), law).F, -K_B * 1e-5)
    np.testing.assert_allclose(_ped(np.array([5e-5]), law).F, K_B1 * 5e-5)
    # Above delta_1 with k_b2 = k_b - k_b1 both laws give k_b1 delta_1 + k_b (y - delta_1).
    np.testing.assert_allclose(_ped(np.array([3e-4]), law).F, K_B1 * D1 + K_B * 2e-4)


def test_pedestal_damping_by_branch_of_the_step_start():
    lifted = _ped(np.array([5e-5]), EXACT, v=1.0)
    assert lifted.dF_dv == pytest.approx(C_B1 + BETA * K_B1) and lifted.lifted
    pressed = _ped(np.array([-5e-5]), EXACT, v=1.0)
    assert pressed.dF_dv == pytest.approx(C_B + BETA * K_B) and not pressed.lifted
    landing = _ped(np.array([-1e-9]), EXACT, y_prev=np.array([1e-6]), v=1.0)
    assert landing.dF_dv == pytest.approx(C_B1 + BETA * K_B1)  # still the lifted branch
    healthy = _ped(np.array([5e-5]), HEALTHY)
    assert healthy.F == pytest.approx(K_B * 5e-5) and not healthy.lifted


@ti.kernel
def _rub_kernel(inp: ti.types.ndarray(dtype=ti.f64, ndim=2),
                out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for i in range(inp.shape[0]):
        r = rub_ti(inp[i, 0], inp[i, 1], inp[i, 2], inp[i, 3], inp[i, 4], G0, EPS_N, EPS_T,
                   inp[i, 5], MU, 1e5)
        for c in ti.static(range(6)):
            out[i, c] = r[c]


def test_taichi_rub_matches_numpy(taichi_cpu):
    rng = np.random.default_rng(2)
    n = 4000
    inp = np.column_stack([G0 + rng.normal(0, 2e-5, n), rng.normal(0, 0.1, n),
                           rng.normal(0, 1e-5, n), rng.normal(0, 300, n),
                           np.abs(rng.normal(0, 50, n)), rng.choice([0.0, 500.0], n)])
    out = np.zeros((n, 6))
    _rub_kernel(inp, out)
    r = rub_force(inp[:, 0], inp[:, 1], inp[:, 2], inp[:, 3], inp[:, 4], G0, EPS_N, EPS_T,
                  inp[:, 5], MU, 1e5)
    for c, ref in enumerate([r.F_N, r.F_T, r.state, r.dFN_dxn, r.dFT_dxn, r.dFT_dxt]):
        np.testing.assert_allclose(out[:, c], ref, rtol=1e-14, atol=1e-9)
    assert {1, 2, 3} <= set(np.unique(out[:, 2]))  # every state was exercised


@ti.kernel
def _ped_kernel(inp: ti.types.ndarray(dtype=ti.f64, ndim=2),
                law: ti.types.ndarray(dtype=ti.i32, ndim=1),
                out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for i in range(inp.shape[0]):
        p = ped_ti(inp[i, 0], inp[i, 1], inp[i, 2], law[i], K_B, C_B, K_B1, C_B1,
                   K_B - K_B1, D1, BETA)
        for c in ti.static(range(4)):
            out[i, c] = p[c]


def test_taichi_pedestal_matches_numpy(taichi_cpu):
    rng = np.random.default_rng(3)
    n = 3000
    inp = np.column_stack([rng.uniform(-1e-4, 3e-4, n), rng.normal(0, 0.05, n),
                           rng.uniform(-1e-4, 3e-4, n)])
    law = rng.choice([HEALTHY, EXACT, SIMPLIFIED], n).astype(np.int32)
    out = np.zeros((n, 4))
    _ped_kernel(inp, law, out)
    p = pedestal_force(inp[:, 0], inp[:, 1], inp[:, 2], law, K_B, C_B, K_B1, C_B1, K_B - K_B1,
                       D1, BETA)
    for c, ref in enumerate([p.F, p.dF_dy, p.dF_dv, p.lifted]):
        np.testing.assert_allclose(out[:, c], ref, rtol=1e-14, atol=1e-9)
