"""cos and sin of the rotor angle th_s = 2 pi s / N, tabulated once per batch.

A step of ``ensemble.kernels.newmark`` takes cos th_s+1 and sin th_s+1 (s = 0 .. N - 1), N the
variant's steps per revolution. Two libm calls a step were a tenth of the step's time; a
batch's variants share few N (the time-step rule makes N a multiple of the history
sampling), so the values are computed once per distinct N, by the same expression in
Taichi (the same bits as computing them in the step), and read from the table.

Table rows: for each distinct N of the batch, N rows (cos, sin) of th_1 ... th_N;
``IPAR.angles`` of a variant is the first row of its N, or -1 where the table would pass
``MAX_ROWS`` (those compute their values in the step with ``angle``, as the table does).
"""

import numpy as np
import taichi as ti

from . import layout as L

TWO_PI = 6.283185307179586
MAX_ROWS = 1 << 20  # 16 MB of table at most


def angle_rows(steps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(distinct N, their first rows, each variant's first row or -1) for the variants'
    steps per revolution ``steps`` (V,)."""
    distinct = np.unique(np.asarray(steps, dtype=np.int64))
    ends = np.cumsum(distinct)
    fits = ends <= MAX_ROWS
    distinct, ends = distinct[fits], ends[fits]
    first = ends - distinct
    row = np.full(len(steps), -1, dtype=np.int32)
    if len(distinct):
        where = np.minimum(np.searchsorted(distinct, steps), len(distinct) - 1)
        hit = distinct[where] == steps
        row[hit] = first[where[hit]]
    return distinct.astype(np.int32), first.astype(np.int32), row


def angle_table(steps: np.ndarray, ipar: np.ndarray, on_device: bool = False) -> object:
    """Fill ``ipar[:, IPAR.angles]`` for the variants' steps and return the table (a Taichi
    ndarray, in the device's memory on CUDA, with ``on_device``; else a NumPy array),
    filled by the kernel ``_fill``."""
    distinct, first, row = angle_rows(steps)
    ipar[:, L.IPAR.angles] = row
    shape = (max(int(distinct.sum()), 1), 2)
    table = ti.ndarray(ti.f64, shape) if on_device else np.zeros(shape)
    if len(distinct):
        _fill(distinct, first, table)
    return table


@ti.func
def angle(s, steps):
    """(cos th_s+1, sin th_s+1), th_s+1 = 2 pi (s + 1) / N with N = steps: the one place
    the rotor angle is computed, for the table and for the steps of a variant outside it."""
    th1 = TWO_PI * (s + 1) / steps
    return ti.cos(th1), ti.sin(th1)


@ti.kernel
def _fill(distinct: ti.types.ndarray(dtype=ti.i32, ndim=1),
          first: ti.types.ndarray(dtype=ti.i32, ndim=1),
          table: ti.types.ndarray(dtype=ti.f64, ndim=2)):
    """table[first[r] + s] = angle(s, N) for s = 0 .. N - 1, N = distinct[r]."""
    for r in range(distinct.shape[0]):
        steps = distinct[r]
        for s in range(steps):
            c, sn = angle(s, steps)
            table[first[r] + s, 0] = c
            table[first[r] + s, 1] = sn
