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
Vectorised over variants; the Taichi twin is ``kernels.pedestal.pedestal_force``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

HEALTHY, EXACT, SIMPLIFIED = 0, 1, 2
LAWS = {"exact": EXACT, "simplified": SIMPLIFIED}


@dataclass(frozen=True)
class PedestalForce:
    F: np.ndarray  # N, restoring force on the pedestal (acts along -y_p when positive)
    dF_dy: np.ndarray  # N/m, tangent stiffness
    dF_dv: np.ndarray  # N s/m, damping of the branch
    lifted: np.ndarray  # bool, y_p > 0 on a loosened pedestal (a bolted one never lifts)


def pedestal_force(y, v, law, k_b, c_b, k_b1, c_b1, k_b2, delta_1, beta_s) -> PedestalForce:
    """Restoring force of the pedestal base at displacement y (m) and velocity v (m/s)."""
    y, v, law = np.asarray(y, float), np.asarray(v, float), np.asarray(law)
    loose = law != HEALTHY
    below = (y < 0) | ~loose
    gap = loose & (y >= 0) & np.where(law == EXACT, y <= delta_1, y < delta_1)
    above = loose & ~below & ~gap
    exact_above = above & (law == EXACT)
    Fk = np.where(below, k_b * y, 0.0)
    Fk = np.where(gap, k_b1 * y, Fk)
    Fk = np.where(exact_above, k_b1 * y + k_b2 * (y - delta_1), Fk)
    Fk = np.where(above & ~exact_above, k_b1 * delta_1 + k_b * (y - delta_1), Fk)
    kt = np.where(gap, k_b1, np.where(exact_above, k_b1 + k_b2, k_b))
    c = np.where(gap, c_b1, c_b) + beta_s * kt
    return PedestalForce(Fk + c * v, kt, c, loose & (y > 0))
