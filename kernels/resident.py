"""Kernels for a batch whose state stays in device ndarrays between launches
(``ensemble.engine.device``): the output DOFs every row's Poincare sample needs, gathered on
the device, and the twins' pull-back done there."""

import taichi as ti

from .newmark import renormalise_twin

F64 = ti.f64
ND1 = ti.types.ndarray(dtype=F64, ndim=1)
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
IND1 = ti.types.ndarray(dtype=ti.i32, ndim=1)


@ti.kernel
def gather_outputs(u: ND2, v: ND2, out: ND2, lay: ti.template()):
    """out[k] = (u[k, Q_OUT], v[k, Q_OUT]) for every row k (m, m/s); ``lay``: the rotor's
    ``ensemble.kernels.layout.DofLayout``."""
    for k in range(u.shape[0]):
        for c in ti.static(range(lay.N_OUT)):
            out[k, c] = u[k, lay.Q_OUT[c]]
            out[k, lay.N_OUT + c] = v[k, lay.Q_OUT[c]]


@ti.kernel
# Many arguments on purpose: Taichi kernels take their arrays one by one.
def renormalise_twins(par: ND2, u: ND2, v: ND2, fnl: ND2, hist: ND2,  # noqa: PLR0913
                      stats: ND2, live: IND1, d: ND1, d0: F64, n: ti.template(),
                      lay: ti.template()):
    """Twin k + V of each variant k < V (V = d.shape[0]) pulled back to d0 by
    ``ensemble.kernels.newmark.renormalise_twin`` (the driver's operations, the same bits), where
    both were live in the launch (``live``, 1 or 0 per row); d[k]: their separation
    before it (m)."""
    V = d.shape[0]
    for k in range(V):
        d[k] = renormalise_twin(lay, k, k + V, live[k] * live[k + V], d0, par, u, v, fnl, hist,
                                stats, n)
