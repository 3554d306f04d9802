"""Full-order reference: one variant on the full FE model, plain NumPy/SciPy.

Independent of the reduced model and of the kernels: it steps the full 105-DOF rotor with
Newmark's average acceleration in its textbook form, carrying the acceleration,

    a(u) = 4 (u - u_n) / dt^2 - 4 v_n / dt - a_n,   v(u) = 2 (u - u_n) / dt - v_n,
    R(u) = M a(u) + (C + Omega G) v(u) + K u + E f(E^T u, E^T v(u)) - F_n+1 = 0,

solved by Newton's method with the exact tangent K_eff + E J_f E^T (Woodbury identity on a
factorised K_eff); E picks y_rub, z_rub and y_p. That is the ``endpoint`` treatment of the
laws' switches. With ``switching = "located"`` (the engine's default) the step is written in
its momentum form instead, with the fault forces' mean over the step's straight path:

    K_eff u = (4 M / dt^2 + 2 C_W / dt - K) u_n + 4 M / dt v_n + F_n + F_n+1 - 2 E f_bar(u),

and its tangent by forward differences of f_bar. The fault laws, endpoint and located, are
written out again in scalar form (the located ones walk the step's path piece by piece), so
that a slip in the vectorised laws would show up as a disagreement. It is slow (thousands
of steps per second) and exists to check the engine, not to replace it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import scipy.linalg as sla

from ..faults.pedestal import EXACT, HEALTHY, SIMPLIFIED
from ..faults.rub import AT_LIMIT, axes
from ..model.assembly import RotorModel
from ..model.channels import Channels
from ..model.rotor_file import rub_radius


@dataclass
class ReferenceRun:
    poincare: np.ndarray  # (revs, 10): the five output DOFs (ensemble.model.channels), velocities
    contact_fraction: float
    history: pd.DataFrame | None
    steps_per_rev: int


class _Laws:
    """The fault laws of one variant in scalar form (docs/model.md s. 4-5, written out once
    more here), endpoint and located, on (y_rub, z_rub, y_p)."""

    def __init__(self, model: RotorModel, row: dict, dt: float, omega: float):
        spec = model.spec
        self.row, self.dt = row, dt
        self.ped = spec.pedestals[0]
        self.beta_s = model.beta if spec.damping.beta_on == "structure" else 0.0
        self.n_idx, self.t_idx, self.n_sign, s_sign = axes(spec.rub.direction)
        surf = s_sign * rub_radius(spec) * omega * dt
        self.surf = surf if row["slip"] == "surface" else 0.0
        self.law = HEALTHY if not row["looseness"] else {
            "exact": EXACT, "simplified": SIMPLIFIED}[row["pedestal_law"]]

    # -- pedestal --------------------------------------------------------------------------
    def branch(self, y: float) -> int:
        """0 pressed (or healthy), 1 lifted within delta_1, 2 past it (docs/model.md s. 4)."""
        d1 = self.row["delta_1"]
        if self.law == HEALTHY or y < 0:
            return 0
        return 1 if (y < d1 or (self.law == EXACT and y == d1)) else 2

    def spring(self, y: float) -> tuple[float, float]:
        """(F_k, tangent stiffness) of the base spring at y."""
        k_b, k_b1, k_b2, d1 = (self.ped.k_base, self.row["k_b1"], self.row["k_b2"],
                               self.row["delta_1"])
        b = self.branch(y)
        if b == 0:
            return k_b * y, k_b
        if b == 1:
            return k_b1 * y, k_b1
        if self.law == EXACT:
            return k_b1 * y + k_b2 * (y - d1), k_b1 + k_b2
        return k_b1 * d1 + k_b * (y - d1), k_b

    def damping(self, b: int) -> float:
        """Damping coefficient of branch b, beta k_t included under 'structure'."""
        r, ped, beta = self.row, self.ped, self.beta_s
        if b == 1:
            return r["c_b1"] + beta * r["k_b1"]
        if b == 2 and self.law == EXACT:
            return ped.c_base + beta * (r["k_b1"] + r["k_b2"])
        return ped.c_base + beta * ped.k_base

    def pedestal_mean(self, y0: float, y1: float) -> float:
        """Mean base force along y0 -> y1: the path cut at the branch edges it crosses;
        spring pieces by their trapezoid (exact: linear), damping by its exact impulse."""
        if y1 == y0:
            return self.spring(y1)[0]
        edges = [e for e in ((0.0, self.row["delta_1"]) if self.law != HEALTHY else ())
                 if min(y0, y1) < e < max(y0, y1)]
        pts = [y0, *sorted(edges, reverse=bool(y1 < y0)), y1]
        Fk = impulse = 0.0
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            Fk += (b - a) * 0.5 * (self.spring(a)[0] + self.spring(b)[0])
            impulse += (b - a) * self.damping(self.branch(0.5 * (a + b)))
        return Fk / (y1 - y0) + impulse / self.dt

    # -- rub -------------------------------------------------------------------------------
    def rub_endpoint(self, xn: float, vn: float, slip: float, f_t_prev: float):
        """(F_N, F_T, state, dFN/dxn, dFT/dxn, dFT/dxt) at the step's end."""
        r = self.row
        elastic = r["eps_N"] * (xn - r["gap"])
        if not (elastic > 0 and elastic + r["c_rub"] * vn > 0):
            return 0.0, 0.0, 1, 0.0, 0.0, 0.0
        F_N = elastic + r["c_rub"] * vn
        dFN = r["eps_N"] + r["c_rub"] * 2 / self.dt
        trial = f_t_prev - r["eps_T"] * slip
        if abs(trial) <= r["mu"] * F_N:
            return F_N, trial, 3, dFN, 0.0, -r["eps_T"]
        sgn = float(np.sign(trial))
        return F_N, r["mu"] * F_N * sgn, 2, dFN, r["mu"] * sgn * dFN, 0.0

    def rub_mean(self, xn0: float, xn1: float, slip: float, f_t_prev: float):
        """(F_N_bar, F_T_bar, F_N end, F_T end, state end) along the path tau = 0..1: a free
        piece, then a sticking piece until |F_T| reaches mu F_N, then a sliding one."""
        r = self.row
        vbar = (xn1 - xn0) / self.dt
        e0 = r["eps_N"] * (xn0 - r["gap"])
        de = r["eps_N"] * (xn1 - xn0)
        e_min = max(0.0, -r["c_rub"] * vbar)
        in0, in1 = e0 > e_min, e0 + de > e_min
        if not (in0 or in1):
            return 0.0, 0.0, 0.0, 0.0, 1
        cross = min(max((e_min - e0) / de, 0.0), 1.0) if de != 0 else 0.0
        ta, tb = (0.0 if in0 else cross), (1.0 if in1 else cross)

        def normal(tau):
            return e0 + de * tau + r["c_rub"] * vbar

        mu = r["mu"]
        fn_bar = (tb - ta) * 0.5 * (normal(ta) + normal(tb))
        rate = -r["eps_T"] * slip  # dF_T/dtau while sticking
        grow = mu * de  # d(mu F_N)/dtau
        F = min(max(f_t_prev, -mu * normal(ta)), mu * normal(ta)) if in0 else 0.0
        side = np.sign(F) if F != 0 else np.sign(rate)
        sliding = abs(F) >= mu * normal(ta) * (1.0 - AT_LIMIT) and side * rate >= grow
        tau, ft_bar = ta, 0.0
        if not sliding:
            up = ta + (mu * normal(ta) - F) / (rate - grow) if rate > grow else np.inf
            down = ta + (mu * normal(ta) + F) / (-rate - grow) if -rate > grow else np.inf
            tau = min(up, down, tb)
            ft_bar += (tau - ta) * (F + 0.5 * rate * (tau - ta))
            F += rate * (tau - ta)
            if tau < tb:
                sliding, side = True, (1.0 if up <= down else -1.0)
        if sliding:
            ft_bar += side * (tb - tau) * 0.5 * mu * (normal(tau) + normal(tb))
        if not in1:
            return fn_bar, ft_bar, 0.0, 0.0, 1
        F_T = side * mu * normal(1.0) if sliding else F
        return fn_bar, ft_bar, normal(1.0), F_T, 2 if sliding else 3

    # -- both ------------------------------------------------------------------------------
    def endpoint(self, x, xd, x0, f_t_prev):
        """Fault force on (y_rub, z_rub, y_p) at the step's end (x, velocity xd; x0 at its
        start), its tangent, F_N, F_T and the contact state; the pedestal's damping branch
        lags a step (that of x0)."""
        ni, ti, sg = self.n_idx, self.t_idx, self.n_sign
        f, J = np.zeros(3), np.zeros((3, 3))
        F_N = F_T = 0.0
        state = 1
        if self.row["rub"]:
            F_N, F_T, state, dfn, dft_n, dft_t = self.rub_endpoint(
                sg * x[ni], sg * xd[ni], x[ti] - x0[ti] + self.surf, f_t_prev)
            f[ni], f[ti] = sg * F_N, -F_T
            J[ni, ni], J[ti, ni], J[ti, ti] = dfn, -sg * dft_n, -dft_t
        Fk, kt = self.spring(x[2])
        c = self.damping(self.branch(x0[2]))
        f[2] = Fk + c * xd[2]
        J[2, 2] = kt + c * 2 / self.dt
        return f, J, F_N, F_T, state

    def mean(self, x0, x1, f_t_prev):
        """f_bar on (y_rub, z_rub, y_p) along x0 -> x1, F_N, F_T and the state at the end."""
        ni, ti, sg = self.n_idx, self.t_idx, self.n_sign
        f = np.zeros(3)
        F_N = F_T = 0.0
        state = 1
        if self.row["rub"]:
            fn, ft, F_N, F_T, state = self.rub_mean(sg * x0[ni], sg * x1[ni],
                                                    x1[ti] - x0[ti] + self.surf, f_t_prev)
            f[ni], f[ti] = sg * fn, -ft
        f[2] = self.pedestal_mean(x0[2], x1[2])
        return f, F_N, F_T, state


class _FullOrder:
    """The full model's Newmark step for one variant (module doc), endpoint or located."""

    def __init__(self, model: RotorModel, row: dict, steps_per_rev: int, newton_tol: float,
                 max_iter: int):
        ped = model.spec.pedestals[0]
        node = model.spec.rub.node
        self.dofs = [model.dof(node, "y"), model.dof(node, "z"), model.pedestal_dof(ped.name)]
        self.model, self.tol, self.max_iter = model, newton_tol, max_iter
        self.omega = float(row["gamma"]) * model.omega_n1
        self.dt = dt = 2 * np.pi / (self.omega * steps_per_rev)
        self.laws = _Laws(model, row, dt, self.omega)
        self.K = model.K.copy()
        C = model.C.copy()
        self.K[self.dofs[2], self.dofs[2]] -= ped.k_base
        C[self.dofs[2], self.dofs[2]] -= ped.c_base + self.laws.beta_s * ped.k_base
        self.CW = C + self.omega * model.G
        self.a0, self.a1 = 4 / dt**2, 2 / dt
        self.K_eff = self.K + self.a1 * self.CW + self.a0 * model.M
        self.lu = sla.lu_factor(self.K_eff)
        E = np.zeros((model.n_dof, 3))
        E[self.dofs, range(3)] = 1.0
        self.E = E
        self.KiE = sla.lu_solve(self.lu, E)
        self.f_u = model.unbalance * float(row["unbalance_scale"]) * self.omega**2

    def _newton_update(self, R, J):
        """(K_eff + E J E^T)^-1 R by Woodbury: K_eff^-1 R - KiE (I + J E^T KiE)^-1 J E^T
        K_eff^-1 R."""
        z = sla.lu_solve(self.lu, R)
        return z - self.KiE @ np.linalg.solve(np.eye(3) + J @ self.KiE[self.dofs],
                                              J @ z[self.dofs])

    def step_endpoint(self, u, v, a, F, f_t):
        M, d = self.model.M, self.dofs
        rhs = F + M @ (self.a0 * u + 4 / self.dt * v + a) + self.CW @ (self.a1 * u + v)
        un = u.copy()
        for _ in range(self.max_iter):
            xN = un[d]
            f, J, *_ = self.laws.endpoint(xN, self.a1 * (xN - u[d]) - v[d], u[d], f_t)
            du = self._newton_update(self.K_eff @ un - rhs + self.E @ f, J)
            un -= du
            if np.max(np.abs(du[d])) <= self.tol and np.max(np.abs(du)) <= self.tol:
                break
        xN = un[d]
        _, _, F_N, F_T, state = self.laws.endpoint(xN, self.a1 * (xN - u[d]) - v[d], u[d], f_t)
        return un, F_N, F_T, state

    def step_located(self, u, v, F_prev, F, f_t):
        M, d = self.model.M, self.dofs
        rhs = F_prev + F + M @ (self.a0 * u + 4 / self.dt * v) + self.CW @ (self.a1 * u) \
            - self.K @ u
        x0 = u[d]
        un = u.copy()
        for _ in range(self.max_iter):
            xN = un[d]
            f, *_ = self.laws.mean(x0, xN, f_t)
            J = np.zeros((3, 3))
            for j in range(3):  # the tangent by forward differences
                h = 1e-8 * abs(xN[j] - x0[j]) + 1e-15
                xh = xN.copy()
                xh[j] += h
                J[:, j] = 2 * (self.laws.mean(x0, xh, f_t)[0] - f) / h
            du = self._newton_update(self.K_eff @ un - rhs + 2 * self.E @ f, J)
            un -= du
            if np.max(np.abs(du)) <= self.tol:
                break
        _, F_N, F_T, state = self.laws.mean(x0, un[d], f_t)
        return un, F_N, F_T, state


def run_reference(model: RotorModel, row: pd.Series, steps_per_rev: int, revs: int,  # noqa: PLR0913
                  record_from: int = 0, samples_per_rev: int = 0,
                  newton_tol: float = 1e-12, max_iter: int = 30,
                  switching: str = "located") -> ReferenceRun:
    """Integrate one prepared variant row (``ensemble.engine.variants.prepare``) for ``revs``
    revolutions from rest; Poincare samples are kept from revolution ``record_from`` on,
    and ``samples_per_rev`` > 0 also keeps a history over that window. ``switching``:
    'located' or 'endpoint' (module doc). (The options are the run's: length, window,
    sampling, Newton tolerance, treatment.)"""
    if switching not in ("located", "endpoint"):
        raise ValueError(f"switching {switching!r}; allowed 'located' or 'endpoint'")
    row = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}  # plain floats
    fo = _FullOrder(model, row, steps_per_rev, newton_tol, max_iter)
    ch = Channels.of_spec(model.spec)
    out = [fo.dofs[0], fo.dofs[1], model.dof(ch.bearing_node, "y"),
           model.dof(ch.bearing_node, "z"), fo.dofs[2]]
    n = model.n_dof
    # Start at rest, in equilibrium with the load at t = 0 (as the engine's step assumes).
    u, v = np.zeros(n), np.zeros(n)
    a = np.linalg.solve(model.M, np.real(fo.f_u))
    f_t = 0.0
    poincare, rows_hist = [], []
    contact_steps = rec_steps = 0
    decim = steps_per_rev // samples_per_rev if samples_per_rev else 0
    F_prev = np.real(fo.f_u)
    for rev in range(revs):
        for s in range(steps_per_rev):
            F = np.real(fo.f_u * np.exp(1j * 2 * np.pi * (s + 1) / steps_per_rev))
            if switching == "located":
                un, F_N, F_T, state = fo.step_located(u, v, F_prev, F, f_t)
            else:
                un, F_N, F_T, state = fo.step_endpoint(u, v, a, F, f_t)
            f_t, F_prev = F_T, F
            vn = fo.a1 * (un - u) - v
            a = fo.a0 * (un - u) - 4 / fo.dt * v - a
            u, v = un, vn
            if rev >= record_from:
                rec_steps += 1
                contact_steps += state > 1
                if decim and (s + 1) % decim == 0:
                    rows_hist.append([*(u[out]), F_N, F_T, state])
        if rev >= record_from:
            poincare.append(np.concatenate([u[out], v[out]]))
    hist = pd.DataFrame(rows_hist, columns=list(ch.history)) if decim else None
    return ReferenceRun(np.array(poincare), contact_steps / max(rec_steps, 1), hist,
                        steps_per_rev)
