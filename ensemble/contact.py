"""Rotor-stator rub at a fixed point: penalty / augmented-Lagrangian normal force and
Coulomb friction with a stick/slip return map (MODEL.md section 4, [5]-[11]).

Normal (stop in the +n direction, penetration p = x_n - g_0, x_n the rotor's displacement
towards the stop):

    F_N = < lambda_N + eps_N p > + c_rub p'   while in contact, F_N >= 0,

pushing the rotor back (-n). Tangential, with delta_g_T the slip increment of the step
(the nodal motion delta x_t, plus R Omega dt with the surface-speed option):

    F_T* = F_T,n - eps_T delta_g_T;   stick if |F_T*| <= mu F_N (F_T = F_T*),
    else slip (F_T = mu F_N F_T* / |F_T*|);   F_T acts on the rotor along +t.

Contact state per step, coded as in the source: 1 no contact, 2 sliding, 3 sticking.
All functions are vectorised over variants (NumPy arrays of equal shape).
The Taichi twin of :func:`rub_force` is ``kernels.contact.rub_force``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

NO_CONTACT, SLIDING, STICKING = 1, 2, 3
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


def rub_force(x_n, v_n, slip, F_T_prev, lam, g0, eps_N, eps_T, c_rub, mu, dvdx) -> RubForce:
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
