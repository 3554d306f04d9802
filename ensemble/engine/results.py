"""What a run returns: a table per variant, Poincare samples, histories, metadata.

``Results.table`` has one row per variant with its parameters (SI, plus speed in r/min)
and what the engine measured over the recorded window:

- ``contact_fraction``: share of steps in contact (state 2 or 3); ``stick_fraction``: share
  of the contact steps that stick; ``impacts_per_rev``: contact onsets per revolution;
  ``max_normal_force_N``; ``max_penetration_m``: deepest reach past the stop;
- ``liftoff_fraction``: share of steps with the pedestal lifted (y_p > 0);
  ``base_contacts_per_rev``: pedestal landings on its base per revolution;
- ``pp_<dof>_m``: peak-to-peak displacement (m) of the five output DOFs, named from the
  rotor's nodes (``ensemble.model.channels``: y23, z23, y26, z26, y_p for the default rotor), whose
  roles ``rub_node`` and ``pedestal_bearing_node`` are columns too;
- ``diverged``, ``newton_failures`` (steps whose Newton iteration did not converge),
  ``newton_iters_mean``; ``steps_per_rev``, ``dt_s``, ``record_revs``;
- ``transient_revs``: revolutions integrated before the recorded window, i.e. what the
  variant needed to settle (``ensemble.engine.settle``): the planned transient
  ``transient_planned_revs`` plus the ``settle_windows - 1`` windows that were not yet
  steady; ``record_revs``: the length of the labelled window (longer than the setting for
  the variants that needed it; their whole window is in ``long_poincare``);
  ``transient_converged``: the record is a probe window that started before the planned
  transient, ``transient_stop`` why the record starts where it does: ``planned`` (the
  planned transient, and the windows that were not yet steady), ``converged`` (its Poincare
  map had converged) or ``steady`` (it and the window before it were steady and nothing
  crept); ``transient_bound`` the bound on its remaining drift, relative to the attractor's
  size (``ensemble.engine.settle``).

With verification (``IntegrationSettings.verify``) ``copies`` holds the Results of each
variant's copies (``ensemble.engine.verify``), row for row.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ensemble.kernels import layout as L

from .. import __version__
from ..faults import FAULTS
from ..model.channels import Channels
from .starts import States

N_POINCARE = 10  # Poincare channels: five displacements and their velocities
S = L.STATS


def _taichi_version() -> str:
    import taichi as ti

    return ".".join(str(v) for v in ti.__version__)


def _reading(gravity: bool, table: pd.DataFrame) -> str:
    """The load reading of a run, for its metadata: gravity or not, or per row."""
    on = ("gravity on: rub gap measured from the static equilibrium, the pedestal starts "
          "pressed on its base")
    off = ("no gravity (the source's reading): the load is the unbalance alone; a loosened "
           "pedestal floats")
    if "gravity" in table and table["gravity"].notna().any():
        return (f"per variant (column gravity; where it is missing: "
                f"{'on' if gravity else 'off'}): on = {on}; off = {off}")
    return on if gravity else off


@dataclass
class Results:
    table: pd.DataFrame
    poincare: np.ndarray  # (V, record_revs, 10): displacements (m), velocities (m/s)
    histories: dict[int, pd.DataFrame]  # variant_id -> time history of recorded variants
    twin_log_separation: np.ndarray | None  # (V, record_revs): ln(d / d0) per revolution
    meta: dict = field(default_factory=dict)
    copies: dict[str, Results] = field(default_factory=dict)  # verification copies
    long_poincare: dict[int, np.ndarray] = field(default_factory=dict)  # row -> whole window
    long_twin: dict[int, np.ndarray] = field(default_factory=dict)  # row -> its twin logs
    final: States | None = None  # where each variant ended

    @classmethod
    def from_batch(cls, table, batch, win, histories, engine) -> Results:
        """Results of a finished batch; ``win``: its ``ensemble.engine.settle.Windows``."""
        V = batch.n_variants
        st = batch.stats[:V]
        s = engine.settings
        ch = Channels.of_spec(engine.model.spec)
        out = table.copy()
        out["rub_node"] = ch.rub_node
        out["pedestal_bearing_node"] = ch.bearing_node
        planned, transient, length = win.planned, win.start, win.length
        out["steps_per_rev"] = batch.steps[:V]
        out["dt_s"] = batch.extra["dt"]
        out["transient_revs"] = transient
        out["transient_planned_revs"] = planned
        out["settle_windows"] = win.windows
        out["transient_converged"] = win.converged
        out["transient_stop"] = win.stop
        out["transient_bound"] = win.bound
        out["record_revs"] = length
        measured = []  # a diverged variant's are blanked
        for f in FAULTS:
            for col, val in f.results(st, batch, table, length, batch.lay).items():
                out[col] = val
                if np.asarray(val).dtype.kind == "f":
                    measured.append(col)
        for c, col in enumerate(ch.pp_columns):
            out[col] = st[:, S.max + c] - st[:, S.min + c]
            measured.append(col)
        diverged = st[:, S.diverged] > 0
        out["diverged"] = diverged
        out["newton_failures"] = st[:, S.newton_fail].astype(np.int64)
        out["newton_iters_mean"] = st[:, S.newton_iters] / np.maximum(st[:, S.all_steps], 1)
        # A diverged variant has no meaningful window: blank its measures, keep the flag.
        out.loc[diverged, measured] = np.nan
        poincare = win.poincare
        poincare[diverged] = np.nan
        long = {k: a for k, a in win.long.items() if not diverged[k]}
        twin_log = win.twin
        hist = {}
        ids = table["variant_id"].to_numpy()
        for k in np.flatnonzero((batch.rec_slots[:V] >= 0) & ~diverged):
            h = histories[batch.rec_slots[k]].reshape(-1, L.REC.n)
            n = h.shape[0]
            dt_sample = 2 * np.pi / batch.par[k, L.PAR.omega] / s.samples_per_rev
            t0 = (transient[k] + length[k] - s.record_revs) * 2 * np.pi / batch.par[
                k, L.PAR.omega]
            frame = pd.DataFrame(h, columns=ch.history)
            frame.insert(0, "t_s", t0 + dt_sample * np.arange(1, n + 1))
            frame["state"] = frame["state"].round().astype("Int8")
            hist[int(ids[k])] = frame
        meta = {
            "package_version": __version__,
            "rotor_source": engine.model.spec.source,
            "rotor_toml": engine.model.spec.text,
            "settings": {k: getattr(s, k) for k in s.__dataclass_fields__},
            "reduced_size": engine.reduced.n,
            "reduced_method": engine.reduced.method,
            "cutoff_hz": engine.reduced.cutoff_hz,
            "beta_on": engine.model.spec.damping.beta_on,
            "omega_n1_rpm": engine.model.omega_n1_rpm,
            **ch.roles(),
            "backend": engine.backend,
            "arch": engine.arch,
            "taichi_version": _taichi_version(),
            "reading": _reading(s.gravity, table),
        }
        return cls(out, poincare, hist, twin_log, meta, long_poincare=long,
                   long_twin=dict(win.long_twin))

    @property
    def channels(self) -> Channels:
        """Names of the output channels (from the rotor's node numbers)."""
        return Channels.of_meta(self.meta)

    def record(self, k: int) -> np.ndarray:
        """Poincare samples of row k's labelled window (longer than record_revs for the
        variants that needed a longer one)."""
        return self.long_poincare.get(k, self.poincare[k])

    def twin_record(self, k: int) -> np.ndarray | None:
        if self.twin_log_separation is None:
            return None
        return self.long_twin.get(k, self.twin_log_separation[k])

    def subset(self, mask: np.ndarray) -> Results:
        """The rows ``mask`` (bool, one per row) of these results, with their histories."""
        t = self.table[mask].reset_index(drop=True)
        ids = set(t["variant_id"].tolist())
        twin = None if self.twin_log_separation is None else self.twin_log_separation[mask]
        new = {int(old): i for i, old in enumerate(np.flatnonzero(mask))}
        return Results(t, self.poincare[mask], {k: h for k, h in self.histories.items()
                                                if k in ids}, twin, dict(self.meta),
                       long_poincare={new[k]: a for k, a in self.long_poincare.items()
                                      if k in new},
                       long_twin={new[k]: a for k, a in self.long_twin.items() if k in new})

    def poincare_frame(self) -> pd.DataFrame:
        """Long table: variant_id, rev (0 = first of the labelled window), the 10 channels."""
        frames = []
        ids = self.table["variant_id"].to_numpy()
        for k in range(len(ids)):
            rec = self.record(k)
            f = pd.DataFrame(rec, columns=self.channels.poincare)
            f.insert(0, "rev", np.arange(len(rec)))
            f.insert(0, "variant_id", ids[k])
            frames.append(f)
        if not frames:
            return pd.DataFrame(columns=["variant_id", "rev", *self.channels.poincare])
        return pd.concat(frames, ignore_index=True)

    def row(self, variant_id: int) -> pd.Series:
        k = int(np.flatnonzero(self.table["variant_id"].to_numpy() == variant_id)[0])
        return self.table.iloc[k]

    def poincare_of(self, variant_id: int) -> np.ndarray:
        k = int(np.flatnonzero(self.table["variant_id"].to_numpy() == variant_id)[0])
        return self.record(k)
