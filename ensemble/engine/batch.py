"""Pack a prepared variant table into the flat arrays the kernels step (SI throughout).

:class:`Batch` holds everything per variant: scalar parameters ``par``, switches ``ipar``,
the step operators, the state (q, v, f, history) and the statistics. Twins (perturbed
copies for the Lyapunov exponent) are appended after the variants.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

from ..faults import FAULTS
from .integration import (
    DECAY_E_FOLDS,
    IntegrationSettings,
    StepOperators,
    resolution_frequency_hz,
    step_operators,
    steps_per_revolution,
    transient_revolutions,
)
from .linear import LinearPart
from .starts import full_forces, random_states
from .variants import VariantError
from .verify import start_offsets

MAX_TRANSIENT_REVS = 200_000

CACHE_LINE = 64  # bytes


def padded(rows: int, cols: int) -> np.ndarray:
    """Zeros (rows, cols rounded up to a whole number of cache lines), 64-byte aligned, so
    that no two rows share a cache line (threads step neighbouring rows at once)."""
    per_line = CACHE_LINE // 8
    width = -(-cols // per_line) * per_line
    raw = np.zeros(rows * width + per_line)
    skip = (-raw.ctypes.data % CACHE_LINE) // 8
    return raw[skip: skip + rows * width].reshape(rows, width)


@dataclass
class Batch:
    """Flat arrays of a batch of variants, ready for ``ensemble.kernels.newmark.revolution``; the
    rows of u, v, fnl, hist and stats are padded to whole cache lines (the columns
    past the layout's are unused)."""

    par: np.ndarray
    ipar: np.ndarray
    ops: StepOperators
    u: np.ndarray
    v: np.ndarray
    fnl: np.ndarray
    hist: np.ndarray
    stats: np.ndarray
    rec: np.ndarray
    steps: np.ndarray  # N per variant
    transient: np.ndarray  # transient revolutions per variant
    rec_slots: np.ndarray  # history slot per variant, -1 none
    n_variants: int  # without twins
    twins: int = 0  # rows n_variants ... 2 n_variants - 1 are their twins (else 0)
    twin_d0: float = 0.0  # the twins' separation after each renormalisation
    extra: dict = field(default_factory=dict)
    lay: L.DofLayout = L.DEFAULT  # where its rotor's faults act (its rotor's layout)
    # What the kernel only reads, made on the batch's first launch (``ensemble.engine.
    # driver.launch``): the number of its operators in the operator fields, then par, the
    # load vectors, the rotor angle's table and the kernel's scratch rows: device arrays
    # when the engine keeps them on the device (``Ensemble(device_arrays=...)``, on by
    # default with CUDA), else host arrays.
    resident: tuple = ()
    # With the engine's device arrays, the state's device copies between launches
    # (``ensemble.engine.device.DeviceState``), else None: the kernel steps the arrays above.
    device: object = None


def steps_and_dt(table: pd.DataFrame, lin: LinearPart, omega: np.ndarray,
                 settings: IntegrationSettings, lay: L.DofLayout = L.DEFAULT
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(steps per revolution, dt in s, f_res in Hz) per row: the time-step rule of
    ``ensemble.engine.integration`` at each row's stiffest fault state (the springs each
    fault of ``ensemble.faults.FAULTS`` declares: ``stiffest_springs``)."""
    springs = [s for f in lay.FAULTS for s in f.stiffest_springs(table, lin, lay)]
    dofs = [dof for dof, _ in springs]
    k_top = np.column_stack([k for _, k in springs])
    f_res = np.empty(len(table))
    for ks in set(map(tuple, k_top)):
        f_res[(k_top == ks).all(axis=1)] = resolution_frequency_hz(
            lin.M, lin.K, lin.cutoff_hz, list(zip(dofs, ks, strict=True)))
    steps = steps_per_revolution(omega / (2 * np.pi), f_res, settings)
    if "step_factor" in table:  # verification copies at a finer step (ensemble.engine.verify)
        steps = steps * table["step_factor"].to_numpy(np.int64)
    return steps, 2 * np.pi / (omega * steps), f_res


def planned_transient(table: pd.DataFrame, lin: LinearPart, f_run: np.ndarray,  # noqa: PLR0913
                      decay_rate: float, settings: IntegrationSettings,
                      lay: L.DofLayout = L.DEFAULT) -> np.ndarray:
    """Transient revolutions per row (``transient_revolutions`` of
    ``ensemble.engine.integration``) from the slowest decay of the healthy rotor and of the
    faults' slower states (``slowest_decay`` of each fault: a loosened pedestal's lifted
    state); a row whose decay would need more than MAX_TRANSIENT_REVS is refused with its
    numbers and the fault's advice."""
    sigma = np.full(len(table), decay_rate)
    slowest = [None] * len(table)  # the fault that sets a row's sigma, with its (why, advice)
    for f in lay.FAULTS:
        decay = f.slowest_decay(table, lin, lay)
        if decay is not None:
            s_f, why, advice = decay
            for r in np.flatnonzero(s_f < sigma):
                slowest[r] = (why, advice)
            sigma = np.minimum(sigma, s_f)
    if settings.transient_revs is None:
        bad = ~(sigma > 0) | (DECAY_E_FOLDS / np.where(sigma > 0, sigma, 1.0) * f_run
                              > MAX_TRANSIENT_REVS)
        if bad.any():
            r = int(np.flatnonzero(bad)[0])
            why, advice = slowest[r] or (
                lambda r: f"the rotor's slowest mode decays at {sigma[r]:.3g} 1/s",
                "give the rotor damping")
            raise VariantError(
                f"variants row {r} (variant_id {table['variant_id'].iloc[r]}): {why(r)}, so "
                f"18 e-folds would take more than {MAX_TRANSIENT_REVS} revolutions; "
                f"{advice} or IntegrationSettings.transient_revs")
    return transient_revolutions(f_run, sigma, settings)


@dataclass
class _Rows:
    """One rotor's rows of a batch, before the twins and the padding."""

    par: np.ndarray
    ipar: np.ndarray
    ops: StepOperators
    u: np.ndarray
    vel: np.ndarray
    fnl: np.ndarray
    hist: np.ndarray | None
    steps: np.ndarray
    transient: np.ndarray
    f_res: np.ndarray
    dt: np.ndarray


def _rows(table: pd.DataFrame, lin: LinearPart, omega_n1: float, direction: str,  # noqa: PLR0913
          decay_rate: float, settings: IntegrationSettings, initial=None,
          lay: L.DofLayout = L.DEFAULT, spec=None) -> _Rows:
    """The rows of ``table``, all on the rotor of ``lin`` (its faults where ``lay`` says;
    ``spec``: its rotor file's)."""
    V = len(table)
    omega = table["gamma"].to_numpy(float) * omega_n1
    steps, dt, f_res = steps_and_dt(table, lin, omega, settings, lay)
    transient = planned_transient(table, lin, omega / (2 * np.pi), decay_rate, settings, lay)
    par, ipar = _parameters(table, lin, omega, dt, steps, direction, settings, spec)
    ops = step_operators(lin.M, lin.K, lin.C, lin.G, lin.f_u, lin.F_g, omega, dt,
                         table["unbalance_scale"].to_numpy(float), lay.N_NL)
    n = lin.M.shape[0]
    u = np.tile(lin.q_static, (V, 1)) + start_offsets(table, n, lay)
    vel = np.zeros((V, n))
    fnl = np.zeros((V, lay.N_NL))
    fnl[:, lay.Q_PED] = lin.k_base * lin.q_static[lay.Q_PED]  # pressed by gravity (or zero)
    fnl = full_forces(fnl, lay)  # (and the same force the two steps before)
    h0 = None
    if initial is not None:
        u += initial.u[:, :n] - lin.q_static
        vel, fnl, h0 = (initial.v[:, :n].copy(), full_forces(initial.fnl, lay),
                        initial.hist)
    rand = random_states(table, lin, omega)
    if rand is not None:
        u += rand[:, 0]
        vel += rand[:, 1]
    return _Rows(par, ipar, ops, u, vel, fnl, h0, steps, transient, f_res, dt)


def _pad_columns(a: np.ndarray, n: int) -> np.ndarray:
    """a (..., m) with zero columns up to n."""
    return np.pad(a, [(0, 0)] * (a.ndim - 1) + [(0, n - a.shape[-1])])


def _merge(parts: list[_Rows], where: list[np.ndarray], V: int) -> _Rows:
    """The rows of several rotors, each put back at its positions ``where`` in the table.
    The reduced models may differ in size: the smaller are padded with inert coordinates
    (zero rows and columns in every operator, zero state), which stay zero, and each real
    row of a product adds the same terms in the same order, so a variant steps the same
    bits as in a batch of its own rotor (``tests/test_rotor_columns.py``)."""
    if len(parts) == 1:
        return parts[0]
    n = max(p.u.shape[1] for p in parts)

    def rows(name, width=None):
        first = getattr(parts[0], name)
        shape = (V,) + ((width,) if width is not None else first.shape[1:])
        out = np.zeros(shape, dtype=first.dtype)
        for p, w in zip(parts, where, strict=True):
            a = getattr(p, name)
            out[w] = _pad_columns(a, width) if width is not None else a
        return out

    groups = np.cumsum([0] + [p.ops.P1.shape[0] for p in parts[:-1]])
    index = np.zeros(V, dtype=np.int32)
    loads = {k: np.zeros((V, n)) for k in ("wc", "ws", "wg")}
    for p, w, g0 in zip(parts, where, groups, strict=True):
        index[w] = p.ops.index + g0
        for k in loads:
            loads[k][w] = _pad_columns(getattr(p.ops, k), n)

    def square(a):
        return np.pad(a, [(0, 0), (0, n - a.shape[1]), (0, n - a.shape[2])])

    ops = StepOperators(np.concatenate([square(p.ops.P1) for p in parts]),
                        np.concatenate([square(p.ops.P2) for p in parts]),
                        np.concatenate([np.pad(p.ops.H, [(0, 0), (0, n - p.ops.H.shape[1]),
                                                         (0, 0)]) for p in parts]),
                        loads["wc"], loads["ws"], loads["wg"], index)
    hist = None if parts[0].hist is None else rows("hist")
    return _Rows(rows("par"), rows("ipar"), ops, rows("u", n), rows("vel", n), rows("fnl"),
                 hist, rows("steps"), rows("transient"), rows("f_res"), rows("dt"))


def build_batch(table: pd.DataFrame, lin: LinearPart, omega_n1: float, direction: str,  # noqa: PLR0913
                decay_rate: float, settings: IntegrationSettings, initial=None,
                rotors=None, lay: L.DofLayout = L.DEFAULT, spec=None) -> Batch:
    """The batch of ``table``; ``initial`` (``ensemble.engine.starts.States``, one per row):
    the rows start there instead of at rest (continuation), random starts (a ``start``
    column) are added on top of either (``ensemble.engine.starts``). ``rotors``: (parts,
    index), the ``ensemble.engine.rotors.RotorPart`` of every row (``RotorFamily.groups``),
    when the rows are on rotors of their own; else all are on ``lin``. ``lay``: where the
    rotor's faults act (``ensemble.kernels.layout.DofLayout``; every part's, with
    ``rotors``); ``spec``: the rotor file's (each part's own, with ``rotors``)."""
    V = len(table)
    if rotors is None:
        rows = _rows(table, lin, omega_n1, direction, decay_rate, settings, initial, lay,
                     spec)
    else:
        parts, index = rotors
        where = [np.flatnonzero(index == g) for g in range(len(parts))]
        rows = _merge([_rows(table.iloc[w], p.linear, omega_n1, direction, p.decay_rate,
                             settings, None if initial is None else initial.take(w), lay,
                             p.model.spec)
                       for p, w in zip(parts, where, strict=True)], where, V)
    par, ipar, ops, steps, transient = rows.par, rows.ipar, rows.ops, rows.steps, rows.transient
    u, vel, fnl, h0 = rows.u, rows.vel, rows.fnl, rows.hist
    ipar[:, L.IPAR.op] = ops.index
    record = table["record"].to_numpy(bool)
    rec_slots = np.where(record, np.cumsum(record) - 1, -1)
    n = u.shape[1]
    if settings.twin:
        par, ipar, steps, transient = (np.concatenate([a, a]) for a in (par, ipar, steps,
                                                                         transient))
        ipar[V:, L.IPAR.rec] = -1
        ops = StepOperators(ops.P1, ops.P2, ops.H,  # the twins share their variants' rows
                            *(np.concatenate([a, a]) for a in (ops.wc, ops.ws, ops.wg,
                                                               ops.index)))
        u = np.concatenate([u, u])
        u[V:, lay.Q_RUB_Y] += settings.twin_perturbation
        vel = np.concatenate([vel, vel])
        fnl = np.concatenate([fnl, fnl])
        h0 = None if h0 is None else np.concatenate([h0, h0])
    Vt = len(u)
    S = L.STATS
    stats = padded(Vt, S.n)
    stats[:, S.min : S.min + lay.N_OUT] = np.inf
    stats[:, S.max : S.max + lay.N_OUT] = -np.inf
    hist = padded(Vt, L.HIST.n)
    if h0 is not None:
        hist[:, :L.HIST.n] = h0
    else:
        for f in lay.FAULTS:
            f.start_history(hist, u, lay)
    u_pad, v_pad, fnl_pad = padded(Vt, n), padded(Vt, n), padded(Vt, lay.FNL.n)
    u_pad[:, :n], v_pad[:, :n], fnl_pad[:, :lay.FNL.n] = u, vel, fnl
    n_rec = max(int(record.sum()), 1)
    return Batch(par=np.ascontiguousarray(par), ipar=np.ascontiguousarray(ipar), ops=ops,
                 u=u_pad, v=v_pad, fnl=fnl_pad, hist=hist,
                 stats=stats,
                 rec=np.zeros((n_rec, settings.samples_per_rev, L.REC.n)), steps=steps,
                 transient=transient, rec_slots=rec_slots, n_variants=V,
                 twins=V if settings.twin else 0, twin_d0=settings.twin_perturbation,
                 extra={"f_res_hz": rows.f_res, "dt": rows.dt, "u0": u[:V].copy(),
                        "v0": vel[:V].copy()}, lay=lay)


@dataclass(frozen=True)
class PackContext:
    """What a fault's ``pack`` may need besides the variant table: the linear part, each
    row's speed Omega (rad/s) and step dt (s), the rub's direction, the settings, and the
    rotor file's ``RotorSpec`` (a fault's own table: ``spec.sections``)."""

    lin: LinearPart
    omega: np.ndarray
    dt: np.ndarray
    direction: str
    settings: IntegrationSettings
    spec: object = None


def _parameters(table, lin, omega, dt, steps, direction, settings, spec=None):  # noqa: PLR0913
    """The per-row scalars ``par`` and switches ``ipar`` (``ensemble.kernels.layout``): the
    engine's, then each fault's own (``pack`` of ``ensemble.faults.FAULTS``)."""
    V = len(table)
    P, IP = L.PAR, L.IPAR
    par = np.zeros((V, P.n))
    par[:, P.omega] = omega
    par[:, P.dt] = dt
    par[:, P.newton_tol] = settings.newton_tol
    par[:, P.div_limit] = settings.divergence_limit
    ipar = np.zeros((V, IP.n), dtype=np.int32)
    ipar[:, IP.steps] = steps
    ipar[:, IP.decim] = steps // settings.samples_per_rev
    ipar[:, IP.active] = 1
    ipar[:, IP.max_it] = settings.newton_max_iter
    ipar[:, IP.switch] = (L.SWITCH_LOCATED if settings.switching == "located"
                          else L.SWITCH_ENDPOINT)
    ipar[:, IP.rec] = -1
    ctx = PackContext(lin, omega, dt, direction, settings, spec)
    for f in FAULTS:
        f.pack(table, ctx, par, ipar, L)
    return par, ipar
