"""Linear modal analysis: natural frequencies, whirl, Campbell diagram, critical speeds.

Damped modes solve the state-space pencil of M u'' + (C + Omega G) u' + K u = 0,

    [[0, I], [-K, -(C + Omega G)]] x = s [[I, 0], [0, M]] x,   s = -zeta w_n + i w_d,

so a singular or badly scaled M needs no inverse. Synchronous critical speeds (a mode whose
frequency equals the spin speed, Omega = w) solve K phi = w^2 (M - i G) phi directly.

Whirl of a mode from its complex shape (Y, Z) at every node: h = 2 Im(Y conj(Z)) /
(|Y|^2 + |Z|^2) is +1 for a circular forward orbit (turning from +y to +z, with the
spin), -1 for backward; the modal value sums numerator and denominator over the nodes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg as sla

from .matrices import RPM, Matrices

MAX_DAMPING_RATIO = 0.995  # roots more damped than this are not listed as modes
WHIRL_TOL = 0.05  # |h| below this: planar (no whirl sense, e.g. anisotropic supports at rest)


@dataclass(frozen=True)
class Modes:
    """Modes at one spin speed, sorted by damped frequency."""

    speed_rpm: float
    freq_hz: np.ndarray  # damped natural frequency w_d / 2 pi
    damping_ratio: np.ndarray  # zeta = -Re(s) / |s|
    whirl: tuple[str, ...]  # 'forward' | 'backward' | 'planar'
    whirl_index: np.ndarray  # h in [-1, 1]
    shapes: np.ndarray  # (n_dof, n_modes) complex displacement shapes, max |u| = 1


@dataclass(frozen=True)
class CriticalSpeed:
    rpm: float
    whirl: str
    whirl_index: float


def whirl_index(shapes: np.ndarray, n_nodes: int) -> np.ndarray:
    """h = 2 sum Im(Y conj Z) / sum(|Y|^2 + |Z|^2) over the shaft nodes, per mode column."""
    Y = shapes[0 : 4 * n_nodes : 4]
    Z = shapes[1 : 4 * n_nodes : 4]
    num = 2 * np.sum(np.imag(Y * np.conj(Z)), axis=0)
    den = np.sum(np.abs(Y) ** 2 + np.abs(Z) ** 2, axis=0)
    return num / np.where(den > 0, den, 1.0)


def _whirl_label(h: float) -> str:
    return "forward" if h > WHIRL_TOL else "backward" if h < -WHIRL_TOL else "planar"


def _n_nodes(mats: Matrices) -> int:
    return mats.M.shape[0] // 4


def modes(mats: Matrices, speed_rpm: float = 0.0, damped: bool = True,
          n_nodes: int | None = None) -> Modes:
    """All vibration modes at spin speed ``speed_rpm`` (r/min)."""
    n = mats.M.shape[0]
    n_nodes = n_nodes or _n_nodes(mats)
    omega = speed_rpm * RPM
    C = (mats.C if damped else 0 * mats.C) + omega * mats.G
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-mats.K, -C]])
    B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), mats.M]])
    s, X = sla.eig(A, B)
    # Oscillatory roots only: overdamped and critically damped roots (the stiff bearing
    # and pedestal modes under beta K damping) come out real or nearly so.
    ok = np.isfinite(s) & (s.imag > 0)
    ok[ok] = -s[ok].real / np.abs(s[ok]) < MAX_DAMPING_RATIO
    s, X = s[ok], X[:n, ok]
    order = np.argsort(s.imag)
    s, X = s[order], X[:, order]
    X = X / X[np.argmax(np.abs(X), axis=0), np.arange(X.shape[1])]
    h = whirl_index(X, n_nodes)
    return Modes(speed_rpm, s.imag / (2 * np.pi), -s.real / np.abs(s),
                 tuple(_whirl_label(v) for v in h), h, X)


def natural_frequencies_hz(mats: Matrices, speed_rpm: float = 0.0, n: int = 10,
                           damped: bool = False) -> np.ndarray:
    """Lowest ``n`` natural frequencies (Hz) at a speed; undamped by default."""
    return modes(mats, speed_rpm, damped).freq_hz[:n]


def campbell(mats: Matrices, speeds_rpm, n_modes: int = 8, damped: bool = True) -> pd.DataFrame:
    """Campbell table: one row per (speed, mode) with frequency, whirl and damping ratio."""
    rows = []
    for v in np.asarray(speeds_rpm, dtype=float):
        m = modes(mats, v, damped)
        for k in range(min(n_modes, len(m.freq_hz))):
            rows.append({"speed_rpm": v, "mode": k + 1, "freq_hz": m.freq_hz[k],
                         "freq_rpm": m.freq_hz[k] * 60.0, "whirl": m.whirl[k],
                         "whirl_index": m.whirl_index[k], "damping_ratio": m.damping_ratio[k]})
    return pd.DataFrame(rows)


def critical_speeds(mats: Matrices, max_rpm: float | None = None,
                    n_nodes: int | None = None) -> list[CriticalSpeed]:
    """Undamped synchronous critical speeds, lowest first, with their whirl sense.

    Solves K phi = w^2 (M - i G) phi (the gyroscopic system with Omega = w); only real,
    positive w^2 are crossings of the 1x line in the Campbell diagram.
    """
    n_nodes = n_nodes or _n_nodes(mats)
    lam, X = sla.eig(mats.K, mats.M - 1j * mats.G)
    ok = np.isfinite(lam) & (lam.real > 0) & (np.abs(lam.imag) <= 1e-8 * np.abs(lam))
    lam, X = lam[ok].real, X[:, ok]
    order = np.argsort(lam)
    lam, X = lam[order], X[:, order]
    h = whirl_index(X, n_nodes)
    out = []
    for lv, hv in zip(lam, h, strict=True):
        rpm = float(np.sqrt(lv) / RPM)
        if max_rpm is not None and rpm > max_rpm:
            break
        out.append(CriticalSpeed(rpm, _whirl_label(hv), float(hv)))
    return out


def slowest_decay_rate(M, K, C, G=None, omega: float = 0.0) -> float:
    """sigma = min(-Re s) (1/s) over the modes of M q'' + C q' + K q = 0, oscillatory or
    overdamped (a loosened pedestal on a weak, well-damped bolt creeps back overdamped, at
    sigma ~ k_b1 / c_b1: 0.07 1/s at kappa = 0)."""
    n = M.shape[0]
    Cw = C if G is None else C + omega * G
    # [[0, I], [-K, -Cw]] and [[I, 0], [0, M]], filled in place (a plan computes this for
    # thousands of bolt stiffnesses: np.block was a seventh of it)
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    A[n:, :n] = -K
    A[n:, n:] = -Cw
    B = np.zeros((2 * n, 2 * n))
    B[:n, :n] = np.eye(n)
    B[n:, n:] = M
    s = sla.eig(A, B, right=False)
    s = s[np.isfinite(s)]
    return float(np.min(-s.real))
