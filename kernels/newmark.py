"""One revolution of Newmark-beta (average acceleration) with Newton on the fault DOFs.

For every variant k (the parallel loop) and every step n -> n+1 of its revolution:

    u_b = P1 u_n + P2 v_n + (cos th_n + cos th_n+1) w_c - (sin th_n + sin th_n+1) w_s + w_g
          [- H f_n  with the endpoint treatment]
    u_n+1 = u_b - H g(u_n+1),   v_n+1 = 2 / dt (u_n+1 - u_n) - v_n

with P1 = K_eff^-1 (4 M / dt^2 + 2 C_W / dt - K), P2 = K_eff^-1 4 M / dt, H = K_eff^-1 E_nl,
K_eff = K + 2 C_W / dt + 4 M / dt^2, C_W = C + Omega G (``ensemble.engine.integration``
builds them).
This is Newmark's average-acceleration step with the acceleration eliminated; it needs the
fault forces' impulse over the step, written here as 2 x their mean f_bar. g is that:

- ``SWITCH_LOCATED`` (default): g = 2 f_bar, the mean over the step's straight path from
  u_n to u_n+1 with the switches of the laws located on it (``ensemble.faults.rub.
  rub_step_force_ti``, ``ensemble.faults.pedestal.pedestal_step_force_ti``);
- ``SWITCH_ENDPOINT``: the trapezoid f_n + f_n+1 of the forces at the step's ends (f_n
  carried from the last step in ``fnl``, the pedestal damping branch lagged by a step).

The fault forces act on q[0:3] only, so the implicit part is a 3-unknown Newton iteration on
r(x) = x - u_b[0:3] + H[0:3] g(x) = 0. th_n = 2 pi n / N is the rotor angle at step n of a
revolution of N steps (no phase drift over long runs).

Taichi 1.7 may serve a load with a constant index (u[k, 0]) from before a store with a
run-time index (u[k, i]) to the same ndarray: every state array is therefore indexed at run
time only, and the fault DOFs travel in locals.

The rows of the arrays a step writes (u, v, ustar, hist, stats) are padded to whole cache
lines (``ensemble.engine.batch.padded``): two threads stepping neighbouring variants would otherwise
write to one line, and its traffic between the cores costs more than the second core gives.
"""

import taichi as ti

from ensemble.faults.pedestal import pedestal_force_ti as pedestal_force
from ensemble.faults.pedestal import pedestal_step_force_ti as pedestal_step_force
from ensemble.faults.rub import rub_force_ti as rub_force
from ensemble.faults.rub import rub_step_force_ti as rub_step_force

from . import layout as L

F64 = ti.f64
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
ND3 = ti.types.ndarray(dtype=F64, ndim=3)
IND2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
TWO_PI = 6.283185307179586
IN_CONTACT = L.NO_CONTACT + 0.5  # states above this touch the stop
STICK = L.SLIDING + 0.5  # states above this stick


@ti.func
def endpoint_forces(x, xo, vo, k, par: ti.template(), ipar: ti.template(),
                    hist: ti.template(), lam: F64):
    """Fault force f(x) at the step's end on q[0:3] and df/dx (incl. the velocity terms):
    g = f, to be used with f_n carried. Returns g, J, [F_N, F_T, state, lifted]."""
    dvdx = 2.0 / par[k, L.P_DT]
    xd = dvdx * (x - xo) - vo
    g = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    J = ti.Matrix.zero(F64, 3, 3)
    extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)
    if ipar[k, L.I_RUB] == 1:
        ni = ipar[k, L.I_N_IDX]
        t = ipar[k, L.I_T_IDX]
        sg = ti.cast(ipar[k, L.I_N_SIGN], F64)
        slip = x[t] - xo[t] + par[k, L.P_SURF]
        r = rub_force(sg * x[ni], sg * xd[ni], slip, hist[k, L.H_F_T], lam, par[k, L.P_STOP],
                      par[k, L.P_EPS_N], par[k, L.P_EPS_T], par[k, L.P_C_RUB], par[k, L.P_MU],
                      dvdx)
        # f_nl = +sg F_N on the normal DOF and -F_T on the tangential one.
        g[ni] += sg * r[0]
        g[t] -= r[1]
        J[ni, ni] += r[3]
        J[t, ni] -= sg * r[4]
        J[t, t] -= r[5]
        extra[0] = r[0]
        extra[1] = r[1]
        extra[2] = r[2]
    p = pedestal_force(x[2], xd[2], xo[2], ipar[k, L.I_LAW], par[k, L.P_K_B], par[k, L.P_C_B],
                       par[k, L.P_K_B1], par[k, L.P_C_B1], par[k, L.P_K_B2], par[k, L.P_DELTA_1],
                       par[k, L.P_BETA_S])
    g[2] += p[0]
    J[2, 2] += p[1] + p[2] * dvdx
    extra[3] = p[3]
    return g, J, extra


@ti.func
def _rub_step(xn0: F64, xn1: F64, slip: F64, k, par: ti.template(), hist: ti.template(),
              lam: F64):
    return rub_step_force(xn0, xn1, slip, hist[k, L.H_F_T], lam, par[k, L.P_STOP],
                          par[k, L.P_EPS_N], par[k, L.P_EPS_T], par[k, L.P_C_RUB],
                          par[k, L.P_MU], par[k, L.P_DT])


@ti.func
def located_forces(x, xo, k, par: ti.template(), ipar: ti.template(), hist: ti.template(),
                   lam: F64):
    """g = 2 f_bar, the step's mean fault force on q[0:3] along the path xo -> x, and
    dg/dx: analytic where no switch falls inside the step, else by differences (the mean
    is continuous and piecewise smooth in x). Returns g, J, [F_N, F_T, state, lifted] at
    the step's end."""
    g = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    J = ti.Matrix.zero(F64, 3, 3)
    extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)
    if ipar[k, L.I_RUB] == 1:
        ni = ipar[k, L.I_N_IDX]
        t = ipar[k, L.I_T_IDX]
        sg = ti.cast(ipar[k, L.I_N_SIGN], F64)
        xn0 = sg * xo[ni]
        xn1 = sg * x[ni]
        slip = x[t] - xo[t] + par[k, L.P_SURF]
        r = _rub_step(xn0, xn1, slip, k, par, hist, lam)
        dfn = r[6]
        dft_n = r[7]
        dft_t = r[8]
        if r[5] > 0.5:  # a switch inside the step: forward differences
            h = 1e-8 * (ti.abs(xn1 - xn0) + ti.abs(slip)) + 1e-15
            rn = _rub_step(xn0, xn1 + h, slip, k, par, hist, lam)
            rt = _rub_step(xn0, xn1, slip + h, k, par, hist, lam)
            dfn = (rn[0] - r[0]) / h
            dft_n = (rn[1] - r[1]) / h
            dft_t = (rt[1] - r[1]) / h
        g[ni] += 2.0 * sg * r[0]
        g[t] -= 2.0 * r[1]
        J[ni, ni] += 2.0 * dfn
        J[t, ni] -= 2.0 * sg * dft_n
        J[t, t] -= 2.0 * dft_t
        extra[0] = r[2]
        extra[1] = r[3]
        extra[2] = r[4]
    p = pedestal_step_force(xo[2], x[2], par[k, L.P_DT], ipar[k, L.I_LAW], par[k, L.P_K_B],
                            par[k, L.P_C_B], par[k, L.P_K_B1], par[k, L.P_C_B1],
                            par[k, L.P_K_B2], par[k, L.P_DELTA_1], par[k, L.P_BETA_S])
    g[2] += 2.0 * p[0]
    J[2, 2] += 2.0 * p[1]
    extra[3] = p[2]
    return g, J, extra


@ti.func
def fault_forces(x, xo, vo, k, par: ti.template(), ipar: ti.template(), hist: ti.template(),
                 lam: F64):
    g = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    J = ti.Matrix.zero(F64, 3, 3)
    extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)
    if ipar[k, L.I_SWITCH] == L.SWITCH_LOCATED:
        g, J, extra = located_forces(x, xo, k, par, ipar, hist, lam)
    else:
        g, J, extra = endpoint_forces(x, xo, vo, k, par, ipar, hist, lam)
    return g, J, extra


@ti.func
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def predict(  # noqa: PLR0913
        k, s, steps, fp, par: ti.template(), ipar: ti.template(), P1: ti.template(),
        P2: ti.template(), H: ti.template(), wc: ti.template(), ws: ti.template(),
        wg: ti.template(), u: ti.template(), v: ti.template(), ustar: ti.template(),
        n: ti.template()):
    """u_b of the module doc into ``ustar``; returns its fault DOFs and u_n, v_n there.

    The products run by columns into n independent accumulators (one per row, a local
    each: ``n`` is the reduced size, fixed at compile time), so the n sums advance side by
    side instead of one after another; each row still adds its terms in the order j = 0 ..
    n - 1, so the result is the same, bit for bit, as row by row."""
    th0 = TWO_PI * s / steps
    th1 = TWO_PI * (s + 1) / steps
    cs = ti.cos(th0) + ti.cos(th1)
    sn = ti.sin(th0) + ti.sin(th1)
    carried = 1.0 if ipar[k, L.I_SWITCH] == L.SWITCH_ENDPOINT else 0.0
    xs = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    uo = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    vo = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    op = ipar[k, L.I_OP]  # the shared operators of this variant's speed and step
    acc = ti.Vector.zero(F64, n)
    for i in ti.static(range(n)):
        acc[i] = cs * wc[k, i] - sn * ws[k, i] + wg[k, i]
    for j in range(n):
        uj = u[k, j]
        vj = v[k, j]
        for i in ti.static(range(n)):
            acc[i] += P1[op, i, j] * uj + P2[op, i, j] * vj
    for i in ti.static(range(n)):
        for m in ti.static(range(L.N_NL)):
            acc[i] -= carried * H[op, i, m] * fp[m]
        if ti.static(i < L.N_NL):
            xs[i] = acc[i]
    for i in range(n):  # stored at run-time indices (the module doc's caveat)
        ustar[k, i] = acc[i]
    for i in range(L.N_NL):
        uo[i] = u[k, i]
        vo[i] = v[k, i]
    return xs, uo, vo


@ti.func
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def solve_fault_dofs(  # noqa: PLR0913
        k, xs, uo, vo, fp, HNN, par: ti.template(), ipar: ti.template(),
        hist: ti.template()):
    """Newton with backtracking on r(x) = x - xs + HNN g(x) (and the augmented-Lagrangian
    passes). Returns x, g, [F_N, F_T, state, lifted], lambda_N, converged, iterations."""
    tol = par[k, L.P_NEWTON_TOL]
    x = xs - HNN @ fp
    g = fp
    extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)
    lam = hist[k, L.H_LAM]
    converged = 0
    iters = 0
    aug = 0
    while aug <= ipar[k, L.I_AUG]:
        converged = 0
        it = 0
        # A step that does not lower max|r| is halved (plain Newton can cycle across the
        # kinks of the piecewise-linear laws).
        rn_prev = 1e300
        x_prev = x
        dx = ti.Vector([0.0, 0.0, 0.0], dt=F64)
        lam_step = 1.0
        while it < ipar[k, L.I_MAX_IT]:
            # (assign element-wise: tuple unpacking would make new locals)
            gg, J, ex = fault_forces(x, uo, vo, k, par, ipar, hist, lam)
            for c in ti.static(range(L.N_NL)):
                g[c] = gg[c]
            for c in ti.static(range(4)):
                extra[c] = ex[c]
            r = x - xs + HNN @ gg
            it += 1
            rn = ti.max(ti.max(ti.abs(r[0]), ti.abs(r[1])), ti.abs(r[2]))
            if rn <= tol:
                converged = 1
                break
            if rn >= rn_prev and lam_step > L.BACKTRACK_MIN:
                lam_step *= 0.5
                x = x_prev - lam_step * dx
            else:
                jac = ti.Matrix.identity(F64, 3) + HNN @ J
                dx = jac.inverse() @ r
                x_prev = x
                rn_prev = rn
                lam_step = 1.0
                x = x - dx
        iters += it
        # Augmented Lagrangian: raise lambda_N until the penetration is small. Uzawa's
        # update lambda += eps_N g converges by eps_N H_nn / (1 + eps_N H_nn) per pass (3 %
        # here: the step's inertia 4 M / dt^2 dwarfs eps_N); with the step's own contact
        # stiffness 1 / H_nn + eps_N it is exact for the normal DOF alone and takes a pass
        # or two with the coupling. The located step's mean force holds lambda_N over the
        # whole step, so there the correction is halved.
        ni = ipar[k, L.I_N_IDX]
        pen = ti.cast(ipar[k, L.I_N_SIGN], F64) * x[ni] - par[k, L.P_STOP]
        # Both ways: a multiplier carried from the last step that pushes the rotor off the
        # stop (pen < 0 with F_N > 0) is lowered again.
        if extra[0] > 0.0 and ti.abs(pen) > par[k, L.P_AUG_TOL] and aug < ipar[k, L.I_AUG]:
            if ipar[k, L.I_SWITCH] == L.SWITCH_LOCATED:
                lam = ti.max(0.0, 0.5 * (lam + extra[0]) + 0.5 * pen / HNN[ni, ni])
            else:
                lam = ti.max(0.0, extra[0] + pen / HNN[ni, ni])
            aug += 1
        else:
            aug = ipar[k, L.I_AUG] + 1
    if extra[0] <= 0.0:
        lam = 0.0
    return x, g, extra, lam, converged, iters


@ti.func
def correct(k, op, g, dvdx: F64, H: ti.template(), u: ti.template(), v: ti.template(),
            ustar: ti.template()):
    """u_n+1 = u_b - H g, v_n+1 = 2 / dt (u_n+1 - u_n) - v_n; returns q[0:5] at n+1."""
    uout = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0], dt=F64)
    for i in range(H.shape[1]):
        acc_i = ustar[k, i]
        for m in ti.static(range(L.N_NL)):
            acc_i -= H[op, i, m] * g[m]
        v[k, i] = dvdx * (acc_i - u[k, i]) - v[k, i]
        u[k, i] = acc_i
        if i < 5:
            uout[i] = acc_i
    return uout


@ti.func
def accumulate(k, extra, iters, converged, uout, stats: ti.template(), hist: ti.template(),
               acc):
    """Counts over the recorded window (acc = 1); Newton counts always."""
    stats[k, L.S_ALL_STEPS] += 1.0
    stats[k, L.S_NEWTON_ITERS] += ti.cast(iters, F64)
    if converged == 0:
        stats[k, L.S_NEWTON_FAIL] += 1.0
    stats[k, L.S_NEWTON_MAX_IT] = ti.max(stats[k, L.S_NEWTON_MAX_IT], ti.cast(iters, F64))
    if acc == 1:
        stats[k, L.S_STEPS] += 1.0
        if extra[2] > IN_CONTACT:
            stats[k, L.S_CONTACT] += 1.0
            if hist[k, L.H_STATE] < IN_CONTACT:
                stats[k, L.S_IMPACTS] += 1.0
        if extra[2] > STICK:
            stats[k, L.S_STICK] += 1.0
        stats[k, L.S_F_N_MAX] = ti.max(stats[k, L.S_F_N_MAX], extra[0])
        if extra[3] > 0.5:
            stats[k, L.S_LIFT] += 1.0
        elif hist[k, L.H_LIFTED] > 0.5:
            stats[k, L.S_BASE_CONTACTS] += 1.0
        for c in ti.static(range(5)):
            val = uout[L.Q_OUT[c]]
            stats[k, L.S_MIN + c] = ti.min(stats[k, L.S_MIN + c], val)
            stats[k, L.S_MAX + c] = ti.max(stats[k, L.S_MAX + c], val)


@ti.func
def record(k, j, uout, extra, rec: ti.template(), slot):
    rec[slot, j, L.R_RUB_Y] = uout[L.Q_RUB_Y]
    rec[slot, j, L.R_RUB_Z] = uout[L.Q_RUB_Z]
    rec[slot, j, L.R_BRG_Y] = uout[L.Q_BRG_Y]
    rec[slot, j, L.R_BRG_Z] = uout[L.Q_BRG_Z]
    rec[slot, j, L.R_YP] = uout[L.Q_PED]
    rec[slot, j, L.R_F_N] = extra[0]
    rec[slot, j, L.R_F_T] = extra[1]
    rec[slot, j, L.R_STATE] = extra[2]


@ti.kernel
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def revolution(  # noqa: PLR0913
        par: ND2, ipar: IND2, P1: ND3, P2: ND3, H: ND3, wc: ND2, ws: ND2, wg: ND2,
        u: ND2, v: ND2, ustar: ND2, fnl: ND2, hist: ND2, stats: ND2, rec: ND3,
        n: ti.template()):
    """Advance every active variant by one revolution of its own I_STEPS steps (``n``: the
    reduced model's size, one compiled kernel per size)."""
    ti.loop_config(block_dim=1)  # one variant a task, to the next free thread (runtime.py)
    for k in range(u.shape[0]):
        if ipar[k, L.I_ACTIVE] == 1:
            steps = ipar[k, L.I_STEPS]
            dvdx = 2.0 / par[k, L.P_DT]
            acc = ipar[k, L.I_ACC]
            slot = ipar[k, L.I_REC]
            decim = ipar[k, L.I_DECIM]
            op = ipar[k, L.I_OP]
            HNN = ti.Matrix.zero(F64, 3, 3)
            for a in ti.static(range(3)):
                for b in ti.static(range(3)):
                    HNN[a, b] = H[op, a, b]
            fp = ti.Vector([fnl[k, 0], fnl[k, 1], fnl[k, 2]], dt=F64)
            s = 0
            while s < steps:
                xs, uo, vo = predict(k, s, steps, fp, par, ipar, P1, P2, H, wc, ws, wg, u, v,
                                     ustar, n)
                x, g, extra, lam, converged, iters = solve_fault_dofs(k, xs, uo, vo, fp, HNN,
                                                                      par, ipar, hist)
                uout = correct(k, op, g, dvdx, H, u, v, ustar)
                fp = g
                accumulate(k, extra, iters, converged, uout, stats, hist, acc)
                hist[k, L.H_F_T] = extra[1]
                hist[k, L.H_F_N] = extra[0]
                hist[k, L.H_STATE] = extra[2]
                hist[k, L.H_LIFTED] = extra[3]
                hist[k, L.H_LAM] = lam
                if slot >= 0 and (s + 1) % decim == 0:
                    record(k, (s + 1) // decim - 1, uout, extra, rec, slot)
                lim = par[k, L.P_DIV_LIMIT]
                if not (ti.abs(x[0]) < lim and ti.abs(x[1]) < lim and ti.abs(x[2]) < lim):
                    stats[k, L.S_DIVERGED] = 1.0
                    ipar[k, L.I_ACTIVE] = 0
                    s = steps
                s += 1
            for m in ti.static(range(L.N_NL)):
                fnl[k, m] = fp[m]
