"""An optional fault with a rotor-file table of its own, for tests/test_fault_registry.py: a
spring to ground on y of the node its table names,

    [clamp]
    node = 10        # the node (1 ... n_nodes)
    k_y = 2.0e9      # N/m: the default of the variant column k_clamp

present only in a rotor whose file has the table (``present``): a rotor without it keeps the
layout of the rub and the pedestal alone, and steps the same bits as without this fault
registered. Everything it needs is in this module and one registry entry.
"""

import taichi as ti

from ensemble.faults.parameters import Parameter

# The declarations of a fault without state of its own, which the registry reads (this
# module's own, below, replace theirs)
from ensemble.faults.stateless import *  # noqa: F403
from ensemble.model.rotor_file import RotorFileError

NAME = "clamp"
SWITCH = None
OPTIONAL = True  # only in a rotor whose file has [clamp]
SECTION = "clamp"
DOFS = ("clamp_y",)
OBSERVED = ()
OUTPUTS = ()
PARAMETERS = (Parameter("k_clamp", 0.0, 1e10, "N/m", meaning="the clamp's spring"),)
CHOICES = {}

PAR = ("k_clamp",)


def parse_section(table, n_nodes: int) -> dict:
    """[clamp]: ``node`` (an integer 1 ... n_nodes) and ``k_y`` (N/m, > 0)."""
    if not isinstance(table, dict) or set(table) != {"node", "k_y"}:
        raise RotorFileError("[clamp]: needs exactly the keys node, k_y")
    node, k = table["node"], table["k_y"]
    if isinstance(node, bool) or not isinstance(node, int) or not 1 <= node <= n_nodes:
        raise RotorFileError(f"[clamp].node: {node!r} is out of range; allowed integers "
                             f"1..{n_nodes}")
    if not isinstance(k, (int, float)) or not k > 0:
        raise RotorFileError(f"[clamp].k_y: {k!r} is out of range; allowed (0, inf)")
    return {"node": node, "k_y": float(k)}


def present(spec) -> bool:
    return "clamp" in spec.sections


def physical_dofs(model) -> dict:
    return {"clamp_y": model.dof(model.spec.sections["clamp"]["node"], "y")}


def fill_variants(df, spec, defaults, check) -> None:
    k = spec.sections["clamp"]["k_y"] if present(spec) else 0.0
    df["k_clamp"] = df["k_clamp"].fillna(k) if "k_clamp" in df else k


def stiffest_springs(table, lin, lay) -> list:
    return [(lay.Q.clamp_y, table["k_clamp"].to_numpy(float))]


def pack(table, ctx, par, ipar, lay) -> None:
    par[:, lay.PAR.k_clamp] = table["k_clamp"].to_numpy(float)


@ti.func
def located_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
               ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    q = lay.Q.clamp_y
    g[q] += par[lay.PAR.k_clamp] * (xo[q] + x[q])
    J[q, q] += par[lay.PAR.k_clamp]
    return g, J, extra


@ti.func
def endpoint_ti(x, xo, vo, ang, lam: ti.f64, g, J, extra, par: ti.template(),  # noqa: PLR0913
                ipar: ti.template(), hist: ti.template(), lay: ti.template()):
    q = lay.Q.clamp_y
    g[q] += par[lay.PAR.k_clamp] * x[q]
    J[q, q] += par[lay.PAR.k_clamp]
    return g, J, extra


def located_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, k = lay.Q.clamp_y, p[:, lay.PAR.k_clamp]
    g[:, q] += k * (xo[:, q] + x[:, q])
    J[:, q, q] += k


def endpoint_np(p, ip, h, x, xo, vo, ang, lam, g, J, extra, lay) -> None:  # noqa: PLR0913
    q, k = lay.Q.clamp_y, p[:, lay.PAR.k_clamp]
    g[:, q] += k * x[:, q]
    J[:, q, q] += k
