"""Taichi twin of ``ensemble.faults.pedestal.pedestal_force`` (same laws; see that docstring)."""

import taichi as ti

from .layout import EXACT, HEALTHY


@ti.func
def branch(y: ti.f64, law: ti.i32, delta_1: ti.f64) -> ti.i32:
    """0 pressed (or healthy), 1 lifted within delta_1, 2 past delta_1."""
    b = 0
    if law != HEALTHY and y >= 0.0:
        in_gap = y <= delta_1 if law == EXACT else y < delta_1
        b = 1 if in_gap else 2
    return b


@ti.func
def spring(y: ti.f64, law: ti.i32, k_b: ti.f64, k_b1: ti.f64, k_b2: ti.f64,
           delta_1: ti.f64):
    """[F_k, tangent stiffness] of the base spring at y (``ensemble.faults.pedestal._spring``)."""
    b = branch(y, law, delta_1)
    fk = k_b * y
    kt = k_b
    if b == 1:
        fk = k_b1 * y
        kt = k_b1
    elif b == 2:
        if law == EXACT:
            fk = k_b1 * y + k_b2 * (y - delta_1)
            kt = k_b1 + k_b2
        else:
            fk = k_b1 * delta_1 + k_b * (y - delta_1)
    return ti.Vector([fk, kt], dt=ti.f64)


@ti.func
def damping(b: ti.i32, law: ti.i32, k_b: ti.f64, c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64,
            k_b2: ti.f64, beta_s: ti.f64) -> ti.f64:
    """Damping coefficient of branch b (0 pressed, 1 gap, 2 past delta_1), N s/m."""
    c = c_b + beta_s * k_b
    if b == 1:
        c = c_b1 + beta_s * k_b1
    elif b == 2 and law == EXACT:
        c = c_b + beta_s * (k_b1 + k_b2)
    return c


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def pedestal_force(y: ti.f64, v: ti.f64, y_prev: ti.f64, law: ti.i32, k_b: ti.f64,  # noqa: PLR0913
                   c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64, delta_1: ti.f64,
                   beta_s: ti.f64):
    """Returns [F, dF/dy, dF/dv, lifted] (a healthy, bolted pedestal never lifts); the
    damping branch is that of y_prev, the position at the start of the step."""
    sp = spring(y, law, k_b, k_b1, k_b2, delta_1)
    c_eff = damping(branch(y_prev, law, delta_1), law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    lifted = 1.0 if (y > 0.0 and law != HEALTHY) else 0.0
    return ti.Vector([sp[0] + c_eff * v, sp[1], c_eff, lifted], dt=ti.f64)


@ti.func
# Many arguments on purpose: a ti.func takes its scalars one by one.
def pedestal_step_force(  # noqa: PLR0913
        y0: ti.f64, y1: ti.f64, dt: ti.f64, law: ti.i32, k_b: ti.f64,
        c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64,
        delta_1: ti.f64, beta_s: ti.f64):
    """Twin of ``ensemble.faults.pedestal.pedestal_step_force`` (the located step). Returns
    [F_bar, dF_bar/dy1, lifted at the end, event]."""
    lo = ti.min(y0, y1)
    hi = ti.max(y0, y1)
    p1 = hi
    p2 = hi
    if law != HEALTHY:
        p1 = ti.min(ti.max(0.0, lo), hi)
        p2 = ti.min(ti.max(delta_1, lo), hi)
    f_lo = spring(lo, law, k_b, k_b1, k_b2, delta_1)[0]
    f_p1 = spring(p1, law, k_b, k_b1, k_b2, delta_1)[0]
    f_p2 = spring(p2, law, k_b, k_b1, k_b2, delta_1)[0]
    f_hi = spring(hi, law, k_b, k_b1, k_b2, delta_1)[0]
    end = spring(y1, law, k_b, k_b1, k_b2, delta_1)
    length = hi - lo
    fk = end[0]
    if length > 0.0:
        fk = 0.5 * ((p1 - lo) * (f_lo + f_p1) + (p2 - p1) * (f_p1 + f_p2)
                    + (hi - p2) * (f_p2 + f_hi)) / length
    c0 = damping(0, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    c1 = damping(1, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    c2 = damping(2, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    sgn = 1.0 if y1 > y0 else (-1.0 if y1 < y0 else 0.0)
    dd = sgn * ((p1 - lo) * c0 + (p2 - p1) * c1 + (hi - p2) * c2)
    b0 = branch(y0, law, delta_1)
    b1 = branch(y1, law, delta_1)
    dfk = 0.5 * end[1]
    if b0 != b1 and length > 1e-12 * (ti.abs(y0) + ti.abs(y1) + 1e-12):
        dfk = (end[0] - fk) / (y1 - y0)
    c_end = damping(b1, law, k_b, c_b, k_b1, c_b1, k_b2, beta_s)
    lifted = 1.0 if (y1 > 0.0 and law != HEALTHY) else 0.0
    event = 1.0 if b0 != b1 else 0.0
    return ti.Vector([fk + dd / dt, dfk + c_end / dt, lifted, event], dt=ti.f64)
