"""Systems with known motion, for tests and examples of the classification.

The logistic map (P2 / P4 / P3 / chaos at r = 3.2 / 3.5 / 3.83 / 4, Lyapunov exponent ln 2
at r = 4) and the Duffing oscillator x'' + 0.05 x' + x^3 = b cos t (Ueda's chaotic attractor
at b = 7.5), integrated with a fixed-step RK4 whose products are written out (x * x * x) so
that the chaotic trajectory is the same on every platform.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np

SPP = 256  # RK4 steps per forcing period: h = 0.0245, h * max sqrt(3 x^2) ~ 0.15
OUT = 8  # keep every 8th step for the time series: 32 samples per forcing period


def logistic(r, n, n_trans=2000, x0=0.1234):
    x = x0
    for _ in range(n_trans):
        x = r * x * (1 - x)
    out = np.empty(n)
    for i in range(n):
        x = r * x * (1 - x)
        out[i] = x
    return out


def duffing_rk4_step(x, v, t, h, b):
    """One RK4 step of x'' + 0.05 x' + x^3 = b cos t (x * x * x: exact IEEE products, so the
    chaotic trajectory is the same on every platform, unlike libm's pow)."""
    c0, c1, c2 = b * math.cos(t), b * math.cos(t + 0.5 * h), b * math.cos(t + h)
    k1x, k1v = v, -0.05 * v - x * x * x + c0
    xa, va = x + 0.5 * h * k1x, v + 0.5 * h * k1v
    k2x, k2v = va, -0.05 * va - xa * xa * xa + c1
    xa, va = x + 0.5 * h * k2x, v + 0.5 * h * k2v
    k3x, k3v = va, -0.05 * va - xa * xa * xa + c1
    xa, va = x + h * k3x, v + h * k3v
    k4x, k4v = va, -0.05 * va - xa * xa * xa + c2
    return (x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x),
            v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


@cache
def duffing(b, n_rec, n_trans=100, twin_d0=0.0):
    """Ueda-type Duffing, fixed-step RK4 from (3, 4) at t = 0.

    Returns (poincare (n_rec, 2) of (x, v) at t = 2 pi k after n_trans periods, time series
    (n_rec * 32, 2), twin separations once per period renormalised to twin_d0 (if > 0)).
    """
    h = 2 * math.pi / SPP
    x, v = 3.0, 4.0
    for i in range(n_trans * SPP):
        x, v = duffing_rk4_step(x, v, i * h, h, b)
    xt, vt = x + twin_d0, v
    sec, ts, sep = [], [], []
    for k in range(n_rec):
        sec.append((x, v))
        for i in range(SPP):
            if i % OUT == 0:
                ts.append((x, v))
            t = (n_trans + k) * 2 * math.pi + i * h
            x, v = duffing_rk4_step(x, v, t, h, b)
            if twin_d0:
                xt, vt = duffing_rk4_step(xt, vt, t, h, b)
        if twin_d0:
            d = math.hypot(xt - x, vt - v)
            sep.append(d)
            xt, vt = x + (xt - x) * twin_d0 / d, v + (vt - v) * twin_d0 / d
    return np.array(sec), np.array(ts), np.array(sep)
