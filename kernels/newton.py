"""The Newton solve of a step on the fault DOFs, for every lane of a kernel thread.

The implicit part of the step of ``ensemble.kernels.newmark`` is an N_NL-unknown Newton
iteration on r(x) = x - u_b[0:N_NL] + H[0:N_NL] g(x) = 0 (x = u_n+1[0:N_NL], g the fault
forces' impulse over the step, twice their mean), with backtracking and the
augmented-Lagrangian passes of ``ensemble.faults.MULTIPLIER``. Every fault of the layout
adds its own part of g and of its Jacobian (``fault_forces``); the linear solve is written
out over N_NL (``newton_step``). The lanes' solves interleave round by round
(``solve_fault_dofs``).
"""

import taichi as ti

from ensemble.faults import MULTIPLIER

from . import layout as L

F64 = ti.f64
P, IP = L.PAR, L.IPAR


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def fault_forces(lay: ti.template(), located: ti.template(), x, xo, vo, ang,  # noqa: PLR0913
                 par_k: ti.template(), ipar_k: ti.template(), hist_k: ti.template(), lam: F64):
    """g(x) of the module doc on the fault DOFs q[0:N_NL] (every fault of
    ``ensemble.faults.FAULTS`` adds its own, in registry order), dg/dx, and the faults'
    extras at the step's end (lay.EXTRA). ang: the rotor angle at the step's start and end,
    (cos th_n, sin th_n, cos th_n+1, sin th_n+1); par_k, ipar_k, hist_k: the variant's rows
    of par, ipar and hist, local vectors (``advance``); located: the laws' located switches
    (``SWITCH_LOCATED``), else their values at the step's end (a kernel compiles one)."""
    g = ti.Vector.zero(F64, lay.N_NL)
    J = ti.Matrix.zero(F64, lay.N_NL, lay.N_NL)
    extra = ti.Vector(lay.EXTRA_START, dt=F64)
    if ti.static(located):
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
def solve_fault_dofs(lay: ti.template(), sc: ti.template(), k: ti.template(),
                     st: ti.template(), w: ti.template()):
    """For every lane l still stepping (st["run"][l] = 1): Newton with backtracking on
    r(x) = x - xs + HNN g(x), xs = w["xs"][l] (u_b's fault rows), HNN = k["HNN"][l],
    repeated for the augmented-Lagrangian passes of ``ensemble.faults.MULTIPLIER``, from
    x = xs - HNN guess. Writes the lane's w["x"], w["g"], w["extra"] (the extras),
    w["lam"] (lambda_N), w["converged"], w["iters"]. k, st, w: the lanes' constants,
    state and step (``advance``).

    The lanes' solves are independent and interleaved: each round takes one Newton
    iteration (or the end of a pass) of every lane still open, so that one lane's latency
    chain of law evaluation and N_NL x N_NL solve may overlap the others'. A lane's
    sequence of operations is the one it has alone (a closed lane is skipped, not
    stepped), so a variant gives the same bits in any lane.

    guess: g_n+1 extrapolated from the last three steps' (``advance``). The step's forces
    vary smoothly between the laws' switches, and there the quadratic extrapolation is good
    to O(dt^3): more steps end at the first evaluation than from g_n alone (the results'
    ``newton_iters_mean`` counts them). The start is accepted only within FIRST_TOL x tol
    (``ensemble.kernels.layout``): a root found by a Newton step is good to rounding between
    the laws' switches (they are piecewise linear), and a start taken within tol itself
    would leave up to tol (1e-12 m) of noise in every step, enough that a P1 orbit's
    once-a-revolution points no longer repeat to 1e-6 of its size
    (``tests/test_probe_windows.py`` saw that)."""
    N = ti.static(lay.N_NL)
    lanes = ti.static(sc.lanes)
    # each lane's pass: its iteration count, the backtracking's last point, step and
    # residual, whether it is still open
    nw = {"it": [0 for _ in ti.static(range(lanes))],
          "aug": [0 for _ in ti.static(range(lanes))],
          "rn_prev": [1e300 for _ in ti.static(range(lanes))],
          "lam_step": [1.0 for _ in ti.static(range(lanes))],
          "x_prev": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "dx": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "open": [0 for _ in ti.static(range(lanes))]}
    for l in ti.static(range(lanes)):
        w["x"][l] = w["xs"][l] - k["HNN"][l] @ w["guess"][l]
        w["g"][l] = w["guess"][l]
        w["extra"][l] = ti.Vector(lay.EXTRA_START, dt=F64)
        w["lam"][l] = st["hist"][l][lay.HIST.lam]
        w["converged"][l] = 0
        w["iters"][l] = 0
        nw["x_prev"][l] = w["x"][l]
        nw["open"][l] = st["run"][l]
    busy = 1
    while busy == 1:
        busy = 0
        for l in ti.static(range(lanes)):
            if nw["open"][l] == 1:
                ended = 1
                if nw["it"][l] < k["ipar"][l][IP.max_it]:
                    ended = newton_iteration(lay, sc, l, k, st, w, nw)
                if ended == 1:
                    end_pass(lay, l, k, w, nw)
                if nw["open"][l] == 1:
                    busy = 1


@ti.func
def newton_iteration(lay: ti.template(), sc: ti.template(), l: ti.template(),  # noqa: PLR0913
                     k: ti.template(), st: ti.template(), w: ti.template(),
                     nw: ti.template()) -> ti.i32:
    """One iteration of lane l's Newton solve (``solve_fault_dofs``; nw: the lanes' pass
    state): g(x) and its Jacobian, the residual, then a converged end (returns 1), a
    halved step back along the last one, or a new Newton step (returns 0)."""
    ended = 0
    gg, J, ex = fault_forces(lay, sc.located, w["x"][l], st["xo"][l], st["vo"][l], w["ang"][l],
                             k["par"][l], k["ipar"][l], st["hist"][l], w["lam"][l])
    w["g"][l] = gg
    w["extra"][l] = ex
    r = w["x"][l] - w["xs"][l] + k["HNN"][l] @ gg
    nw["it"][l] += 1
    rn = ti.abs(r[0])  # max |r|
    for c in ti.static(range(1, lay.N_NL)):
        rn = ti.max(rn, ti.abs(r[c]))
    tol = k["par"][l][P.newton_tol]
    if rn <= (tol if nw["it"][l] > 1 else lay.FIRST_TOL * tol):
        w["converged"][l] = 1
        ended = 1
    # A step that does not lower max|r| is halved (plain Newton can cycle across the kinks
    # of the piecewise-linear laws).
    elif rn >= nw["rn_prev"][l] and nw["lam_step"][l] > lay.BACKTRACK_MIN:
        nw["lam_step"][l] *= 0.5
        w["x"][l] = nw["x_prev"][l] - nw["lam_step"][l] * nw["dx"][l]
    else:
        jac = ti.Matrix.identity(F64, lay.N_NL) + k["HNN"][l] @ J
        nw["dx"][l] = newton_step(lay, jac, r)
        nw["x_prev"][l] = w["x"][l]
        nw["rn_prev"][l] = rn
        nw["lam_step"][l] = 1.0
        w["x"][l] = w["x"][l] - nw["dx"][l]
    return ended


@ti.func
def end_pass(lay: ti.template(), l: ti.template(), k: ti.template(), w: ti.template(),
             nw: ti.template()):
    """The end of a pass of lane l's solve: the multiplier's update, then the next pass
    from where this one ended, or the lane's solve closed (lambda_N released out of
    contact)."""
    w["iters"][l] += nw["it"][l]
    new_lam, again = MULTIPLIER.augment_ti(w["x"][l], w["extra"][l], w["lam"][l], nw["aug"][l],
                                           k["HNN"][l], k["par"][l], k["ipar"][l], lay)
    w["lam"][l] = new_lam
    passes = MULTIPLIER.passes_ti(k["ipar"][l], lay)
    nw["aug"][l] = nw["aug"][l] + 1 if again == 1 else passes + 1
    if nw["aug"][l] <= passes:
        w["converged"][l] = 0
        nw["it"][l] = 0
        nw["rn_prev"][l] = 1e300
        nw["x_prev"][l] = w["x"][l]
        nw["dx"][l] = ti.Vector.zero(F64, lay.N_NL)
        nw["lam_step"][l] = 1.0
    else:
        nw["open"][l] = 0
        w["lam"][l] = MULTIPLIER.release_ti(w["extra"][l], w["lam"][l], lay)
