"""The kernel's eliminating Newton solve (``ensemble.kernels.newton.newton_step``, used
above 4 fault DOFs) on a system that needs its pivots, against numpy's solve: a Taichi kernel
needs its source in a file, so the registry test's script calls this."""

import numpy as np
import taichi as ti


def pivoted_error(n: int) -> float:
    """max |x - numpy's x| for a well-conditioned n x n system with a zero diagonal."""
    from ensemble.kernels.layout import DEFAULT
    from ensemble.kernels.newton import newton_step

    assert DEFAULT.N_NL == n

    rng = np.random.default_rng(7)
    A = np.roll(np.eye(n) * 4 + rng.uniform(-1, 1, (n, n)) * 0.5, 2, axis=0)
    A[np.arange(n), np.arange(n)] = 0.0
    rhs = rng.uniform(-1, 1, n)
    got = np.zeros(n)

    @ti.kernel
    def solve(a: ti.types.ndarray(), b: ti.types.ndarray(), x: ti.types.ndarray()):
        for _ in range(1):
            jac = ti.Matrix.zero(ti.f64, n, n)
            r = ti.Vector.zero(ti.f64, n)
            for i in ti.static(range(n)):
                r[i] = b[i]
                for j in ti.static(range(n)):
                    jac[i, j] = a[i, j]
            dx = newton_step(DEFAULT, jac, r)
            for i in ti.static(range(n)):
                x[i] = dx[i]

    solve(A, rhs, got)
    return float(np.max(np.abs(got - np.linalg.solve(A, rhs))))
