"""Taichi twin of ``ensemble.pedestal.pedestal_force`` (same laws; see that docstring)."""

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
def pedestal_force(y: ti.f64, v: ti.f64, y_prev: ti.f64, law: ti.i32, k_b: ti.f64,
                   c_b: ti.f64, k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64, delta_1: ti.f64,
                   beta_s: ti.f64):
    """Returns [F, dF/dy, dF/dv, lifted] (a healthy, bolted pedestal never lifts); the
    damping branch is that of y_prev, the position at the start of the step."""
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
    b0 = branch(y_prev, law, delta_1)
    c_eff = c_b + beta_s * k_b
    if b0 == 1:
        c_eff = c_b1 + beta_s * k_b1
    elif b0 == 2 and law == EXACT:
        c_eff = c_b + beta_s * (k_b1 + k_b2)
    lifted = 1.0 if (y > 0.0 and law != HEALTHY) else 0.0
    return ti.Vector([fk + c_eff * v, kt, c_eff, lifted], dt=ti.f64)
