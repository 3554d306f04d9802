"""Throughput of the linear part of the step alone, in three memory layouts (Taichi, CPU).

    python benchmarks/linear_step_layouts.py [--threads 2] [--variants 1024] [--steps 512]

u_b = P1 u + P2 v for V variants of n = 19 reduced DOFs sharing one operator pair, then
the velocity update (no fault forces, no Newton): what the predictor of
``ensemble.kernels.newmark`` costs at best. Layouts:

- ``rows``: state (V, n), n independent accumulators per variant (the kernel until
  2026-12-18);
- ``transposed``: the same with the operators stored transposed;
- ``columns ndarray``: the operators by columns, an ndarray of vectors of n, the sum one
  vector per column (LLVM gathers each column: Taichi addresses an ndarray's components
  through one flattened 32-bit index it cannot prove contiguous);
- ``columns field``: the same columns in a Taichi field of vectors, loaded whole (today's
  kernel, ``ensemble.kernels.operators``);
- ``lanes L``: state (V / L, n, L), L variants side by side in SIMD lanes (L = 4, 8).

Prints variant-steps per second for each, measured in this run on this machine.
"""

import argparse
import time

import numpy as np
import taichi as ti

F64 = ti.f64
ND2 = ti.types.ndarray(dtype=F64, ndim=2)
ND3 = ti.types.ndarray(dtype=F64, ndim=3)


@ti.kernel
def rows(P1: ND3, P2: ND3, u: ND2, v: ND2, steps: ti.i32, n: ti.template(),
         transposed: ti.template()):
    """State (V, n), n accumulators per variant; operators read as P[i, j], or stored
    transposed and read as P[j, i]."""
    ti.loop_config(block_dim=1)
    for k in range(u.shape[0]):
        for _ in range(steps):
            acc = ti.Vector.zero(F64, n)
            for j in range(n):
                uj = u[k, j]
                vj = v[k, j]
                for i in ti.static(range(n)):
                    if ti.static(transposed):
                        acc[i] += P1[0, j, i] * uj + P2[0, j, i] * vj
                    else:
                        acc[i] += P1[0, i, j] * uj + P2[0, i, j] * vj
            for i in range(n):
                v[k, i] = 1e-3 * (acc[i] - u[k, i]) - v[k, i]
                u[k, i] = acc[i]


def columns_kernel(operators):
    """The kernel for state (V, n) and operators by columns, P1c[0, j] column j of P1 (a
    vector of n), taken as ``operators`` says: an ndarray of vectors or a field."""

    @ti.kernel
    def columns(P1c: operators, P2c: operators, u: ND2, v: ND2, steps: ti.i32,
                n: ti.template()):
        ti.loop_config(block_dim=1)
        for k in range(u.shape[0]):
            for _ in range(steps):
                acc = ti.Vector.zero(F64, n)
                for j in range(n):
                    acc += P1c[0, j] * u[k, j] + P2c[0, j] * v[k, j]
                for i in range(n):
                    v[k, i] = 1e-3 * (acc[i] - u[k, i]) - v[k, i]
                    u[k, i] = acc[i]

    return columns


@ti.kernel
def lanes(P1: ND3, P2: ND3, u: ND3, v: ND3, steps: ti.i32, n: ti.template(),
          ln: ti.template()):
    ti.loop_config(block_dim=1)
    for b in range(u.shape[0]):
        for _ in range(steps):
            acc = ti.Matrix.zero(F64, n, ln)
            for j in range(n):
                uj = ti.Vector.zero(F64, ln)
                vj = ti.Vector.zero(F64, ln)
                for m in ti.static(range(ln)):
                    uj[m] = u[b, j, m]
                    vj[m] = v[b, j, m]
                for i in ti.static(range(n)):
                    p1 = P1[0, i, j]
                    p2 = P2[0, i, j]
                    for m in ti.static(range(ln)):
                        acc[i, m] += p1 * uj[m] + p2 * vj[m]
            for i in range(n):
                for m in ti.static(range(ln)):
                    v[b, i, m] = 1e-3 * (acc[i, m] - u[b, i, m]) - v[b, i, m]
                    u[b, i, m] = acc[i, m]


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--variants", type=int, default=1024)
    p.add_argument("--steps", type=int, default=512)
    a = p.parse_args(argv)
    kw = dict(default_fp=ti.f64, fast_math=False, log_level=ti.WARN,
              make_cpu_multithreading_loop=False, default_cpu_block_dim=1)
    if a.threads:
        kw["cpu_max_num_threads"] = a.threads
    ti.init(arch=ti.cpu, **kw)
    n, V, S = 19, a.variants, a.steps
    rng = np.random.default_rng(0)
    P1 = rng.normal(size=(1, n, n)) * 0.05
    P2 = rng.normal(size=(1, n, n)) * 0.05
    for name, transposed in (("rows", False), ("transposed", True)):
        u, v = np.ones((V, 24)), np.zeros((V, 24))
        rows(P1, P2, u, v, 4, n, transposed)  # compile
        t = time.perf_counter()
        rows(P1, P2, u, v, S, n, transposed)
        print(f"{name:16s} {V * S / (time.perf_counter() - t):10.3e} variant-steps/s")
    cols = [np.ascontiguousarray(P.transpose(0, 2, 1)) for P in (P1, P2)]
    nd = [ti.Vector.ndarray(n, F64, (1, n)) for _ in cols]
    fd = [ti.Vector.field(n, F64, shape=(1, n)) for _ in cols]
    for a, c in zip(nd + fd, cols + cols, strict=True):
        a.from_numpy(c)
    kernels = {"ndarray": columns_kernel(ti.types.ndarray(dtype=ti.types.vector(n, F64),
                                                          ndim=2)),
               "field": columns_kernel(ti.template())}
    for name, (A, B) in (("ndarray", nd), ("field", fd)):
        columns = kernels[name]
        name = f"columns {name}"
        u, v = np.ones((V, 24)), np.zeros((V, 24))
        columns(A, B, u, v, 4, n)  # compile
        t = time.perf_counter()
        columns(A, B, u, v, S, n)
        print(f"{name:16s} {V * S / (time.perf_counter() - t):10.3e} variant-steps/s")
    for ln in (4, 8):
        u, v = np.ones((V // ln, n, ln)), np.zeros((V // ln, n, ln))
        lanes(P1, P2, u, v, 4, n, ln)
        t = time.perf_counter()
        lanes(P1, P2, u, v, S, n, ln)
        print(f"lanes {ln:<10d} {V * S / (time.perf_counter() - t):10.3e} variant-steps/s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
