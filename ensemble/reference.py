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

from .contact import axes
from .model import RotorModel
from .pedestal import EXACT, HEALTHY, SIMPLIFIED
from .rotor_file import rub_radius


@dataclass
class ReferenceRun:
    poincare: np.ndarray  # (revs, 10): y23 z23 y26 z26 y_p and their velocities
    contact_fraction: float
    history: pd.DataFrame | None
    steps_per_rev: int


def run_reference(model: RotorModel, row: pd.Series, steps_per_rev: int, revs: int,
                  record_from: int = 0, samples_per_rev: int = 0,
                  newton_tol: float = 1e-12, max_iter: int = 30,
                  switching: str = "located") -> ReferenceRun:
    """Integrate one prepared variant row (``ensemble.variants.prepare``) for ``revs``
    revolutions from rest; Poincare samples are kept from revolution ``record_from`` on,
    and ``samples_per_rev`` > 0 also keeps a history over that window. ``switching``:
    'located' or 'endpoint' (module doc)."""
    if switching not in ("located", "endpoint"):
        raise ValueError(f"switching {switching!r}; allowed 'located' or 'endpoint'")
    row = {k: (v.item() if hasattr(v, "item") else v) for k, v in row.items()}  # plain floats
    spec = model.spec
    ped = spec.pedestals[0]
    n = model.n_dof
    node = spec.rub.node
    dofs = [model.dof(node, "y"), model.dof(node, "z"), model.pedestal_dof(ped.name)]
    out = [dofs[0], dofs[1], model.dof(26, "y"), model.dof(26, "z"), dofs[2]]
    beta_s = model.beta if spec.damping.beta_on == "structure" else 0.0
    K = model.K.copy()
    C = model.C.copy()
    K[dofs[2], dofs[2]] -= ped.k_base
    C[dofs[2], dofs[2]] -= ped.c_base + beta_s * ped.k_base
    omega = float(row["gamma"]) * model.omega_n1
    dt = 2 * np.pi / (omega * steps_per_rev)
    CW = C + omega * model.G
    a0, a1 = 4 / dt**2, 2 / dt
    K_eff = K + a1 * CW + a0 * model.M
    lu = sla.lu_factor(K_eff)
    E = np.zeros((n, 3))
    E[dofs, range(3)] = 1.0
    KiE = sla.lu_solve(lu, E)
    f_u = model.unbalance * float(row["unbalance_scale"]) * omega**2
    n_idx, t_idx, n_sign, s_sign = axes(spec.rub.direction)
    surf = s_sign * rub_radius(spec) * omega * dt
    surf = surf if row["slip"] == "surface" else 0.0
    law = HEALTHY if not row["looseness"] else {"exact": EXACT,
                                                "simplified": SIMPLIFIED}[row["pedestal_law"]]

    def branch(y):
        """0 pressed (or healthy), 1 lifted within delta_1, 2 past it (docs/model.md s. 4)."""
        if law == HEALTHY or y < 0:
            return 0
        return 1 if (y < row["delta_1"] or (law == EXACT and y == row["delta_1"])) else 2

    def forces(x, xd, x_old_t, y_p_old, f_t_prev):
        """Fault force on (y_rub, z_rub, y_p), its tangent, F_N, F_T and the contact state
        (scalar arithmetic, docs/model.md s. 4-5, written out once more here)."""
        f, J = np.zeros(3), np.zeros((3, 3))
        F_N = F_T = 0.0
        state = 1
        if row["rub"]:
            xn, vn = n_sign * x[n_idx], n_sign * xd[n_idx]
            elastic = row["eps_N"] * (xn - row["gap"])
            if elastic > 0 and elastic + row["c_rub"] * vn > 0:
                F_N = elastic + row["c_rub"] * vn
                dFN = row["eps_N"] + row["c_rub"] * a1
                trial = f_t_prev - row["eps_T"] * (x[t_idx] - x_old_t + surf)
                J[n_idx, n_idx] = dFN
                if abs(trial) <= row["mu"] * F_N:
                    F_T, state = trial, 3
                    J[t_idx, t_idx] = row["eps_T"]
                else:
                    sgn = float(np.sign(trial))
                    F_T, state = row["mu"] * F_N * sgn, 2
                    J[t_idx, n_idx] = -n_sign * row["mu"] * sgn * dFN
                f[n_idx] = n_sign * F_N
                f[t_idx] = -F_T
        y, yd = x[2], xd[2]
        k_b, k_b1, k_b2, d1 = ped.k_base, row["k_b1"], row["k_b2"], row["delta_1"]
        b = branch(y)
        if b == 0:
            Fk, kt = k_b * y, k_b
        elif b == 1:
            Fk, kt = k_b1 * y, k_b1
        elif law == EXACT:
            Fk, kt = k_b1 * y + k_b2 * (y - d1), k_b1 + k_b2
        else:
            Fk, kt = k_b1 * d1 + k_b * (y - d1), k_b
        b0 = branch(y_p_old)  # the damping branch lags by one step (ensemble.pedestal)
        c = {0: ped.c_base + beta_s * k_b, 1: row["c_b1"] + beta_s * k_b1,
             2: ped.c_base + beta_s * (k_b1 + k_b2 if law == EXACT else k_b)}[b0]
        f[2] = Fk + c * yd
        J[2, 2] = kt + c * a1
        return f, J, F_N, F_T, state

    def c_branch(b):
        return {0: ped.c_base + beta_s * ped.k_base, 1: row["c_b1"] + beta_s * row["k_b1"],
                2: ped.c_base + beta_s * (row["k_b1"] + row["k_b2"] if law == EXACT
                                          else ped.k_base)}[b]

    def spring(y):
        k_b, k_b1, k_b2, d1 = ped.k_base, row["k_b1"], row["k_b2"], row["delta_1"]
        b = branch(y)
        if b == 0:
            return k_b * y
        if b == 1:
            return k_b1 * y
        return k_b1 * y + k_b2 * (y - d1) if law == EXACT else k_b1 * d1 + k_b * (y - d1)

    def pedestal_mean(y0, y1):
        """Mean base force along y0 -> y1: the path cut at the branch edges it crosses;
        spring pieces by their trapezoid (exact: linear), damping by its exact impulse."""
        if y1 == y0:
            return spring(y1)
        edges = [e for e in ((0.0, row["delta_1"]) if law != HEALTHY else ())
                 if min(y0, y1) < e < max(y0, y1)]
        pts = [y0, *sorted(edges, reverse=bool(y1 < y0)), y1]
        Fk = impulse = 0.0
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            Fk += (b - a) * 0.5 * (spring(a) + spring(b))
            impulse += (b - a) * c_branch(branch(0.5 * (a + b)))
        return Fk / (y1 - y0) + impulse / dt

    def rub_mean(xn0, xn1, slip, f_t_prev):
        """(F_N_bar, F_T_bar, F_N end, F_T end, state end) along the path tau = 0..1: a free
        piece, then a sticking piece until |F_T| reaches mu F_N, then a sliding one."""
        vbar = (xn1 - xn0) / dt
        e0 = row["eps_N"] * (xn0 - row["gap"])
        de = row["eps_N"] * (xn1 - xn0)
        e_min = max(0.0, -row["c_rub"] * vbar)
        in0, in1 = e0 > e_min, e0 + de > e_min
        if not (in0 or in1):
            return 0.0, 0.0, 0.0, 0.0, 1
        cross = min(max((e_min - e0) / de, 0.0), 1.0) if de != 0 else 0.0
        ta, tb = (0.0 if in0 else cross), (1.0 if in1 else cross)

        def normal(tau):
            return e0 + de * tau + row["c_rub"] * vbar

        mu = row["mu"]
        fn_bar = (tb - ta) * 0.5 * (normal(ta) + normal(tb))
        rate = -row["eps_T"] * slip  # dF_T/dtau while sticking
        grow = mu * de  # d(mu F_N)/dtau
        F = min(max(f_t_prev, -mu * normal(ta)), mu * normal(ta)) if in0 else 0.0
        side = np.sign(F) if F != 0 else np.sign(rate)
        sliding = abs(F) >= mu * normal(ta) and side * rate >= grow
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

    def mean_forces(x0, x1, f_t_prev):
        """f_bar on (y_rub, z_rub, y_p), F_N, F_T and the contact state at the step's end."""
        f = np.zeros(3)
        F_N = F_T = 0.0
        state = 1
        if row["rub"]:
            fn, ft, F_N, F_T, state = rub_mean(n_sign * x0[n_idx], n_sign * x1[n_idx],
                                               x1[t_idx] - x0[t_idx] + surf, f_t_prev)
            f[n_idx] = n_sign * fn
            f[t_idx] = -ft
        f[2] = pedestal_mean(x0[2], x1[2])
        return f, F_N, F_T, state

    # Start at rest, in equilibrium with the load at t = 0 (as the engine's step assumes).
    u, v = np.zeros(n), np.zeros(n)
    a = np.linalg.solve(model.M, np.real(f_u))
    f_t = 0.0
    poincare, rows_hist = [], []
    contact_steps = rec_steps = 0
    decim = steps_per_rev // samples_per_rev if samples_per_rev else 0
    F_prev = np.real(f_u)
    for rev in range(revs):
        for s in range(steps_per_rev):
            th = 2 * np.pi * (s + 1) / steps_per_rev
            F = np.real(f_u * np.exp(1j * th))
            x_old_t = u[dofs[t_idx]]
            un = u.copy()
            if switching == "located":
                rhs = (F_prev + F + model.M @ (a0 * u + 4 / dt * v) + CW @ (a1 * u)
                       - K @ u)
                x0 = u[dofs]
                for _ in range(max_iter):
                    xN = un[dofs]
                    f, F_N, F_T, state = mean_forces(x0, xN, f_t)
                    J = np.zeros((3, 3))
                    for j in range(3):
                        h = 1e-8 * abs(xN[j] - x0[j]) + 1e-15
                        xh = xN.copy()
                        xh[j] += h
                        J[:, j] = 2 * (mean_forces(x0, xh, f_t)[0] - f) / h
                    R = K_eff @ un - rhs + 2 * E @ f
                    z = sla.lu_solve(lu, R)
                    corr = KiE @ np.linalg.solve(np.eye(3) + J @ KiE[dofs], J @ z[dofs])
                    du = z - corr
                    un -= du
                    if np.max(np.abs(du)) <= newton_tol:
                        break
                f, F_N, F_T, state = mean_forces(x0, un[dofs], f_t)
            else:
                rhs = F + model.M @ (a0 * u + 4 / dt * v + a) + CW @ (a1 * u + v)
                for _ in range(max_iter):
                    xN = un[dofs]
                    xdN = a1 * (xN - u[dofs]) - v[dofs]
                    f, J, F_N, F_T, state = forces(xN, xdN, x_old_t, u[dofs[2]], f_t)
                    R = K_eff @ un - rhs + E @ f
                    # (K_eff + E J E^T)^-1 R by Woodbury:
                    # K_eff^-1 R - KiE (I + J E^T KiE)^-1 J E^T K_eff^-1 R
                    z = sla.lu_solve(lu, R)
                    corr = KiE @ np.linalg.solve(np.eye(3) + J @ KiE[dofs], J @ z[dofs])
                    du = z - corr
                    un -= du
                    if (np.max(np.abs(du[dofs])) <= newton_tol
                            and np.max(np.abs(du)) <= newton_tol):
                        break
                xN = un[dofs]
                f, J, F_N, F_T, state = forces(xN, a1 * (xN - u[dofs]) - v[dofs], x_old_t,
                                               u[dofs[2]], f_t)
            f_t = F_T
            F_prev = F
            vn = a1 * (un - u) - v
            a = a0 * (un - u) - 4 / dt * v - a
            u, v = un, vn
            if rev >= record_from:
                rec_steps += 1
                contact_steps += state > 1
                if decim and (s + 1) % decim == 0:
                    rows_hist.append([*(u[out]), F_N, F_T, state])
        if rev >= record_from:
            poincare.append(np.concatenate([u[out], v[out]]))
    hist = None
    if decim:
        hist = pd.DataFrame(rows_hist, columns=["y23", "z23", "y26", "z26", "y_p", "F_N",
                                                "F_T", "state"])
    return ReferenceRun(np.array(poincare), contact_steps / max(rec_steps, 1), hist,
                        steps_per_rev)
