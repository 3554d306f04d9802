"""Rotor-stator rub at a fixed point: penalty / augmented-Lagrangian normal force and
Coulomb friction with a stick/slip return map (docs/model.md s. 5, [5]-[11]).

Normal (stop in the +n direction, penetration p = x_n - g_0, x_n the rotor's displacement
towards the stop):

    F_N = < lambda_N + eps_N p > + c_rub p'   while in contact, F_N >= 0,

pushing the rotor back (-n). Tangential, with delta_g_T the slip increment of the step
(the nodal motion delta x_t, plus R Omega dt with the surface-speed option):

    F_T* = F_T,n - eps_T delta_g_T;   stick if |F_T*| <= mu F_N (F_T = F_T*),
    else slip (F_T = mu F_N F_T* / |F_T*|);   F_T acts on the rotor along +t.

Contact state per step, coded as in the source: 1 no contact, 2 sliding, 3 sticking.

Two step treatments (``IntegrationSettings.switching``):

- :func:`rub_step_force` (``located``, the default): the mean forces over a time step along
  its path x(tau) = x0 + tau (x1 - x0), tau in [0, 1], with the contact onset or release and
  the stick/slip switches located on it. Along the path every rate is constant: the elastic
  normal force e(tau) = lambda_N + eps_N p(tau) and the friction limit L(tau) = mu F_N(tau)
  are linear in tau, the trial friction force changes at r_e = -eps_T delta_g_T per unit
  tau, and the contact damping force is c_rub times the path velocity (x_n1 - x_n0) / dt.
  So the step splits into at most a free piece, a sticking piece and a sliding piece, each
  linear in tau, and the means are exact for that path: F_N_bar = int F_N dtau (the
  discrete gradient of the penalty energy when c_rub = 0, so an impact neither gains nor
  loses energy), F_T_bar = int F_T dtau. A sticking piece ends where |F_T| reaches L; a
  sliding one (F_T = +-L) stays sliding while the elastic rate pushes outwards at least as
  fast as L grows; contact ends where the normal force reaches zero.
- :func:`rub_force` (``endpoint``, the former scheme): the forces at the step's end; the
  step then uses the trapezoid of the forces at its two ends, which misplaces a switch by
  up to a step.

The laws are vectorised over variants (NumPy arrays of equal shape); their Taichi versions
(``*_ti``, the same laws for one variant) follow them, then what the engine needs to carry
the rub (``ensemble.faults``: its columns, packing, step forces, counts and results).
"""

import math
from dataclasses import dataclass

import numpy as np
import taichi as ti

from .parameters import Parameter

NO_CONTACT, SLIDING, STICKING = 1, 2, 3  # contact states, coded as in the source
IN_CONTACT = NO_CONTACT + 0.5  # a state (stored as a float) above this touches the stop
STICK = SLIDING + 0.5  # a state above this sticks
# Located step: |F_T| within this relative distance of mu F_N counts as on the limit
AT_LIMIT = 1e-9

SLIP_NODAL, SLIP_SURFACE = 0, 1  # delta_g_T = delta x_t  |  delta x_t + s R Omega dt


@dataclass(frozen=True)
class RubForce:
    """Forces on the rotor's contact point and their derivatives (vectorised)."""

    F_N: np.ndarray  # N, >= 0, acts on the rotor along -n
    F_T: np.ndarray  # N, acts on the rotor along +t
    state: np.ndarray  # 1 no contact, 2 sliding, 3 sticking
    dFN_dxn: np.ndarray  # N/m, derivative w.r.t. the normal displacement (incl. damping)
    dFT_dxn: np.ndarray  # N/m
    dFT_dxt: np.ndarray  # N/m


# Many arguments on purpose: the law's inputs one by one, as in its Taichi version.
def rub_force(  # noqa: PLR0913
        x_n, v_n, slip, F_T_prev, lam, g0, eps_N, eps_T, c_rub, mu, dvdx) -> RubForce:
    """Normal and friction force of the rub for one step's trial state.

    x_n, v_n: displacement and velocity of the rotor towards the stop (m, m/s);
    slip: tangential slip increment of this step (m); F_T_prev: converged F_T of the last
    step (N); lam: multiplier lambda_N (N); dvdx: d v / d x of the integrator (2 / dt for
    Newmark's average acceleration), so that the damping term enters the derivatives.
    """
    x_n, v_n, slip, F_T_prev = map(np.asarray, (x_n, v_n, slip, F_T_prev))
    pen = x_n - g0
    elastic = lam + eps_N * pen
    raw = elastic + c_rub * v_n
    touching = (elastic > 0) & (raw > 0)
    F_N = np.where(touching, raw, 0.0)
    dFN = np.where(touching, eps_N + c_rub * dvdx, 0.0)
    trial = F_T_prev - eps_T * slip
    limit = mu * F_N
    stick = touching & (np.abs(trial) <= limit)
    slide = touching & ~stick
    sgn = np.sign(trial)
    F_T = np.where(stick, trial, np.where(slide, limit * sgn, 0.0))
    state = np.where(stick, STICKING, np.where(slide, SLIDING, NO_CONTACT))
    dFT_dxt = np.where(stick, -eps_T, 0.0)
    dFT_dxn = np.where(slide, mu * sgn * dFN, 0.0)
    return RubForce(F_N, F_T, state, dFN, dFT_dxn, dFT_dxt)


def axes(direction: str) -> tuple[int, int, float, float]:
    """(normal index, tangential index, normal sign, surface-slip sign) in (y, z).

    The stop lies along +n; the rotor's surface at the contact moves with
    Omega e_x x R n: +z for n = +y, -z for -y, -y for +z, +y for -z.
    """
    table = {"+y": (0, 1, 1.0, 1.0), "-y": (0, 1, -1.0, -1.0),
             "+z": (1, 0, 1.0, -1.0), "-z": (1, 0, -1.0, 1.0)}
    return table[direction]


@dataclass(frozen=True)
class RubStep:
    """Mean and end-of-step forces of the rub over one step (vectorised)."""

    F_N: np.ndarray  # N, mean normal force over the step (acts on the rotor along -n)
    F_T: np.ndarray  # N, mean friction force over the step (acts on the rotor along +t)
    F_N_end: np.ndarray  # N, normal force at the end of the step
    F_T_end: np.ndarray  # N, friction force at the end of the step (the next step's history)
    state: np.ndarray  # contact state at the end of the step: 1, 2 or 3
    event: np.ndarray  # bool: contact begins or ends, or stick/slip switches, inside the step
    dFN_dxn: np.ndarray  # N/m, d F_N / d x_n1 where no event (else use differences)
    dFT_dxn: np.ndarray  # N/m
    dFT_dxt: np.ndarray  # N/m


# Many arguments on purpose: the law's inputs one by one, as in its Taichi version.
def rub_step_force(x_n0, x_n1, slip, F_T_prev, lam, g0, eps_N, eps_T, c_rub, mu,  # noqa: PLR0913
                   dt) -> RubStep:
    """Mean rub forces over a step (module doc, ``located``).

    x_n0, x_n1: displacement towards the stop at the start and end of the step (m); slip:
    tangential slip increment of the step (m); F_T_prev: friction force at the start of
    the step (N; 0 unless in contact); lam: multiplier lambda_N (N); dt: step (s).
    """
    x_n0, x_n1, slip, F_T_prev = (np.asarray(a, float) for a in (x_n0, x_n1, slip, F_T_prev))
    rate = 1.0 / dt  # (multiplied by: a division would sit on the Newton solve's path)
    vbar = (x_n1 - x_n0) * rate
    e0 = lam + eps_N * (x_n0 - g0)
    e1 = lam + eps_N * (x_n1 - g0)
    de = e1 - e0
    # In contact where e(tau) > e_min: the penalty pushes and F_N = e + c_rub vbar > 0.
    e_min = np.maximum(0.0, -c_rub * vbar)
    in0, in1 = e0 > e_min, e1 > e_min
    safe = np.where(de != 0, de, 1.0)
    cross = np.clip((e_min - e0) / safe, 0.0, 1.0)
    ta = np.where(in0, 0.0, np.where(in1, cross, 0.0))
    tb = np.where(in1, 1.0, np.where(in0, cross, 0.0))
    touching = in0 | in1

    def normal(tau):
        return np.where(touching, e0 + de * tau + c_rub * vbar, 0.0)

    Na, Nb = normal(ta), normal(tb)
    F_N = (tb - ta) * 0.5 * (Na + Nb)
    La, Lb, l1 = mu * Na, mu * Nb, mu * de
    r_e = -eps_T * slip
    F0 = np.where(in0, np.clip(F_T_prev, -La, La), 0.0)
    clipped = in0 & (np.abs(F_T_prev) > La)  # the limit moved under a carried force
    sig0 = np.where(F0 != 0, np.sign(F0), np.sign(r_e))
    # At the limit within a relative AT_LIMIT: a force carried from a sliding step sits on
    # the limit up to the Newton tolerance, which must not read as a sliver of sticking.
    at_limit = np.abs(F0) >= La * (1.0 - AT_LIMIT)
    slide_through = touching & at_limit & (sig0 * r_e >= l1)
    # Sticking from ta: F = F0 + r_e (tau - ta) until |F| reaches L(tau) = La + l1 (tau - ta).
    up, down = r_e - l1, -r_e - l1
    t_up = np.where(up > 0, ta + (La - F0) / np.where(up > 0, up, 1.0), np.inf)
    t_dn = np.where(down > 0, ta + (La + F0) / np.where(down > 0, down, 1.0), np.inf)
    t_hit = np.minimum(t_up, t_dn)
    ts = np.where(slide_through, ta, np.where(touching, np.clip(t_hit, ta, tb), tb))
    sig = np.where(slide_through, sig0, np.where(t_up <= t_dn, 1.0, -1.0))
    Fs = F0 + r_e * (ts - ta)  # friction force where sticking ends
    Ls = La + l1 * (ts - ta)
    stick_part = np.where(slide_through, 0.0, (ts - ta) * 0.5 * (F0 + Fs))
    slide_part = sig * (tb - ts) * 0.5 * (Ls + Lb)
    F_T = np.where(touching, stick_part + slide_part, 0.0)
    sliding_end = touching & (ts < tb)
    contact_end = in1
    F_T_end = np.where(contact_end, np.where(sliding_end, sig * Lb, Fs), 0.0)
    state = np.where(contact_end, np.where(sliding_end, SLIDING, STICKING), NO_CONTACT)
    switch = touching & ~slide_through & (ts > ta) & (ts < tb)
    # With contact damping the limit at tau = 0 depends on x_n1 (through the path velocity):
    # a carried force clipped to it then depends on x_n1 too, beyond the analytic terms.
    event = (in0 != in1) | switch | (clipped & (c_rub != 0))
    both = in0 & in1 & ~event
    dFN = np.where(both, 0.5 * eps_N + c_rub * rate, 0.0)
    dFT_dxt = np.where(both & ~slide_through, -0.5 * eps_T, 0.0)
    dFT_dxn = np.where(both & slide_through, sig * mu * dFN, 0.0)
    return RubStep(F_N, F_T, np.where(contact_end, Nb, 0.0), F_T_end, state, event, dFN,
                   dFT_dxn, dFT_dxt)


# -- Taichi versions of the laws above (same equations), for ensemble.kernels.newmark -------
@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def rub_force_ti(  # noqa: PLR0913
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
def friction_on_path_ti(f0: ti.f64, la: ti.f64, lb: ti.f64, l1: ti.f64, r_e: ti.f64,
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
def rub_step_force_ti(  # noqa: PLR0913
        x_n0: ti.f64, x_n1: ti.f64, slip: ti.f64, f_t_prev: ti.f64, lam: ti.f64,
        g0: ti.f64, eps_n: ti.f64, eps_t: ti.f64, c_rub: ti.f64, mu: ti.f64,
        dt: ti.f64):
    """Twin of ``ensemble.faults.rub.rub_step_force`` (the located step). Returns
    [F_N_bar, F_T_bar, F_N_end, F_T_end, state, event, dFN/dxn, dFT/dxn, dFT/dxt]."""
    rate = 1.0 / dt
    vbar = (x_n1 - x_n0) * rate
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
        fr = friction_on_path_ti(f0, la, lb, l1, r_e, ta, tb)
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
            out[6] = 0.5 * eps_n + c_rub * rate
            if slide_through:
                out[7] = sig * mu * out[6]
            else:
                out[8] = -0.5 * eps_t
    return out


# -- the rub in the engine (ensemble.faults) -------------------------------------------------
NAME = "rub"  # its name in a fault set (``faults`` column, ensemble.engine.variants)
SWITCH = "rub"  # the variant column (bool) that turns the rub on
OPTIONAL = False  # present in every rotor (the engine needs it)
SECTION = None  # its table [rub] is one of the rotor file's own (ensemble.model.rotor_file)
DOFS = ("rub_y", "rub_z")  # the physical DOFs its force acts on (``ensemble.kernels.layout.Q``)
OBSERVED = ()  # physical DOFs it reports without acting on them
OUTPUTS = ("rub_y", "rub_z")  # its output DOFs, in the results' order
PARAMETERS = (
    Parameter("gap", 0.0, 0.01, "m", low_open=True, meaning="rub clearance g_0"),
    Parameter("eps_N", 0.0, math.inf, "N/m", low_open=True, meaning="normal contact penalty"),
    Parameter("eps_T", 0.0, math.inf, "N/m", low_open=True,
              meaning="tangential contact penalty (default eps_N)"),
    Parameter("c_rub", 0.0, math.inf, "N s/m", meaning="contact damping"),
    Parameter("mu", 0.0, 10.0, meaning="Coulomb friction coefficient"),
)
CHOICES = {"slip": ("nodal", "surface")}  # the source's delta z_23, or + R Omega dt


def physical_dofs(model) -> dict:
    """Its DOFs in the full model ``model`` (``RotorModel``): y and z of the [rub] node."""
    node = model.spec.rub.node
    return {"rub_y": model.dof(node, "y"), "rub_z": model.dof(node, "z")}


def fill_variants(df, spec, defaults: dict, check) -> None:
    """The rub's columns of a variant table where not given: the rotor file's [rub] values
    (``spec``: its ``RotorSpec``), eps_T from the file or else the row's eps_N, and the slip
    rule of ``defaults`` (the integration settings'). (``check``: unused, every rub column
    is checked with the others.)"""
    rub = spec.rub
    for col, val in {"gap": rub.gap, "eps_N": rub.eps_N, "c_rub": rub.c_rub, "mu": rub.mu,
                     "slip": defaults["slip"]}.items():
        df[col] = df[col].fillna(val) if col in df else val
    eps_T = rub.eps_T if rub.eps_T is not None else df["eps_N"]
    df["eps_T"] = df["eps_T"].fillna(eps_T) if "eps_T" in df else eps_T


def stiffest_springs(table, lin, lay) -> list:
    """The rub's springs in its stiffest state, for the time-step rule: the contact closed,
    eps_N on the normal DOF (every row: the step resolves a contact wherever one can be)."""
    return [(lay.Q_RUB_Y, table["eps_N"].to_numpy(float))]


def slowest_decay(table, lin, lay):
    """None: a closed contact adds stiffness and damping, no slower mode than the rotor's."""
    return None

PAR = ("stop", "eps_n", "eps_t", "c_rub", "mu", "surf", "aug_tol")  # stop: g0 from q = 0 (m)
IPAR = ("rub", "n_idx", "t_idx", "n_sign", "aug")  # aug: augmented-Lagrangian passes
HIST = ("f_t", "lam", "state", "f_n")  # friction force, lambda_N, contact state, F_N
STATS = ("contact", "stick", "impacts", "f_n_max")
EXTRA = ("f_n", "f_t", "state")
EXTRA_START = (0.0, 0.0, NO_CONTACT)
RECORD = (("f_n", "F_N"), ("f_t", "F_T"), ("state", "state"))
TWIN_SCALED = ("f_t",)  # the carried friction force follows the twin's displacements


def pack(table, ctx, par, ipar, lay) -> None:
    """The rub's columns: the stop g0 (from the static equilibrium with gravity), the
    penalties and friction, the slip of the surface per step (m), the contact axes."""
    P, I = lay.PAR, lay.IPAR
    n_idx, t_idx, n_sign, s_sign = axes(ctx.direction)
    surf = table["slip"].map({"nodal": SLIP_NODAL, "surface": SLIP_SURFACE}).to_numpy()
    par[:, P.stop] = table["gap"].to_numpy(float) + n_sign * ctx.lin.q_static[n_idx]
    par[:, P.eps_n] = table["eps_N"].to_numpy(float)
    par[:, P.eps_t] = table["eps_T"].to_numpy(float)
    par[:, P.c_rub] = table["c_rub"].to_numpy(float)
    par[:, P.mu] = table["mu"].to_numpy(float)
    par[:, P.surf] = np.where(surf == SLIP_SURFACE,
                              s_sign * ctx.lin.rub_radius * ctx.omega * ctx.dt, 0.0)
    par[:, P.aug_tol] = ctx.settings.augmented_tol
    ipar[:, I.rub] = table["rub"].to_numpy(bool)
    ipar[:, I.n_idx] = n_idx
    ipar[:, I.t_idx] = t_idx
    ipar[:, I.n_sign] = int(n_sign)
    ipar[:, I.aug] = ctx.settings.augmented


def start_history(hist, u, lay) -> None:
    """Out of contact at the start."""
    hist[:, lay.HIST.state] = NO_CONTACT


@ti.func
def _pick(on_z, x) -> ti.f64:
    """x[1] (z) if on_z else x[0] (y): a choice between two constant indices, so the
    kernel's small vectors stay in registers (an index known only at run time puts a local
    vector in memory, written and read back a lane at a time)."""
    return x[1] if on_z else x[0]


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def _add_rub(on_z, gn, gt, jnn, jtn, jtt, g: ti.template(), J: ti.template()):  # noqa: PLR0913
    """g[n] += gn, g[t] -= gt, J[n, n] += jnn, J[t, n] -= jtn, J[t, t] -= jtt (in place) with
    (n, t) = (1, 0) if on_z else (0, 1), written at constant indices (see ``_pick``)."""
    if on_z:
        g[1] += gn
        g[0] -= gt
        J[1, 1] += jnn
        J[0, 1] -= jtn
        J[0, 0] -= jtt
    else:
        g[0] += gn
        g[1] -= gt
        J[0, 0] += jnn
        J[1, 0] -= jtn
        J[1, 1] -= jtt


@ti.func
def _step_means_ti(xn0: ti.f64, xn1: ti.f64, slip: ti.f64, lam: ti.f64, par: ti.template(),
                   hist: ti.template(), lay: ti.template()):
    return rub_step_force_ti(xn0, xn1, slip, hist[lay.HIST.f_t], lam,
                             par[lay.PAR.stop], par[lay.PAR.eps_n],
                             par[lay.PAR.eps_t], par[lay.PAR.c_rub],
                             par[lay.PAR.mu], par[lay.PAR.dt])


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """Adds 2 x the step's mean rub force along xo -> x to g (+sg F_N on the normal DOF,
    -F_T on the tangential one) and its derivative to J: analytic where no switch falls
    inside the step, else by forward differences (the mean is continuous and piecewise
    smooth in x); the extras are the forces and state at the step's end."""
    if ipar[lay.IPAR.rub] == 1:
        on_z = ipar[lay.IPAR.n_idx] == 1  # the normal is z (else y); the tangent the other
        sg = ti.cast(ipar[lay.IPAR.n_sign], ti.f64)
        xn0 = sg * _pick(on_z, xo)
        xn1 = sg * _pick(on_z, x)
        slip = _pick(not on_z, x) - _pick(not on_z, xo) + par[lay.PAR.surf]
        r = _step_means_ti(xn0, xn1, slip, lam, par, hist, lay)
        dfn = r[6]
        dft_n = r[7]
        dft_t = r[8]
        if r[5] > 0.5:  # a switch inside the step: forward differences
            h = 1e-8 * (ti.abs(xn1 - xn0) + ti.abs(slip)) + 1e-15
            rn = _step_means_ti(xn0, xn1 + h, slip, lam, par, hist, lay)
            rt = _step_means_ti(xn0, xn1, slip + h, lam, par, hist, lay)
            dfn = (rn[0] - r[0]) / h
            dft_n = (rn[1] - r[1]) / h
            dft_t = (rt[1] - r[1]) / h
        _add_rub(on_z, 2.0 * sg * r[0], 2.0 * r[1], 2.0 * dfn, 2.0 * sg * dft_n,
                 2.0 * dft_t, g, J)
        extra[lay.EXTRA.f_n] = r[2]
        extra[lay.EXTRA.f_t] = r[3]
        extra[lay.EXTRA.state] = r[4]
    return g, J, extra


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """Adds the rub force at the step's end (x, velocity 2 / dt (x - xo) - vo) to g and its
    derivative, the damping's included, to J."""
    if ipar[lay.IPAR.rub] == 1:
        dvdx = 2.0 / par[lay.PAR.dt]
        xd = dvdx * (x - xo) - vo
        on_z = ipar[lay.IPAR.n_idx] == 1
        sg = ti.cast(ipar[lay.IPAR.n_sign], ti.f64)
        slip = _pick(not on_z, x) - _pick(not on_z, xo) + par[lay.PAR.surf]
        r = rub_force_ti(sg * _pick(on_z, x), sg * _pick(on_z, xd), slip,
                         hist[lay.HIST.f_t], lam,
                         par[lay.PAR.stop], par[lay.PAR.eps_n],
                         par[lay.PAR.eps_t], par[lay.PAR.c_rub], par[lay.PAR.mu],
                         dvdx)
        _add_rub(on_z, sg * r[0], r[1], r[3], sg * r[4], r[5], g, J)
        extra[lay.EXTRA.f_n] = r[0]
        extra[lay.EXTRA.f_t] = r[1]
        extra[lay.EXTRA.state] = r[2]
    return g, J, extra


@ti.func
def passes_ti(ipar: ti.template(), lay: ti.template()):
    """Augmented-Lagrangian passes of the variant (0: the pure penalty law)."""
    return ipar[lay.IPAR.aug]


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def augment_ti(x, extra, lam: ti.f64, aug, HNN, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), lay: ti.template()):
    """After pass ``aug`` of the Newton solve: the next lambda_N and 1 if another pass is
    needed, else (lam, 0).

    Uzawa's update lambda += eps_N g converges by eps_N H_nn / (1 + eps_N H_nn) per pass
    (3 % here: the step's inertia 4 M / dt^2 dwarfs eps_N); with the step's own contact
    stiffness 1 / H_nn + eps_N it is exact for the normal DOF alone and takes a pass or two
    with the coupling. The located step's mean force holds lambda_N over the whole step, so
    there the correction is halved. Both ways: a multiplier carried from the last step that
    pushes the rotor off the stop (pen < 0 with F_N > 0) is lowered again."""
    on_z = ipar[lay.IPAR.n_idx] == 1
    pen = ti.cast(ipar[lay.IPAR.n_sign], ti.f64) * _pick(on_z, x) - par[lay.PAR.stop]
    h_nn = HNN[1, 1] if on_z else HNN[0, 0]
    f_n = extra[lay.EXTRA.f_n]
    new = lam
    again = 0
    if f_n > 0.0 and ti.abs(pen) > par[lay.PAR.aug_tol] and aug < ipar[lay.IPAR.aug]:
        if ipar[lay.IPAR.switch] == lay.SWITCH_LOCATED:
            new = ti.max(0.0, 0.5 * (lam + f_n) + 0.5 * pen / h_nn)
        else:
            new = ti.max(0.0, f_n + pen / h_nn)
        again = 1
    return new, again


@ti.func
def release_ti(extra, lam: ti.f64, lay: ti.template()) -> ti.f64:
    """lambda_N after the step: none out of contact."""
    out = lam
    if extra[lay.EXTRA.f_n] <= 0.0:
        out = 0.0
    return out


@ti.func
def accumulate_ti(extra, stats: ti.template(), hist: ti.template(), lay: ti.template()):
    """Window counts: steps in contact, contact onsets (impacts), sticking steps, max F_N."""
    if extra[lay.EXTRA.state] > IN_CONTACT:
        stats[lay.STATS.contact] += 1.0
        if hist[lay.HIST.state] < IN_CONTACT:
            stats[lay.STATS.impacts] += 1.0
    if extra[lay.EXTRA.state] > STICK:
        stats[lay.STATS.stick] += 1.0
    stats[lay.STATS.f_n_max] = ti.max(stats[lay.STATS.f_n_max], extra[lay.EXTRA.f_n])


@ti.func
def carry_ti(extra, lam: ti.f64, hist: ti.template(), lay: ti.template()):
    hist[lay.HIST.f_t] = extra[lay.EXTRA.f_t]
    hist[lay.HIST.f_n] = extra[lay.EXTRA.f_n]
    hist[lay.HIST.state] = extra[lay.EXTRA.state]
    hist[lay.HIST.lam] = lam


def _means_np(p, xn0, xn1, slip, f_t_prev, lam, P):
    return rub_step_force(xn0, xn1, slip, f_t_prev, lam, p[:, P.stop], p[:, P.eps_n],
                          p[:, P.eps_t], p[:, P.c_rub], p[:, P.mu], p[:, P.dt])


# Many arguments on purpose: the same inputs as located_ti, for a group of variants.
def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``located_ti`` for a group of G variants (rows p, ip, h of par, ipar, hist), in place
    on g (G, 3), J (G, 3, 3) and extra (G, EXTRA.n)."""
    P, I, E = lay.PAR, lay.IPAR, lay.EXTRA
    rows = np.arange(len(p))
    ni, ti_, sg = ip[:, I.n_idx], ip[:, I.t_idx], ip[:, I.n_sign].astype(float)
    on = ip[:, I.rub] == 1
    xn0, xn1 = sg * xo[rows, ni], sg * x[rows, ni]
    slip = x[rows, ti_] - xo[rows, ti_] + p[:, P.surf]
    f_t_prev = h[:, lay.HIST.f_t]
    r = _means_np(p, xn0, xn1, slip, f_t_prev, lam, P)
    dfn, dft_n, dft_t = r.dFN_dxn, r.dFT_dxn, r.dFT_dxt
    ev = r.event
    if ev.any():
        d = 1e-8 * (np.abs(xn1 - xn0) + np.abs(slip)) + 1e-15
        rn = _means_np(p, xn0, xn1 + d, slip, f_t_prev, lam, P)
        rt = _means_np(p, xn0, xn1, slip + d, f_t_prev, lam, P)
        dfn = np.where(ev, (rn.F_N - r.F_N) / d, dfn)
        dft_n = np.where(ev, (rn.F_T - r.F_T) / d, dft_n)
        dft_t = np.where(ev, (rt.F_T - r.F_T) / d, dft_t)
    g[rows, ni] += np.where(on, 2 * sg * r.F_N, 0.0)
    g[rows, ti_] -= np.where(on, 2 * r.F_T, 0.0)
    J[rows, ni, ni] += np.where(on, 2 * dfn, 0.0)
    J[rows, ti_, ni] -= np.where(on, 2 * sg * dft_n, 0.0)
    J[rows, ti_, ti_] -= np.where(on, 2 * dft_t, 0.0)
    extra[:, E.f_n] = np.where(on, r.F_N_end, 0.0)
    extra[:, E.f_t] = np.where(on, r.F_T_end, 0.0)
    extra[:, E.state] = np.where(on, r.state, NO_CONTACT)


# Many arguments on purpose: the same inputs as endpoint_ti, for a group of variants.
def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``endpoint_ti`` for a group of variants, in place (as ``located_np``)."""
    P, I, E = lay.PAR, lay.IPAR, lay.EXTRA
    dvdx = 2.0 / p[:, P.dt]
    xd = dvdx[:, None] * (x - xo) - vo
    rows = np.arange(len(p))
    ni, ti_, sg = ip[:, I.n_idx], ip[:, I.t_idx], ip[:, I.n_sign].astype(float)
    on = ip[:, I.rub] == 1
    slip = x[rows, ti_] - xo[rows, ti_] + p[:, P.surf]
    r = rub_force(sg * x[rows, ni], sg * xd[rows, ni], slip, h[:, lay.HIST.f_t], lam,
                  p[:, P.stop], p[:, P.eps_n], p[:, P.eps_t], p[:, P.c_rub], p[:, P.mu], dvdx)
    F_N, F_T = np.where(on, r.F_N, 0.0), np.where(on, r.F_T, 0.0)
    g[rows, ni] += sg * F_N
    g[rows, ti_] -= F_T
    J[rows, ni, ni] += np.where(on, r.dFN_dxn, 0.0)
    J[rows, ti_, ni] -= np.where(on, sg * r.dFT_dxn, 0.0)
    J[rows, ti_, ti_] -= np.where(on, r.dFT_dxt, 0.0)
    extra[:, E.f_n], extra[:, E.f_t] = F_N, F_T
    extra[:, E.state] = np.where(on, r.state, NO_CONTACT)


# Many arguments on purpose: the counts' arrays and the rows they go to.
def accumulate_np(stats, hist, k, ka, ex, a, lay) -> None:  # noqa: PLR0913
    """``accumulate_ti`` for rows k (extras ex), counted where a (rows ka = k[a])."""
    S, E = lay.STATS, lay.EXTRA
    contact, stick = ex[:, E.state] > IN_CONTACT, ex[:, E.state] > STICK
    stats[ka, S.contact] += contact[a]
    stats[ka, S.impacts] += (contact & (hist[k, lay.HIST.state] < IN_CONTACT))[a]
    stats[ka, S.stick] += stick[a]
    stats[ka, S.f_n_max] = np.maximum(stats[ka, S.f_n_max], ex[a, E.f_n])


def carry_np(hist, k, ex, lay) -> None:
    """``carry_ti`` for rows k; the NumPy step has no multiplier (pure penalty)."""
    H, E = lay.HIST, lay.EXTRA
    hist[k, H.f_t] = ex[:, E.f_t]
    hist[k, H.f_n] = ex[:, E.f_n]
    hist[k, H.state] = ex[:, E.state]
    hist[k, H.lam] = 0.0


def results(stats, batch, table, length, lay) -> dict:
    """The rub's columns of the results table (``ensemble.engine.results``): over the
    window of ``length`` revolutions (stats: the variants' rows)."""
    S = lay.STATS
    V = len(stats)
    steps = np.where(stats[:, S.steps] > 0, stats[:, S.steps], np.nan)
    contact = stats[:, S.contact]
    n_idx, sign = int(batch.ipar[0, lay.IPAR.n_idx]), float(batch.ipar[0, lay.IPAR.n_sign])
    reach = stats[:, S.max + n_idx] if sign > 0 else -stats[:, S.min + n_idx]
    return {
        "contact_fraction": contact / steps,
        "stick_fraction": np.where(contact > 0, stats[:, S.stick] / np.maximum(contact, 1),
                                   np.nan),
        "impacts_per_rev": stats[:, S.impacts] / length,
        "max_normal_force_N": stats[:, S.f_n_max],
        "rub_contact": contact > 0,
        "max_penetration_m": np.where(table["rub"], np.maximum(
            reach - batch.par[:V, lay.PAR.stop], 0.0), np.nan),
    }
