"""Fault force laws: physics properties, and the Taichi versions against the NumPy laws."""

import numpy as np
import pytest
import taichi as ti

from ensemble.faults.pedestal import EXACT, HEALTHY, SIMPLIFIED, pedestal_force
from ensemble.faults.pedestal import pedestal_force_ti as ped_ti
from ensemble.faults.pedestal import pedestal_step_force_ti as ped_step_ti
from ensemble.faults.rub import NO_CONTACT, SLIDING, STICKING, rub_force
from ensemble.faults.rub import rub_force_ti as rub_ti
from ensemble.faults.rub import rub_step_force_ti as rub_step_ti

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


# --- The located step: mean forces along the step's straight path ----------------------------
#
# Independent check: the endpoint laws evaluated (or, for friction, stepped with the return
# map) on a fine subdivision of the same path; their midpoint means converge to the located
# means as 1 / m (the pieces are linear, the subdivision misplaces a switch by 1 / m).

DT = 1e-5
M_SUB = 50_000


def test_located_pedestal_mean_matches_path_quadrature():
    from ensemble.faults.pedestal import pedestal_step_force

    rng = np.random.default_rng(5)
    n = 400
    law = rng.choice([HEALTHY, EXACT, SIMPLIFIED], n)
    y0 = rng.uniform(-1e-4, 3e-4, n)
    y1 = y0 + rng.normal(0, 1e-4, n)
    got = pedestal_step_force(y0, y1, DT, law, K_B, C_B, K_B1, C_B1, K_B - K_B1, D1, BETA)
    tau = (np.arange(M_SUB) + 0.5) / M_SUB
    worst = 0.0
    for k in range(n):
        y = y0[k] + tau * (y1[k] - y0[k])
        v = np.full(M_SUB, (y1[k] - y0[k]) / DT)
        ref = pedestal_force(y, v, y, law[k], K_B, C_B, K_B1, C_B1, K_B - K_B1, D1,
                             BETA).F.mean()
        worst = max(worst, abs(got.F[k] - ref) / max(abs(ref), 1.0))
    assert worst < 2e-3  # seen: 3e-4 (the 1 / m of the subdivision at a 150x damping jump)
    assert got.event.sum() > 50  # many steps cross an edge
    # The derivative the Newton iteration uses, against differences.
    h = 1e-12
    up = pedestal_step_force(y0, y1 + h, DT, law, K_B, C_B, K_B1, C_B1, K_B - K_B1, D1, BETA)
    fd = (up.F - got.F) / h
    np.testing.assert_allclose(got.dF_dy1, fd, rtol=1e-3)


def test_located_pedestal_damping_impulse_is_exact_and_continuous():
    """c(y) y' = dD(y)/dt: the damping impulse over a step is D(y1) - D(y0), whatever the
    path; the mean force is continuous in y1 (an implicit step always has a root)."""
    from ensemble.faults.pedestal import pedestal_step_force

    c_p, c_l = C_B + BETA * K_B, C_B1 + BETA * K_B1
    y0, y1 = -2e-6, 6e-6  # pressed for a quarter of the path, lifted for the rest
    full = pedestal_step_force(y0, y1, DT, EXACT, K_B, C_B, K_B1, C_B1, K_B - K_B1, D1, BETA)
    spring = pedestal_step_force(y0, y1, DT, EXACT, K_B, 0.0, K_B1, 0.0, K_B - K_B1, D1, 0.0)
    impulse = (full.F - spring.F) * DT
    assert impulse == pytest.approx(c_p * 2e-6 + c_l * 6e-6, rel=1e-12)
    ys = np.linspace(-3e-6, 3e-6, 20001)
    F = pedestal_step_force(np.full_like(ys, -4e-6), ys, DT, EXACT, K_B, C_B, K_B1, C_B1,
                            K_B - K_B1, D1, BETA).F
    jump = np.abs(np.diff(F)).max()
    assert jump < 1.01 * (c_p / DT + K_B) * (ys[1] - ys[0])  # slope-bounded: no jump


def _return_map_quadrature(xn0, xn1, slip, ft_prev, c_rub):
    """Means over the path stepped with the endpoint return map in M_SUB sub-increments."""
    vbar = (xn1 - xn0) / DT
    tau = (np.arange(M_SUB) + 0.5) / M_SUB
    e0 = EPS_N * (xn0 - G0)
    ft = np.where(e0 > np.maximum(0, -c_rub * vbar), ft_prev, 0.0)
    fn_sum = np.zeros_like(xn0)
    ft_sum = np.zeros_like(xn0)
    for t in tau:
        e = EPS_N * (xn0 + t * (xn1 - xn0) - G0)
        raw = e + c_rub * vbar
        touch = (e > 0) & (raw > 0)
        fn = np.where(touch, raw, 0.0)
        trial = ft - EPS_T * slip / M_SUB
        lim = MU * fn
        ft = np.where(touch, np.where(np.abs(trial) <= lim, trial, lim * np.sign(trial)), 0.0)
        fn_sum += fn
        ft_sum += ft
    return fn_sum / M_SUB, ft_sum / M_SUB, ft


def test_located_rub_means_match_the_return_map_on_the_path():
    from ensemble.faults.rub import rub_step_force

    rng = np.random.default_rng(6)
    n = 300
    xn0 = G0 + rng.normal(0, 3e-6, n)
    xn1 = xn0 + rng.normal(0, 3e-6, n)
    slip = rng.normal(0, 2e-6, n)
    ft_prev = rng.normal(0, 200, n)
    c_rub = rng.choice([0.0, 300.0], n)
    r = rub_step_force(xn0, xn1, slip, ft_prev, 0.0, G0, EPS_N, EPS_T, c_rub, MU, DT)
    fn, ft, ft_end = _return_map_quadrature(xn0, xn1, slip, ft_prev, c_rub)
    scale = np.maximum(np.abs(fn), 1.0)
    err = np.abs(np.stack([r.F_N - fn, r.F_T - ft, r.F_T_end - ft_end])) / scale
    assert err.max() < 5e-3  # seen: 1.5e-3 (1 / m of the subdivision)
    # Onset, release, stick -> slip and slip -> stick all occur in the sample.
    assert r.event.sum() > 60 and {NO_CONTACT, SLIDING, STICKING} <= set(r.state.tolist())
    assert np.all(np.abs(r.F_T_end) <= MU * r.F_N_end * (1 + 1e-12))


def test_located_penalty_is_the_discrete_energy_gradient():
    """Frictionless, undamped: F_N_bar = (V(x1) - V(x0)) / (x1 - x0), V = eps_N <x - g0>^2 / 2:
    the average-acceleration step then conserves energy through an impact."""
    from ensemble.faults.rub import rub_step_force

    rng = np.random.default_rng(7)
    xn0 = G0 + rng.normal(0, 3e-6, 500)
    xn1 = xn0 + rng.normal(0, 3e-6, 500)
    r = rub_step_force(xn0, xn1, 0.0, 0.0, 0.0, G0, EPS_N, EPS_T, 0.0, 0.0, DT)

    def V(x):
        return 0.5 * EPS_N * np.maximum(x - G0, 0.0) ** 2

    np.testing.assert_allclose(r.F_N, (V(xn1) - V(xn0)) / (xn1 - xn0), rtol=1e-9, atol=1e-9)


@ti.kernel
def _rub_step_kernel(inp: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for i in range(inp.shape[0]):
        r = rub_step_ti(inp[i, 0], inp[i, 1], inp[i, 2], inp[i, 3], inp[i, 4], G0, EPS_N,
                        EPS_T, inp[i, 5], MU, DT)
        for c in ti.static(range(9)):
            out[i, c] = r[c]


def test_taichi_located_rub_matches_numpy(taichi_cpu):
    from ensemble.faults.rub import rub_step_force

    rng = np.random.default_rng(8)
    n = 4000
    xn0 = G0 + rng.normal(0, 3e-6, n)
    inp = np.column_stack([xn0, xn0 + rng.normal(0, 3e-6, n), rng.normal(0, 2e-6, n),
                           rng.normal(0, 200, n), rng.choice([0.0, 5.0], n),
                           rng.choice([0.0, 300.0], n)])
    out = np.zeros((n, 9))
    _rub_step_kernel(inp, out)
    r = rub_step_force(inp[:, 0], inp[:, 1], inp[:, 2], inp[:, 3], inp[:, 4], G0, EPS_N, EPS_T,
                       inp[:, 5], MU, DT)
    ref = [r.F_N, r.F_T, r.F_N_end, r.F_T_end, r.state, r.event, r.dFN_dxn, r.dFT_dxn,
           r.dFT_dxt]
    for c, want in enumerate(ref):
        np.testing.assert_allclose(out[:, c], np.asarray(want, float), rtol=1e-12, atol=1e-9)


@ti.kernel
def _ped_step_kernel(inp: ti.types.ndarray(dtype=ti.f64, ndim=2),
                     law: ti.types.ndarray(dtype=ti.i32, ndim=1),
                     out: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    for i in range(inp.shape[0]):
        p = ped_step_ti(inp[i, 0], inp[i, 1], DT, law[i], K_B, C_B, K_B1, C_B1, K_B - K_B1, D1,
                        BETA)
        for c in ti.static(range(4)):
            out[i, c] = p[c]


def test_taichi_located_pedestal_matches_numpy(taichi_cpu):
    from ensemble.faults.pedestal import pedestal_step_force

    rng = np.random.default_rng(9)
    n = 3000
    y0 = rng.uniform(-1e-4, 3e-4, n)
    inp = np.column_stack([y0, y0 + rng.normal(0, 1e-4, n)])
    law = rng.choice([HEALTHY, EXACT, SIMPLIFIED], n).astype(np.int32)
    out = np.zeros((n, 4))
    _ped_step_kernel(inp, law, out)
    p = pedestal_step_force(inp[:, 0], inp[:, 1], DT, law, K_B, C_B, K_B1, C_B1, K_B - K_B1,
                            D1, BETA)
    for c, want in enumerate([p.F, p.dF_dy1, p.lifted, p.event]):
        np.testing.assert_allclose(out[:, c], np.asarray(want, float), rtol=1e-12, atol=1e-9)


def test_located_rub_derivatives_hold_wherever_no_event_is_flagged():
    """The kernel uses the analytic derivatives unless ``event``: they must then be right,
    contact damping and a carried friction force clipped to a moving limit included."""
    from ensemble.faults.rub import rub_step_force

    rng = np.random.default_rng(11)
    n = 5000
    xn0 = G0 + rng.normal(0, 3e-6, n)
    xn1 = xn0 + rng.normal(0, 3e-6, n)
    slip, ft = rng.normal(0, 2e-6, n), rng.normal(0, 200, n)
    c = rng.choice([0.0, 300.0], n)

    def law(a, b, s):
        return rub_step_force(a, b, s, ft, 0.0, G0, EPS_N, EPS_T, c, MU, DT)

    r = law(xn0, xn1, slip)
    h = 1e-13
    dn = (law(xn0, xn1 + h, slip).F_T - law(xn0, xn1 - h, slip).F_T) / (2 * h)
    dnn = (law(xn0, xn1 + h, slip).F_N - law(xn0, xn1 - h, slip).F_N) / (2 * h)
    dt_ = (law(xn0, xn1, slip + h).F_T - law(xn0, xn1, slip - h).F_T) / (2 * h)
    ok = ~r.event
    scale = EPS_N + 300.0 / DT
    for got, want in ((r.dFT_dxn, dn), (r.dFN_dxn, dnn), (r.dFT_dxt, dt_)):
        assert np.abs(got - want)[ok].max() < 1e-4 * scale


def test_sliding_on_goes_on_without_an_event():
    """A friction force carried on the limit (to the Newton tolerance) with the push still
    outwards keeps sliding: no sliver of sticking, no switch flagged."""
    from ensemble.faults.rub import rub_step_force

    x0, x1 = G0 + 2e-6, G0 + 2.1e-6
    limit = MU * EPS_N * (x0 - G0)
    for carried in (limit, limit * (1 - 1e-12)):
        r = rub_step_force(x0, x1, -1e-6, carried, 0.0, G0, EPS_N, EPS_T, 0.0, MU, DT)
        assert r.state == SLIDING and not r.event
