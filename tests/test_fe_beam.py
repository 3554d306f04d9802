"""Shaft elements against closed-form beam theory (no rotation, no damping)."""

import numpy as np
import pytest
import scipy.linalg as sla

from ensemble.model.assembly import RotorModel
from ensemble.model.elements import shaft_element, shear_coefficient
from ensemble.model.examples import STEEL, uniform_beam


def test_shear_coefficient_solid_circle():
    # Cowper (1966): 6 (1 + nu) / (7 + 6 nu) for a solid circle.
    assert shear_coefficient(0.3) == pytest.approx(6 * 1.3 / 8.8, rel=1e-15)


def test_element_matrices_symmetric_and_gyroscopic_skew():
    el = shaft_element(207e9, 0.3, 7850, 0.05, 0.02)
    np.testing.assert_allclose(el.M, el.M.T, atol=0)
    np.testing.assert_allclose(el.K, el.K.T, atol=0)
    np.testing.assert_allclose(el.G, -el.G.T, atol=0)
    # Rigid-body translation in y costs no strain energy and carries the element mass.
    t = np.array([1, 0, 0, 0, 1, 0, 0, 0.0])
    assert np.abs(el.K @ t).max() < 1e-6 * np.abs(el.K).max()
    area = np.pi / 4 * 0.02**2
    assert t @ el.M @ t == pytest.approx(7850 * area * 0.05, rel=1e-12)


def _timoshenko_ss_frequency(n, L, d, mat=STEEL):
    """Closed form: simply supported Timoshenko beam, mode n (Hz).

    w = W sin(k x), psi = Psi cos(k x), k = n pi / L in
    rho A w_tt = kGA (w'' - psi'),  rho I psi_tt = E I psi'' + kGA (w' - psi)
    gives det [[kGA k^2 - rho A w^2, -kGA k], [-kGA k, E I k^2 + kGA - rho I w^2]] = 0.
    """
    A, I = np.pi * d**2 / 4, np.pi * d**4 / 64
    kGA = shear_coefficient(mat.nu) * mat.E / (2 * (1 + mat.nu)) * A
    k = n * np.pi / L
    # a w^4 + b w^2 + c = 0 in w^2
    a = mat.rho * A * mat.rho * I
    b = -(mat.rho * A * (mat.E * I * k**2 + kGA) + mat.rho * I * kGA * k**2)
    c = kGA * k**2 * (mat.E * I * k**2 + kGA) - (kGA * k) ** 2
    w2 = (-b - np.sqrt(b * b - 4 * a * c)) / (2 * a)
    return np.sqrt(w2) / (2 * np.pi)


def test_simply_supported_timoshenko_frequencies_and_convergence_order():
    # A stubby beam (L/d = 5) where shear and rotary inertia lower mode 4 by ~25 %.
    L, d = 0.5, 0.1
    f_exact = np.array([_timoshenko_ss_frequency(n, L, d) for n in range(1, 5)])
    errors = []
    for n_el in (20, 40, 80):
        model = RotorModel(uniform_beam(L, d, n_el, k_support=1e16))
        w2 = sla.eigh(model.K, model.M, eigvals_only=True)
        f_fe = np.sqrt(w2[::2][:4]) / (2 * np.pi)  # y and z pairs are degenerate
        errors.append(f_fe / f_exact - 1)
    errors = np.array(errors)
    # Consistent mass: the FE frequencies lie above the exact ones.
    assert np.all(errors > 0)
    # The element's frequency error falls as h^2 (its mass matrix is the consistent one of
    # the interdependent shape functions, checked elsewhere to 1e-16): fit the order.
    order = np.log2(errors[:-1] / errors[1:])
    np.testing.assert_allclose(order, 2.0, atol=0.05)
    # At 80 elements every one of the four modes is within 0.05 %.
    assert np.abs(errors[-1]).max() < 5e-4
    euler = np.array([(n * np.pi / L) ** 2 * np.sqrt(STEEL.E * np.pi * d**4 / 64
                      / (STEEL.rho * np.pi * d**2 / 4)) / (2 * np.pi) for n in range(1, 5)])
    assert np.all(np.abs(f_exact / euler - 1)[1:] > 0.05)  # the theories are told apart


def test_mass_matrix_is_consistent_with_shape_functions():
    """M_t = rho A L int N^T N, M_r = rho I L int N_psi^T N_psi (Friswell et al. 2010)."""
    from ensemble.model.elements import planar_timoshenko

    L, phi = 0.0125, 0.7
    x, w = np.polynomial.legendre.leggauss(10)
    xi, w = (x + 1) / 2, w / 2
    p = 1 + phi
    N = np.array([(1 - 3 * xi**2 + 2 * xi**3 + phi * (1 - xi)) / p,
                  L * (xi - 2 * xi**2 + xi**3 + phi * (xi - xi**2) / 2) / p,
                  (3 * xi**2 - 2 * xi**3 + phi * xi) / p,
                  L * (-(xi**2) + xi**3 - phi * (xi - xi**2) / 2) / p])
    Npsi = np.array([6 / (p * L) * (-xi + xi**2), (1 - 4 * xi + 3 * xi**2 + phi * (1 - xi)) / p,
                     6 / (p * L) * (xi - xi**2), (-2 * xi + 3 * xi**2 + phi * xi) / p])
    G = 12.0 / (phi * L**2)  # E = I = A = kappa = 1 gives Phi = 0.7
    pb = planar_timoshenko(1.0, G, 1.0, 1.0, 1.0, L, 1.0)
    np.testing.assert_allclose(pb.M_t, L * (N * w) @ N.T, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(pb.M_r, L * (Npsi * w) @ Npsi.T, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("shear", [False, True])
def test_cantilever_tip_deflection(shear):
    # Exact for the Timoshenko element (interdependent interpolation) at any mesh.
    L, d, P = 0.4, 0.03, 1000.0
    model = RotorModel(uniform_beam(L, d, 8, shear=shear, supports=()))
    free = np.arange(4, model.n_dof)  # clamp node 1 (all four DOFs)
    f = np.zeros(model.n_dof)
    f[model.dof(9, "y")] = P
    u = np.zeros(model.n_dof)
    u[free] = np.linalg.solve(model.K[np.ix_(free, free)], f[free])
    E, G = STEEL.E, STEEL.E / (2 * (1 + STEEL.nu))
    A, I = np.pi * d**2 / 4, np.pi * d**4 / 64
    expected = P * L**3 / (3 * E * I) + (P * L / (shear_coefficient(STEEL.nu) * G * A)
                                          if shear else 0.0)
    assert u[model.dof(9, "y")] == pytest.approx(expected, rel=1e-10)
    # Tip slope dy/dx = theta_z = P L^2 / (2 E I) (shear adds no slope of the axis).
    assert u[model.dof(9, "theta_z")] == pytest.approx(P * L**2 / (2 * E * I), rel=1e-10)
    # The same load in z bends the x-z plane the same way; dz/dx = -theta_y.
    f = np.zeros(model.n_dof)
    f[model.dof(9, "z")] = P
    u[free] = np.linalg.solve(model.K[np.ix_(free, free)], f[free])
    assert u[model.dof(9, "z")] == pytest.approx(expected, rel=1e-10)
    assert -u[model.dof(9, "theta_y")] == pytest.approx(P * L**2 / (2 * E * I), rel=1e-10)
