"""One revolution of Newmark-beta (average acceleration) with Newton on the fault DOFs.

For every variant k (the parallel loop) and every step n -> n+1 of its revolution:

    u* = P1 u_n + P2 v_n + (cos th_n + cos th_n+1) w_c - (sin th_n + sin th_n+1) w_s + w_g
         - H f_n
    u_n+1 = u* - H f(u_n+1, v_n+1),   v_n+1 = 2 / dt (u_n+1 - u_n) - v_n

with P1 = K_eff^-1 (4 M / dt^2 + 2 C_W / dt - K), P2 = K_eff^-1 4 M / dt, H = K_eff^-1 E_nl,
K_eff = K + 2 C_W / dt + 4 M / dt^2, C_W = C + Omega G (``ensemble.newmark`` builds them).
This is Newmark's average-acceleration step with the acceleration eliminated through the
equilibrium of step n. The fault forces f act on q[0:3] only, so the implicit part is a
3-unknown Newton iteration on r(x) = x - u*[0:3] + H[0:3] f(x) = 0. th_n = 2 pi n / N is the
rotor angle at step n of a revolution of N steps (no phase drift over long runs).
"""

import taichi as ti

from .contact import rub_force
from .layout import (
    BACKTRACK_MIN,
    H_F_N,
    H_F_T,
    H_LAM,
    H_LIFTED,
    H_STATE,
    I_ACC,
    I_ACTIVE,
    I_AUG,
    I_DECIM,
    I_LAW,
    I_MAX_IT,
    I_N_IDX,
    I_N_SIGN,
    I_REC,
    I_RUB,
    I_STEPS,
    I_T_IDX,
    P_AUG_TOL,
    P_BETA_S,
    P_C_B,
    P_C_B1,
    P_C_RUB,
    P_DELTA_1,
    P_DIV_LIMIT,
    P_DT,
    P_EPS_N,
    P_EPS_T,
    P_K_B,
    P_K_B1,
    P_K_B2,
    P_MU,
    P_NEWTON_TOL,
    P_STOP,
    P_SURF,
    Q_B26_Y,
    Q_B26_Z,
    Q_OUT,
    Q_PED,
    Q_RUB_Y,
    Q_RUB_Z,
    R_F_N,
    R_F_T,
    R_STATE,
    R_Y23,
    R_Y26,
    R_YP,
    R_Z23,
    R_Z26,
    S_ALL_STEPS,
    S_BASE_CONTACTS,
    S_CONTACT,
    S_DIVERGED,
    S_F_N_MAX,
    S_IMPACTS,
    S_LIFT,
    S_MAX,
    S_MIN,
    S_NEWTON_FAIL,
    S_NEWTON_ITERS,
    S_NEWTON_MAX_IT,
    S_STEPS,
    S_STICK,
)
from .pedestal import pedestal_force

F64 = ti.f64
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
ND3 = ti.types.ndarray(dtype=F64, ndim=3)
IND2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
TWO_PI = 6.283185307179586


@ti.func
def fault_forces(x, xd, k, par: ti.template(), ipar: ti.template(), hist: ti.template(),
                 x_old_t: F64, y_p_old: F64, dvdx: F64, lam: F64):
    """Fault force f on q[0:3], its Jacobian df/dx (incl. the velocity terms) and extras."""
    f = ti.Vector([0.0, 0.0, 0.0], dt=F64)
    J = ti.Matrix.zero(F64, 3, 3)
    extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)  # F_N, F_T, state, lifted
    if ipar[k, I_RUB] == 1:
        ni = ipar[k, I_N_IDX]
        ti_ = ipar[k, I_T_IDX]
        sg = ti.cast(ipar[k, I_N_SIGN], F64)
        slip = x[ti_] - x_old_t + par[k, P_SURF]
        r = rub_force(sg * x[ni], sg * xd[ni], slip, hist[k, H_F_T], lam, par[k, P_STOP],
                      par[k, P_EPS_N], par[k, P_EPS_T], par[k, P_C_RUB], par[k, P_MU], dvdx)
        # f_nl = +sg F_N on the normal DOF and -F_T on the tangential one.
        f[ni] += sg * r[0]
        f[ti_] -= r[1]
        J[ni, ni] += r[3]
        J[ti_, ni] -= sg * r[4]
        J[ti_, ti_] -= r[5]
        extra[0] = r[0]
        extra[1] = r[1]
        extra[2] = r[2]
    p = pedestal_force(x[2], xd[2], y_p_old, ipar[k, I_LAW], par[k, P_K_B], par[k, P_C_B],
                       par[k, P_K_B1], par[k, P_C_B1], par[k, P_K_B2], par[k, P_DELTA_1],
                       par[k, P_BETA_S])
    f[2] += p[0]
    J[2, 2] += p[1] + p[2] * dvdx
    extra[3] = p[3]
    return f, J, extra


@ti.kernel
def revolution(par: ND2, ipar: IND2, P1: ND3, P2: ND3, H: ND3, wc: ND2, ws: ND2, wg: ND2,
               u: ND2, v: ND2, ustar: ND2, fnl: ND2, hist: ND2, stats: ND2, rec: ND3):
    """Advance every active variant by one revolution of its own I_STEPS steps."""
    n = u.shape[1]
    for k in range(u.shape[0]):
        if ipar[k, I_ACTIVE] == 1:
            steps = ipar[k, I_STEPS]
            dt = par[k, P_DT]
            dvdx = 2.0 / dt
            tol = par[k, P_NEWTON_TOL]
            acc = ipar[k, I_ACC]
            slot = ipar[k, I_REC]
            decim = ipar[k, I_DECIM]
            HNN = ti.Matrix.zero(F64, 3, 3)
            for a in ti.static(range(3)):
                for b in ti.static(range(3)):
                    HNN[a, b] = H[k, a, b]
            # Taichi 1.7 may serve a load with a constant index (u[k, 0]) from before a
            # store with a run-time index (u[k, i]) to the same ndarray: every state array
            # is therefore indexed at run time only, and the fault DOFs travel in locals.
            fp = ti.Vector([fnl[k, 0], fnl[k, 1], fnl[k, 2]], dt=F64)
            s = 0
            while s < steps:
                th0 = TWO_PI * s / steps
                th1 = TWO_PI * (s + 1) / steps
                cs = ti.cos(th0) + ti.cos(th1)
                sn = ti.sin(th0) + ti.sin(th1)
                xs = ti.Vector([0.0, 0.0, 0.0], dt=F64)
                uo = ti.Vector([0.0, 0.0, 0.0], dt=F64)
                vo = ti.Vector([0.0, 0.0, 0.0], dt=F64)
                for i in range(n):
                    acc_i = cs * wc[k, i] - sn * ws[k, i] + wg[k, i]
                    for j in range(n):
                        acc_i += P1[k, i, j] * u[k, j] + P2[k, i, j] * v[k, j]
                    for m in ti.static(range(3)):
                        acc_i -= H[k, i, m] * fp[m]
                    ustar[k, i] = acc_i
                    if i < 3:
                        xs[i] = acc_i
                        uo[i] = u[k, i]
                        vo[i] = v[k, i]
                x_old_t = uo[ipar[k, I_T_IDX]]
                x = xs - HNN @ fp
                f = fp
                extra = ti.Vector([0.0, 0.0, 1.0, 0.0], dt=F64)
                lam = hist[k, H_LAM]
                converged = 0
                iters = 0
                aug = 0
                while aug <= ipar[k, I_AUG]:
                    converged = 0
                    it = 0
                    # Newton with backtracking: a step that does not lower max|r| is halved
                    # (plain Newton can cycle across the kinks of the piecewise-linear laws).
                    rn_prev = 1e300
                    x_prev = x
                    dx = ti.Vector([0.0, 0.0, 0.0], dt=F64)
                    lam_step = 1.0
                    while it < ipar[k, I_MAX_IT]:
                        xd = dvdx * (x - uo) - vo
                        # (assign element-wise: tuple unpacking would make new locals)
                        ff, J, ex = fault_forces(x, xd, k, par, ipar, hist, x_old_t, uo[2], dvdx,
                                                  lam)
                        for c in ti.static(range(3)):
                            f[c] = ff[c]
                        for c in ti.static(range(4)):
                            extra[c] = ex[c]
                        r = x - xs + HNN @ ff
                        it += 1
                        rn = ti.max(ti.max(ti.abs(r[0]), ti.abs(r[1])), ti.abs(r[2]))
                        if rn <= tol:
                            converged = 1
                            break
                        if rn >= rn_prev and lam_step > BACKTRACK_MIN:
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
                    # Augmented Lagrangian: raise lambda_N until the penetration is small.
                    # Uzawa's update lambda += eps_N g converges by eps_N H_nn / (1 + eps_N
                    # H_nn) per pass (3 % here: the step's inertia 4 M / dt^2 dwarfs eps_N);
                    # with the step's own contact stiffness 1 / H_nn + eps_N it is exact for
                    # the normal DOF alone and takes a pass or two with the coupling.
                    ni = ipar[k, I_N_IDX]
                    pen = ti.cast(ipar[k, I_N_SIGN], F64) * x[ni] - par[k, P_STOP]
                    # Both ways: a multiplier carried from the last step that pushes the rotor
                    # off the stop (pen < 0 with F_N > 0) is lowered again.
                    if (extra[0] > 0.0 and ti.abs(pen) > par[k, P_AUG_TOL]
                            and aug < ipar[k, I_AUG]):
                        lam = ti.max(0.0, extra[0] + pen / HNN[ni, ni])
                        aug += 1
                    else:
                        aug = ipar[k, I_AUG] + 1
                if extra[0] <= 0.0:
                    lam = 0.0
                # Update the state with the converged fault force.
                uout = ti.Vector([0.0, 0.0, 0.0, 0.0, 0.0], dt=F64)
                for i in range(n):
                    acc_i = ustar[k, i]
                    for m in ti.static(range(3)):
                        acc_i -= H[k, i, m] * f[m]
                    v[k, i] = dvdx * (acc_i - u[k, i]) - v[k, i]
                    u[k, i] = acc_i
                    if i < 5:
                        uout[i] = acc_i
                fp = f
                stats[k, S_ALL_STEPS] += 1.0
                stats[k, S_NEWTON_ITERS] += ti.cast(iters, F64)
                if converged == 0:
                    stats[k, S_NEWTON_FAIL] += 1.0
                stats[k, S_NEWTON_MAX_IT] = ti.max(stats[k, S_NEWTON_MAX_IT],
                                                   ti.cast(iters, F64))
                if acc == 1:
                    stats[k, S_STEPS] += 1.0
                    if extra[2] > 1.5:
                        stats[k, S_CONTACT] += 1.0
                        if hist[k, H_STATE] < 1.5:
                            stats[k, S_IMPACTS] += 1.0
                    if extra[2] > 2.5:
                        stats[k, S_STICK] += 1.0
                    stats[k, S_F_N_MAX] = ti.max(stats[k, S_F_N_MAX], extra[0])
                    if extra[3] > 0.5:
                        stats[k, S_LIFT] += 1.0
                    elif hist[k, H_LIFTED] > 0.5:
                        stats[k, S_BASE_CONTACTS] += 1.0
                    for c in ti.static(range(5)):
                        val = uout[Q_OUT[c]]
                        stats[k, S_MIN + c] = ti.min(stats[k, S_MIN + c], val)
                        stats[k, S_MAX + c] = ti.max(stats[k, S_MAX + c], val)
                hist[k, H_F_T] = extra[1]
                hist[k, H_F_N] = extra[0]
                hist[k, H_STATE] = extra[2]
                hist[k, H_LIFTED] = extra[3]
                hist[k, H_LAM] = lam
                if slot >= 0 and (s + 1) % decim == 0:
                    j = (s + 1) // decim - 1
                    rec[slot, j, R_Y23] = uout[Q_RUB_Y]
                    rec[slot, j, R_Z23] = uout[Q_RUB_Z]
                    rec[slot, j, R_Y26] = uout[Q_B26_Y]
                    rec[slot, j, R_Z26] = uout[Q_B26_Z]
                    rec[slot, j, R_YP] = uout[Q_PED]
                    rec[slot, j, R_F_N] = extra[0]
                    rec[slot, j, R_F_T] = extra[1]
                    rec[slot, j, R_STATE] = extra[2]
                lim = par[k, P_DIV_LIMIT]
                if not (ti.abs(x[0]) < lim and ti.abs(x[1]) < lim and ti.abs(x[2]) < lim):
                    stats[k, S_DIVERGED] = 1.0
                    ipar[k, I_ACTIVE] = 0
                    s = steps
                s += 1
            for m in ti.static(range(3)):
                fnl[k, m] = fp[m]
