"""Rayleigh damping of the rotor, C_s = alpha M + beta K (docs/model.md s. 2, [13]-[14])."""

from __future__ import annotations

import numpy as np


def rayleigh_coefficients(
    omega_n1_rpm: float, omega_n2_rpm: float, xi_1: float, xi_2: float
) -> tuple[float, float]:
    """alpha (1/s) and beta (s) that give damping ratios xi_1, xi_2 at two speeds in r/min.

    alpha = pi (w2 xi_1 - w1 xi_2) w1 w2 / (15 (w2^2 - w1^2)),
    beta  = 60 (w2 xi_2 - w1 xi_1) / (pi (w2^2 - w1^2)), w in r/min  [14].
    These solve xi(w) = alpha / (2 w) + beta w / 2 at both w (in rad/s).
    """
    w1, w2 = omega_n1_rpm, omega_n2_rpm
    if not 0 < w1 < w2:
        raise ValueError(f"need 0 < omega_n1_rpm < omega_n2_rpm, got {w1}, {w2}")
    alpha = np.pi * (w2 * xi_1 - w1 * xi_2) * w1 * w2 / (15 * (w2**2 - w1**2))
    beta = 60 * (w2 * xi_2 - w1 * xi_1) / (np.pi * (w2**2 - w1**2))
    return float(alpha), float(beta)
