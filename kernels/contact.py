"""Taichi twin of ``ensemble.contact.rub_force`` (same equations; see that docstring)."""

import taichi as ti


@ti.func
def rub_force(x_n: ti.f64, v_n: ti.f64, slip: ti.f64, f_t_prev: ti.f64, lam: ti.f64,
              g0: ti.f64, eps_n: ti.f64, eps_t: ti.f64, c_rub: ti.f64, mu: ti.f64,
              dvdx: ti.f64):
    """Returns [F_N, F_T, state, dFN/dx_n, dFT/dx_n, dFT/dx_t]."""
    pen = x_n - g0
    elastic = lam + eps_n * pen
    raw = elastic + c_rub * v_n
    f_n = 0.0
    dfn = 0.0
    f_t = 0.0
    dft_dxn = 0.0
    dft_dxt = 0.0
    state = 1.0
    if elastic > 0.0 and raw > 0.0:
        f_n = raw
        dfn = eps_n + c_rub * dvdx
        trial = f_t_prev - eps_t * slip
        limit = mu * f_n
        if ti.abs(trial) <= limit:
            f_t = trial
            dft_dxt = -eps_t
            state = 3.0
        else:
            sgn = 1.0 if trial > 0.0 else (-1.0 if trial < 0.0 else 0.0)
            f_t = limit * sgn
            dft_dxn = mu * sgn * dfn
            state = 2.0
    return ti.Vector([f_n, f_t, state, dfn, dft_dxn, dft_dxt], dt=ti.f64)
