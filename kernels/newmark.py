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
H[0:N_NL] g(x) = 0 (``ensemble.kernels.newton``), started from g extrapolated from the last
three steps' (``fnl``). th_n = 2 pi n / N is the rotor angle at step n of a revolution of N
steps (no phase drift over long runs).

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

import dataclasses
import functools

import taichi as ti

from . import layout as L
from .newton import solve_fault_dofs
from .operators import register_rows
from .rotor_angle import angle

F64 = ti.f64
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
ND3 = ti.types.ndarray(dtype=F64, ndim=3)
IND2 = ti.types.ndarray(dtype=ti.i32, ndim=2)
P, IP, S = L.PAR, L.IPAR, L.STATS


@dataclasses.dataclass(frozen=True)
class Scheme:
    """What one compiled kernel fixes beside the rotor's size and layout: ``lanes``
    variants a thread, side by side (``advance``; ``ensemble.engine.lanes``); ``shared``:
    a group's lanes share their operators (each column loaded once for all); ``located``:
    the laws' switches located within the step (``SWITCH_LOCATED``), else the endpoint
    treatment (``SWITCH_ENDPOINT``)."""

    lanes: int = 1
    shared: bool = True
    located: bool = True


@ti.func
# Many arguments on purpose: Taichi functions and kernels take their arrays one by one.
def predict(lay: ti.template(), sc: ti.template(), rows: ti.template(),  # noqa: PLR0913
            k: ti.template(), st: ti.template(), w: ti.template(),
            P1c: ti.template(), P2c: ti.template(), Hc: ti.template(), wc: ti.template(),
            ws: ti.template(), wg: ti.template(), n: ti.template()):
    """w["ub"][l] = u_b of the module doc for every lane l (variant rows[l], operator
    group k["op"][l]) from its state q = u_n, qd = v_n (vectors of register_rows(n), zero past n,
    as the operators' columns: ``ensemble.kernels.operators``), whose fault DOFs are read
    from xo = u_n[0:N_NL], vo = v_n[0:N_NL] (the same numbers, carried beside them: see
    ``advance``), and its rotor angle at the step's start and end (c0, s0, c1, s1); with
    the endpoint treatment (``sc.located`` false) f_n = fp acts.

    The operators come by columns (``P1c[op, j]`` is column j of P1, a vector of n), so the
    product is a sum of n column vectors: its n rows advance side by side in SIMD lanes,
    and each row still adds its terms in the order j = 0 .. n - 1, the order of a row-by-row
    product, so the result is the same bit for bit. The fault DOFs' columns are written
    out, the others a loop (one copy of its code). With ``sc.shared`` every lane has lane
    0's operators and a column is loaded once for all of them (a matrix-matrix product);
    each lane's sums are the same either way."""
    lanes = ti.static(sc.lanes)
    shared = ti.static(sc.shared)
    for l in ti.static(range(lanes)):
        w["ub"][l] = ((st["c0"][l] + st["c1"][l]) * wc[rows[l]]
                      - (st["s0"][l] + st["s1"][l]) * ws[rows[l]] + wg[rows[l]])
    for j in ti.static(range(lay.N_NL)):
        for l in ti.static(range(lanes)):
            op = k["op"][ti.static(0 if shared else l)]
            w["ub"][l] += P1c[op, j] * st["xo"][l][j] + P2c[op, j] * st["vo"][l][j]
    for j in range(lay.N_NL, n):
        p1 = P1c[k["op"][0], j]
        p2 = P2c[k["op"][0], j]
        for l in ti.static(range(lanes)):
            if ti.static(not shared and l > 0):
                p1 = P1c[k["op"][l], j]
                p2 = P2c[k["op"][l], j]
            w["ub"][l] += p1 * st["q"][l][j] + p2 * st["qd"][l][j]
    if ti.static(not sc.located):
        for l in ti.static(range(lanes)):
            for m in ti.static(range(lay.N_NL)):
                w["ub"][l] -= Hc[k["op"][l], m] * st["fp"][l][m]


@ti.func
def correct(lay: ti.template(), op, ub, g, q, qd, dvdx: F64, Hc: ti.template()):
    """u_n+1 = u_b - H g and v_n+1 = 2 / dt (u_n+1 - u_n) - v_n (q = u_n, qd = v_n)."""
    unew = ub
    for m in ti.static(range(lay.N_NL)):
        unew -= Hc[op, m] * g[m]
    return unew, dvdx * (unew - q) - qd


@ti.func
def load_state(lay: ti.template(), k, u: ti.template(), v: ti.template(),  # noqa: PLR0913
               n: ti.template(), q: ti.template(), qd: ti.template(), xo: ti.template(),
               vo: ti.template()):
    """Variant k's u_n, v_n into q, qd (vectors of register_rows(n), zero past n), and its fault
    DOFs' into xo = u_n[0:N_NL], vo = v_n[0:N_NL]: the state travels in locals through a
    launch (whole-vector arithmetic), read from and written back to u, v at run-time
    indices."""
    for i in range(n):
        q[i] = u[k, i]
        qd[i] = v[k, i]
    for m in range(lay.N_NL):
        xo[m] = u[k, m]
        vo[m] = v[k, m]


@ti.func
def store_state(k, u: ti.template(), v: ti.template(), n: ti.template(), q, qd):
    """``load_state``'s inverse for u, v, at the end of a launch."""
    for i in range(n):
        u[k, i] = q[i]
        v[k, i] = qd[i]


@ti.func
def load_forces(lay: ti.template(), k, fnl: ti.template(), fp: ti.template(),
                fp1: ti.template(), fp2: ti.template()):
    """Variant k's g of the last three steps (``lay.FNL``: g_n, g_n-1, g_n-2) into fp, fp1,
    fp2, read at run-time indices, as every access to u, v and fnl here."""
    for m in range(lay.N_NL):
        fp[m] = fnl[k, lay.FNL.g + m]
        fp1[m] = fnl[k, lay.FNL.g1 + m]
        fp2[m] = fnl[k, lay.FNL.g2 + m]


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
        lay: ti.template(), sc: ti.template(), rows: ti.template(), on: ti.template(),
        revs: ti.template(), par: ti.template(), ipar: ti.template(), P1c: ti.template(),
        P2c: ti.template(), Hc: ti.template(), wc: ti.template(), ws: ti.template(),
        wg: ti.template(), table: ti.template(), u: ti.template(), v: ti.template(),
        fnl: ti.template(), hist: ti.template(), stats: ti.template(), rec: ti.template(),
        work: ti.template(), n: ti.template()):
    """The variants rows[0 .. lanes - 1], one a lane (on[l] = 1: lane l steps; a lane
    that is off is neither stepped nor written), each ``revs[l]`` revolutions of its own
    IPAR.steps steps: predict, solve the fault DOFs, correct, count, carry the faults'
    history, record; a diverged variant is stopped (IPAR.active = 0) and flagged, its lane
    closed. Each lane keeps its own place (step and revolution), and the lanes step
    together until the last is done: a thread has ``lanes`` independent chains of work
    (``solve_fault_dofs``).

    The predictor runs for every lane (straight-line code: a lane that is done computes a
    u_b nobody reads); everything after it runs for the lanes still stepping only. Each
    lane's operations are those it has alone, in the same order: a variant's bits do not
    depend on its lane, its group or its batch. A lane's values travel in three
    dictionaries of lists (one entry a lane, Taichi locals): k, its constants; st, its
    state from step to step; w, the step's.

    The fault DOFs u_n[0:N_NL], v_n[0:N_NL] travel twice: in the state vectors q, qd, and
    as their own N_NL-vectors xo, vo (updated with the same operations, so the same
    numbers), which the Newton solve, the counts and the predictor's first columns read;
    u_b's fault rows are read back through ``work[k]`` (memory, at run-time indices). No
    lane of q, qd or u_b is then taken out of its vector on its own, and LLVM's SLP
    vectoriser, which builds the vector code from Taichi's scalars, keeps every column of
    the predictor in whole SIMD registers; taking lanes 0-2 out of the vector makes it
    split the first register. The same bits either way."""
    N = ti.static(lay.N_NL)
    lanes = ti.static(sc.lanes)
    # (steps ... op are read from the arrays, not from the rows par, ipar below: the same
    # numbers, and the register allocation does better with these out of the rows)
    k = {"steps": [ipar[rows[l], IP.steps] for l in ti.static(range(lanes))],
         "angles": [ipar[rows[l], IP.angles] for l in ti.static(range(lanes))],
         "dvdx": [2.0 / par[rows[l], P.dt] for l in ti.static(range(lanes))],
         "acc": [ipar[rows[l], IP.acc] for l in ti.static(range(lanes))],
         "slot": [ipar[rows[l], IP.rec] for l in ti.static(range(lanes))],
         "decim": [ipar[rows[l], IP.decim] for l in ti.static(range(lanes))],
         "op": [ipar[rows[l], IP.op] for l in ti.static(range(lanes))],
         "HNN": [ti.Matrix.zero(F64, N, N) for _ in ti.static(range(lanes))],
         # its rows of par and ipar in locals, for the Newton solve and the fault laws
         # (read there at every iteration: from registers and the stack, not the arrays)
         "par": [ti.Vector([par[rows[l], c] for c in ti.static(range(P.n))], dt=F64)
                 for l in ti.static(range(lanes))],
         "ipar": [ti.Vector([ipar[rows[l], c] for c in ti.static(range(IP.n))], dt=ti.i32)
                  for l in ti.static(range(lanes))]}
    st = {"q": [ti.Vector.zero(F64, P1c.n) for _ in ti.static(range(lanes))],
          "qd": [ti.Vector.zero(F64, P1c.n) for _ in ti.static(range(lanes))],
          "xo": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "vo": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "fp": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "fp1": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          "fp2": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
          # its rows of hist and stats, which every step reads and writes, written back
          # at the end (constant indices: nothing here writes them at run-time ones)
          "hist": [ti.Vector([hist[rows[l], c] for c in ti.static(range(lay.HIST.n))], dt=F64)
                   for l in ti.static(range(lanes))],
          "stats": [ti.Vector([stats[rows[l], c] for c in ti.static(range(S.n))], dt=F64)
                    for l in ti.static(range(lanes))],
          # its place: step s of revolution rev, the rotor angle's cos and sin at th_s and
          # th_s+1, and whether it is stepping
          "s": [0 for _ in ti.static(range(lanes))],
          "rev": [0 for _ in ti.static(range(lanes))],
          "c0": [1.0 for _ in ti.static(range(lanes))],
          "s0": [0.0 for _ in ti.static(range(lanes))],
          "c1": [0.0 for _ in ti.static(range(lanes))],
          "s1": [0.0 for _ in ti.static(range(lanes))],
          "run": [0 for _ in ti.static(range(lanes))]}
    w = {"ub": [ti.Vector.zero(F64, P1c.n) for _ in ti.static(range(lanes))],
         "xs": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
         "guess": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
         "ang": [ti.Vector.zero(F64, 4) for _ in ti.static(range(lanes))],
         "x": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
         "g": [ti.Vector.zero(F64, N) for _ in ti.static(range(lanes))],
         "extra": [ti.Vector(lay.EXTRA_START, dt=F64) for _ in ti.static(range(lanes))],
         "lam": [0.0 for _ in ti.static(range(lanes))],
         "converged": [0 for _ in ti.static(range(lanes))],
         "iters": [0 for _ in ti.static(range(lanes))]}
    stepping = 0
    for l in ti.static(range(lanes)):
        load_lane(lay, l, rows[l], ipar, Hc, u, v, fnl, n, k, st)
        if on[l] == 1 and revs[l] > 0 and k["steps"][l] > 0:
            st["run"][l] = 1
            stepping = 1
    while stepping == 1:
        for l in ti.static(range(lanes)):
            if st["run"][l] == 1:
                rotor_angle(l, table, k, st)
        predict(lay, sc, rows, k, st, w, P1c, P2c, Hc, wc, ws, wg, n)
        for l in ti.static(range(lanes)):
            if st["run"][l] == 1:
                w["xs"][l] = fault_rows_through(lay, work, rows[l], w["ub"][l])
                w["guess"][l] = 3.0 * st["fp"][l] - 3.0 * st["fp1"][l] + st["fp2"][l]
                w["ang"][l] = ti.Vector([st["c0"][l], st["s0"][l], st["c1"][l], st["s1"][l]],
                                        dt=F64)  # th_n, th_n+1
                st["c0"][l] = st["c1"][l]
                st["s0"][l] = st["s1"][l]
        solve_fault_dofs(lay, sc, k, st, w)
        stepping = 0
        for l in ti.static(range(lanes)):
            if st["run"][l] == 1:
                end_step(lay, l, rows[l], revs[l], ipar, Hc, rec, k, st, w)
                if st["run"][l] == 1:
                    stepping = 1
    for l in ti.static(range(lanes)):
        if on[l] == 1:
            store_lane(lay, l, rows[l], u, v, fnl, hist, stats, n, st)


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def load_lane(lay: ti.template(), l: ti.template(), row, ipar: ti.template(),  # noqa: PLR0913
              Hc: ti.template(), u: ti.template(), v: ti.template(), fnl: ti.template(),
              n: ti.template(), k: ti.template(), st: ti.template()):
    """Lane l's H[0:N_NL, 0:N_NL], state and last three fault forces, from its variant's
    row of the arrays."""
    for a in ti.static(range(lay.N_NL)):
        for b in ti.static(range(lay.N_NL)):
            k["HNN"][l][a, b] = Hc[k["op"][l], b][a]
    load_forces(lay, row, fnl, st["fp"][l], st["fp1"][l], st["fp2"][l])
    load_state(lay, row, u, v, n, st["q"][l], st["qd"][l], st["xo"][l], st["vo"][l])


@ti.func
def rotor_angle(l: ti.template(), table: ti.template(), k: ti.template(), st: ti.template()):
    """th_n+1's cos and sin of lane l. They are th_n's at the next step (the same number:
    2 pi (s + 1) / N either way), so each step takes one pair, from the table
    (ensemble.kernels.rotor_angle) where the variant's N is in it."""
    if k["angles"][l] >= 0:
        st["c1"][l] = table[k["angles"][l] + st["s"][l], 0]
        st["s1"][l] = table[k["angles"][l] + st["s"][l], 1]
    else:
        cn, sn = angle(st["s"][l], k["steps"][l])
        st["c1"][l] = cn
        st["s1"][l] = sn


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def end_step(lay: ti.template(), l: ti.template(), row, revs, ipar: ti.template(),  # noqa: PLR0913
             Hc: ti.template(), rec: ti.template(), k: ti.template(), st: ti.template(),
             w: ti.template()):
    """Lane l after its Newton solve: correct, count, carry the faults' history, record,
    then stop a diverged variant (IPAR.active = 0, flagged), or move to the next step, and
    past its last revolution close the lane."""
    qn, qdn = correct(lay, k["op"][l], w["ub"][l], w["g"][l], st["q"][l], st["qd"][l],
                      k["dvdx"][l], Hc)
    st["q"][l] = qn
    st["qd"][l] = qdn
    xn = fault_rows(lay, w["xs"][l], w["g"][l], k["HNN"][l])  # = q[0:N_NL], the same operations
    st["vo"][l] = k["dvdx"][l] * (xn - st["xo"][l]) - st["vo"][l]  # = qd[0:N_NL]
    st["xo"][l] = xn
    uout = physical_dofs(lay, xn, st["q"][l])
    st["fp2"][l] = st["fp1"][l]
    st["fp1"][l] = st["fp"][l]
    st["fp"][l] = w["g"][l]
    accumulate(lay, w["extra"][l], w["iters"][l], w["converged"][l], uout, st["stats"][l],
               st["hist"][l], k["acc"][l])
    carry(lay, w["extra"][l], w["lam"][l], st["hist"][l])
    s = st["s"][l]
    if k["slot"][l] >= 0 and (s + 1) % k["decim"][l] == 0:
        record(lay, (s + 1) // k["decim"][l] - 1, uout, w["extra"][l], rec, k["slot"][l])
    st["s"][l] = s + 1
    if diverged(lay, w["x"][l], k["par"][l][P.div_limit]) == 1:
        st["stats"][l][S.diverged] = 1.0
        ipar[row, IP.active] = 0
        st["run"][l] = 0
    elif s + 1 == k["steps"][l]:  # the revolution's end
        st["s"][l] = 0
        st["c0"][l] = 1.0
        st["s0"][l] = 0.0
        st["rev"][l] += 1
        if st["rev"][l] == revs:
            st["run"][l] = 0


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def store_lane(lay: ti.template(), l: ti.template(), row, u: ti.template(),  # noqa: PLR0913
               v: ti.template(), fnl: ti.template(), hist: ti.template(),
               stats: ti.template(), n: ti.template(), st: ti.template()):
    """Lane l's state, fault forces, history and counts back to its variant's row."""
    store_state(row, u, v, n, st["q"][l], st["qd"][l])
    store_forces(lay, row, fnl, st["fp"][l], st["fp1"][l], st["fp2"][l])
    for c in ti.static(range(lay.HIST.n)):
        hist[row, c] = st["hist"][l][c]
    for c in ti.static(range(S.n)):
        stats[row, c] = st["stats"][l][c]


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


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def step_variant(lay: ti.template(), sc: ti.template(), k, par: ti.template(),  # noqa: PLR0913
                 ipar: ti.template(), P1c: ti.template(), P2c: ti.template(),
                 Hc: ti.template(), wc: ti.template(), ws: ti.template(), wg: ti.template(),
                 table: ti.template(), u: ti.template(), v: ti.template(),
                 fnl: ti.template(), hist: ti.template(), stats: ti.template(),
                 rec: ti.template(), work: ti.template(), twins, d0: F64, n: ti.template()):
    """Variant k by its IPAR.revs revolutions, one lane a thread (``revolution``): with a
    twin t = k + twins, the two a revolution at a time, the twin pulled back after each but
    the last."""
    revs = ipar[k, IP.revs]  # a twin's are its variant's
    members = 1 if twins == 0 else 2  # the variant, and its twin t = k + twins
    per_call = revs if twins == 0 else 1  # with a twin: a revolution at a time
    t = k + twins
    rev = 0
    while rev < revs:
        main_on = ipar[k, IP.active]
        twin_on = ipar[t, IP.active] * main_on
        # one call site of advance (a loop, not two calls: each call is inlined, and the
        # compile time and memory go with the step's copies)
        for j in range(members):
            on = main_on if j == 0 else twin_on
            advance(lay, sc, [k + j * twins], [on], [per_call], par, ipar, P1c, P2c, Hc, wc,
                    ws, wg, table, u, v, fnl, hist, stats, rec, work, n)
        if twins > 0 and rev < revs - 1:
            renormalise_twin(lay, k, t, twin_on, d0, par, u, v, fnl, hist, stats, n)
        rev += per_call


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def step_group(lay: ti.template(), sc: ti.template(), gi, groups: ti.template(),  # noqa: PLR0913
               par: ti.template(), ipar: ti.template(), P1c: ti.template(),
               P2c: ti.template(), Hc: ti.template(), wc: ti.template(), ws: ti.template(),
               wg: ti.template(), table: ti.template(), u: ti.template(), v: ti.template(),
               fnl: ti.template(), hist: ti.template(), stats: ti.template(),
               rec: ti.template(), work: ti.template(), twins, d0: F64, n: ti.template()):
    """The variants of group gi (a row of ``groups``, -1 an empty lane) by their IPAR.revs
    revolutions, side by side (``advance``); with twins the group is a variant and its twin,
    a revolution at a time, the twin pulled back after each but the last."""
    lanes = ti.static(sc.lanes)
    first = -1  # the group's first row: what an empty lane reads (it writes none)
    for l in ti.static(range(lanes)):
        if first < 0:
            first = groups[gi, l]
    rows = [first for _ in ti.static(range(lanes))]
    on = [0 for _ in ti.static(range(lanes))]
    revs = [0 for _ in ti.static(range(lanes))]
    for l in ti.static(range(lanes)):
        if groups[gi, l] >= 0:
            rows[l] = groups[gi, l]
            on[l] = ipar[rows[l], IP.active]
            revs[l] = ipar[rows[l], IP.revs]
    total = revs[0] if twins > 0 else 1  # calls of advance
    if first < 0:  # (no lane to step)
        total = 0
    rev = 0
    while rev < total:
        if twins > 0:  # lanes 0 and 1: a variant and its twin
            on[0] = ipar[rows[0], IP.active]
            on[1] = ipar[rows[1], IP.active] * on[0]
            for l in ti.static(range(lanes)):
                revs[l] = 1
        advance(lay, sc, rows, on, revs, par, ipar, P1c, P2c, Hc, wc, ws, wg, table, u, v,
                fnl, hist, stats, rec, work, n)
        if twins > 0 and rev < total - 1:
            renormalise_twin(lay, rows[0], rows[1], on[1], d0, par, u, v, fnl, hist, stats,
                             n)
        rev += 1


def work_width(n: int) -> int:
    """Float64 columns of the kernel's scratch rows for n DOFs: u_b's register_rows(n), rounded up
    to whole 64-byte cache lines, so two threads never write to one line."""
    return 8 * -(-register_rows(n) // 8)


@functools.cache
def revolution(n: int, lay: L.DofLayout = L.DEFAULT, sc: Scheme = Scheme()):
    """The kernel ``revolution`` for a reduced model of n DOFs whose faults act where
    ``lay`` says, stepped as ``sc`` says (``Scheme``). Compiled once per size, layout,
    scheme and operator fields: its operators and load vectors are vectors of register_rows(n)."""
    vec = ti.types.ndarray(dtype=ti.types.vector(register_rows(n), F64), ndim=1)  # (V,) a variant
    row = ti.types.ndarray(dtype=ti.types.vector(work_width(n), F64), ndim=1)  # (V,) scratch

    @ti.kernel
    # Many arguments on purpose: Taichi kernels take their arrays one by one.
    def revolution(  # noqa: PLR0913
            par: ND2, ipar: IND2, groups: IND2, P1c: ti.template(), P2c: ti.template(),
            Hc: ti.template(), wc: vec, ws: vec, wg: vec, table: ND2,
            u: ND2, v: ND2, fnl: ND2, hist: ND2, stats: ND2, rec: ND3, work: row,
            twins: ti.i32, d0: F64):
        """Advance the variants of every group (a row of ``groups``: its lanes' rows of the
        arrays, -1 for a lane left empty) by their IPAR.revs revolutions (``advance``),
        those that are active. P1c, P2c, Hc: the shared operators by columns, in fields
        (``ensemble.kernels.operators``); wc, ws, wg: each variant's load vectors (padded
        as the columns); table: the rotor angle's cos and sin (``ensemble.kernels.
        rotor_angle``); work: a scratch row per variant (``work_width``), written and read
        within a step. The driver asks a variant for more than one revolution only where
        nothing of it is recorded or sampled in between (its transient), so a variant
        need not wait on Python for each of those revolutions while others sample theirs.

        ``twins`` > 0: rows twins ... 2 twins - 1 are the perturbed twins of rows 0 ...
        twins - 1; a variant and its twin t = k + twins then advance together, a
        revolution at a time, and the twin is pulled back to the separation d0 after every
        revolution but the launch's last (the driver does that one, with the exponent's
        logarithm); a twin stops with its variant, from the next revolution on, as the
        driver stops it. With one lane a group is a variant (its twin follows it), with
        two it is a variant and its twin."""
        ti.loop_config(block_dim=1)  # one group a task, to the next free thread (runtime.py)
        for gi in range(groups.shape[0]):
            if ti.static(sc.lanes == 1):
                step_variant(lay, sc, groups[gi, 0], par, ipar, P1c, P2c, Hc, wc, ws, wg,
                             table, u, v, fnl, hist, stats, rec, work, twins, d0, n)
            else:
                step_group(lay, sc, gi, groups, par, ipar, P1c, P2c, Hc, wc, ws, wg, table, u,
                           v, fnl, hist, stats, rec, work, twins, d0, n)

    return revolution
