"""Reduction of the rotor to a small basis that keeps the fault DOFs physical.

Partition the DOFs into retained (boundary) b and interior i. By default b holds every DOF
a nonlinear force acts on (the rub node y, z and the pedestal y_p) and the y, z of the node
whose bearing sits on the pedestal (node 26): its motion is set by the stiff bearing
force, which truncated modes represent poorly (its unbalance response is 16-54 % off with
the three fault DOFs alone and 0.07 % off with it kept). The basis is

    u = T q,   T = [S, Phi - S Phi_b],   S = [I; Psi],   Psi = -K_ii^-1 K_ib,

with q = [u_b, eta]: the static constraint modes S (unit displacement of one retained DOF,
no interior load) and a set of modes Phi below a cut-off, from which their retained-DOF
part is removed through S so that q[:n_b] stays the physical u_b. Two choices of Phi:

- ``"fixed-interface"``: the classical Craig-Bampton basis, K_ii phi = w^2 M_ii phi.
- ``"system-modes"`` (default): the undamped modes of the whole healthy rotor at rest,
  K phi = w^2 M phi. Statically it is the same as Craig-Bampton (the span of S is the span
  of the flexibility columns K^-1 E_b); dynamically it reproduces the kept modes of the
  healthy rotor exactly. For this rotor it converges much faster: fixing y_23 cuts the
  shaft into short spans whose ~4 kHz fixed-interface modes are needed to get the 0.8-1.5
  kHz system modes within 0.5 %, while 14 system modes + 3 static modes (17 DOFs) give
  every mode below 1.8 kHz within 0.01 %, healthy, with the rub contact closed
  (80 MN/m at y_23) and with the pedestal loosened (k_b1 = 2e4 N/m).

Reduced matrices are T^T A T for A in M, K, C, G, loads map by T^T, and any DOF is
recovered as T[dof] q. Because T's retained rows are the identity, a spring or damper that
acts on retained DOFs only (the pedestal base, the rub contact) adds to the reduced matrices
exactly as to the full ones, and a static load on retained DOFs is represented exactly.

Cut-off rule (default): keep every mode below ``CUTOFF_FACTOR x N_HARMONICS x gamma_max x
omega_n1 / 2 pi``: with gamma_max = 6.5 that is twice the 5th harmonic of the highest speed
of interest, 1.82 kHz for the default rotor (Rubin's rule: modes up to 1.5-2 x the highest
excited frequency keep the response below it right); a y/z pair is never split.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .assembly import RotorModel
from .matrices import Matrices

GAMMA_MAX = 6.5
N_HARMONICS = 5
CUTOFF_FACTOR = 2.0
PAIR_TOL = 0.01  # modes within 1 % of the last kept one are kept with it (y/z pairs)
METHODS = ("system-modes", "fixed-interface")


def default_cutoff_hz(omega_n1: float, gamma_max: float = GAMMA_MAX) -> float:
    """The rule above: CUTOFF_FACTOR x N_HARMONICS x gamma_max x omega_n1 / 2 pi (Hz)."""
    return CUTOFF_FACTOR * N_HARMONICS * gamma_max * omega_n1 / (2 * np.pi)


@dataclass(frozen=True)
class ReducedModel:
    """Reduced matrices on q = [retained physical DOFs, modal coordinates]."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
    T: np.ndarray  # (n_full, n_red) basis, u = T q
    retained: tuple[int, ...]  # full-model indices of the retained DOFs (q[:n_b])
    modal_freq_hz: np.ndarray  # frequencies (Hz, at rest) of the kept modes
    cutoff_hz: float
    unbalance: np.ndarray  # T^T f_u, complex (kg m)
    method: str = "system-modes"

    @property
    def n(self) -> int:
        return self.M.shape[0]

    @property
    def n_retained(self) -> int:
        return len(self.retained)

    def matrices(self) -> Matrices:
        return Matrices(self.M, self.K, self.C, self.G)

    def recover(self, q: np.ndarray, dofs) -> np.ndarray:
        """Physical displacements at full-model ``dofs`` from reduced q (..., n_red)."""
        return np.asarray(q) @ self.T[list(np.atleast_1d(dofs))].T

    def force_map(self, dofs) -> np.ndarray:
        """T^T rows for point loads at full-model ``dofs``: (n_red, len(dofs))."""
        return self.T[list(np.atleast_1d(dofs))].T


def default_retained(model: RotorModel) -> list[int]:
    """Fault DOFs (rub y, z; pedestal y_p) then the y, z of nodes on a pedestal bearing."""
    return model.nonlinear_dofs() + [d for d in model.pedestal_bearing_dofs()
                                     if d not in model.nonlinear_dofs()]


def _keep_pairs(f: np.ndarray, keep: np.ndarray, rel: float = PAIR_TOL) -> np.ndarray:
    """Extend a kept set so that a y/z pair of nearly equal frequencies is not split."""
    k = len(keep)
    while 0 < k < len(f) and f[k] <= f[k - 1] * (1 + rel):
        k += 1
    return np.arange(k)


def craig_bampton(model: RotorModel, retained=None, cutoff_hz: float | None = None,
                  n_modes: int | None = None, method: str = "system-modes") -> ReducedModel:
    """Reduce ``model``; ``retained`` defaults to :func:`default_retained`.

    ``method``: ``"system-modes"`` (default) or ``"fixed-interface"`` (classical
    Craig-Bampton), see the module docstring. Give ``n_modes`` to keep exactly that many
    modes instead of applying the cut-off rule.
    """
    if method not in METHODS:
        raise ValueError(f"method {method!r}; allowed {', '.join(METHODS)}")
    retained = tuple(default_retained(model) if retained is None else retained)
    if len(set(retained)) != len(retained) or not retained:
        raise ValueError(f"retained DOFs must be distinct and not empty: {retained}")
    n = model.n_dof
    b = np.array(retained, dtype=int)
    i = np.setdiff1d(np.arange(n), b)
    M, K = model.M, model.K
    # Static constraint modes, unit displacement at one retained DOF, no interior load:
    # [I; Psi] with Psi = -K_ii^-1 K_ib.
    Psi = -sla.solve(K[np.ix_(i, i)], K[np.ix_(i, b)], assume_a="sym")
    S = np.zeros((n, len(b)))
    S[b, np.arange(len(b))] = 1.0
    S[i] = Psi
    if method == "fixed-interface":
        w2, Phi_i = sla.eigh(K[np.ix_(i, i)], M[np.ix_(i, i)])
        Phi = np.zeros((n, len(w2)))
        Phi[i] = Phi_i
    else:
        w2, Phi = sla.eigh(K, M)
    f = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
    if n_modes is not None:
        keep = np.arange(min(n_modes, len(f)))
        cutoff = float(f[keep[-1]]) if len(keep) else 0.0
    else:
        cutoff = default_cutoff_hz(model.omega_n1) if cutoff_hz is None else cutoff_hz
        keep = _keep_pairs(f, np.flatnonzero(f < cutoff))
    Phi = Phi[:, keep]
    # Zero the kept modes at the retained DOFs through the constraint modes, so that the
    # first coordinates stay the physical retained DOFs (a no-op for fixed-interface modes).
    Phi = Phi - S @ Phi[b]
    T = np.hstack([S, Phi])

    def red(A, skew=False):
        R = T.T @ A @ T
        # Symmetry (skew-symmetry of G) is exact in exact arithmetic; remove the round-off
        # so that solvers that assume it see it.
        return 0.5 * (R - R.T) if skew else 0.5 * (R + R.T)

    return ReducedModel(red(M), red(K), red(model.C), red(model.G, skew=True), T, retained,
                        f[keep], float(cutoff), T.T @ model.unbalance, method)
