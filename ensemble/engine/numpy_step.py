"""The same revolution as ``ensemble.kernels.newmark.revolution``, vectorised over variants in
NumPy.

It reads and writes the same :class:`ensemble.engine.batch.Batch` arrays with the same
layout, and uses the NumPy force laws of the faults (``ensemble.faults.FAULTS``).
It is the baseline of ``benchmarks/throughput.py`` and a cross-check of the kernel; it is not
the fast path.
Variants of equal steps per revolution advance together (one batched matrix product per
step); the Newton iteration runs until every variant of the group has converged.
"""

from __future__ import annotations

import numpy as np

from ensemble.kernels import layout as L
from ensemble.kernels.layout import BACKTRACK_MIN

P, IP, S = L.PAR, L.IPAR, L.STATS


def product(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A_k x_k for every variant k (A: (V, n, n), x: (V, n)), summed in NumPy's order (a
    test replaces it by another order to measure what the order alone changes)."""
    return np.einsum("kij,kj->ki", A, x)


def revolution(b) -> None:
    """Advance every active variant of batch ``b`` by one revolution."""
    active = np.flatnonzero(b.ipar[:, IP.active] == 1)
    groups = b.ipar[active][:, [IP.steps, IP.switch]]
    for steps, switching in np.unique(groups, axis=0):
        sel = active[(groups[:, 0] == steps) & (groups[:, 1] == switching)]
        _advance(b, sel, int(steps), int(switching) == L.SWITCH_LOCATED)


def _forces(located: bool, lay):
    """g (G, N_NL), its Jacobian (G, N_NL, N_NL) and the extras (G, EXTRA.n) of a group of
    variants (rows p, ip, h of par, ipar, hist; xo, vo: the fault DOFs and velocities at the
    step's start; ang: the rotor angle's (cos th_n, sin th_n, cos th_n+1, sin th_n+1)): every
    fault adds its own (``located_np`` or ``endpoint_np``), as in the kernel."""
    laws = [f.located_np if located else f.endpoint_np for f in lay.FAULTS]

    def forces(p, ip, h, x, xo, vo, ang, lam):  # noqa: PLR0913
        G = len(p)
        g, J = np.zeros((G, lay.N_NL)), np.zeros((G, lay.N_NL, lay.N_NL))
        extra = np.tile(np.asarray(L.EXTRA_START, float), (G, 1))
        for law in laws:
            law(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay)
        return g, J, extra

    return forces


# Many arguments on purpose: the inputs of the kernel's solve_fault_dofs, one by one.
def _newton(forces, p, ip, h, lam, xs, uo, vo, ang, HNN, x, f, live):  # noqa: PLR0913
    """Newton with backtracking on r(x) = x - xs + HNN g(x), as in the kernel: a step that
    does not lower max|r| is halved down to BACKTRACK_MIN, else a new Newton step is taken.
    Returns x, g, the extras, iterations, converged (per variant)."""
    G = len(p)
    tol, max_it = p[:, P.newton_tol], ip[:, IP.max_it]
    todo = live.copy()
    extra = np.zeros((G, L.EXTRA.n))
    iters = np.zeros(G)
    converged = np.zeros(G, dtype=bool)
    rn_prev = np.full(G, np.inf)
    x_prev, dx = x.copy(), np.zeros_like(x)
    lam_step = np.ones(G)
    for _ in range(int(max_it.max())):
        if not todo.any():
            break
        t = np.flatnonzero(todo)
        ft, J, ex = forces(p[t], ip[t], h[t], x[t], uo[t], vo[t], ang, lam[t])
        f[t], extra[t] = ft, ex
        r = x[t] - xs[t] + np.einsum("kab,kb->ka", HNN[t], ft)
        iters[t] += 1
        rn = np.max(np.abs(r), axis=1)
        ok = rn <= np.where(iters[t] > 1, 1.0, L.FIRST_TOL) * tol[t]  # (the kernel's)
        converged[t[ok]] = True
        back = ~ok & (rn >= rn_prev[t]) & (lam_step[t] > BACKTRACK_MIN)
        tb = t[back]
        lam_step[tb] *= 0.5
        x[tb] = x_prev[tb] - lam_step[tb, None] * dx[tb]
        new = ~ok & ~back
        tn = t[new]
        jac = np.eye(HNN.shape[1]) + np.einsum("kab,kbc->kac", HNN[tn], J[new])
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
    dvdx = (2.0 / p[:, P.dt])[:, None]
    lay = b.lay
    HNN = H[:, :lay.N_NL, :]
    n = P1.shape[1]
    u, v = b.u[idx, :n], b.v[idx, :n]
    fp, fp1, fp2 = (b.fnl[idx, c: c + lay.N_NL] for c in lay.FNL_STEPS)
    live = np.ones(len(idx), dtype=bool)
    forces = _forces(located, lay)
    for s in range(steps):
        th0, th1 = 2 * np.pi * s / steps, 2 * np.pi * (s + 1) / steps
        cs, sn = np.cos(th0) + np.cos(th1), np.sin(th0) + np.sin(th1)
        ustar = (product(P1, u) + product(P2, v)
                 + cs * wc - sn * ws + wg)
        if not located:  # the trapezoid f_n + f_n+1: f_n is known
            ustar = ustar - np.einsum("kim,km->ki", H, fp)
        xs = ustar[:, :lay.N_NL]
        ang = (np.cos(th0), np.sin(th0), np.cos(th1), np.sin(th1))
        guess = 3.0 * fp - 3.0 * fp1 + fp2  # the kernel's start (solve_fault_dofs)
        x, f, extra, iters, converged = _newton(
            forces, p, ip, b.hist[idx], b.hist[idx, L.HIST.lam], xs, u[:, :lay.N_NL],
            v[:, :lay.N_NL], ang, HNN, xs - np.einsum("kab,kb->ka", HNN, guess), fp.copy(), live)
        unew = ustar - np.einsum("kim,km->ki", H, f)
        v = np.where(live[:, None], dvdx * (unew - u) - v, v)
        u = np.where(live[:, None], unew, u)
        fp2 = np.where(live[:, None], fp1, fp2)
        fp1 = np.where(live[:, None], fp, fp1)
        fp = np.where(live[:, None], f, fp)
        _bookkeeping(b, idx, live, extra, iters, converged, u, s)
        lim = p[:, P.div_limit]
        bad = live & ~(np.abs(x) < lim[:, None]).all(axis=1)
        if bad.any():
            b.stats[idx[bad], S.diverged] = 1.0
            b.ipar[idx[bad], IP.active] = 0
            live &= ~bad
    b.u[idx, :n], b.v[idx, :n] = u, v
    for c, f in zip(lay.FNL_STEPS, (fp, fp1, fp2), strict=True):
        b.fnl[idx, c: c + lay.N_NL] = f


def _bookkeeping(b, idx, live, extra, iters, converged, u, s):
    """Counts (the window's when IPAR.acc), the faults' history, and the recorded sample of
    step s."""
    ip = b.ipar[idx]
    acc, slot, decim = ip[:, IP.acc] == 1, ip[:, IP.rec], ip[:, IP.decim]
    k = idx[live]
    ex, a = extra[live], acc[live]
    st, hist = b.stats, b.hist
    st[k, S.all_steps] += 1
    st[k, S.newton_iters] += iters[live]
    st[k, S.newton_fail] += ~converged[live]
    st[k, S.newton_max_it] = np.maximum(st[k, S.newton_max_it], iters[live])
    ka = k[a]
    st[ka, S.steps] += 1
    lay = b.lay
    for f in lay.FAULTS:
        f.accumulate_np(st, hist, k, ka, ex, a, lay)
    out = u[live][:, list(lay.Q_OUT)][a]
    st[ka, S.min : S.min + L.N_OUT] = np.minimum(st[ka, S.min : S.min + L.N_OUT], out)
    st[ka, S.max : S.max + L.N_OUT] = np.maximum(st[ka, S.max : S.max + L.N_OUT], out)
    for f in lay.FAULTS:
        f.carry_np(hist, k, ex, lay)
    rec = live & (slot >= 0) & ((s + 1) % decim == 0)
    if rec.any():
        j = (s + 1) // decim[rec] - 1
        r = np.empty((rec.sum(), L.REC.n))
        r[:, :L.N_OUT] = u[rec][:, list(lay.Q_OUT)]
        r[:, L.N_OUT:] = extra[rec][:, list(L.RECORD_EXTRA)]
        b.rec[slot[rec], j] = r
