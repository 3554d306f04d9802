"""What a run returns: a table per variant, Poincare samples, histories, metadata.

``Results.table`` has one row per variant with its parameters (SI, plus speed in r/min)
and what the engine measured over the recorded window:

- ``contact_fraction``: share of steps in contact (state 2 or 3); ``stick_fraction``: share
  of the contact steps that stick; ``impacts_per_rev``: contact onsets per revolution;
  ``max_normal_force_N``; ``max_penetration_m``: deepest reach past the stop;
- ``liftoff_fraction``: share of steps with the pedestal lifted (y_p > 0);
  ``base_contacts_per_rev``: pedestal landings on its base per revolution;
- ``pp_<dof>_m``: peak-to-peak displacement (m) of y23, z23, y26, z26, y_p;
- ``diverged``, ``newton_failures`` (steps whose Newton iteration did not converge),
  ``newton_iters_mean``; ``steps_per_rev``, ``dt_s``, ``transient_revs``, ``record_revs``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from kernels import layout as L

from . import __version__

OUT_DOFS = ("y23", "z23", "y26", "z26", "y_p")
POINCARE_CHANNELS = OUT_DOFS + tuple(f"v_{d}" for d in OUT_DOFS)
HISTORY_CHANNELS = ("y23", "z23", "y26", "z26", "y_p", "F_N", "F_T", "state")


@dataclass
class Results:
    table: pd.DataFrame
    poincare: np.ndarray  # (V, record_revs, 10): displacements (m), velocities (m/s)
    histories: dict[int, pd.DataFrame]  # variant_id -> time history of recorded variants
    twin_log_separation: np.ndarray | None  # (V, record_revs): ln(d / d0) per revolution
    meta: dict = field(default_factory=dict)

    @classmethod
    def from_batch(cls, table, batch, poincare, histories, twin_log, engine) -> Results:
        V = batch.n_variants
        st = batch.stats[:V]
        s = engine.settings
        out = table.copy()
        steps_rec = np.where(st[:, L.S_STEPS] > 0, st[:, L.S_STEPS], np.nan)
        out["steps_per_rev"] = batch.steps[:V]
        out["dt_s"] = batch.extra["dt"]
        out["transient_revs"] = batch.transient[:V]
        out["record_revs"] = s.record_revs
        out["contact_fraction"] = st[:, L.S_CONTACT] / steps_rec
        out["stick_fraction"] = np.where(st[:, L.S_CONTACT] > 0, st[:, L.S_STICK]
                                         / np.maximum(st[:, L.S_CONTACT], 1), np.nan)
        out["impacts_per_rev"] = st[:, L.S_IMPACTS] / s.record_revs
        out["max_normal_force_N"] = st[:, L.S_F_N_MAX]
        out["rub_contact"] = st[:, L.S_CONTACT] > 0
        n_idx, sign = int(batch.ipar[0, L.I_N_IDX]), float(batch.ipar[0, L.I_N_SIGN])
        reach = st[:V, L.S_MAX + n_idx] if sign > 0 else -st[:V, L.S_MIN + n_idx]
        out["max_penetration_m"] = np.where(out["rub"], np.maximum(
            reach - batch.par[:V, L.P_STOP], 0.0), np.nan)
        out["liftoff_fraction"] = st[:, L.S_LIFT] / steps_rec
        out["base_contacts_per_rev"] = st[:, L.S_BASE_CONTACTS] / s.record_revs
        for c, name in enumerate(OUT_DOFS):
            out[f"pp_{name}_m"] = st[:, L.S_MAX + c] - st[:, L.S_MIN + c]
        diverged = st[:, L.S_DIVERGED] > 0
        out["diverged"] = diverged
        out["newton_failures"] = st[:, L.S_NEWTON_FAIL].astype(np.int64)
        out["newton_iters_mean"] = st[:, L.S_NEWTON_ITERS] / np.maximum(st[:, L.S_ALL_STEPS], 1)
        # A diverged variant has no meaningful window: blank its measures, keep the flag.
        measured = [c for c in out.columns if c.startswith(("pp_", "contact_", "stick_",
                                                            "impacts_", "max_",
                                                            "liftoff_", "base_contacts"))]
        out.loc[diverged, measured] = np.nan
        poincare[diverged] = np.nan
        hist = {}
        ids = table["variant_id"].to_numpy()
        for k in np.flatnonzero((batch.rec_slots[:V] >= 0) & ~diverged):
            h = histories[batch.rec_slots[k]].reshape(-1, L.N_REC)
            n = h.shape[0]
            dt_sample = 2 * np.pi / batch.par[k, L.P_OMEGA] / s.samples_per_rev
            t0 = batch.transient[k] * 2 * np.pi / batch.par[k, L.P_OMEGA]
            frame = pd.DataFrame(h, columns=HISTORY_CHANNELS)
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
            "backend": engine.backend,
            "arch": engine.arch,
            "reading": ("gravity on: rub gap measured from the static equilibrium, the "
                        "pedestal starts pressed on its base" if s.gravity else
                        "no gravity (the source's reading): the load is the unbalance alone; "
                        "a loosened pedestal floats"),
        }
        return cls(out, poincare, hist, twin_log, meta)

    def poincare_frame(self) -> pd.DataFrame:
        """Long table: variant_id, rev (0 = first recorded), and the 10 channels."""
        V, R, C = self.poincare.shape
        frame = pd.DataFrame(self.poincare.reshape(V * R, C), columns=POINCARE_CHANNELS)
        frame.insert(0, "rev", np.tile(np.arange(R), V))
        frame.insert(0, "variant_id", np.repeat(self.table["variant_id"].to_numpy(), R))
        return frame

    def row(self, variant_id: int) -> pd.Series:
        k = int(np.flatnonzero(self.table["variant_id"].to_numpy() == variant_id)[0])
        return self.table.iloc[k]

    def poincare_of(self, variant_id: int) -> np.ndarray:
        k = int(np.flatnonzero(self.table["variant_id"].to_numpy() == variant_id)[0])
        return self.poincare[k]
