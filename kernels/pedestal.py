"""Taichi twin of ``ensemble.pedestal.pedestal_force`` (same laws; see that docstring)."""

import taichi as ti

HEALTHY, EXACT, SIMPLIFIED = 0, 1, 2


@ti.func
def pedestal_force(y: ti.f64, v: ti.f64, law: ti.i32, k_b: ti.f64, c_b: ti.f64,
                   k_b1: ti.f64, c_b1: ti.f64, k_b2: ti.f64, delta_1: ti.f64,
                   beta_s: ti.f64):
    """Returns [F, dF/dy, dF/dv, lifted] (a healthy, bolted pedestal never lifts)."""
    fk = k_b * y
    kt = k_b
    c = c_b
    if law != HEALTHY and y >= 0.0:
        in_gap = y <= delta_1 if law == EXACT else y < delta_1
        if in_gap:
            fk = k_b1 * y
            kt = k_b1
            c = c_b1
        elif law == EXACT:
            fk = k_b1 * y + k_b2 * (y - delta_1)
            kt = k_b1 + k_b2
        else:
            fk = k_b1 * delta_1 + k_b * (y - delta_1)
    c_eff = c + beta_s * kt
    lifted = 1.0 if (y > 0.0 and law != HEALTHY) else 0.0
    return ti.Vector([fk + c_eff * v, kt, c_eff, lifted], dt=ti.f64)
