"""The assembled rotor: the built-in rotors against ROSS, Jeffcott rotor, gyroscopic splitting."""

import numpy as np
import pytest
import scipy.linalg as sla

from ensemble.model.assembly import RPM, RotorModel
from ensemble.model.damping import rayleigh_coefficients
from ensemble.model.examples import STEEL, jeffcott, uniform_beam
from ensemble.model.modal import campbell, critical_speeds, modes
from ensemble.model.rotor_file import Disc, load_rotor


@pytest.fixture(scope="module")
def default_model():
    return RotorModel()


# Forward synchronous critical speeds and standstill natural frequencies (r/min) of the
# built-in rotors from ROSS, an independent Timoshenko model of the same rotor file
# (benchmarks/ross_reference.py: 1680.0 / 6450.0 and 1677.1 / 6446.2 for the default,
# 1680.4 / 6451.8 and 1677.2 / 6425.2 for the reconstruction). Both were calibrated to the
# source's 1680 and 6450 r/min within 1 % (docs/model.md s. 8).
ROSS = {"default": ((1680.0, 6450.0), (1677.1, 6446.2)),
        "reconstruction": ((1680.4, 6451.8), (1677.2, 6425.2))}


@pytest.mark.parametrize("name", sorted(ROSS))
def test_builtin_rotor_critical_speeds(name):
    model = RotorModel(load_rotor(name))
    crit = [c for c in critical_speeds(model.matrices(), 20000) if c.whirl == "forward"]
    assert crit[0].rpm == pytest.approx(1680.0, rel=0.01)
    assert crit[1].rpm == pytest.approx(6450.0, rel=0.01)
    (c1, c2), _ = ROSS[name]
    assert crit[0].rpm == pytest.approx(c1, abs=0.5)
    assert crit[1].rpm == pytest.approx(c2, abs=1.0)


@pytest.mark.parametrize("name", sorted(ROSS))
def test_builtin_rotor_standstill_frequencies_match_ross(name):
    f = modes(RotorModel(load_rotor(name)).matrices(), 0.0, damped=False).freq_hz * 60
    # Each mode comes as a nearly degenerate y/z pair (anisotropic supports).
    _, (f1, f2) = ROSS[name]
    assert f[0] == pytest.approx(f1, abs=0.5) and f[1] == pytest.approx(f1, abs=0.5)
    assert f[2] == pytest.approx(f2, abs=1.0) and f[3] == pytest.approx(f2, abs=1.0)


def test_rayleigh_coefficients_match_model_md(default_model):
    a, b = rayleigh_coefficients(1680, 6450, 0.04, 0.04)
    assert a == pytest.approx(11.17, abs=0.005) and b == pytest.approx(9.40e-5, rel=2e-3)
    assert default_model.alpha == a and default_model.beta == b
    # They give xi = 0.04 at both speeds: xi(w) = alpha / 2w + beta w / 2.
    for w in (1680 * RPM, 6450 * RPM):
        assert a / (2 * w) + b * w / 2 == pytest.approx(0.04, rel=1e-12)
    # The damped first forward mode has about that ratio.
    m = modes(default_model.matrices(), 1680.0)
    k = m.whirl.index("forward")
    assert m.damping_ratio[k] == pytest.approx(0.04, rel=0.02)


def test_dof_map(default_model):
    m = default_model
    assert m.n_dof == 26 * 4 + 1
    assert m.dof(23, "y") == 88 and m.dof(23, "z") == 89 and m.dof(1, "theta_z") == 3
    assert m.pedestal_dof("right") == 104 and m.dof_labels[104] == "y_p(right)"
    assert m.dof_labels[m.dof(26, "theta_y")] == "theta_y26"
    with pytest.raises(ValueError, match="allowed 1..26"):
        m.dof(27, "y")
    # The right bearing joins y26 to y_p; z26 goes to ground.
    iy, ip = m.dof(26, "y"), m.pedestal_dof()
    assert m.K_support[iy, ip] == -5e8 and m.K_support[m.dof(26, "z"), ip] == 0
    assert m.M[ip, ip] == pytest.approx(1.256)


def test_unbalance_turns_with_the_shaft(default_model):
    w = 100.0
    f0 = default_model.unbalance_force(w, 0.0)
    fq = default_model.unbalance_force(w, np.pi / (2 * w))
    iy, iz = default_model.dof(19, "y"), default_model.dof(19, "z")
    me = default_model.spec.discs[1].unbalance  # disc 2, at node 19
    assert f0[iy] == pytest.approx(me * w**2) and abs(f0[iz]) < 1e-12
    assert fq[iz] == pytest.approx(me * w**2) and abs(fq[iy]) < 1e-9


@pytest.mark.parametrize("shear", [False, True])
def test_jeffcott_critical_speed(shear):
    L, d, m_d = 0.6, 0.012, 2.0
    model = RotorModel(jeffcott(L, d, m_d, shear=shear, k_support=1e8))
    E, G = STEEL.E, STEEL.E / (2 * (1 + STEEL.nu))
    A, I = np.pi * d**2 / 4, np.pi * d**4 / 64
    from ensemble.model.elements import shear_coefficient

    k_s = 1e8  # N/m, each support, in series with the shaft
    flex = (L**3 / (48 * E * I) + (L / (4 * shear_coefficient(STEEL.nu) * G * A) if shear else 0)
            + 1 / (2 * k_s))
    w_exact = np.sqrt(1 / flex / m_d)
    crit = critical_speeds(model.matrices())
    # A point mass at mid-span does not tilt, so forward and backward coincide; the shaft
    # mass (rho = 1e-3 kg/m^3: 7e-8 kg against 2 kg) shifts it by ~1e-8.
    assert crit[0].rpm * RPM == pytest.approx(w_exact, rel=1e-6)
    assert crit[1].rpm * RPM == pytest.approx(w_exact, rel=1e-6)


def _disc_on_massless_shaft(L, a, d, m, Id, Ip, omega, k_s):
    """Analytic 4-DOF model: rigid disc at x = a on a massless Euler shaft whose ends sit on
    springs k_s.

    Flexibility at x = a (b = L - a) for force P and moment M in one plane (Maxwell-Mohr):
    f_PP = a^2 b^2 / 3EIL, f_PM = a b (b - a) / 3EIL, f_MM = (a^3 + b^3) / 3EIL^2, plus the
    rigid-body motion on the springs, [[a^2 + b^2, a - b], [a - b, 2]] / (k_s L^2).
    Coordinates [y, z, theta_y, theta_z]; slopes dy/dx = theta_z, dz/dx = -theta_y.
    Disc: I_d theta_y'' + Omega I_p theta_z' = M_y, I_d theta_z'' - Omega I_p theta_y' = M_z.
    """
    EI = STEEL.E * np.pi * d**4 / 64
    b = L - a
    F = np.array([[a**2 * b**2 / (3 * EI * L), a * b * (b - a) / (3 * EI * L)],
                  [a * b * (b - a) / (3 * EI * L), (a**3 + b**3) / (3 * EI * L**2)]])
    F += np.array([[a**2 + b**2, a - b], [a - b, 2.0]]) / (k_s * L**2)
    k = np.linalg.inv(F)  # plane stiffness on (v, dv/dx)
    K = np.zeros((4, 4))
    K[np.ix_([0, 3], [0, 3])] = k  # (y, theta_z)
    S = np.diag([1.0, -1.0])  # (z, theta_y) = S (z, dz/dx)
    K[np.ix_([1, 2], [1, 2])] = S @ k @ S
    M = np.diag([m, m, Id, Id])
    G = np.zeros((4, 4))
    G[2, 3], G[3, 2] = Ip, -Ip
    A = np.block([[np.zeros((4, 4)), np.eye(4)], [-np.linalg.solve(M, K),
                                                    -omega * np.linalg.solve(M, G)]])
    s = np.linalg.eigvals(A)
    return np.sort(s.imag[s.imag > 0]) / (2 * np.pi)


def test_gyroscopic_splitting_against_analytic_disc_model():
    L, a, d = 0.5, 0.15, 0.015  # disc at 30 % of the span: the disc tilts in mode 1
    m, Id, Ip = 1.5, 0.004, 0.008
    n_el = 10
    node = round(a / L * n_el) + 1
    light = type(STEEL)(STEEL.E, STEEL.nu, 1e-3)
    k_s = 2e6  # N/m: soft enough to matter (~10 % of the frequencies)
    spec = uniform_beam(L, d, n_el, material=light, shear=False, k_support=k_s,
                        discs=(Disc("disc", node, m, Id, Ip),))
    model = RotorModel(spec)
    previous = None
    for rpm in (0.0, 3000.0, 10000.0):
        md = modes(model.matrices(), rpm, damped=False)
        f_exact = _disc_on_massless_shaft(L, a, d, m, Id, Ip, rpm * RPM, k_s)
        # A 1e-3 kg/m^3 shaft (2e-7 kg) is negligible beside the disc: agreement to 1e-6.
        np.testing.assert_allclose(md.freq_hz[:4], f_exact, rtol=1e-6)
        if rpm > 0:
            # The lower pair: backward below forward, and the gap widens with speed.
            assert md.whirl[:2] == ("backward", "forward")
            split = md.freq_hz[1] - md.freq_hz[0]
            assert split > 0 and (previous is None or split > previous)
            previous = split


def test_campbell_forward_up_backward_down(default_model):
    t = campbell(default_model.matrices(), [1000.0, 6000.0, 12000.0], n_modes=6)
    for whirl, sign in (("forward", 1), ("backward", -1)):
        g = t[(t.whirl == whirl) & (t.freq_hz < 400)].sort_values("speed_rpm")
        for _, grp in g.groupby(g.freq_hz.round(-1) // 100):  # one mode family at a time
            f = grp.freq_hz.to_numpy()
            if len(f) > 1:
                assert np.all(sign * np.diff(f) > 0)


def test_undamped_modes_match_symmetric_solver_at_rest(default_model):
    m = default_model
    f_sym = np.sqrt(sla.eigh(m.K, m.M, eigvals_only=True)[:10]) / (2 * np.pi)
    np.testing.assert_allclose(modes(m.matrices(), 0.0, damped=False).freq_hz[:10], f_sym,
                               rtol=1e-9)
