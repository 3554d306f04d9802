"""A batch's state in device ndarrays between launches (``Ensemble(device_arrays=True)``,
the default with CUDA).

u, v, the carried fault forces, the faults' history, the statistics and the history
records are copied to the device at the batch's first launch and back when its run ends
(``DeviceState.fetch``). A launch moves only what the driver sets or reads in between:
ipar and the statistics up (the variants' flags and revolutions; the window statistics it
resets), the statistics back (divergence, the window's ranges), the output DOFs of every
row (a V x 10 sample gathered on the device: the Poincare samples), the history records of
a launch that records, and the twins' separations (their pull-back runs on the device,
``ensemble.kernels.resident``). On the CPU the same path runs on Taichi ndarrays in host memory,
with the same numbers as NumPy arrays (the tests check it bit for bit).
"""

from __future__ import annotations

import numpy as np

from ensemble.kernels import layout as L

IP = L.IPAR


class DeviceState:
    """The device copies of batch b's state (``ensemble.engine.batch.Batch``); par: its
    parameters as the kernel reads them (``b.resident``)."""

    def __init__(self, b, par):
        import taichi as ti

        from ensemble.kernels.runtime import device_array

        self.ipar, self.u, self.v, self.fnl, self.hist, self.stats, self.rec = (
            device_array(a) for a in (b.ipar, b.u, b.v, b.fnl, b.hist, b.stats, b.rec))
        self.par = par
        self.sample = ti.ndarray(ti.f64, (b.u.shape[0], 2 * L.N_OUT))
        self.d = ti.ndarray(ti.f64, (max(b.twins, 1),))

    def before_launch(self, b) -> tuple:
        """ipar and the statistics as the driver set them; returns the kernel's state
        arguments (ipar, u, v, fnl, hist, stats, rec)."""
        self.ipar.from_numpy(b.ipar)
        self.stats.from_numpy(b.stats)
        return self.ipar, self.u, self.v, self.fnl, self.hist, self.stats, self.rec

    def after_launch(self, b) -> None:
        """The statistics, the output DOFs of every row (into b.u and b.v's Q_OUT
        columns; their other columns stay as they were until ``fetch``) and, if the launch
        recorded, the history records, back in b."""
        from ensemble.kernels.resident import gather_outputs

        b.stats[:] = self.stats.to_numpy()
        gather_outputs(self.u, self.v, self.sample, b.lay)
        out, out_q = self.sample.to_numpy(), list(b.lay.Q_OUT)
        b.u[:, out_q] = out[:, :L.N_OUT]
        b.v[:, out_q] = out[:, L.N_OUT:]
        if (b.ipar[:, IP.rec] >= 0).any():
            b.rec[:] = self.rec.to_numpy()

    def renormalise_twins(self, b, live: np.ndarray) -> np.ndarray:
        """The twins pulled back to b.twin_d0 on the device (``ensemble.kernels.resident``); returns
        each variant's separation from its twin before it (m)."""
        from ensemble.kernels.resident import renormalise_twins

        n = int(b.ops.P1.shape[1])
        renormalise_twins(self.par, self.u, self.v, self.fnl, self.hist, self.stats,
                          np.ascontiguousarray(live, dtype=np.int32), self.d, b.twin_d0, n,
                          b.lay)
        return self.d.to_numpy()[:b.twins]

    def fetch(self, b) -> None:
        """The whole state back in b's arrays (at the end of the run)."""
        for name in ("ipar", "u", "v", "fnl", "hist", "stats", "rec"):
            getattr(b, name)[:] = getattr(self, name).to_numpy()
