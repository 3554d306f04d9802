"""A third fault for tests/test_fault_registry.py: an extra linear spring-damper between the
pedestal and its base, F = k_a y_p + beta_s k_a y_p' (k_a = K_A N/m). Everything it needs is
in this module; the test adds it to ``ensemble.faults.FAULTS`` and touches nothing else."""

import numpy as np
import taichi as ti

# The declarations of a fault without state of its own, which the registry reads (this
# module's own, below, replace theirs)
from ensemble.faults.stateless import *  # noqa: F403

K_A = 1.0e8  # N/m

NAME = "base_spring"
SWITCH = None  # always on: no variant column switches it
OPTIONAL = False
SECTION = None
DOFS = ()  # it acts on the pedestal's y_p, which the pedestal declares
OBSERVED = ()
OUTPUTS = ()
PARAMETERS = ()  # no variant column of its own (K_A is this module's)
CHOICES = {}

PAR = ("k_a", "c_a")


def pack(table, ctx, par, ipar, lay) -> None:
    par[:, lay.PAR.k_a] = K_A
    par[:, lay.PAR.c_a] = ctx.lin.beta_s * K_A  # Rayleigh's beta on the added stiffness


def physical_dofs(model) -> dict:
    return {}


def fill_variants(df, spec, defaults, check) -> None:
    pass


def stiffest_springs(table, lin, lay) -> list:
    return [(lay.Q_PED, np.full(len(table), K_A))]


@ti.func
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    """2 x the mean force along the step: k_a (y0 + y1) + 2 c_a (y1 - y0) / dt."""
    q = lay.Q_PED
    ka = par[lay.PAR.k_a]
    ca = par[lay.PAR.c_a]
    dt = par[lay.PAR.dt]
    g[q] += ka * (xo[q] + x[q]) + 2.0 * ca * (x[q] - xo[q]) / dt
    J[q, q] += ka + 2.0 * ca / dt
    return g, J, extra


@ti.func
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    q = lay.Q_PED
    dvdx = 2.0 / par[lay.PAR.dt]
    g[q] += par[lay.PAR.k_a] * x[q] + par[lay.PAR.c_a] * (dvdx * (x[q] - xo[q]) - vo[q])
    J[q, q] += par[lay.PAR.k_a] + par[lay.PAR.c_a] * dvdx
    return g, J, extra


def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, dt = lay.Q_PED, p[:, lay.PAR.dt]
    ka, ca = p[:, lay.PAR.k_a], p[:, lay.PAR.c_a]
    g[:, q] += ka * (xo[:, q] + x[:, q]) + 2.0 * ca * (x[:, q] - xo[:, q]) / dt
    J[:, q, q] += ka + 2.0 * ca / dt


def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, dvdx = lay.Q_PED, 2.0 / p[:, lay.PAR.dt]
    ka, ca = p[:, lay.PAR.k_a], p[:, lay.PAR.c_a]
    g[:, q] += ka * x[:, q] + ca * (dvdx * (x[:, q] - xo[:, q]) - vo[:, q])
    J[:, q, q] += ka + ca * dvdx


def results(stats, batch, table, length, lay) -> dict:
    return {"extra_spring_N_m": np.full(len(stats), K_A)}
