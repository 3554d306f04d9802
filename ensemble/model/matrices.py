"""The assembled linear matrices of a rotor, and the unit conversion at the r/min edge."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RPM = 2 * np.pi / 60  # rad/s per r/min


@dataclass(frozen=True)
class Matrices:
    """Assembled linear matrices of the healthy rotor (SI): mass, stiffness, damping, and
    the gyroscopic matrix per unit spin speed (rad/s)."""

    M: np.ndarray
    K: np.ndarray
    C: np.ndarray
    G: np.ndarray
