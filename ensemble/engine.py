"""The ensemble engine: ``Ensemble(rotor).run(variants) -> Results``.

Builds the reduced rotor once, packs the variants (``ensemble.batch``), then advances all of
them one revolution per kernel launch (``kernels.newmark.revolution``, or the NumPy twin of
the same step) and keeps, per variant, the Poincare sample at the end of every recorded
revolution, its statistics and, for variants with ``record``, the time history. A variant
that diverges is stopped and flagged; the others go on untouched.

Memory: Poincare samples take V x record_revs x 10 doubles; a recorded history takes
record_revs x samples_per_rev x 8 doubles per recorded variant (128 x 128 x 8 x 8 B = 1 MB
with the defaults); nothing else grows with the run length.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from kernels import layout as L

from .batch import build_batch, linear_part
from .craig_bampton import craig_bampton, default_retained
from .model import RotorModel
from .newmark import IntegrationSettings, slowest_decay_rate
from .results import POINCARE_CHANNELS, Results
from .rotor_file import RotorSpec, load_rotor
from .variants import prepare

OUT_Q = list(L.Q_OUT)  # y23 z23 y26 z26 y_p


def _threadpool_limit():
    """BLAS on one thread while kernels run: the 2 cores belong to Taichi's threads."""
    try:
        from threadpoolctl import threadpool_limits

        return threadpool_limits(limits=1)
    except ImportError:  # pragma: no cover - threadpoolctl is a dependency
        import contextlib

        return contextlib.nullcontext()


class Ensemble:
    """Integrate many faulted variants of one rotor at once.

    Parameters
    ----------
    rotor : RotorModel, RotorSpec, path or None (built-in default rotor)
    settings : IntegrationSettings
    arch : 'cpu', 'cuda' or 'auto' (Taichi); ignored by the NumPy backend
    threads : CPU threads of Taichi (default: all cores)
    backend : 'taichi' or 'numpy' (the vectorised NumPy implementation of the same step)
    """

    def __init__(self, rotor=None, settings: IntegrationSettings | None = None,
                 arch: str = "cpu", threads: int | None = None, backend: str = "taichi"):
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
        self.reduced = craig_bampton(self.model, retained=default_retained(self.model))
        if self.reduced.n_retained != 5:
            raise ValueError("the engine needs the rub node and a bearing on the pedestal")
        self.linear = linear_part(self.model, self.reduced, self.settings.gravity)
        healthy = self.reduced.matrices()
        self.decay_rate = slowest_decay_rate(healthy.M, healthy.K, healthy.C)
        if backend not in ("taichi", "numpy"):
            raise ValueError(f"backend {backend!r}; allowed 'taichi' or 'numpy'")
        if backend == "numpy" and self.settings.augmented:
            raise ValueError("the NumPy backend steps the pure penalty law only "
                             "(IntegrationSettings.augmented must be 0)")
        self.backend = backend
        self.arch = arch
        self.threads = threads
        self._step = None

    def _stepper(self) -> Callable:
        if self._step is None:
            if self.backend == "taichi":
                from kernels.runtime import ensure_init

                self.arch = ensure_init(self.arch, self.threads)
                from kernels.newmark import revolution

                def step(b):
                    revolution(b.par, b.ipar, b.ops.P1, b.ops.P2, b.ops.H, b.ops.wc, b.ops.ws,
                               b.ops.wg, b.u, b.v, b.ustar, b.fnl, b.hist, b.stats, b.rec)
            else:
                from .engine_numpy import revolution as step
            self._step = step
        return self._step

    def prepare(self, variants: pd.DataFrame) -> pd.DataFrame:
        """The validated, filled-in variant table (raises VariantError before any kernel)."""
        s = self.settings
        return prepare(variants, self.model, s.pedestal_law, s.slip)

    def run(self, variants: pd.DataFrame, progress: Callable[[int, int], None] | None = None
            ) -> Results:
        """Integrate every variant; ``progress(revs_done, revs_total)`` after each launch."""
        table = self.prepare(variants)
        s = self.settings
        batch = build_batch(table, self.linear, self.model.omega_n1,
                            self.model.spec.rub.direction, self.decay_rate, s)
        step = self._stepper()
        V = batch.n_variants
        total = batch.transient + s.record_revs
        poincare = np.full((V, s.record_revs, len(POINCARE_CHANNELS)), np.nan)
        n_rec = int((batch.rec_slots >= 0).sum())
        histories = np.full((n_rec, s.record_revs, s.samples_per_rev, L.N_REC), np.nan)
        twin_log = np.full((V, s.record_revs), np.nan) if s.twin else None
        d0 = s.twin_perturbation
        R = int(total.max())
        with _threadpool_limit():
            for r in range(R):
                live = (r < total) & (batch.stats[:, L.S_DIVERGED] == 0)
                if s.twin:
                    live[V:] &= live[:V]  # a twin stops with its variant
                batch.ipar[:, L.I_ACTIVE] = live
                window = r - batch.transient
                batch.ipar[:, L.I_ACC] = window >= 0
                slots = np.where(window[:V] >= 0, batch.rec_slots, -1)
                batch.ipar[:V, L.I_REC] = slots
                step(batch)
                done = (window[:V] >= 0) & (window[:V] < s.record_revs)
                idx = np.flatnonzero(done)
                w = window[idx]
                poincare[idx, w, :5] = batch.u[idx][:, OUT_Q]
                poincare[idx, w, 5:] = batch.v[idx][:, OUT_Q]
                # A variant that diverged writes no more history: keep its NaN prefill.
                rec_now = (slots[idx] >= 0) & (batch.stats[idx, L.S_DIVERGED] == 0)
                histories[slots[idx][rec_now], w[rec_now]] = batch.rec[slots[idx][rec_now]]
                if s.twin:
                    self._renormalise_twins(batch, V, d0, idx, w, twin_log, live)
                if progress is not None:
                    progress(r + 1, R)
        return Results.from_batch(table, batch, poincare, histories, twin_log, self)

    @staticmethod
    def _renormalise_twins(batch, V, d0, idx, w, twin_log, live):
        """Separation of each twin (retained DOFs, velocities / Omega) rescaled to d0."""
        omega = batch.par[:V, L.P_OMEGA][:, None]
        du = batch.u[V:] - batch.u[:V]
        dv = batch.v[V:] - batch.v[:V]
        d = np.sqrt(np.sum(du[:, OUT_Q] ** 2, axis=1) + np.sum((dv[:, OUT_Q] / omega) ** 2,
                                                                axis=1))
        calm = batch.stats[:, L.S_DIVERGED] == 0  # after this revolution's launch
        ok = live[:V] & live[V:] & calm[:V] & calm[V:] & (d > 0) & np.isfinite(d)
        twin_log[idx, w] = np.where(ok[idx], np.log(np.where(d[idx] > 0, d[idx], 1.0) / d0),
                                    np.nan)
        fac = np.where(ok, d0 / np.where(ok, d, 1.0), 1.0)[:, None]
        # The whole twin state is pulled back along its separation, its carried fault force
        # and friction force too, so that it stays consistent with its displacements.
        batch.u[V:] = batch.u[:V] + du * fac
        batch.v[V:] = batch.v[:V] + dv * fac
        batch.fnl[V:] = batch.fnl[:V] + (batch.fnl[V:] - batch.fnl[:V]) * fac
        ft = batch.hist[:, L.H_F_T]
        ft[V:] = ft[:V] + (ft[V:] - ft[:V]) * fac[:, 0]

