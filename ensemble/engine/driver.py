"""The ensemble engine: ``Ensemble(rotor).run(variants) -> Results``.

Builds the reduced rotor once, packs the variants (``ensemble.engine.batch``), then advances
them by kernel launches (``ensemble.kernels.newmark.revolution``, or the same step in NumPy,
``ensemble.engine.numpy_step``): one revolution a launch for a variant in its window, up to
``RUN_AHEAD_REVS`` in its transient (``Ensemble._revolutions_ahead``), and keeps, per
variant, the Poincare sample at the end of every recorded revolution, its statistics and,
for variants with ``record``, the time history. A variant
whose window is not steady goes on with a longer window (``ensemble.engine.settle``) while the
others stop; with ``verify`` its verification copies run in the same batch
(``ensemble.engine.verify``). A variant that diverges is stopped and flagged; the others go on
untouched.

Memory: Poincare samples take V x record_revs x 10 doubles (plus the longer windows of the
variants that needed them); a recorded history takes record_revs x samples_per_rev x 8
doubles per recorded variant (128 x 128 x 8 x 8 B = 1 MB with the defaults); nothing else
grows with the run length.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

from ..model.assembly import RotorModel
from ..model.channels import Channels
from ..model.rotor_file import RotorSpec, load_rotor
from . import lanes as lane_groups
from . import settle, verify
from .batch import build_batch, padded
from .device import DeviceState
from .integration import DECAY_E_FOLDS, IntegrationSettings, operator_columns
from .results import N_POINCARE, Results
from .rotors import RotorFamily, build_part, own_rotors
from .starts import States
from .variants import prepare

IP, S = L.IPAR, L.STATS
# Revolutions a variant in its transient runs in one launch while others sample theirs: a
# launch then lasts at most this many of its revolutions longer than a sampling launch
# (with several threads the others wait for it), and the transient costs a launch's Python
# work only every this many revolutions.
RUN_AHEAD_REVS = 32


LANES = (1, 2)  # variants a kernel thread may step side by side (ensemble.engine.lanes)


def _threadpool_limit():
    """BLAS on one thread while kernels run: the 2 cores belong to Taichi's threads."""
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(limits=1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        import contextlib

        return contextlib.nullcontext()


def launch(b, revs=1, on_device: bool = False, lanes: int = 1) -> None:
    """Advance batch b by ``revs`` revolutions (one number, or one per row) with
    ``ensemble.kernels.newmark.revolution``. What the kernel only reads is made on the batch's
    first launch and kept in ``b.resident``: par and the load vectors (padded to
    ``ensemble.kernels.operators.lanes``; in Taichi ndarrays, on the device with CUDA, when
    ``on_device``; else host arrays), the rotor angle's table (``ensemble.kernels.rotor_angle``)
    and the number under which its operators, by columns, go into the operator fields
    (``ensemble.kernels.operators``); with them the kernel's scratch rows, which it writes and reads
    within a step (``ensemble.kernels.newmark.work_width``). With ``on_device`` the state stays on
    the device too (``b.device``, ``ensemble.engine.device``): after the launch b holds its
    statistics, its rows' output DOFs and the launch's history records, the rest at
    ``fetch``. ``lanes``: variants a thread steps side by side (``ensemble.engine.lanes``;
    the same bits for any number)."""
    from ensemble.kernels.newmark import Scheme, revolution, work_width
    from ensemble.kernels.operators import (
        LAUNCH_LOCK,
        new_owner,
        operator_fields,
        padded_to_registers,
    )
    from ensemble.kernels.rotor_angle import angle_table
    from ensemble.kernels.runtime import device_array

    if not b.resident:
        kept = (b.par, *(padded_to_registers(w) for w in (b.ops.wc, b.ops.ws, b.ops.wg)))
        kept = (tuple(device_array(a, vector=a is not b.par) for a in kept) if on_device
                else kept)
        table = angle_table(b.ipar[:, IP.steps], b.ipar, on_device)
        rows, width = b.u.shape[0], work_width(int(b.ops.P1.shape[1]))
        work = (device_array(padded(rows, width), vector=True) if on_device
                else padded(rows, width))
        b.resident = (new_owner(), *kept, table, work)
        b.device = DeviceState(b, kept[0]) if on_device else None
    n = int(b.ops.P1.shape[1])
    b.ipar[:, IP.revs] = revs
    owner, par, wc, ws, wg, table, work = b.resident
    ipar, u, v, fnl, hist, stats, rec = (
        b.device.before_launch(b) if b.device is not None
        else (b.ipar, b.u, b.v, b.fnl, b.hist, b.stats, b.rec))
    shared = lane_groups.sharing(b.ipar, b.twins, lanes)
    located = bool(b.ipar[0, IP.switch] == L.SWITCH_LOCATED)  # (one switching a batch)
    groups = lane_groups.groups(b.ipar, b.twins, lanes, shared)
    with LAUNCH_LOCK:
        fields = operator_fields(n, b.lay.N_NL)
        P1c, P2c, Hc = fields.hold(owner, lambda: operator_columns(b.ops))
        if len(groups):
            kernel = revolution(n, b.lay, Scheme(lanes, shared, located))
            kernel(par, ipar, groups, P1c, P2c, Hc, wc, ws, wg, table, u, v, fnl, hist, stats,
                   rec, work, b.twins, b.twin_d0)
    if b.device is not None:
        b.device.after_launch(b)


class Ensemble:
    """Integrate many faulted variants of one rotor at once.

    Parameters
    ----------
    rotor : RotorModel, RotorSpec, path or None (built-in default rotor)
    settings : IntegrationSettings
    arch : 'cpu', 'cuda' or 'auto' (Taichi); ignored by the NumPy backend
    threads : CPU threads of Taichi (default: all cores)
    backend : 'taichi' or 'numpy' (the vectorised NumPy implementation of the same step)
    device_arrays : keep what the kernel only reads (par, the load vectors, the rotor
        angle's table; the operators are in Taichi fields) and the state (u, v, fault
        forces, fault history, statistics, history records) in Taichi ndarrays, copied to
        the device once per batch and the state back once at the end, instead of at every
        launch (``ensemble.engine.device``: a launch moves ipar and the statistics, the
        output DOFs and the twins' separations). Default: on with CUDA; on the CPU it
        gives the same bits, which the tests check.
    lanes : variants a kernel thread steps side by side, 1 or 2 (``ensemble.engine.lanes``);
        the same bits either way, which the tests check. Default 1: a second lane adds
        its bookkeeping to every step and shares only the operators' loads, which has not
        paid on the hosts measured (``benchmarks/throughput.py`` prints the ratio on this
        one, docs/benchmarks.md keeps the figures).
    """

    # Many arguments on purpose: the engine's options, all keywords with defaults.
    def __init__(self, rotor=None, settings: IntegrationSettings | None = None,  # noqa: PLR0913
                 arch: str = "cpu", threads: int | None = None, backend: str = "taichi",
                 device_arrays: bool | None = None, lanes: int = 1):
        if isinstance(rotor, RotorModel):
            self.model = rotor
        elif isinstance(rotor, RotorSpec) or rotor is None:
            self.model = RotorModel(rotor)
        else:
            self.model = RotorModel(load_rotor(rotor))
        spec = self.model.spec
        if spec.rub is None or len(spec.pedestals) != 1:
            raise ValueError("the engine needs a rotor with a [rub] table and one pedestal")
        self.settings = settings or IntegrationSettings()
        base = build_part(self.model, self.settings.gravity)
        self.reduced, self.linear, self.decay_rate = base.reduced, base.linear, base.decay_rate
        self.layout = base.layout  # where its faults act (ensemble.kernels.layout.DofLayout)
        # rows with rotor.<key> columns run on rotors of their own (ensemble.engine.rotors)
        self.family = RotorFamily(base)
        if backend not in ("taichi", "numpy"):
            raise ValueError(f"backend {backend!r}; allowed 'taichi' or 'numpy'")
        if backend == "numpy" and self.settings.augmented:
            raise ValueError("the NumPy backend steps the pure penalty law only "
                             "(IntegrationSettings.augmented must be 0)")
        self.backend = backend
        self.arch = arch
        self.threads = threads
        self.device_arrays = device_arrays
        if lanes not in LANES:
            raise ValueError(f"lanes={lanes}; allowed {', '.join(map(str, LANES))}")
        self.lanes = lanes
        self._step = None

    def _stepper(self) -> Callable:
        if self._step is None:
            if self.backend == "taichi":
                from ensemble.kernels.runtime import ensure_init

                self.arch = ensure_init(self.arch, self.threads)
                on_device = (self.arch == "cuda" if self.device_arrays is None
                             else self.device_arrays)

                def step(b, revs: int = 1):
                    launch(b, revs, on_device, self.lanes)
            else:
                from .numpy_step import revolution

                def step(b, revs: int = 1):
                    for _ in range(revs):
                        revolution(b)
            self._step = step
        return self._step

    def prepare(self, variants: pd.DataFrame) -> pd.DataFrame:
        """The validated, filled-in variant table (raises VariantError before any kernel).
        A row on a rotor of its own (``ensemble.engine.rotors``) takes what it leaves
        unset (gap, eps_N, eps_T, c_rub, mu, k_b2) from that rotor, not the engine's."""
        s = self.settings
        table = prepare(variants, self.model, s.pedestal_law, s.slip)
        if not own_rotors(table):
            return table
        parts, index = self.family.groups(table)  # every row's rotor built and checked here
        raw = variants.reset_index(drop=True).assign(variant_id=table["variant_id"])
        out = []
        for g, part in enumerate(parts):
            rows = np.flatnonzero(index == g)
            out.append(table.iloc[rows] if part.model is self.model else
                       prepare(raw.iloc[rows], part.model, s.pedestal_law, s.slip)
                       .set_axis(rows))
        return pd.concat(out).sort_index()

    def run(self, variants: pd.DataFrame, progress: Callable[[int, int], None] | None = None,
            starts: States | None = None, copy: str | None = None) -> Results:
        """Integrate every variant; ``progress(revs_done, revs_planned)`` after each launch.

        ``starts``: a state per variant to start from (``ensemble.engine.starts``; default:
        at rest, or the random start of a ``start`` column); ``Results.final`` holds where
        each variant ended. With ``settings.verify`` each variant's verification copies
        (``ensemble.engine.verify``) run in the same batch and come back in
        ``Results.copies``; with ``copy`` (one of ``verify.RUNS``) only that copy of each
        variant runs, and the Results are its (their labels are compared by
        ``ensemble.study.tables.verification_columns``): a variant's copies are
        independent runs, which may go to different workers."""
        table = self.prepare(variants)
        s = self.settings
        if starts is not None and len(starts) != len(table):
            raise ValueError(f"{len(starts)} start states for {len(table)} variants")
        one_copy = s.verify and copy is not None
        rows = (verify.copy_rows(table, copy, s.verify_perturbation) if one_copy
                else verify.expand(table, s.verify_perturbation) if s.verify else table)
        if starts is not None and s.verify and not one_copy:
            starts = States.concat([starts] * (1 + len(verify.COPIES)))
        rotors = self.family.groups(rows) if own_rotors(rows) else None
        batch = build_batch(rows, self.linear, self.model.omega_n1,
                            self.model.spec.rub.direction, self.decay_rate, s, starts, rotors,
                            self.layout, self.model.spec)
        step = self._stepper()
        V = batch.n_variants
        # sigma / f_run of each variant, from its planned transient of DECAY_E_FOLDS e-folds
        decay = DECAY_E_FOLDS / np.maximum(batch.transient[:V], 1)
        win = settle.Windows(batch.transient[:V], s, N_POINCARE, decay)
        n_rec = int((batch.rec_slots >= 0).sum())
        histories = np.full((n_rec, s.record_revs, s.samples_per_rev, L.REC.n), np.nan)
        omega = batch.par[:V, L.PAR.omega]
        out_q = list(batch.lay.Q_OUT)  # rub y, z; pedestal bearing y, z; y_p (Channels)
        both = (lambda a: np.concatenate([a, a])) if s.twin else (lambda a: a)
        r = np.zeros(V, dtype=np.int64)  # each variant's revolutions so far
        per_variant = self.backend == "taichi"
        with _threadpool_limit():
            while not win.done.all():
                live = both(~win.done) & (batch.stats[:, S.diverged] == 0)
                if s.twin:
                    live[V:] &= live[:V]  # a twin stops with its variant
                batch.ipar[:, IP.active] = live
                w_all = win.position(r)
                batch.ipar[:, IP.acc] = both(w_all) >= 0
                hw_all = win.history_index(w_all)
                slots = np.where(hw_all >= 0, batch.rec_slots, -1)
                batch.ipar[:V, IP.rec] = slots
                revs = self._revolutions_ahead(w_all, live[:V], s.twin and not per_variant,
                                               per_variant)
                step(batch, both(revs) if per_variant else int(revs[0]))
                idx = np.flatnonzero(live[:V] & (w_all >= 0) & (w_all < win.length))
                w, hw = w_all[idx], hw_all[idx]
                state = np.concatenate([batch.u[idx][:, out_q], batch.v[idx][:, out_q]], axis=1)
                logs = (self._renormalise_twins(batch, V, s.twin_perturbation, idx, live)
                        if s.twin else None)
                win.store(idx, w, state, logs)
                # A variant that diverged writes no more history: keep its NaN prefill.
                rec_now = (slots[idx] >= 0) & (batch.stats[idx, S.diverged] == 0)
                histories[slots[idx][rec_now], hw[rec_now]] = batch.rec[slots[idx][rec_now]]
                win.done |= batch.stats[:V, S.diverged] > 0
                ended = idx[(w == win.length[idx] - 1) & ~win.done[idx]]
                st = batch.stats[ended]
                again = win.settle(r[ended], ended, st[:, S.min:S.min + L.N_OUT],
                                   st[:, S.max:S.max + L.N_OUT], omega)
                self._new_window(batch, again, V if s.twin else None)
                r += revs
                if progress is not None:
                    left = ~win.done
                    progress(int(r[left].min() if left.any() else r.max()),
                             int(np.max(np.where(win.done, r, win.end()))))
        if batch.device is not None:
            batch.device.fetch(batch)
        res = Results.from_batch(rows, batch, win, histories, self)
        if starts is not None or "cell" in rows:  # one of several runs of a grid cell
            self._start_columns(res.table, batch)
        n, V = batch.ops.P1.shape[1], len(table)  # (the largest rotor's, with rotor columns)
        final = States(batch.u[:V, :n].copy(), batch.v[:V, :n].copy(),
                       batch.fnl[:V, :batch.lay.FNL.n].copy(), batch.hist[:V, :L.HIST.n].copy())
        res = (verify.strip(res) if one_copy else verify.split(res) if s.verify else res)
        res.final = final
        return res

    @staticmethod
    def _revolutions_ahead(w: np.ndarray, live: np.ndarray, twin_each: bool,
                           per_variant: bool = True) -> np.ndarray:
        """Revolutions of each variant in the next launch. A variant in its transient (window
        position w < 0) samples and counts nothing, so it may run up to its window start:
        at most RUN_AHEAD_REVS, or as many as every live variant has left when all are in
        their transients. A variant in its window runs one. ``per_variant`` False (the NumPy
        step, one count for all): every variant that number, one unless all live are in
        their transients; ``twin_each`` (twins renormalised here after every revolution):
        always one."""
        ahead = -w[live]
        common = (1 if twin_each or not len(ahead) or (ahead <= 0).any()
                  else int(ahead.min()))
        if not per_variant:
            return np.full(len(w), common, dtype=np.int64)
        return np.where(w < 0, np.minimum(-w, max(common, RUN_AHEAD_REVS)), 1).astype(np.int64)

    def _start_columns(self, table: pd.DataFrame, batch) -> None:
        """Where each row started: ``start_<dof>_m`` and ``start_v<dof>_m_s`` of the five
        output DOFs (the rest of the state follows from the seed, ``ensemble.engine.starts``)."""
        ch = Channels.of_spec(self.model.spec)
        for c, dof in zip(batch.lay.Q_OUT, ch.dofs, strict=True):
            table[f"start_{dof}_m"] = batch.extra["u0"][:, c]
            table[f"start_v{dof}_m_s"] = batch.extra["v0"][:, c]

    @staticmethod
    def _new_window(batch, rows, n_main) -> None:
        """Reset the window statistics of ``rows`` (and their twins) for a fresh window."""
        if not len(rows):
            return
        rows = np.concatenate([rows, rows + n_main]) if n_main is not None else rows
        st = batch.stats
        for c in L.WINDOW_STATS:
            st[rows, c] = 0.0
        st[rows, S.min:S.min + L.N_OUT] = np.inf
        st[rows, S.max:S.max + L.N_OUT] = -np.inf

    @staticmethod
    def _renormalise_twins(batch, V, d0, idx, live) -> np.ndarray:
        """Separation of each twin (retained DOFs, velocities / Omega) rescaled to d0;
        returns ln(d / d0) of rows idx (NaN where a variant or its twin stopped). With the
        state on the device (``batch.device``) the same operations run there
        (``ensemble.kernels.newmark.renormalise_twin``)."""
        calm = batch.stats[:, S.diverged] == 0  # after this revolution's launch
        if batch.device is not None:
            d = batch.device.renormalise_twins(batch, live)
        else:
            omega = batch.par[:V, L.PAR.omega][:, None]
            du = batch.u[V:] - batch.u[:V]
            dv = batch.v[V:] - batch.v[:V]
            out_q = list(batch.lay.Q_OUT)
            d = np.sqrt(np.sum(du[:, out_q] ** 2, axis=1)
                        + np.sum((dv[:, out_q] / omega) ** 2, axis=1))
        ok = live[:V] & live[V:] & calm[:V] & calm[V:] & (d > 0) & np.isfinite(d)
        logs = np.where(ok[idx], np.log(np.where(d[idx] > 0, d[idx], 1.0) / d0), np.nan)
        if batch.device is None:
            fac = np.where(ok, d0 / np.where(ok, d, 1.0), 1.0)[:, None]
            # The whole twin state is pulled back along its separation, its carried fault
            # force and the faults' TWIN_SCALED history (the friction force) too, so that it
            # stays consistent with its displacements.
            batch.u[V:] = batch.u[:V] + du * fac
            batch.v[V:] = batch.v[:V] + dv * fac
            batch.fnl[V:] = batch.fnl[:V] + (batch.fnl[V:] - batch.fnl[:V]) * fac
            for c in L.TWIN_SCALED:
                h = batch.hist[:, c]
                h[V:] = h[:V] + (h[V:] - h[:V]) * fac[:, 0]
        return logs
