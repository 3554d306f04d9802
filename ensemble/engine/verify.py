"""Per-variant verification: each label checked against a copy of the variant integrated at
half the time step and a copy from a nudged start (``IntegrationSettings.verify``).

The copies are extra rows of the same batch, with the variant's own parameters:

- ``half_step``: twice the steps per revolution;
- ``perturbed``: the start displaced by ``verify_perturbation`` (m, default 1 um, about
  1-2 % of the studies' rub gaps) in y and z at the rub node.

They settle like any variant (``ensemble.engine.settle``) and are labelled like it (with their own
twin when ``twin`` is on). The variant table gets ``motion_half_step``, ``period_half_step``,
``motion_perturbed``, ``period_perturbed``, ``pp_change_half_step`` (largest relative change
of the peak-to-peak amplitudes of y23, z23, y26, z26, y_p) and

    label_robust = the three labels agree, or they differ only as P_n against P_kn and the
                   record cannot tell those apart,

where "cannot tell apart" means that the P_kn record also repeats at period n to within
``SUBHARMONIC_TOL`` (2 %) of the attractor extent: its period-k splitting is so small that it
sits at the resolution of the period test (whose own tolerance is 0.1 %, with 1 % the margin
that a resolved period must clear), as happens right at a period-multiplying bifurcation,
which a change of step or start then moves across the cell. ``robust_note`` says which
labels disagreed and why a cell counts as robust.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

COPIES = {"half_step": 2, "perturbed": 1}  # copy -> step factor
SUBHARMONIC_TOL = 0.02


RUNS = ("main", *COPIES)  # what a verified variant integrates: itself and its copies
COPY_COLUMNS = ["copy", "step_factor", "start_offset"]


def copy_rows(table: pd.DataFrame, name: str, perturbation: float) -> pd.DataFrame:
    """The rows of ``table`` as its copy ``name`` of RUNS (columns ``copy``,
    ``step_factor``, ``start_offset``: m added to y and z at the rub node); a copy records
    no history."""
    if name == "main":
        return table.assign(copy="main", step_factor=1, start_offset=0.0)
    if name not in COPIES:
        raise ValueError(f"verification copy {name!r}; allowed {', '.join(RUNS)}")
    offset = perturbation if name == "perturbed" else 0.0
    return table.assign(copy=name, step_factor=COPIES[name], start_offset=offset,
                        record=False)


def expand(table: pd.DataFrame, perturbation: float) -> pd.DataFrame:
    """The table with its verification copies appended (``copy_rows``)."""
    return pd.concat([copy_rows(table, name, perturbation) for name in RUNS],
                     ignore_index=True)


def strip(res):
    """``res`` of the rows of one copy, without the copy columns."""
    res.table = res.table.drop(columns=COPY_COLUMNS)
    return res


def start_offsets(table: pd.DataFrame, n: int, lay=L.DEFAULT) -> np.ndarray:
    """(V, n) displacement added to the start of each row (zeros without ``start_offset``)
    at the rub node's y and z (their places in layout ``lay``)."""
    out = np.zeros((len(table), n))
    if "start_offset" in table:
        d = table["start_offset"].to_numpy(float)
        out[:, lay.Q_RUB_Y] = d
        out[:, lay.Q_RUB_Z] = d
    return out


def not_robust(variants: pd.DataFrame, col: str = "label_robust") -> pd.Series:
    """True where verification marked a variant's label not robust; False where it was not
    verified (no ``col`` column, or a missing value)."""
    if col not in variants:
        return pd.Series(False, index=variants.index)
    return ~variants[col].fillna(True).astype(bool)


def _periodic(motion) -> bool:
    return isinstance(motion, str) and motion.startswith("P") and motion[1:].isdigit()


def compare(labels: dict[str, tuple[str, int | None, np.ndarray | None]]
            ) -> tuple[bool, str]:
    """(label_robust, note) from {copy: (motion, period, repeat residual per candidate
    period min(r_p, e_p) of ``ensemble.analysis.poincare``)}; 'main' first."""
    motions = {k: v[0] for k, v in labels.items()}
    if len(set(motions.values())) == 1:
        return True, "all agree"
    main = labels["main"]
    notes, robust = [], True
    for name, (motion, period, resid) in labels.items():
        if name == "main" or motion == main[0]:
            continue
        if _periodic(motion) and _periodic(main[0]):
            lo, hi = sorted([(main[1], main[2]), (period, resid)], key=lambda t: t[0])
            if hi[0] % lo[0] == 0 and hi[1] is not None:
                split = float(hi[1][lo[0] - 1])
                if split <= SUBHARMONIC_TOL:
                    notes.append(f"{name} {motion}: P{hi[0]} repeats at P{lo[0]} within "
                                 f"{100 * split:.2g} % of the orbit")
                    continue
        robust = False
        notes.append(f"{name} {motion}")
    return robust, f"main {main[0]}; " + "; ".join(notes)


def split(res):
    """Main rows of ``res`` with the copies' Results in ``copies`` (row for row, in order)."""
    copy = res.table["copy"].to_numpy()
    main = res.subset(copy == "main")
    main.copies = {name: res.subset(copy == name) for name in COPIES}
    for r in (main, *main.copies.values()):
        strip(r)
    for r in main.copies.values():
        r.histories = {}
    return main
