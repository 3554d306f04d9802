"""The linear part of the reduced rotor: what the step operators are built from.

The reduced matrices with the pedestal's base spring and damping taken out at its DOF (the
pedestal law puts them back, pressed or lifted), the unbalance and gravity loads, and the
static equilibrium under gravity (SI throughout).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ensemble.kernels import layout as L

from ..model.craig_bampton import ReducedModel
from ..model.matrices import Matrices
from ..model.rotor_file import rub_radius

G_ACCEL = 9.80665  # m/s^2


@dataclass
class LinearPart:
    """The reduced rotor without the fault springs: what the step operators are built from."""

    M: np.ndarray
    K: np.ndarray  # base spring k_b removed at q[2]
    C: np.ndarray  # base damping c_b + beta_s k_b removed at q[2]
    G: np.ndarray
    f_u: np.ndarray  # complex unbalance (kg m)
    F_g: np.ndarray  # gravity load (N), zero unless gravity is on
    k_base: float
    c_base: float
    beta_s: float  # beta on the base spring ('structure') or 0 ('shaft')
    m_ped: float
    q_static: np.ndarray  # static equilibrium under gravity (zeros without)
    cutoff_hz: float
    rub_radius: float
    ped_dof: int = L.Q_PED  # the pedestal's y_p in q (its layout's place)


def healthy_matrices(lin: LinearPart) -> Matrices:
    """The healthy reduced rotor of ``lin``: the base spring and damping that
    ``linear_part`` takes out at the pedestal DOF put back."""
    K, C = lin.K.copy(), lin.C.copy()
    p = lin.ped_dof
    K[p, p] += lin.k_base
    C[p, p] += lin.c_base + lin.beta_s * lin.k_base
    return Matrices(lin.M, K, C, lin.G)


def linear_part(model, red: ReducedModel, gravity: bool, lay=L.DEFAULT) -> LinearPart:
    """The linear part of ``model`` reduced to ``red``, whose faults act where ``lay``
    says: the pedestal's base spring and damping taken out at its y_p."""
    ped = model.spec.pedestals[0]
    beta_s = model.beta if model.spec.damping.beta_on == "structure" else 0.0
    K = red.K.copy()
    C = red.C.copy()
    p = lay.Q_PED
    K[p, p] -= ped.k_base
    C[p, p] -= ped.c_base + beta_s * ped.k_base
    F_g = np.zeros(red.n)
    q_static = np.zeros(red.n)
    if gravity:
        g = np.zeros(model.n_dof)
        g[0 : 4 * model.n_nodes : 4] = -G_ACCEL
        g[4 * model.n_nodes :] = -G_ACCEL
        F_g = red.T.T @ (model.M @ g)
        q_static = np.linalg.solve(red.K, F_g)  # pedestal pressed: the healthy base spring
    radius = rub_radius(model.spec)
    return LinearPart(red.M, K, C, red.G, red.unbalance, F_g, ped.k_base, ped.c_base, beta_s,
                      ped.mass, q_static, red.cutoff_hz, radius, lay.Q_PED)
