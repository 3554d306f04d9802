"""Systems with known motion, for tests and examples of the classification.

The logistic map (P2 / P4 / P3 / chaos at r = 3.2 / 3.5 / 3.83 / 4, Lyapunov exponent ln 2
at r = 4), the forced hardening Duffing oscillator with its two coexisting orbits and the
harmonic-balance folds that bound them (``forced_duffing``, ``duffing_folds``), and the
Duffing oscillator x'' + 0.05 x' + x^3 = b cos t (Ueda's chaotic attractor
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


# --- The forced hardening Duffing oscillator: coexisting periodic orbits ---------------------


def forced_duffing(omega, x, v, *, periods: int, record: int, zeta: float = 0.05,  # noqa: PLR0913
                   beta: float = 0.5, force: float = 0.2, spp: int = 24) -> dict:
    """x'' + 2 zeta x' + x + beta x^3 = force cos(omega t) from (x, v) at t = 0, for arrays
    of omega, x, v (one trajectory each, stepped together): fixed-step RK4, ``spp`` steps a
    forcing period, ``periods`` periods of which the last ``record`` are kept.

    Returns ``samples`` (n, record, 2): (x, v) once a period at phase 0 of the forcing;
    ``pp`` (n,): peak-to-peak of x over the recorded periods (at the RK4 steps); ``x``,
    ``v``: the final state. Inside the hysteresis band of harmonic balance (a resonance
    bent to the right) a large-amplitude and a small-amplitude orbit coexist."""
    w = np.atleast_1d(np.asarray(omega, float))
    x = np.broadcast_to(np.asarray(x, float), w.shape).copy()
    v = np.broadcast_to(np.asarray(v, float), w.shape).copy()
    h = 2 * np.pi / w / spp

    def acc(t, x, v):
        return force * np.cos(w * t) - 2 * zeta * v - x - beta * x * x * x

    samples = np.empty((len(w), record, 2))
    lo, hi = np.full(len(w), np.inf), np.full(len(w), -np.inf)
    for k in range(periods):
        if k >= periods - record:
            samples[:, k - periods + record] = np.stack([x, v], axis=1)
        for i in range(spp):
            t = (k * spp + i) * h
            k1x, k1v = v, acc(t, x, v)
            k2x, k2v = v + 0.5 * h * k1v, acc(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, acc(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v)
            x = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v = v + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            if k >= periods - record:
                lo, hi = np.minimum(lo, x), np.maximum(hi, x)
    return {"samples": samples, "pp": hi - lo, "x": x, "v": v}


def duffing_folds(zeta: float = 0.05, beta: float = 0.5, force: float = 0.2) -> dict:
    """One-term harmonic balance of :func:`forced_duffing`, x = A cos(omega t - phi):

        [(1 - omega^2) A + 3/4 beta A^3]^2 + (2 zeta omega A)^2 = force^2.

    Returns the fold frequencies ``jump_up`` (the lower fold: where a run-down jumps up to the
    resonant branch) and ``jump_down`` (the peak: where a run-up falls off it), and
    ``amplitude(omega)``: the amplitudes A of the branches at omega, smallest first."""
    A = np.linspace(1e-3, 20.0, 400_001)
    p = 1 + 0.75 * beta * A**2
    c = p - 2 * zeta**2
    disc = c * c - p * p + (force / A) ** 2
    ok = disc >= 0
    w_plus = np.sqrt(c + np.sqrt(np.where(ok, disc, np.nan)))
    d = np.diff(w_plus)
    lower = np.flatnonzero((d[:-1] < 0) & (d[1:] > 0))
    top = np.flatnonzero(ok)[-1]

    def amplitude(omega: float) -> np.ndarray:
        g = (p - omega**2) ** 2 * A**2 + (2 * zeta * omega * A) ** 2 - force**2
        roots = np.flatnonzero(np.sign(g[:-1]) != np.sign(g[1:]))
        return A[roots]

    return {"jump_up": float(w_plus[lower[0] + 1]), "jump_down": float(w_plus[top]),
            "amplitude": amplitude}


# --- Single-DOF oscillators with a switching law, in closed form ------------------------------


def _damped(y0: float, v0: float, m: float, k: float, c: float, t: float):
    """(y, v) at t of m y'' + c y' + k y = 0 from (y0, v0), underdamped."""
    w = math.sqrt(k / m)
    s = c / (2 * m)
    wd = math.sqrt(w * w - s * s)
    a, b = y0, (v0 + s * y0) / wd
    e = math.exp(-s * t)
    cw, sw = math.cos(wd * t), math.sin(wd * t)
    return e * (a * cw + b * sw), e * ((wd * b - s * a) * cw - (s * b + wd * a) * sw)


def _first_zero(y0: float, v0: float, m: float, k: float, c: float) -> float:
    """First t > 0 at which the damped solution from (y0, v0) crosses y = 0."""
    s = c / (2 * m)
    wd = math.sqrt(k / m - s * s)
    t = math.atan2(-y0, (v0 + s * y0) / wd) / wd
    while t <= 1e-15:
        t += math.pi / wd
    return t


class ImpactOscillator:
    """A mass m on a spring k from x = 0 with speed v0 towards a penalty stop eps_N at gap g
    (undamped, frictionless): free flight to t1 = asin(g w0 / v0) / w0, contact for
    t_c = (pi - 2 phi) / wc with wc^2 = (k + eps_N) / m, x_e = eps_N g / (k + eps_N),
    tan(phi) = (g - x_e) wc / v1, rebound at -v1 (the penalty is conservative), free again."""

    def __init__(self, m=1.0, k=1e4, gap=1e-4, v0=0.05, eps_N=8e7):
        self.m, self.k, self.gap, self.v0, self.eps_N = m, k, gap, v0, eps_N
        self.w0 = math.sqrt(k / m)
        self.wc = math.sqrt((k + eps_N) / m)
        self.t1 = math.asin(gap * self.w0 / v0) / self.w0
        self.v1 = v0 * math.cos(self.w0 * self.t1)
        x_e = eps_N * gap / (k + eps_N)
        phi = math.atan2(gap - x_e, self.v1 / self.wc)
        self.t_contact = (math.pi - 2 * phi) / self.wc
        self.contact_period = 2 * math.pi / self.wc

    def state(self, t: float) -> tuple[float, float]:
        """(x, v) at t >= t1 + t_contact, after the rebound."""
        tt = t - self.t1 - self.t_contact
        if tt < 0:
            raise ValueError("closed form given after the rebound only")
        return (self.gap * math.cos(self.w0 * tt) - self.v1 / self.w0 * math.sin(self.w0 * tt),
                -self.gap * self.w0 * math.sin(self.w0 * tt) - self.v1 * math.cos(self.w0 * tt))


class LandingOscillator:
    """A loosened pedestal of mass m dropped from a lift A at rest (the default rotor's
    pedestal at kappa = 4): lifted it hangs on k_b1 with c_b1 + beta k_b1, pressed it sits on
    k_b with c_b + beta k_b (19 kN s/m, 150 times the lifted damping). Each phase is a damped
    oscillator in closed form; it lands at t_land with speed v_land, and lifts off again half
    a damped period of the base later, at t_lift, with v_lift = v_land exp(-pi s / w_d)."""

    def __init__(self, m=1.256, k_b=2e8, c_b=200.0, kappa=4.0, beta=9.4e-5, lift=1e-4):
        self.m, self.k_b, self.c_b, self.beta, self.lift = m, k_b, c_b, beta, lift
        self.kappa = kappa
        self.k_b1 = 2 * 10**kappa
        self.c_b1 = 2000 / 2 ** (8 - kappa)
        self.c_lifted = self.c_b1 + beta * self.k_b1
        self.c_pressed = c_b + beta * k_b
        self.t_land = _first_zero(lift, 0.0, m, self.k_b1, self.c_lifted)
        self.v_land = _damped(lift, 0.0, m, self.k_b1, self.c_lifted, self.t_land)[1]
        self.t_pressed = _first_zero(0.0, self.v_land, m, k_b, self.c_pressed)
        self.t_lift = self.t_land + self.t_pressed
        self.v_lift = _damped(0.0, self.v_land, m, k_b, self.c_pressed, self.t_pressed)[1]
        self.base_period = 2 * math.pi / math.sqrt(k_b / m)

    def state(self, t: float) -> tuple[float, float]:
        if t < self.t_land:
            return _damped(self.lift, 0.0, self.m, self.k_b1, self.c_lifted, t)
        if t < self.t_lift:
            return _damped(0.0, self.v_land, self.m, self.k_b, self.c_pressed, t - self.t_land)
        return _damped(0.0, self.v_lift, self.m, self.k_b1, self.c_lifted, t - self.t_lift)


def step_oscillator(system, dt: float, t_end: float, switching: str = "located"):
    """Integrate ``system`` (:class:`ImpactOscillator` or :class:`LandingOscillator`) with
    the engine's kernel (one "revolution" spanning [0, t_end], rounded up to whole sampled
    steps) on five decoupled DOFs: the impact mass is the rub DOF, the landing mass the
    pedestal. Returns (t, x, v, stats row) at the end (x, v of the switching DOF)."""
    import pandas as pd

    from ensemble.kernels import layout as L
    from ensemble.kernels.runtime import ensure_init

    from .engine.batch import build_batch
    from .engine.driver import launch
    from .engine.integration import IntegrationSettings
    from .engine.linear import LinearPart
    from .engine.variants import prepare
    from .model.assembly import RotorModel

    ensure_init("cpu")
    n_steps = 128 * int(math.ceil(t_end / dt / 128))
    impact = isinstance(system, ImpactOscillator)
    if impact:
        M = np.diag([system.m, system.m, 1.0, 1.0, 1.0])
        K = np.diag([system.k, system.k, 0.0, 1e6, 1e6])
        lin = LinearPart(M, K, np.zeros((5, 5)), np.zeros((5, 5)), np.zeros(5, complex),
                         np.zeros(5), 2e8, 0.0, 0.0, 1.0, np.zeros(5), 0.0, 0.0)
        dof, row = 0, {"case": "rub", "gap": system.gap, "eps_N": system.eps_N, "mu": 0.0}
    else:
        M = np.diag([1.0, 1.0, system.m, 1.0, 1.0])
        K = np.diag([1e6, 1e6, 0.0, 1e6, 1e6])
        lin = LinearPart(M, K, np.zeros((5, 5)), np.zeros((5, 5)), np.zeros(5, complex),
                         np.zeros(5), system.k_b, system.c_b, system.beta, system.m,
                         np.zeros(5), 0.0, 0.0)
        dof, row = 2, {"case": "looseness", "kappa": system.kappa}
    model = RotorModel()
    omega = 2 * math.pi / (n_steps * dt)  # one "revolution" spans the whole event
    table = prepare(pd.DataFrame([{"gamma": omega / model.omega_n1, **row}]), model)
    s = IntegrationSettings(steps_per_rev=n_steps, transient_revs=0, record_revs=1,
                            switching=switching)
    b = build_batch(table, lin, model.omega_n1, "+y", 1.0, s)
    if impact:
        b.v[0, 0] = system.v0
    else:  # lifted and at rest, in equilibrium with the lifted spring
        b.u[0, 2] = system.lift
        b.hist[0, L.HIST.lifted] = 1.0
        for g in L.FNL_STEPS:  # the last steps' base force
            b.fnl[0, g + 2] = system.k_b1 * system.lift * (1.0 if switching == "endpoint"
                                                           else 2.0)
    b.ipar[:, L.IPAR.acc] = 1
    launch(b)
    return n_steps * dt, float(b.u[0, dof]), float(b.v[0, dof]), b.stats[0].copy()


def fitted_order(dts, errors) -> float:
    """Slope of log(error) against log(dt): the observed convergence order."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


def synthetic_run(out, nx: int, ny: int, facets: int | None = None, revs: int = 8,  # noqa: PLR0913
                  record_every: int = 0, nodes: tuple[int, int] = (7, 12)):
    """Write a run folder whose labels are a known function of the grid position, for the
    tests of what reads run folders (the atlas page) at any size without integrating.

    Axes gamma (nx values in 0.5 ... 6.5) and kappa (ny values in 0 ... 8), and with
    ``facets`` a delta_1 axis (that many values from 0.05 mm, the last one inf). With
    u, w the grid position scaled to [0, 1]: chaotic in a curved band (|w - 0.5 - 0.25
    sin(2 pi u)| < 0.06), P3 on an island of radius 0.05 around (0.7, 0.2), P2 where
    u > 0.55 outside those, else P1; the rotor touches the stop where u + 0.3 w > 0.6;
    every 7th cell's label is not robust. ``revs`` Poincare samples per variant;
    ``record_every``: every n-th variant has a history of 8 revolutions at 64 samples per
    revolution (0: none). ``ny = 1``: a speed sweep (kappa fixed), whose report is a
    bifurcation diagram. Rub node and pedestal bearing node are ``nodes``, which the
    default rotor does not have. Returns the variants table."""
    from pathlib import Path

    import pandas as pd

    from .model.channels import Channels
    from .study.export import write_parquet
    from .study.tables import PEAK_TYPES

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ch = Channels(*nodes)
    gam, kap = np.linspace(0.5, 6.5, nx), np.linspace(0.0, 8.0, ny)
    deltas = (np.r_[np.linspace(0.05e-3, 1e-3, facets - 1), np.inf] if facets
              else np.array([np.inf]))
    g, k, d = (a.ravel() for a in np.meshgrid(gam, kap, deltas, indexing="ij"))
    u, w = (g - 0.5) / 6.0, k / 8.0
    motion = np.where(u > 0.55, "P2", "P1").astype(object)
    motion[np.hypot(u - 0.7, w - 0.2) < 0.05] = "P3"
    motion[np.abs(w - 0.5 - 0.25 * np.sin(2 * np.pi * u)) < 0.06] = "chaotic"
    n = len(g)
    ids = np.arange(n, dtype=np.int64)
    period = pd.Series([int(m[1:]) if m.startswith("P") else None for m in motion],
                       dtype="Int64")
    v = pd.DataFrame({
        "variant_id": ids, "case": "coupled", "gamma": g, "kappa": k, "delta_1": d,
        "gap": 50e-6, "speed_rpm": g * 1680.0, "record": (ids % record_every == 0)
        if record_every else False, "rub_node": ch.rub_node,
        "pedestal_bearing_node": ch.bearing_node, "motion": motion, "period": period,
        "decided_by": np.where(motion == "chaotic", "0-1 test and Lyapunov exponent",
                               "period detection"),
        "label_robust": ids % 7 != 0, "robust_note": np.where(ids % 7 != 0, "all agree",
                                                              "half step: P2"),
        "rub_contact": u + 0.3 * w > 0.6, "diverged": False,
        "motion_period_residual": 1e-6 * (1 + u), "motion_zero_one_K": np.where(
            motion == "chaotic", 0.95, np.nan), "motion_lyapunov_per_rev": np.where(
            motion == "chaotic", 0.12, np.nan), "motion_broadband": np.nan})
    if not facets:
        v = v.drop(columns="delta_1")
    rev = np.tile(np.arange(revs), n)
    vid = np.repeat(ids, revs)
    phase = rev * 2.0 * np.pi / np.repeat(period.fillna(1).to_numpy(float), revs)
    amp = 40e-6 * (1 + np.repeat(u, revs))
    p = pd.DataFrame({"variant_id": vid, "rev": rev})
    for name in ch.poincare:
        trig = np.sin if name.endswith(("z" + str(ch.rub_node), "z" + str(ch.bearing_node))) \
            else np.cos
        p[name] = amp * trig(phase) * (1e2 if name.startswith("v_") else 1.0)
    rec = ids[v["record"].to_numpy(bool)]
    t = np.arange(8 * 64) / 64.0
    hist = [pd.DataFrame({"variant_id": i, "t_s": t / (g[i] * 1680.0 / 60.0),
                          **{c: amp[i * revs] * np.cos(2 * np.pi * t + 0.1 * j)
                             for j, c in enumerate(ch.dofs)},
                          "F_N": np.maximum(0.0, np.cos(2 * np.pi * t)) * 10.0,
                          "F_T": 0.0, "state": np.where(np.cos(2 * np.pi * t) > 0, 2, 1)})
            for i in rec]
    h = pd.concat(hist, ignore_index=True) if hist else pd.DataFrame(
        columns=["variant_id", "t_s", *ch.dofs, "F_N", "F_T", "state"])
    peaks = pd.DataFrame({"variant_id": rec, "dof": ch.rub_y, "freq_hz": g[rec] * 28.0,
                          "amplitude_m": 40e-6, "order": 1.0, "label": "1x", "snr": 1e3}
                         ).astype(PEAK_TYPES)
    axes = {"gamma": gam.tolist(), "kappa": kap.tolist()}
    report = {"regime": {"x": "gamma", "y": "kappa"}, "swept": "gamma",
              "cascade_dofs": [ch.rub_y]}
    if facets:
        axes["delta_1"] = deltas.tolist()
        report["regime"]["facet"] = "delta_1"
    if ny == 1:  # a speed sweep: a bifurcation diagram, no map
        del axes["kappa"], report["regime"]
    meta = {"sweep": "synthetic", "sweep_title": f"Synthetic atlas ({n} cells)",
            "axes": axes, "report": report,
            "rub_node": ch.rub_node, "pedestal_bearing_node": ch.bearing_node, "starts": 1}
    for name, table in (("poincare", p), ("peaks", peaks), ("histories", h), ("variants", v)):
        write_parquet(table, out / f"{name}.parquet", meta)
    return v
