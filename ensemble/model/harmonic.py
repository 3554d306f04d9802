"""Unbalance (harmonic) response of the linear rotor in the frequency domain.

For spin speed Omega the steady response to the unbalance load Omega^2 Re(f_u e^{i Omega t}) is
u(t) = Re(U e^{i Omega t}) with

    (K - Omega^2 M + i Omega (C + Omega G)) U = Omega^2 f_u,

so a DOF moves as |U| cos(Omega t + arg U): amplitude |U| (m), phase arg U (rad).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .matrices import RPM, Matrices


def dynamic_stiffness(mats: Matrices, omega: float) -> np.ndarray:
    """Z(Omega) = K - Omega^2 M + i Omega (C + Omega G) (N/m), complex n x n."""
    return mats.K - omega**2 * mats.M + 1j * omega * (mats.C + omega * mats.G)


def unbalance_response(mats: Matrices, f_u: np.ndarray, omegas) -> np.ndarray:
    """Complex amplitudes U (n_speeds, n_dof) in m for spin speeds ``omegas`` (rad/s)."""
    omegas = np.atleast_1d(np.asarray(omegas, dtype=float))
    return np.array([np.linalg.solve(dynamic_stiffness(mats, w), w**2 * f_u) for w in omegas])


def bode_table(mats: Matrices, f_u: np.ndarray, speeds_rpm, dofs: dict[str, int]) -> pd.DataFrame:
    """Long table: speed_rpm, dof (label), amplitude_m, amplitude_um, phase_deg."""
    speeds_rpm = np.asarray(speeds_rpm, dtype=float)
    U = unbalance_response(mats, f_u, speeds_rpm * RPM)
    frames = []
    for label, i in dofs.items():
        frames.append(pd.DataFrame({
            "speed_rpm": speeds_rpm, "dof": label, "amplitude_m": np.abs(U[:, i]),
            "amplitude_um": 1e6 * np.abs(U[:, i]), "phase_deg": np.rad2deg(np.angle(U[:, i])),
        }))
    return pd.concat(frames, ignore_index=True)
