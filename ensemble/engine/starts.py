"""Start states: where a variant's integration begins (multi-start cells, continuation).

A state is what the step carries from one revolution to the next (``ensemble.kernels.newmark``): the
reduced coordinates u (m; the five output DOFs are physical, ``ensemble.kernels.layout.Q_OUT``),
their velocities v (m/s), the fault forces f (N) of the last step and the contact history (friction
force, contact state, lifted flag). Every run ends at a whole revolution, where the rotor
angle is 0 again, so a final state is a valid start of any later run.

Random starts (a variant-table column ``start`` > 0) are drawn in a box scaled by the
linear unbalance response of the healthy reduced rotor at the variant's speed:

    (K - Omega^2 M + i Omega (C + Omega G)) U = Omega^2 f_u s_u        (s_u: unbalance_scale)
    u_j = b |U_j| xi_j,   v_j = b Omega |U_j| eta_j,   xi, eta ~ uniform(-1, 1)

with b = ``start_box`` (default 1), from a generator seeded with (``start_seed``, ``cell``,
``start``): the same cell and start number always get the same state, whatever the number of
starts, and ``start = 0`` is the zero state (the rotor at rest). The fault forces of a
random start are those of its first step (f = 0 carried in, the contact free).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

DEFAULT_BOX = 1.0


@dataclass
class States:
    """States of V rows: u, v (V, n); fnl (V, FNL.n: ``ensemble.kernels.layout``); hist (V,
    N_HIST)."""

    u: np.ndarray
    v: np.ndarray
    fnl: np.ndarray
    hist: np.ndarray

    def __len__(self) -> int:
        return len(self.u)

    def take(self, rows: np.ndarray) -> States:
        """The states of ``rows``."""
        return States(self.u[rows], self.v[rows], self.fnl[rows], self.hist[rows])

    @classmethod
    def concat(cls, parts: list[States]) -> States:
        return cls(*(np.concatenate([getattr(p, f) for p in parts])
                     for f in ("u", "v", "fnl", "hist")))

    def save(self, path) -> None:
        """To ``path`` (.npz), through a temporary file and a rename (never half a file)."""
        path = Path(path)
        tmp = path.with_name(f".{path.name}.tmp.npz")
        np.savez(tmp, u=self.u, v=self.v, fnl=self.fnl, hist=self.hist)
        tmp.replace(path)

    @classmethod
    def load(cls, path) -> States:
        with np.load(path) as z:
            return cls(z["u"], z["v"], full_forces(z["fnl"]), z["hist"])


def full_forces(fnl: np.ndarray, lay=L.DEFAULT) -> np.ndarray:
    """The carried fault forces with all of FNL's columns (of layout ``lay``): a state of
    the last step's force alone (N_NL columns, as states were written before the solve
    started from the last three) takes it for the two before as well."""
    return np.tile(fnl, (1, lay.FNL.n // lay.N_NL)) if fnl.shape[1] == lay.N_NL else fnl


def linear_amplitudes(lin, omega: np.ndarray, unbalance_scale: np.ndarray) -> np.ndarray:
    """|U| (V, n) of the healthy reduced rotor at each variant's speed, its unbalance scaled
    (``ensemble.model.harmonic.unbalance_response``); m for the physical DOFs."""
    from ..model.harmonic import unbalance_response
    from .linear import healthy_matrices

    U = unbalance_response(healthy_matrices(lin), lin.f_u, omega)
    return np.abs(U) * np.asarray(unbalance_scale, float)[:, None]


def random_states(table: pd.DataFrame, lin, omega: np.ndarray) -> np.ndarray | None:
    """(u, v) offsets (V, 2, n) of the rows with ``start`` > 0 (None if there is no such
    row); rows with start 0 get zeros."""
    if "start" not in table or not (table["start"].to_numpy() > 0).any():
        return None
    start = table["start"].to_numpy(int)
    cell = table["cell"].to_numpy(int) if "cell" in table else table["variant_id"].to_numpy()
    seed = table["start_seed"].to_numpy(int) if "start_seed" in table else np.zeros(len(table))
    box = (table["start_box"].to_numpy(float) if "start_box" in table
           else np.full(len(table), DEFAULT_BOX))
    n = lin.M.shape[0]
    out = np.zeros((len(table), 2, n))
    rows = np.flatnonzero(start > 0)
    amp = linear_amplitudes(lin, omega[rows], table["unbalance_scale"].to_numpy(float)[rows])
    for a, k in zip(amp, rows, strict=True):
        rng = np.random.default_rng([int(seed[k]), int(cell[k]), int(start[k])])
        xi = rng.uniform(-1.0, 1.0, size=(2, n))
        out[k, 0] = box[k] * a * xi[0]
        out[k, 1] = box[k] * omega[k] * a * xi[1]
    return out
