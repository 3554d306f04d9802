"""Frequency-domain unbalance response against the damped Jeffcott rotor in closed form."""

import numpy as np
import pytest

from ensemble.model.assembly import RotorModel
from ensemble.model.elements import shear_coefficient
from ensemble.model.examples import STEEL, jeffcott
from ensemble.model.harmonic import bode_table, unbalance_response
from ensemble.model.rotor_file import Damping


def test_jeffcott_unbalance_response_amplitude_and_phase():
    L, d, m, me, k_s = 0.6, 0.012, 2.0, 1e-4, 1e8
    damping = Damping(0.02, 0.05, 1000.0, 3000.0, "structure")  # C = alpha M + beta K
    model = RotorModel(jeffcott(L, d, m, unbalance=me, k_support=k_s, shear=True,
                                damping=damping))
    E, G = STEEL.E, STEEL.E / (2 * (1 + STEEL.nu))
    A, I = np.pi * d**2 / 4, np.pi * d**4 / 64
    k = 1 / (L**3 / (48 * E * I) + L / (4 * shear_coefficient(STEEL.nu) * G * A) + 1 / (2 * k_s))
    # With a massless shaft and C proportional to K on it, the interior DOFs follow the disc
    # statically and the disc obeys m u'' + (alpha m + beta k) u' + k u = m e Omega^2 e^{i W t}.
    c = model.alpha * m + model.beta * k
    wn = np.sqrt(k / m)
    omegas = wn * np.array([0.3, 0.9, 1.0, 1.1, 3.0])
    U = unbalance_response(model.matrices(), model.unbalance, omegas)
    exact = me * omegas**2 / (k - m * omegas**2 + 1j * omegas * c)
    iy, iz = model.dof(6, "y"), model.dof(6, "z")
    # Shaft mass 7e-8 kg against 2 kg: agreement to ~1e-7.
    np.testing.assert_allclose(U[:, iy], exact, rtol=1e-6)
    # Isotropic: a circular forward orbit, z lags y by a quarter turn.
    np.testing.assert_allclose(U[:, iz], -1j * exact, rtol=1e-6)
    # At resonance the phase lag is 90 degrees.
    assert np.angle(U[2, iy], deg=True) == pytest.approx(-90.0, abs=1e-3)


def test_bode_table_columns():
    model = RotorModel()
    t = bode_table(model.matrices(), model.unbalance, [1000.0, 2000.0], {"y23": model.dof(23, "y")})
    assert list(t.columns) == ["speed_rpm", "dof", "amplitude_m", "amplitude_um", "phase_deg"]
    np.testing.assert_allclose(t.amplitude_um, 1e6 * t.amplitude_m)
