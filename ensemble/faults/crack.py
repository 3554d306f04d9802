"""Breathing transverse crack on a shaft element: Mayes's law as ROSS implements it.

The crack sits on the shaft element the rotor file names,

    [crack]
    element = 22        # the element (1 ... n_elements), between nodes 22 and 23
    depth = 0.3         # crack depth / shaft diameter (ROSS's depth_ratio), 0 ... 0.5

and its depth is a variant column (``crack_depth``, default the file's). It is present only
in a rotor whose file has the table, and acts in the rows that switch it on (the column
``crack``, or ``faults = ["crack"]``; the source's case names leave it off).

**The element as a cantilever.** The element (length L, E I, Timoshenko factor phi) seen
from its left node has the tip compliance Co = [[c1, 0, 0, c2], [0, c1, -c2, 0], [0, -c2,
c3, 0], [c2, 0, 0, c3]] / (E I), c1 = L^3 (1 + phi / 4) / 3, c2 = L^2 / 2, c3 = L, on (x, y,
rotation about x, rotation about y) of ROSS's frame. The crack adds its local flexibility
to the rotations, Cc = Co + (1 - nu^2) / (E R^3) [[0, 0, 0, 0], [0, 0, 0, 0], [0, 0, c55,
c45], [0, 0, c45, c44]] (R the shaft's radius), from linear fracture mechanics
(Dimarogonas and Papadopoulos): with the strip of the cross-section at xi along the crack's
front (height h = 2 sqrt(R^2 - xi^2), crack depth a(xi) in it), the stress intensity of a
moment about the front (bending in the strip: F_b) and about its normal (tension in the
strip, proportional to xi: F_t), Tada's strip corrections

    F_t(s) = sqrt(tan(l) / l) (0.752 + 2.02 s + 0.37 (1 - sin l)^3) / cos l,
    F_b(s) = sqrt(tan(l) / l) (0.923 + 0.199 (1 - sin l)^4) / cos l,   l = pi s / 2,

and k_5 = 4 sqrt(R^2 - xi^2) / (pi R^4) sqrt(pi a) F_b(a / h), k_4 = 4 xi / (pi R^4)
sqrt(pi a) F_t(a / h), the coefficients are

    c55 = 2 int int k_5^2,   c44 = int int k_4^2,   c45 = 4 int_{xi > 0} int k_4 k_5

over the crack (scaled to R = 1). These are the Papadopoulos table that ROSS ships, value for
value (``tests/test_crack.py``): c55 is the strain energy's second derivative, c44 half of it
and c45 a coupling the symmetric crack would not have, as the table has them. ko = Ko[0, 0],
kcx = Kc[0, 0], kcz = Kc[1, 1] (Ko = Co^-1, Kc = Cc^-1) are the element's tip stiffnesses,
closed and open.

**Mayes's breathing** (ROSS's ``Crack.mayes``): with th the rotor angle (the unbalance at
phase 0 points at th from +y towards +z; the crack's axis sits at th - 90 deg), the
stiffnesses along and across the crack's axis are ke = (ko + kcx) / 2 + (ko - kcx) / 2
cos th and kn = (ko + kcz) / 2 + (ko - kcz) / 2 cos th (closed at th = 0, open at pi), and
the element's tip stiffness in the y plane is k_y = sin^2 th ke + cos^2 th kn, in the z
plane k_z = cos^2 th ke + sin^2 th kn; their coupling is dropped, as ROSS drops it. So the
crack takes (ko - k_p) delta_p t_p off the element's stiffness in plane p, with

    delta_y = y_b - y_a - L theta_z,a,   delta_z = z_b - z_a + L theta_y,a

(theta_z = dy/dx, -theta_y = dz/dx; a, b the element's left and right nodes) and t_p the
vector with t_p . u = delta_p: in the engine's convention (M q'' + C q' + K q = F - f) the
crack's force is f = -(ko - k_p(th)) delta_p t_p on (y_a, theta_z,a, y_b) and (z_a,
theta_y,a, z_b). The step takes it at both of its ends (the trapezoid of average
acceleration, second order; its Jacobian is the end's -(ko - k_p) t_p t_p^T), for both
switching treatments, since the law has no switch of its own.

The crack's stiffness does not depend on the deflection: it breathes with the shaft's angle
alone, and under the weight's sag it makes the 2x (and 3x) of a cracked rotor, resonant near
half (a third of) the first critical speed. ROSS's time response of the same rotor with the
same crack is the check (``tests/data/ross_crack_reference.json``).
"""

import functools
import math

import numpy as np
import taichi as ti
from scipy import integrate

from ..model.elements import shear_coefficient
from ..model.rotor_file import RotorFileError
from .parameters import Parameter, VariantError, row_name

# The declarations of a fault without state of its own, which the registry reads (this
# module's own, below, replace theirs)
from .stateless import *  # noqa: F403

NAME = "crack"
SWITCH = "crack"  # the variant column (bool) that opens the crack (a row's faults: "crack")
OPTIONAL = True  # only in a rotor whose file has [crack]
SECTION = "crack"
DOFS = ("crack_ya", "crack_za", "crack_tya", "crack_tza", "crack_yb", "crack_zb")
OBSERVED = ()
OUTPUTS = ()
MAX_DEPTH = 0.5  # linear fracture mechanics holds to half the diameter (Papadopoulos 2004)
PARAMETERS = (Parameter("crack_depth", 0.0, MAX_DEPTH,
                        meaning="crack depth / shaft diameter (ROSS's depth_ratio)"),)
CHOICES = {}

PAR = ("crack_ko", "crack_kx", "crack_kz", "crack_l")  # N/m, N/m, N/m, m


# -- the rotor file ---------------------------------------------------------------------
def parse_section(table, n_nodes: int) -> dict:
    """[crack]: ``element`` (an integer 1 ... n_nodes - 1) and ``depth`` (0 ... 0.5)."""
    if not isinstance(table, dict):
        raise RotorFileError("[crack]: a table with the keys element, depth")
    unknown = sorted(set(table) - {"element", "depth"})
    if unknown:
        raise RotorFileError(f"[crack].{unknown[0]}: unknown key; allowed keys in [crack]: "
                             "depth, element")
    for key in ("element", "depth"):
        if key not in table:
            raise RotorFileError(f"[crack].{key}: missing")
    e, d = table["element"], table["depth"]
    if isinstance(e, bool) or not isinstance(e, int) or not 1 <= e <= n_nodes - 1:
        raise RotorFileError(f"[crack].element: {e!r} is out of range; allowed integers "
                             f"1..{n_nodes - 1}")
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not 0 <= d <= MAX_DEPTH:
        raise RotorFileError(f"[crack].depth: {d!r} is out of range; allowed [0, "
                             f"{MAX_DEPTH}] (crack depth / shaft diameter)")
    return {"element": e, "depth": float(d)}


def present(spec) -> bool:
    return SECTION in spec.sections


def physical_dofs(model) -> dict:
    """y, z, theta_y, theta_z of the element's left node a and y, z of its right node b."""
    a = model.spec.sections[SECTION]["element"]
    return {"crack_ya": model.dof(a, "y"), "crack_za": model.dof(a, "z"),
            "crack_tya": model.dof(a, "theta_y"), "crack_tza": model.dof(a, "theta_z"),
            "crack_yb": model.dof(a + 1, "y"), "crack_zb": model.dof(a + 1, "z")}


def fill_variants(df, spec, defaults, check) -> None:
    """``crack_depth``: the file's where not given (0 in a rotor without [crack]); a row
    that switches the crack on needs a rotor with it."""
    if not present(spec) and df[SWITCH].any():
        r = int(np.flatnonzero(df[SWITCH].to_numpy(bool))[0])
        raise VariantError(f"{row_name(df, r)}, column 'crack': the rotor file has no [crack] "
                           "table (its element and depth)")
    depth = spec.sections[SECTION]["depth"] if present(spec) else 0.0
    df["crack_depth"] = df["crack_depth"].fillna(depth) if "crack_depth" in df else depth


# -- the crack's stiffnesses -------------------------------------------------------------
def _strip_tension(s):
    lam = np.pi * s / 2
    return np.sqrt(np.tan(lam) / lam) * (0.752 + 2.02 * s + 0.37 * (1 - np.sin(lam)) ** 3) \
        / np.cos(lam)


def _strip_bending(s):
    lam = np.pi * s / 2
    return np.sqrt(np.tan(lam) / lam) * (0.923 + 0.199 * (1 - np.sin(lam)) ** 4) / np.cos(lam)


@functools.lru_cache(maxsize=256)
def flexibility(a_over_r: float) -> tuple[float, float, float]:
    """(c44, c55, c45) of the module doc, dimensionless (times (1 - nu^2) / (E R^3)), for a
    crack of depth a = a_over_r R."""
    if a_over_r <= 0:
        return 0.0, 0.0, 0.0
    b = math.sqrt(2 * a_over_r - a_over_r**2)  # half the crack front

    def strip(xi: float, integrand) -> float:
        depth = math.sqrt(1 - xi * xi) - (1 - a_over_r)
        if depth <= 0:
            return 0.0
        h = 2 * math.sqrt(1 - xi * xi)
        return integrate.quad(lambda a: integrand(xi, a, h), 0.0, depth, limit=200)[0]

    def k5(xi, a, h):
        return 4 * math.sqrt(1 - xi * xi) / math.pi * math.sqrt(math.pi * a) \
            * _strip_bending(a / h)

    def k4(xi, a, h):
        return 4 * xi / math.pi * math.sqrt(math.pi * a) * _strip_tension(a / h)

    def over(f, lo):
        return integrate.quad(lambda xi: strip(xi, f), lo, b, limit=200)[0]

    c55 = 2 * over(lambda xi, a, h: k5(xi, a, h) ** 2, -b)
    c44 = over(lambda xi, a, h: k4(xi, a, h) ** 2, -b)
    c45 = 4 * over(lambda xi, a, h: k4(xi, a, h) * k5(xi, a, h), 0.0)
    return c44, c55, c45


def element_of(spec) -> dict:
    """The cracked element's L (m), E (Pa), nu, I (m^4), radius R (m) and phi."""
    e = spec.sections[SECTION]["element"] - 1
    sh, mat = spec.shaft, spec.material
    L, do, di = sh.element_lengths[e], sh.outer_diameters[e], sh.inner_diameters[e]
    area, inertia = math.pi * (do**2 - di**2) / 4, math.pi * (do**4 - di**4) / 64
    G = mat.E / (2 * (1 + mat.nu))
    phi = (12 * mat.E * inertia / (shear_coefficient(mat.nu, di, do) * G * area * L**2)
           if sh.shear_effects else 0.0)
    return {"L": L, "E": mat.E, "nu": mat.nu, "I": inertia, "R": do / 2, "phi": phi}


def tip_stiffnesses(el: dict, depth: float) -> tuple[float, float, float]:
    """(ko, kcx, kcz) in N/m of the module doc for a crack of ``depth`` (/ diameter)."""
    L, EI = el["L"], el["E"] * el["I"]
    c1, c2, c3 = L**3 * (1 + el["phi"] / 4) / 3, L**2 / 2, L
    Co = np.array([[c1, 0, 0, c2], [0, c1, -c2, 0], [0, -c2, c3, 0], [c2, 0, 0, c3]]) / EI
    c44, c55, c45 = flexibility(round(2 * depth, 12))
    scale = (1 - el["nu"] ** 2) / (el["E"] * el["R"] ** 3)
    Cc = Co.copy()
    Cc[2:, 2:] += scale * np.array([[c55, c45], [c45, c44]])
    Ko, Kc = np.linalg.inv(Co), np.linalg.inv(Cc)
    return float(Ko[0, 0]), float(Kc[0, 0]), float(Kc[1, 1])


# -- the engine ---------------------------------------------------------------------------
def stiffest_springs(table, lin, lay) -> list:
    """None: the crack only softens the element (the step rule's stiffest state is the
    closed crack's)."""
    return []


def pack(table, ctx, par, ipar, lay) -> None:
    """Each row's tip stiffnesses (closed, open across and along) and the element's L; a
    row with the crack off gets it closed (kcx = kcz = ko: no softening)."""
    P = lay.PAR
    if ctx.spec is None or not present(ctx.spec):  # (no rotor file: a bare batch)
        par[:, [P.crack_ko, P.crack_kx, P.crack_kz, P.crack_l]] = 0.0
        return
    el = element_of(ctx.spec)
    depths = np.where(table[SWITCH].to_numpy(bool), table["crack_depth"].to_numpy(float), 0.0)
    k = {d: tip_stiffnesses(el, d) for d in np.unique(depths)}
    par[:, P.crack_ko] = [k[d][0] for d in depths]
    par[:, P.crack_kx] = [k[d][1] for d in depths]
    par[:, P.crack_kz] = [k[d][2] for d in depths]
    par[:, P.crack_l] = el["L"]


@ti.func
def softening_ti(c, ko, kx, kz):
    """(ko - k_y, ko - k_z) at the rotor angle's cosine c (module doc), N/m."""
    s2 = 1.0 - c * c
    ke = 0.5 * (ko + kx) + 0.5 * (ko - kx) * c
    kn = 0.5 * (ko + kz) + 0.5 * (ko - kz) * c
    return ko - (s2 * ke + c * c * kn), ko - (c * c * ke + s2 * kn)


@ti.func
# Many arguments on purpose: a plane's DOFs (compile-time) and its numbers one by one.
def add_plane_ti(g, J, x, xo, lay: ti.template(), qa: ti.template(),  # noqa: PLR0913
                 qt: ti.template(), qb: ti.template(), arm, d0, d1):
    """The crack's part of g (2 x its mean force: both ends') and J in one bending plane,
    delta = x_b - x_a + arm x_t (arm = -L in the y plane, +L in the z plane); d0, d1: its
    softening at the step's start and end (d0 = 0: the end's force alone, the endpoint
    treatment's)."""
    t = ti.Vector([-1.0, arm, 1.0], dt=ti.f64)
    delta0 = xo[qb] - xo[qa] + arm * xo[qt]
    delta1 = x[qb] - x[qa] + arm * x[qt]
    for i in ti.static(range(3)):
        qi = ti.static((qa, qt, qb)[i])
        g[qi] -= (d0 * delta0 + d1 * delta1) * t[i]
        for j in ti.static(range(3)):
            J[qi, ti.static((qa, qt, qb)[j])] -= d1 * t[i] * t[j]
    return g, J


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """The crack's force at the step's start (rotor angle ang[0]) and end (ang[2])."""
    ko, kx, kz, L = (par[lay.PAR.crack_ko], par[lay.PAR.crack_kx], par[lay.PAR.crack_kz],
                     par[lay.PAR.crack_l])
    dy0, dz0 = softening_ti(ang[0], ko, kx, kz)
    dy1, dz1 = softening_ti(ang[2], ko, kx, kz)
    g, J = add_plane_ti(g, J, x, xo, lay, lay.Q.crack_ya, lay.Q.crack_tza, lay.Q.crack_yb,
                        -L, dy0, dy1)
    g, J = add_plane_ti(g, J, x, xo, lay, lay.Q.crack_za, lay.Q.crack_tya, lay.Q.crack_zb,
                        L, dz0, dz1)
    return g, J, extra


@ti.func
# Many arguments on purpose: Taichi functions take their arrays one by one.
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """The crack's force at the step's end (its start's is carried)."""
    ko, kx, kz, L = (par[lay.PAR.crack_ko], par[lay.PAR.crack_kx], par[lay.PAR.crack_kz],
                     par[lay.PAR.crack_l])
    dy1, dz1 = softening_ti(ang[2], ko, kx, kz)
    g, J = add_plane_ti(g, J, x, xo, lay, lay.Q.crack_ya, lay.Q.crack_tza, lay.Q.crack_yb,
                        -L, 0.0, dy1)
    g, J = add_plane_ti(g, J, x, xo, lay, lay.Q.crack_za, lay.Q.crack_tya, lay.Q.crack_zb,
                        L, 0.0, dz1)
    return g, J, extra


def softening(c, ko, kx, kz):
    """``softening_ti`` for arrays."""
    s2 = 1.0 - c * c
    ke = 0.5 * (ko + kx) + 0.5 * (ko - kx) * c
    kn = 0.5 * (ko + kz) + 0.5 * (ko - kz) * c
    return ko - (s2 * ke + c * c * kn), ko - (c * c * ke + s2 * kn)


def _planes(lay, L):
    Q = lay.Q
    return (((Q.crack_ya, Q.crack_tza, Q.crack_yb), -L), ((Q.crack_za, Q.crack_tya, Q.crack_zb),
                                                         L))


# Many arguments on purpose: a group's parameters, state and the arrays added to.
def _add_planes(p, x, xo, c0, c1, g, J, lay) -> None:  # noqa: PLR0913
    """``add_plane_ti`` in both planes for a group of variants, in place on g and J; c0,
    c1: the rotor angle's cosine at the step's start and end (c0 None: the end alone)."""
    P = lay.PAR
    ko, kx, kz, L = p[:, P.crack_ko], p[:, P.crack_kx], p[:, P.crack_kz], p[:, P.crack_l]
    soft1 = softening(c1, ko, kx, kz)
    soft0 = (0.0, 0.0) if c0 is None else softening(c0, ko, kx, kz)
    for (dofs, arm), d0, d1 in zip(_planes(lay, L), soft0, soft1, strict=True):
        t = np.stack([-np.ones_like(arm), arm, np.ones_like(arm)], axis=1)
        qa, qt, qb = dofs
        delta0 = xo[:, qb] - xo[:, qa] + arm * xo[:, qt]
        delta1 = x[:, qb] - x[:, qa] + arm * x[:, qt]
        for i, qi in enumerate(dofs):
            g[:, qi] -= (d0 * delta0 + d1 * delta1) * t[:, i]
            for j, qj in enumerate(dofs):
                J[:, qi, qj] -= d1 * t[:, i] * t[:, j]


# Many arguments on purpose: the same inputs as located_ti, for a group of variants.
def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``located_ti`` for a group of variants, in place on g and J."""
    _add_planes(p, x, xo, ang[0], ang[2], g, J, lay)


# Many arguments on purpose: the same inputs as endpoint_ti, for a group of variants.
def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    """``endpoint_ti`` for a group of variants, in place on g and J."""
    _add_planes(p, x, xo, None, ang[2], g, J, lay)
