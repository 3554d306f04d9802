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

Every fault of ``ensemble.faults.FAULTS`` adds its own part of g (``located_ti`` or
``endpoint_ti`` of its module), counts (``accumulate_ti``) and history (``carry_ti``); this
module knows no fault by name. The fault forces act on the fault DOFs q[0:N_NL] only
(``ensemble.kernels.layout``: the DOFs the faults declare, 3 for the rub and the pedestal),
so the implicit part is an N_NL-unknown Newton iteration on r(x) = x - u_b[0:N_NL] +
H[0:N_NL] g(x) = 0, started from g
extrapolated from the last three steps' (``fnl``, ``solve_fault_dofs``). th_n = 2 pi n / N is
the rotor angle at step n of a revolution of N steps (no phase drift over long runs).

Taichi 1.7 may serve a load with a constant index (u[k, 0]) from before a store with a
run-time index (u[k, i]) to the same ndarray: u, v and fnl are therefore read and written
at run-time indices only, once per revolution run, and the state travels in locals in
between. The scratch rows ``work`` (``advance``) are written at constant indices and read
at run-time ones, never the other way round. A variant's rows of par, ipar, hist and stats
are read into locals at the start of ``advance`` (constant indices) and hist and stats
written back at its end: the Newton solve and the fault laws read them at every iteration,
and from locals that costs no address arithmetic (the same bits).

The rows of the arrays a step writes (u, v, hist, stats) are padded to whole cache
lines (``ensemble.engine.batch.padded``): two threads stepping neighbouring variants would otherwise
write to one line, and its traffic between the cores costs more than the second core gives.
"""

import functools

import taichi as ti

from ensemble.faults import MULTIPLIER

from . import layout as L
from .operators import lanes
from .rotor_angle import angle

F64 = ti.f64
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
ND3 = ti.types.ndarray(dtype=F64, ndim=3)
IND2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
P, IP, S = L.PAR, L.IPAR, L.STATS


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def fault_forces(lay: ti.template(), x, xo, vo, ang, par_k: ti.template(), ipar_k: ti.template(),  # noqa: PLR0913
                 hist_k: ti.template(), lam: F64):
    """g(x) of the module doc on the fault DOFs q[0:N_NL] (every fault of
    ``ensemble.faults.FAULTS`` adds its own, in registry order), dg/dx, and the faults'
    extras at the step's end (lay.EXTRA). ang: the rotor angle at the step's start and end,
    (cos th_n, sin th_n, cos th_n+1, sin th_n+1); par_k, ipar_k, hist_k: the variant's rows
    of par, ipar and hist, local vectors (``advance``)."""
    g = ti.Vector.zero(F64, lay.N_NL)
    J = ti.Matrix.zero(F64, lay.N_NL, lay.N_NL)
    extra = ti.Vector(lay.EXTRA_START, dt=F64)
    if ipar_k[IP.switch] == lay.SWITCH_LOCATED:
        for f in ti.static(lay.FAULTS):
            g, J, extra = f.located_ti(x, xo, vo, ang, lam, g, J, extra, par_k, ipar_k,
                                       hist_k, lay)
    else:
        for f in ti.static(lay.FAULTS):
            g, J, extra = f.endpoint_ti(x, xo, vo, ang, lam, g, J, extra, par_k, ipar_k,
                                        hist_k, lay)
    return g, J, extra


@ti.func
def newton_step(lay: ti.template(), jac, r):
    """dx with jac dx = r on the N_NL fault DOFs: Taichi's inverse, which it writes out for
    up to 4 x 4 (the rub and the pedestal: 3); above, Gaussian elimination with partial
    pivoting, unrolled (every index a compile-time constant: a pivot row is brought up by
    conditional swaps, never read at a run-time index)."""
    dx = r
    if ti.static(lay.N_NL <= 4):
        dx = jac.inverse() @ r
    else:
        a = jac
        b = r
        for c in ti.static(range(lay.N_NL)):
            for i in ti.static(range(c + 1, lay.N_NL)):
                if ti.abs(a[i, c]) > ti.abs(a[c, c]):
                    for j in ti.static(range(c, lay.N_NL)):
                        swap = a[c, j]
                        a[c, j] = a[i, j]
                        a[i, j] = swap
                    swap_b = b[c]
                    b[c] = b[i]
                    b[i] = swap_b
            for i in ti.static(range(c + 1, lay.N_NL)):
                m = a[i, c] / a[c, c]
                for j in ti.static(range(c + 1, lay.N_NL)):
                    a[i, j] -= m * a[c, j]
                b[i] -= m * b[c]
        for c in ti.static(range(lay.N_NL - 1, -1, -1)):
            acc = b[c]
            for j in ti.static(range(c + 1, lay.N_NL)):
                acc -= a[c, j] * dx[j]
            dx[c] = acc / a[c, c]
    return dx


@ti.func
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def predict(lay: ti.template(),   # noqa: PLR0913
        k, op, cs: F64, sn: F64, carried: F64, fp, q, qd, xo, vo, P1c: ti.template(),
        P2c: ti.template(), Hc: ti.template(), wc: ti.template(), ws: ti.template(),
        wg: ti.template()):
    """u_b of the module doc from the state q = u_n, qd = v_n (vectors of lanes(n), zero
    past n, as the operators' columns: ``ensemble.kernels.operators``), whose fault DOFs are read
    from xo = u_n[0:3], vo = v_n[0:3] (the same numbers, carried beside them: see
    ``advance``); cs, sn: cos th_n + cos th_n+1 and sin th_n + sin th_n+1; carried: 1 with
    the endpoint treatment (f_n = fp acts), else 0.

    The operators come by columns (``P1c[op, j]`` is column j of P1, a vector of n), so the
    product is a sum of n column vectors: its n rows advance side by side in SIMD lanes,
    and each row still adds its terms in the order j = 0 .. n - 1, the order of a row-by-row
    product, so the result is the same bit for bit."""
    ub = cs * wc[k] - sn * ws[k] + wg[k]
    for j in ti.static(range(P1c.shape[1])):  # the n columns
        if ti.static(j < lay.N_NL):
            ub += P1c[op, j] * xo[j] + P2c[op, j] * vo[j]
        else:
            ub += P1c[op, j] * q[j] + P2c[op, j] * qd[j]
    if carried != 0.0:  # (the default, located treatment skips 0 x H f_n: the same u_b)
        for m in ti.static(range(lay.N_NL)):
            ub -= carried * Hc[op, m] * fp[m]
    return ub


@ti.func
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def solve_fault_dofs(lay: ti.template(),   # noqa: PLR0913
        xs, uo, vo, ang, guess, HNN, par_k: ti.template(), ipar_k: ti.template(),
        hist_k: ti.template()):
    """Newton with backtracking on r(x) = x - xs + HNN g(x), repeated for the
    augmented-Lagrangian passes of ``ensemble.faults.MULTIPLIER``, from x = xs - HNN guess.
    Returns x, g, the extras, lambda_N, converged, iterations.

    guess: g_n+1 extrapolated from the last three steps' (``advance``). The step's forces
    vary smoothly between the laws' switches, and there the quadratic extrapolation is good
    to O(dt^3): more steps end at the first evaluation than from g_n alone (the results'
    ``newton_iters_mean`` counts them). The start is accepted only within FIRST_TOL x tol
    (``ensemble.kernels.layout``): a root found by a Newton step is good to rounding between the
    laws' switches (they are piecewise linear), and a start taken within tol itself would
    leave up to tol (1e-12 m) of noise in every step, enough that a P1 orbit's
    once-a-revolution points no longer repeat to 1e-6 of its size
    (``tests/test_probe_windows.py`` saw that)."""
    tol = par_k[P.newton_tol]
    x = xs - HNN @ guess
    g = guess
    extra = ti.Vector(lay.EXTRA_START, dt=F64)
    lam = hist_k[lay.HIST.lam]
    passes = MULTIPLIER.passes_ti(ipar_k, lay)
    converged = 0
    iters = 0
    aug = 0
    while aug <= passes:
        converged = 0
        it = 0
        # A step that does not lower max|r| is halved (plain Newton can cycle across the
        # kinks of the piecewise-linear laws).
        rn_prev = 1e300
        x_prev = x
        dx = ti.Vector.zero(F64, lay.N_NL)
        lam_step = 1.0
        while it < ipar_k[IP.max_it]:
            # (assign element-wise: tuple unpacking would make new locals)
            gg, J, ex = fault_forces(lay, x, uo, vo, ang, par_k, ipar_k, hist_k, lam)
            for c in ti.static(range(lay.N_NL)):
                g[c] = gg[c]
            for c in ti.static(range(lay.EXTRA.n)):
                extra[c] = ex[c]
            r = x - xs + HNN @ gg
            it += 1
            rn = ti.abs(r[0])  # max |r|
            for c in ti.static(range(1, lay.N_NL)):
                rn = ti.max(rn, ti.abs(r[c]))
            if rn <= (tol if it > 1 else lay.FIRST_TOL * tol):
                converged = 1
                break
            if rn >= rn_prev and lam_step > lay.BACKTRACK_MIN:
                lam_step *= 0.5
                x = x_prev - lam_step * dx
            else:
                jac = ti.Matrix.identity(F64, lay.N_NL) + HNN @ J
                dx = newton_step(lay, jac, r)
                x_prev = x
                rn_prev = rn
                lam_step = 1.0
                x = x - dx
        iters += it
        new_lam, again = MULTIPLIER.augment_ti(x, extra, lam, aug, HNN, par_k, ipar_k, lay)
        lam = new_lam
        if again == 1:
            aug += 1
        else:
            aug = passes + 1
    lam = MULTIPLIER.release_ti(extra, lam, lay)
    return x, g, extra, lam, converged, iters


@ti.func
def correct(lay: ti.template(), op, ub, g, q, qd, dvdx: F64, Hc: ti.template()):
    """u_n+1 = u_b - H g and v_n+1 = 2 / dt (u_n+1 - u_n) - v_n (q = u_n, qd = v_n)."""
    unew = ub
    for m in ti.static(range(lay.N_NL)):
        unew -= Hc[op, m] * g[m]
    return unew, dvdx * (unew - q) - qd


@ti.func
def load_state(lay: ti.template(), k, u: ti.template(), v: ti.template(),  # noqa: PLR0913
               n: ti.template(), width: ti.template()):
    """Variant k's u_n, v_n as vectors of ``width`` (lanes(n), zero past n), and its fault
    DOFs' xo = u_n[0:3], vo = v_n[0:3]: the state travels in locals through a launch
    (whole-vector arithmetic), read from and written back to u, v at run-time indices."""
    q = ti.Vector.zero(F64, width)
    qd = ti.Vector.zero(F64, width)
    for i in range(n):
        q[i] = u[k, i]
        qd[i] = v[k, i]
    xo = ti.Vector.zero(F64, lay.N_NL)
    vo = ti.Vector.zero(F64, lay.N_NL)
    for m in range(lay.N_NL):
        xo[m] = u[k, m]
        vo[m] = v[k, m]
    return q, qd, xo, vo


@ti.func
def load_forces(lay: ti.template(), k, fnl: ti.template()):
    """Variant k's g of the last three steps (``lay.FNL``: g_n, g_n-1, g_n-2), read at run-time
    indices, as every access to u, v and fnl here."""
    fp = ti.Vector.zero(F64, lay.N_NL)
    fp1 = ti.Vector.zero(F64, lay.N_NL)
    fp2 = ti.Vector.zero(F64, lay.N_NL)
    for m in range(lay.N_NL):
        fp[m] = fnl[k, lay.FNL.g + m]
        fp1[m] = fnl[k, lay.FNL.g1 + m]
        fp2[m] = fnl[k, lay.FNL.g2 + m]
    return fp, fp1, fp2


@ti.func
def store_forces(lay: ti.template(), k, fnl: ti.template(), fp, fp1, fp2):
    """``load_forces``'s inverse, at the end of a launch."""
    for m in range(lay.N_NL):
        fnl[k, lay.FNL.g + m] = fp[m]
        fnl[k, lay.FNL.g1 + m] = fp1[m]
        fnl[k, lay.FNL.g2 + m] = fp2[m]


@ti.func
def fault_rows_through(lay: ti.template(), work: ti.template(), k, ub):
    """u_b[0:3], by way of variant k's scratch row: u_b stored whole, its fault rows read
    back at run-time indices (why: ``advance``)."""
    for i in ti.static(range(ub.n)):
        work[k][i] = ub[i]
    xs = ti.Vector.zero(F64, lay.N_NL)
    for m in range(lay.N_NL):
        xs[m] = work[k][m]
    return xs


@ti.func
def fault_rows(lay: ti.template(), xs, g, HNN):
    """u_n+1[0:3] = u_b[0:3] - H[0:3] g: ``correct``'s fault rows, term by term in its order
    (so the same numbers), from xs = u_b[0:3] and HNN = H[0:3]."""
    xn = xs
    for m in ti.static(range(lay.N_NL)):
        for a in ti.static(range(lay.N_NL)):
            xn[a] -= HNN[a, m] * g[m]
    return xn


@ti.func
def accumulate(lay: ti.template(), extra, iters, converged, uout,  # noqa: PLR0913
               stats: ti.template(), hist: ti.template(), acc):
    """The engine's counts (Newton: always) and, over the recorded window (acc = 1), the
    output DOFs' range and every fault's counts; stats, hist: the variant's rows (locals)."""
    stats[S.all_steps] += 1.0
    stats[S.newton_iters] += ti.cast(iters, F64)
    if converged == 0:
        stats[S.newton_fail] += 1.0
    stats[S.newton_max_it] = ti.max(stats[S.newton_max_it], ti.cast(iters, F64))
    if acc == 1:
        stats[S.steps] += 1.0
        for f in ti.static(lay.FAULTS):
            f.accumulate_ti(extra, stats, hist, lay)
        for c in ti.static(range(lay.N_OUT)):
            val = uout[lay.Q_OUT[c]]
            stats[S.min + c] = ti.min(stats[S.min + c], val)
            stats[S.max + c] = ti.max(stats[S.max + c], val)


@ti.func
def carry(lay: ti.template(), extra, lam: F64, hist: ti.template()):
    """Each fault's history for the next step (hist: the variant's row)."""
    for f in ti.static(lay.FAULTS):
        f.carry_ti(extra, lam, hist, lay)


@ti.func
def record(lay: ti.template(), j, uout, extra, rec: ti.template(), slot):
    """Sample j of the revolution's history: the output DOFs, then the faults' RECORD."""
    for c in ti.static(range(lay.N_OUT)):
        rec[slot, j, c] = uout[lay.Q_OUT[c]]
    for c in ti.static(range(len(lay.RECORD_EXTRA))):
        rec[slot, j, lay.N_OUT + c] = extra[lay.RECORD_EXTRA[c]]


@ti.func
def physical_dofs(lay: ti.template(), xn, q):
    """q[0:N_PHYS], the physical DOFs (the outputs among them), with the fault DOFs taken
    from xn (the same numbers as q's: ``advance``)."""
    uout = ti.Vector.zero(F64, lay.N_PHYS)
    for i in ti.static(range(lay.N_PHYS)):
        if ti.static(i < lay.N_NL):
            uout[i] = xn[i]
        else:
            uout[i] = q[i]
    return uout


@ti.func
def diverged(lay: ti.template(), x, lim: F64) -> ti.i32:
    """1 if a fault DOF has left |q| < lim (m): the variant is stopped and flagged."""
    out = 0
    for m in ti.static(range(lay.N_NL)):
        if not ti.abs(x[m]) < lim:  # (not <: a NaN diverges too)
            out = 1
    return out


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def advance(  # noqa: PLR0913
        lay: ti.template(),
        k, revs, par: ti.template(), ipar: ti.template(), P1c: ti.template(),
        P2c: ti.template(), Hc: ti.template(), wc: ti.template(), ws: ti.template(),
        wg: ti.template(), table: ti.template(), u: ti.template(), v: ti.template(),
        fnl: ti.template(), hist: ti.template(), stats: ti.template(), rec: ti.template(),
        work: ti.template(), n: ti.template()):
    """Variant k, ``revs`` revolutions of its own IPAR.steps steps: predict, solve the fault
    DOFs, correct, count, carry the faults' history, record; a diverged variant is stopped
    (IPAR.active = 0) and flagged.

    The fault DOFs u_n[0:3], v_n[0:3] travel twice: in the state vectors q, qd, and as
    their own N_NL-vectors xo, vo (updated with the same operations, so the same numbers),
    which the Newton solve, the counts and the predictor's first columns read; u_b's fault
    rows are read back through ``work[k]`` (memory, at run-time indices). No lane of q, qd
    or u_b is then taken out of its vector on its own, and LLVM's SLP vectoriser, which
    builds the vector code from Taichi's scalars, keeps every column of the predictor in
    whole AVX2 registers (5 multiplies and 5 adds per column at n = 19): taking lanes 0-2
    out of the vector makes it split the first register into 1 + 2 + 1 lanes, 7 multiplies
    and 7 adds a column. The same bits either way."""
    # (read from the arrays, not from the rows par_k, ipar_k below: the same numbers, and
    # the register allocation does better with these out of the rows)
    steps = ipar[k, IP.steps]
    dvdx = 2.0 / par[k, P.dt]
    acc = ipar[k, IP.acc]
    slot = ipar[k, IP.rec]
    decim = ipar[k, IP.decim]
    op = ipar[k, IP.op]
    angles = ipar[k, IP.angles]
    HNN = ti.Matrix.zero(F64, lay.N_NL, lay.N_NL)
    for a in ti.static(range(lay.N_NL)):
        for b in ti.static(range(lay.N_NL)):
            HNN[a, b] = Hc[op, b][a]
    fp, fp1, fp2 = load_forces(lay, k, fnl)
    carried = 1.0 if ipar[k, IP.switch] == lay.SWITCH_ENDPOINT else 0.0
    q, qd, xo, vo = load_state(lay, k, u, v, n, P1c.n)
    # Its rows of par and ipar in locals, for the Newton solve and the fault laws (read
    # there at every iteration: from registers and the stack, not through the arrays)
    par_k = ti.Vector([par[k, c] for c in ti.static(range(P.n))], dt=F64)
    ipar_k = ti.Vector([ipar[k, c] for c in ti.static(range(IP.n))], dt=ti.i32)
    # and its rows of hist and stats, which every step reads and writes, written back at
    # the end (constant indices: nothing here writes them at run-time ones)
    hist_k = ti.Vector([hist[k, c] for c in ti.static(range(lay.HIST.n))], dt=F64)
    stats_k = ti.Vector([stats[k, c] for c in ti.static(range(S.n))], dt=F64)
    rev = 0
    while rev < revs:
        s = 0
        c0 = 1.0  # cos th_0, th_0 = 0
        s0 = 0.0  # sin th_0
        while s < steps:
            # th_n+1's cos and sin are th_n's at the next step (the same number:
            # 2 pi (s + 1) / N either way), so each step takes one pair, from the table
            # (ensemble.kernels.rotor_angle) where the variant's N is in it
            c1 = 0.0
            s1 = 0.0
            if angles >= 0:
                c1 = table[angles + s, 0]
                s1 = table[angles + s, 1]
            else:
                c1, s1 = angle(s, steps)
            ub = predict(lay, k, op, c0 + c1, s0 + s1, carried, fp, q, qd, xo, vo, P1c, P2c,
                         Hc, wc, ws, wg)
            xs = fault_rows_through(lay, work, k, ub)
            ang = ti.Vector([c0, s0, c1, s1], dt=F64)  # th_n, th_n+1
            c0 = c1
            s0 = s1
            x, g, extra, lam, converged, iters = solve_fault_dofs(
                lay, xs, xo, vo, ang, 3.0 * fp - 3.0 * fp1 + fp2, HNN, par_k, ipar_k, hist_k)
            q, qd = correct(lay, op, ub, g, q, qd, dvdx, Hc)
            xn = fault_rows(lay, xs, g, HNN)  # = q[0:3], the same operations
            vo = dvdx * (xn - xo) - vo  # = qd[0:3]
            xo = xn
            uout = physical_dofs(lay, xn, q)
            fp2 = fp1
            fp1 = fp
            fp = g
            accumulate(lay, extra, iters, converged, uout, stats_k, hist_k, acc)
            carry(lay, extra, lam, hist_k)
            if slot >= 0 and (s + 1) % decim == 0:
                record(lay, (s + 1) // decim - 1, uout, extra, rec, slot)
            if diverged(lay, x, par_k[P.div_limit]) == 1:
                stats_k[S.diverged] = 1.0
                ipar[k, IP.active] = 0
                s = steps
                rev = revs
            s += 1
        rev += 1
    for i in range(n):
        u[k, i] = q[i]
        v[k, i] = qd[i]
    store_forces(lay, k, fnl, fp, fp1, fp2)
    for c in ti.static(range(lay.HIST.n)):
        hist[k, c] = hist_k[c]
    for c in ti.static(range(S.n)):
        stats[k, c] = stats_k[c]


@ti.func
def renormalise_twin(lay: ti.template(), k, t, ok_start, d0: F64,  # noqa: PLR0913
                     par: ti.template(), u: ti.template(),
                     v: ti.template(), fnl: ti.template(), hist: ti.template(),
                     stats: ti.template(), n: ti.template()):
    """Twin t of variant k pulled back to the separation d0 (``ensemble.engine.driver.
    Ensemble._renormalise_twins``, the same operations in the same order, so the same bits):
    d = sqrt(sum (u_t - u_k)^2 + sum ((v_t - v_k) / Omega)^2) over the output DOFs, and
    u_t = u_k + (u_t - u_k) f, the same for v, the carried fault forces and the faults'
    TWIN_SCALED history, with f = d0 / d where both ran (ok_start) and neither diverged,
    else f = 1. Returns d (m)."""
    omega = par[k, P.omega]
    out = ti.Vector(lay.Q_OUT, dt=ti.i32)  # the output DOFs, read at run-time indices
    s_u = 0.0
    s_v = 0.0
    for c in range(lay.N_OUT):
        du = u[t, out[c]] - u[k, out[c]]
        s_u += du * du
    for c in range(lay.N_OUT):
        dv = (v[t, out[c]] - v[k, out[c]]) / omega
        s_v += dv * dv
    d = ti.sqrt(s_u + s_v)
    fac = 1.0
    calm = stats[k, S.diverged] == 0.0 and stats[t, S.diverged] == 0.0
    if ok_start == 1 and calm and d > 0.0 and d < ti.math.inf:
        fac = d0 / d
    for i in range(n):
        u[t, i] = u[k, i] + (u[t, i] - u[k, i]) * fac
        v[t, i] = v[k, i] + (v[t, i] - v[k, i]) * fac
    for m in range(lay.FNL.n):
        fnl[t, m] = fnl[k, m] + (fnl[t, m] - fnl[k, m]) * fac
    for c in ti.static(lay.TWIN_SCALED):
        hist[t, c] = hist[k, c] + (hist[t, c] - hist[k, c]) * fac
    return d


def work_width(n: int) -> int:
    """Float64 columns of the kernel's scratch rows for n DOFs: u_b's lanes(n), rounded up
    to whole 64-byte cache lines, so two threads never write to one line."""
    return 8 * -(-lanes(n) // 8)


@functools.cache
def revolution(n: int, lay: L.DofLayout = L.DEFAULT):
    """The kernel ``revolution`` for a reduced model of n DOFs whose faults act where
    ``lay`` says (compiled once per size, layout and operator fields: its operators and
    load vectors are vectors of lanes(n))."""
    vec = ti.types.ndarray(dtype=ti.types.vector(lanes(n), F64), ndim=1)  # (V,) per variant
    row = ti.types.ndarray(dtype=ti.types.vector(work_width(n), F64), ndim=1)  # (V,) scratch

    @ti.kernel
    # Many arguments on purpose: Taichi kernels take their arrays one by one.
    def revolution(  # noqa: PLR0913
            par: ND2, ipar: IND2, P1c: ti.template(), P2c: ti.template(), Hc: ti.template(),
            wc: vec, ws: vec, wg: vec, table: ND2,
            u: ND2, v: ND2, fnl: ND2, hist: ND2, stats: ND2, rec: ND3, work: row,
            twins: ti.i32, d0: F64):
        """Advance every active variant by its IPAR.revs revolutions (``advance``). P1c,
        P2c, Hc: the shared operators by columns, in fields (``ensemble.kernels.operators``); wc,
        ws, wg: each variant's load vectors (padded as the columns); table: the rotor
        angle's cos and sin (``ensemble.kernels.rotor_angle``); work: a scratch row per variant
        (``work_width``), written and read within a step. The driver asks a
        variant for more than one revolution only where nothing of it is recorded or
        sampled in between (its transient), so a variant need not wait on Python for
        each of those revolutions while others sample theirs.

        ``twins`` > 0: rows twins ... 2 twins - 1 are the perturbed twins of rows 0 ...
        twins - 1; a variant and its twin then advance together, a revolution at a time,
        and the twin is pulled back to the separation d0 after every revolution but the
        launch's last (the driver does that one, with the exponent's logarithm); a twin
        stops with its variant, from the next revolution on, as the driver stops it."""
        ti.loop_config(block_dim=1)  # one variant a task, to the next free thread (runtime.py)
        for k in range(u.shape[0] - twins):
            revs = ipar[k, IP.revs]  # a twin's are its variant's
            members = 1 if twins == 0 else 2  # the variant, and its twin t = k + twins
            per_call = revs if twins == 0 else 1  # with a twin: a revolution at a time
            t = k + twins
            rev = 0
            while rev < revs:
                main_on = ipar[k, IP.active]
                twin_on = ipar[t, IP.active] * main_on
                # one call site of advance (a loop, not two calls: each call is inlined,
                # and the compile time and memory go with the step's copies)
                for j in range(members):
                    on = main_on if j == 0 else twin_on
                    if on == 1:
                        advance(lay, k + j * twins, per_call, par, ipar, P1c, P2c, Hc, wc, ws, wg,
                                table, u, v, fnl, hist, stats, rec, work, n)
                if twins > 0 and rev < revs - 1:
                    renormalise_twin(lay, k, t, twin_on, d0, par, u, v, fnl, hist, stats, n)
                rev += per_call

    return revolution
