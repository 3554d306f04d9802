"""Three more fault DOFs, for tests/test_fault_registry.py: springs to ground (``k_nodes``
N/m, a variant column) on y and z of node ``NODE`` and on y of node ``OTHER``, and a force
of magnitude ``f_rot`` N turning with the rotor at ``NODE``, (cos th, sin th) in (y, z),
as an unbalance at phase 0 turns. With the rub's and the pedestal's three DOFs, the Newton
solve has six unknowns: Gaussian elimination, not Taichi's written-out inverse.

The engine's convention: f enters M q'' + C q' + K q = F - f(q), so a spring's f = k q and
the turning force's f = -f_rot (cos th, sin th); g is 2 x the mean of f over the step
(located) or f at the step's end (endpoint: the start's is carried).
"""

import taichi as ti

from ensemble.faults.parameters import Parameter

# The declarations of a fault without state of its own, which the registry reads (this
# module's own, below, replace theirs)
from ensemble.faults.stateless import *  # noqa: F403

NODE, OTHER = 10, 5  # a disc node and a bare shaft node of the default rotor

NAME = "node_springs"
SWITCH = None
OPTIONAL = False
SECTION = None
DOFS = ("spring_y", "spring_z", "other_y")
OBSERVED = ()
OUTPUTS = ()
PARAMETERS = (Parameter("k_nodes", 0.0, 1e10, "N/m", meaning="springs to ground"),
              Parameter("f_rot", 0.0, 1e4, "N", meaning="force turning with the rotor"))
CHOICES = {}

PAR = ("k_nodes", "f_rot")


def physical_dofs(model) -> dict:
    return {"spring_y": model.dof(NODE, "y"), "spring_z": model.dof(NODE, "z"),
            "other_y": model.dof(OTHER, "y")}


def fill_variants(df, spec, defaults, check) -> None:
    for col in ("k_nodes", "f_rot"):
        df[col] = df[col].fillna(0.0) if col in df else 0.0


def stiffest_springs(table, lin, lay) -> list:
    k = table["k_nodes"].to_numpy(float)
    return [(lay.Q.spring_y, k), (lay.Q.spring_z, k), (lay.Q.other_y, k)]


def pack(table, ctx, par, ipar, lay) -> None:
    par[:, lay.PAR.k_nodes] = table["k_nodes"].to_numpy(float)
    par[:, lay.PAR.f_rot] = table["f_rot"].to_numpy(float)


@ti.func
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    k = par[lay.PAR.k_nodes]
    f = par[lay.PAR.f_rot]
    for q in ti.static((lay.Q.spring_y, lay.Q.spring_z, lay.Q.other_y)):
        g[q] += k * (xo[q] + x[q])
        J[q, q] += k
    g[lay.Q.spring_y] -= f * (ang[0] + ang[2])
    g[lay.Q.spring_z] -= f * (ang[1] + ang[3])
    return g, J, extra


@ti.func
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    k = par[lay.PAR.k_nodes]
    f = par[lay.PAR.f_rot]
    for q in ti.static((lay.Q.spring_y, lay.Q.spring_z, lay.Q.other_y)):
        g[q] += k * x[q]
        J[q, q] += k
    g[lay.Q.spring_y] -= f * ang[2]
    g[lay.Q.spring_z] -= f * ang[3]
    return g, J, extra


def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    k, f = p[:, lay.PAR.k_nodes], p[:, lay.PAR.f_rot]
    for q in (lay.Q.spring_y, lay.Q.spring_z, lay.Q.other_y):
        g[:, q] += k * (xo[:, q] + x[:, q])
        J[:, q, q] += k
    g[:, lay.Q.spring_y] -= f * (ang[0] + ang[2])
    g[:, lay.Q.spring_z] -= f * (ang[1] + ang[3])


def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    k, f = p[:, lay.PAR.k_nodes], p[:, lay.PAR.f_rot]
    for q in (lay.Q.spring_y, lay.Q.spring_z, lay.Q.other_y):
        g[:, q] += k * x[:, q]
        J[:, q, q] += k
    g[:, lay.Q.spring_y] -= f * ang[2]
    g[:, lay.Q.spring_z] -= f * ang[3]
