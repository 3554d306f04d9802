"""Element matrices: the Timoshenko shaft element and the rigid disc (the bearing and
pedestal springs are assembled in ``ensemble.model.assembly``).

DOFs of a node, in this order: ``[y, z, theta_y, theta_z]`` (docs/model.md s. 1); the
shaft spins about +x at Omega (rad/s), so a forward whirl turns from +y towards +z.

A shaft element is built from one planar Timoshenko beam (Friswell, Penny, Garvey & Lees,
*Dynamics of Rotating Machines*, CUP 2010, eqs 5.40-5.49; equivalent to Nelson 1980) used
in both bending planes:

- plane x-y: coordinates ``a = [y1, theta_z1, y2, theta_z2]``; ``theta_z = dy/dx``;
- plane x-z: coordinates ``b = [z1, -theta_y1, z2, -theta_y2]``; ``-theta_y = dz/dx``.

The gyroscopic matrix (per unit spin speed) couples the planes: ``G_ab = 2 M_r``,
``G_ba = -2 M_r`` with ``M_r`` the planar rotary-inertia matrix (polar = 2 x diametral
area moment for a circular section). For a rigid disc the same coupling reads
``I_d theta_y'' + Omega I_p theta_z' = M_y`` and ``I_d theta_z'' - Omega I_p theta_y' = M_z``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

DOFS_PER_NODE = 4
DIRECTIONS = ("y", "z", "theta_y", "theta_z")

# Planar coordinate k of plane a / b -> (local node DOF index, sign).
_PLANE_A = ((0, 1.0), (3, 1.0))  # y, theta_z
_PLANE_B = ((1, 1.0), (2, -1.0))  # z, -theta_y


def shear_coefficient(nu: float, inner_diameter: float = 0.0, outer_diameter: float = 1.0) -> float:
    """Cowper's shear coefficient of a circular (hollow) section.

    kappa_s = 6 (1 + nu)(1 + m^2)^2 / ((7 + 6 nu)(1 + m^2)^2 + (20 + 12 nu) m^2), m = d_i / d_o;
    for a solid section this is the familiar 6 (1 + nu) / (7 + 6 nu) (0.886 for nu = 0.3).
    """
    m2 = (inner_diameter / outer_diameter) ** 2
    return 6 * (1 + nu) * (1 + m2) ** 2 / ((7 + 6 * nu) * (1 + m2) ** 2 + (20 + 12 * nu) * m2)


@dataclass(frozen=True)
class PlanarBeam:
    """Planar Timoshenko element matrices on ``[v1, psi1, v2, psi2]`` (psi = dv/dx)."""

    M_t: np.ndarray  # translational inertia (kg, kg m, kg m^2)
    M_r: np.ndarray  # rotary inertia
    K: np.ndarray  # bending + shear stiffness (N/m, N, N m)


# Many arguments on purpose: material and section constants of the element.
def planar_timoshenko(  # noqa: PLR0913
        E: float,
        G_shear: float,
        rho: float,
        area: float,
        inertia: float,
        length: float,
        kappa_s: float,
        shear: bool = True,
        rotary: bool = True,
        ) -> PlanarBeam:
    """Consistent Timoshenko element (interdependent interpolation, exact statically).

    Phi = 12 E I / (kappa_s G A L^2) (zero when ``shear`` is False: Euler-Bernoulli);
    K = E I / ((1 + Phi) L^3) [[12, 6L, -12, 6L], [6L, (4+Phi)L^2, -6L, (2-Phi)L^2], ...].
    """
    L = length
    phi = 12.0 * E * inertia / (kappa_s * G_shear * area * L**2) if shear else 0.0
    k = E * inertia / ((1.0 + phi) * L**3)
    K = k * np.array(
        [
            [12.0, 6 * L, -12.0, 6 * L],
            [6 * L, (4 + phi) * L**2, -6 * L, (2 - phi) * L**2],
            [-12.0, -6 * L, 12.0, -6 * L],
            [6 * L, (2 - phi) * L**2, -6 * L, (4 + phi) * L**2],
        ]
    )
    m1 = 13 / 35 + 7 * phi / 10 + phi**2 / 3
    m2 = 11 / 210 + 11 * phi / 120 + phi**2 / 24
    m3 = 9 / 70 + 3 * phi / 10 + phi**2 / 6
    m4 = 13 / 420 + 3 * phi / 40 + phi**2 / 24
    m5 = 1 / 105 + phi / 60 + phi**2 / 120
    m6 = 1 / 140 + phi / 60 + phi**2 / 120
    M_t = rho * area * L / (1 + phi) ** 2 * np.array(
        [
            [m1, m2 * L, m3, -m4 * L],
            [m2 * L, m5 * L**2, m4 * L, -m6 * L**2],
            [m3, m4 * L, m1, -m2 * L],
            [-m4 * L, -m6 * L**2, -m2 * L, m5 * L**2],
        ]
    )
    m7 = 6 / 5
    m8 = 1 / 10 - phi / 2
    m9 = 2 / 15 + phi / 6 + phi**2 / 3
    m10 = 1 / 30 + phi / 6 - phi**2 / 6
    M_r = rho * inertia / ((1 + phi) ** 2 * L) * np.array(
        [
            [m7, m8 * L, -m7, m8 * L],
            [m8 * L, m9 * L**2, -m8 * L, -m10 * L**2],
            [-m7, -m8 * L, m7, -m8 * L],
            [m8 * L, -m10 * L**2, -m8 * L, m9 * L**2],
        ]
    )
    if not rotary:
        M_r = np.zeros((4, 4))
    return PlanarBeam(M_t=M_t, M_r=M_r, K=K)


def _plane_maps() -> tuple[np.ndarray, np.ndarray]:
    """Matrices Ta, Tb (4 x 8) with a = Ta u_e, b = Tb u_e for an element's 8 DOFs."""
    Ta = np.zeros((4, 8))
    Tb = np.zeros((4, 8))
    for node in range(2):
        for k, (local, sign) in enumerate(_PLANE_A):
            Ta[2 * node + k, 4 * node + local] = sign
        for k, (local, sign) in enumerate(_PLANE_B):
            Tb[2 * node + k, 4 * node + local] = sign
    return Ta, Tb


_TA, _TB = _plane_maps()


@dataclass(frozen=True)
class ShaftElementMatrices:
    """8 x 8 matrices of one shaft element on ``[node i (y, z, th_y, th_z), node j (...)]``."""

    M: np.ndarray
    K: np.ndarray
    G: np.ndarray  # gyroscopic, per unit spin speed (N s/m per rad/s)


# Many arguments on purpose: material and section constants of the element.
def shaft_element(  # noqa: PLR0913
        E: float,
        nu: float,
        rho: float,
        length: float,
        outer_diameter: float,
        inner_diameter: float = 0.0,
        shear: bool = True,
        rotary: bool = True,
        gyroscopic: bool = True,
        ) -> ShaftElementMatrices:
    """Timoshenko shaft element of a hollow or solid circular section, both planes."""
    area = np.pi / 4 * (outer_diameter**2 - inner_diameter**2)
    inertia = np.pi / 64 * (outer_diameter**4 - inner_diameter**4)
    G_shear = E / (2 * (1 + nu))
    kappa_s = shear_coefficient(nu, inner_diameter, outer_diameter)
    pb = planar_timoshenko(E, G_shear, rho, area, inertia, length, kappa_s, shear, rotary)
    m_plane = pb.M_t + pb.M_r
    M = _TA.T @ m_plane @ _TA + _TB.T @ m_plane @ _TB
    K = _TA.T @ pb.K @ _TA + _TB.T @ pb.K @ _TB
    if gyroscopic:
        # The gyroscopic term uses the rotary inertia even where rotary inertia is switched
        # off in M; it is the polar moment that spins.
        Mr = pb.M_r if rotary else planar_timoshenko(
            E, G_shear, rho, area, inertia, length, kappa_s, shear, True
        ).M_r
        G = _TA.T @ (2 * Mr) @ _TB - _TB.T @ (2 * Mr) @ _TA
    else:
        G = np.zeros((8, 8))
    return ShaftElementMatrices(M=M, K=K, G=G)


def disc_matrices(mass: float, I_d: float, I_p: float) -> tuple[np.ndarray, np.ndarray]:
    """Rigid disc on one node: M = diag(m, m, I_d, I_d); G[th_y, th_z] = I_p = -G[th_z, th_y]."""
    M = np.diag([mass, mass, I_d, I_d])
    G = np.zeros((4, 4))
    G[2, 3] = I_p
    G[3, 2] = -I_p
    return M, G


def disc_properties(
    rho: float, outer_diameter: float, inner_diameter: float, width: float
) -> tuple[float, float, float]:
    """Mass (kg), diametral and polar inertia (kg m^2) of a uniform annular disc.

    m = rho pi (D^2 - d^2) w / 4; I_p = m (D^2 + d^2) / 8; I_d = I_p / 2 + m w^2 / 12.
    """
    m = rho * np.pi * (outer_diameter**2 - inner_diameter**2) * width / 4
    I_p = m * (outer_diameter**2 + inner_diameter**2) / 8
    I_d = I_p / 2 + m * width**2 / 12
    return m, I_d, I_p
