"""The same revolution as ``kernels.newmark.revolution``, vectorised over variants in NumPy.

It reads and writes the same :class:`ensemble.engine.batch.Batch` arrays with the same
layout, and uses the NumPy force laws (``ensemble.faults.rub``, ``ensemble.faults.pedestal``).
It is the baseline of ``benchmarks/throughput.py`` and a cross-check of the kernel; it is not
the fast path.
Variants of equal steps per revolution advance together (one batched matrix product per
step); the Newton iteration runs until every variant of the group has converged.
"""

from __future__ import annotations

import numpy as np

from kernels import layout as L
from kernels.layout import BACKTRACK_MIN

from ..faults.pedestal import pedestal_force, pedestal_step_force
from ..faults.rub import rub_force, rub_step_force


def revolution(b) -> None:
    """Advance every active variant of batch ``b`` by one revolution."""
    active = np.flatnonzero(b.ipar[:, L.I_ACTIVE] == 1)
    groups = b.ipar[active][:, [L.I_STEPS, L.I_SWITCH]]
    for steps, switching in np.unique(groups, axis=0):
        sel = active[(groups[:, 0] == steps) & (groups[:, 1] == switching)]
        _advance(b, sel, int(steps), int(switching) == L.SWITCH_LOCATED)


def _forces(p, ip, f_t_prev, x, xo, vo, lam):
    """Endpoint treatment: fault force g = f(x) (G, 3), Jacobian (G, 3, 3) and [F_N, F_T,
    state, lifted] per variant; p, ip: the variants' rows of par and ipar; xo, vo: the
    fault DOFs and velocities at the step's start; f_t_prev: their last friction force."""
    dvdx = (2.0 / p[:, L.P_DT])
    xd = dvdx[:, None] * (x - xo) - vo
    x_old_t = xo[np.arange(len(p)), ip[:, L.I_T_IDX]]
    y_p_old = xo[:, 2]
    G = len(p)
    rows = np.arange(G)
    ni, ti, sg = ip[:, L.I_N_IDX], ip[:, L.I_T_IDX], ip[:, L.I_N_SIGN].astype(float)
    on = ip[:, L.I_RUB] == 1
    slip = x[rows, ti] - x_old_t + p[:, L.P_SURF]
    r = rub_force(sg * x[rows, ni], sg * xd[rows, ni], slip, f_t_prev, lam,
                  p[:, L.P_STOP], p[:, L.P_EPS_N], p[:, L.P_EPS_T], p[:, L.P_C_RUB],
                  p[:, L.P_MU], dvdx)
    F_N, F_T = np.where(on, r.F_N, 0.0), np.where(on, r.F_T, 0.0)
    f = np.zeros((G, 3))
    J = np.zeros((G, 3, 3))
    f[rows, ni] += sg * F_N
    f[rows, ti] -= F_T
    J[rows, ni, ni] += np.where(on, r.dFN_dxn, 0.0)
    J[rows, ti, ni] -= np.where(on, sg * r.dFT_dxn, 0.0)
    J[rows, ti, ti] -= np.where(on, r.dFT_dxt, 0.0)
    q = pedestal_force(x[:, 2], xd[:, 2], y_p_old, ip[:, L.I_LAW], p[:, L.P_K_B], p[:, L.P_C_B],
                       p[:, L.P_K_B1], p[:, L.P_C_B1], p[:, L.P_K_B2], p[:, L.P_DELTA_1],
                       p[:, L.P_BETA_S])
    f[:, 2] += q.F
    J[:, 2, 2] += q.dF_dy + q.dF_dv * dvdx
    extra = np.stack([F_N, F_T, np.where(on, r.state, 1), q.lifted.astype(float)], axis=1)
    return f, J, extra


def _rub_means(p, xn0, xn1, slip, f_t_prev, lam):
    return rub_step_force(xn0, xn1, slip, f_t_prev, lam, p[:, L.P_STOP], p[:, L.P_EPS_N],
                          p[:, L.P_EPS_T], p[:, L.P_C_RUB], p[:, L.P_MU], p[:, L.P_DT])


def _step_forces(p, ip, f_t_prev, x, xo, vo, lam):
    """Located treatment: g = 2 x the step's mean fault force along xo -> x (G, 3), dg/dx
    (analytic, or forward differences where a switch falls inside the step, as in the
    kernel) and [F_N, F_T, state, lifted] at the step's end."""
    G = len(p)
    rows = np.arange(G)
    ni, ti, sg = ip[:, L.I_N_IDX], ip[:, L.I_T_IDX], ip[:, L.I_N_SIGN].astype(float)
    on = ip[:, L.I_RUB] == 1
    xn0, xn1 = sg * xo[rows, ni], sg * x[rows, ni]
    slip = x[rows, ti] - xo[rows, ti] + p[:, L.P_SURF]
    r = _rub_means(p, xn0, xn1, slip, f_t_prev, lam)
    dfn, dft_n, dft_t = r.dFN_dxn, r.dFT_dxn, r.dFT_dxt
    ev = r.event
    if ev.any():
        h = 1e-8 * (np.abs(xn1 - xn0) + np.abs(slip)) + 1e-15
        rn = _rub_means(p, xn0, xn1 + h, slip, f_t_prev, lam)
        rt = _rub_means(p, xn0, xn1, slip + h, f_t_prev, lam)
        dfn = np.where(ev, (rn.F_N - r.F_N) / h, dfn)
        dft_n = np.where(ev, (rn.F_T - r.F_T) / h, dft_n)
        dft_t = np.where(ev, (rt.F_T - r.F_T) / h, dft_t)
    g = np.zeros((G, 3))
    J = np.zeros((G, 3, 3))
    g[rows, ni] += np.where(on, 2 * sg * r.F_N, 0.0)
    g[rows, ti] -= np.where(on, 2 * r.F_T, 0.0)
    J[rows, ni, ni] += np.where(on, 2 * dfn, 0.0)
    J[rows, ti, ni] -= np.where(on, 2 * sg * dft_n, 0.0)
    J[rows, ti, ti] -= np.where(on, 2 * dft_t, 0.0)
    q = pedestal_step_force(xo[:, 2], x[:, 2], p[:, L.P_DT], ip[:, L.I_LAW], p[:, L.P_K_B],
                            p[:, L.P_C_B], p[:, L.P_K_B1], p[:, L.P_C_B1], p[:, L.P_K_B2],
                            p[:, L.P_DELTA_1], p[:, L.P_BETA_S])
    g[:, 2] += 2 * q.F
    J[:, 2, 2] += 2 * q.dF_dy1
    extra = np.stack([np.where(on, r.F_N_end, 0.0), np.where(on, r.F_T_end, 0.0),
                      np.where(on, r.state, 1), q.lifted.astype(float)], axis=1)
    return g, J, extra


# Many arguments on purpose: the inputs of the kernel's solve_fault_dofs, one by one.
def _newton(forces, p, ip, f_t_prev, lam, xs, uo, vo, HNN, x, f, live):  # noqa: PLR0913
    """Newton with backtracking on r(x) = x - xs + HNN g(x), as in the kernel: a step that
    does not lower max|r| is halved down to BACKTRACK_MIN, else a new Newton step is taken.
    Returns x, g, [F_N, F_T, state, lifted], iterations, converged (per variant)."""
    G = len(p)
    tol, max_it = p[:, L.P_NEWTON_TOL], ip[:, L.I_MAX_IT]
    todo = live.copy()
    extra = np.zeros((G, 4))
    iters = np.zeros(G)
    converged = np.zeros(G, dtype=bool)
    rn_prev = np.full(G, np.inf)
    x_prev, dx = x.copy(), np.zeros_like(x)
    lam_step = np.ones(G)
    for _ in range(int(max_it.max())):
        if not todo.any():
            break
        t = np.flatnonzero(todo)
        ft, J, ex = forces(p[t], ip[t], f_t_prev[t], x[t], uo[t], vo[t], lam[t])
        f[t], extra[t] = ft, ex
        r = x[t] - xs[t] + np.einsum("kab,kb->ka", HNN[t], ft)
        iters[t] += 1
        rn = np.max(np.abs(r), axis=1)
        ok = rn <= tol[t]
        converged[t[ok]] = True
        back = ~ok & (rn >= rn_prev[t]) & (lam_step[t] > BACKTRACK_MIN)
        tb = t[back]
        lam_step[tb] *= 0.5
        x[tb] = x_prev[tb] - lam_step[tb, None] * dx[tb]
        new = ~ok & ~back
        tn = t[new]
        jac = np.eye(3) + np.einsum("kab,kbc->kac", HNN[tn], J[new])
        dx[tn] = np.linalg.solve(jac, r[new][..., None])[..., 0]
        x_prev[tn], rn_prev[tn], lam_step[tn] = x[tn], rn[new], 1.0
        x[tn] = x[tn] - dx[tn]
        todo[t[ok]] = False
        todo &= iters < max_it
    return x, f, extra, iters, converged


def _advance(b, idx, steps, located):
    op = b.ops.index[idx]
    P1, P2, H = b.ops.P1[op], b.ops.P2[op], b.ops.H[op]
    wc, ws, wg = b.ops.wc[idx], b.ops.ws[idx], b.ops.wg[idx]
    p, ip = b.par[idx], b.ipar[idx]
    dvdx = (2.0 / p[:, L.P_DT])[:, None]
    HNN = H[:, :3, :]
    n = P1.shape[1]
    u, v, fp = b.u[idx, :n], b.v[idx, :n], b.fnl[idx, :L.N_NL]
    live = np.ones(len(idx), dtype=bool)
    forces = _step_forces if located else _forces
    for s in range(steps):
        th0, th1 = 2 * np.pi * s / steps, 2 * np.pi * (s + 1) / steps
        cs, sn = np.cos(th0) + np.cos(th1), np.sin(th0) + np.sin(th1)
        ustar = (np.einsum("kij,kj->ki", P1, u) + np.einsum("kij,kj->ki", P2, v)
                 + cs * wc - sn * ws + wg)
        if not located:  # the trapezoid f_n + f_n+1: f_n is known
            ustar = ustar - np.einsum("kim,km->ki", H, fp)
        xs = ustar[:, :3]
        x, f, extra, iters, converged = _newton(
            forces, p, ip, b.hist[idx, L.H_F_T], b.hist[idx, L.H_LAM], xs, u[:, :3],
            v[:, :3], HNN, xs - np.einsum("kab,kb->ka", HNN, fp), fp.copy(), live)
        unew = ustar - np.einsum("kim,km->ki", H, f)
        v = np.where(live[:, None], dvdx * (unew - u) - v, v)
        u = np.where(live[:, None], unew, u)
        fp = np.where(live[:, None], f, fp)
        _bookkeeping(b, idx, live, extra, iters, converged, u, s)
        lim = p[:, L.P_DIV_LIMIT]
        bad = live & ~(np.abs(x) < lim[:, None]).all(axis=1)
        if bad.any():
            b.stats[idx[bad], L.S_DIVERGED] = 1.0
            b.ipar[idx[bad], L.I_ACTIVE] = 0
            live &= ~bad
    b.u[idx, :n], b.v[idx, :n], b.fnl[idx, :L.N_NL] = u, v, fp


def _bookkeeping(b, idx, live, extra, iters, converged, u, s):
    """Counts (the window's when I_ACC), history, and the recorded sample of step s."""
    ip = b.ipar[idx]
    acc, slot, decim = ip[:, L.I_ACC] == 1, ip[:, L.I_REC], ip[:, L.I_DECIM]
    k = idx[live]
    ex, a = extra[live], acc[live]
    st, hist = b.stats, b.hist
    st[k, L.S_ALL_STEPS] += 1
    st[k, L.S_NEWTON_ITERS] += iters[live]
    st[k, L.S_NEWTON_FAIL] += ~converged[live]
    st[k, L.S_NEWTON_MAX_IT] = np.maximum(st[k, L.S_NEWTON_MAX_IT], iters[live])
    contact, stick = ex[:, 2] > 1.5, ex[:, 2] > 2.5
    lifted = ex[:, 3] > 0.5
    ka = k[a]
    st[ka, L.S_STEPS] += 1
    st[ka, L.S_CONTACT] += contact[a]
    st[ka, L.S_IMPACTS] += (contact & (hist[k, L.H_STATE] < 1.5))[a]
    st[ka, L.S_STICK] += stick[a]
    st[ka, L.S_F_N_MAX] = np.maximum(st[ka, L.S_F_N_MAX], ex[a, 0])
    st[ka, L.S_LIFT] += lifted[a]
    st[ka, L.S_BASE_CONTACTS] += (~lifted & (hist[k, L.H_LIFTED] > 0.5))[a]
    out = u[live][:, list(L.Q_OUT)][a]
    st[ka, L.S_MIN : L.S_MIN + 5] = np.minimum(st[ka, L.S_MIN : L.S_MIN + 5], out)
    st[ka, L.S_MAX : L.S_MAX + 5] = np.maximum(st[ka, L.S_MAX : L.S_MAX + 5], out)
    hist[k, L.H_F_T] = ex[:, 1]
    hist[k, L.H_F_N] = ex[:, 0]
    hist[k, L.H_STATE] = ex[:, 2]
    hist[k, L.H_LIFTED] = ex[:, 3]
    hist[k, L.H_LAM] = 0.0
    rec = live & (slot >= 0) & ((s + 1) % decim == 0)
    if rec.any():
        j = (s + 1) // decim[rec] - 1
        r = np.empty((rec.sum(), L.N_REC))
        r[:, :5] = u[rec][:, list(L.Q_OUT)]
        r[:, 5:8] = extra[rec][:, :3]
        b.rec[slot[rec], j] = r
