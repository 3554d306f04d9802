"""Loosened bearing pedestal: piecewise-linear base stiffness and damping (MODEL.md s. 3).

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

The damping branch is that of ``y_prev``, the pedestal's position at the start of the time
step. The law's damping jumps at the branch edges (c_b + beta k_b = 19 kN s/m pressed,
127 N s/m lifted for kappa = 4), and an implicit step across such a jump can have no root
(the discrete equations ask for y_p = 0 exactly with a force between the two branches'
values; Newton then cycles). Lagging the damping branch by one step is first order at a
switch only; the stiffness, continuous in y_p, is taken at the new position.
Vectorised over variants; the Taichi twin is ``kernels.pedestal.pedestal_force``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from kernels.layout import EXACT, HEALTHY, SIMPLIFIED  # noqa: F401 (re-exported)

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


def pedestal_force(y, v, y_prev, law, k_b, c_b, k_b1, c_b1, k_b2, delta_1,
                   beta_s) -> PedestalForce:
    """Restoring force of the pedestal base at displacement y (m) and velocity v (m/s);
    the damping branch is that of y_prev (m), the position at the start of the step."""
    y, v, law = np.asarray(y, float), np.asarray(v, float), np.asarray(law)
    loose = law != HEALTHY
    below, gap, above = _branches(y, law, delta_1)
    exact_above = above & (law == EXACT)
    d1 = np.where(np.isfinite(delta_1), delta_1, 0.0)  # delta_1 = inf: never "above"
    Fk = np.where(below, k_b * y, 0.0)
    Fk = np.where(gap, k_b1 * y, Fk)
    Fk = np.where(exact_above, k_b1 * y + k_b2 * (y - d1), Fk)
    Fk = np.where(above & ~exact_above, k_b1 * d1 + k_b * (y - d1), Fk)
    kt = np.where(gap, k_b1, np.where(exact_above, k_b1 + k_b2, k_b))
    _, gap0, above0 = _branches(np.asarray(y_prev, float), law, delta_1)
    kt0 = np.where(gap0, k_b1, np.where(above0 & (law == EXACT), k_b1 + k_b2, k_b))
    c = np.where(gap0, c_b1, c_b) + beta_s * kt0
    return PedestalForce(Fk + c * v, kt, c, loose & (y > 0))
