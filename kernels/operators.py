"""The step operators of the batch being stepped, held in Taichi fields for the kernel.

``ensemble.kernels.newmark.revolution`` reads P1, P2 and H by columns: P1c[g, j] is column j
of P1 of operator group g, a vector of n (``ensemble.engine.integration.operator_columns``). They
live in Taichi fields, not ndarrays: Taichi addresses an ndarray's element through one
flattened 32-bit index, which LLVM cannot prove contiguous across a vector's components,
so it loads a column with gathers; a field's element is one struct, loaded whole
(``benchmarks/linear_step_layouts.py`` compares the layouts).

The columns are padded with zero rows to ``register_rows(n)``, a whole number of SIMD registers (4
float64 in an AVX2 register): at n = 19 a column was 4 + 4 + 4 + 4 + 2 + 1 lanes, six
registers and their shuffles, with three vectors of 19 (u_n, v_n, u_b) live in more than
the 16 registers; at 20 it is five. (Taichi's optimiser vectorises for the processor LLVM
names the host; one its LLVM does not know is "generic", with 2 float64 a register: 20 rows
are whole registers there too.) The padded rows stay zero (each adds 0 x q_j + 0) and
every real row adds the same terms in the same order, so the results are the same bit for
bit.

One ``OperatorFields`` per reduced size n (and count of fault DOFs) holds the operators of
one batch at a time; a launch for another batch first copies that batch's in (``hold``: its
G groups only, however large the fields). The fields hold 1024 groups (6.4 MB at n = 19) and
grow by factors of 4, never shrinking: each new size compiles the kernel once more (its
fields are its template arguments; Taichi's offline cache keeps the compiled kernel for the
next process).
"""

import itertools
import threading

import numpy as np
import taichi as ti

MIN_GROUPS = 1024  # the fields' first capacity, in operator groups
PER_REGISTER = 4  # float64 per SIMD register (AVX2)

_BY_SIZE: "dict[tuple[int, int], OperatorFields]" = {}
# Held from ``hold`` to the end of the launch that reads the fields: a worker process whose
# threads step two batches at once (a Dask worker with several threads) would otherwise
# copy one batch's operators in while the other's launch reads them.
LAUNCH_LOCK = threading.Lock()
_SERIAL = itertools.count(1)


def new_owner() -> int:
    """A number naming one batch's operators (``OperatorFields.hold`` copies a batch's
    operators in only when the number differs from the one held)."""
    return next(_SERIAL)


def register_rows(n: int) -> int:
    """The length of the kernel's vectors for a reduced model of n DOFs: n rounded up to
    whole SIMD registers."""
    return PER_REGISTER * -(-n // PER_REGISTER)


def padded_to_registers(a: np.ndarray) -> np.ndarray:
    """a (..., n) with zero columns up to register_rows(n), contiguous."""
    n = a.shape[-1]
    return np.ascontiguousarray(np.pad(a, [(0, 0)] * (a.ndim - 1) + [(0, register_rows(n) - n)]))


class OperatorFields:
    """Fields P1c, P2c (capacity, n) and Hc (capacity, n_nl) of vectors of register_rows(n)
    (float64, zero past row n), n_nl the fault DOFs of the layout."""

    def __init__(self, n: int, n_nl: int):
        self.n, self.n_nl = n, n_nl
        self.capacity = 0
        self.owner = None
        self.tree = None
        self.fields: tuple = ()

    def _grow(self, groups: int) -> None:
        if self.tree is not None:
            self.tree.destroy()
        cap = MIN_GROUPS
        while cap < groups:
            cap *= 4
        fb = ti.FieldsBuilder()
        P1c, P2c, Hc = (ti.Vector.field(register_rows(self.n), ti.f64) for _ in range(3))
        fb.dense(ti.ij, (cap, self.n)).place(P1c)
        fb.dense(ti.ij, (cap, self.n)).place(P2c)
        fb.dense(ti.ij, (cap, self.n_nl)).place(Hc)
        self.tree = fb.finalize()
        self.capacity, self.fields, self.owner = cap, (P1c, P2c, Hc), None

    def hold(self, owner: int, columns) -> tuple:
        """The fields, holding the operators of ``owner``; ``columns()`` gives them, (P1c,
        P2c, Hc) as NumPy arrays (G, n, n), (G, n, n), (G, n_nl, n), when they must be copied."""
        if owner != self.owner:
            cols = columns()
            G = cols[0].shape[0]
            if G > self.capacity:
                self._grow(G)
            for field, a in zip(self.fields, cols, strict=True):
                _copy_rows(field, np.ascontiguousarray(a, dtype=np.float64), G)
            self.owner = owner
        return self.fields


def operator_fields(n: int, n_nl: int) -> OperatorFields:
    """The process's operator fields for reduced size n and n_nl fault DOFs."""
    if (n, n_nl) not in _BY_SIZE:
        _BY_SIZE[n, n_nl] = OperatorFields(n, n_nl)
    return _BY_SIZE[n, n_nl]


@ti.kernel
def _copy_rows(dst: ti.template(), src: ti.types.ndarray(), G: ti.i32):
    """dst[g, j] = src[g, j, :], zero past src's n, for the first G rows (src: (G,
    columns, n) float64)."""
    for g, j in ti.ndrange(G, src.shape[1]):
        for i in ti.static(range(dst.n)):
            dst[g, j][i] = src[g, j, i] if i < src.shape[2] else 0.0
