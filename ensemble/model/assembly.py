"""Finite-element assembly of the rotor: M, K, C, G and the unbalance load.

Equation of motion (docs/model.md s. 2, [12], faults left out):

    M u'' + (C + Omega G) u' + K u = Omega^2 Re(f_u exp(i Omega t))

DOF map: node n (1-based), direction d in ``DIRECTIONS`` -> ``4 (n - 1) + DIRECTIONS.index(d)``;
each pedestal mass adds one vertical DOF after the shaft DOFs, in file order.
All matrices are dense ``numpy`` arrays in SI units; G is per unit spin speed (rad/s).
"""

from __future__ import annotations

from functools import cached_property

import numpy as np

from . import elements
from .damping import rayleigh_coefficients
from .elements import DIRECTIONS, DOFS_PER_NODE
from .matrices import RPM, Matrices  # noqa: F401 (RPM re-exported)
from .rotor_file import RotorSpec, load_rotor


class RotorModel:
    """The assembled FE model of a :class:`RotorSpec` (built-in default rotor if none)."""

    def __init__(self, spec: RotorSpec | None = None):
        self.spec = spec if spec is not None else load_rotor()
        sh = self.spec.shaft
        self.n_nodes = sh.n_nodes
        self.pedestal_names = tuple(p.name for p in self.spec.pedestals)
        self.n_dof = DOFS_PER_NODE * self.n_nodes + len(self.pedestal_names)
        self._assemble()

    # -- DOF map -------------------------------------------------------------------------
    def dof(self, node: int, direction: str) -> int:
        """Global index of (node, direction); node is 1-based as in the rotor file."""
        if not 1 <= node <= self.n_nodes:
            raise ValueError(f"node {node} out of range; allowed 1..{self.n_nodes}")
        if direction not in DIRECTIONS:
            raise ValueError(f"direction {direction!r}; allowed {', '.join(DIRECTIONS)}")
        return DOFS_PER_NODE * (node - 1) + DIRECTIONS.index(direction)

    def pedestal_dof(self, name: str = "right") -> int:
        """Global index of the vertical DOF y_p of a pedestal mass."""
        if name not in self.pedestal_names:
            raise ValueError(f"pedestal {name!r} unknown; allowed {self.pedestal_names}")
        return DOFS_PER_NODE * self.n_nodes + self.pedestal_names.index(name)

    @cached_property
    def dof_labels(self) -> tuple[str, ...]:
        """Readable label per DOF, e.g. ``'y23'``, ``'theta_z4'``, ``'y_p(right)'``."""
        labels = [f"{d}{n}" for n in range(1, self.n_nodes + 1) for d in DIRECTIONS]
        labels += [f"y_p({p})" for p in self.pedestal_names]
        return tuple(labels)

    def nonlinear_dofs(self) -> list[int]:
        """DOFs that carry a fault force: the rub node (y, z) and every pedestal y_p."""
        out = []
        if self.spec.rub is not None:
            out += [self.dof(self.spec.rub.node, "y"), self.dof(self.spec.rub.node, "z")]
        out += [self.pedestal_dof(p) for p in self.pedestal_names]
        return out

    def pedestal_bearing_dofs(self) -> list[int]:
        """y and z of every shaft node whose bearing sits on a pedestal mass."""
        return [self.dof(b.node, d) for b in self.spec.bearings if b.pedestal for d in "yz"]

    # -- assembly ------------------------------------------------------------------------
    def _assemble(self) -> None:
        spec, n = self.spec, self.n_dof
        mat, sh = spec.material, spec.shaft
        M_s, K_s, G = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        for e in range(sh.n_elements):
            el = elements.shaft_element(
                mat.E, mat.nu, mat.rho, sh.element_lengths[e], sh.outer_diameters[e],
                sh.inner_diameters[e], sh.shear_effects, sh.rotary_inertia, sh.gyroscopic)
            idx = slice(DOFS_PER_NODE * e, DOFS_PER_NODE * (e + 2))
            M_s[idx, idx] += el.M
            K_s[idx, idx] += el.K
            G[idx, idx] += el.G
        for d in spec.discs:
            Md, Gd = elements.disc_matrices(d.mass, d.I_d, d.I_p)
            idx = slice(DOFS_PER_NODE * (d.node - 1), DOFS_PER_NODE * d.node)
            M_s[idx, idx] += Md
            if sh.gyroscopic:
                G[idx, idx] += Gd
        M_sup, K_sup, C_sup = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        for b in spec.bearings:
            iy, iz = self.dof(b.node, "y"), self.dof(b.node, "z")
            _add_spring(K_sup, iz, None, b.k_z)
            _add_spring(C_sup, iz, None, b.c_z)
            jy = self.pedestal_dof(b.pedestal) if b.pedestal else None
            _add_spring(K_sup, iy, jy, b.k_y)
            _add_spring(C_sup, iy, jy, b.c_y)
        self.K_base = np.zeros((n, n))  # pedestal-to-base springs (the looseness site)
        self.C_base = np.zeros((n, n))
        for p in spec.pedestals:
            ip = self.pedestal_dof(p.name)
            M_sup[ip, ip] += p.mass
            self.K_base[ip, ip] += p.k_base
            self.C_base[ip, ip] += p.c_base
        self.M_shaft, self.K_shaft = M_s, K_s
        self.M = M_s + M_sup
        self.K_support = K_sup
        self.K = K_s + K_sup + self.K_base
        self.G = G
        self.C_bearing = C_sup
        self._set_damping()

    def _set_damping(self) -> None:
        dmp = self.spec.damping
        if dmp.omega_n1_rpm is None:
            from .modal import critical_speeds

            crit = [c for c in critical_speeds(Matrices(self.M, self.K, 0 * self.K, self.G))
                    if c.whirl == "forward"]
            if len(crit) < 2:
                raise ValueError("[damping]: fewer than two forward critical speeds found; "
                                 "give omega_n1_rpm and omega_n2_rpm")
            w1, w2 = crit[0].rpm, crit[1].rpm
        else:
            w1, w2 = dmp.omega_n1_rpm, dmp.omega_n2_rpm
        self.omega_n1_rpm, self.omega_n2_rpm = w1, w2
        self.alpha, self.beta = rayleigh_coefficients(w1, w2, dmp.xi_1, dmp.xi_2)
        if dmp.beta_on == "structure":
            C_s = self.alpha * self.M + self.beta * self.K
        else:
            C_s = self.alpha * self.M_shaft + self.beta * self.K_shaft
        self.C = C_s + self.C_bearing + self.C_base

    # -- derived -------------------------------------------------------------------------
    @property
    def omega_n1(self) -> float:
        """Reference first critical speed (rad/s) that defines gamma = Omega / omega_n1."""
        return self.omega_n1_rpm * RPM

    def matrices(self) -> Matrices:
        return Matrices(self.M, self.K, self.C, self.G)

    @cached_property
    def unbalance(self) -> np.ndarray:
        """Complex unbalance vector f_u (kg m): load = Omega^2 Re(f_u exp(i Omega t)).

        A disc of unbalance m e at phase phi gives m e Omega^2 [cos(Omega t + phi),
        sin(Omega t + phi)] in (y, z): the mass turns with the shaft, from +y towards +z.
        """
        f = np.zeros(self.n_dof, dtype=complex)
        for d in self.spec.discs:
            me = d.unbalance * np.exp(1j * np.deg2rad(d.unbalance_phase_deg))
            f[self.dof(d.node, "y")] += me
            f[self.dof(d.node, "z")] += -1j * me
        return f

    def unbalance_force(self, omega: float, t: float | np.ndarray) -> np.ndarray:
        """Real unbalance force (N) at time(s) t for spin speed omega (rad/s)."""
        t = np.asarray(t, dtype=float)
        return omega**2 * np.real(np.multiply.outer(np.exp(1j * omega * t), self.unbalance))


def _add_spring(A: np.ndarray, i: int, j: int | None, k: float) -> None:
    """Spring k between DOF i and DOF j (ground when j is None)."""
    A[i, i] += k
    if j is not None:
        A[j, j] += k
        A[i, j] -= k
        A[j, i] -= k
