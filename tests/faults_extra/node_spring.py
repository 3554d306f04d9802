"""A fault at a node no other fault uses, for tests/test_fault_registry.py: a linear spring
from the vertical DOF y of node ``NODE`` to the ground, F = -k_node y, and a force that
turns with the rotor, F = f_sync cos(th) (th the rotor angle: synchronous, in phase with an
unbalance at phase 0), both on that DOF. ``k_node`` (N/m) and ``f_sync`` (N) are variant
columns of its own. Everything it needs is in this module; the test adds it to
``ensemble.faults.FAULTS`` and touches nothing else.

In the engine's convention the fault force f enters M q'' + C q' + K q = F - f(q), so the
spring's f = k y and the turning force's f = -f_sync cos(th); g is 2 x the mean of f over the
step (located) or f at the step's end (endpoint: the start's is carried).
"""


import taichi as ti

from ensemble.faults.parameters import Parameter

# The declarations of a fault without state of its own, which the registry reads (this
# module's own, below, replace theirs)
from ensemble.faults.stateless import *  # noqa: F403

NODE = 10  # a disc node of the default rotor (no rub, no bearing)

NAME = "node_spring"
SWITCH = None  # acts on every row (k_node = f_sync = 0: no effect)
OPTIONAL = False
SECTION = None
DOFS = ("node_y",)
OBSERVED = ()
OUTPUTS = ()
PARAMETERS = (Parameter("k_node", 0.0, 1e10, "N/m", meaning="spring to ground at y of NODE"),
              Parameter("f_sync", 0.0, 1e4, "N", meaning="synchronous force at y of NODE"))
CHOICES = {}

PAR = ("k_node", "f_sync")


def physical_dofs(model) -> dict:
    return {"node_y": model.dof(NODE, "y")}


def fill_variants(df, spec, defaults, check) -> None:
    for col in ("k_node", "f_sync"):
        df[col] = df[col].fillna(0.0) if col in df else 0.0


def stiffest_springs(table, lin, lay) -> list:
    return [(lay.Q.node_y, table["k_node"].to_numpy(float))]


def pack(table, ctx, par, ipar, lay) -> None:
    par[:, lay.PAR.k_node] = table["k_node"].to_numpy(float)
    par[:, lay.PAR.f_sync] = table["f_sync"].to_numpy(float)


@ti.func
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """2 x the step's mean force: k (y0 + y1) - f_sync (cos th_n + cos th_n+1)."""
    q = lay.Q.node_y
    k = par[lay.PAR.k_node]
    g[q] += k * (xo[q] + x[q]) - par[lay.PAR.f_sync] * (ang[0] + ang[2])
    J[q, q] += k
    return g, J, extra


@ti.func
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    q = lay.Q.node_y
    g[q] += par[lay.PAR.k_node] * x[q] - par[lay.PAR.f_sync] * ang[2]
    J[q, q] += par[lay.PAR.k_node]
    return g, J, extra


def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, k = lay.Q.node_y, p[:, lay.PAR.k_node]
    g[:, q] += k * (xo[:, q] + x[:, q]) - p[:, lay.PAR.f_sync] * (ang[0] + ang[2])
    J[:, q, q] += k


def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, k = lay.Q.node_y, p[:, lay.PAR.k_node]
    g[:, q] += k * x[:, q] - p[:, lay.PAR.f_sync] * ang[2]
    J[:, q, q] += k


