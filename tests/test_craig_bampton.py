"""Reduced model against the full FE model of the default rotor."""

import numpy as np
import pytest

from ensemble.model.assembly import RotorModel
from ensemble.model.craig_bampton import craig_bampton, default_cutoff_hz
from ensemble.model.harmonic import unbalance_response
from ensemble.model.modal import modes
from ensemble.model.rotor_file import load_rotor


@pytest.fixture(scope="module")
def full():
    return RotorModel()


@pytest.fixture(scope="module")
def reduced(full):
    return craig_bampton(full)


def test_default_size_and_retained(full, reduced):
    # 5 retained (y23, z23, y_p, y26, z26) + 14 system modes below 1.82 kHz.
    labels = [full.dof_labels[i] for i in reduced.retained]
    assert labels == ["y23", "z23", "y_p(right)", "y26", "z26"]
    assert reduced.cutoff_hz == pytest.approx(default_cutoff_hz(full.omega_n1))
    assert reduced.cutoff_hz == pytest.approx(1820.0, rel=1e-3)
    assert reduced.n == 19
    # Retained rows of the basis are the identity: the physical DOFs stay physical.
    np.testing.assert_array_equal(reduced.T[list(reduced.retained), :5], np.eye(5))
    np.testing.assert_array_equal(reduced.T[list(reduced.retained), 5:], 0.0)


@pytest.mark.parametrize("gamma", [0.0, 6.0])
@pytest.mark.parametrize("rotor", ["default", "reconstruction"])
def test_kept_modes_match_the_full_model(rotor, gamma):
    """The kept modes (those below the cut-off at rest) within 0.5 % at rest and at 6
    omega_n1, where the gyroscopic split moves them. A full-model mode above the cut-off
    at rest may split below it at speed (the default rotor's 1834 Hz pair: 1812 Hz at
    gamma = 6); the basis never kept it, so the comparison is of the kept modes."""
    full = RotorModel(load_rotor(rotor))
    red = craig_bampton(full)
    rpm = gamma * full.omega_n1_rpm
    kept = len(red.modal_freq_hz)
    f_full = modes(full.matrices(), rpm, damped=False).freq_hz[:kept]
    f_red = modes(red.matrices(), rpm, damped=False).freq_hz[:kept]
    assert np.abs(f_red / f_full - 1).max() < 5e-3  # issue 2: within 0.5 %


@pytest.mark.parametrize("gamma", [0.0, 6.0])
def test_the_fixed_interface_basis_misses_that_on_the_reconstruction(gamma):
    """The classical fixed-interface basis of the same cut-off misses 0.5 % on the
    reconstruction (0.6-1.1 %), the reason the default basis is the system modes'."""
    full = RotorModel(load_rotor("reconstruction"))
    red = craig_bampton(full, method="fixed-interface")
    rpm = gamma * full.omega_n1_rpm
    f_full = modes(full.matrices(), rpm, damped=False).freq_hz
    f_red = modes(red.matrices(), rpm, damped=False).freq_hz
    k = f_full < red.cutoff_hz
    assert np.abs(f_red[: k.sum()] / f_full[k] - 1).max() > 5e-3


def test_unbalance_response_at_nodes_23_and_26(full, reduced):
    omegas = np.linspace(0.25, 6.5, 126) * full.omega_n1
    U_full = unbalance_response(full.matrices(), full.unbalance, omegas)
    U_red = unbalance_response(reduced.matrices(), reduced.unbalance, omegas)
    for node in (23, 26):
        for d in "yz":
            j = full.dof(node, d)
            err = np.abs(reduced.recover(U_red, j)[:, 0] - U_full[:, j]) / np.abs(U_full[:, j])
            assert err.max() < 0.01, (node, d, err.max())  # issue 2: within 1 %


def test_static_response_on_retained_dofs_is_exact(full, reduced):
    for dof in reduced.retained:
        f = np.zeros(full.n_dof)
        f[dof] = 1.0
        u_full = np.linalg.solve(full.K, f)
        q = np.linalg.solve(reduced.K, reduced.force_map(dof)[:, 0])
        u_red = reduced.recover(q, list(reduced.retained))
        # Constraint modes span the flexibility columns: round-off only.
        np.testing.assert_allclose(u_red, u_full[list(reduced.retained)], rtol=1e-9,
                                   atol=1e-12 * np.abs(u_full).max())


def test_all_modes_reproduce_full_model(full):
    # With every fixed-interface mode the basis is a change of coordinates: exact.
    import scipy.linalg as sla

    red = craig_bampton(full, n_modes=full.n_dof, method="fixed-interface")
    assert red.n == full.n_dof
    f_full = sla.eigh(full.K, full.M, eigvals_only=True)[:20]
    f_red = sla.eigh(red.K, red.M, eigvals_only=True)[:20]
    np.testing.assert_allclose(f_red, f_full, rtol=1e-8)


def test_fault_springs_add_exactly(full, reduced):
    # A contact spring at y23 and a loosened base, applied to both models.
    kc, kb1 = 8e7, 2e4
    iy, ip = full.dof(23, "y"), full.pedestal_dof()
    K = full.K.copy()
    K[iy, iy] += kc
    K[ip, ip] += kb1 - 2e8
    Kr = reduced.K.copy()
    Kr[0, 0] += kc
    Kr[2, 2] += kb1 - 2e8
    np.testing.assert_allclose(reduced.T.T @ K @ reduced.T, Kr, rtol=1e-9,
                               atol=1e-9 * np.abs(Kr).max())
    w_full = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(full.M, K)).real))[:8]
    w_red = np.sqrt(np.sort(np.linalg.eigvals(np.linalg.solve(reduced.M, Kr)).real))[:8]
    np.testing.assert_allclose(w_red, w_full, rtol=1e-3)
