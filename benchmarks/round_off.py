"""How far two correct implementations of the step drift apart in one revolution, and why.

    python benchmarks/round_off.py [--before 1,3,6,10]

The kernel (``ensemble.kernels.newmark``) and the NumPy step (``ensemble.engine.numpy_step``)
take the same step with their sums in different orders. This measures what such an order
alone does to the state after one revolution, so that their disagreement can be read
against it:

- *kernel*: the kernel against the NumPy step;
- *floor*: the NumPy step against itself with its matrix-vector sums taken in reverse column
  order (``numpy_step.product`` replaced), the larger of that and the NumPy step from a start
  nudged by one unit in the last place.

Each runs one revolution of 24 coupled variants (gamma 0.5, 1.5, 2.5, 4; kappa 0 ... 8)
from the same state, reached by ``--before`` revolutions of the kernel from rest, with
``newton_tol`` = 1e-15 m, so that no two runs differ by where Newton stopped (at the default
1e-12 m an iterate accepted one iteration earlier moves a revolution's state by up to
~1e-7 of its size at gamma 0.5). Printed for u and v: the worst and the median row of
|a - b| / max|b| (b the NumPy step's row).

The floor is set by the reduced basis: its mass matrix is ill-conditioned (its static
constraint modes lie nearly in the span of the kept system modes), which the step's
operators carry as entries far above 1. The same span with the modes M-orthonormalised and
the constraint modes M-orthogonalised to them (the retained DOFs still physical) is measured
beside it: its condition numbers and its floor.

Last line: ``RESULT kernel_u=<a> kernel_v=<b> floor_u=<c> floor_v=<d> cond_M=<e>
cond_M_orthogonal=<f> floor_u_orthogonal=<g> floor_v_orthogonal=<h>`` (worst rows over
every ``--before``).
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pandas as pd

ROWS = pd.DataFrame({"case": "coupled", "gamma": np.repeat([0.5, 1.5, 2.5, 4.0], 6),
                     "kappa": np.tile([0.0, 1.0, 2.0, 4.0, 6.0, 8.0], 4)})
NEWTON_TOL = 1e-15  # m


def reversed_product(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A_k x_k summed over the columns from the last to the first."""
    out = np.zeros(A.shape[:2])
    for j in reversed(range(A.shape[2])):
        out = out + A[:, :, j] * x[:, j, None]
    return out


def orthogonalised(reduced, model):
    """The same span as ``reduced``'s basis T = [S, Phi]: Phi M-orthonormal, S - Phi Phi^T M S
    M-orthogonal to it (its retained rows stay the identity: Phi is zero there)."""
    nb = reduced.n_retained
    S, Phi = reduced.T[:, :nb], reduced.T[:, nb:]
    L = np.linalg.cholesky(Phi.T @ model.M @ Phi)
    Phi = np.linalg.solve(L, Phi.T).T
    T = np.hstack([S - Phi @ (Phi.T @ model.M @ S), Phi])

    def red(A, skew=False):
        R = T.T @ A @ T
        return 0.5 * (R - R.T) if skew else 0.5 * (R + R.T)

    return dataclasses.replace(reduced, M=red(model.M), K=red(model.K), C=red(model.C),
                               G=red(model.G, skew=True), T=T,
                               unbalance=T.T @ model.unbalance)


def spread(a, b, name: str) -> np.ndarray:
    """|a - b| / max|b| of each row of field ``name`` (u or v) of batches a, b."""
    n = a.ops.P1.shape[1]
    x, y = getattr(a, name)[:, :n], getattr(b, name)[:, :n]
    return np.abs(x - y).max(axis=1) / np.abs(y).max(axis=1)


def measure(engine, before: int, with_kernel: bool) -> dict:
    from ensemble.engine import numpy_step
    from ensemble.engine.batch import build_batch
    from ensemble.engine.driver import launch
    from ensemble.engine.integration import IntegrationSettings

    table = engine.prepare(ROWS)
    s = IntegrationSettings(transient_revs=4, record_revs=4, newton_tol=NEWTON_TOL)
    bs = [build_batch(table, engine.linear, engine.model.omega_n1,
                      engine.model.spec.rub.direction, engine.decay_rate, s) for _ in range(4)]
    for b in bs:
        launch(b, before)
    n = bs[0].ops.P1.shape[1]
    ulp = np.random.default_rng(0).choice([-1.0, 1.0], size=(len(table), n))
    bs[3].u[:, :n] *= 1.0 + np.finfo(float).eps * ulp
    launch(bs[0], 1)
    numpy_step.revolution(bs[1])
    numpy_step.revolution(bs[3])
    plain = numpy_step.product
    numpy_step.product = reversed_product
    try:
        numpy_step.revolution(bs[2])
    finally:
        numpy_step.product = plain
    out = {}
    for f in ("u", "v"):
        floor = np.maximum(spread(bs[2], bs[1], f), spread(bs[3], bs[1], f))
        out[f"floor_{f}"] = floor
        if with_kernel:
            out[f"kernel_{f}"] = spread(bs[0], bs[1], f)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="1,3,6,10",
                    help="revolutions from rest before the measured one (comma-separated)")
    args = ap.parse_args()
    befores = [int(x) for x in args.before.split(",")]

    import ensemble.engine.rotors as rotors
    from ensemble.engine.driver import Ensemble
    from ensemble.kernels.runtime import ensure_init

    ensure_init("cpu")
    worst: dict = {}
    conds = {}
    plain_reduction = rotors.craig_bampton
    for basis in ("default", "orthogonal"):
        if basis == "orthogonal":
            rotors.craig_bampton = lambda model, *a, **k: orthogonalised(
                plain_reduction(model, *a, **k), model)
        try:
            engine = Ensemble()
        finally:
            rotors.craig_bampton = plain_reduction
        r = engine.reduced
        conds[basis] = (np.linalg.cond(r.M), np.linalg.cond(r.K))
        print(f"{basis} basis: cond(M) {conds[basis][0]:.2e}, cond(K) {conds[basis][1]:.2e}")
        for before in befores:
            m = measure(engine, before, basis == "default")
            line = []
            for key, rel in m.items():
                name = key if basis == "default" else f"{key}_orthogonal"
                worst[name] = max(worst.get(name, 0.0), float(rel.max()))
                line.append(f"{key} worst {rel.max():.1e} median {np.median(rel):.1e}")
            print(f"  after {before:2d} revolutions: " + "; ".join(line))
    print(f"RESULT kernel_u={worst['kernel_u']:.2e} kernel_v={worst['kernel_v']:.2e} "
          f"floor_u={worst['floor_u']:.2e} floor_v={worst['floor_v']:.2e} "
          f"cond_M={conds['default'][0]:.2e} cond_M_orthogonal={conds['orthogonal'][0]:.2e} "
          f"floor_u_orthogonal={worst['floor_u_orthogonal']:.2e} "
          f"floor_v_orthogonal={worst['floor_v_orthogonal']:.2e}")


if __name__ == "__main__":
    main()
