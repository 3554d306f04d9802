"""Newmark-beta (average acceleration) step operators and the time-step rule.

Average acceleration (beta = 1/4, gamma = 1/2) on M q'' + C_W q' + K q = F - f(q, q'):

    K_eff q_n+1 = (4 M / dt^2 + 2 C_W / dt - K) q_n + (4 M / dt) v_n + F_n + F_n+1 - f_n - f_n+1
    v_n+1 = 2 (q_n+1 - q_n) / dt - v_n,   K_eff = K + 2 C_W / dt + 4 M / dt^2,  C_W = C + Omega G

(the acceleration is eliminated with the equilibrium of step n). Everything linear is
precomputed per variant: P1, P2, H = K_eff^-1 E_nl and the unbalance vectors w_c, w_s, so a
step costs two n x n products and a Newton iteration on the N_NL fault DOFs.

Time-step rule: N steps per revolution, a multiple of the history sampling, such that
dt <= 1 / (points_per_period x f_res), with f_res the larger of the reduction's cut-off and
the highest frequency of the reduced rotor in its stiffest state (rub contact closed at
eps_N, pedestal pressed on its base) among the modes that store more than
``FAULT_ENERGY_SHARE`` of their strain energy in a fault spring: the contact and pedestal
modes. For the default rotor that is 3.81 kHz (a contact mode), so dt <= 26 us at 10 points
(6.67 kHz and 15 us for the built-in reconstruction).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

FAULT_ENERGY_SHARE = 0.10
MIN_TRANSIENT_REVS = 150
DECAY_E_FOLDS = 18.0  # transient: 18 e-folds of the slowest linear mode (1.5e-8)


@dataclass(frozen=True)
class IntegrationSettings:
    """How variants are integrated; every field has a default that reaches steady state."""

    points_per_period: int = 10  # steps per period of f_res (see the module docstring)
    steps_per_rev: int | None = None  # fixes N for every variant (overrides the rule)
    samples_per_rev: int = 128  # history samples per revolution (N is a multiple of it)
    transient_revs: int | None = None  # None: max(150, 18 e-folds of the slowest mode)
    record_revs: int = 128  # revolutions recorded (Poincare points, statistics, histories)
    pedestal_law: str = "exact"  # default law of looseness variants: 'exact' | 'simplified'
    slip: str = "nodal"  # default slip definition: 'nodal' (source) | 'surface'
    switching: str = "located"  # law switches located inside the step | 'endpoint' (trapezoid)
    gravity: bool = False  # gravity on (then gaps count from the static equilibrium)
    newton_tol: float = 1e-12  # m, residual of the Newton iteration on the fault DOFs
    newton_max_iter: int = 30
    augmented: int = 0  # augmented-Lagrangian passes per step (0: pure penalty, the source)
    augmented_tol: float = 1e-7  # m, penetration accepted by the augmented passes
    divergence_limit: float = 0.05  # m: a fault DOF beyond this stops the variant (diverged)
    twin: bool = False  # integrate a perturbed twin per variant (largest Lyapunov exponent)
    twin_perturbation: float = 1e-9  # m, initial and renormalised separation of the twin
    settle_factor: float = 4.0  # unsteady windows extend the transient up to this x it
    settle_record_factor: int = 4  # ... with windows doubling up to this x record_revs
    verify: bool = False  # label copies at half the step and from a nudged start
    verify_perturbation: float = 1e-6  # m, the nudged start's offset of y and z at the rub
    # A probe window whose Poincare map has converged to this share of the attractor's size
    # is the record (ensemble.engine.settle); 0 (or None): always the planned transient.
    converged_tol: float | None = 1e-6
    # A probe window and the one after it, both steady to the labels' test, joined too and
    # creeping toward nothing, end the transient (ensemble.engine.settle).
    early_stop: bool = True

    def __post_init__(self):
        checks = [
            ("points_per_period", self.points_per_period >= 2, ">= 2"),
            ("samples_per_rev", self.samples_per_rev >= 1, ">= 1"),
            ("record_revs", self.record_revs >= 1, ">= 1"),
            ("steps_per_rev", self.steps_per_rev is None or (
                self.steps_per_rev >= 8 and self.steps_per_rev % self.samples_per_rev == 0),
             ">= 8 and a multiple of samples_per_rev"),
            ("transient_revs", self.transient_revs is None or self.transient_revs >= 0, ">= 0"),
            ("pedestal_law", self.pedestal_law in ("exact", "simplified"),
             "'exact' or 'simplified'"),
            ("slip", self.slip in ("nodal", "surface"), "'nodal' or 'surface'"),
            ("switching", self.switching in ("located", "endpoint"),
             "'located' or 'endpoint'"),
            ("newton_tol", self.newton_tol > 0, "> 0"),
            ("newton_max_iter", self.newton_max_iter >= 1, ">= 1"),
            ("augmented", self.augmented >= 0, ">= 0"),
            ("divergence_limit", self.divergence_limit > 0, "> 0"),
            ("twin_perturbation", self.twin_perturbation > 0, "> 0"),
            ("settle_factor", self.settle_factor >= 1, ">= 1 (1: no settling)"),
            ("settle_record_factor", self.settle_record_factor >= 1, ">= 1"),
            ("verify_perturbation", self.verify_perturbation > 0, "> 0"),
            ("converged_tol", self.converged_tol is None or 0 <= self.converged_tol < 1e-3,
             ">= 0 and < 1e-3 (the labels' period tolerance; 0 or None: always the planned "
             "transient)"),
        ]
        for name, ok, allowed in checks:
            if not ok:
                raise ValueError(f"IntegrationSettings.{name} = {getattr(self, name)!r}; "
                                 f"allowed {allowed}")


def resolution_frequency_hz(M, K, cutoff_hz, springs) -> float:
    """f_res of the rule: the stiffest state's highest fault-spring mode, or the cut-off.

    ``K``: the linear part without the fault springs; ``springs``: (dof, stiffness in N/m)
    of each fault spring in its stiffest state (the contact closed at eps_N, the pedestal
    pressed on its base), each added on the diagonal at its DOF. A fault-spring mode stores
    more than FAULT_ENERGY_SHARE of its strain energy in one of them.
    """
    Kc = K.copy()
    for dof, k in springs:
        Kc[dof, dof] += k
    w2, phi = sla.eigh(Kc, M)
    strain = np.einsum("ik,ij,jk->k", phi, Kc, phi)
    fault = np.zeros(len(w2), dtype=bool)
    for dof, k in springs:
        fault |= k * phi[dof] ** 2 / strain > FAULT_ENERGY_SHARE
    f = np.sqrt(np.maximum(w2, 0.0)) / (2 * np.pi)
    return float(max(cutoff_hz, f[fault].max() if fault.any() else 0.0))


def steps_per_revolution(f_run_hz, f_res_hz, settings: IntegrationSettings) -> np.ndarray:
    """N per variant: a multiple of samples_per_rev with dt <= 1 / (ppp x f_res)."""
    if settings.steps_per_rev is not None:
        return np.full(np.shape(f_run_hz), settings.steps_per_rev, dtype=np.int64)
    spr = settings.samples_per_rev
    need = settings.points_per_period * f_res_hz / np.asarray(f_run_hz, dtype=float)
    return (spr * np.ceil(need / spr)).astype(np.int64)


def transient_revolutions(f_run_hz, decay_rate, settings: IntegrationSettings) -> np.ndarray:
    """Transient revolutions per variant: max(150, 18 / sigma x f_run), sigma in 1/s, the
    slowest linear decay rate (``slowest_decay_rate``; for a loosened pedestal, of the
    lifted state too).

    Nine e-folds (1e-4) left the coupled cases at gamma = 4-5 visibly unsettled (Poincare
    repeat residual 7e-4 of the orbit); eighteen bring it to 5e-6.
    """
    if settings.transient_revs is not None:
        return np.full(np.shape(f_run_hz), settings.transient_revs, dtype=np.int64)
    revs = np.ceil(DECAY_E_FOLDS / np.asarray(decay_rate) * np.asarray(f_run_hz))
    return np.maximum(MIN_TRANSIENT_REVS, revs).astype(np.int64)


@dataclass(frozen=True)
class StepOperators:
    """Operators of the step in the module docstring. P1, P2 and H depend on the speed and
    the step only, so the variants that share both share one copy (row ``index[k]`` for
    variant k); the load vectors are per variant."""

    P1: np.ndarray  # (G, n, n), G distinct (Omega, dt)
    P2: np.ndarray  # (G, n, n)
    H: np.ndarray  # (G, n, n_nl)
    wc: np.ndarray  # (V, n): K_eff^-1 Re(f_u) s Omega^2
    ws: np.ndarray  # (V, n): K_eff^-1 Im(f_u) s Omega^2
    wg: np.ndarray  # (V, n): K_eff^-1 2 F_g
    index: np.ndarray  # (V,) int32: the row of P1, P2, H of each variant


def operator_columns(ops: StepOperators) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(P1c, P2c, Hc): P1, P2 and H by columns, as ``ensemble.kernels.newmark`` reads them: P1c[g,
    j] is column j of P1 of group g (a vector of n), so P1c is (G, n, n), Hc is (G, n_nl, n)."""
    return tuple(np.ascontiguousarray(np.swapaxes(a, 1, 2)) for a in (ops.P1, ops.P2, ops.H))


# Many arguments on purpose: the step's matrices and its per-variant arrays.
def step_operators(  # noqa: PLR0913
        M, K, C, G, f_u, F_g, omega, dt, scale, n_nl: int) -> StepOperators:
    """Build the operators of every variant (omega, dt, scale: arrays of length V).

    P1 is formed as I - 2 K_eff^-1 K, the same matrix as K_eff^-1 (4 M / dt^2 + 2 C_W / dt -
    K) but with its small departure from the identity, which carries the slow modes,
    computed directly instead of as the difference of two O(1) numbers: the reduced mass
    matrix's condition number (~1e9 for the default rotor) made the product form lose
    ~5e-9 absolute, as much as (Omega dt)^2 of the rotor's first mode at 80 points per period
    and far more than that of a weak bolt's creep mode, which then grew instead of decaying.
    """
    omega, dt, scale = (np.asarray(a, dtype=float) for a in (omega, dt, scale))
    # One solve per distinct (Omega, dt): the same numbers as one per variant (each matrix
    # is solved on its own), computed and stored once.
    pairs, index = np.unique(np.column_stack([omega, dt]), axis=0, return_inverse=True)
    index = np.asarray(index, dtype=np.int32).reshape(-1)
    amp = (scale * omega**2)[:, None]
    omega, dt = pairs[:, 0], pairs[:, 1]
    n = M.shape[0]
    a0 = (4.0 / dt**2)[:, None, None]
    a1 = (2.0 / dt)[:, None, None]
    CW = C[None] + omega[:, None, None] * G[None]
    K_eff = K[None] + a1 * CW + a0 * M[None]
    V = len(dt)
    rhs = np.concatenate([np.broadcast_to(K, (V, n, n)),
                          (4.0 / dt)[:, None, None] * M[None],
                          np.broadcast_to(np.eye(n)[:, :n_nl], (V, n, n_nl)),
                          np.broadcast_to(np.column_stack([f_u.real, f_u.imag, 2.0 * F_g]),
                                          (V, n, 3))], axis=2)
    X = np.linalg.solve(K_eff, rhs)
    P1 = np.eye(n)[None] - 2.0 * X[:, :, :n]
    P2 = X[:, :, n:2 * n]
    H = X[:, :, 2 * n:2 * n + n_nl]
    loads = X[index, :, 2 * n + n_nl:]
    return StepOperators(np.ascontiguousarray(P1), np.ascontiguousarray(P2),
                         np.ascontiguousarray(H), np.ascontiguousarray(loads[:, :, 0] * amp),
                         np.ascontiguousarray(loads[:, :, 1] * amp),
                         np.ascontiguousarray(loads[:, :, 2]), index)
