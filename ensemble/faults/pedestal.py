"""Loosened bearing pedestal: piecewise-linear base stiffness and damping (docs/model.md s. 4).

y_p is the pedestal's vertical displacement (m): y_p < 0 pressed into the base, 0 <= y_p
lifted off (held by the intact bolts, k_b1), y_p > delta_1 the loosened bolts stretched too.
Restoring force on the pedestal, F = F_k(y_p) + c_eff(y_p) y_p', with

- ``HEALTHY``: F_k = k_b y_p, c = c_b (no looseness);
- ``EXACT`` [2]: F_k = k_b y_p (y_p < 0); k_b1 y_p (0 <= y_p <= delta_1);
  k_b1 y_p + k_b2 (y_p - delta_1) (y_p > delta_1), the secant law written as a force;
- ``SIMPLIFIED`` [3]: F_k = k_b y_p (y_p < 0); k_b1 y_p (0 <= y_p < delta_1);
  k_b1 delta_1 + k_b (y_p - delta_1) (y_p >= delta_1): continuous, tangent k_b outside;

and damping [4] c_b1 on [0, delta_1), c_b elsewhere, plus beta times the tangent stiffness
of the branch when Rayleigh's beta acts on the whole structure (``beta_s`` = beta, else 0).

Two step treatments (``IntegrationSettings.switching``):

- ``pedestal_step_force`` (``located``, the default): the mean force over a time step whose
  path y(tau) = y0 + tau (y1 - y0), tau in [0, 1], crosses the branch edges at located
  instants. The stiffness part is the mean of F_k along the path, split at the crossed
  edges (each piece is linear, so its mean is exact): F_k_bar = sum_i w_i (F_k(a_i) +
  F_k(a_i+1)) / 2, w_i the share of the path in piece i; this is the discrete gradient
  (V(y1) - V(y0)) / (y1 - y0) of the spring energy V, so the step conserves energy across an
  edge. The damping part is exact for any path: c(y) y' = d D(y) / dt with D(y) the integral
  of the branch coefficient, so its impulse over the step is D(y1) - D(y0) and its mean
  (D(y1) - D(y0)) / dt, i.e. the secant coefficient [D(y1) - D(y0)] / (y1 - y0) times the
  step's mean velocity. Both are continuous in y1, so the implicit step always has a root.
- ``pedestal_force`` (``endpoint``, the former scheme): the force at the step's end with the
  damping branch of ``y_prev``, the position at the start of the step (an implicit step
  across the damping jump c_b + beta k_b = 19 kN s/m pressed, 127 N s/m lifted at kappa = 4
  can have no root with the end branch). First order at a switch.

The laws are vectorised over variants; their Taichi versions (``*_ti``, the same laws for one
variant) follow them, then what the engine needs to carry the pedestal (``ensemble.faults``).
"""

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import taichi as ti

from ..model.modal import slowest_decay_rate
from .parameters import Parameter, VariantError, row_name

HEALTHY, EXACT, SIMPLIFIED = 0, 1, 2  # the laws of the module doc

LAWS = {"exact": EXACT, "simplified": SIMPLIFIED}


@dataclass(frozen=True)
class PedestalForce:
    F: np.ndarray  # N, restoring force on the pedestal (acts along -y_p when positive)
    dF_dy: np.ndarray  # N/m, tangent stiffness
    dF_dv: np.ndarray  # N s/m, damping of the branch
    lifted: np.ndarray  # bool, y_p > 0 on a loosened pedestal (a bolted one never lifts)


def _branches(y, law, delta_1):
    """Masks (below, gap, above) of the law's branches at y."""
    loose = law != HEALTHY
    below = (y < 0) | ~loose
    gap = loose & (y >= 0) & np.where(law == EXACT, y <= delta_1, y < delta_1)
    return below, gap, loose & ~below & ~gap


def _spring(y, law, k_b, k_b1, k_b2, delta_1):
    """(F_k, tangent stiffness) of the base spring at y: the force laws of the module doc."""
    below, gap, above = _branches(y, law, delta_1)
    exact_above = above & (law == EXACT)
    d1 = np.where(np.isfinite(delta_1), delta_1, 0.0)  # delta_1 = inf: never "above"
    Fk = np.where(below, k_b * y, 0.0)
    Fk = np.where(gap, k_b1 * y, Fk)
    Fk = np.where(exact_above, k_b1 * y + k_b2 * (y - d1), Fk)
    Fk = np.where(above & ~exact_above, k_b1 * d1 + k_b * (y - d1), Fk)
    kt = np.where(gap, k_b1, np.where(exact_above, k_b1 + k_b2, k_b))
    return Fk, kt


# Many arguments on purpose: the law's inputs one by one, as in its Taichi version.
def _damping(gap, above, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s):  # noqa: PLR0913
    """Damping coefficient (N s/m) of a branch: c_b1 in the gap, c_b elsewhere, plus beta_s
    times the branch's tangent stiffness."""
    kt = np.where(gap, k_b1, np.where(above & (law == EXACT), k_b1 + k_b2, k_b))
    return np.where(gap, c_b1, c_b) + beta_s * kt


# Many arguments on purpose: the law's inputs one by one, as in its Taichi version.
def pedestal_force(y, v, y_prev, law, k_b, c_b, k_b1, c_b1, k_b2, delta_1,  # noqa: PLR0913
                   beta_s) -> PedestalForce:
    """Restoring force of the pedestal base at displacement y (m) and velocity v (m/s);
    the damping branch is that of y_prev (m), the position at the start of the step."""
    y, v, law = np.asarray(y, float), np.asarray(v, float), np.asarray(law)
    loose = law != HEALTHY
    Fk, kt = _spring(y, law, k_b, k_b1, k_b2, delta_1)
    _, gap0, above0 = _branches(np.asarray(y_prev, float), law, delta_1)
    c = _damping(gap0, above0, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s)
    return PedestalForce(Fk + c * v, kt, c, loose & (y > 0))


@dataclass(frozen=True)
class PedestalStep:
    F: np.ndarray  # N, mean restoring force over the step (stiffness and damping parts)
    dF_dy1: np.ndarray  # N/m, its derivative with respect to the end position y1
    lifted: np.ndarray  # bool, lifted at the end of the step
    event: np.ndarray  # bool, the step crosses a branch edge


# Many arguments on purpose: the law's inputs one by one, as in its Taichi version.
def pedestal_step_force(y0, y1, dt, law, k_b, c_b, k_b1, c_b1, k_b2, delta_1,  # noqa: PLR0913
                        beta_s) -> PedestalStep:
    """Mean base force over a step from y0 to y1 (m) of length dt (s), the branch edges
    0 and delta_1 located on the path (module doc, ``located``)."""
    y0, y1, law = np.asarray(y0, float), np.asarray(y1, float), np.asarray(law)
    loose = law != HEALTHY
    lo, hi = np.minimum(y0, y1), np.maximum(y0, y1)
    # Path pieces [lo, p1] pressed, [p1, p2] in the gap, [p2, hi] past delta_1 (a healthy
    # pedestal is pressed throughout).
    p1 = np.where(loose, np.clip(0.0, lo, hi), hi)
    p2 = np.where(loose, np.clip(np.asarray(delta_1, float), lo, hi), hi)
    F = [_spring(p, law, k_b, k_b1, k_b2, delta_1)[0] for p in (lo, p1, p2, hi)]
    length = hi - lo
    pieces = ((p1 - lo) * (F[0] + F[1]) + (p2 - p1) * (F[1] + F[2])
              + (hi - p2) * (F[2] + F[3]))
    F1, kt1 = _spring(y1, law, k_b, k_b1, k_b2, delta_1)
    b0, b1 = _branch_index(y0, law, delta_1), _branch_index(y1, law, delta_1)
    event = b0 != b1
    # Within one branch the spring is linear along the path: its mean is that of the ends.
    Fk = np.where(event, 0.5 * pieces / np.where(event, length, 1.0), 0.5 * (F[0] + F[3]))
    none = np.zeros_like(length, dtype=bool)
    c_below = _damping(none, none, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s)
    c_gap = _damping(~none, none, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s)
    c_above = _damping(none, ~none, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s)
    dD = np.sign(y1 - y0) * ((p1 - lo) * c_below + (p2 - p1) * c_gap + (hi - p2) * c_above)
    # d Fk_bar / d y1: k_t / 2 within a branch; (F_k(y1) - Fk_bar) / (y1 - y0) across edges.
    wide = event & (length > 1e-12 * (np.abs(y0) + np.abs(y1) + 1e-12))
    dFk = np.where(wide, (F1 - Fk) / np.where(wide, y1 - y0, 1.0), 0.5 * kt1)
    _, gap1, above1 = _branches(y1, law, delta_1)
    c1 = _damping(gap1, above1, law, c_b, c_b1, k_b, k_b1, k_b2, beta_s)
    rate = 1.0 / dt  # (multiplied by: a division would sit on the Newton solve's path)
    return PedestalStep(Fk + dD * rate, dFk + c1 * rate, loose & (y1 > 0), event)


def _branch_index(y, law, delta_1):
    """0 pressed (or healthy), 1 in the gap, 2 past delta_1."""
    _, gap, above = _branches(y, law, delta_1)
    return np.where(gap, 1, np.where(above, 2, 0))


# -- Taichi versions of the laws above (same equations), for ensemble.kernels.newmark -------
@ti.func
def branch_ti(y: ti.f64, law: ti.i32, delta_1: ti.f64) -> ti.i32:
    """0 pressed (or healthy), 1 lifted within delta_1, 2 past delta_1."""
    b = 0
    if law != HEALTHY and y >= 0.0:
        in_gap = y <= delta_1 if law == EXACT else y < delta_1
        b = 1 if in_gap else 2
    return b


@ti.func
def spring_ti(y: ti.f64, law: ti.i32, k_b: ti.f64, k_b1: ti.f64, k_b2: ti.f64,
           delta_1: ti.f64):
    """[F_k, tangent stiffness] of the base spring at y (``ensemble.faults.pedestal._spring``)."""
    b = branch_ti(y, law, delta_1)
    fk = k_b * y
    kt = k_b
    if b == 1:
        fk = k_b1 * y
        kt = k_b1
    elif b == 2:
        if law == EXACT:
            fk = k_b1 * y + k_b2 * (y - delta_1)
            kt = k_b1 + k_b2
        else:
            fk = k_b1 * delta_1 + k_b * (y - delta_1)
    return ti.Vector([fk, kt], dt=ti.f64)


@ti.func
def damping_ti(b: ti.i32, law: ti.i32, k_b: ti.f64, c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64,
            k_b2: ti.f64, beta_s: ti.f64) -> ti.f64:
    """Damping coefficient of branch b (0 pressed, 1 gap, 2 past delta_1), N s/m."""
    c = c_b + beta_s * k_b
    if b == 1:
        c = c_b1 + beta_s * k_b1
    elif b == 2 and law == EXACT:
        c = c_b + beta_s * (k_b1 + k_b2)
    return c


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def pedestal_force_ti(y: ti.f64, v: ti.f64, y_prev: ti.f64, law: ti.i32, k_b: ti.f64,  # noqa: PLR0913
                   c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64, delta_1: ti.f64,
                   beta_s: ti.f64):
    """Returns [F, dF/dy, dF/dv, lifted] (a healthy, bolted pedestal never lifts); the
    damping branch is that of y_prev, the position at the start of the step."""
    sp = spring_ti(y, law, k_b, k_b1, k_b2, delta_1)
    c_eff = damping_ti(branch_ti(y_prev, law, delta_1), law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    lifted = 1.0 if (y > 0.0 and law != HEALTHY) else 0.0
    return ti.Vector([sp[0] + c_eff * v, sp[1], c_eff, lifted], dt=ti.f64)


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def _spring_on_path(p: ti.f64, lo: ti.f64, hi: ti.f64, f_lo: ti.f64, f_hi: ti.f64,  # noqa: PLR0913
                    law: ti.i32, k_b: ti.f64, k_b1: ti.f64, k_b2: ti.f64, delta_1: ti.f64):
    """F_k(p) for lo <= p <= hi, given F_k(lo) and F_k(hi): evaluated only where p is
    neither end (a switch inside the step, rare)."""
    f = f_lo
    if p == hi:
        f = f_hi
    elif p != lo:
        f = spring_ti(p, law, k_b, k_b1, k_b2, delta_1)[0]
    return f


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def pedestal_step_force_ti(  # noqa: PLR0913
        y0: ti.f64, y1: ti.f64, dt: ti.f64, law: ti.i32, k_b: ti.f64,
        c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64,
        delta_1: ti.f64, beta_s: ti.f64):
    """Twin of ``ensemble.faults.pedestal.pedestal_step_force`` (the located step). Returns
    [F_bar, dF_bar/dy1, lifted at the end, event]."""
    lo = ti.min(y0, y1)
    hi = ti.max(y0, y1)
    p1 = hi
    p2 = hi
    if law != HEALTHY:
        p1 = ti.min(ti.max(0.0, lo), hi)
        p2 = ti.min(ti.max(delta_1, lo), hi)
    # The spring at the ends; at p1 and p2 only where the step crosses an edge, and there
    # only where they lie inside the path (else they are an end, and its value is taken:
    # the same function of the same number)
    s_lo = spring_ti(lo, law, k_b, k_b1, k_b2, delta_1)
    s_hi = spring_ti(hi, law, k_b, k_b1, k_b2, delta_1)
    f_lo = s_lo[0]
    f_hi = s_hi[0]
    end = s_hi if y1 >= y0 else s_lo  # the spring at y1
    length = hi - lo
    b0 = branch_ti(y0, law, delta_1)
    b1 = branch_ti(y1, law, delta_1)
    fk = 0.5 * (f_lo + f_hi)  # within one branch: linear along the path
    if b0 != b1:
        f_p1 = _spring_on_path(p1, lo, hi, f_lo, f_hi, law, k_b, k_b1, k_b2, delta_1)
        f_p2 = _spring_on_path(p2, lo, hi, f_lo, f_hi, law, k_b, k_b1, k_b2, delta_1)
        fk = 0.5 * ((p1 - lo) * (f_lo + f_p1) + (p2 - p1) * (f_p1 + f_p2)
                    + (hi - p2) * (f_p2 + f_hi)) / length
    c0 = damping_ti(0, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    c1 = damping_ti(1, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    c2 = damping_ti(2, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    sgn = 1.0 if y1 > y0 else (-1.0 if y1 < y0 else 0.0)
    dd = sgn * ((p1 - lo) * c0 + (p2 - p1) * c1 + (hi - p2) * c2)
    dfk = 0.5 * end[1]
    if b0 != b1 and length > 1e-12 * (ti.abs(y0) + ti.abs(y1) + 1e-12):
        dfk = (end[0] - fk) / (y1 - y0)
    c_end = c1 if b1 == 1 else (c2 if b1 == 2 else c0)  # damping_ti(b1, ...)
    lifted = 1.0 if (y1 > 0.0 and law != HEALTHY) else 0.0
    event = 1.0 if b0 != b1 else 0.0
    rate = 1.0 / dt
    return ti.Vector([fk + dd * rate, dfk + c_end * rate, lifted, event], dt=ti.f64)


# -- the pedestal in the engine (ensemble.faults) --------------------------------------------
NAME = "pedestal"  # its name in a fault set (``faults`` column, ensemble.engine.variants)
SWITCH = "looseness"  # the variant column (bool) that loosens the pedestal
OPTIONAL = False  # present in every rotor (the engine needs it)
SECTION = None  # its [pedestal.NAME] is one of the rotor file's own tables
DOFS = ("yp",)  # the physical DOFs its force acts on (``ensemble.kernels.layout.Q``)
OBSERVED = ("brg_y", "brg_z")  # y, z of the node whose bearing sits on the pedestal
OUTPUTS = ("brg_y", "brg_z", "yp")  # its output DOFs, in the results' order
PARAMETERS = (
    Parameter("kappa", -4.0, 12.0, meaning="bolt stiffness, k_b1 = 2 x 10^kappa N/m"),
    Parameter("k_b1", 0.0, math.inf, "N/m", low_open=True, meaning="lifted stiffness"),
    Parameter("c_b1", 0.0, math.inf, "N s/m", meaning="lifted damping"),
    Parameter("k_b2", 0.0, math.inf, "N/m",
              meaning="loosened bolts past delta_1 (default k_b - k_b1)"),
    Parameter("delta_1", 0.0, math.inf, "m", low_open=True, infinite=True,
              meaning="clearance of the loosened bolts (default inf: 'delta_1 > y_p')"),
)
CHOICES = {"pedestal_law": tuple(LAWS)}
DEFAULT_KAPPA = 4.0  # the source's speed study: k_b1 = 2e4 N/m, c_b1 = 125 N s/m


def c_b1_of_kappa(kappa):
    """The source's tie of damping to bolt stiffness: c_b1 = 2000 / 2^(8 - kappa) N s/m."""
    return 2000.0 / 2.0 ** (8.0 - np.asarray(kappa, dtype=float))


def k_b1_of_kappa(kappa):
    """k_b1 = 2 x 10^kappa N/m (docs/model.md s. 4)."""
    return 2.0 * 10.0 ** np.asarray(kappa, dtype=float)


def physical_dofs(model) -> dict:
    """Its DOFs in the full model ``model`` (``RotorModel``): the pedestal's y_p and the y, z
    of the node whose bearing sits on it (the engine takes one pedestal)."""
    node = next(b.node for b in model.spec.bearings if b.pedestal)
    return {"yp": model.pedestal_dof(model.pedestal_names[0]), "brg_y": model.dof(node, "y"),
            "brg_z": model.dof(node, "z")}


def fill_variants(df, spec, defaults: dict, check) -> None:
    """The pedestal's columns of a variant table where not given: delta_1 = inf, the law of
    ``defaults`` (the integration settings'), and the bolts: kappa or k_b1 (default kappa
    4), c_b1 from the source's rule, k_b2 = k_b - k_b1 (k_b of the rotor file's pedestal,
    ``spec``). ``check(df, col, rows)``: the range check of the given values, made before
    anything is derived from them."""
    for col, val in {"delta_1": math.inf, "pedestal_law": defaults["pedestal_law"]}.items():
        df[col] = df[col].fillna(val) if col in df else val
    for col in ("k_b1", "c_b1", "k_b2", "kappa"):
        if col in df:
            df[col] = pd.to_numeric(df[col], errors="coerce")
            check(df, col, df[col].notna().to_numpy())
    kappa = df["kappa"] if "kappa" in df else pd.Series([np.nan] * len(df))
    k_given = df["k_b1"] if "k_b1" in df else pd.Series([np.nan] * len(df))
    agree = np.isclose(k_b1_of_kappa(kappa.to_numpy(float)), k_given.to_numpy(float),
                       rtol=1e-9)  # a table prepared before carries both
    both = kappa.notna() & k_given.notna() & ~agree
    if both.any():
        r = int(np.flatnonzero(both)[0])
        raise VariantError(f"{row_name(df, r)}: give 'kappa' or 'k_b1', not both")
    kappa = kappa.where(kappa.notna() | k_given.notna(), DEFAULT_KAPPA)
    with np.errstate(divide="ignore", invalid="ignore"):
        df["kappa"] = kappa.where(kappa.notna(), np.log10(k_given / 2.0)).astype(float)
    df["k_b1"] = k_given.where(k_given.notna(), k_b1_of_kappa(df["kappa"])).astype(float)
    c_given = df["c_b1"] if "c_b1" in df else pd.Series([np.nan] * len(df))
    df["c_b1"] = c_given.where(c_given.notna(), c_b1_of_kappa(df["kappa"])).astype(float)
    k2 = df["k_b2"] if "k_b2" in df else pd.Series([np.nan] * len(df))
    k_base = spec.pedestals[0].k_base
    df["k_b2"] = k2.where(k2.notna(), np.maximum(k_base - df["k_b1"], 0.0)).astype(float)


def stiffest_springs(table, lin, lay) -> list:
    """The pedestal's spring in its stiffest state, for the time-step rule: pressed on its
    base (k_b), or past delta_1 under the exact law (k_b1 + k_b2 where that is stiffer)."""
    loose = table[SWITCH].to_numpy(bool)
    exact = table["pedestal_law"].to_numpy() == "exact"
    k_top = np.where(loose & exact & np.isfinite(table["delta_1"].to_numpy(float)),
                     np.maximum(lin.k_base, table["k_b1"] + table["k_b2"]), lin.k_base)
    return [(lay.Q_PED, k_top)]


def lifted_decay_rate(lin, table, lay) -> np.ndarray:
    """Slowest decay rate (1/s) of the reduced rotor with the pedestal lifted (k_b1, c_b1 +
    beta_s k_b1 in place of the base), per row: with a weak bolt its slowest mode is the
    pedestal's overdamped creep back, far slower than any mode of the healthy rotor."""
    pairs, where = np.unique(np.column_stack([table["k_b1"].to_numpy(float),
                                              table["c_b1"].to_numpy(float)]),
                             axis=0, return_inverse=True)
    sigma = np.empty(len(pairs))
    for i, (k, c) in enumerate(pairs):
        K, C = lin.K.copy(), lin.C.copy()
        K[lay.Q_PED, lay.Q_PED] += k
        C[lay.Q_PED, lay.Q_PED] += c + lin.beta_s * k
        sigma[i] = slowest_decay_rate(lin.M, K, C)
    return sigma[np.asarray(where).reshape(-1)]


def slowest_decay(table, lin, lay):
    """(sigma per row, 1/s; inf where the pedestal is bolted, why) for the transient rule: a
    loosened pedestal decays at its lifted state's rate where that is the slower."""
    loose = table[SWITCH].to_numpy(bool)
    sigma = np.where(loose, lifted_decay_rate(lin, table, lay), math.inf)

    def why(r: int) -> str:
        c = table["c_b1"].iloc[r] + lin.beta_s * table["k_b1"].iloc[r]
        return (f"the loosened pedestal's slowest mode decays at {sigma[r]:.3g} 1/s (k_b1 = "
                f"{table['k_b1'].iloc[r]:g} N/m, c_b1 + beta k_b1 = {c:g} N s/m)")

    advice = "give k_b1 and c_b1 > 0 (kappa >= 0 with the source's c_b1)"
    return sigma, why, advice

PAR = ("k_b", "c_b", "k_b1", "c_b1", "k_b2", "delta_1", "beta_s")  # N/m, N s/m, m, s
IPAR = ("law",)  # HEALTHY, EXACT or SIMPLIFIED
HIST = ("lifted",)  # 1 while y_p > 0 (lifted off its base)
STATS = ("lift", "base_contacts")  # lifted steps, landings on the base
EXTRA = ("lifted",)
EXTRA_START = (0.0,)
RECORD = ()  # y_p is an output DOF already
TWIN_SCALED = ()


def pack(table, ctx, par, ipar, lay) -> None:
    """The pedestal's columns: the base (from the rotor file), the loosened bolts (per
    variant) and its law (HEALTHY without looseness)."""
    P = lay.PAR
    loose = table["looseness"].to_numpy(bool)
    par[:, P.k_b] = ctx.lin.k_base
    par[:, P.c_b] = ctx.lin.c_base
    par[:, P.k_b1] = table["k_b1"].to_numpy(float)
    par[:, P.c_b1] = table["c_b1"].to_numpy(float)
    par[:, P.k_b2] = table["k_b2"].to_numpy(float)
    par[:, P.delta_1] = table["delta_1"].to_numpy(float)
    par[:, P.beta_s] = ctx.lin.beta_s
    ipar[:, lay.IPAR.law] = np.where(~loose, HEALTHY, table["pedestal_law"].map(LAWS).to_numpy())


def start_history(hist, u, lay) -> None:
    """Lifted where the start has y_p > 0."""
    hist[:, lay.HIST.lifted] = (u[:, lay.Q_PED] > 0).astype(float)


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """Adds 2 x the step's mean base force along y_p(xo) -> y_p(x) (``pedestal_step_force``)
    to g and its derivative to J."""
    q = lay.Q_PED
    p = pedestal_step_force_ti(xo[q], x[q], par[lay.PAR.dt], ipar[lay.IPAR.law],
                               par[lay.PAR.k_b], par[lay.PAR.c_b], par[lay.PAR.k_b1],
                               par[lay.PAR.c_b1], par[lay.PAR.k_b2],
                               par[lay.PAR.delta_1], par[lay.PAR.beta_s])
    g[q] += 2.0 * p[0]
    J[q, q] += 2.0 * p[1]
    extra[lay.EXTRA.lifted] = p[2]
    return g, J, extra


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """Adds the base force at the step's end (damping branch of the step's start) to g and
    its derivative, the damping's included, to J."""
    dvdx = 2.0 / par[lay.PAR.dt]
    xd = dvdx * (x - xo) - vo
    q = lay.Q_PED
    p = pedestal_force_ti(x[q], xd[q], xo[q], ipar[lay.IPAR.law], par[lay.PAR.k_b],
                          par[lay.PAR.c_b], par[lay.PAR.k_b1], par[lay.PAR.c_b1],
                          par[lay.PAR.k_b2], par[lay.PAR.delta_1], par[lay.PAR.beta_s])
    g[q] += p[0]
    J[q, q] += p[1] + p[2] * dvdx
    extra[lay.EXTRA.lifted] = p[3]
    return g, J, extra


@ti.func
def accumulate_ti(extra, stats: ti.template(), hist: ti.template(), lay: ti.template()):
    """Window counts: lifted steps, and landings (lifted before, pressed now)."""
    if extra[lay.EXTRA.lifted] > 0.5:
        stats[lay.STATS.lift] += 1.0
    elif hist[lay.HIST.lifted] > 0.5:
        stats[lay.STATS.base_contacts] += 1.0


@ti.func
def carry_ti(extra, lam: ti.f64, hist: ti.template(), lay: ti.template()):
    hist[lay.HIST.lifted] = extra[lay.EXTRA.lifted]


# Many arguments on purpose: the same inputs as located_ti, for a group of variants.
def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``located_ti`` for a group of variants, in place on g, J and extra."""
    P, q = lay.PAR, lay.Q_PED
    r = pedestal_step_force(xo[:, q], x[:, q], p[:, P.dt], ip[:, lay.IPAR.law], p[:, P.k_b],
                            p[:, P.c_b], p[:, P.k_b1], p[:, P.c_b1], p[:, P.k_b2],
                            p[:, P.delta_1], p[:, P.beta_s])
    g[:, q] += 2 * r.F
    J[:, q, q] += 2 * r.dF_dy1
    extra[:, lay.EXTRA.lifted] = r.lifted


# Many arguments on purpose: the same inputs as endpoint_ti, for a group of variants.
def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``endpoint_ti`` for a group of variants, in place on g, J and extra."""
    P, q = lay.PAR, lay.Q_PED
    dvdx = 2.0 / p[:, P.dt]
    xd = dvdx[:, None] * (x - xo) - vo
    r = pedestal_force(x[:, q], xd[:, q], xo[:, q], ip[:, lay.IPAR.law], p[:, P.k_b],
                       p[:, P.c_b], p[:, P.k_b1], p[:, P.c_b1], p[:, P.k_b2], p[:, P.delta_1],
                       p[:, P.beta_s])
    g[:, q] += r.F
    J[:, q, q] += r.dF_dy + r.dF_dv * dvdx
    extra[:, lay.EXTRA.lifted] = r.lifted


# Many arguments on purpose: the counts' arrays and the rows they go to.
def accumulate_np(stats, hist, k, ka, ex, a, lay) -> None:  # noqa: PLR0913
    """``accumulate_ti`` for rows k (extras ex), counted where a (rows ka = k[a])."""
    lifted = ex[:, lay.EXTRA.lifted] > 0.5
    stats[ka, lay.STATS.lift] += lifted[a]
    stats[ka, lay.STATS.base_contacts] += (~lifted & (hist[k, lay.HIST.lifted] > 0.5))[a]


def carry_np(hist, k, ex, lay) -> None:
    hist[k, lay.HIST.lifted] = ex[:, lay.EXTRA.lifted]


def results(stats, batch, table, length, lay) -> dict:
    """The pedestal's columns of the results table, over the window (``length`` revs)."""
    steps = np.where(stats[:, lay.STATS.steps] > 0, stats[:, lay.STATS.steps], np.nan)
    return {"liftoff_fraction": stats[:, lay.STATS.lift] / steps,
            "base_contacts_per_rev": stats[:, lay.STATS.base_contacts] / length}
