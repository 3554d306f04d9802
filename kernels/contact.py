"""Taichi twin of ``ensemble.faults.rub.rub_force`` (same equations; see that docstring)."""

import taichi as ti

from .layout import AT_LIMIT


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def rub_force(  # noqa: PLR0913
        x_n: ti.f64, v_n: ti.f64, slip: ti.f64, f_t_prev: ti.f64, lam: ti.f64,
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


@ti.func
def friction_on_path(f0: ti.f64, la: ti.f64, lb: ti.f64, l1: ti.f64, r_e: ti.f64,
                     ta: ti.f64, tb: ti.f64):
    """Friction over the contact piece [ta, tb] of the path: it starts at f0 with the limit
    la = mu F_N(ta) growing at l1 per unit tau, sticks at rate r_e until |F_T| reaches the
    limit, then slides (``ensemble.faults.rub.rub_step_force``). Returns [F_T_bar (the mean
    over the whole step), ts (where sliding begins; tb if never), the sliding side,
    1 if it slides from ta]."""
    sig0 = 0.0
    if f0 != 0.0:
        sig0 = 1.0 if f0 > 0.0 else -1.0
    elif r_e != 0.0:
        sig0 = 1.0 if r_e > 0.0 else -1.0
    slide_through = ti.abs(f0) >= la * (1.0 - AT_LIMIT) and sig0 * r_e >= l1
    ts = ta
    sig = sig0
    if not slide_through:
        up = r_e - l1
        dn = -r_e - l1
        t_up = ti.math.inf
        t_dn = ti.math.inf
        if up > 0.0:
            t_up = ta + (la - f0) / up
        if dn > 0.0:
            t_dn = ta + (la + f0) / dn
        ts = ti.min(ti.max(ti.min(t_up, t_dn), ta), tb)
        sig = 1.0 if t_up <= t_dn else -1.0
    fs = f0 + r_e * (ts - ta)
    ls = la + l1 * (ts - ta)
    stick_part = 0.0
    if not slide_through:
        stick_part = (ts - ta) * 0.5 * (f0 + fs)
    return ti.Vector([stick_part + sig * (tb - ts) * 0.5 * (ls + lb), ts, sig,
                      1.0 if slide_through else 0.0], dt=ti.f64)


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def rub_step_force(  # noqa: PLR0913
        x_n0: ti.f64, x_n1: ti.f64, slip: ti.f64, f_t_prev: ti.f64, lam: ti.f64,
        g0: ti.f64, eps_n: ti.f64, eps_t: ti.f64, c_rub: ti.f64, mu: ti.f64,
        dt: ti.f64):
    """Twin of ``ensemble.faults.rub.rub_step_force`` (the located step). Returns
    [F_N_bar, F_T_bar, F_N_end, F_T_end, state, event, dFN/dxn, dFT/dxn, dFT/dxt]."""
    vbar = (x_n1 - x_n0) / dt
    e0 = lam + eps_n * (x_n0 - g0)
    e1 = lam + eps_n * (x_n1 - g0)
    de = e1 - e0
    e_min = ti.max(0.0, -c_rub * vbar)
    in0 = e0 > e_min
    in1 = e1 > e_min
    out = ti.Vector([0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0], dt=ti.f64)
    if in0 or in1:
        cross = 0.0
        if de != 0.0:
            cross = ti.min(ti.max((e_min - e0) / de, 0.0), 1.0)
        ta = 0.0 if in0 else cross
        tb = 1.0 if in1 else cross
        na = e0 + de * ta + c_rub * vbar
        nb = e0 + de * tb + c_rub * vbar
        out[0] = (tb - ta) * 0.5 * (na + nb)
        la = mu * na
        lb = mu * nb
        l1 = mu * de
        r_e = -eps_t * slip
        f0 = 0.0
        clipped = False
        if in0:
            f0 = ti.min(ti.max(f_t_prev, -la), la)
            clipped = ti.abs(f_t_prev) > la
        fr = friction_on_path(f0, la, lb, l1, r_e, ta, tb)
        slide_through = fr[3] > 0.5
        ts = fr[1]
        sig = fr[2]
        fs = f0 + r_e * (ts - ta)
        out[1] = fr[0]
        sliding_end = ts < tb
        if in1:
            out[2] = nb
            out[3] = sig * lb if sliding_end else fs
            out[4] = 2.0 if sliding_end else 3.0
        switch = (not slide_through) and ts > ta and ts < tb
        if in0 != in1 or switch or (clipped and c_rub != 0.0):
            out[5] = 1.0
        elif in0 and in1:
            out[6] = 0.5 * eps_n + c_rub / dt
            if slide_through:
                out[7] = sig * mu * out[6]
            else:
                out[8] = -0.5 * eps_t
    return out
